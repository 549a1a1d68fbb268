//! Colour maps and palettes: turbo for depth, inferno for errors, fixed palettes for the
//! label ids of DESIGN.md ("Conventions"), and the depth and error colourings built on
//! them. Black always means "no value", so every map starts above black.

use crate::panel::{ColourBar, TickUnit};
use a4t_core::image::is_valid_depth;
use a4t_core::{CoreError, DepthMap, RgbImage};

/// Turbo colour map of `t ∈ [0, 1]` (clamped): A. Mikhailov, "Turbo, An Improved Rainbow
/// Colormap for Visualization", Google AI Blog 2019, evaluated with the author's
/// degree-5 polynomial approximation in Horner form.
///
/// These exact coefficients and the `+ 0.5` truncation are the generator's (its preview
/// images must stay byte-identical); the blog's coefficients rounded with `round()` differ
/// by one level on 84 of 100 001 evenly spaced `t`.
pub fn turbo(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let r = 0.135_725_38
        + t * (4.615_392_6
            + t * (-42.660_322_6 + t * (132.131_082_9 + t * (-152.942_393_9 + t * 59.286_379_9))));
    let g = 0.091_402_61
        + t * (2.194_188_39
            + t * (4.842_966_58 + t * (-14.185_033_3 + t * (4.277_298_55 + t * 2.829_566_04))));
    let b = 0.106_673_3
        + t * (12.641_946_08
            + t * (-60.582_048_36
                + t * (110.362_767_7 + t * (-89.903_109_98 + t * 27.348_249_81))));
    [r, g, b].map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
}

/// Inferno colour map of `t ∈ [0, 1]` (clamped), matplotlib's perceptually uniform
/// sequential map (van der Walt & Smith 2015), evaluated with Matt Zucker's degree-6
/// polynomial fit (Shadertoy "WlfXRN", 2019, CC0), which is within a few levels of the
/// 256-entry table (at worst at the black end, where it clamps to 0).
pub fn inferno(t: f64) -> [u8; 3] {
    const C: [[f64; 3]; 7] = [
        [
            0.000_218_940_369_119_226_5,
            0.001_651_004_631_001_012,
            -0.019_480_898_437_091_84,
        ],
        [
            0.106_513_419_485_611_6,
            0.563_956_436_788_409_1,
            3.932_712_388_889_277,
        ],
        [
            11.602_493_082_471_87,
            -3.972_853_965_665_698,
            -15.942_394_106_291_4,
        ],
        [
            -41.703_996_131_394_59,
            17.436_398_882_053_13,
            44.354_145_198_728_13,
        ],
        [
            77.162_935_699_427,
            -33.402_358_942_100_92,
            -81.807_309_257_389_93,
        ],
        [
            -71.319_428_244_992_14,
            32.626_064_263_977_23,
            73.209_519_858_032_02,
        ],
        [
            25.131_126_224_773_41,
            -12.242_668_952_385_67,
            -23.070_325_002_871_72,
        ],
    ];
    let t = t.clamp(0.0, 1.0);
    std::array::from_fn(|c| {
        let v = C.iter().rev().fold(0.0, |acc, k| acc * t + k[c]);
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    })
}

/// The error ramp: inferno from 0.1 up, so that a zero error (dark purple) stays
/// distinguishable from "no value" (black). `t ∈ [0, 1]`, clamped.
pub fn error_ramp(t: f64) -> [u8; 3] {
    inferno(0.1 + 0.9 * t.clamp(0.0, 1.0))
}

/// Colours of affordance ids 0..=3 (background, contain, wrap-grasp, support).
pub const AFFORDANCE_COLOURS: [[u8; 3]; 4] =
    [[20, 20, 20], [40, 110, 255], [60, 200, 70], [240, 70, 50]];
/// Colours of boundary ids 0..=2 (none, occlusion, contact).
pub const BOUNDARY_COLOURS: [[u8; 3]; 3] = [[20, 20, 20], [255, 220, 0], [255, 0, 200]];

/// The colour of affordance id `k`; ids above 3 get support's colour (the generator's rule).
pub fn affordance_colour(k: u8) -> [u8; 3] {
    AFFORDANCE_COLOURS[(k as usize).min(3)]
}

/// The colour of boundary id `k`; ids above 2 get the contact colour (the generator's rule).
pub fn boundary_colour(k: u8) -> [u8; 3] {
    BOUNDARY_COLOURS[(k as usize).min(2)]
}

/// Kelly's colours of maximum contrast (K. L. Kelly, "Twenty-two colors of maximum
/// contrast", Color Engineering 3(6), 1965), in his order, without white, black, the
/// olive green that is too close to the dark background, and the orange yellow and
/// greenish yellow that are too close to his yellow and orange.
const KELLY: [[u8; 3]; 17] = [
    [0xF3, 0xC3, 0x00],
    [0x87, 0x56, 0x92],
    [0xF3, 0x84, 0x00],
    [0xA1, 0xCA, 0xF1],
    [0xBE, 0x00, 0x32],
    [0xC2, 0xB2, 0x80],
    [0x84, 0x84, 0x82],
    [0x00, 0x88, 0x56],
    [0xE6, 0x8F, 0xAC],
    [0x00, 0x67, 0xA5],
    [0xF9, 0x93, 0x79],
    [0x60, 0x4E, 0x97],
    [0xB3, 0x44, 0x6C],
    [0x88, 0x2D, 0x17],
    [0x8D, 0xB6, 0x00],
    [0x65, 0x45, 0x22],
    [0xE2, 0x58, 0x22],
];

/// The colour of instance id `k`: 0 (background) is the dark background of the label
/// palettes, 1..=17 are Kelly's contrasting colours, and higher ids step the hue by the
/// golden angle so that neighbouring ids still differ.
pub fn instance_colour(k: u8) -> [u8; 3] {
    match k {
        0 => AFFORDANCE_COLOURS[0],
        k if (k as usize) <= KELLY.len() => KELLY[k as usize - 1],
        k => {
            let h = (k as f64 * 0.618_033_988_749_895).fract();
            hsv(h, 0.7, if k % 2 == 0 { 0.95 } else { 0.75 })
        }
    }
}

/// HSV (all in [0, 1]) to 8-bit RGB (Smith 1978, "Color gamut transform pairs").
fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let h6 = h.rem_euclid(1.0) * 6.0;
    let i = h6.floor();
    let f = h6 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let rgb = match i as u32 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    };
    rgb.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// Depth to colour with turbo over a fixed range `lo..hi` (metres); one range for several
/// images makes them comparable. Missing depth (0 or non-finite) is black.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthColours {
    /// Depth shown as turbo(0), metres.
    pub lo: f64,
    /// Depth shown as turbo(1), metres.
    pub hi: f64,
}

impl DepthColours {
    /// The range `lo..hi`; an empty or inverted range becomes `lo..lo + 1 mm`.
    pub fn new(lo: f64, hi: f64) -> Self {
        if hi > lo {
            Self { lo, hi }
        } else {
            Self { lo, hi: lo + 1e-3 }
        }
    }

    /// A robust common range: the `lo_pct`-th and `hi_pct`-th percentiles (0..=100) of
    /// the valid depths of all `maps` together (`2, 98` ignores stray outliers). Sample
    /// `len * pct / 100` of the sorted values; `0..1` m when nothing is valid.
    pub fn from_percentiles(maps: &[&DepthMap], lo_pct: u32, hi_pct: u32) -> Self {
        let mut v: Vec<f32> = maps
            .iter()
            .flat_map(|m| m.as_slice().iter().copied())
            .filter(|d| is_valid_depth(*d))
            .collect();
        if v.is_empty() {
            return Self::new(0.0, 1.0);
        }
        v.sort_by(f32::total_cmp);
        let at = |pct: u32| v[(v.len() * pct.min(100) as usize / 100).min(v.len() - 1)] as f64;
        Self::new(at(lo_pct), at(hi_pct))
    }

    /// The colour of depth `d` (metres); black when `d` is missing.
    pub fn colour(&self, d: f32) -> [u8; 3] {
        if is_valid_depth(d) {
            turbo((d as f64 - self.lo) / (self.hi - self.lo))
        } else {
            [0, 0, 0]
        }
    }

    /// The whole map in colour.
    pub fn render(&self, depth: &DepthMap) -> RgbImage {
        depth.map(|d| self.colour(d[0]))
    }

    /// The matching colour bar, ticks in metres.
    pub fn colour_bar(&self, label: &str) -> ColourBar {
        ColourBar {
            lo: self.lo,
            hi: self.hi,
            unit: TickUnit::Metres,
            label: label.to_string(),
            map: turbo,
        }
    }
}

/// Absolute depth error |pred − gt| to colour with [`error_ramp`]: 0 dark purple,
/// `max_err_m` and above bright yellow, black where either depth is missing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorColours {
    /// The error shown brightest, metres (e.g. 0.05).
    pub max_err_m: f64,
}

impl ErrorColours {
    /// Errors from 0 to `max_err_m` (metres; a non-positive value becomes 1 mm).
    pub fn new(max_err_m: f64) -> Self {
        Self {
            max_err_m: if max_err_m > 0.0 { max_err_m } else { 1e-3 },
        }
    }

    /// The colour of one pixel's error; black unless both depths are valid.
    pub fn colour(&self, pred: f32, gt: f32) -> [u8; 3] {
        if is_valid_depth(pred) && is_valid_depth(gt) {
            error_ramp((pred as f64 - gt as f64).abs() / self.max_err_m)
        } else {
            [0, 0, 0]
        }
    }

    /// The error image of `pred` against `gt`; fails unless they have one size.
    pub fn render(&self, pred: &DepthMap, gt: &DepthMap) -> Result<RgbImage, CoreError> {
        gt.check_size(pred.size(), "ground-truth depth")?;
        let size = pred.size();
        Ok(RgbImage::from_fn(size, |y, x| {
            self.colour(pred.get(y, x), gt.get(y, x))
        }))
    }

    /// The matching colour bar, ticks in centimetres.
    pub fn colour_bar(&self, label: &str) -> ColourBar {
        ColourBar {
            lo: 0.0,
            hi: self.max_err_m,
            unit: TickUnit::Centimetres,
            label: label.to_string(),
            map: error_ramp,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    #[test]
    fn test_turbo_endpoints() {
        // The published polynomial at 0 and 1 (Mikhailov 2019): dark blue-violet, dark red.
        assert_eq!(turbo(0.0), [35, 23, 27]);
        assert_eq!(turbo(1.0), [144, 13, 0]);
        assert_eq!(turbo(-1.0), turbo(0.0));
        assert_eq!(turbo(2.0), turbo(1.0));
    }

    #[test]
    fn test_turbo_runs_blue_green_red() {
        // Turbo: blue at a quarter, green in the middle, red at the top end.
        let (q, m, e) = (turbo(0.25), turbo(0.5), turbo(1.0));
        assert!(q[2] > q[0], "{q:?}");
        assert!(m[1] > m[0] && m[1] > m[2], "{m:?}");
        assert!(e[0] > e[1] && e[0] > e[2], "{e:?}");
    }

    #[test]
    fn test_turbo_matches_the_blog_coefficients_within_one_level() {
        // The blog's coefficients in power form, rounded: an independent evaluation.
        let blog = |t: f64| -> [u8; 3] {
            let p = |c: [f64; 6]| c.iter().rev().fold(0.0, |a, k| a * t + k);
            [
                p([
                    0.13572138,
                    4.61539260,
                    -42.66032258,
                    132.13108234,
                    -152.94239396,
                    59.28637943,
                ]),
                p([
                    0.09140261,
                    2.19418839,
                    4.84296658,
                    -14.18503333,
                    4.27729857,
                    2.82956604,
                ]),
                p([
                    0.10667330,
                    12.64194608,
                    -60.58204836,
                    110.36276771,
                    -89.90310912,
                    27.34824973,
                ]),
            ]
            .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        };
        for i in 0..=1000 {
            let t = i as f64 / 1000.0;
            let (a, b) = (turbo(t), blog(t));
            for c in 0..3 {
                assert!(
                    (a[c] as i32 - b[c] as i32).abs() <= 1,
                    "t {t}: {a:?} vs {b:?}"
                );
            }
        }
    }

    #[test]
    fn test_inferno_matches_matplotlib_samples() {
        // matplotlib's _inferno_data entries 0, 128 and 255, times 255.
        let samples = [
            (0.0, [0.001462, 0.000466, 0.013866]),
            (128.0 / 255.0, [0.735683, 0.215906, 0.330245]),
            (1.0, [0.988362, 0.998364, 0.644924]),
        ];
        for (t, want) in samples {
            let got = inferno(t);
            for c in 0..3 {
                let w = want[c] * 255.0;
                assert!(
                    (got[c] as f64 - w).abs() <= 4.0,
                    "t {t}: {got:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn test_error_ramp_is_dark_to_bright_and_never_black() {
        let luma = |c: [u8; 3]| 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64;
        let mut prev = -1.0;
        for i in 0..=20 {
            let c = error_ramp(i as f64 / 20.0);
            assert_ne!(c, [0, 0, 0]);
            assert!(luma(c) > prev, "not increasing at {i}: {c:?}");
            prev = luma(c);
        }
    }

    #[test]
    fn test_instance_colours_are_distinct() {
        let all: Vec<[u8; 3]> = (0..=255u8).map(instance_colour).collect();
        assert_eq!(all[0], [20, 20, 20]);
        let dist = |a: [u8; 3], b: [u8; 3]| {
            (0..3)
                .map(|c| (a[c] as i32 - b[c] as i32).abs())
                .sum::<i32>()
        };
        // Every id differs clearly from the background, and the first 17 from each other.
        for (k, c) in all.iter().enumerate().skip(1) {
            assert!(
                dist(*c, all[0]) > 60,
                "id {k} {c:?} too close to the background"
            );
        }
        for i in 1..=17 {
            for j in i + 1..=17 {
                assert!(dist(all[i], all[j]) > 45, "ids {i} and {j}");
            }
        }
        // Neighbouring ids differ everywhere.
        for k in 1..255 {
            assert_ne!(all[k], all[k + 1], "ids {k} and {}", k + 1);
        }
    }

    #[test]
    fn test_depth_colours_percentiles_and_missing() {
        // 100 depths 1..=100 cm plus invalid ones: the 2nd / 98th percentile samples are
        // sorted[2] = 3 cm and sorted[98] = 99 cm.
        let mut v: Vec<f32> = (1..=100).map(|i| i as f32 / 100.0).collect();
        v.extend([0.0, f32::NAN, f32::INFINITY, -1.0]);
        let a = DepthMap::try_new(ImageSize::new(v.len(), 1), v).unwrap();
        let dc = DepthColours::from_percentiles(&[&a], 2, 98);
        assert!(
            (dc.lo - 0.03).abs() < 1e-6 && (dc.hi - 0.99).abs() < 1e-6,
            "{dc:?}"
        );
        assert_eq!(dc.colour(0.0), [0, 0, 0]);
        assert_eq!(dc.colour(f32::NAN), [0, 0, 0]);
        assert_eq!(dc.colour(f32::INFINITY), [0, 0, 0]);
        assert_eq!(dc.colour(0.03), turbo(0.0));
        assert_eq!(dc.colour(5.0), turbo(1.0));
        let empty = DepthMap::filled(ImageSize::new(2, 2), 0.0);
        assert_eq!(
            DepthColours::from_percentiles(&[&empty], 2, 98),
            DepthColours::new(0.0, 1.0)
        );
        assert_eq!(DepthColours::new(0.5, 0.5).hi, 0.5 + 1e-3);
    }

    #[test]
    fn test_error_colours() {
        let e = ErrorColours::new(0.05);
        assert_eq!(e.colour(0.5, 0.5), error_ramp(0.0));
        assert_eq!(e.colour(0.5, 0.6), error_ramp(1.0));
        let half = (0.6f32 as f64 - 0.575f32 as f64).abs() / 0.05;
        assert_eq!(e.colour(0.6, 0.575), error_ramp(half));
        assert_eq!(e.colour(0.0, 0.5), [0, 0, 0]);
        assert_eq!(e.colour(0.5, f32::NAN), [0, 0, 0]);
        let p = DepthMap::filled(ImageSize::new(3, 2), 0.5);
        let g = DepthMap::filled(ImageSize::new(2, 3), 0.5);
        assert!(e.render(&p, &g).is_err());
        assert_eq!(e.render(&p, &p).unwrap().at(1, 2), error_ramp(0.0));
    }
}
