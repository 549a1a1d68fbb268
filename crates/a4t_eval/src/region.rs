//! Intersection over union of a predicted region with a ground-truth mask, both as label
//! maps read as binary (≠ 0 inside): e.g. the union of an AffordanceNet's detection masks
//! against ClearGrasp's transparent-object mask, which says how much of the glass a
//! detector finds at all (issue #15). IoU = |P ∩ G| / |P ∪ G| (Everingham et al., IJCV
//! 2010); the accumulator keeps each image's value and averages over images.

use crate::EvalError;
use crate::error::check_size;
use a4t_core::LabelMap;
use serde::{Deserialize, Serialize};

/// IoU of the non-zero pixels of `pred` and `gt` on one image; `None` where both are empty.
pub fn region_iou(pred: &LabelMap, gt: &LabelMap) -> Result<Option<f64>, EvalError> {
    check_size("predicted region", gt.size(), pred.size())?;
    let (mut inter, mut union) = (0u64, 0u64);
    for (&p, &g) in pred.as_slice().iter().zip(gt.as_slice()) {
        inter += (p != 0 && g != 0) as u64;
        union += (p != 0 || g != 0) as u64;
    }
    Ok((union > 0).then(|| inter as f64 / union as f64))
}

/// Per-image [`region_iou`], averaged over the images where it is defined.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionIouAccumulator {
    per_image: Vec<f64>,
}

impl RegionIouAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Scores one image and returns its IoU (`None`: both maps empty, not counted).
    pub fn add_image(&mut self, pred: &LabelMap, gt: &LabelMap) -> Result<Option<f64>, EvalError> {
        let iou = region_iou(pred, gt)?;
        self.per_image.extend(iou);
        Ok(iou)
    }

    /// Mean over the images; `None` if there were none.
    pub fn mean(&self) -> Option<f64> {
        (!self.per_image.is_empty())
            .then(|| self.per_image.iter().sum::<f64>() / self.per_image.len() as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    #[test]
    fn test_region_iou_counts_by_hand_and_averages_per_image() {
        let s = ImageSize::new(4, 1);
        let gt = LabelMap::try_new(s, vec![255, 255, 0, 0]).unwrap();
        // Labels differ in value but count as inside: |P ∩ G| = 1, |P ∪ G| = 3.
        let pred = LabelMap::try_new(s, vec![0, 2, 1, 0]).unwrap();
        assert_eq!(region_iou(&pred, &gt).unwrap(), Some(1.0 / 3.0));
        let empty = LabelMap::try_new(s, vec![0; 4]).unwrap();
        assert_eq!(region_iou(&empty, &empty).unwrap(), None);
        let mut acc = RegionIouAccumulator::new();
        acc.add_image(&pred, &gt).unwrap();
        acc.add_image(&gt, &gt).unwrap();
        acc.add_image(&empty, &empty).unwrap();
        assert!((acc.mean().unwrap() - (1.0 / 3.0 + 1.0) / 2.0).abs() < 1e-12);
        let small = LabelMap::try_new(ImageSize::new(2, 1), vec![0, 0]).unwrap();
        assert!(region_iou(&small, &gt).is_err());
    }
}
