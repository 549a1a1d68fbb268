//! Errors of the core types, and [`SizeMismatch`], the one size error every crate wraps.

use crate::image::ImageSize;
use std::borrow::Cow;

/// Two images (or an image and the camera it should come from) that must have the same
/// size do not. Every crate's error wraps this one shape (`#[from]`), so a caller matches
/// `what`, `expected` and `actual` the same way whichever layer found it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("size mismatch: {what} is {actual}, expected {expected}")]
pub struct SizeMismatch {
    /// Which input is off.
    pub what: Cow<'static, str>,
    /// The size it must have.
    pub expected: ImageSize,
    /// The size it has.
    pub actual: ImageSize,
}

impl SizeMismatch {
    /// `Ok` when `actual == expected`, else the error naming `what`.
    pub fn check(
        what: impl Into<Cow<'static, str>>,
        expected: ImageSize,
        actual: ImageSize,
    ) -> Result<(), Self> {
        if expected == actual {
            Ok(())
        } else {
            Err(Self {
                what: what.into(),
                expected,
                actual,
            })
        }
    }
}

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
    #[error(transparent)]
    SizeMismatch(#[from] SizeMismatch),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DepthMap, LabelMap};

    #[test]
    fn test_one_size_error_names_the_input_and_both_sizes() {
        let depth = DepthMap::filled(ImageSize::new(4, 3), 1.0);
        let labels = LabelMap::filled(ImageSize::new(4, 2), 0);
        assert_eq!(depth.check_size(ImageSize::new(4, 3), "depth"), Ok(()));
        let e = labels.check_size(depth.size(), "label map").unwrap_err();
        assert_eq!(e.what, "label map");
        assert_eq!((e.expected, e.actual), (depth.size(), labels.size()));
        assert_eq!(
            e.to_string(),
            "size mismatch: label map is 4x2, expected 4x3"
        );
        // Wrapped, not flattened: the core error shows and holds the same.
        let core = CoreError::from(e.clone());
        assert_eq!(core.to_string(), e.to_string());
        assert_eq!(core, CoreError::SizeMismatch(e));
    }
}
