//! Pinhole camera intrinsics (OpenCV convention: pixel centres at integer coordinates,
//! x right, y down, z forward).

use crate::{CoreError, ImageSize};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics for an image of `width` x `height` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels (rows from the top).
    pub cy: f64,
}

/// A number as a person writes it: `1e300`, not three hundred digits.
fn short(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Intrinsics {
    /// Validated intrinsics: focal lengths finite and positive, principal point finite,
    /// size non-zero.
    pub fn try_new(size: ImageSize, fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self, CoreError> {
        let k = Self {
            width: size.width,
            height: size.height,
            fx,
            fy,
            cx,
            cy,
        };
        k.validate()?;
        Ok(k)
    }

    /// Checks the invariants of [`Intrinsics::try_new`] (useful after deserialising): those
    /// of [`Intrinsics::validate_window`], and focal lengths and a principal point that a
    /// whole camera image has.
    pub fn validate(&self) -> Result<(), CoreError> {
        self.validate_window()?;
        let bad = |reason: String| Err(CoreError::InvalidIntrinsics { reason });
        // A pinhole camera's field of view is 2·atan(side / 2f): focal lengths from 0.01 to
        // 1000 image sides span 0.06° to 178°, every lens there is; beyond, the numbers are
        // a unit mistake and the solver's system is singular or meaningless.
        let side = self.width.max(self.height) as f64;
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(0.01 * side..=1000.0 * side).contains(&v) {
                return bad(format!(
                    "{name} = {} px is not a camera's focal length for a {}x{} image (expected {} to {} px)",
                    short(v),
                    self.width,
                    self.height,
                    0.01 * side,
                    1000.0 * side
                ));
            }
        }
        for (name, v, len) in [
            ("cx", self.cx, self.width as f64),
            ("cy", self.cy, self.height as f64),
        ] {
            if !(-len..=2.0 * len).contains(&v) {
                return bad(format!(
                    "{name} = {} px puts the principal point far outside the {}x{} image",
                    short(v),
                    self.width,
                    self.height
                ));
            }
        }
        Ok(())
    }

    /// The checks that hold for a window cut out of a camera image as well (a crop around
    /// one object, whose principal point may lie anywhere outside it, and whose sides say
    /// nothing about the lens): a non-empty size, finite positive focal lengths and a finite
    /// principal point.
    pub fn validate_window(&self) -> Result<(), CoreError> {
        let bad = |reason: String| Err(CoreError::InvalidIntrinsics { reason });
        if self.width == 0 || self.height == 0 {
            return bad(format!(
                "image size {}x{} is empty",
                self.width, self.height
            ));
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} = {v} must be finite and > 0"));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return bad(format!("{name} = {v} must be finite"));
            }
        }
        Ok(())
    }

    /// RealSense D415-like intrinsics: 1280x720 with fx = fy = 920, principal point at the
    /// centre, scaled to `size` (the generator's default camera, issue #2).
    pub fn d415_like(size: ImageSize) -> Self {
        Self {
            width: 1280,
            height: 720,
            fx: 920.0,
            fy: 920.0,
            cx: 640.0,
            cy: 360.0,
        }
        .scaled_to(size)
    }

    /// Image size.
    pub fn size(&self) -> ImageSize {
        ImageSize::new(self.width, self.height)
    }

    /// The same camera at another resolution: fx, cx scale by `W'/W`, fy, cy by `H'/H`.
    /// This is the plain multiplication ClearGrasp uses (fx = 185·W/256, cx = 128·W/256),
    /// so fixtures made with it stay consistent.
    pub fn scaled_to(&self, size: ImageSize) -> Self {
        let sx = size.width as f64 / self.width as f64;
        let sy = size.height as f64 / self.height as f64;
        Self {
            width: size.width,
            height: size.height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
        }
    }

    /// Unit-depth ray through pixel `(u, v)` = column, row: `((u−cx)/fx, (v−cy)/fy, 1)`.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }

    /// The camera-frame point at depth `z` (metres along the optical axis) through `(u, v)`.
    #[inline]
    pub fn unproject(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        let r = self.ray(u, v);
        [r[0] * z, r[1] * z, z]
    }

    /// Pixel coordinates `(u, v)` of a camera-frame point with `z > 0`; `None` behind the camera.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        if p[2].is_nan() || p[2] <= 0.0 {
            return None;
        }
        Some((
            self.fx * p[0] / p[2] + self.cx,
            self.fy * p[1] / p[2] + self.cy,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_scaling_matches_cleargrasp_convention() {
        let k = Intrinsics::try_new(ImageSize::new(256, 144), 185.0, 185.0, 128.0, 72.0).unwrap();
        let k2 = k.scaled_to(ImageSize::new(640, 360));
        assert_eq!((k2.fx, k2.fy, k2.cx, k2.cy), (462.5, 462.5, 320.0, 180.0));
    }

    #[test]
    fn test_project_inverts_unproject() {
        let k = Intrinsics::d415_like(ImageSize::new(640, 360));
        assert_eq!((k.fx, k.cx), (460.0, 320.0));
        let p = k.unproject(100.0, 50.0, 0.7);
        let (u, v) = k.project(p).unwrap();
        assert!((u - 100.0).abs() < 1e-12 && (v - 50.0).abs() < 1e-12);
    }

    #[test]
    fn test_zero_focal_length_rejected() {
        let e = Intrinsics::try_new(ImageSize::new(4, 4), 0.0, 1.0, 0.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("fx"), "{e}");
    }
}
