//! Weighted F-measure F^w_β of Margolin, Zelnik-Manor, Tal, "How to Evaluate Foreground
//! Maps?", CVPR 2014, transcribed from the authors' MATLAB `WFb.m`:
//!
//! ```text
//! E = |FG − GT|
//! [Dst, IDXT] = bwdist(GT)                       % distance to / index of nearest GT pixel
//! Et = E;  Et(~GT) = Et(IDXT(~GT))               % pixel dependency, edges of the region
//! EA = imfilter(Et, fspecial('gaussian', 7, 5))  % correlation, 'same', zero padding
//! MIN_E_EA = E;  MIN_E_EA(GT & EA < E) = EA(GT & EA < E)
//! B = 1;  B(~GT) = 2 − exp(log(1 − 0.5) / 5 · Dst(~GT))   % pixel importance
//! Ew = MIN_E_EA · B
//! TPw = Σ GT − Σ Ew(GT);  FPw = Σ Ew(~GT)
//! R = 1 − mean(Ew(GT));  P = TPw / (eps + TPw + FPw)
//! Q = (1 + β²) · R · P / (eps + R + β² · P)
//! ```
//!
//! with MATLAB's `eps` = 2⁻⁵². Computed in f64 throughout, as PySODMetrics' `cal_wfm`
//! (against which DESIGN.md's reference values were checked); MATLAB's `bwdist` returns
//! single precision, which changes results only near 1e-8. No min-max normalisation of
//! the prediction (PySODMetrics' `step()` does one, WFb.m does not).
//!
//! For affordances (A4T paper, Table I; DESIGN.md "Metrics"): β² = 1, binary maps
//! prediction == class vs ground truth == class, computed only on images whose ground truth
//! has the class, averaged over those images, then over classes. The IIT-AFF evaluation
//! script's stale per-image buffer (images without the class reuse an old score) is not
//! reproduced.

use crate::EvalError;
use crate::error::check_size;
use a4t_core::labels::Affordance;
use a4t_core::{ImageSize, LabelMap};
use serde::{Deserialize, Serialize};

/// β² of the A4T paper's F^w_β (β = 1).
pub const BETA2: f64 = 1.0;

/// Exact Euclidean distance transform of a binary image with, for every pixel, the
/// linear index of a nearest foreground pixel (MATLAB `[D, IDX] = bwdist(BW)`).
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceTransform {
    /// Euclidean distance to the nearest foreground pixel (0 on the foreground).
    pub distance: Vec<f64>,
    /// Linear index `y·W + x` of that pixel (the pixel itself on the foreground).
    pub nearest: Vec<usize>,
}

/// Lower envelope of parabolas `(x − q)² + f(q)` over the sites `(q, f(q))` (finite f,
/// increasing q), evaluated at `x = 0..n`: `(squared distance, q)` per x.
/// Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions", Theory of
/// Computing 8(19), 2012, Algorithm "DT(f)" (one dimension).
fn lower_envelope(sites: &[(usize, f64)], n: usize, out: &mut Vec<(f64, usize)>) {
    out.clear();
    let mut v: Vec<(usize, f64)> = Vec::with_capacity(sites.len());
    let mut z: Vec<f64> = Vec::with_capacity(sites.len() + 1);
    for &(q, fq) in sites {
        loop {
            let Some(&(p, fp)) = v.last() else {
                v.push((q, fq));
                z.push(f64::NEG_INFINITY);
                break;
            };
            let (qf, pf) = (q as f64, p as f64);
            let s = ((fq + qf * qf) - (fp + pf * pf)) / (2.0 * qf - 2.0 * pf);
            if s <= *z.last().unwrap_or(&f64::NEG_INFINITY) {
                v.pop();
                z.pop();
            } else {
                v.push((q, fq));
                z.push(s);
                break;
            }
        }
    }
    z.push(f64::INFINITY);
    let mut k = 0;
    for x in 0..n {
        let xf = x as f64;
        while z[k + 1] < xf {
            k += 1;
        }
        let (q, fq) = v[k];
        let d = xf - q as f64;
        out.push((d * d + fq, q));
    }
}

/// The exact Euclidean distance transform of `foreground` (row-major, `size`), with the
/// nearest foreground pixel of every pixel; `None` if there is no foreground pixel.
/// Two separable passes of Felzenszwalb & Huttenlocher (2012): nearest foreground row per
/// column, then the lower envelope along each row. Ties between equally near pixels go to
/// the one found first (lower column, then the nearer row from above); MATLAB's Maurer et
/// al. algorithm may break them differently, which changes no distance.
pub fn distance_transform(size: ImageSize, foreground: &[bool]) -> Option<DistanceTransform> {
    let (w, h) = (size.width, size.height);
    if foreground.len() != w * h || !foreground.iter().any(|&b| b) {
        return None;
    }
    // Column pass: squared vertical distance and row of the nearest foreground pixel.
    let mut g = vec![f64::INFINITY; w * h];
    let mut row_of = vec![usize::MAX; w * h];
    for x in 0..w {
        let mut last: Option<usize> = None;
        for y in 0..h {
            if foreground[y * w + x] {
                last = Some(y);
            }
            if let Some(r) = last {
                let d = (y - r) as f64;
                g[y * w + x] = d * d;
                row_of[y * w + x] = r;
            }
        }
        let mut next: Option<usize> = None;
        for y in (0..h).rev() {
            if foreground[y * w + x] {
                next = Some(y);
            }
            if let Some(r) = next {
                let d = (r - y) as f64;
                // Strictly nearer only: the upper one wins ties.
                if d * d < g[y * w + x] {
                    g[y * w + x] = d * d;
                    row_of[y * w + x] = r;
                }
            }
        }
    }
    // Row pass.
    let mut distance = vec![0.0; w * h];
    let mut nearest = vec![0usize; w * h];
    let mut sites = Vec::with_capacity(w);
    let mut env = Vec::with_capacity(w);
    for y in 0..h {
        sites.clear();
        sites.extend(
            (0..w)
                .filter(|&q| g[y * w + q].is_finite())
                .map(|q| (q, g[y * w + q])),
        );
        // Some column has foreground, so every row has at least one site.
        lower_envelope(&sites, w, &mut env);
        for (x, &(d2, q)) in env.iter().enumerate() {
            distance[y * w + x] = d2.sqrt();
            nearest[y * w + x] = row_of[y * w + q] * w + q;
        }
    }
    Some(DistanceTransform { distance, nearest })
}

/// MATLAB `fspecial('gaussian', n, sigma)` for odd `n`: `exp(−(x² + y²)/(2σ²))` on
/// `x, y ∈ −(n−1)/2..=(n−1)/2`, values below `eps·max` zeroed, normalised to sum 1.
/// Row-major `n × n`.
pub fn matlab_gaussian(n: usize, sigma: f64) -> Vec<f64> {
    let r = (n as f64 - 1.0) / 2.0;
    let mut k: Vec<f64> = (0..n * n)
        .map(|i| {
            let (y, x) = ((i / n) as f64 - r, (i % n) as f64 - r);
            (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let max = k.iter().cloned().fold(0.0, f64::max);
    for v in k.iter_mut() {
        if *v < f64::EPSILON * max {
            *v = 0.0;
        }
    }
    let sum: f64 = k.iter().sum();
    if sum != 0.0 {
        for v in k.iter_mut() {
            *v /= sum;
        }
    }
    k
}

/// MATLAB `imfilter(src, kernel)` with its defaults: correlation, output the size of
/// `src` ('same'), zero padding. `kernel` is `n × n`, odd `n`, centred.
pub fn imfilter_zero_same(size: ImageSize, src: &[f64], kernel: &[f64], n: usize) -> Vec<f64> {
    let (w, h) = (size.width as isize, size.height as isize);
    let r = (n / 2) as isize;
    let mut dst = vec![0.0; src.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for i in -r..=r {
                let yy = y + i;
                if yy < 0 || yy >= h {
                    continue;
                }
                for j in -r..=r {
                    let xx = x + j;
                    if xx < 0 || xx >= w {
                        continue;
                    }
                    acc += kernel[((i + r) as usize) * n + (j + r) as usize]
                        * src[(yy * w + xx) as usize];
                }
            }
            dst[(y * w + x) as usize] = acc;
        }
    }
    dst
}

/// F^w_β of the foreground map `pred` (values in [0, 1]) against the binary ground truth
/// `gt`, both row-major of `size`, with β² = `beta2` (WFb.m; see the module doc).
/// Errors: lengths that do not match `size`, a prediction outside [0, 1] or NaN, or a
/// ground truth without foreground (WFb.m would return NaN).
pub fn weighted_f_measure_beta(
    size: ImageSize,
    pred: &[f64],
    gt: &[bool],
    beta2: f64,
) -> Result<f64, EvalError> {
    let n = size.area();
    for (what, len) in [("prediction", pred.len()), ("ground truth", gt.len())] {
        if len != n {
            // A flat buffer: its length shown as a one-row image.
            return Err(a4t_core::SizeMismatch {
                what: if what == "prediction" {
                    "F-measure prediction".into()
                } else {
                    "F-measure ground truth".into()
                },
                expected: size,
                actual: ImageSize::new(len, 1),
            }
            .into());
        }
    }
    if let Some(i) = pred.iter().position(|v| !(0.0..=1.0).contains(v)) {
        return Err(EvalError::InvalidValue {
            what: "F-measure prediction",
            index: i,
            value: pred[i],
            reason: "must lie in [0, 1] (WFb.m)",
        });
    }
    let dt = distance_transform(size, gt).ok_or(EvalError::EmptyGroundTruth {
        what: "weighted F-measure",
    })?;
    let e: Vec<f64> = pred
        .iter()
        .zip(gt)
        .map(|(&p, &g)| (p - if g { 1.0 } else { 0.0 }).abs())
        .collect();
    let et: Vec<f64> = (0..n)
        .map(|i| if gt[i] { e[i] } else { e[dt.nearest[i]] })
        .collect();
    let kernel = matlab_gaussian(7, 5.0);
    let ea = imfilter_zero_same(size, &et, &kernel, 7);
    let (mut sum_gt, mut ew_gt, mut ew_bg) = (0.0, 0.0, 0.0);
    for i in 0..n {
        if gt[i] {
            let min_e_ea = if ea[i] < e[i] { ea[i] } else { e[i] };
            sum_gt += 1.0;
            ew_gt += min_e_ea; // B = 1 on the foreground
        } else {
            let b = 2.0 - ((1.0f64 - 0.5).ln() / 5.0 * dt.distance[i]).exp();
            ew_bg += e[i] * b;
        }
    }
    let eps = f64::EPSILON;
    let tpw = sum_gt - ew_gt;
    let fpw = ew_bg;
    let r = 1.0 - ew_gt / sum_gt;
    let p = tpw / (eps + tpw + fpw);
    Ok((1.0 + beta2) * (r * p) / (eps + r + beta2 * p))
}

/// F^w_β with β = 1 ([`BETA2`]), as the A4T paper reports it.
pub fn weighted_f_measure(size: ImageSize, pred: &[f64], gt: &[bool]) -> Result<f64, EvalError> {
    weighted_f_measure_beta(size, pred, gt, BETA2)
}

/// F^w_1 of each foreground affordance class (contain, wrap-grasp, support, in
/// [`Affordance::FOREGROUND`] order) on binary maps `pred == class` vs `gt == class`;
/// `None` for a class absent from `gt` (it is not evaluated on this image).
pub fn affordance_fw(pred: &LabelMap, gt: &LabelMap) -> Result<[Option<f64>; 3], EvalError> {
    check_size("predicted affordance map", gt.size(), pred.size())?;
    let mut out = [None; 3];
    for (slot, class) in out.iter_mut().zip(Affordance::FOREGROUND) {
        let id = class.id();
        let g: Vec<bool> = gt.as_slice().iter().map(|&l| l == id).collect();
        if !g.iter().any(|&b| b) {
            continue;
        }
        let p: Vec<f64> = pred
            .as_slice()
            .iter()
            .map(|&l| if l == id { 1.0 } else { 0.0 })
            .collect();
        *slot = Some(weighted_f_measure(gt.size(), &p, &g)?);
    }
    Ok(out)
}

/// Averages [`affordance_fw`] over images per class (only images whose ground truth has
/// the class), then over classes: the numbers of the A4T paper's Table I.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AffordanceFwAccumulator {
    sum: [f64; 3],
    count: [usize; 3],
}

impl AffordanceFwAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates one image's predicted affordance map against its ground truth.
    pub fn add_image(&mut self, pred: &LabelMap, gt: &LabelMap) -> Result<(), EvalError> {
        let scores = affordance_fw(pred, gt)?;
        for (i, s) in scores.iter().enumerate() {
            if let Some(s) = s {
                self.sum[i] += s;
                self.count[i] += 1;
            }
        }
        Ok(())
    }

    fn slot(class: Affordance) -> Option<usize> {
        Affordance::FOREGROUND.iter().position(|&c| c == class)
    }

    /// Mean F^w_1 of `class` over the images that contain it; `None` if none did or
    /// `class` is background.
    pub fn class_mean(&self, class: Affordance) -> Option<f64> {
        let i = Self::slot(class)?;
        (self.count[i] > 0).then(|| self.sum[i] / self.count[i] as f64)
    }

    /// Images that contained `class`.
    pub fn num_images(&self, class: Affordance) -> usize {
        Self::slot(class).map_or(0, |i| self.count[i])
    }

    /// Mean of the class means over the classes seen at least once; `None` if none was.
    pub fn average(&self) -> Option<f64> {
        let means: Vec<f64> = Affordance::FOREGROUND
            .iter()
            .filter_map(|&c| self.class_mean(c))
            .collect();
        (!means.is_empty()).then(|| means.iter().sum::<f64>() / means.len() as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    const S: ImageSize = ImageSize::new(20, 20);

    /// DESIGN.md's ground truth: rows and columns 5..15 (exclusive) of a 20x20 image.
    fn square(shift: usize) -> Vec<bool> {
        (0..400)
            .map(|i| {
                let (y, x) = (i / 20, i % 20);
                (5 + shift..15 + shift).contains(&y) && (5 + shift..15 + shift).contains(&x)
            })
            .collect()
    }

    fn as_f64(m: &[bool], v: f64) -> Vec<f64> {
        m.iter().map(|&b| if b { v } else { 0.0 }).collect()
    }

    #[test]
    fn test_design_reference_values() -> Result<(), EvalError> {
        let gt = square(0);
        let shifted = weighted_f_measure(S, &as_f64(&square(1), 1.0), &gt)?;
        assert!((shifted - 0.8405782934695486).abs() < 1e-9, "{shifted:.16}");
        let half = weighted_f_measure(S, &as_f64(&gt, 0.5), &gt)?;
        assert!((half - 0.6666666666666665).abs() < 1e-9, "{half:.16}");
        let perfect = weighted_f_measure(S, &as_f64(&gt, 1.0), &gt)?;
        assert!((perfect - 1.0).abs() < 1e-9, "{perfect:.16}");
        let zeros = weighted_f_measure(S, &[0.0; 400], &gt)?;
        assert!(zeros.abs() < 1e-9, "{zeros:e}");
        println!(
            "F^w_1: shifted {shifted:.16}, half {half:.16}, perfect {perfect:.16}, zeros {zeros:e}"
        );
        Ok(())
    }

    #[test]
    fn test_bad_inputs() {
        let gt = square(0);
        let mut p = as_f64(&gt, 1.0);
        p[3] = 1.5;
        assert!(matches!(
            weighted_f_measure(S, &p, &gt),
            Err(EvalError::InvalidValue { index: 3, .. })
        ));
        p[3] = f64::NAN;
        assert!(weighted_f_measure(S, &p, &gt).is_err());
        assert!(matches!(
            weighted_f_measure(S, &[0.0; 400], &[false; 400]),
            Err(EvalError::EmptyGroundTruth { .. })
        ));
        assert!(matches!(
            weighted_f_measure(S, &[0.0; 399], &gt),
            Err(EvalError::SizeMismatch(_))
        ));
    }

    #[test]
    fn test_distance_transform_matches_brute_force() {
        let size = ImageSize::new(23, 17);
        let mut state = 12345u64;
        for trial in 0..20 {
            let fg: Vec<bool> = (0..size.area())
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 33) % 97 < 3 + trial
                })
                .collect();
            let Some(dt) = distance_transform(size, &fg) else {
                continue;
            };
            for i in 0..size.area() {
                let (y, x) = ((i / 23) as f64, (i % 23) as f64);
                let best = (0..size.area())
                    .filter(|&j| fg[j])
                    .map(|j| ((j / 23) as f64 - y).hypot((j % 23) as f64 - x))
                    .fold(f64::INFINITY, f64::min);
                assert!((dt.distance[i] - best).abs() < 1e-12, "pixel {i}");
                let j = dt.nearest[i];
                assert!(fg[j]);
                let dj = ((j / 23) as f64 - y).hypot((j % 23) as f64 - x);
                assert!((dj - best).abs() < 1e-12);
            }
        }
        assert!(distance_transform(size, &vec![false; size.area()]).is_none());
    }

    #[test]
    fn test_gaussian_and_zero_padded_filter() {
        let k = matlab_gaussian(7, 5.0);
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // Corner over centre: exp(−(9 + 9)/50).
        assert!((k[0] / k[24] - (-0.36f64).exp()).abs() < 1e-15);
        let s = ImageSize::new(9, 8);
        let ones = vec![1.0; s.area()];
        let f = imfilter_zero_same(s, &ones, &k, 7);
        // Interior pixel sees the whole kernel; the corner sees rows/cols 3..7 of it only.
        assert!((f[4 * 9 + 4] - 1.0).abs() < 1e-15);
        let quadrant: f64 = (3..7)
            .flat_map(|i| (3..7).map(move |j| (i, j)))
            .map(|(i, j)| k[i * 7 + j])
            .sum();
        assert!((f[0] - quadrant).abs() < 1e-15);
    }

    #[test]
    fn test_per_class_skips_absent_classes() -> Result<(), EvalError> {
        // Image 1: contain perfect, wrap-grasp absent from both. Image 2: contain absent in
        // the ground truth but predicted (must not count), support predicted as nothing (0).
        let size = S;
        let contain = square(0);
        let gt1 = LabelMap::try_new(size, contain.iter().map(|&b| b as u8).collect()).unwrap();
        let gt2 = LabelMap::try_new(size, contain.iter().map(|&b| 3 * b as u8).collect()).unwrap();
        let pred2 = LabelMap::try_new(size, contain.iter().map(|&b| b as u8).collect()).unwrap();
        let mut acc = AffordanceFwAccumulator::new();
        acc.add_image(&gt1, &gt1)?;
        acc.add_image(&pred2, &gt2)?;
        assert_eq!(acc.class_mean(Affordance::Contain), Some(1.0));
        assert_eq!(acc.num_images(Affordance::Contain), 1);
        assert!(acc.class_mean(Affordance::WrapGrasp).is_none());
        let support = acc.class_mean(Affordance::Support).unwrap();
        assert!(support.abs() < 1e-9);
        // Mean over the two classes seen: (1 + 0) / 2.
        assert!((acc.average().unwrap() - 0.5).abs() < 1e-9);
        Ok(())
    }
}
