//! Normal conventions. a4t uses OpenCV-frame normals (x right, y down, z forward) that
//! point towards the camera, so `n_z < 0` for a visible surface. ClearGrasp's files use
//! x right, y up, z towards the camera. This module is the one place that converts.

use crate::NormalMap;

/// ClearGrasp (x right, y up, z towards the camera) → OpenCV frame: `(x, −y, −z)`.
#[inline]
pub fn cleargrasp_to_opencv(n: [f32; 3]) -> [f32; 3] {
    [n[0], -n[1], -n[2]]
}

/// OpenCV frame → ClearGrasp convention; the same flip, it is its own inverse.
#[inline]
pub fn opencv_to_cleargrasp(n: [f32; 3]) -> [f32; 3] {
    [n[0], -n[1], -n[2]]
}

/// Whether a normal is usable: finite and of length within `1e-3` of 1.
#[inline]
pub fn is_valid_normal(n: [f32; 3]) -> bool {
    let l2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    n.iter().all(|v| v.is_finite()) && (l2.sqrt() - 1.0).abs() < 1e-3
}

/// Converts a whole map from ClearGrasp's convention; invalid normals become `(0,0,0)`.
pub fn map_from_cleargrasp(src: &NormalMap) -> NormalMap {
    src.map(|p| {
        let n = [p[0], p[1], p[2]];
        if is_valid_normal(n) {
            cleargrasp_to_opencv(n)
        } else {
            [0.0; 3]
        }
    })
}

/// Converts a whole map to ClearGrasp's convention; invalid normals become `(-1,-1,-1)`
/// as in ClearGrasp's own files.
pub fn map_to_cleargrasp(src: &NormalMap) -> NormalMap {
    src.map(|p| {
        let n = [p[0], p[1], p[2]];
        if is_valid_normal(n) {
            opencv_to_cleargrasp(n)
        } else {
            [-1.0; 3]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_camera_facing_normal_converts() {
        // A wall facing the camera: ClearGrasp +z, OpenCV -z.
        assert_eq!(cleargrasp_to_opencv([0.0, 0.0, 1.0]), [0.0, -0.0, -1.0]);
        assert!(!is_valid_normal([-1.0, -1.0, -1.0]));
        assert!(!is_valid_normal([0.0, 0.0, 0.0]));
    }
}
