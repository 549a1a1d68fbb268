//! The crate's error: what can go wrong when completing depth.
//!
//! [`SolveError`] is an alias kept for the solver API; it is the same enum. Other modules
//! of this crate add their own variants here (one enum per crate).

/// What went wrong in depth reconstruction.
#[derive(Debug, thiserror::Error)]
pub enum DepthError {
    /// Two inputs that must have the same size do not (expected: the observed depth's).
    #[error(transparent)]
    SizeMismatch(#[from] a4t_core::SizeMismatch),
    /// Intrinsics that cannot describe a camera (zero/negative/non-finite focal length, …).
    #[error("invalid intrinsics: {reason}")]
    InvalidIntrinsics {
        /// Why.
        reason: String,
    },
    /// A parameter out of range (negative or non-finite weight, …).
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParams {
        /// The parameter's field name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        reason: &'static str,
    },
    /// A per-pixel input value that has no meaning (e.g. a NaN or negative boundary weight).
    #[error("invalid {what} at pixel (y={y}, x={x}): {value}")]
    InvalidPixel {
        /// Which input.
        what: &'static str,
        /// Row.
        y: usize,
        /// Column.
        x: usize,
        /// The offending value.
        value: f32,
    },
    /// Nothing anchors the depth: no pixel of the system has an observation (or, in masked
    /// mode, neither the masked pixels nor their reliable neighbours do). The energy is then
    /// minimised by D = 0, which is not an answer.
    #[error(
        "no depth observation anchors the {unknowns} unknown pixel(s) of the {width}x{height} image"
    )]
    NoObservations {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
        /// Unknowns in the system.
        unknowns: usize,
    },
    /// The normal equations are singular: the first unknown whose pivot failed is named.
    #[error(
        "singular system: the depth at pixel (y={y}, x={x}) is not determined by any term ({reason})"
    )]
    Singular {
        /// Row of the pixel.
        y: usize,
        /// Column of the pixel.
        x: usize,
        /// What the factorisation reported.
        reason: String,
    },
    /// Regions of unknowns not anchored by any observation, when the params ask to fail on them.
    #[error(
        "{regions} region(s), {pixels} pixel(s) in all, are not anchored by any observation (largest: {largest_pixels} px around (y={y}, x={x})); their depth would drift towards 0"
    )]
    PoorlyAnchored {
        /// Number of regions.
        regions: usize,
        /// Pixels in all regions.
        pixels: usize,
        /// Pixels in the largest region.
        largest_pixels: usize,
        /// A pixel of the largest region (row).
        y: usize,
        /// A pixel of the largest region (column).
        x: usize,
    },
    /// The solve produced a non-finite value (a numerical breakdown); nothing is returned.
    #[error("numerical failure: non-finite depth at pixel (y={y}, x={x})")]
    NonFinite {
        /// Row.
        y: usize,
        /// Column.
        x: usize,
    },
    /// The sparse factorisation ran out of memory or failed for another reason.
    #[error("sparse factorisation failed: {reason}")]
    Factorization {
        /// What faer reported.
        reason: String,
    },
    /// The multi-step reconstruction cannot work on this object (empty instance mask,
    /// no step could solve any of its pixels, …).
    #[error("object {instance_id}: {reason}")]
    Object {
        /// The instance id in the frame.
        instance_id: u8,
        /// What is wrong.
        reason: String,
    },
    /// Reading or writing a file (drop-in mode).
    #[error(transparent)]
    Io(#[from] a4t_io::IoError),
    /// Bad drop-in arguments (depth2depth's command line).
    #[error("depth2depth arguments: {reason}")]
    Arguments {
        /// What is wrong.
        reason: String,
    },
}

/// The solver's error type (the crate's [`DepthError`]).
pub type SolveError = DepthError;
