//! Point clouds from depth maps (for PLY output and manipulation proposals).

use crate::{DepthMap, Intrinsics, NormalMap, RgbImage};

/// Points in the camera frame (metres), with optional per-point colour and normal.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Positions, metres.
    pub points: Vec<[f32; 3]>,
    /// sRGB colours, one per point, if any.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Unit normals, one per point, if any.
    pub normals: Option<Vec<[f32; 3]>>,
}

impl PointCloud {
    /// Back-projects every valid depth pixel (pinhole model, OpenCV frame), taking colour
    /// and normals from the same pixel when given. Sizes must match the intrinsics
    /// (the caller checks; mismatched images panic on indexing).
    pub fn from_depth(
        depth: &DepthMap,
        k: &Intrinsics,
        rgb: Option<&RgbImage>,
        normals: Option<&NormalMap>,
    ) -> Self {
        let mut cloud = PointCloud {
            colors: rgb.map(|_| Vec::new()),
            normals: normals.map(|_| Vec::new()),
            ..Default::default()
        };
        for y in 0..depth.height() {
            for x in 0..depth.width() {
                if !depth.is_valid(y, x) {
                    continue;
                }
                let p = k.unproject(x as f64, y as f64, depth.get(y, x) as f64);
                cloud.points.push([p[0] as f32, p[1] as f32, p[2] as f32]);
                if let (Some(c), Some(img)) = (cloud.colors.as_mut(), rgb) {
                    c.push(img.at(y, x));
                }
                if let (Some(n), Some(img)) = (cloud.normals.as_mut(), normals) {
                    n.push(img.at(y, x));
                }
            }
        }
        cloud
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}
