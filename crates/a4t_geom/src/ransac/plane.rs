//! The two plane estimators of DESIGN.md ("RANSAC plane fitting") and their entry points.

use super::{Estimator, RansacConfig, RansacResult, UniformSampler, run};
use crate::{GeomError, Plane};
use a4t_core::pose::{dot, normalize};

/// Free plane: 3-point samples, plane from the cross product, least-squares refit
/// ([`Plane::fit_least_squares`], SVD of the centred inliers).
#[derive(Debug, Clone, Copy, Default)]
pub struct PlaneEstimator;

impl Estimator for PlaneEstimator {
    type Model = Plane;
    const SAMPLE_SIZE: usize = 3;
    const NAME: &'static str = "a RANSAC plane";

    fn fit_sample(&self, points: &[[f64; 3]], s: &[usize]) -> Option<Plane> {
        Plane::from_three_points(points[s[0]], points[s[1]], points[s[2]])
    }

    fn residual(&self, model: &Plane, point: [f64; 3]) -> f64 {
        model.signed_distance(point).abs()
    }

    fn refit(&self, points: &[[f64; 3]], inliers: &[bool]) -> Option<Plane> {
        let pts: Vec<[f64; 3]> = points
            .iter()
            .zip(inliers)
            .filter_map(|(p, &f)| f.then_some(*p))
            .collect();
        Plane::fit_least_squares(&pts).ok()
    }
}

/// Plane with a fixed unit normal (the table's): 1-point samples give the offset
/// `d = −n·p`, and the refit takes the median of `−n·p` over the inliers (robust to the
/// one-sided errors of depth sensors on transparent objects).
#[derive(Debug, Clone, Copy)]
pub struct FixedNormalPlaneEstimator {
    normal: [f64; 3],
}

impl FixedNormalPlaneEstimator {
    /// An estimator for planes with normal `normal` (normalised here; its sign is kept).
    pub fn try_new(normal: [f64; 3]) -> Result<Self, GeomError> {
        let normal = normalize(normal).ok_or_else(|| GeomError::InvalidParameter {
            name: "normal",
            value: format!("{normal:?}"),
            reason: "must be finite and non-zero",
        })?;
        Ok(Self { normal })
    }
}

impl Estimator for FixedNormalPlaneEstimator {
    type Model = Plane;
    const SAMPLE_SIZE: usize = 1;
    const NAME: &'static str = "a fixed-normal RANSAC plane";

    fn fit_sample(&self, points: &[[f64; 3]], s: &[usize]) -> Option<Plane> {
        Some(Plane {
            normal: self.normal,
            offset: -dot(self.normal, points[s[0]]),
        })
    }

    fn residual(&self, model: &Plane, point: [f64; 3]) -> f64 {
        model.signed_distance(point).abs()
    }

    fn refit(&self, points: &[[f64; 3]], inliers: &[bool]) -> Option<Plane> {
        let mut d: Vec<f64> = points
            .iter()
            .zip(inliers)
            .filter(|(_, f)| **f)
            .map(|(p, _)| -dot(self.normal, *p))
            .collect();
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        let m = d.len() / 2;
        let median = if d.len() % 2 == 1 {
            d[m]
        } else {
            0.5 * (d[m - 1] + d[m])
        };
        Some(Plane {
            normal: self.normal,
            offset: median,
        })
    }
}

fn require_model(
    result: RansacResult<Plane>,
    what: &'static str,
    config: &RansacConfig,
) -> Result<RansacResult<Plane>, GeomError> {
    if result.model.is_some() {
        Ok(result)
    } else {
        Err(GeomError::NoConsensus {
            what,
            min_inliers: config.min_inliers,
            iterations: result.iterations,
        })
    }
}

/// RANSAC plane through `points` (camera frame, metres), normal oriented towards the
/// camera. Errors: fewer than `max(3, min_inliers)` points, a non-finite point, all points
/// collinear or coincident ([`GeomError::Degenerate`]), or no hypothesis with
/// `min_inliers` inliers ([`GeomError::NoConsensus`]). On success `model` is `Some`.
pub fn fit_plane_ransac(
    points: &[[f64; 3]],
    config: &RansacConfig,
) -> Result<RansacResult<Plane>, GeomError> {
    let mut sampler = UniformSampler::new(config.seed);
    let result = run(&PlaneEstimator, &mut sampler, points, config)?;
    if result.model.is_none() {
        // Tell a degenerate point set apart from a lack of consensus.
        Plane::fit_least_squares(points)?;
    }
    require_model(result, PlaneEstimator::NAME, config)
}

/// RANSAC plane with its normal fixed to `normal` (e.g. the table's normal fitted from the
/// table pixels): only the offset is estimated, by 1-point RANSAC and a median refit. The
/// result's normal is `normal` normalised, with its sign kept.
pub fn fit_plane_with_normal_ransac(
    points: &[[f64; 3]],
    normal: [f64; 3],
    config: &RansacConfig,
) -> Result<RansacResult<Plane>, GeomError> {
    let est = FixedNormalPlaneEstimator::try_new(normal)?;
    let mut sampler = UniformSampler::new(config.seed);
    let result = run(&est, &mut sampler, points, config)?;
    require_model(result, FixedNormalPlaneEstimator::NAME, config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use a4t_core::pose::{cross, scale};

    struct Synth {
        points: Vec<[f64; 3]>,
        is_inlier: Vec<bool>,
    }

    fn uniform(r: &mut SplitMix64) -> f64 {
        (r.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Box–Muller standard normal.
    fn gauss(r: &mut SplitMix64) -> f64 {
        let u1 = uniform(r).max(1e-300);
        let u2 = uniform(r);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// `n` points: a fraction `outlier_frac` uniform in a 0.6 m box around `centre`, the
    /// rest on the plane through `centre` with normal `normal` (within 0.2 m of `centre`)
    /// plus Gaussian noise of `sigma` along the normal.
    fn synth(
        n: usize,
        outlier_frac: f64,
        centre: [f64; 3],
        normal: [f64; 3],
        sigma: f64,
        seed: u64,
    ) -> Synth {
        let mut r = SplitMix64::new(seed);
        let nrm = normalize(normal).unwrap();
        let helper = if nrm[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let e1 = normalize(cross(nrm, helper)).unwrap();
        let e2 = cross(nrm, e1);
        let n_out = (n as f64 * outlier_frac).round() as usize;
        let mut points = Vec::new();
        let mut is_inlier = Vec::new();
        for i in 0..n {
            if i < n_out {
                points.push(std::array::from_fn(|k| {
                    centre[k] + 0.6 * (uniform(&mut r) - 0.5)
                }));
                is_inlier.push(false);
            } else {
                let (a, b) = (0.4 * (uniform(&mut r) - 0.5), 0.4 * (uniform(&mut r) - 0.5));
                let h = sigma * gauss(&mut r);
                points.push(std::array::from_fn(|k| {
                    centre[k] + a * e1[k] + b * e2[k] + h * nrm[k]
                }));
                is_inlier.push(true);
            }
        }
        Synth { points, is_inlier }
    }

    fn mask_agreement(got: &[bool], want: &[bool]) -> (f64, f64) {
        let tp = got.iter().zip(want).filter(|(g, w)| **g && **w).count();
        let fp = got.iter().zip(want).filter(|(g, w)| **g && !**w).count();
        let n_in = want.iter().filter(|w| **w).count();
        let n_out = want.len() - n_in;
        (tp as f64 / n_in as f64, fp as f64 / n_out.max(1) as f64)
    }

    #[test]
    fn test_ransac_recovers_tilted_plane_with_40_percent_outliers() -> Result<(), GeomError> {
        let sigma = 0.001;
        let normal = [0.0, -0.8, -0.6]; // a table seen from above and in front, towards the camera
        let centre = [0.05, 0.2, 0.8];
        let s = synth(1000, 0.4, centre, normal, sigma, 11);
        let config = RansacConfig {
            inlier_threshold_m: 3.0 * sigma,
            ..RansacConfig::default()
        };
        let res = fit_plane_ransac(&s.points, &config)?;
        let plane = res.model.ok_or(GeomError::Degenerate {
            what: "test",
            reason: String::new(),
        })?;
        let truth = Plane::from_point_normal(centre, normal)?;
        let angle_deg = plane.angle_to(&truth).to_degrees();
        assert!(angle_deg < 0.5, "normal off by {angle_deg}°");
        // Same orientation (both towards the camera) and offset within a few σ.
        assert!(dot(plane.normal, truth.normal) > 0.0);
        assert!(
            (plane.offset - truth.offset).abs() < 2.0 * sigma,
            "{} vs {}",
            plane.offset,
            truth.offset
        );
        let (recall, false_rate) = mask_agreement(&res.inliers, &s.is_inlier);
        // 3σ band keeps 99.7 % of the noisy inliers; a 6 mm slab of the 0.6 m box holds ~1 %
        // (up to ~3 % where the plane cuts the box obliquely) of the outliers.
        assert!(recall > 0.97, "recall {recall}");
        assert!(false_rate < 0.04, "outliers accepted {false_rate}");
        assert_eq!(res.score, res.num_inliers());
        assert_eq!(res.iterations, 500);
        assert!(res.inlier_rms_m < 2.0 * sigma && res.inlier_rms_m > 0.5 * sigma);
        Ok(())
    }

    #[test]
    fn test_ransac_prefers_dominant_plane_over_structured_outliers() -> Result<(), GeomError> {
        // 60 % on a table, 30 % on a wall at 70° to it, 10 % uniform clutter.
        let table = synth(600, 0.0, [0.0, 0.1, 0.9], [0.0, -1.0, -0.3], 0.001, 21);
        let wall = synth(300, 0.0, [0.0, -0.05, 1.0], [0.0, 0.2, -1.0], 0.001, 22);
        let clutter = synth(100, 1.0, [0.0, 0.0, 0.9], [0.0, 0.0, 1.0], 0.0, 23);
        let points: Vec<[f64; 3]> = [table.points, wall.points, clutter.points].concat();
        let config = RansacConfig {
            inlier_threshold_m: 0.003,
            ..RansacConfig::default()
        };
        let res = fit_plane_ransac(&points, &config)?;
        let plane = res.model.unwrap();
        let truth = Plane::from_point_normal([0.0, 0.1, 0.9], [0.0, -1.0, -0.3])?;
        assert!(plane.angle_to(&truth).to_degrees() < 0.5);
        // The mask is exactly the points within the threshold of the returned model.
        for (p, &f) in points.iter().zip(&res.inliers) {
            assert_eq!(
                f,
                plane.signed_distance(*p).abs() <= config.inlier_threshold_m
            );
        }
        let table_hits = res.inliers[..600].iter().filter(|&&f| f).count();
        assert!(
            table_hits > 590 && res.score < 640,
            "{table_hits} {}",
            res.score
        );
        Ok(())
    }

    #[test]
    fn test_ransac_is_deterministic_per_seed() -> Result<(), GeomError> {
        let s = synth(300, 0.5, [0.0, 0.0, 1.0], [0.1, 0.2, -1.0], 0.002, 5);
        let config = RansacConfig::default();
        let a = fit_plane_ransac(&s.points, &config)?;
        let b = fit_plane_ransac(&s.points, &config)?;
        assert_eq!(a, b);
        let c = fit_plane_ransac(&s.points, &RansacConfig { seed: 99, ..config })?;
        let (pa, pc) = (a.model.unwrap(), c.model.unwrap());
        assert!(pa.angle_to(&pc).to_degrees() < 1.0);
        Ok(())
    }

    #[test]
    fn test_fixed_normal_recovers_offset_with_50_percent_outliers() -> Result<(), GeomError> {
        let sigma = 0.002;
        let table_normal = [0.0, -0.7, -0.5];
        let centre = [-0.1, 0.15, 0.9];
        let s = synth(400, 0.5, centre, table_normal, sigma, 3);
        let config = RansacConfig {
            inlier_threshold_m: 2.5 * sigma,
            ..RansacConfig::default()
        };
        let res = fit_plane_with_normal_ransac(&s.points, table_normal, &config)?;
        let plane = res.model.unwrap();
        let truth = Plane::from_point_normal(centre, table_normal)?;
        assert_eq!(plane.normal, truth.normal, "normal must stay fixed");
        // Median of ~200 noisy inliers: standard error ≈ 1.25σ/√200 ≈ 0.09σ.
        assert!(
            (plane.offset - truth.offset).abs() < 0.5 * sigma,
            "{} vs {}",
            plane.offset,
            truth.offset
        );
        let (recall, false_rate) = mask_agreement(&res.inliers, &s.is_inlier);
        assert!(recall > 0.95 && false_rate < 0.05, "{recall} {false_rate}");
        Ok(())
    }

    #[test]
    fn test_fixed_normal_keeps_sign_and_rejects_zero_normal() {
        let pts = [[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, 1.0]];
        let res =
            fit_plane_with_normal_ransac(&pts, [0.0, 0.0, 2.0], &RansacConfig::default()).unwrap();
        let p = res.model.unwrap();
        assert_eq!((p.normal, p.offset), ([0.0, 0.0, 1.0], -1.0));
        assert!(matches!(
            fit_plane_with_normal_ransac(&pts, [0.0; 3], &RansacConfig::default()),
            Err(GeomError::InvalidParameter { name: "normal", .. })
        ));
    }

    #[test]
    fn test_degenerate_inputs_give_clear_errors() {
        let config = RansacConfig::default();
        let line: Vec<[f64; 3]> = (0..50)
            .map(|i| scale([1.0, 2.0, 3.0], i as f64 * 0.01))
            .collect();
        let e = fit_plane_ransac(&line, &config).unwrap_err();
        assert!(
            matches!(e, GeomError::Degenerate { .. }) && e.to_string().contains("collinear"),
            "{e}"
        );
        assert!(matches!(
            fit_plane_ransac(&[[0.0; 3], [1.0, 0.0, 0.0]], &config),
            Err(GeomError::TooFewPoints {
                needed: 3,
                got: 2,
                ..
            })
        ));
        let nan = [
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [f64::NAN, 0.0, 1.0],
        ];
        assert!(matches!(
            fit_plane_ransac(&nan, &config),
            Err(GeomError::NonFinitePoint { index: 3, .. })
        ));
        assert!(matches!(
            fit_plane_with_normal_ransac(&[], [0.0, 0.0, 1.0], &config),
            Err(GeomError::TooFewPoints { .. })
        ));
        let bad = RansacConfig {
            inlier_threshold_m: -1.0,
            ..config.clone()
        };
        assert!(matches!(
            fit_plane_ransac(&nan[..3], &bad),
            Err(GeomError::InvalidParameter {
                name: "inlier_threshold_m",
                ..
            })
        ));
        // Scattered points with a tiny threshold: no plane holds 50 of them.
        let s = synth(60, 1.0, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0.0, 1);
        let strict = RansacConfig {
            min_inliers: 50,
            ..config
        };
        assert!(matches!(
            fit_plane_ransac(&s.points, &strict),
            Err(GeomError::NoConsensus {
                min_inliers: 50,
                ..
            })
        ));
    }

    #[test]
    fn test_config_round_trips_and_defaults() {
        let c: RansacConfig = serde_json::from_str(r#"{"inlier_threshold_m": 0.01}"#).unwrap();
        assert_eq!(c.max_iterations, 500);
        assert_eq!(c.inlier_threshold_m, 0.01);
        assert!(serde_json::from_str::<RansacConfig>(r#"{"iters": 3}"#).is_err());
    }
}
