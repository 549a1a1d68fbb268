//! The owned outcome of a RANSAC run.

/// What RANSAC found.
#[derive(Debug, Clone, PartialEq)]
pub struct RansacResult<M> {
    /// The best model (refitted on its inliers when the config says so); `None` if no
    /// hypothesis reached `min_inliers`.
    pub model: Option<M>,
    /// `inliers[i]` is true when point `i` lies within the threshold of `model`.
    pub inliers: Vec<bool>,
    /// Hypotheses drawn.
    pub iterations: usize,
    /// Number of inliers of `model` (higher is better).
    pub score: usize,
    /// Root mean square residual over the inliers, metres (`NaN`-free: 0 without inliers).
    pub inlier_rms_m: f64,
}

impl<M> RansacResult<M> {
    /// Number of inliers.
    pub fn num_inliers(&self) -> usize {
        self.inliers.iter().filter(|&&b| b).count()
    }

    /// Indices of the inliers.
    pub fn inlier_indices(&self) -> Vec<usize> {
        self.inliers
            .iter()
            .enumerate()
            .filter_map(|(i, &b)| b.then_some(i))
            .collect()
    }
}
