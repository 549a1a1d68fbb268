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

use crate::config::RimPlaneFit;
use crate::context::{CAMERA_FRAME, Context, mean, quantile};
use crate::proposal::{NoProposal, PointSummary, Pour};
use crate::scene::{ObjectPixels, rim_pixels};
use a4t_core::Pose;
use a4t_core::labels::Affordance;
use a4t_core::pose::{dot, norm, sub};
use a4t_geom::{fit_plane_ransac, fit_plane_with_normal_ransac};

/// The pour pose over `object`'s opening.
pub(crate) fn pour(ctx: &Context<'_>, object: &ObjectPixels) -> Result<Pour, NoProposal> {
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
    let pose = Pose::from_axes(z, t, t, CAMERA_FRAME)
        .or_else(|_| Pose::from_axes(z, [1.0, 0.0, 0.0], t, CAMERA_FRAME))
        .map_err(|e| degenerate(format!("no frame for the rim normal: {e}")))?;
    ctx.check_table(&pose)?;
    let mut radii: Vec<f64> = inliers
        .iter()
        .map(|p| {
            let d = sub(*p, t);
            norm(sub(d, plane.normal.map(|v| v * dot(d, plane.normal))))
        })
        .collect();
    let opening_width_m = 2.0 * quantile(&mut radii, 0.5).unwrap_or(0.0);
    let rim_centre_m = rim_centre(&inliers, t, pose.axis(0), pose.axis(1));
    Ok(Pour {
        pose: ctx.both_frames(pose)?,
        rim_centre_m,
        rim_points: PointSummary::of(&points).ok_or_else(|| degenerate("no points".into()))?,
        rim_inliers: inliers.len(),
        rim_plane: plane,
        opening_width_m,
        up: ctx.vertical.source,
    })
}

/// The centre of the rim: the middle of the rim points' extent along the two in-plane axes
/// `a` and `b` (the pour frame's x and y: across and along the line of sight), each
/// between its 2 % and 98 % quantiles against stray points. The mean (the pour point) is
/// pulled towards the near rim, which covers more pixels than the far one (measured: most
/// of the held axes that missed the target's clearance in `a4t eval manipulation --data
/// /tmp/ds200` with the true depth); the extent's middle does not depend on how densely the
/// rim is sampled.
fn rim_centre(points: &[[f64; 3]], t: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let mid = |axis: [f64; 3]| {
        let mut s: Vec<f64> = points.iter().map(|p| dot(sub(*p, t), axis)).collect();
        let lo = quantile(&mut s, 0.02).unwrap_or(0.0);
        let hi = quantile(&mut s, 0.98).unwrap_or(0.0);
        0.5 * (lo + hi)
    };
    let (ma, mb) = (mid(a), mid(b));
    std::array::from_fn(|k| t[k] + ma * a[k] + mb * b[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_rim_centre_is_the_middle_of_the_extent_however_the_rim_is_sampled() {
        // A 4 cm rim about (0.1, 0.2, 0.7) in the plane spanned by a and b, sampled 10x
        // more densely on its near half (b < 0) than on its far half.
        let (c, r) = ([0.1, 0.2, 0.7], 0.04);
        let (a, b) = ([1.0, 0.0, 0.0], [0.0, 0.6, 0.8]);
        let mut points = Vec::new();
        for i in 0..400 {
            let phi = std::f64::consts::TAU * i as f64 / 400.0;
            let (ca, sb) = (phi.cos(), phi.sin());
            if sb > 0.0 && i % 10 != 0 {
                continue;
            }
            points.push(std::array::from_fn(|k| c[k] + r * (ca * a[k] + sb * b[k])));
        }
        let t = mean(&points);
        let bias = norm(sub(t, c));
        assert!(bias > 0.01, "the mean should lean to the near rim: {bias}");
        let centre = rim_centre(&points, t, a, b);
        let err = norm(sub(centre, c));
        assert!(err < 0.002, "rim centre off by {err} m");
    }
}
