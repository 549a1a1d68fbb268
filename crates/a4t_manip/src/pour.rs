//! Pour poses over a container's opening.
//!
//! A4T [Jiang, Cao, Do, Luo, RA-L 2022, Sec. III-D]: "T = mean of the 3D points on the
//! contain region's boundary; the z-axis perpendicular to the plane of that boundary, the
//! y-axis in the same vertical plane". Here:
//! - the boundary points are the rim pixels ([`crate::scene::rim_pixels`]) with depth;
//! - their plane is fitted by RANSAC (`a4t_geom`, DESIGN.md "RANSAC plane fitting"):
//!   with a table plane its normal is the table's and only the offset is estimated
//!   ([`RimPlaneFit::TableParallel`], the default), else (or with [`RimPlaneFit::Free`])
//!   a 3-point fit with SVD refit; T is the mean of its inliers (the paper's mean, robust
//!   to points off the rim: flying pixels, a contain mask that misses the rim);
//! - z is the plane normal pointing *down into the container* (z·up < 0): the end effector
//!   comes from above and pours along its z-axis, towards the table;
//! - y lies in the vertical plane through z that contains the camera's line of sight to T
//!   (z is near vertical here, so "the vertical plane" needs a second direction; the
//!   camera ray is the one every frame has).
//!
//! The paper pours from a held container with an offset of the container's length along
//! y; that offset belongs to the robot program and is not added here.
//!
//! Refused, with the reason: no contain region, too few rim points, a degenerate plane
//! (collinear points, too few inliers), a plane tilted from the table by more than
//! `max_rim_tilt_deg` (only with a table plane), or a pose at or below the table.

use crate::config::{PourPoint, ProposalConfig, RimPlaneFit};
use crate::context::{CAMERA_FRAME, Context, mean, quantile};
use crate::proposal::{NoProposal, PointSummary, Pour, RimShape};
use crate::scene::{ObjectPixels, rim_pixels};
use a4t_core::Pose;
use a4t_core::labels::Affordance;
use a4t_core::pose::{dot, sub};
use a4t_geom::{TrimmedCircle, fit_circle_trimmed, fit_plane_ransac, fit_plane_with_normal_ransac};

/// The pour pose over `object`'s opening.
pub(crate) fn pour(ctx: &Context<'_>, object: &ObjectPixels) -> Result<Pour, NoProposal> {
    let _span = tracing::trace_span!("pour", object = object.id).entered();
    let region = Affordance::Contain;
    if object.class(region).is_empty() {
        return Err(NoProposal::NoRegion { region });
    }
    let points: Vec<[f64; 3]> = rim_pixels(ctx.inputs, object)
        .into_iter()
        .filter_map(|i| ctx.inputs.point(i))
        .collect();
    let needed = ctx.config.min_rim_points;
    if points.len() < needed {
        return Err(NoProposal::TooFewPoints {
            region,
            points: points.len(),
            needed,
        });
    }
    let degenerate = |detail: String| NoProposal::Degenerate {
        what: "rim plane",
        detail,
    };
    let ransac = &ctx.config.rim_ransac;
    let fit = match (ctx.config.rim_plane, ctx.vertical.table) {
        (RimPlaneFit::TableParallel, Some(table)) => {
            fit_plane_with_normal_ransac(&points, table.normal, ransac)
        }
        _ => fit_plane_ransac(&points, ransac),
    }
    .map_err(|e| degenerate(e.to_string()))?;
    let plane = fit
        .model
        .ok_or_else(|| degenerate("RANSAC found no plane".into()))?;
    let inliers: Vec<[f64; 3]> = points
        .iter()
        .zip(&fit.inliers)
        .filter_map(|(p, &keep)| keep.then_some(*p))
        .collect();
    let fraction = inliers.len() as f64 / points.len() as f64;
    if fraction < ctx.config.min_rim_inlier_fraction || inliers.len() < 3 {
        return Err(degenerate(format!(
            "{} of {} rim points are inliers",
            inliers.len(),
            points.len()
        )));
    }
    let up = ctx.vertical.up;
    if ctx.vertical.table.is_some() {
        let tilt_deg = dot(plane.normal, up).abs().min(1.0).acos().to_degrees();
        let max_deg = ctx.config.max_rim_tilt_deg;
        if tilt_deg > max_deg {
            return Err(NoProposal::RimTilted { tilt_deg, max_deg });
        }
    }
    let t = mean(&inliers);
    let sign = if dot(plane.normal, up) > 0.0 {
        -1.0
    } else {
        1.0
    };
    let z = plane.normal.map(|v| sign * v);
    let at_mean = Pose::from_axes(z, t, t, CAMERA_FRAME)
        .or_else(|_| Pose::from_axes(z, [1.0, 0.0, 0.0], t, CAMERA_FRAME))
        .map_err(|e| degenerate(format!("no frame for the rim normal: {e}")))?;
    let (a, b) = (at_mean.axis(0), at_mean.axis(1));
    let in_plane: Vec<[f64; 2]> = inliers
        .iter()
        .map(|p| {
            let d = sub(*p, t);
            [dot(d, a), dot(d, b)]
        })
        .collect();
    let (centre, rim_shape) = rim_centre(&in_plane, ctx.config);
    let opening_width_m = opening_width(&in_plane, centre, ctx.config.opening_quantile);
    let rim_centre_m = std::array::from_fn(|k| t[k] + centre[0] * a[k] + centre[1] * b[k]);
    let on_rim = match ctx.config.pour_point {
        PourPoint::RimMean => t,
        PourPoint::RimCentre => rim_centre_m,
    };
    let lifted = std::array::from_fn(|k| on_rim[k] + ctx.config.pour_clearance_m * up[k]);
    let pose = Pose::try_new(at_mean.rotation, lifted, CAMERA_FRAME)
        .map_err(|e| degenerate(format!("pour point: {e}")))?;
    ctx.check_table(&pose)?;
    Ok(Pour {
        pose: ctx.both_frames(pose)?,
        rim_centre_m,
        rim_shape,
        rim_points: PointSummary::of(&points).ok_or_else(|| degenerate("no points".into()))?,
        rim_inliers: inliers.len(),
        rim_plane: plane,
        opening_width_m,
        up: ctx.vertical.source,
    })
}

/// The centre of the rim, in the rim plane's coordinates `points` (relative to the pour
/// point T along the pour frame's x and y: across and along the line of sight).
///
/// A round rim's centre is the centre of the circle fitted to it ([`RimShape::Round`]):
/// it holds when only an arc is visible (the rest hidden behind a cup in front: measured
/// in `a4t eval manipulation --data /tmp/ds200`, a target's rim centre 3.4 cm off with the
/// true depth, which failed three stacks). Otherwise the middle of the points' extent
/// along the two axes, each between its 2 % and 98 % quantiles against stray points. Both
/// avoid the mean (the pour point), which is pulled towards the near rim, which covers
/// more pixels than the far one.
fn rim_centre(points: &[[f64; 2]], config: &ProposalConfig) -> ([f64; 2], RimShape) {
    if let Some(round) = round_rim(points, config) {
        let shape = RimShape::Round {
            radius_m: round.circle.radius,
            rms_m: round.rms,
        };
        return (round.circle.centre, shape);
    }
    (extent_middle(points), RimShape::Extent)
}

/// The middle of the points' extent along each axis, between its 2 % and 98 % quantiles.
fn extent_middle(points: &[[f64; 2]]) -> [f64; 2] {
    let mid = |k: usize| {
        let mut s: Vec<f64> = points.iter().map(|p| p[k]).collect();
        let lo = quantile(&mut s, 0.02).unwrap_or(0.0);
        let hi = quantile(&mut s, 0.98).unwrap_or(0.0);
        0.5 * (lo + hi)
    };
    [mid(0), mid(1)]
}

/// Twice the `q` quantile of the points' distances from `centre`.
fn opening_width(points: &[[f64; 2]], centre: [f64; 2], q: f64) -> f64 {
    let mut radii: Vec<f64> = points
        .iter()
        .map(|p| (p[0] - centre[0]).hypot(p[1] - centre[1]))
        .collect();
    2.0 * quantile(&mut radii, q).unwrap_or(0.0)
}

/// The circle through the rim points when the rim is round: the kept points (at least
/// 70 %) within `max_rim_circle_rms_ratio` of the radius (RMS) and spanning a chord of at
/// least the radius (a 60° arc; a shorter or nearly straight run of points, such as one
/// side of a rectangle, fits any large circle).
fn round_rim(points: &[[f64; 2]], config: &ProposalConfig) -> Option<TrimmedCircle> {
    let fit = fit_circle_trimmed(points, config.rim_circle_trim_m, 5)?;
    let r = fit.circle.radius;
    let kept: Vec<[f64; 2]> = points
        .iter()
        .zip(&fit.kept)
        .filter_map(|(p, &k)| k.then_some(*p))
        .collect();
    // Some pair of kept points at least a radius apart, searched only when the cheap
    // tests pass and stopping at the first such pair.
    let spans_a_radius = || {
        kept.iter()
            .any(|p| kept.iter().any(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= r))
    };
    // `--log trace`: how round each rim is (max_rim_circle_rms_ratio decides).
    tracing::trace!(
        points = points.len(),
        kept_fraction = fit.kept_fraction(),
        radius_m = r,
        rms_ratio = fit.rms / r,
        "rim circle"
    );
    (fit.kept_fraction() >= 0.7
        && fit.rms <= config.max_rim_circle_rms_ratio * r
        && spans_a_radius())
    .then_some(fit)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` points of a circle of radius `r` about `c` from `from_deg` to `to_deg`, every
    /// `sparse`-th point kept where `sin φ > 0` (the far half, fewer pixels).
    fn rim(c: [f64; 2], r: f64, (from_deg, to_deg): (f64, f64), sparse: usize) -> Vec<[f64; 2]> {
        (0..400)
            .filter_map(|i| {
                let phi = (from_deg + (to_deg - from_deg) * i as f64 / 400.0).to_radians();
                (phi.sin() <= 0.0 || i % sparse == 0)
                    .then(|| [c[0] + r * phi.cos(), c[1] + r * phi.sin()])
            })
            .collect()
    }

    fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] - b[0]).hypot(a[1] - b[1])
    }

    #[test]
    fn test_round_rim_centre_however_it_is_sampled_or_hidden() {
        let config = ProposalConfig::default();
        let c = [0.01, -0.02];
        // The whole rim, the near half (sin φ ≤ 0) ten times denser: the mean leans to it.
        let dense_near = rim(c, 0.04, (0.0, 360.0), 10);
        let mean = dense_near
            .iter()
            .fold([0.0; 2], |m, p| [m[0] + p[0], m[1] + p[1]])
            .map(|v| v / dense_near.len() as f64);
        assert!(dist(mean, c) > 0.01, "the mean should lean to the near rim");
        // A 120° arc, the rest hidden behind a cup in front: the extent's middle is off.
        let arc = rim(c, 0.04, (20.0, 140.0), 1);
        assert!(dist(extent_middle(&arc), c) > 0.01);
        for points in [dense_near, arc] {
            let (centre, shape) = rim_centre(&points, &config);
            assert!(matches!(shape, RimShape::Round { .. }), "{shape:?}");
            assert!(
                dist(centre, c) < 1e-6,
                "rim centre off by {} m",
                dist(centre, c)
            );
            let width = opening_width(&points, centre, config.opening_quantile);
            assert!((width - 0.08).abs() < 1e-6, "{width}");
        }
    }

    #[test]
    fn test_square_rim_is_not_round_and_its_opening_is_the_inscribed_width() {
        let config = ProposalConfig::default();
        // A 6 cm square rim (sharp corners) about (0.03, 0.01), 50 points per side.
        let (c, h) = ([0.03, 0.01], 0.03);
        let mut points = Vec::new();
        for i in 0..50 {
            let s = -h + 2.0 * h * i as f64 / 50.0;
            points.extend([[s, -h], [h, s], [-s, h], [-h, -s]]);
        }
        let points: Vec<[f64; 2]> = points.iter().map(|p| [p[0] + c[0], p[1] + c[1]]).collect();
        let (centre, shape) = rim_centre(&points, &config);
        assert_eq!(shape, RimShape::Extent);
        assert!(dist(centre, c) < 0.002, "{centre:?}");
        let width = opening_width(&points, centre, config.opening_quantile);
        assert!((width - 2.0 * h).abs() < 0.004, "{width}");
        // One straight side alone fits any large circle: not taken as round.
        let side: Vec<[f64; 2]> = points.iter().step_by(4).copied().collect();
        assert_eq!(rim_centre(&side, &config).1, RimShape::Extent);
    }
}
