//! The pipeline's error: the lower layers' errors wrapped, never turned into text.

/// What can go wrong running the pipeline on a frame.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The frame's images disagree with each other or with the intrinsics.
    #[error(transparent)]
    Core(#[from] a4t_core::CoreError),
    /// The reconstruction failed for the whole frame (per-object failures are reported
    /// in the result, not here).
    #[error(transparent)]
    Depth(#[from] a4t_depth::DepthError),
    /// A file (weights, dataset) could not be read.
    #[error(transparent)]
    Io(#[from] a4t_io::IoError),
    /// A metric could not be computed (sizes of prediction and ground truth differ).
    #[error(transparent)]
    Eval(#[from] a4t_eval::EvalError),
    /// The manipulation proposals could not be computed for the frame (per-object
    /// refusals are reasons in the result, not errors).
    #[error(transparent)]
    Manip(#[from] a4t_manip::ManipError),
    /// A network failed to load or run.
    #[cfg(feature = "nets")]
    #[error(transparent)]
    Nets(#[from] a4t_nets::NetsError),
    /// Oracle perception was asked for ground truth the frame does not have.
    #[error("oracle perception needs the ground-truth {what}, which this frame does not have")]
    MissingTruth {
        /// Which ground truth.
        what: &'static str,
    },
    /// A perception output does not have the frame's size.
    #[error(transparent)]
    SizeMismatch(#[from] a4t_core::SizeMismatch),
    /// Frame scores (of a shard being merged) do not fit the evaluation.
    #[error("frame scores do not fit the evaluation: {reason}")]
    Scores {
        /// What does not fit.
        reason: String,
    },
}
