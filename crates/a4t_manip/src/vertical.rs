//! "Vertical" for the paper's "y-axis in the same vertical plane" [A4T, Sec. III-D]: the
//! table's normal when the table plane is known, else the camera's up (−y in the OpenCV
//! frame), which is only approximately vertical on a tilted camera.

use a4t_core::pose::{dot, scale, sub};
use a4t_geom::Plane;
use serde::Serialize;

/// Where "up" came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UpSource {
    /// The table plane's normal (oriented towards the camera's side).
    Table,
    /// The camera's −y axis.
    CameraUp,
}

/// The frame's vertical and, when known, the table it stands on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertical {
    /// Unit up vector, camera frame.
    pub up: [f64; 3],
    /// Where it came from.
    pub source: UpSource,
    /// The table plane, normal `up`.
    pub table: Option<Plane>,
}

impl Vertical {
    /// From the table plane if given (its normal flipped, if needed, to the camera's side:
    /// the camera looks down on the table), else the camera's up.
    pub fn new(table: Option<&Plane>) -> Self {
        match table {
            Some(t) => {
                let t = t.oriented_towards_origin();
                Self {
                    up: t.normal,
                    source: UpSource::Table,
                    table: Some(t),
                }
            }
            None => Self {
                up: [0.0, -1.0, 0.0],
                source: UpSource::CameraUp,
                table: None,
            },
        }
    }

    /// Height of `p` above the table, metres (`None` without a table).
    pub fn height_above_table(&self, p: [f64; 3]) -> Option<f64> {
        self.table.map(|t| t.signed_distance(p))
    }

    /// Coordinate of `p` along up (a height up to a constant).
    pub fn level(&self, p: [f64; 3]) -> f64 {
        dot(self.up, p)
    }

    /// `v` without its vertical component.
    pub fn horizontal(&self, v: [f64; 3]) -> [f64; 3] {
        sub(v, scale(self.up, dot(v, self.up)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_table_normal_oriented_towards_camera() {
        // Table below the camera: y = 0.3 plane (OpenCV y down), normal given pointing down.
        let p = Plane::try_new([0.0, 1.0, 0.0], -0.3).unwrap();
        let v = Vertical::new(Some(&p));
        assert_eq!(v.up, [0.0, -1.0, 0.0]);
        assert!((v.height_above_table([0.0, 0.25, 1.0]).unwrap() - 0.05).abs() < 1e-12);
        assert_eq!(Vertical::new(None).source, UpSource::CameraUp);
        assert_eq!(v.horizontal([1.0, 2.0, 3.0]), [1.0, 0.0, 3.0]);
    }
}
