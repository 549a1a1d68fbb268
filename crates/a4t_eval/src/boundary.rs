//! Per-class intersection over union of boundary label maps (DESIGN.md "Metrics";
//! ClearGrasp's boundary ids: 0 background, 1 occlusion boundary, 2 contact edge).
//!
//! IoU_c = |P_c ∩ G_c| / |P_c ∪ G_c| with P_c = {pred == c}, G_c = {gt == c}. The
//! accumulator pools intersections and unions over the whole dataset before dividing (the
//! PASCAL VOC convention, Everingham et al., IJCV 2010), so thin classes on images where
//! they barely occur do not dominate; per-image values are available too.

use crate::EvalError;
use crate::error::check_size;
use a4t_core::labels::{Boundary, BoundaryDecision};
use a4t_core::{Image, LabelMap};
use serde::{Deserialize, Serialize};

/// The boundary classes in id order.
pub const BOUNDARY_CLASSES: [Boundary; 3] =
    [Boundary::Background, Boundary::Occlusion, Boundary::Contact];

/// Intersection and union pixel counts per class id 0, 1, 2 of one image; pixels where
/// `ignore` (if given) ≠ 0 are skipped.
pub fn boundary_counts(
    pred: &LabelMap,
    gt: &LabelMap,
    ignore: Option<&LabelMap>,
) -> Result<[(u64, u64); 3], EvalError> {
    check_size("predicted boundaries", gt.size(), pred.size())?;
    if let Some(m) = ignore {
        check_size("ignore mask", gt.size(), m.size())?;
    }
    let mut out = [(0u64, 0u64); 3];
    for (i, (&p, &g)) in pred.as_slice().iter().zip(gt.as_slice()).enumerate() {
        if ignore.is_some_and(|m| m.as_slice()[i] != 0) {
            continue;
        }
        for (c, slot) in out.iter_mut().enumerate() {
            let (pc, gc) = (p as usize == c, g as usize == c);
            slot.0 += (pc && gc) as u64;
            slot.1 += (pc || gc) as u64;
        }
    }
    Ok(out)
}

/// IoU of each class id 0, 1, 2 on one image; `None` where the class is in neither map.
pub fn boundary_iou(pred: &LabelMap, gt: &LabelMap) -> Result<[Option<f64>; 3], EvalError> {
    Ok(boundary_counts(pred, gt, None)?.map(|(i, u)| (u > 0).then(|| i as f64 / u as f64)))
}

/// Pools [`boundary_counts`] over images.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundaryIouAccumulator {
    intersection: [u64; 3],
    union: [u64; 3],
}

impl BoundaryIouAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one image.
    pub fn add_image(
        &mut self,
        pred: &LabelMap,
        gt: &LabelMap,
        ignore: Option<&LabelMap>,
    ) -> Result<(), EvalError> {
        for (c, (i, u)) in boundary_counts(pred, gt, ignore)?.into_iter().enumerate() {
            self.intersection[c] += i;
            self.union[c] += u;
        }
        Ok(())
    }

    /// Dataset IoU of `class`; `None` if it never occurred in either map.
    pub fn iou(&self, class: Boundary) -> Option<f64> {
        let c = class as usize;
        (self.union[c] > 0).then(|| self.intersection[c] as f64 / self.union[c] as f64)
    }

    /// Mean IoU over the two boundary classes (occlusion, contact) that occurred.
    pub fn mean_boundary_iou(&self) -> Option<f64> {
        let v: Vec<f64> = [Boundary::Occlusion, Boundary::Contact]
            .iter()
            .filter_map(|&c| self.iou(c))
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// The pooled per-class IoU of the labels [`a4t_core::labels::boundary_label`] gives at every pair of log
/// offsets (b_occlusion, b_contact) on a grid, from the network's probabilities: what
/// `a4t calibrate boundaries` chooses the offsets by. One pass over the images scores the
/// whole grid (counts per grid point: predicted and intersected pixels per class).
#[derive(Debug, Clone)]
pub struct OffsetSweep {
    grid: Vec<f32>,
    /// The decision at each grid point (index i·n + j).
    decisions: Vec<BoundaryDecision>,
    /// e^(largest offset): a background pixel whose boundary probabilities stay below
    /// P_background even multiplied by it is background at every grid point.
    max_gain: f32,
    /// Per grid point (index i·n + j for offsets (grid[i], grid[j])): |P_c|, |P_c ∩ G_c|.
    predicted: Vec<[u64; 3]>,
    intersected: Vec<[u64; 3]>,
    /// |G_c| pooled.
    truth: [u64; 3],
    /// Pixels labelled background with truth background at every grid point (skipped in
    /// the inner loop: most of a frame).
    always_background: u64,
}

/// One grid point of an [`OffsetSweep`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetScore {
    /// (b_occlusion, b_contact).
    pub log_offsets: [f32; 2],
    /// Pooled IoU of background, occlusion, contact (0 where a class is in neither map).
    pub iou: [f64; 3],
}

impl OffsetScore {
    /// Mean IoU of the two boundary classes, the figure the offsets are chosen by.
    pub fn mean_boundary_iou(&self) -> f64 {
        (self.iou[1] + self.iou[2]) / 2.0
    }
}

impl OffsetSweep {
    /// A sweep over `grid` × `grid` (each offset's candidate values, finite).
    pub fn new(grid: Vec<f32>) -> Self {
        let n = grid.len();
        let decisions = (0..n * n)
            .map(|k| BoundaryDecision::new([grid[k / n], grid[k % n]]))
            .collect();
        let max_gain = grid.iter().fold(f32::NEG_INFINITY, |m, &b| m.max(b)).exp();
        Self {
            grid,
            decisions,
            max_gain,
            predicted: vec![[0; 3]; n * n],
            intersected: vec![[0; 3]; n * n],
            truth: [0; 3],
            always_background: 0,
        }
    }

    /// Adds one image: the network's probabilities and the true labels.
    pub fn add_image(
        &mut self,
        probabilities: &Image<f32, 3>,
        gt: &LabelMap,
    ) -> Result<(), EvalError> {
        check_size("boundary probabilities", gt.size(), probabilities.size())?;
        let max_gain = self.max_gain;
        for (p, &g) in probabilities.as_slice().chunks_exact(3).zip(gt.as_slice()) {
            let g = (g as usize).min(2);
            self.truth[g] += 1;
            if g == 0 && p[1] * max_gain <= p[0] && p[2] * max_gain <= p[0] {
                self.always_background += 1;
                continue;
            }
            let p = [p[0], p[1], p[2]];
            for (k, decision) in self.decisions.iter().enumerate() {
                let c = decision.label(p) as usize;
                self.predicted[k][c] += 1;
                self.intersected[k][c] += (c == g) as u64;
            }
        }
        Ok(())
    }

    /// Every grid point's score, offsets in grid order (b_occlusion outer).
    pub fn scores(&self) -> Vec<OffsetScore> {
        let n = self.grid.len();
        (0..n * n)
            .map(|k| {
                let mut predicted = self.predicted[k];
                let mut intersected = self.intersected[k];
                predicted[0] += self.always_background;
                intersected[0] += self.always_background;
                let iou = std::array::from_fn(|c| {
                    let union = predicted[c] + self.truth[c] - intersected[c];
                    if union == 0 {
                        0.0
                    } else {
                        intersected[c] as f64 / union as f64
                    }
                });
                OffsetScore {
                    log_offsets: [self.grid[k / n], self.grid[k % n]],
                    iou,
                }
            })
            .collect()
    }

    /// The grid point of the highest mean boundary IoU (the first of ties, so offsets
    /// nearer the grid's start win); `None` for an empty grid.
    pub fn best(&self) -> Option<OffsetScore> {
        self.scores().into_iter().fold(None, |best, s| match best {
            Some(b) if b.mean_boundary_iou() >= s.mean_boundary_iou() => Some(b),
            _ => Some(s),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;
    use a4t_core::labels::boundary_label;

    fn map(v: Vec<u8>) -> LabelMap {
        LabelMap::try_new(ImageSize::new(v.len(), 1), v).unwrap()
    }

    #[test]
    fn test_hand_computed_iou() {
        // pred: 0 1 1 2 0 0 ; gt: 0 1 2 2 2 0
        // class 0: ∩ {0,5} = 2, ∪ {0,4,5} = 3 → 2/3
        // class 1: ∩ {1} = 1, ∪ {1,2} = 2 → 1/2
        // class 2: ∩ {3} = 1, ∪ {2,3,4} = 3 → 1/3
        let p = map(vec![0, 1, 1, 2, 0, 0]);
        let g = map(vec![0, 1, 2, 2, 2, 0]);
        let iou = boundary_iou(&p, &g).unwrap();
        assert_eq!(iou, [Some(2.0 / 3.0), Some(0.5), Some(1.0 / 3.0)]);
        let none = boundary_iou(&map(vec![0, 0]), &map(vec![0, 0])).unwrap();
        assert_eq!(none, [Some(1.0), None, None]);
    }

    #[test]
    fn test_accumulator_pools_counts() {
        // Image A: occlusion ∩ 1, ∪ 2. Image B: occlusion ∩ 3, ∪ 3. Pooled 4/5 (not the
        // per-image mean 0.75). Pixel 2 of B ignored.
        let mut acc = BoundaryIouAccumulator::new();
        acc.add_image(&map(vec![1, 1, 0]), &map(vec![1, 0, 0]), None)
            .unwrap();
        let ignore = map(vec![0, 0, 0, 1]);
        acc.add_image(
            &map(vec![1, 1, 1, 2]),
            &map(vec![1, 1, 1, 0]),
            Some(&ignore),
        )
        .unwrap();
        assert_eq!(acc.iou(Boundary::Occlusion), Some(0.8));
        assert_eq!(acc.iou(Boundary::Contact), None);
        assert_eq!(acc.mean_boundary_iou(), Some(0.8));
        assert!(boundary_iou(&map(vec![0]), &map(vec![0, 0])).is_err());
    }

    #[test]
    fn test_offset_sweep_matches_the_accumulator() {
        // Five pixels' probabilities and truth; every grid point's IoU must equal the
        // accumulator's on the labels boundary_label gives there (an independent count).
        let probs = vec![
            0.9, 0.05, 0.05, // background, clear
            0.5, 0.4, 0.1, // background, near occlusion
            0.3, 0.3, 0.4, // contact
            0.6, 0.1, 0.3, // contact (true), under-predicted
            0.2, 0.7, 0.1, // occlusion
        ];
        let probs = Image::<f32, 3>::try_new(ImageSize::new(5, 1), probs).unwrap();
        let gt = map(vec![0, 1, 2, 2, 1]);
        let grid = vec![-1.0, 0.0, 0.7, 1.5];
        let mut sweep = OffsetSweep::new(grid.clone());
        sweep.add_image(&probs, &gt).unwrap();
        let scores = sweep.scores();
        assert_eq!(scores.len(), 16);
        for s in &scores {
            let labels = probs.map(|p| [boundary_label([p[0], p[1], p[2]], s.log_offsets)]);
            let mut acc = BoundaryIouAccumulator::new();
            acc.add_image(&labels, &gt, None).unwrap();
            for (c, class) in BOUNDARY_CLASSES.iter().enumerate() {
                assert_eq!(s.iou[c], acc.iou(*class).unwrap_or(0.0), "{s:?} class {c}");
            }
        }
        // At (0, 0) the plain argmax: labels 0 0 2 0 1 → occlusion 1/2, contact 1/2.
        let plain = scores.iter().find(|s| s.log_offsets == [0.0, 0.0]).unwrap();
        assert_eq!(plain.iou[1], 0.5);
        assert_eq!(plain.iou[2], 0.5);
        // Raising contact by 0.7 (×2.01) labels pixel 3 contact (0.6 vs 0.603): contact 1.
        let best = sweep.best().unwrap();
        assert_eq!(best.iou[2], 1.0);
        assert!(best.mean_boundary_iou() > plain.mean_boundary_iou());
        assert!(sweep.add_image(&probs, &map(vec![0, 0])).is_err());
    }
}
