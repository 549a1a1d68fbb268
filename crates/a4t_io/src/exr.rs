//! OpenEXR float images: single-channel depth and 3-channel normals.
//! (Implementation by the I/O owner: see the issue #2 work split.)

use crate::IoError;
use a4t_core::{DepthMap, NormalMap};
use std::path::Path;

/// Reads depth in metres from an EXR: the `Y` channel if present, else `R` (ClearGrasp
/// stores depth in R). Non-finite values are kept as read; callers sanitise.
pub fn read_depth(path: &Path) -> Result<DepthMap, IoError> {
    todo!("{}", path.display())
}

/// Reads a 3-channel float EXR (R, G, B) such as ClearGrasp's normals, as stored.
pub fn read_rgb_f32(path: &Path) -> Result<NormalMap, IoError> {
    todo!("{}", path.display())
}

/// Writes depth in metres as a single-channel float32 EXR (channel `Y`), atomically.
pub fn write_depth(path: &Path, depth: &DepthMap) -> Result<(), IoError> {
    todo!("{} {}", path.display(), depth.width())
}

/// Writes a 3-channel float32 EXR (R, G, B), atomically.
pub fn write_rgb_f32(path: &Path, img: &NormalMap) -> Result<(), IoError> {
    todo!("{} {}", path.display(), img.width())
}
