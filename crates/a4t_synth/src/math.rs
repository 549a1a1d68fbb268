//! Ray and random-number helpers for the ray tracer (vectors and rigid transforms are
//! `a4t_core::geometry`'s).

use a4t_core::geometry::Vec3;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// A ray `o + t·d`, `d` unit length.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    /// Origin.
    pub o: Vec3,
    /// Unit direction.
    pub d: Vec3,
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
