//! Network perception: the trained normals, boundary and affordance networks
//! (`a4t_nets`), loaded once and run on every frame.
//!
//! - Normals: the normals network's unit normals (OpenCV convention) at the frame's size.
//! - Boundaries: the boundary network's labels, decided with occlusion favoured by
//!   [`OCCLUSION_LOG_OFFSET`] (the reconstruction wants their recall), and B_p from its
//!   probabilities as ClearGrasp derives its occlusion weight from its outlines network,
//!   (1 − P_occlusion)³ ([`boundary_weight_from_probabilities`], which says why
//!   probabilities and not labels).
//! - Objects: the AffordanceNet's detections (its own scoring, kept above
//!   [`DETECTION_SCORE_THRESHOLD`]) painted into instance and affordance maps
//!   ([`Objects::from_candidates`]); their union is the transparent mask. With a second,
//!   region detector ([`NetworkWeights::region_detector`]), the objects its masks do not
//!   cover are dropped and its detections widen the glass the reconstruction fills
//!   ([`pool_detections`]); with a glass network
//!   ([`NetworkWeights::glass`]), so does the glass it sees ([`Objects::add_glass`]).
//!
//! Every network resizes the frame to its own input size and its output back, so frames
//! of any size work.

use super::objects::Candidate;
use super::{BoundaryEvidence, GroundTruth, Objects, Perceive};
use crate::PipelineError;
use a4t_core::{LabelMap, NormalMap, RgbdFrame};
use a4t_depth::evidence::boundary_weight_from_probabilities;
use a4t_nets::det::nms::iou as box_iou;
use a4t_nets::det::{Detection, affordance_map};
use a4t_nets::infer::{
    AffordancePredictor, BoundaryPredictor, DetectionOverrides, GlassPredictor, NormalsPredictor,
};
use std::path::{Path, PathBuf};

/// Where the checkpoints are: the three networks and, optionally, a region detector and a
/// glass network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NetworkWeights {
    /// A `normals` checkpoint of `a4t train`.
    pub normals: PathBuf,
    /// A `boundaries` checkpoint.
    pub boundaries: PathBuf,
    /// An `affordance` checkpoint.
    pub affordance: PathBuf,
    /// A second `affordance` checkpoint, optional, whose detections only add pixels to
    /// reconstruct ([`pool_detections`]); the shipped one is trained for real frames.
    pub region_detector: Option<PathBuf>,
    /// A `glass` checkpoint, optional: the glass it sees that no object covers is
    /// reconstructed too ([`Objects::add_glass`]).
    pub glass: Option<PathBuf>,
}

impl NetworkWeights {
    /// The files of the usual names in `dir`: `normals-small.safetensors`,
    /// `boundaries-small.safetensors`, `affordance-small.safetensors`, and the region
    /// detector `affordance-real-small.safetensors` and the glass network
    /// `glass-small.safetensors` where `dir` has them.
    pub fn in_dir(dir: &Path) -> Self {
        let region = dir.join(REGION_DETECTOR_FILE);
        let glass = dir.join(GLASS_FILE);
        Self {
            normals: dir.join("normals-small.safetensors"),
            boundaries: dir.join("boundaries-small.safetensors"),
            affordance: dir.join("affordance-small.safetensors"),
            region_detector: region.is_file().then_some(region),
            glass: glass.is_file().then_some(glass),
        }
    }

    /// The weights shipped in the repository's `weights/` folder (README "Shipped
    /// weights"), found from where this crate was built.
    pub fn shipped() -> Self {
        Self::in_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights"))
    }
}

/// The region detector's file name in a weights folder ([`NetworkWeights::in_dir`]).
pub const REGION_DETECTOR_FILE: &str = "affordance-real-small.safetensors";

/// The glass network's file name in a weights folder ([`NetworkWeights::in_dir`]).
pub const GLASS_FILE: &str = "glass-small.safetensors";

/// Glass is where the glass network's P(glass) exceeds this: the argmax. The mask's own IoU
/// is best higher (the network trains with the glass weighted 3×, which triples its odds;
/// `a4t eval glass --data DIR --split val`, IoU at P > 0.5 / 0.6 / 0.7 / 0.8: default
/// scenes 0.705 / 0.729 / 0.743 / 0.734, real-like scenes 0.604 / 0.622 / 0.630 / 0.609),
/// but the depth wants recall, as with [`DETECTION_SCORE_THRESHOLD`]: glass left out keeps
/// the wall's depth read through it, while opaque pixels taken for glass are filled from
/// their own readings. Predicted Table II a4t all / contain on the val splits (`a4t eval
/// depth --data DIR --split val --inputs predicted`), P > 0.3 / 0.5 / 0.7: seed 1 0.0294 /
/// 0.0214, 0.0290 / 0.0202, 0.0292 / 0.0208; seed 2 0.0312 / 0.0262, 0.0314 / 0.0269,
/// 0.0323 / 0.0286.
pub const GLASS_PROBABILITY_THRESHOLD: f32 = 0.5;

/// A region detection whose box overlaps an object's by more than this IoU is the same
/// object ([`pool_detections`]); the usual NMS overlap, as the region detection and the
/// object would be one box if a single detector had seen both.
pub const POOL_BOX_IOU: f32 = 0.5;

/// An object of the main detector is kept only if the region detector's masks (all its
/// detections together) cover at least this fraction of its mask ([`pool_detections`]):
/// the region detector was trained on the real-like scenes as well, among opaque
/// distractors, and what it does not see at all is rarely glass. On the real frames the
/// main detector's detections on the blue cloth of 000000080 (covered 0.00–0.05) and on
/// the wallet and the table edge of 000000123 (0.00) go, the book (0.87) stays; on the
/// synthetic test and val splits of seeds 1–3, 13 of 532 detections go and Table II and
/// Table III on predicted inputs are unchanged to the digits they print. Measured with `a4t
/// eval affordance --cleargrasp` (the pipeline row) and `a4t eval depth --cleargrasp`, 0 →
/// 0.2 (→ 0.4): real-glass IoU 0.361 → 0.485 (→ 0.503), depth 0.0390 → 0.0403 m (080 0.0569
/// → 0.0596: the cloth's false positive had been reconstructed beside the lying bottle,
/// 123 0.0210 → 0.0209). The lenient end is taken: a true object must not go because the
/// second detector saw only part of it.
pub const MIN_CONFIRMED_FRACTION: f32 = 0.2;

/// Detections with fewer visible pixels than this, once the more confident ones are
/// painted over them, are dropped: at 640x360 a container at 1.5 m still covers hundreds.
pub const MIN_OBJECT_PIXELS: usize = 20;

/// The pipeline keeps detections scoring above this, not the checkpoint's own threshold
/// (0.5 for the shipped one, chosen for the affordance maps alone): an object the detector
/// misses keeps the sensor's depth through the glass, the largest error left with predicted
/// inputs, while a false positive on an opaque surface is reconstructed from its own
/// correct readings. Measured with `a4t eval depth --data DIR --inputs predicted`
/// (all / contain RMSE, m) and `a4t eval affordance --score-threshold` (average F^w_β),
/// 0.5 → 0.3: seed 1 0.0312 / 0.0282 → 0.0277 / 0.0227, F^w 0.661 → 0.681; seed 2 0.0269 /
/// 0.0229 → 0.0261 / 0.0218, F^w 0.680 → 0.677; seed 3 0.0267 / 0.0217 → 0.0261 / 0.0214;
/// the real frames 0.0514 → 0.0514; 0.15 gave the same depth as 0.3 and F^w 0.674–0.681.
pub const DETECTION_SCORE_THRESHOLD: f32 = 0.3;

/// The pipeline labels a pixel an occlusion boundary where P_occlusion·e^b beats the other
/// classes' probabilities, b = this ([`a4t_core::labels::boundary_label`]; 0 is the
/// argmax). It and contact's 0 replace the offsets the checkpoint carries, which `a4t
/// calibrate boundaries` chose for the labels' IoU and `a4t eval boundaries` scores
/// (−0.25, 0.75 for the shipped file). The depth wants the recall of these labels, as with
/// [`DETECTION_SCORE_THRESHOLD`]: an occlusion label cuts the smoothness links across it,
/// so a glass pixel is not pulled towards the surface behind, while a label on a smooth
/// surface only drops a few links there. Chosen on the val splits of seeds 1–3 (`a4t eval
/// depth --data DIR --split val --inputs predicted --occlusion-offset b`, a4t all, mean of
/// the three): b = 0 / 0.5 / 1 / 1.5 / 2 / 2.5 / 3 / 4: 0.02463 / 0.02473 / 0.02460 /
/// 0.02457 / 0.02453 / **0.02433** / 0.02447 / 0.02443; the test splits 0.0258 / 0.0213 /
/// 0.0206 → 0.0256 / 0.0208 / 0.0203, the real frames (`--cleargrasp`) 000000080 0.0545 /
/// 0.0515 / 0.0477 / 0.0466 / 0.0448 / 0.0455 / 0.0456 / 0.0459, 000000123 0.0208 → 0.0207.
/// The occlusion IoU falls (`a4t eval boundaries`: 0.260 at the argmax, 0.183 at b = 1,
/// 0.110 at b = 2, 0.087 at b = 2.5): on seed 1's test split the labels cover 22 / 48 / 77
/// / 87 % of the objects' pixels at b = 0 / 1 / 2 / 2.5 (0.8 / 2.1 / 5.2 / 7.7 % of the
/// rest), on the real frames most of the glass (the panel's boundary tile). So what the
/// depth gains is the links inside the objects cut, through which the predicted normals
/// would carry their error; with the files' exact normals on the real frames it costs
/// (0.0413 → 0.0420 m). Contact keeps offset 0 (−1.5 and +1 were worse on the val splits).
pub const OCCLUSION_LOG_OFFSET: f32 = 2.5;

/// The pipeline decides each detection's mask with the foreground's probabilities scaled
/// by e^b, b = this (`a4t_nets::det::paste_mask`), for the main detector and the region
/// detector alike: 0, the argmax that `a4t eval affordance` scores. A larger b widens every
/// object (more glass pixels reconstructed, more background taken for glass); measured
/// with `a4t eval depth --data DIR --split val|test --inputs predicted --mask-offset b` and
/// `--cleargrasp`, a4t all: val splits of seeds 1–3 at b = 0 / 0.5 / 1 / 1.5 / 2 0.0236 /
/// 0.0242 / 0.0252, 0.0233 / 0.0241 / 0.0249, 0.0233 / 0.0239 / 0.0248, 0.0234 / 0.0238 /
/// 0.0248, 0.0234 / 0.0238 / 0.0248 (mean 0.02433 → 0.02400 from b = 1 on), but the test
/// splits do not follow (b = 0 / 1 / 1.5: 0.0253 / 0.0208 / 0.0203, 0.0252 / 0.0208 /
/// 0.0203, 0.0253 / 0.0208 / 0.0202) and real frame 000000080 loses (0.0435 → 0.0455 /
/// 0.0454 m; 000000123 0.0208 → 0.0205 / 0.0208), so the argmax stays.
pub const MASK_FOREGROUND_LOG_OFFSET: f32 = 0.0;

/// The three networks, loaded once.
#[derive(Debug)]
pub struct NetworkPerception {
    normals: NormalsPredictor,
    boundaries: BoundaryPredictor,
    objects: AffordancePredictor,
    region_detector: Option<AffordancePredictor>,
    glass: Option<GlassPredictor>,
}

impl NetworkPerception {
    /// Loads the checkpoints onto the default device (CUDA when libtorch sees a
    /// GPU, else the CPU), detections kept above [`DETECTION_SCORE_THRESHOLD`]; an error
    /// names the file.
    pub fn load(weights: &NetworkWeights) -> Result<Self, PipelineError> {
        Self::load_with(
            weights,
            DetectionOverrides {
                score_threshold: Some(DETECTION_SCORE_THRESHOLD),
                ..DetectionOverrides::default()
            },
        )
    }

    /// [`NetworkPerception::load`] with the detector's scoring and threshold as
    /// `detection` says (`None` fields: the checkpoint's own).
    pub fn load_with(
        weights: &NetworkWeights,
        detection: DetectionOverrides,
    ) -> Result<Self, PipelineError> {
        let device = a4t_nets::default_device();
        Self {
            normals: NormalsPredictor::load(&weights.normals, device)?,
            boundaries: BoundaryPredictor::load(&weights.boundaries, device)?
                .with_log_offsets([OCCLUSION_LOG_OFFSET, 0.0]),
            objects: AffordancePredictor::load(&weights.affordance, device, detection)?,
            region_detector: match &weights.region_detector {
                Some(path) => Some(AffordancePredictor::load(path, device, detection)?),
                None => None,
            },
            glass: match &weights.glass {
                Some(path) => Some(GlassPredictor::load(path, device)?),
                None => None,
            },
        }
        .with_mask_foreground_log_offset(MASK_FOREGROUND_LOG_OFFSET)
    }

    /// The same networks with the boundary labels decided with occlusion offset `b`
    /// instead of [`OCCLUSION_LOG_OFFSET`] (`a4t eval depth --occlusion-offset`; contact
    /// keeps offset 0).
    pub fn with_occlusion_log_offset(mut self, b: f32) -> Self {
        self.boundaries = self.boundaries.with_log_offsets([b, 0.0]);
        self
    }

    /// The same networks with both detectors' masks decided with foreground offset `b`
    /// instead of [`MASK_FOREGROUND_LOG_OFFSET`] (`a4t eval depth --mask-offset`); errors
    /// on a non-finite `b`.
    pub fn with_mask_foreground_log_offset(mut self, b: f32) -> Result<Self, PipelineError> {
        self.objects = self.objects.with_mask_foreground_log_offset(b)?;
        self.region_detector = match self.region_detector {
            Some(net) => Some(net.with_mask_foreground_log_offset(b)?),
            None => None,
        };
        Ok(self)
    }
}

impl Perceive for NetworkPerception {
    fn name(&self) -> &str {
        "networks"
    }

    fn normals(
        &self,
        frame: &RgbdFrame,
        _truth: Option<&GroundTruth>,
    ) -> Result<NormalMap, PipelineError> {
        Ok(self.normals.predict(&frame.rgb, &frame.depth)?)
    }

    fn boundaries(
        &self,
        frame: &RgbdFrame,
        _truth: Option<&GroundTruth>,
    ) -> Result<BoundaryEvidence, PipelineError> {
        let p = self.boundaries.predict(&frame.rgb, &frame.depth)?;
        let p_occlusion = p.probabilities.map(|c| [c[1]]);
        Ok(BoundaryEvidence {
            labels: p.labels,
            weight: boundary_weight_from_probabilities(&p_occlusion),
        })
    }

    fn objects(
        &self,
        frame: &RgbdFrame,
        _truth: Option<&GroundTruth>,
    ) -> Result<Objects, PipelineError> {
        let regions = match &self.region_detector {
            Some(net) => Some(net.detect(&frame.rgb)?),
            None => None,
        };
        let candidates = candidates_of(self.objects.detect(&frame.rgb)?, regions);
        let mut objects = Objects::from_candidates(candidates, frame.rgb.size(), MIN_OBJECT_PIXELS);
        if let Some(net) = &self.glass {
            let glass = net.predict(&frame.rgb)?;
            objects.add_glass(
                &glass.mask_above(GLASS_PROBABILITY_THRESHOLD),
                MIN_OBJECT_PIXELS,
            );
        }
        Ok(objects)
    }
}

fn candidate(d: Detection) -> Candidate {
    Candidate {
        box_xyxy: d.box_xyxy,
        score: d.score,
        class_id: Some(d.class_id),
        affordance_scores: d.affordance_scores,
        mask: d.mask,
        region: None,
    }
}

/// The pipeline's candidates from the main detector's detections and, when it has one,
/// the region detector's: [`pool_detections`] at [`POOL_BOX_IOU`] and
/// [`MIN_CONFIRMED_FRACTION`], or the detections alone.
pub fn candidates_of(objects: Vec<Detection>, regions: Option<Vec<Detection>>) -> Vec<Candidate> {
    match regions {
        Some(regions) => pool_detections(objects, regions, POOL_BOX_IOU, MIN_CONFIRMED_FRACTION),
        None => objects.into_iter().map(candidate).collect(),
    }
}

/// The objects of the main detector that the second detector confirms (at least
/// `min_confirmed` of an object's mask covered by the union of its masks), their
/// reconstruction regions widened by its detections. Each region detection (by descending
/// score) whose box overlaps an object's by IoU > `iou` (the first such object, in the
/// order the objects come) adds its labelled pixels that the object's region leaves
/// background: two detectors trained on different scenes miss different parts of a glass
/// (a cut-off top, a missed cup), and where the sensor reads through the glass a pixel
/// left out keeps the wall's depth. The
/// object's mask, box and scores stay the main detector's, so grasps are measured on its
/// extent (masks united into the objects' own made them wider than either detector's and
/// cost picking). A region detection that overlaps no object is glass to reconstruct
/// without an object of its own (empty `mask`, its `region`): on seed 1's test scenes 2
/// of the 19 such detections matched a true object (box IoU > 0.5), the others were false
/// positives and fragments, which the reconstruction fills from their own valid readings.
/// Measured in README "A second stage for real frames".
pub fn pool_detections(
    objects: Vec<Detection>,
    regions: Vec<Detection>,
    iou: f32,
    min_confirmed: f32,
) -> Vec<Candidate> {
    // Where any region detection has a labelled pixel, at the objects' size (masks of
    // another size are skipped).
    let seen = objects
        .first()
        .map(|o| affordance_map(&regions, o.mask.size()));
    let mut pooled: Vec<Candidate> = objects
        .into_iter()
        .filter(|o| seen.as_ref().map_or(0.0, |s| covered_fraction(&o.mask, s)) >= min_confirmed)
        .map(candidate)
        .collect();
    let mut regions = regions;
    regions.sort_by(|a, b| b.score.total_cmp(&a.score));
    for d in regions {
        let same = pooled.iter().position(|c| {
            c.mask.size() == d.mask.size() && box_iou(&c.box_xyxy, &d.box_xyxy) > iou
        });
        match same {
            Some(k) => {
                let c = &mut pooled[k];
                let region = c.region.get_or_insert_with(|| c.mask.clone());
                for (r, &a) in region.as_mut_slice().iter_mut().zip(d.mask.as_slice()) {
                    if *r == 0 {
                        *r = a;
                    }
                }
            }
            None => {
                let mut c = candidate(d);
                let empty = LabelMap::filled(c.mask.size(), 0);
                c.region = Some(std::mem::replace(&mut c.mask, empty));
                pooled.push(c);
            }
        }
    }
    pooled
}

/// The fraction of `mask`'s labelled pixels that `seen` labels too (0 for an empty mask or
/// for a `seen` of another size).
fn covered_fraction(mask: &LabelMap, seen: &LabelMap) -> f32 {
    if seen.size() != mask.size() {
        return 0.0;
    }
    let (mut labelled, mut covered) = (0usize, 0usize);
    for (&a, &s) in mask.as_slice().iter().zip(seen.as_slice()) {
        if a != 0 {
            labelled += 1;
            covered += usize::from(s != 0);
        }
    }
    if labelled == 0 {
        0.0
    } else {
        covered as f32 / labelled as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::{ImageSize, LabelMap};

    fn det(score: f32, box_xyxy: [f32; 4], cells: &[(usize, u8)]) -> Detection {
        let mut mask = LabelMap::filled(ImageSize::new(6, 1), 0);
        for &(p, a) in cells {
            mask.as_mut_slice()[p] = a;
        }
        Detection {
            box_xyxy,
            score,
            class_id: 1,
            affordance_scores: None,
            mask,
        }
    }

    #[test]
    fn test_an_overlapping_region_detection_widens_the_region_only() {
        let object = det(0.6, [0.0, 0.0, 3.0, 1.0], &[(0, 2), (1, 2)]);
        // Box IoU 2/3 with the object's: the same object; it covers pixel 2 as well.
        let wider = det(0.9, [0.0, 0.0, 2.0, 1.0], &[(1, 1), (2, 3)]);
        // IoU 0 with the object: glass to reconstruct, no object.
        let apart = det(0.8, [4.0, 0.0, 6.0, 1.0], &[(5, 2)]);
        let pooled = pool_detections(
            vec![object],
            vec![apart, wider],
            POOL_BOX_IOU,
            MIN_CONFIRMED_FRACTION,
        );
        assert_eq!(pooled.len(), 2);
        // The object keeps its own mask, box and score; its region gains pixel 2 and keeps
        // its own labels where it had them.
        assert_eq!(pooled[0].mask.as_slice(), [2, 2, 0, 0, 0, 0]);
        assert_eq!(pooled[0].score, 0.6);
        assert_eq!(pooled[0].box_xyxy, [0.0, 0.0, 3.0, 1.0]);
        let region = pooled[0].region.as_ref().expect("widened");
        assert_eq!(region.as_slice(), [2, 2, 3, 0, 0, 0]);
        assert_eq!(pooled[1].mask.as_slice(), [0; 6]);
        let region = pooled[1].region.as_ref().expect("region only");
        assert_eq!(region.as_slice(), [0, 0, 0, 0, 0, 2]);

        // Painted: the objects' maps hold the one object's mask; the reconstruction's
        // hold its region and, with the next id, the glass no object claims.
        let o = Objects::from_candidates(pooled, ImageSize::new(6, 1), 1);
        assert_eq!(o.detections.len(), 1);
        assert_eq!(o.detections[0].instance_id, 1);
        assert_eq!(o.instances.as_slice(), [1, 1, 0, 0, 0, 0]);
        assert_eq!(o.affordance.as_slice(), [2, 2, 0, 0, 0, 0]);
        let (inst, aff) = o.reconstruction_maps();
        assert_eq!(inst.as_slice(), [1, 1, 1, 0, 0, 2]);
        assert_eq!(aff.as_slice(), [2, 2, 3, 0, 0, 2]);
    }

    #[test]
    fn test_an_object_the_region_detector_does_not_see_is_dropped() {
        // Half of the first object's mask is seen, a third of the second's, none of the
        // third's.
        let half = det(0.9, [0.0, 0.0, 2.0, 1.0], &[(0, 1), (1, 1)]);
        let third = det(0.8, [2.0, 0.0, 5.0, 1.0], &[(2, 2), (3, 2), (4, 2)]);
        let unseen = det(0.7, [5.0, 0.0, 6.0, 1.0], &[(5, 3)]);
        let region = det(0.6, [1.0, 0.0, 3.0, 1.0], &[(1, 1), (2, 1)]);
        let objects = vec![half, third, unseen];
        // The objects kept (the region detection, overlapping none by box IoU > 0.5, is
        // a region-only candidate with an empty mask).
        let scores = |c: &[Candidate]| {
            c.iter()
                .filter(|c| c.mask.as_slice().iter().any(|&a| a != 0))
                .map(|c| c.score)
                .collect::<Vec<_>>()
        };
        let pooled = pool_detections(objects.clone(), vec![region.clone()], 0.5, 0.4);
        assert_eq!(scores(&pooled), [0.9]);
        let pooled = pool_detections(objects.clone(), vec![region], 0.5, 0.2);
        assert_eq!(scores(&pooled), [0.9, 0.8]);
        // A region detector that sees nothing confirms nothing; without one, all stay.
        assert!(pool_detections(objects.clone(), Vec::new(), 0.5, 0.2).is_empty());
        assert_eq!(scores(&candidates_of(objects, None)), [0.9, 0.8, 0.7]);
    }

    #[test]
    fn test_without_region_detections_the_objects_are_the_detections() {
        let object = det(0.6, [0.0, 0.0, 3.0, 1.0], &[(0, 2), (1, 2)]);
        let pooled = candidates_of(vec![object.clone()], None);
        let o = Objects::from_candidates(pooled, ImageSize::new(6, 1), 1);
        assert!(o.reconstruction.is_none());
        assert_eq!(o.reconstruction_maps().0.as_slice(), o.instances.as_slice());
        assert_eq!(o.affordance.as_slice(), object.mask.as_slice());
    }
}
