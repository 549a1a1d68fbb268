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
//! - Camera effects, each off unless configured (and then drawn after the four above, so
//!   configurations without them draw exactly as before): white balance (a gain per
//!   channel), Gaussian blur (σ in pixels, a normalised separable kernel, reflected
//!   borders) and Gaussian sensor noise, applied in that order after the jitter, the
//!   result clamped to [0, 1]. They stand in for what differs between rendered and real
//!   frames (issue #15): colour casts, defocus, noise.
//!
//! - Crops (`augment.crop`; issue #15 "train on crops, infer on full frames"): a window of
//!   the configured size, holding a randomly chosen object whole with probability
//!   `crop_on_object` (where it fits; else centred on it), else anywhere; drawn last, four
//!   draws, only where configured. Images, label maps and normals are cut to it before the
//!   jitter and the flip; the affordance task builds its boxes from the cut instance map,
//!   so an object the window cuts is its visible part. With `crop_scale` one draw more,
//!   first: the window's size is the crop's times a factor, log-uniform in the range, and
//!   the window is resized to the crop's size (images bilinear, antialiased when shrunk,
//!   as inference resizes; labels and normals nearest, OpenCV's INTER_NEAREST_EXACT, as
//!   the cache resizes them).
//!
//! Random numbers come from a ChaCha8 stream (keyed by the run's seed, stream = epoch), so
//! an epoch sees the same flips and factors whether the run was resumed or not.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::Rng;
use tch::{Kind, Tensor};

use a4t_core::ImageSize;

use crate::infer::resize_bilinear;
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
    /// Gain per channel (white balance).
    pub gains: [f64; 3],
    /// Gaussian blur σ, pixels (0 = none).
    pub blur_sigma: f64,
    /// Standard deviation of the added Gaussian noise (0 = none).
    pub noise_std: f64,
    /// The crop window `[x0, y0, width, height]` (none = the whole frame).
    pub crop: Option<[usize; 4]>,
    /// The size `[width, height]` the window is resized to (none = its own).
    pub crop_to: Option<[usize; 2]>,
    /// Drop the raw depth on the objects' pixels (`augment.object_depth_dropout`).
    pub drop_object_depth: bool,
}

impl SampleAugment {
    /// No change.
    pub const IDENTITY: SampleAugment = SampleAugment {
        flip: false,
        brightness: 1.0,
        contrast: 1.0,
        saturation: 1.0,
        gains: [1.0; 3],
        blur_sigma: 0.0,
        noise_std: 0.0,
        crop: None,
        crop_to: None,
        drop_object_depth: false,
    };

    /// Draws the choices for one image: always four draws for the flip and the jitter,
    /// then three for the white balance, two for the blur, one for the noise and one for
    /// the objects' depth dropout, each only where configured (so configurations without
    /// them draw as before).
    pub fn draw(config: &AugmentConfig, rng: &mut ChaCha8Rng) -> Self {
        let flip = uniform(rng) < config.hflip_prob;
        let factor = |b: f64, rng: &mut ChaCha8Rng| {
            let u = uniform(rng);
            let lo = (1.0 - b).max(0.0);
            lo + (1.0 + b - lo) * u
        };
        let mut aug = SampleAugment {
            flip,
            brightness: factor(config.brightness, rng),
            contrast: factor(config.contrast, rng),
            saturation: factor(config.saturation, rng),
            ..Self::IDENTITY
        };
        if config.white_balance > 0.0 {
            aug.gains = std::array::from_fn(|_| factor(config.white_balance, rng));
        }
        if config.blur_prob > 0.0 {
            let blur = uniform(rng) < config.blur_prob;
            let sigma = 0.5 + (config.blur_sigma.clamp(0.5, 2.0) - 0.5) * uniform(rng);
            aug.blur_sigma = if blur { sigma } else { 0.0 };
        }
        if config.noise_std > 0.0 {
            aug.noise_std = config.noise_std * uniform(rng);
        }
        if config.object_depth_dropout > 0.0 {
            aug.drop_object_depth = uniform(rng) < config.object_depth_dropout;
        }
        aug
    }

    /// Draws the crop window of a `frame`-sized image whose objects have the boxes
    /// `objects` (`[x0, y0, x1, y1)`, pixels): four draws where `config.crop` is set, none
    /// (and no crop) otherwise.
    pub fn with_crop(
        mut self,
        config: &AugmentConfig,
        frame: ImageSize,
        objects: &[[usize; 4]],
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let Some([cw, ch]) = config.crop else {
            return self;
        };
        let (cw, ch) = (cw.min(frame.width), ch.min(frame.height));
        let out = [cw, ch];
        let (cw, ch) = match config.crop_scale {
            Some([lo, hi]) => {
                // Log-uniform, at most what keeps the window inside the frame.
                let f = (lo.ln() + (hi.ln() - lo.ln()) * uniform(rng)).exp();
                let f = f
                    .min(frame.width as f64 / cw as f64)
                    .min(frame.height as f64 / ch as f64);
                let side = |c: usize, max: usize| ((c as f64 * f).round() as usize).clamp(1, max);
                (side(cw, frame.width), side(ch, frame.height))
            }
            None => (cw, ch),
        };
        let (u_object, u_pick, u_x, u_y) = (uniform(rng), uniform(rng), uniform(rng), uniform(rng));
        // An integer in [lo, hi] (lo ≤ hi), drawn by u ∈ [0, 1).
        let pick = |lo: usize, hi: usize, u: f64| lo + ((hi - lo + 1) as f64 * u) as usize;
        let (x0, y0) = if !objects.is_empty() && u_object < config.crop_on_object {
            let k = pick(0, objects.len() - 1, u_pick);
            let [bx0, by0, bx1, by1] = objects[k];
            // Starts that keep [b0, b1) inside the window and the window inside the frame
            // (lo ≤ hi: b1 − c ≤ b0 when the object fits); where the object is larger than
            // the window, the window centred on it.
            let axis = |b0: usize, b1: usize, c: usize, side: usize, u: f64| {
                let max_start = side - c;
                if b1 - b0 <= c {
                    let lo = b1.saturating_sub(c).min(max_start);
                    let hi = b0.min(max_start);
                    pick(lo, hi, u)
                } else {
                    ((b0 + b1) / 2).saturating_sub(c / 2).min(max_start)
                }
            };
            (
                axis(bx0, bx1, cw, frame.width, u_x),
                axis(by0, by1, ch, frame.height, u_y),
            )
        } else {
            (
                pick(0, frame.width - cw, u_x),
                pick(0, frame.height - ch, u_y),
            )
        };
        self.crop = Some([x0, y0, cw, ch]);
        self.crop_to = (out != [cw, ch]).then_some(out);
        self
    }

    /// Cuts the crop window out of any `[…, H, W]` tensor (a view; unchanged without one).
    fn window(&self, t: &Tensor) -> Tensor {
        match self.crop {
            Some([x0, y0, w, h]) => {
                let d = t.dim() as i64;
                t.narrow(d - 2, y0 as i64, h as i64)
                    .narrow(d - 1, x0 as i64, w as i64)
            }
            None => t.shallow_clone(),
        }
    }

    /// The crop of a label or normal map `[…, H, W]`: the window, resized nearest-neighbour
    /// to `crop_to` where set (label ids and unit normals kept exact).
    pub fn crop(&self, t: &Tensor) -> Tensor {
        let cut = self.window(t);
        let Some([w, h]) = self.crop_to else {
            return cut;
        };
        // Every leading dimension as a channel of one image, as the resize wants `[N, C, H, W]`.
        let mut shape = cut.size();
        let n = shape.len();
        let planes: i64 = shape[..n - 2].iter().product();
        let x = cut.reshape([1, planes, shape[n - 2], shape[n - 1]]);
        (shape[n - 2], shape[n - 1]) = (h as i64, w as i64);
        x.internal_upsample_nearest_exact2d([h as i64, w as i64], None, None)
            .reshape(&shape)
    }

    /// Applies the crop (resized bilinearly as [`Self::apply_image`] resizes the image) and
    /// the flip, and nothing else, to input channels `[C, H, W]` that are not colour (the
    /// raw depth's).
    pub fn apply_geometry(&self, t: &Tensor) -> Tensor {
        let x = self.resized_window(t);
        if self.flip { hflip(&x) } else { x }
    }

    /// The crop window of input channels `[C, H, W]`, resized bilinearly (antialiased when
    /// shrunk, as inference resizes) to `crop_to` where set.
    fn resized_window(&self, t: &Tensor) -> Tensor {
        let x = self.window(t);
        match self.crop_to {
            Some([w, h]) => resize_bilinear(&x.unsqueeze(0), ImageSize::new(w, h)).squeeze_dim(0),
            None => x,
        }
    }

    /// Applies the crop, the colour jitter and the flip to an image `[3, H, W]` in [0, 1].
    pub fn apply_image(&self, image: &Tensor) -> Tensor {
        let mut x = self.resized_window(image);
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
        if self.gains != [1.0; 3] {
            let g = self.gains.map(|v| v as f32);
            let g = Tensor::from_slice(&g).to_device(x.device()).view([3, 1, 1]);
            x = (x * g).clamp(0.0, 1.0);
        }
        if self.blur_sigma > 0.0 {
            x = gaussian_blur(&x, self.blur_sigma);
        }
        if self.noise_std > 0.0 {
            x = (&x + x.randn_like() * self.noise_std).clamp(0.0, 1.0);
        }
        if self.flip { hflip(&x) } else { x }
    }
}

/// Gaussian blur of an image `[3, H, W]` with σ in pixels: a normalised kernel of radius
/// 2 (σ ≤ 1) or 4, applied along x then y to each channel, borders reflected (as
/// torchvision's `gaussian_blur`).
fn gaussian_blur(image: &Tensor, sigma: f64) -> Tensor {
    let radius: i64 = if sigma <= 1.0 { 2 } else { 4 };
    let taps: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let total: f32 = taps.iter().sum();
    let taps: Vec<f32> = taps.iter().map(|t| t / total).collect();
    let k = Tensor::from_slice(&taps).to_device(image.device());
    let n = 2 * radius + 1;
    let kx = k.view([1, 1, 1, n]).repeat([3, 1, 1, 1]);
    let ky = k.view([1, 1, n, 1]).repeat([3, 1, 1, 1]);
    let x = image
        .unsqueeze(0)
        .reflection_pad2d([radius, radius, radius, radius]);
    let x = x.conv2d(&kx, None::<Tensor>, [1, 1], [0, 0], [1, 1], 3);
    let x = x.conv2d(&ky, None::<Tensor>, [1, 1], [0, 0], [1, 1], 3);
    x.squeeze_dim(0)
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
            brightness,
            contrast,
            saturation,
            ..SampleAugment::IDENTITY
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

    #[test]
    fn test_camera_effects_by_hand() {
        // White balance: each channel times its gain, clamped.
        let img = Tensor::from_slice(&[0.5f32, 0.5, 0.5, 0.5, 0.5, 0.5]).view([3, 1, 2]);
        let v = |t: Tensor| Vec::<f32>::try_from(t.flatten(0, -1)).unwrap();
        let wb = SampleAugment {
            gains: [0.5, 1.0, 3.0],
            ..SampleAugment::IDENTITY
        };
        assert_eq!(v(wb.apply_image(&img)), [0.25, 0.25, 0.5, 0.5, 1.0, 1.0]);
        // Blur: a constant image stays constant (normalised kernel, reflected borders);
        // a unit impulse spreads by the kernel's taps, exp(−i²/2σ²) normalised.
        let flat = Tensor::full([3, 9, 9], 0.4, (Kind::Float, tch::Device::Cpu));
        let b = SampleAugment {
            blur_sigma: 0.8,
            ..SampleAugment::IDENTITY
        };
        assert!((b.apply_image(&flat) - &flat).abs().max().double_value(&[]) < 1e-6);
        let imp = Tensor::zeros([3, 9, 9], (Kind::Float, tch::Device::Cpu));
        let _ = imp.get(0).get(4).get(4).fill_(1.0);
        let out = b.apply_image(&imp);
        let t: Vec<f64> = (-2i32..=2)
            .map(|i| (-(i * i) as f64 / (2.0 * 0.64)).exp())
            .collect();
        let sum: f64 = t.iter().sum();
        let centre = (t[2] / sum).powi(2);
        let side = t[2] * t[3] / (sum * sum);
        assert!((out.double_value(&[0, 4, 4]) - centre).abs() < 1e-6);
        assert!((out.double_value(&[0, 4, 5]) - side).abs() < 1e-6);
        assert!((out.sum(Kind::Float).double_value(&[]) - 1.0).abs() < 1e-5);
        assert_eq!(out.double_value(&[1, 4, 4]), 0.0);
        // Noise: zero-mean, the configured spread, clamped.
        tch::manual_seed(3);
        let n = SampleAugment {
            noise_std: 0.05,
            ..SampleAugment::IDENTITY
        }
        .apply_image(&Tensor::full(
            [3, 64, 64],
            0.5,
            (Kind::Float, tch::Device::Cpu),
        ));
        let d = n - 0.5;
        assert!(d.mean(Kind::Float).double_value(&[]).abs() < 0.005);
        assert!((d.std(true).double_value(&[]) - 0.05).abs() < 0.005);
    }

    #[test]
    fn test_camera_effects_off_draw_as_before() {
        let base = AugmentConfig::default();
        let cam = AugmentConfig {
            white_balance: 0.1,
            noise_std: 0.03,
            blur_prob: 0.5,
            blur_sigma: 1.5,
            ..base.clone()
        };
        // The objects' depth dropout draws once more, after everything else, and only
        // where configured.
        let dropout = AugmentConfig {
            object_depth_dropout: 0.5,
            ..base.clone()
        };
        let mut d = ChaCha8Rng::seed_from_u64(9);
        let drawn: Vec<SampleAugment> = (0..64)
            .map(|_| SampleAugment::draw(&dropout, &mut d))
            .collect();
        let mut e = ChaCha8Rng::seed_from_u64(9);
        for aug in &drawn {
            let plain = SampleAugment::draw(&base, &mut e);
            assert_eq!(
                *aug,
                SampleAugment {
                    drop_object_depth: aug.drop_object_depth,
                    ..plain
                }
            );
            assert_eq!(aug.drop_object_depth, uniform(&mut e) < 0.5);
        }
        assert!(
            drawn.iter().any(|a| a.drop_object_depth) && drawn.iter().any(|a| !a.drop_object_depth)
        );
        let mut a = ChaCha8Rng::seed_from_u64(9);
        let mut b = ChaCha8Rng::seed_from_u64(9);
        let plain = SampleAugment::draw(&base, &mut a);
        assert!(!plain.drop_object_depth);
        // Four draws without camera effects: the next value of the stream is the fifth.
        let mut c = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..4 {
            uniform(&mut c);
        }
        assert_eq!(uniform(&mut a), uniform(&mut c));
        assert_eq!(plain.gains, [1.0; 3]);
        assert_eq!((plain.blur_sigma, plain.noise_std), (0.0, 0.0));
        let with = SampleAugment::draw(&cam, &mut b);
        assert_eq!(
            (with.flip, with.brightness, with.contrast, with.saturation),
            (
                plain.flip,
                plain.brightness,
                plain.contrast,
                plain.saturation
            )
        );
        assert!(with.gains.iter().all(|g| (0.9..=1.1).contains(g)));
        assert!(with.blur_sigma == 0.0 || (0.5..=1.5).contains(&with.blur_sigma));
        assert!((0.0..=0.03).contains(&with.noise_std));
    }

    #[test]
    fn test_crops_hold_the_object_and_draw_only_where_configured() {
        let frame = ImageSize::new(64, 48);
        let objects = [[40usize, 30, 50, 44], [2, 3, 6, 9]];
        let base = AugmentConfig::none();
        // Without `crop`: no draw, no window (configurations before crops draw as before).
        let mut a = ChaCha8Rng::seed_from_u64(4);
        let mut b = ChaCha8Rng::seed_from_u64(4);
        let plain = SampleAugment::IDENTITY.with_crop(&base, frame, &objects, &mut a);
        assert_eq!(plain.crop, None);
        assert_eq!(uniform(&mut a), uniform(&mut b));
        let always = AugmentConfig {
            crop: Some([24, 16]),
            crop_on_object: 1.0,
            ..base.clone()
        };
        let mut seen = [false; 2];
        for seed in 0..200 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let aug = SampleAugment::IDENTITY.with_crop(&always, frame, &objects, &mut rng);
            let [x0, y0, w, h] = aug.crop.unwrap();
            assert_eq!((w, h), (24, 16));
            assert!(x0 + w <= 64 && y0 + h <= 48, "{:?}", aug.crop);
            // One of the two objects lies whole inside the window.
            let inside =
                |o: &[usize; 4]| x0 <= o[0] && o[2] <= x0 + w && y0 <= o[1] && o[3] <= y0 + h;
            assert!(objects.iter().any(inside), "{:?}", aug.crop);
            for (k, o) in objects.iter().enumerate() {
                seen[k] |= inside(o);
            }
        }
        assert_eq!(seen, [true, true]);
        // An object taller than the window: centred on it vertically, inside the frame.
        let tall = [[10usize, 0, 20, 48]];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let aug = SampleAugment::IDENTITY.with_crop(&always, frame, &tall, &mut rng);
        let [x0, y0, _, _] = aug.crop.unwrap();
        assert_eq!(y0, 24 - 8);
        assert!(x0 <= 10 && 20 <= x0 + 24);
        // The window cuts images, labels and normals alike, before the flip.
        let img = Tensor::arange(3 * 48 * 64, (Kind::Float, Device::Cpu)).view([3, 48, 64]);
        let cut = SampleAugment {
            crop: Some([5, 7, 24, 16]),
            flip: true,
            ..SampleAugment::IDENTITY
        };
        let got = cut.apply_image(&(&img / (3.0 * 48.0 * 64.0)));
        assert_eq!(got.size(), [3, 16, 24]);
        let want = hflip(&img.narrow(1, 7, 16).narrow(2, 5, 24)) / (3.0 * 48.0 * 64.0);
        assert!(got.allclose(&want, 1e-6, 1e-7, false));
        assert_eq!(cut.crop(&img.get(0)).size(), [16, 24]);
    }

    #[test]
    fn test_scaled_crops_resize_the_window_to_the_crop() {
        let frame = ImageSize::new(64, 48);
        let objects = [[20usize, 10, 30, 20]];
        let scaled = AugmentConfig {
            crop: Some([24, 16]),
            crop_on_object: 1.0,
            crop_scale: Some([0.5, 2.0]),
            ..AugmentConfig::none()
        };
        let (mut small, mut large) = (false, false);
        for seed in 0..100 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let aug = SampleAugment::IDENTITY.with_crop(&scaled, frame, &objects, &mut rng);
            let [x0, y0, w, h] = aug.crop.unwrap();
            assert!(
                (12..=48).contains(&w) && (8..=32).contains(&h),
                "{:?}",
                aug.crop
            );
            assert!(x0 + w <= 64 && y0 + h <= 48, "{:?}", aug.crop);
            // Both sides scaled by one factor, to rounding (half a pixel each).
            let (fw, fh) = (w as f64 / 24.0, h as f64 / 16.0);
            assert!((fw - fh).abs() <= 0.5 / 24.0 + 0.5 / 16.0, "{:?}", aug.crop);
            assert_eq!(aug.crop_to.is_some(), [w, h] != [24, 16]);
            (small, large) = (small || w < 20, large || w > 30);
        }
        assert!(small && large, "the factor spans its range");
        // A window twice the crop: labels take source pixel floor((dst + 0.5) * 2), as
        // OpenCV's INTER_NEAREST_EXACT; the image is the antialiased bilinear shrink.
        let cut = SampleAugment {
            crop: Some([4, 6, 48, 32]),
            crop_to: Some([24, 16]),
            ..SampleAugment::IDENTITY
        };
        let labels = Tensor::arange(48 * 64, (Kind::Int64, Device::Cpu))
            .remainder(251)
            .to_kind(Kind::Uint8)
            .view([48, 64]);
        let got = cut.crop(&labels);
        assert_eq!(got.size(), [16, 24]);
        for (y, x) in [(0i64, 0i64), (3, 7), (15, 23)] {
            let want = labels.int64_value(&[6 + 2 * y + 1, 4 + 2 * x + 1]);
            assert_eq!(got.int64_value(&[y, x]), want, "({y}, {x})");
        }
        let normals = Tensor::ones([3, 48, 64], (Kind::Float, Device::Cpu));
        assert_eq!(cut.crop(&normals).size(), [3, 16, 24]);
        let img = Tensor::rand([3, 48, 64], (Kind::Float, Device::Cpu));
        let want = resize_bilinear(
            &img.narrow(1, 6, 32).narrow(2, 4, 48).unsqueeze(0),
            ImageSize::new(24, 16),
        )
        .squeeze_dim(0);
        assert!(cut.apply_image(&img).allclose(&want, 1e-6, 1e-7, false));
    }
}
