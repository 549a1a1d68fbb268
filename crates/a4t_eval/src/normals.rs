//! Angular error of surface normals: mean and median angle (degrees) and the % of pixels
//! within 11.25°, 22.5° and 30° (the metrics of Fouhey, Gupta, Hebert, "Data-Driven 3D
//! Primitives for Single Image Understanding", ICCV 2013, used by ClearGrasp, Sajjan et al.,
//! ICRA 2020, Table I, and by DESIGN.md "Metrics").
//!
//! Evaluated pixels: mask ≠ 0 (or every pixel without a mask) where the ground-truth
//! normal is valid ([`a4t_core::normals::is_valid_normal`]: finite, unit length). The
//! prediction is normalised first; a zero-length or non-finite prediction has no direction
//! and scores 90° (as ClearGrasp's `F.normalize` + `acos(clamp(dot))` gives for a zero
//! vector). Angles use `atan2(|a × b|, a · b)`, accurate near 0° where `acos` is not.
//! Per image, then averaged over images (also the median, as ClearGrasp does).

use crate::EvalError;
use crate::error::check_size;
use a4t_core::normals::is_valid_normal;
use a4t_core::{LabelMap, NormalMap};
use serde::{Deserialize, Serialize};

/// Angle thresholds, degrees.
pub const ANGLE_THRESHOLDS_DEG: [f64; 3] = [11.25, 22.5, 30.0];

/// Angular-error metrics of one image (or their mean over images).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AngularMetrics {
    /// Mean angle, degrees.
    pub mean_deg: f64,
    /// Median angle, degrees (mean of the two middle values for an even count).
    pub median_deg: f64,
    /// % of pixels with angle < 11.25°.
    pub within_11_25_pct: f64,
    /// % of pixels with angle < 22.5°.
    pub within_22_5_pct: f64,
    /// % of pixels with angle < 30°.
    pub within_30_pct: f64,
    /// Evaluated pixels (summed over images for a mean).
    pub num_pixels: usize,
}

/// Angle between `a` and `b` in degrees; 90° when either has no direction.
pub fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
    let a = a.map(f64::from);
    let b = b.map(f64::from);
    if a.iter().chain(&b).any(|v| !v.is_finite()) {
        return 90.0;
    }
    let c = a4t_core::pose::cross(a, b);
    let s = a4t_core::pose::norm(c);
    let d = a4t_core::pose::dot(a, b);
    if a4t_core::pose::norm(a) == 0.0 || a4t_core::pose::norm(b) == 0.0 {
        return 90.0;
    }
    s.atan2(d).to_degrees()
}

impl AngularMetrics {
    /// Metrics on the pixels where `mask` (if given) ≠ 0 and `gt` is valid; `Ok(None)` if
    /// there are none, an error if sizes differ. Both maps in the same convention.
    pub fn compute(
        pred: &NormalMap,
        gt: &NormalMap,
        mask: Option<&LabelMap>,
    ) -> Result<Option<Self>, EvalError> {
        check_size("predicted normals", gt.size(), pred.size())?;
        if let Some(m) = mask {
            check_size("mask", gt.size(), m.size())?;
        }
        let mut angles = Vec::new();
        for i in 0..gt.size().area() {
            if mask.is_some_and(|m| m.as_slice()[i] == 0) {
                continue;
            }
            let (y, x) = (i / gt.width(), i % gt.width());
            let g = gt.at(y, x);
            if !is_valid_normal(g) {
                continue;
            }
            angles.push(angle_deg(pred.at(y, x), g));
        }
        Ok(Self::from_angles(&mut angles))
    }

    /// Metrics of a list of angles (degrees; reordered); `None` if empty.
    pub fn from_angles(angles: &mut [f64]) -> Option<Self> {
        if angles.is_empty() {
            return None;
        }
        let n = angles.len();
        let nf = n as f64;
        angles.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            angles[n / 2]
        } else {
            0.5 * (angles[n / 2 - 1] + angles[n / 2])
        };
        let pct = |t: f64| 100.0 * angles.iter().filter(|&&a| a < t).count() as f64 / nf;
        Some(Self {
            mean_deg: angles.iter().sum::<f64>() / nf,
            median_deg: median,
            within_11_25_pct: pct(ANGLE_THRESHOLDS_DEG[0]),
            within_22_5_pct: pct(ANGLE_THRESHOLDS_DEG[1]),
            within_30_pct: pct(ANGLE_THRESHOLDS_DEG[2]),
            num_pixels: n,
        })
    }

    /// The five values in table order: mean, median, <11.25°, <22.5°, <30°.
    pub fn values(&self) -> [f64; 5] {
        [
            self.mean_deg,
            self.median_deg,
            self.within_11_25_pct,
            self.within_22_5_pct,
            self.within_30_pct,
        ]
    }
}

/// Averages per-image [`AngularMetrics`] over images (each image counts once).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AngularAccumulator {
    per_image: Vec<AngularMetrics>,
}

impl AngularAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates one image; images without evaluated pixels are skipped.
    pub fn add_image(
        &mut self,
        pred: &NormalMap,
        gt: &NormalMap,
        mask: Option<&LabelMap>,
    ) -> Result<(), EvalError> {
        if let Some(m) = AngularMetrics::compute(pred, gt, mask)? {
            self.per_image.push(m);
        }
        Ok(())
    }

    /// Adds the images of `other` (e.g. one frame's, already scored for its own row).
    pub fn merge(&mut self, other: &AngularAccumulator) {
        self.per_image.extend_from_slice(&other.per_image);
    }

    /// Images that contributed.
    pub fn num_images(&self) -> usize {
        self.per_image.len()
    }

    /// Mean of every field over the images; `None` if there were none.
    pub fn mean(&self) -> Option<AngularMetrics> {
        if self.per_image.is_empty() {
            return None;
        }
        let k = self.per_image.len() as f64;
        let avg = |f: fn(&AngularMetrics) -> f64| self.per_image.iter().map(f).sum::<f64>() / k;
        Some(AngularMetrics {
            mean_deg: avg(|m| m.mean_deg),
            median_deg: avg(|m| m.median_deg),
            within_11_25_pct: avg(|m| m.within_11_25_pct),
            within_22_5_pct: avg(|m| m.within_22_5_pct),
            within_30_pct: avg(|m| m.within_30_pct),
            num_pixels: self.per_image.iter().map(|m| m.num_pixels).sum(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    fn rot_x(deg: f64) -> [f32; 3] {
        // (0, 0, −1) rotated about x by `deg`: the angle to (0, 0, −1) is `deg`.
        let r = deg.to_radians();
        [0.0, r.sin() as f32, -r.cos() as f32]
    }

    #[test]
    fn test_hand_computed_angles() {
        // Angles 0°, 10°, 20°, 45°, and one zero-length prediction (90°); one pixel masked
        // out and one invalid ground truth. Mean = 165/5 = 33, median = 20,
        // <11.25°: 2/5, <22.5°: 3/5, <30°: 3/5.
        let size = ImageSize::new(7, 1);
        let g = [0.0, 0.0, -1.0f32];
        let pred = NormalMap::try_new(
            size,
            [
                rot_x(0.0),
                rot_x(10.0),
                rot_x(20.0),
                rot_x(45.0),
                [0.0; 3],
                rot_x(1.0),
                rot_x(2.0),
            ]
            .concat(),
        )
        .unwrap();
        let gt = NormalMap::try_new(size, [g, g, g, g, g, g, [-1.0, -1.0, -1.0]].concat()).unwrap();
        let mask = LabelMap::try_new(size, vec![1, 1, 1, 1, 1, 0, 1]).unwrap();
        let m = AngularMetrics::compute(&pred, &gt, Some(&mask))
            .unwrap()
            .unwrap();
        assert_eq!(m.num_pixels, 5);
        assert!((m.mean_deg - 33.0).abs() < 1e-5, "{m:?}");
        assert!((m.median_deg - 20.0).abs() < 1e-5);
        assert_eq!(
            (m.within_11_25_pct, m.within_22_5_pct, m.within_30_pct),
            (40.0, 60.0, 60.0)
        );
        // Without the mask, pixel 5 (1°) joins: 6 pixels, median (10 + 20)/2 = 15.
        let all = AngularMetrics::compute(&pred, &gt, None).unwrap().unwrap();
        assert_eq!(all.num_pixels, 6);
        assert!((all.median_deg - 15.0).abs() < 1e-5);
    }

    #[test]
    fn test_angle_is_scale_free_and_accurate_near_zero() {
        assert!((angle_deg([0.0, 0.0, 2.0], [0.0, 3.0, 3.0]) - 45.0).abs() < 1e-12);
        let tiny = angle_deg([0.0, 0.0, 1.0], [1e-6, 0.0, 1.0]);
        assert!((tiny - 1e-6f64.to_degrees()).abs() < 1e-9, "{tiny}");
        assert_eq!(angle_deg([f32::NAN, 0.0, 1.0], [0.0, 0.0, 1.0]), 90.0);
        assert!((angle_deg([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]) - 180.0).abs() < 1e-12);
    }

    #[test]
    fn test_accumulator_averages_images() {
        let size = ImageSize::new(1, 1);
        let g = NormalMap::try_new(size, vec![0.0, 0.0, -1.0]).unwrap();
        let a = NormalMap::try_new(size, rot_x(10.0).to_vec()).unwrap();
        let b = NormalMap::try_new(size, rot_x(30.0).to_vec()).unwrap();
        let mut acc = AngularAccumulator::new();
        acc.add_image(&a, &g, None).unwrap();
        acc.add_image(&b, &g, None).unwrap();
        let m = acc.mean().unwrap();
        assert!((m.mean_deg - 20.0).abs() < 1e-5);
        assert_eq!(m.within_11_25_pct, 50.0);
        assert!(
            AngularMetrics::compute(&a, &g, Some(&LabelMap::filled(size, 0)))
                .unwrap()
                .is_none()
        );
        let wrong = NormalMap::filled(ImageSize::new(2, 1), 0.0);
        assert!(AngularMetrics::compute(&wrong, &g, None).is_err());
    }
}
