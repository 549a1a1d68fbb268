//! The workspace's one small 3D vocabulary: [`Vec3`] (points, directions, linear RGB) and
//! [`Iso3`] (rigid transforms, `p_frame = R·p_body + t`). The generator's ray tracer, the
//! depth reconstruction, the manipulation code and the evaluation use it; the `[f64; 3]`
//! helpers of [`crate::pose`] (records and poses store plain arrays) compute through it.

use std::ops::{Add, Mul, Neg, Sub};

use crate::Pose;

/// A 3-vector of f64 (points, directions, linear RGB).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec3 {
    /// x (or red).
    pub x: f64,
    /// y (or green).
    pub y: f64,
    /// z (or blue).
    pub z: f64,
}

impl Vec3 {
    /// `(x, y, z)`.
    #[inline]
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    /// All three components `v`.
    #[inline]
    pub const fn splat(v: f64) -> Self {
        Self { x: v, y: v, z: v }
    }
    /// From an array.
    #[inline]
    pub const fn from_arr(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    /// To an array.
    #[inline]
    pub const fn arr(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    /// Dot product.
    #[inline]
    pub fn dot(self, o: Vec3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product.
    #[inline]
    pub fn cross(self, o: Vec3) -> Vec3 {
        Vec3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Euclidean length.
    #[inline]
    pub fn len(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// Unit vector (the zero vector stays zero).
    #[inline]
    pub fn norm(self) -> Vec3 {
        let l = self.len();
        if l > 0.0 { self * (1.0 / l) } else { self }
    }
    /// `self / |self|`, or `None` for a (near-)zero or non-finite vector (length ≤ 1e-12).
    #[inline]
    pub fn normalized(self) -> Option<Vec3> {
        let n = self.len();
        (n > 1e-12 && n.is_finite()).then(|| self * (1.0 / n))
    }
    /// Component-wise product.
    #[inline]
    pub fn hadamard(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
    /// Component-wise minimum.
    #[inline]
    pub fn min(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }
    /// Component-wise maximum.
    #[inline]
    pub fn max(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
    }
    /// Component `i` (0, 1, 2).
    #[inline]
    pub fn get(self, i: usize) -> f64 {
        match i {
            0 => self.x,
            1 => self.y,
            _ => self.z,
        }
    }
    /// Largest component.
    #[inline]
    pub fn max_comp(self) -> f64 {
        self.x.max(self.y).max(self.z)
    }
    /// Linear interpolation `self + (o − self)·t`.
    #[inline]
    pub fn lerp(self, o: Vec3, t: f64) -> Vec3 {
        self + (o - self) * t
    }
}

impl Add for Vec3 {
    type Output = Vec3;
    #[inline]
    fn add(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl Sub for Vec3 {
    type Output = Vec3;
    #[inline]
    fn sub(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Mul<f64> for Vec3 {
    type Output = Vec3;
    #[inline]
    fn mul(self, s: f64) -> Vec3 {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }
}
impl Neg for Vec3 {
    type Output = Vec3;
    #[inline]
    fn neg(self) -> Vec3 {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

impl From<[f64; 3]> for Vec3 {
    #[inline]
    fn from(a: [f64; 3]) -> Self {
        Self::from_arr(a)
    }
}

impl From<Vec3> for [f64; 3] {
    #[inline]
    fn from(v: Vec3) -> Self {
        v.arr()
    }
}

/// A rigid transform (an isometry of SE(3)) `frame_from_body`: `p_frame = R·p_body + t` (rows of `r`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iso3 {
    /// Rotation, row-major.
    pub r: [[f64; 3]; 3],
    /// Translation.
    pub t: Vec3,
}

impl Iso3 {
    /// Maps a body point into the frame.
    #[inline]
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.vector(p) + self.t
    }
    /// Rotates a body vector into the frame.
    #[inline]
    pub fn vector(&self, v: Vec3) -> Vec3 {
        let r = &self.r;
        Vec3::new(
            r[0][0] * v.x + r[0][1] * v.y + r[0][2] * v.z,
            r[1][0] * v.x + r[1][1] * v.y + r[1][2] * v.z,
            r[2][0] * v.x + r[2][1] * v.y + r[2][2] * v.z,
        )
    }
    /// The inverse transform `body_from_frame`.
    pub fn inverse(&self) -> Iso3 {
        let r = &self.r;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let inv = Iso3 {
            r: rt,
            t: Vec3::default(),
        };
        let t = -inv.vector(self.t);
        Iso3 { r: rt, t }
    }
    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Iso3) -> Iso3 {
        let cols = [
            self.vector(Vec3::new(other.r[0][0], other.r[1][0], other.r[2][0])),
            self.vector(Vec3::new(other.r[0][1], other.r[1][1], other.r[2][1])),
            self.vector(Vec3::new(other.r[0][2], other.r[1][2], other.r[2][2])),
        ];
        let r = std::array::from_fn(|i| [cols[0].get(i), cols[1].get(i), cols[2].get(i)]);
        Iso3 {
            r,
            t: self.point(other.t),
        }
    }
    /// As an `a4t_core` pose in `frame_id`.
    pub fn to_pose(&self, frame_id: &str) -> Pose {
        Pose {
            rotation: self.r,
            translation_m: self.t.arr(),
            frame_id: frame_id.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_rigid_inverse_composes_to_identity() {
        let (s, c) = (0.3f64.sin(), 0.3f64.cos());
        let a = Iso3 {
            r: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            t: Vec3::new(1.0, 2.0, 3.0),
        };
        let p = Vec3::new(0.2, -0.4, 0.9);
        let q = a.inverse().point(a.point(p));
        assert!((q - p).len() < 1e-12);
        let b = a.compose(&a.inverse());
        assert!((b.point(p) - p).len() < 1e-12);
    }

    #[test]
    fn test_array_helpers_agree_with_vec3() {
        let (a, b) = ([0.3, -1.2, 2.0], [1.5, 0.25, -0.75]);
        // By hand: a·b = 0.45 − 0.3 − 1.5; a×b = (0.9 − 0.5, 3 + 0.225, 0.075 + 1.8).
        assert!((crate::pose::dot(a, b) - (0.45 - 0.3 - 1.5)).abs() < 1e-12);
        let c = crate::pose::cross(a, b);
        for (x, y) in c.iter().zip([0.9 - 0.5, 3.0 + 0.225, 0.075 + 1.8]) {
            assert!((x - y).abs() < 1e-12, "{c:?}");
        }
        assert_eq!(Vec3::from(a).cross(b.into()).arr(), c);
        assert_eq!(crate::pose::normalize([0.0; 3]), None);
        let u = crate::pose::normalize([0.0, 3.0, 4.0]).unwrap();
        assert!(
            (u[1] - 0.6).abs() < 1e-15 && (u[2] - 0.8).abs() < 1e-15,
            "{u:?}"
        );
        assert_eq!(Vec3::new(0.0, 0.0, 0.0).norm(), Vec3::default());
    }
}
