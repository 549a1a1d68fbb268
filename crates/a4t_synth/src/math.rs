//! Small 3-vector, ray and random-number helpers for the ray tracer.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::ops::{Add, Mul, Neg, Sub};

/// A 3-vector of f64 (points, directions, linear RGB).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V3 {
    /// x (or red).
    pub x: f64,
    /// y (or green).
    pub y: f64,
    /// z (or blue).
    pub z: f64,
}

impl V3 {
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
    pub fn dot(self, o: V3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product.
    #[inline]
    pub fn cross(self, o: V3) -> V3 {
        V3::new(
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
    pub fn norm(self) -> V3 {
        let l = self.len();
        if l > 0.0 { self * (1.0 / l) } else { self }
    }
    /// Component-wise product.
    #[inline]
    pub fn hadamard(self, o: V3) -> V3 {
        V3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
    /// Component-wise minimum.
    #[inline]
    pub fn min(self, o: V3) -> V3 {
        V3::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }
    /// Component-wise maximum.
    #[inline]
    pub fn max(self, o: V3) -> V3 {
        V3::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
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
    pub fn lerp(self, o: V3, t: f64) -> V3 {
        self + (o - self) * t
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline]
    fn add(self, o: V3) -> V3 {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl Sub for V3 {
    type Output = V3;
    #[inline]
    fn sub(self, o: V3) -> V3 {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Mul<f64> for V3 {
    type Output = V3;
    #[inline]
    fn mul(self, s: f64) -> V3 {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
}
impl Neg for V3 {
    type Output = V3;
    #[inline]
    fn neg(self) -> V3 {
        V3::new(-self.x, -self.y, -self.z)
    }
}

/// A ray `o + t·d`, `d` unit length.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    /// Origin.
    pub o: V3,
    /// Unit direction.
    pub d: V3,
}

/// A rigid transform `frame_from_body`: `p_frame = R·p_body + t` (rows of `r`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// Rotation, row-major.
    pub r: [[f64; 3]; 3],
    /// Translation.
    pub t: V3,
}

impl Rigid {
    /// Maps a body point into the frame.
    #[inline]
    pub fn point(&self, p: V3) -> V3 {
        self.vector(p) + self.t
    }
    /// Rotates a body vector into the frame.
    #[inline]
    pub fn vector(&self, v: V3) -> V3 {
        let r = &self.r;
        V3::new(
            r[0][0] * v.x + r[0][1] * v.y + r[0][2] * v.z,
            r[1][0] * v.x + r[1][1] * v.y + r[1][2] * v.z,
            r[2][0] * v.x + r[2][1] * v.y + r[2][2] * v.z,
        )
    }
    /// The inverse transform `body_from_frame`.
    pub fn inverse(&self) -> Rigid {
        let r = &self.r;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let inv = Rigid {
            r: rt,
            t: V3::default(),
        };
        let t = -inv.vector(self.t);
        Rigid { r: rt, t }
    }
    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Rigid) -> Rigid {
        let cols = [
            self.vector(V3::new(other.r[0][0], other.r[1][0], other.r[2][0])),
            self.vector(V3::new(other.r[0][1], other.r[1][1], other.r[2][1])),
            self.vector(V3::new(other.r[0][2], other.r[1][2], other.r[2][2])),
        ];
        let r = std::array::from_fn(|i| [cols[0].get(i), cols[1].get(i), cols[2].get(i)]);
        Rigid {
            r,
            t: self.point(other.t),
        }
    }
    /// As an `a4t_core` pose in `frame_id`.
    pub fn to_pose(&self, frame_id: &str) -> a4t_core::Pose {
        a4t_core::Pose {
            rotation: self.r,
            translation_m: self.t.arr(),
            frame_id: frame_id.to_string(),
        }
    }
}

/// The per-scene random stream: ChaCha8 keyed by the master seed, stream = scene index,
/// so that scene `i` is the same whatever thread makes it and however many scenes there are.
pub struct SceneRng(ChaCha8Rng);

impl SceneRng {
    /// The stream for scene `index` of a dataset made with `seed`.
    pub fn new(seed: u64, index: u64) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(index);
        Self(r)
    }
    /// Uniform in `[0, 1)` (53 random bits).
    #[inline]
    pub fn f64(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in `[lo, hi)` (`lo` when the range is empty).
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }
    /// Uniform in a `[lo, hi]` config range.
    #[inline]
    pub fn in_range(&mut self, r: [f64; 2]) -> f64 {
        self.range(r[0], r[1])
    }
    /// Uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: u32, hi: u32) -> u32 {
        if hi <= lo {
            return lo;
        }
        lo + (self.0.next_u64() % (hi - lo + 1) as u64) as u32
    }
    /// A random 64-bit value (to key hash-based noise).
    pub fn u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Standard normal (Box–Muller transform, Box & Muller, Ann. Math. Stat. 1958).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.f64().max(1e-300);
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// SplitMix64 finaliser (Steele, Lea & Flood, OOPSLA 2014): a fast, well-mixed hash.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hash of integer lattice coordinates to `[0, 1)`.
#[inline]
pub fn hash01(key: u64, i: i64, j: i64) -> f64 {
    let h = mix64(key ^ mix64((i as u64).wrapping_mul(0x9E37_79B9) ^ mix64(j as u64)));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// 2-D value noise in `[0, 1]`: hashed lattice values, smoothstep-interpolated.
pub fn value_noise(key: u64, x: f64, y: f64) -> f64 {
    let (xf, yf) = (x.floor(), y.floor());
    let (i, j) = (xf as i64, yf as i64);
    let (fx, fy) = (x - xf, y - yf);
    let sx = fx * fx * (3.0 - 2.0 * fx);
    let sy = fy * fy * (3.0 - 2.0 * fy);
    let a = hash01(key, i, j);
    let b = hash01(key, i + 1, j);
    let c = hash01(key, i, j + 1);
    let d = hash01(key, i + 1, j + 1);
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}

/// Fractal sum of `octaves` value-noise layers, in `[0, 1]`.
pub fn fbm(key: u64, x: f64, y: f64, octaves: u32) -> f64 {
    let (mut sum, mut amp, mut total, mut f) = (0.0, 1.0, 0.0, 1.0);
    for o in 0..octaves {
        sum += amp * value_noise(key.wrapping_add(o as u64 * 7919), x * f, y * f);
        total += amp;
        amp *= 0.5;
        f *= 2.03;
    }
    sum / total
}

/// Standard normal CDF Φ (Abramowitz & Stegun 7.1.26 erf approximation, |error| < 1.5e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_rigid_inverse_composes_to_identity() {
        let (s, c) = (0.3f64.sin(), 0.3f64.cos());
        let a = Rigid {
            r: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            t: V3::new(1.0, 2.0, 3.0),
        };
        let p = V3::new(0.2, -0.4, 0.9);
        let q = a.inverse().point(a.point(p));
        assert!((q - p).len() < 1e-12);
        let b = a.compose(&a.inverse());
        assert!((b.point(p) - p).len() < 1e-12);
    }

    #[test]
    fn test_normal_cdf_reference_values() {
        // Φ(0) = 0.5, Φ(1) = 0.841344746, Φ(−1.96) = 0.024997895 (tables).
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((normal_cdf(1.0) - 0.841_344_746).abs() < 2e-7);
        assert!((normal_cdf(-1.96) - 0.024_997_895).abs() < 2e-7);
    }

    #[test]
    fn test_scene_streams_differ_and_repeat() {
        let a: Vec<u64> = (0..4).map(|_| SceneRng::new(5, 1).u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(SceneRng::new(5, 1).u64(), SceneRng::new(5, 2).u64());
    }
}
