//! RANSAC (Fischler & Bolles, "Random Sample Consensus", CACM 24(6), 1981), laid out as
//! kornia-rs's `kornia-3d/src/ransac`: an [`Estimator`] (minimal fit, residual, refit), a
//! [`Sampler`] (which points form a hypothesis), consensus by inlier count with the
//! truncated squared-residual sum (MSAC, Torr & Zisserman, CVIU 78, 2000) as tie-break,
//! a [`RansacConfig`] and an owned [`RansacResult`].
//!
//! The two plane variants of DESIGN.md ("RANSAC plane fitting") are [`fit_plane_ransac`]
//! (3-point samples, plane from the cross product, least-squares refit) and
//! [`fit_plane_with_normal_ransac`] (normal fixed to the table's, 1-point samples for the
//! offset, median refit).

mod config;
mod plane;
mod result;

pub use config::RansacConfig;
pub use plane::{
    FixedNormalPlaneEstimator, PlaneEstimator, fit_plane_ransac, fit_plane_with_normal_ransac,
};
pub use result::RansacResult;

use crate::GeomError;
use crate::rng::SplitMix64;

/// A model family RANSAC can fit.
pub trait Estimator {
    /// The fitted model.
    type Model: Clone;
    /// Points in a minimal sample.
    const SAMPLE_SIZE: usize;
    /// Human-readable name for errors.
    const NAME: &'static str;
    /// The model through the points `sample` (indices into `points`); `None` if degenerate.
    fn fit_sample(&self, points: &[[f64; 3]], sample: &[usize]) -> Option<Self::Model>;
    /// The residual of `point` under `model` (a distance, ≥ 0).
    fn residual(&self, model: &Self::Model, point: [f64; 3]) -> f64;
    /// The model refitted on the points whose `inliers` flag is set; `None` if that fails
    /// (RANSAC then keeps the sample model).
    fn refit(&self, points: &[[f64; 3]], inliers: &[bool]) -> Option<Self::Model>;
}

/// Draws the index sets of hypotheses.
pub trait Sampler {
    /// Fills `sample` with distinct indices in `0..n` (`sample.len() ≤ n`).
    fn sample(&mut self, n: usize, sample: &mut [usize]);
}

/// Uniform sampling without replacement, seeded (SplitMix64).
#[derive(Debug, Clone)]
pub struct UniformSampler {
    rng: SplitMix64,
}

impl UniformSampler {
    /// A sampler seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: SplitMix64::new(seed),
        }
    }
}

impl Sampler for UniformSampler {
    fn sample(&mut self, n: usize, sample: &mut [usize]) {
        for i in 0..sample.len() {
            // Rejection of repeats: samples are tiny (1 or 3) and n ≥ sample.len().
            loop {
                let c = self.rng.below(n);
                if !sample[..i].contains(&c) {
                    sample[i] = c;
                    break;
                }
            }
        }
    }
}

/// Inlier flags, count and truncated squared-residual cost of `model`.
fn consensus<E: Estimator>(
    est: &E,
    model: &E::Model,
    points: &[[f64; 3]],
    threshold: f64,
    flags: &mut [bool],
) -> (usize, f64) {
    let t2 = threshold * threshold;
    let mut count = 0;
    let mut cost = 0.0;
    for (p, f) in points.iter().zip(flags.iter_mut()) {
        let r = est.residual(model, *p);
        let r2 = r * r;
        // NaN residuals (never produced from finite points) would count as outliers.
        *f = r <= threshold;
        if *f {
            count += 1;
            cost += r2;
        } else {
            cost += t2;
        }
    }
    (count, cost)
}

/// Runs RANSAC with estimator `est` and sampler `sampler` on `points`.
///
/// Fails on a bad config, too few points or a non-finite point; returns a result with
/// `model: None` when no hypothesis reaches `config.min_inliers` (the callers in this crate
/// turn that into [`GeomError::NoConsensus`]).
pub fn run<E: Estimator, S: Sampler>(
    est: &E,
    sampler: &mut S,
    points: &[[f64; 3]],
    config: &RansacConfig,
) -> Result<RansacResult<E::Model>, GeomError> {
    config.validate()?;
    let needed = E::SAMPLE_SIZE.max(config.min_inliers);
    if points.len() < needed {
        return Err(GeomError::TooFewPoints {
            what: E::NAME,
            needed,
            got: points.len(),
        });
    }
    crate::error::check_finite(points)?;
    let mut sample = vec![0usize; E::SAMPLE_SIZE];
    let mut flags = vec![false; points.len()];
    let mut best: Option<(E::Model, usize, f64)> = None;
    let mut best_flags = vec![false; points.len()];
    for _ in 0..config.max_iterations {
        sampler.sample(points.len(), &mut sample);
        let Some(model) = est.fit_sample(points, &sample) else {
            continue;
        };
        let (count, cost) = consensus(est, &model, points, config.inlier_threshold_m, &mut flags);
        let better = match &best {
            None => true,
            Some((_, c, k)) => count > *c || (count == *c && cost < *k),
        };
        if better {
            best = Some((model, count, cost));
            std::mem::swap(&mut best_flags, &mut flags);
        }
    }
    let iterations = config.max_iterations;
    let Some((mut model, count, _)) = best.filter(|(_, c, _)| *c >= config.min_inliers) else {
        return Ok(RansacResult {
            model: None,
            inliers: vec![false; points.len()],
            iterations,
            score: 0,
            inlier_rms_m: 0.0,
        });
    };
    let mut score = count;
    if config.refit
        && let Some(refined) = est.refit(points, &best_flags)
    {
        let (c, _) = consensus(est, &refined, points, config.inlier_threshold_m, &mut flags);
        // Keep the refit unless it loses support (it can, with heavy structured outliers).
        if c >= count {
            model = refined;
            score = c;
            best_flags.copy_from_slice(&flags);
        }
    }
    let mut sum2 = 0.0;
    for (p, _) in points.iter().zip(&best_flags).filter(|(_, f)| **f) {
        let r = est.residual(&model, *p);
        sum2 += r * r;
    }
    Ok(RansacResult {
        model: Some(model),
        inliers: best_flags,
        iterations,
        score,
        inlier_rms_m: if score > 0 {
            (sum2 / score as f64).sqrt()
        } else {
            0.0
        },
    })
}
