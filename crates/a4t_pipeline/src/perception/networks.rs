//! Network perception: the trained normals, boundary and affordance networks
//! (`a4t_nets`), loaded once and run on every frame.
//!
//! - Normals: the normals network's unit normals (OpenCV convention) at the frame's size.
//! - Boundaries: the boundary network's argmax labels, and B_p from its probabilities as
//!   ClearGrasp derives its occlusion weight from its outlines network, (1 − P_occlusion)³
//!   ([`boundary_weight_from_probabilities`], which says why probabilities and not labels).
//! - Objects: the AffordanceNet's detections (its own scoring, kept above
//!   [`DETECTION_SCORE_THRESHOLD`]) painted into instance and affordance maps
//!   ([`Objects::from_candidates`]); their union is the transparent mask.
//!
//! Every network resizes the frame to its own input size and its output back, so frames
//! of any size work.

use super::objects::Candidate;
use super::{BoundaryEvidence, GroundTruth, Objects, Perceive};
use crate::PipelineError;
use a4t_core::{NormalMap, RgbdFrame};
use a4t_depth::evidence::boundary_weight_from_probabilities;
use a4t_nets::infer::{
    AffordancePredictor, BoundaryPredictor, DetectionOverrides, NormalsPredictor,
};
use std::path::{Path, PathBuf};

/// Where the three checkpoints are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NetworkWeights {
    /// A `normals` checkpoint of `a4t train`.
    pub normals: PathBuf,
    /// A `boundaries` checkpoint.
    pub boundaries: PathBuf,
    /// An `affordance` checkpoint.
    pub affordance: PathBuf,
}

impl NetworkWeights {
    /// The three files of the usual names (`normals-small.safetensors`,
    /// `boundaries-small.safetensors`, `affordance-small.safetensors`) in `dir`.
    pub fn in_dir(dir: &Path) -> Self {
        Self {
            normals: dir.join("normals-small.safetensors"),
            boundaries: dir.join("boundaries-small.safetensors"),
            affordance: dir.join("affordance-small.safetensors"),
        }
    }

    /// The weights shipped in the repository's `weights/` folder (README "Shipped
    /// weights"), found from where this crate was built.
    pub fn shipped() -> Self {
        Self::in_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights"))
    }
}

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

/// The three networks, loaded once.
#[derive(Debug)]
pub struct NetworkPerception {
    normals: NormalsPredictor,
    boundaries: BoundaryPredictor,
    objects: AffordancePredictor,
}

impl NetworkPerception {
    /// Loads the three checkpoints onto the default device (CUDA when libtorch sees a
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
        Ok(Self {
            normals: NormalsPredictor::load(&weights.normals, device)?,
            boundaries: BoundaryPredictor::load(&weights.boundaries, device)?,
            objects: AffordancePredictor::load(&weights.affordance, device, detection)?,
        })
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
        Ok(self.normals.predict(&frame.rgb)?)
    }

    fn boundaries(
        &self,
        frame: &RgbdFrame,
        _truth: Option<&GroundTruth>,
    ) -> Result<BoundaryEvidence, PipelineError> {
        let p = self.boundaries.predict(&frame.rgb)?;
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
        let candidates = self
            .objects
            .detect(&frame.rgb)?
            .into_iter()
            .map(|d| Candidate {
                box_xyxy: d.box_xyxy,
                score: d.score,
                class_id: Some(d.class_id),
                affordance_scores: d.affordance_scores,
                mask: d.mask,
            })
            .collect();
        Ok(Objects::from_candidates(
            candidates,
            frame.rgb.size(),
            MIN_OBJECT_PIXELS,
        ))
    }
}
