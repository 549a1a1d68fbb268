//! RANSAC knobs.

use crate::GeomError;
use serde::{Deserialize, Serialize};

/// RANSAC configuration.
///
/// The defaults are tuned for fitting a rim or table plane to depth-sensor points of
/// containers at 0.3–1.5 m (D4xx-class sensors, depth-completion output): 500 iterations
/// as DESIGN.md's "RANSAC plane fitting" prescribes, and a 5 mm inlier band, a few times
/// the sensor's depth RMS at 1 m (≈ z²·0.08/(f·B) ≈ 3 mm at 640x360, DESIGN.md) while well
/// below a rim's height above the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RansacConfig {
    /// Hypotheses drawn (fixed count; no early exit, so the cost is predictable).
    pub max_iterations: usize,
    /// A point is an inlier when its residual (orthogonal distance, metres) is ≤ this.
    pub inlier_threshold_m: f64,
    /// Fewest inliers a model needs to be accepted.
    pub min_inliers: usize,
    /// Refit the best model on its inliers (least squares, or the median for fixed normal).
    pub refit: bool,
    /// Seed of the sampler: the same seed and input give the same result.
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            inlier_threshold_m: 0.005,
            min_inliers: 3,
            refit: true,
            seed: 0x0A4D_5EED,
        }
    }
}

impl RansacConfig {
    /// Fails on a zero iteration count or a non-positive or non-finite threshold.
    pub fn validate(&self) -> Result<(), GeomError> {
        if self.max_iterations == 0 {
            return Err(GeomError::InvalidParameter {
                name: "max_iterations",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        if !(self.inlier_threshold_m.is_finite() && self.inlier_threshold_m > 0.0) {
            return Err(GeomError::InvalidParameter {
                name: "inlier_threshold_m",
                value: self.inlier_threshold_m.to_string(),
                reason: "must be finite and > 0",
            });
        }
        Ok(())
    }
}
