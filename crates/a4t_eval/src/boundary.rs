//! Per-class intersection over union of boundary label maps (DESIGN.md "Metrics";
//! ClearGrasp's boundary ids: 0 background, 1 occlusion boundary, 2 contact edge).
//!
//! IoU_c = |P_c ∩ G_c| / |P_c ∪ G_c| with P_c = {pred == c}, G_c = {gt == c}. The
//! accumulator pools intersections and unions over the whole dataset before dividing (the
//! PASCAL VOC convention, Everingham et al., IJCV 2010), so thin classes on images where
//! they barely occur do not dominate; per-image values are available too.

use crate::EvalError;
use crate::error::check_size;
use a4t_core::LabelMap;
use a4t_core::labels::Boundary;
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

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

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
}
