//! The error type of a4t_geom.

/// What went wrong fitting or using geometry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeomError {
    /// Fewer points than the model needs.
    #[error("need at least {needed} points to fit {what}, got {got}")]
    TooFewPoints {
        /// What was being fitted.
        what: &'static str,
        /// Minimum number of points.
        needed: usize,
        /// Number of points given.
        got: usize,
    },
    /// A point has a NaN or infinite coordinate.
    #[error("point {index} is not finite: {point:?}")]
    NonFinitePoint {
        /// Index of the offending point.
        index: usize,
        /// Its coordinates.
        point: [f64; 3],
    },
    /// The points do not determine a plane (coincident or collinear).
    #[error("degenerate input for {what}: {reason}")]
    Degenerate {
        /// What was being fitted.
        what: &'static str,
        /// Why it is degenerate.
        reason: String,
    },
    /// A parameter is out of range (zero normal, non-positive threshold, ...).
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// What is required.
        reason: &'static str,
    },
    /// RANSAC found no model with enough inliers.
    #[error(
        "RANSAC found no {what} with at least {min_inliers} inliers in {iterations} iterations"
    )]
    NoConsensus {
        /// What was being fitted.
        what: &'static str,
        /// Inliers required.
        min_inliers: usize,
        /// Iterations run.
        iterations: usize,
    },
}

/// Fails on the first non-finite point.
pub(crate) fn check_finite(points: &[[f64; 3]]) -> Result<(), GeomError> {
    match points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        Some(index) => Err(GeomError::NonFinitePoint {
            index,
            point: points[index],
        }),
        None => Ok(()),
    }
}
