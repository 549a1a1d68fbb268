//! Training-time augmentation, seeded: horizontal flips and colour jitter.
//!
//! - Horizontal flip: images and label maps are mirrored along x; camera-frame normals are
//!   mirrored *and* their x component negated, because mirroring the image mirrors the
//!   scene through the camera's y–z plane (OpenCV frame: x right), which maps a normal
//!   `(x, y, z)` to `(−x, y, z)`.
//! - Colour jitter as torchvision's `ColorJitter` (`torchvision/transforms/functional.py`
//!   `adjust_brightness`, `adjust_contrast`, `adjust_saturation`): a factor `f` uniform in
//!   `[max(0, 1 − b), 1 + b]`; brightness `f·img`; contrast `f·img + (1 − f)·mean(gray)`;
//!   saturation `f·img + (1 − f)·gray`, gray = 0.299 R + 0.587 G + 0.114 B (ITU-R BT.601),
//!   each clamped to [0, 1]. torchvision draws the order of the three at random; here it
//!   is fixed (brightness, contrast, saturation), which keeps one draw per image.
//!
//! Random numbers come from a ChaCha8 stream (keyed by the run's seed, stream = epoch), so
//! an epoch sees the same flips and factors whether the run was resumed or not.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::Rng;
use tch::{Kind, Tensor};

use crate::train::config::AugmentConfig;

/// Uniform in `[0, 1)` from 53 random bits.
pub fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Fisher–Yates shuffle (Knuth, TAOCP vol. 2, Algorithm 3.4.2 P), with the index drawn by
/// Lemire's multiply-shift (the bias, below n / 2⁶⁴, is immaterial here).
pub fn shuffle<T>(items: &mut [T], rng: &mut ChaCha8Rng) {
    for i in (1..items.len()).rev() {
        let j = ((rng.next_u64() as u128 * (i as u128 + 1)) >> 64) as usize;
        items.swap(i, j);
    }
}

/// The random choices for one training image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleAugment {
    /// Mirror horizontally.
    pub flip: bool,
    /// Brightness factor (1 = unchanged).
    pub brightness: f64,
    /// Contrast factor.
    pub contrast: f64,
    /// Saturation factor.
    pub saturation: f64,
}

impl SampleAugment {
    /// No change.
    pub const IDENTITY: SampleAugment = SampleAugment {
        flip: false,
        brightness: 1.0,
        contrast: 1.0,
        saturation: 1.0,
    };

    /// Draws the choices for one image (always four draws, so streams stay aligned
    /// whatever the configuration).
    pub fn draw(config: &AugmentConfig, rng: &mut ChaCha8Rng) -> Self {
        let flip = uniform(rng) < config.hflip_prob;
        let mut factor = |b: f64| {
            let u = uniform(rng);
            let lo = (1.0 - b).max(0.0);
            lo + (1.0 + b - lo) * u
        };
        SampleAugment {
            flip,
            brightness: factor(config.brightness),
            contrast: factor(config.contrast),
            saturation: factor(config.saturation),
        }
    }

    /// Applies the colour jitter and the flip to an image `[3, H, W]` in [0, 1].
    pub fn apply_image(&self, image: &Tensor) -> Tensor {
        let mut x = image.shallow_clone();
        if self.brightness != 1.0 {
            x = (x * self.brightness).clamp(0.0, 1.0);
        }
        if self.contrast != 1.0 {
            let mean = grayscale(&x).mean(Kind::Float);
            x = (x * self.contrast + mean * (1.0 - self.contrast)).clamp(0.0, 1.0);
        }
        if self.saturation != 1.0 {
            let gray = grayscale(&x);
            x = (x * self.saturation + gray * (1.0 - self.saturation)).clamp(0.0, 1.0);
        }
        if self.flip { hflip(&x) } else { x }
    }
}

/// BT.601 luma of an image `[3, H, W]` (or `[N, 3, H, W]`), keeping a channel of size 1.
fn grayscale(image: &Tensor) -> Tensor {
    let c = image.dim() as i64 - 3;
    let w = Tensor::from_slice(&[0.299f32, 0.587, 0.114]).to_device(image.device());
    let shape: Vec<i64> = (0..image.dim() as i64)
        .map(|d| if d == c { 3 } else { 1 })
        .collect();
    (image * w.view(shape.as_slice())).sum_dim_intlist([c].as_slice(), true, Kind::Float)
}

/// Mirrors the last dimension (x) of an image, label map or any `[…, H, W]` tensor.
pub fn hflip(t: &Tensor) -> Tensor {
    t.flip([-1])
}

/// Mirrors a camera-frame normal map `[3, H, W]` or `[N, 3, H, W]` and negates its x
/// component (see the module docs).
pub fn hflip_normals(normals: &Tensor) -> Tensor {
    let c = normals.dim() as i64 - 3;
    let sign = Tensor::from_slice(&[-1f32, 1.0, 1.0]).to_device(normals.device());
    let shape: Vec<i64> = (0..normals.dim() as i64)
        .map(|d| if d == c { 3 } else { 1 })
        .collect();
    hflip(normals) * sign.view(shape.as_slice())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::SeedableRng;
    use tch::Device;

    fn ramp() -> Tensor {
        Tensor::arange(2 * 3 * 4, (Kind::Float, Device::Cpu)).view([2, 3, 4]) / 24.0
    }

    #[test]
    fn test_flip_twice_is_identity() {
        let x = ramp();
        assert!(hflip(&hflip(&x)).equal(&x));
        let n = Tensor::randn([3, 5, 7], (Kind::Float, Device::Cpu));
        assert!(hflip_normals(&hflip_normals(&n)).equal(&n));
        let batch = Tensor::randn([2, 3, 5, 7], (Kind::Float, Device::Cpu));
        assert!(hflip_normals(&hflip_normals(&batch)).equal(&batch));
    }

    #[test]
    fn test_flipped_normals_negate_x() {
        // One row of three pixels: normals a, b, c; flipped: (−c.x, c.y, c.z), b', a'.
        let n = Tensor::from_slice(&[0.1f32, 0.2, 0.3, 0.4, 0.5, 0.6, -0.7, -0.8, -0.9])
            .view([3, 1, 3]); // channel-major: x = (0.1, 0.2, 0.3), …
        let f = hflip_normals(&n);
        let got: Vec<f32> = f.flatten(0, -1).try_into().unwrap();
        assert_eq!(got, [-0.3, -0.2, -0.1, 0.6, 0.5, 0.4, -0.9, -0.8, -0.7]);
        // Batched: the channel dimension is 1.
        let fb = hflip_normals(&n.unsqueeze(0));
        assert!(fb.squeeze_dim(0).equal(&f));
    }

    #[test]
    fn test_color_jitter_by_hand() {
        // Two pixels, gray levels (BT.601) 0.5 and 0.25 of pure-gray colours.
        let img = Tensor::from_slice(&[0.5f32, 0.25, 0.5, 0.25, 0.5, 0.25]).view([3, 1, 2]);
        let aug = |brightness, contrast, saturation| SampleAugment {
            flip: false,
            brightness,
            contrast,
            saturation,
        };
        let v = |t: Tensor| Vec::<f32>::try_from(t.flatten(0, -1)).unwrap();
        assert_eq!(v(aug(2.0, 1.0, 1.0).apply_image(&img))[..2], [1.0, 0.5]);
        // Contrast 0 gives the mean gray everywhere: 0.375.
        for x in v(aug(1.0, 0.0, 1.0).apply_image(&img)) {
            assert!((x - 0.375).abs() < 1e-6);
        }
        // Saturation leaves gray pixels alone.
        let s = v(aug(1.0, 1.0, 0.3).apply_image(&img));
        let want = v(img.shallow_clone());
        assert!(
            s.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6),
            "{s:?}"
        );
        assert!(SampleAugment::IDENTITY.apply_image(&img).equal(&img));
    }

    #[test]
    fn test_draws_are_seeded_and_in_range() {
        let cfg = AugmentConfig::default();
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..50)
                .map(|_| SampleAugment::draw(&cfg, &mut rng))
                .collect::<Vec<_>>()
        };
        let (a, b) = (draw(1), draw(1));
        assert_eq!(a, b);
        assert_ne!(a, draw(2));
        let flips = a.iter().filter(|s| s.flip).count();
        assert!((10..=40).contains(&flips), "{flips}");
        assert!(a.iter().all(|s| (0.8..=1.2).contains(&s.brightness)));
        let mut v: Vec<usize> = (0..10).collect();
        shuffle(&mut v, &mut ChaCha8Rng::seed_from_u64(0));
        let mut sorted = v.clone();
        sorted.sort();
        assert_eq!(sorted, (0..10).collect::<Vec<_>>());
        assert_ne!(v, sorted);
    }
}
