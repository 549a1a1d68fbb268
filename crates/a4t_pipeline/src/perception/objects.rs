//! The objects of a frame: one entry per instance, and the full-frame instance and
//! affordance maps the reconstruction reads.

use a4t_core::labels::Affordance;
use a4t_core::{ImageSize, LabelMap};

/// One object instance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ObjectDetection {
    /// Its id in [`Objects::instances`] (1..=255).
    pub instance_id: u8,
    /// `(x1, y1, x2, y2)` in frame pixels: the detector's box, or the mask's bounding box
    /// (exclusive end) for the oracle.
    pub box_xyxy: [f32; 4],
    /// Detection score (1 for the oracle).
    pub score: f32,
    /// The detector's object class (container kind), if it has one.
    pub class_id: Option<i64>,
    /// The affordance classifier's sigmoids A_c (contain, wrap-grasp, support), if any.
    pub affordance_scores: Option<Vec<f32>>,
    /// The affordance classes present in its painted mask, in id order.
    pub affordances: Vec<Affordance>,
    /// Pixels of the instance in the instance map.
    pub pixels: usize,
}

/// All objects of a frame.
#[derive(Debug, Clone)]
pub struct Objects {
    /// One per instance id, ascending.
    pub detections: Vec<ObjectDetection>,
    /// 0 background, k = the object with `instance_id` k. Its non-zero pixels are the
    /// transparent mask.
    pub instances: LabelMap,
    /// 0 background, 1 contain, 2 wrap-grasp, 3 support.
    pub affordance: LabelMap,
    /// Wider maps of the same objects for the reconstruction alone, where a second
    /// detector's overlapping masks cover glass that the objects' own masks miss
    /// ([`Candidate::region`]); `None`: the reconstruction reads `instances` and
    /// `affordance` ([`Objects::reconstruction_maps`]).
    pub reconstruction: Option<ReconstructionMaps>,
}

/// The instance and affordance maps the reconstruction reads, when they are not the
/// objects' own ([`Objects::reconstruction`]): the same ids, each object's pixels a
/// superset of its own mask where no more confident object claims them, and after the
/// objects' ids any glass that no object claims.
#[derive(Debug, Clone)]
pub struct ReconstructionMaps {
    /// 0 background, k = the object with `instance_id` k.
    pub instances: LabelMap,
    /// 0 background, 1 contain, 2 wrap-grasp, 3 support.
    pub affordance: LabelMap,
}

/// A detector's output for one object, before painting.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Box in frame pixels.
    pub box_xyxy: [f32; 4],
    /// Score.
    pub score: f32,
    /// Object class.
    pub class_id: Option<i64>,
    /// A_c.
    pub affordance_scores: Option<Vec<f32>>,
    /// Full-frame affordance ids of this object (0 = not the object): what the object's
    /// extent, grasp and report are measured on.
    pub mask: LabelMap,
    /// The pixels to reconstruct as this object's glass, when more than `mask`: `mask`
    /// united with overlapping detections of another detector (`None`: `mask`).
    pub region: Option<LabelMap>,
}

impl Objects {
    /// No object: empty maps of `size`.
    pub fn none(size: ImageSize) -> Self {
        Self {
            detections: Vec::new(),
            instances: LabelMap::filled(size, 0),
            affordance: LabelMap::filled(size, 0),
            reconstruction: None,
        }
    }

    /// Paints detector candidates into instance and affordance maps: ids by descending
    /// score (id 1 = the most confident), masks painted in ascending score so that the
    /// more confident object wins where two overlap (as `a4t_nets::det::affordance_map`).
    /// An object left with fewer than `min_pixels` visible pixels is dropped and the ids
    /// stay contiguous; at most 255 objects are kept. Masks of another size are skipped.
    /// When any candidate has a [`Candidate::region`], the regions are painted the same way
    /// into [`Objects::reconstruction`] for the objects kept; a candidate left without
    /// visible pixels of its own but with a region of at least `min_pixels` keeps that
    /// region there (an id after the objects') and gets no detection.
    pub fn from_candidates(
        mut candidates: Vec<Candidate>,
        size: ImageSize,
        min_pixels: usize,
    ) -> Self {
        candidates.retain(|c| {
            c.mask.size() == size
                && c.score.is_finite()
                && c.region.as_ref().is_none_or(|r| r.size() == size)
        });
        candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
        candidates.truncate(255);
        // Paint in ascending score: the last (most confident) painter wins.
        let mut owner = vec![usize::MAX; size.area()];
        let mut affordance = LabelMap::filled(size, 0);
        for (i, c) in candidates.iter().enumerate().rev() {
            for (p, &a) in c.mask.as_slice().iter().enumerate() {
                if a != 0 {
                    owner[p] = i;
                    affordance.as_mut_slice()[p] = a;
                }
            }
        }
        let mut count = vec![0usize; candidates.len()];
        for &o in &owner {
            if o != usize::MAX {
                count[o] += 1;
            }
        }
        // Contiguous ids for the objects that stay visible.
        let mut id_of = vec![0u8; candidates.len()];
        let mut next = 1u8;
        for (i, &n) in count.iter().enumerate() {
            if n >= min_pixels.max(1) {
                id_of[i] = next;
                next = next.saturating_add(1);
            }
        }
        // Then the regions without a visible object of their own: glass to reconstruct
        // that no object claims (ids after the objects', no detection).
        let mut region_only = vec![false; candidates.len()];
        for (i, c) in candidates.iter().enumerate() {
            let region_pixels = c
                .region
                .as_ref()
                .map_or(0, |r| r.as_slice().iter().filter(|&&a| a != 0).count());
            if id_of[i] == 0 && region_pixels >= min_pixels.max(1) {
                id_of[i] = next;
                next = next.saturating_add(1);
                region_only[i] = true;
            }
        }
        let mut instances = LabelMap::filled(size, 0);
        for (p, &o) in owner.iter().enumerate() {
            if o != usize::MAX {
                if id_of[o] != 0 && !region_only[o] {
                    instances.as_mut_slice()[p] = id_of[o];
                } else {
                    affordance.as_mut_slice()[p] = 0;
                }
            }
        }
        let reconstruction = candidates
            .iter()
            .any(|c| c.region.is_some())
            .then(|| paint_regions(&candidates, &id_of, size));
        let mut detections = Vec::new();
        for (i, c) in candidates.into_iter().enumerate() {
            if id_of[i] == 0 || region_only[i] {
                continue;
            }
            detections.push(ObjectDetection {
                instance_id: id_of[i],
                box_xyxy: c.box_xyxy,
                score: c.score,
                class_id: c.class_id,
                affordance_scores: c.affordance_scores,
                affordances: Vec::new(),
                pixels: count[i],
            });
        }
        let mut objects = Self::with_affordance_classes(detections, instances, affordance);
        objects.reconstruction = reconstruction;
        objects
    }

    /// From label maps (the ground truth): one object per instance id present, its box
    /// the mask's bounding box, score 1.
    pub fn from_labels(instances: LabelMap, affordance: LabelMap) -> Self {
        let (w, h) = (instances.width(), instances.height());
        let mut bbox = [[usize::MAX, usize::MAX, 0, 0]; 256];
        let mut pixels = [0usize; 256];
        for y in 0..h {
            for x in 0..w {
                let k = instances.get(y, x) as usize;
                if k != 0 {
                    let b = &mut bbox[k];
                    b[0] = b[0].min(x);
                    b[1] = b[1].min(y);
                    b[2] = b[2].max(x + 1);
                    b[3] = b[3].max(y + 1);
                    pixels[k] += 1;
                }
            }
        }
        let detections = (1..=255u8)
            .filter(|&k| pixels[k as usize] > 0)
            .map(|k| {
                let b = bbox[k as usize];
                ObjectDetection {
                    instance_id: k,
                    box_xyxy: [b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32],
                    score: 1.0,
                    class_id: None,
                    affordance_scores: None,
                    affordances: Vec::new(),
                    pixels: pixels[k as usize],
                }
            })
            .collect();
        Self::with_affordance_classes(detections, instances, affordance)
    }

    /// The objects with each detection's `affordances` set from the painted maps.
    fn with_affordance_classes(
        mut detections: Vec<ObjectDetection>,
        instances: LabelMap,
        affordance: LabelMap,
    ) -> Self {
        let mut present = [[false; 4]; 256];
        for (&k, &a) in instances.as_slice().iter().zip(affordance.as_slice()) {
            if k != 0 && (a as usize) < 4 {
                present[k as usize][a as usize] = true;
            }
        }
        for d in &mut detections {
            d.affordances = Affordance::FOREGROUND
                .into_iter()
                .filter(|a| present[d.instance_id as usize][a.id() as usize])
                .collect();
        }
        Self {
            detections,
            instances,
            affordance,
            reconstruction: None,
        }
    }

    /// Adds the glass a glass network sees (`glass` non-zero) that no object's region
    /// covers to [`Objects::reconstruction`], without an affordance (the reconstruction
    /// fills unlabelled object pixels in a last step): each 4-connected piece of it that
    /// touches an object's region joins the region it touches most, and a piece of at
    /// least `min_pixels` that touches none is glass of its own (the next free id, no
    /// detection). A `glass` map of another size is ignored.
    pub fn add_glass(&mut self, glass: &LabelMap, min_pixels: usize) {
        let size = self.instances.size();
        if glass.size() != size {
            return;
        }
        let (w, h) = (size.width, size.height);
        let mut maps = self
            .reconstruction
            .take()
            .unwrap_or_else(|| ReconstructionMaps {
                instances: self.instances.clone(),
                affordance: self.affordance.clone(),
            });
        let mut next_id = maps.instances.as_slice().iter().copied().max().unwrap_or(0);
        let free = |p: usize, inst: &LabelMap| glass.as_slice()[p] != 0 && inst.as_slice()[p] == 0;
        let mut seen = vec![false; size.area()];
        let mut piece = Vec::new();
        for start in 0..size.area() {
            if seen[start] || !free(start, &maps.instances) {
                continue;
            }
            // Flood one piece, counting the region pixels it touches per id.
            piece.clear();
            let mut touches = [0usize; 256];
            seen[start] = true;
            let mut stack = vec![start];
            while let Some(p) = stack.pop() {
                piece.push(p);
                let (x, y) = (p % w, p / w);
                let neighbours = [
                    (x > 0).then(|| p - 1),
                    (x + 1 < w).then(|| p + 1),
                    (y > 0).then(|| p - w),
                    (y + 1 < h).then(|| p + w),
                ];
                for q in neighbours.into_iter().flatten() {
                    let id = maps.instances.as_slice()[q];
                    if id != 0 {
                        touches[id as usize] += 1;
                    } else if !seen[q] && free(q, &maps.instances) {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
            let best = (1..256).max_by_key(|&k| (touches[k], std::cmp::Reverse(k)));
            let id = match best {
                Some(k) if touches[k] > 0 => k as u8,
                _ if piece.len() >= min_pixels.max(1) && next_id < 255 => {
                    next_id += 1;
                    next_id
                }
                _ => continue,
            };
            for &p in &piece {
                maps.instances.as_mut_slice()[p] = id;
            }
        }
        self.reconstruction = Some(maps);
    }

    /// The instance and affordance maps the reconstruction reads:
    /// [`Objects::reconstruction`]'s when set, else the objects' own.
    pub fn reconstruction_maps(&self) -> (&LabelMap, &LabelMap) {
        match &self.reconstruction {
            Some(r) => (&r.instances, &r.affordance),
            None => (&self.instances, &self.affordance),
        }
    }

    /// The transparent mask: 1 on every object pixel.
    pub fn transparent_mask(&self) -> LabelMap {
        self.instances.map(|k| [u8::from(k[0] != 0)])
    }
}

/// The regions (or masks) of the kept candidates (`id_of[i] != 0`, candidates sorted by
/// descending score) painted in ascending score, as [`Objects::from_candidates`] paints
/// the masks.
fn paint_regions(candidates: &[Candidate], id_of: &[u8], size: ImageSize) -> ReconstructionMaps {
    let mut instances = LabelMap::filled(size, 0);
    let mut affordance = LabelMap::filled(size, 0);
    for (c, &id) in candidates.iter().zip(id_of).rev() {
        if id == 0 {
            continue;
        }
        let region = c.region.as_ref().unwrap_or(&c.mask);
        for (p, &a) in region.as_slice().iter().enumerate() {
            if a != 0 {
                instances.as_mut_slice()[p] = id;
                affordance.as_mut_slice()[p] = a;
            }
        }
    }
    ReconstructionMaps {
        instances,
        affordance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(size: ImageSize, cells: &[(usize, u8)]) -> LabelMap {
        let mut m = LabelMap::filled(size, 0);
        for &(p, a) in cells {
            m.as_mut_slice()[p] = a;
        }
        m
    }

    fn cand(score: f32, m: LabelMap) -> Candidate {
        Candidate {
            box_xyxy: [0.0, 0.0, 1.0, 1.0],
            score,
            class_id: Some(1),
            affordance_scores: None,
            mask: m,
            region: None,
        }
    }

    #[test]
    fn test_the_more_confident_object_wins_and_ids_follow_score() {
        let size = ImageSize::new(4, 1);
        let low = cand(0.6, mask(size, &[(0, 2), (1, 2), (2, 2)]));
        let high = cand(0.9, mask(size, &[(2, 1), (3, 3)]));
        let o = Objects::from_candidates(vec![low, high], size, 1);
        assert_eq!(o.instances.as_slice(), [2, 2, 1, 1]);
        assert_eq!(o.affordance.as_slice(), [2, 2, 1, 3]);
        assert_eq!(o.detections[0].instance_id, 1);
        assert_eq!(o.detections[0].score, 0.9);
        assert_eq!(
            o.detections[0].affordances,
            [Affordance::Contain, Affordance::Support]
        );
        assert_eq!(o.detections[1].pixels, 2);
    }

    #[test]
    fn test_hidden_objects_are_dropped_and_ids_stay_contiguous() {
        let size = ImageSize::new(4, 1);
        let a = cand(0.9, mask(size, &[(0, 2), (1, 2)]));
        let hidden = cand(0.8, mask(size, &[(0, 2)]));
        let c = cand(0.7, mask(size, &[(3, 3)]));
        let o = Objects::from_candidates(vec![c, hidden, a], size, 1);
        assert_eq!(o.instances.as_slice(), [1, 1, 0, 2]);
        assert_eq!(o.detections.len(), 2);
        // Below the pixel floor the object disappears from both maps.
        let o = Objects::from_candidates(
            vec![
                cand(0.9, mask(size, &[(0, 2), (1, 2)])),
                cand(0.5, mask(size, &[(3, 3)])),
            ],
            size,
            2,
        );
        assert_eq!(o.instances.as_slice(), [1, 1, 0, 0]);
        assert_eq!(o.affordance.as_slice(), [2, 2, 0, 0]);
    }

    #[test]
    fn test_glass_joins_the_object_it_touches_or_stands_alone() {
        // 8x1: object 1 at x = 1; glass at x = 0..=2 (touching it) and 4..=6 (apart).
        let size = ImageSize::new(8, 1);
        let mut o = Objects::from_candidates(vec![cand(0.9, mask(size, &[(1, 2)]))], size, 1);
        let glass = mask(size, &[(0, 1), (1, 1), (2, 1), (4, 1), (5, 1), (6, 1)]);
        o.add_glass(&glass, 3);
        let (inst, aff) = o.reconstruction_maps();
        assert_eq!(inst.as_slice(), [1, 1, 1, 0, 2, 2, 2, 0]);
        // Glass carries no affordance; the objects' own maps do not change.
        assert_eq!(aff.as_slice(), [0, 2, 0, 0, 0, 0, 0, 0]);
        assert_eq!(o.instances.as_slice(), [0, 1, 0, 0, 0, 0, 0, 0]);
        assert_eq!(o.detections.len(), 1);
        // Below `min_pixels` a piece that touches no object is left out.
        let mut o = Objects::from_candidates(vec![cand(0.9, mask(size, &[(1, 2)]))], size, 1);
        o.add_glass(&glass, 4);
        assert_eq!(
            o.reconstruction_maps().0.as_slice(),
            [1, 1, 1, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn test_from_labels_boxes_are_the_masks_bounds() {
        let size = ImageSize::new(5, 3);
        let mut inst = LabelMap::filled(size, 0);
        inst.set(1, 1, 3);
        inst.set(2, 3, 3);
        let aff = inst.map(|k| [if k[0] != 0 { 2 } else { 0 }]);
        let o = Objects::from_labels(inst, aff);
        assert_eq!(o.detections.len(), 1);
        assert_eq!(o.detections[0].instance_id, 3);
        assert_eq!(o.detections[0].box_xyxy, [1.0, 1.0, 4.0, 3.0]);
        assert_eq!(o.detections[0].affordances, [Affordance::WrapGrasp]);
        assert_eq!(
            o.transparent_mask()
                .as_slice()
                .iter()
                .filter(|&&m| m == 1)
                .count(),
            2
        );
    }
}
