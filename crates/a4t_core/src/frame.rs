//! An RGB-D frame: colour, depth in metres and the camera that took them.

use crate::{CoreError, DepthMap, Intrinsics, RgbImage};

/// Colour and depth of the same size, with their intrinsics.
#[derive(Debug, Clone)]
pub struct RgbdFrame {
    /// 8-bit colour.
    pub rgb: RgbImage,
    /// Depth in metres, 0 = no measurement (never NaN: see [`RgbdFrame::try_new`]).
    pub depth: DepthMap,
    /// The camera.
    pub intrinsics: Intrinsics,
}

impl RgbdFrame {
    /// Checks that colour, depth and intrinsics agree in size, and replaces non-finite
    /// depth by 0 so that NaN cannot reach a solver.
    pub fn try_new(
        rgb: RgbImage,
        depth: DepthMap,
        intrinsics: Intrinsics,
    ) -> Result<Self, CoreError> {
        intrinsics.validate()?;
        rgb.check_size(intrinsics.size(), "rgb image")?;
        depth.check_size(intrinsics.size(), "depth map")?;
        Ok(Self {
            rgb,
            depth: depth.sanitized(),
            intrinsics,
        })
    }
}
