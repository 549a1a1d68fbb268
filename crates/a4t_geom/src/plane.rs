//! Planes in Hessian normal form `n·p + d = 0` (|n| = 1), metres, camera frame.

use crate::eigen::symmetric_eigen3;
use crate::error::{GeomError, check_finite};
use a4t_core::Intrinsics;
use a4t_core::pose::{cross, dot, normalize, sub};
use serde::{Deserialize, Serialize};

/// Relative size under which a plane-defining quantity is treated as zero: the cross
/// product of a minimal sample against the product of its edge lengths, and the middle
/// eigenvalue of the scatter matrix against the largest.
pub const DEGENERACY_TOL: f64 = 1e-10;

/// A plane `{p : normal·p + offset = 0}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    /// Unit normal.
    pub normal: [f64; 3],
    /// `d` in `n·p + d = 0`: the signed distance of the origin (the camera centre) from the
    /// plane, metres.
    pub offset: f64,
}

impl Plane {
    /// A plane with normal `normal` (normalised here) and offset `offset`.
    pub fn try_new(normal: [f64; 3], offset: f64) -> Result<Self, GeomError> {
        if !offset.is_finite() {
            return Err(GeomError::InvalidParameter {
                name: "offset",
                value: offset.to_string(),
                reason: "must be finite",
            });
        }
        let normal = normalize(normal).ok_or_else(|| GeomError::InvalidParameter {
            name: "normal",
            value: format!("{normal:?}"),
            reason: "must be finite and non-zero",
        })?;
        Ok(Self { normal, offset })
    }

    /// The plane through `point` with normal `normal`.
    pub fn from_point_normal(point: [f64; 3], normal: [f64; 3]) -> Result<Self, GeomError> {
        check_finite(&[point])?;
        let p = Self::try_new(normal, 0.0)?;
        Ok(Self {
            offset: -dot(p.normal, point),
            ..p
        })
    }

    /// The plane through three points, normal `(b − a) × (c − a)`, oriented towards the
    /// origin ([`Plane::oriented_towards_origin`]). `None` if they are (nearly) collinear
    /// or not finite.
    pub fn from_three_points(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Option<Self> {
        let (ab, ac) = (sub(b, a), sub(c, a));
        let n = cross(ab, ac);
        let len = dot(n, n).sqrt();
        let scale = dot(ab, ab).sqrt() * dot(ac, ac).sqrt();
        if !(len.is_finite() && scale.is_finite()) || len <= DEGENERACY_TOL * scale || len == 0.0 {
            return None;
        }
        let normal = n.map(|v| v / len);
        Some(
            Self {
                normal,
                offset: -dot(normal, a),
            }
            .oriented_towards_origin(),
        )
    }

    /// Least-squares plane (total least squares: minimises the sum of squared orthogonal
    /// distances). The normal is the right singular vector of the centred points with the
    /// smallest singular value, computed as the eigenvector of the smallest eigenvalue of
    /// the 3x3 scatter matrix `Σ (p − p̄)(p − p̄)ᵀ` (the same vector: the scatter matrix is
    /// `XᵀX` of the centred data X); the plane passes through the centroid p̄.
    /// Shakarji, "Least-Squares Fitting Algorithms of the NIST Algorithm Testing System",
    /// J. Res. NIST 103(6), 1998, §3.2. Oriented towards the origin.
    pub fn fit_least_squares(points: &[[f64; 3]]) -> Result<Self, GeomError> {
        const WHAT: &str = "a least-squares plane";
        if points.len() < 3 {
            return Err(GeomError::TooFewPoints {
                what: WHAT,
                needed: 3,
                got: points.len(),
            });
        }
        check_finite(points)?;
        let n = points.len() as f64;
        let mut mean = [0.0; 3];
        for p in points {
            for k in 0..3 {
                mean[k] += p[k];
            }
        }
        mean = mean.map(|v| v / n);
        let mut s = [[0.0; 3]; 3];
        for p in points {
            let c = sub(*p, mean);
            for i in 0..3 {
                for j in i..3 {
                    s[i][j] += c[i] * c[j];
                }
            }
        }
        let eig = symmetric_eigen3(s).ok_or_else(|| GeomError::Degenerate {
            what: WHAT,
            reason: "scatter matrix is not finite".into(),
        })?;
        let [_, l1, l2] = eig.values;
        if l2 <= 0.0 {
            return Err(GeomError::Degenerate {
                what: WHAT,
                reason: "all points coincide".into(),
            });
        }
        if l1 <= DEGENERACY_TOL * l2 {
            return Err(GeomError::Degenerate {
                what: WHAT,
                reason: format!(
                    "points are collinear (scatter eigenvalues {:?})",
                    eig.values
                ),
            });
        }
        let normal = normalize(eig.vectors[0]).ok_or_else(|| GeomError::Degenerate {
            what: WHAT,
            reason: "zero eigenvector".into(),
        })?;
        Ok(Self {
            normal,
            offset: -dot(normal, mean),
        }
        .oriented_towards_origin())
    }

    /// The same plane with the normal flipped, if needed, so that the origin (the camera)
    /// lies on its positive side (`offset ≥ 0`): a4t's normals point towards the camera.
    pub fn oriented_towards_origin(self) -> Self {
        if self.offset < 0.0 {
            self.flipped()
        } else {
            self
        }
    }

    /// The same plane with the opposite normal.
    pub fn flipped(self) -> Self {
        Self {
            normal: self.normal.map(|v| -v),
            offset: -self.offset,
        }
    }

    /// Signed distance of `p` (positive on the side the normal points to), metres.
    #[inline]
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        dot(self.normal, p) + self.offset
    }

    /// Orthogonal projection of `p` onto the plane.
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let s = self.signed_distance(p);
        std::array::from_fn(|k| p[k] - s * self.normal[k])
    }

    /// The intersection of the ray `origin + t·direction`, `t > 0`, with the plane, as
    /// `(t, point)`. `None` when the ray is parallel to the plane (|n·dir| ≤ 1e-12·|dir|),
    /// the hit is behind the origin, or the inputs are not finite.
    pub fn intersect_ray(&self, origin: [f64; 3], direction: [f64; 3]) -> Option<(f64, [f64; 3])> {
        let denom = dot(self.normal, direction);
        let dir_len = dot(direction, direction).sqrt();
        if !(denom.is_finite() && dir_len.is_finite()) || denom.abs() <= 1e-12 * dir_len {
            return None;
        }
        let t = -self.signed_distance(origin) / denom;
        if !(t.is_finite() && t > 0.0) {
            return None;
        }
        Some((t, std::array::from_fn(|k| origin[k] + t * direction[k])))
    }

    /// Depth (z, metres) at which the camera ray through pixel `(u, v)` (column, row;
    /// OpenCV intrinsics) meets the plane, and the 3D point; this gives rim-boundary pixels
    /// their depth (DESIGN.md, multi-step step 3). `None` if the plane is behind the
    /// camera along that ray or parallel to it.
    pub fn intersect_pixel(&self, k: &Intrinsics, u: f64, v: f64) -> Option<(f64, [f64; 3])> {
        // The ray has unit z, so the ray parameter is the depth.
        self.intersect_ray([0.0; 3], k.ray(u, v))
    }

    /// Angle between the two planes' normals, radians in [0, π/2] (orientation ignored).
    pub fn angle_to(&self, other: &Plane) -> f64 {
        dot(self.normal, other.normal).abs().min(1.0).acos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    #[test]
    fn test_three_points_and_distance() -> Result<(), GeomError> {
        // z = 2 plane through three points: normal towards the origin is (0,0,-1), d = 2.
        let p = Plane::from_three_points([0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0]).ok_or(
            GeomError::InvalidParameter {
                name: "test",
                value: String::new(),
                reason: "",
            },
        )?;
        assert_eq!(p.normal, [0.0, 0.0, -1.0]);
        assert_eq!(p.offset, 2.0);
        assert_eq!(p.signed_distance([5.0, 3.0, 0.5]), 1.5);
        assert_eq!(p.signed_distance([0.0, 0.0, 3.0]), -1.0);
        assert_eq!(p.project([1.0, 2.0, 7.0]), [1.0, 2.0, 2.0]);
        Ok(())
    }

    #[test]
    fn test_collinear_three_points_rejected() {
        assert!(Plane::from_three_points([0.0; 3], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]).is_none());
        assert!(Plane::from_three_points([0.0; 3], [0.0; 3], [1.0, 0.0, 0.0]).is_none());
        assert!(
            Plane::from_three_points([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
                .is_none()
        );
    }

    #[test]
    fn test_pixel_ray_hits_tilted_table() -> Result<(), GeomError> {
        // Plane y + z = 1 (normal (0,1,1)/√2). Pixel ray r = ((u−cx)/fx, (v−cy)/fy, 1):
        // at u = cx, v = cy + fy/2 the ray is (0, 0.5, 1): 0.5 z + z = 1 → z = 2/3.
        let k =
            Intrinsics::try_new(ImageSize::new(64, 48), 50.0, 50.0, 32.0, 24.0).map_err(|_| {
                GeomError::Degenerate {
                    what: "test",
                    reason: String::new(),
                }
            })?;
        let plane = Plane::try_new([0.0, 1.0, 1.0], -std::f64::consts::FRAC_1_SQRT_2)?;
        let (z, p) = plane
            .intersect_pixel(&k, 32.0, 49.0)
            .ok_or(GeomError::Degenerate {
                what: "test",
                reason: String::new(),
            })?;
        assert!((z - 2.0 / 3.0).abs() < 1e-12, "{z}");
        assert!((p[1] - 1.0 / 3.0).abs() < 1e-12 && plane.signed_distance(p).abs() < 1e-12);
        // A ray parallel to the plane and one that would hit behind the camera.
        assert!(plane.intersect_ray([0.0; 3], [0.0, 1.0, -1.0]).is_none());
        assert!(plane.intersect_ray([0.0; 3], [0.0, -1.0, -1.0]).is_none());
        Ok(())
    }

    #[test]
    fn test_least_squares_recovers_exact_plane() -> Result<(), GeomError> {
        // 3x − 2y + 6z = 7, |n| = 7 → normal (3,−2,6)/7, d = −1 (then flipped to d = 1).
        let mut pts = Vec::new();
        for i in 0..5 {
            for j in 0..4 {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.13 - 0.2);
                pts.push([x, y, (7.0 - 3.0 * x + 2.0 * y) / 6.0]);
            }
        }
        let p = Plane::fit_least_squares(&pts)?;
        let want = [-3.0 / 7.0, 2.0 / 7.0, -6.0 / 7.0];
        for k in 0..3 {
            assert!((p.normal[k] - want[k]).abs() < 1e-12, "{:?}", p.normal);
        }
        assert!((p.offset - 1.0).abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn test_least_squares_degenerate_inputs() {
        let line: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 2.0 * i as f64, 1.0]).collect();
        let e = Plane::fit_least_squares(&line).unwrap_err();
        assert!(e.to_string().contains("collinear"), "{e}");
        let same = vec![[1.0, 2.0, 3.0]; 5];
        assert!(matches!(
            Plane::fit_least_squares(&same),
            Err(GeomError::Degenerate { .. })
        ));
        assert!(matches!(
            Plane::fit_least_squares(&[[0.0; 3], [1.0, 0.0, 0.0]]),
            Err(GeomError::TooFewPoints {
                needed: 3,
                got: 2,
                ..
            })
        ));
        let nan = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0]];
        assert!(matches!(
            Plane::fit_least_squares(&nan),
            Err(GeomError::NonFinitePoint { index: 2, .. })
        ));
        assert!(Plane::try_new([0.0; 3], 1.0).is_err());
    }

    #[test]
    fn test_serde_round_trip() {
        let p = Plane::try_new([0.0, 0.0, -2.0], 0.5).unwrap();
        let s = serde_json::to_string(&p).unwrap();
        let q: Plane = serde_json::from_str(&s).unwrap();
        assert_eq!(p, q);
    }
}
