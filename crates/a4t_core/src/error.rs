//! Errors of the core types.

/// What went wrong when building or combining core types.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CoreError {
    /// A pixel buffer's length does not match `width * height * channels`.
    #[error(
        "buffer holds {actual} values, but a {width}x{height} image with {channels} channel(s) needs {expected}"
    )]
    BufferLength {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Channels per pixel.
        channels: usize,
        /// Values required.
        expected: usize,
        /// Values given.
        actual: usize,
    },
    /// Two images that must have the same size do not.
    #[error(
        "size mismatch: {what} is {actual_width}x{actual_height}, expected {expected_width}x{expected_height}"
    )]
    SizeMismatch {
        /// Which image is off.
        what: String,
        /// Expected width.
        expected_width: usize,
        /// Expected height.
        expected_height: usize,
        /// Actual width.
        actual_width: usize,
        /// Actual height.
        actual_height: usize,
    },
    /// Camera intrinsics that cannot describe a camera (zero or non-finite focal length...).
    #[error("invalid intrinsics: {reason}")]
    InvalidIntrinsics {
        /// Why they are invalid.
        reason: String,
    },
    /// A pose matrix that is not a rigid transform.
    #[error("invalid pose: {reason}")]
    InvalidPose {
        /// Why it is invalid.
        reason: String,
    },
}
