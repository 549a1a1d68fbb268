//! Depth-completion metrics (DESIGN.md "Metrics"; A4T paper, Table II; the same set
//! ClearGrasp reports, Sajjan et al., ICRA 2020, §V, and its `utils/utils.py`
//! `compute_errors`):
//!
//! On the evaluated pixels E = region mask ∧ valid ground truth (finite, > 0), with
//! prediction p and ground truth g in metres:
//! - RMSE = √(mean (p − g)²), m;
//! - REL = mean |p − g| / g;
//! - MAE = mean |p − g|, m;
//! - δ_t = 100 · |{max(p/g, g/p) < t}| / |E|, t ∈ {1.05, 1.10, 1.25}, percent.
//!
//! Per image, then averaged over the images in which the region has evaluated pixels.
//!
//! **A missing prediction** (0, negative or non-finite) **counts as a failure**: it enters
//! as p = 0, so it contributes g to the absolute error, g² to the squared error, 1 to REL,
//! and fails every δ. This is [`MissingPrediction::Failure`], the default, for every
//! method's output (DESIGN.md: "a prediction of 0 counts as a failure").
//!
//! The "raw sensor depth" rows of the table in `shared/data/README.md` were computed on the
//! pixels where the raw depth is valid too, i.e. [`MissingPrediction::Exclude`]: that
//! convention reproduces all four rows to the printed precision, counting the holes as
//! failures does not (frame 080 at 256x144: RMSE 0.345 m, δ1.25 53 % instead of 0.0606 m,
//! 97.7 %; 45 % of its evaluated pixels have no raw depth). The depth2depth-output rows
//! have no missing pixels, so they are the same under both. Use `Exclude` only to describe
//! a sensor's accuracy where it measures, and report [`DepthMetrics::num_missing`] beside
//! it; `tests/depth2depth_table.rs` checks every row of that table.

use crate::EvalError;
use crate::error::check_size;
use a4t_core::labels::Affordance;
use a4t_core::{DepthMap, LabelMap};
use serde::{Deserialize, Serialize};

/// δ thresholds of the paper's Table II.
pub const DELTA_THRESHOLDS: [f64; 3] = [1.05, 1.10, 1.25];

/// How a missing prediction (0 or non-finite) enters the metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingPrediction {
    /// As p = 0: error g, REL 1, fails every δ (DESIGN.md: "a prediction of 0 counts as a
    /// failure"). Use this for every method's output.
    #[default]
    Failure,
    /// Not evaluated: the pixel is dropped from E. Only for describing a raw sensor's
    /// accuracy where it measures (the convention of the raw rows of the data README).
    Exclude,
}

/// Evaluated region of an image, from the affordance label map (paper Table II columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DepthRegion {
    /// Every labelled (non-background) pixel: the whole object mask.
    All,
    /// Label 1.
    Contain,
    /// Label 2.
    WrapGrasp,
    /// Label 3.
    Support,
}

impl DepthRegion {
    /// The regions in Table II's column order.
    pub const ALL: [DepthRegion; 4] = [
        DepthRegion::All,
        DepthRegion::Contain,
        DepthRegion::WrapGrasp,
        DepthRegion::Support,
    ];

    /// Name as in the tables.
    pub const fn name(self) -> &'static str {
        match self {
            Self::All => "all",
            Self::Contain => "contain",
            Self::WrapGrasp => "wrap-grasp",
            Self::Support => "support",
        }
    }

    /// Whether a pixel with affordance label `label` belongs to the region.
    pub fn contains(self, label: u8) -> bool {
        match self {
            Self::All => label != Affordance::Background.id(),
            Self::Contain => label == Affordance::Contain.id(),
            Self::WrapGrasp => label == Affordance::WrapGrasp.id(),
            Self::Support => label == Affordance::Support.id(),
        }
    }

    const fn index(self) -> usize {
        self as usize
    }
}

/// Depth metrics of one image (or their mean over images).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthMetrics {
    /// Root mean square error, metres.
    pub rmse_m: f64,
    /// Mean relative absolute error |p − g| / g.
    pub rel: f64,
    /// Mean absolute error, metres.
    pub mae_m: f64,
    /// % of pixels with max(p/g, g/p) < 1.05.
    pub delta_105_pct: f64,
    /// % of pixels with max(p/g, g/p) < 1.10.
    pub delta_110_pct: f64,
    /// % of pixels with max(p/g, g/p) < 1.25.
    pub delta_125_pct: f64,
    /// Evaluated pixels (summed over images for a mean).
    pub num_pixels: usize,
    /// Pixels of mask ∧ valid ground truth without a valid prediction (included in
    /// `num_pixels` under [`MissingPrediction::Failure`], dropped under `Exclude`).
    pub num_missing: usize,
}

impl DepthMetrics {
    /// Metrics on the pixels where `mask` ≠ 0 and `gt` is valid, missing predictions
    /// counted as failures. `Ok(None)` when no pixel is evaluated; an error when the sizes
    /// differ.
    pub fn compute(
        pred: &DepthMap,
        gt: &DepthMap,
        mask: &LabelMap,
    ) -> Result<Option<Self>, EvalError> {
        Self::compute_with(pred, gt, mask, |l| l != 0, MissingPrediction::Failure)
    }

    /// Metrics on the pixels of `region` of the affordance map `labels`.
    pub fn compute_region(
        pred: &DepthMap,
        gt: &DepthMap,
        labels: &LabelMap,
        region: DepthRegion,
    ) -> Result<Option<Self>, EvalError> {
        Self::compute_with(
            pred,
            gt,
            labels,
            |l| region.contains(l),
            MissingPrediction::Failure,
        )
    }

    /// The general form: pixels whose label satisfies `select`, with `missing` deciding
    /// how missing predictions enter.
    pub fn compute_with(
        pred: &DepthMap,
        gt: &DepthMap,
        labels: &LabelMap,
        select: impl Fn(u8) -> bool,
        missing: MissingPrediction,
    ) -> Result<Option<Self>, EvalError> {
        check_size("predicted depth", gt.size(), pred.size())?;
        check_size("mask", gt.size(), labels.size())?;
        let mut n = 0usize;
        let mut num_missing = 0usize;
        let (mut se, mut ae, mut re) = (0.0f64, 0.0f64, 0.0f64);
        let mut hits = [0usize; 3];
        for ((&p, &g), &l) in pred
            .as_slice()
            .iter()
            .zip(gt.as_slice())
            .zip(labels.as_slice())
        {
            if !select(l) || !a4t_core::image::is_valid_depth(g) {
                continue;
            }
            let p_valid = a4t_core::image::is_valid_depth(p);
            if !p_valid {
                num_missing += 1;
                if missing == MissingPrediction::Exclude {
                    continue;
                }
            }
            let (p, g) = (if p_valid { p as f64 } else { 0.0 }, g as f64);
            let e = (p - g).abs();
            n += 1;
            se += e * e;
            ae += e;
            re += e / g;
            if p_valid {
                let ratio = (p / g).max(g / p);
                for (h, t) in hits.iter_mut().zip(DELTA_THRESHOLDS) {
                    if ratio < t {
                        *h += 1;
                    }
                }
            }
        }
        if n == 0 {
            // Nothing evaluated (under `Exclude` also when every prediction is missing).
            return Ok(None);
        }
        let nf = n as f64;
        let pct = |h: usize| 100.0 * h as f64 / nf;
        Ok(Some(Self {
            rmse_m: (se / nf).sqrt(),
            rel: re / nf,
            mae_m: ae / nf,
            delta_105_pct: pct(hits[0]),
            delta_110_pct: pct(hits[1]),
            delta_125_pct: pct(hits[2]),
            num_pixels: n,
            num_missing,
        }))
    }

    /// The six values in Table II's order: RMSE, REL, MAE, δ1.05, δ1.10, δ1.25.
    pub fn values(&self) -> [f64; 6] {
        [
            self.rmse_m,
            self.rel,
            self.mae_m,
            self.delta_105_pct,
            self.delta_110_pct,
            self.delta_125_pct,
        ]
    }

    /// Unweighted mean over images (every image counts once, whatever its pixel count);
    /// `None` for an empty slice. `num_pixels` is the total.
    pub fn mean(per_image: &[DepthMetrics]) -> Option<Self> {
        if per_image.is_empty() {
            return None;
        }
        let k = per_image.len() as f64;
        let avg = |f: fn(&DepthMetrics) -> f64| per_image.iter().map(f).sum::<f64>() / k;
        Some(Self {
            rmse_m: avg(|m| m.rmse_m),
            rel: avg(|m| m.rel),
            mae_m: avg(|m| m.mae_m),
            delta_105_pct: avg(|m| m.delta_105_pct),
            delta_110_pct: avg(|m| m.delta_110_pct),
            delta_125_pct: avg(|m| m.delta_125_pct),
            num_pixels: per_image.iter().map(|m| m.num_pixels).sum(),
            num_missing: per_image.iter().map(|m| m.num_missing).sum(),
        })
    }
}

/// Collects per-image metrics per region and averages them over images (DESIGN.md:
/// "per image then averaged over images"). An image counts for a region only if the
/// region has evaluated pixels in it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DepthAccumulator {
    per_region: [Vec<DepthMetrics>; 4],
}

impl DepthAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates one image on the four regions of its affordance map `labels` (for data
    /// with only an object mask, pass the mask: it fills the `all` region).
    pub fn add_image(
        &mut self,
        pred: &DepthMap,
        gt: &DepthMap,
        labels: &LabelMap,
    ) -> Result<(), EvalError> {
        for region in DepthRegion::ALL {
            if let Some(m) = DepthMetrics::compute_region(pred, gt, labels, region)? {
                self.add(region, m);
            }
        }
        Ok(())
    }

    /// Adds one image's metrics for `region`.
    pub fn add(&mut self, region: DepthRegion, metrics: DepthMetrics) {
        self.per_region[region.index()].push(metrics);
    }

    /// Mean over the images that had pixels of `region`; `None` if there were none.
    pub fn mean(&self, region: DepthRegion) -> Option<DepthMetrics> {
        DepthMetrics::mean(&self.per_region[region.index()])
    }

    /// Number of images that contributed to `region`.
    pub fn num_images(&self, region: DepthRegion) -> usize {
        self.per_region[region.index()].len()
    }

    /// The per-image metrics of `region`, in the order they were added.
    pub fn per_image(&self, region: DepthRegion) -> &[DepthMetrics] {
        &self.per_region[region.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    fn img(w: usize, h: usize, v: Vec<f32>) -> DepthMap {
        DepthMap::try_new(ImageSize::new(w, h), v).unwrap()
    }
    fn labels(w: usize, h: usize, v: Vec<u8>) -> LabelMap {
        LabelMap::try_new(ImageSize::new(w, h), v).unwrap()
    }

    #[test]
    fn test_hand_computed_values() {
        // g = 1, 2, 2, 4 ; p = 1.02, 2.3, 0 (missing), 4 ; 5th pixel masked out, 6th gt invalid.
        // errors: 0.02, 0.3, 2 (p = 0 → |g|), 0
        // RMSE = √((0.0004 + 0.09 + 4 + 0)/4) = √1.0226 ; MAE = 2.32/4 = 0.58
        // REL = (0.02 + 0.15 + 1 + 0)/4 = 0.2925
        // ratios: 1.02, 1.15, fail, 1 → δ1.05: 2/4, δ1.10: 2/4, δ1.25: 3/4
        let gt = img(3, 2, vec![1.0, 2.0, 2.0, 4.0, 3.0, 0.0]);
        let pred = img(3, 2, vec![1.02, 2.3, 0.0, 4.0, 9.0, 1.0]);
        let mask = labels(3, 2, vec![1, 2, 3, 255, 0, 1]);
        let m = DepthMetrics::compute(&pred, &gt, &mask).unwrap().unwrap();
        assert_eq!((m.num_pixels, m.num_missing), (4, 1));
        // f32 inputs: 1.02f32 and 2.3f32 are off by ~1e-8.
        assert!((m.rmse_m - 1.0226f64.sqrt()).abs() < 1e-7, "{m:?}");
        assert!((m.mae_m - 0.58).abs() < 1e-7);
        assert!((m.rel - 0.2925).abs() < 1e-7);
        assert_eq!(
            (m.delta_105_pct, m.delta_110_pct, m.delta_125_pct),
            (50.0, 50.0, 75.0)
        );
        // Excluding the missing prediction: 3 pixels, errors 0.02, 0.3, 0.
        let e =
            DepthMetrics::compute_with(&pred, &gt, &mask, |l| l != 0, MissingPrediction::Exclude)
                .unwrap()
                .unwrap();
        assert_eq!((e.num_pixels, e.num_missing), (3, 1));
        assert!((e.mae_m - 0.32 / 3.0).abs() < 1e-7);
        assert!((e.delta_125_pct - 100.0).abs() < 1e-12);
    }

    #[test]
    fn test_nan_prediction_is_a_failure_and_ratio_is_symmetric() {
        // g = 2: p = 1.8 → g/p = 1.111 (fails 1.10, passes 1.25); p = NaN → failure.
        let gt = img(2, 1, vec![2.0, 2.0]);
        let pred = img(2, 1, vec![1.8, f32::NAN]);
        let mask = labels(2, 1, vec![1, 1]);
        let m = DepthMetrics::compute(&pred, &gt, &mask).unwrap().unwrap();
        assert_eq!((m.delta_110_pct, m.delta_125_pct), (0.0, 50.0));
        assert!(m.rmse_m.is_finite() && (m.mae_m - (0.2 + 2.0) / 2.0).abs() < 1e-6);
    }

    #[test]
    fn test_regions_and_per_image_averaging() {
        // Image A: contain pixel err 0.1, wrap pixel err 0.3. Image B: contain pixel err 0.5.
        let gt = img(2, 1, vec![1.0, 1.0]);
        let a = img(2, 1, vec![1.1, 1.3]);
        let la = labels(2, 1, vec![1, 2]);
        let b = img(2, 1, vec![1.5, 1.0]);
        let lb = labels(2, 1, vec![1, 0]);
        let mut acc = DepthAccumulator::new();
        acc.add_image(&a, &gt, &la).unwrap();
        acc.add_image(&b, &gt, &lb).unwrap();
        let contain = acc.mean(DepthRegion::Contain).unwrap();
        assert!((contain.mae_m - 0.3).abs() < 1e-6, "{contain:?}");
        let all = acc.mean(DepthRegion::All).unwrap();
        // A: MAE 0.2, RMSE √0.05; B: MAE 0.5, RMSE 0.5 → means over images.
        assert!((all.mae_m - 0.35).abs() < 1e-6);
        assert!((all.rmse_m - (0.05f64.sqrt() + 0.5) / 2.0).abs() < 1e-6);
        assert_eq!(acc.num_images(DepthRegion::WrapGrasp), 1);
        assert!(acc.mean(DepthRegion::Support).is_none());
    }

    #[test]
    fn test_size_mismatch_and_empty_mask() {
        let gt = img(2, 1, vec![1.0, 1.0]);
        let bad = img(1, 2, vec![1.0, 1.0]);
        let mask = labels(2, 1, vec![0, 0]);
        assert!(matches!(
            DepthMetrics::compute(&bad, &gt, &mask),
            Err(EvalError::SizeMismatch(_))
        ));
        assert!(DepthMetrics::compute(&gt, &gt, &mask).unwrap().is_none());
    }
}
