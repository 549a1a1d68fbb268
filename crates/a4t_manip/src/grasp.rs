//! Grasps: pick on the wrap-grasp region and the held object's grasp for stacking on the
//! support region.
//!
//! A4T [Jiang, Cao, Do, Luo, RA-L 2022, Sec. III-D]: "T = mean of the wrap-grasp points;
//! the z-axis parallel to the surface normal at the centre pixel of the wrap-grasp region,
//! the y-axis in the same vertical plane". Here:
//! - T is the mean of the region's 3D points (pixels with valid depth, off the table), for
//!   pick moved across the jaws to the middle of the object's extent there
//!   ([`centre_across_jaws`]);
//! - the centre pixel is the region pixel with a valid normal nearest the centroid of the
//!   region's pixels; its normal is averaged over a small window of the same region
//!   (`normal_window_px`) against per-pixel noise;
//! - z = −n: a4t's normals point towards the camera, out of the visible surface, so the
//!   approach points into the object (levelled on the support region, see [`approach`]);
//! - y is "up" made perpendicular to z ([`crate::vertical`]): y lies in the vertical plane
//!   through the approach, and the jaws (x) close horizontally across a standing object.
//!
//! Refused, with the reason: no region, too few points, no normal, an approach parallel
//! to up, a jaw opening wider than the stroke (the object's width across the jaws measured
//! from the instance's depth points in a slab around T's height, plus `jaw_clearance_m`),
//! or a pose or pre-grasp point at or below the table.

use crate::context::{CAMERA_FRAME, Context, mean, quantile};
use crate::proposal::{Grasp, NoProposal, PointSummary, Pour, RimShape};
use crate::scene::ObjectPixels;
use a4t_core::Pose;
use a4t_core::labels::Affordance;
use a4t_core::pose::{dot, normalize, sub};

/// The grasp of `object` on `region` (wrap-grasp for pick, support for stacking); on the
/// support region centred across the jaws on the object's axis where its own `rim` (its
/// pour proposal) locates it ([`rim_locates_the_axis`]).
pub(crate) fn grasp(
    ctx: &Context<'_>,
    object: &ObjectPixels,
    region: Affordance,
    rim: Option<&Pour>,
) -> Result<Grasp, NoProposal> {
    let pixels = object.class(region);
    if pixels.is_empty() {
        return Err(NoProposal::NoRegion { region });
    }
    let points: Vec<[f64; 3]> = pixels
        .iter()
        .filter_map(|&i| object_point(ctx, i))
        .collect();
    let needed = ctx.config.min_region_points;
    if points.len() < needed {
        return Err(NoProposal::TooFewPoints {
            region,
            points: points.len(),
            needed,
        });
    }
    let t = mean(&points);
    let centre = centre_pixel(ctx, pixels).ok_or(NoProposal::NoNormal { region })?;
    let n = window_normal(ctx, object, region, centre).ok_or(NoProposal::NoNormal { region })?;
    let level_up = ctx.vertical.table.map(|_| ctx.vertical.up);
    let z = approach(n.map(|v| -v), region, level_up);
    let pose = Pose::from_axes(z, ctx.vertical.up, t, CAMERA_FRAME).map_err(|e| {
        NoProposal::Degenerate {
            what: "grasp frame",
            detail: format!("approach parallel to up: {e}"),
        }
    })?;
    let (width, opening, pose) = if region == Affordance::WrapGrasp {
        centre_across_jaws(ctx, object, &points, pose)
    } else {
        // The support band is the lowest centimetre or two: its extent there mixes in the
        // contact with the table and the reconstruction's base, and centring on it made 5
        // of the 27 held grasps of `a4t eval manipulation --data /tmp/ds200` (a4t depth)
        // fail the pick criterion; it is not centred on that extent.
        // The jaws are centred on the axis where the object's rim locates it: the band's
        // mean lies off the axis where part of the band is hidden or unlabelled, and jaws
        // closing about it push the cup sideways (same evaluation, seed 2: stacking with
        // the true depth 85.7 -> 96.4 %, a4t 82.1 -> 92.9 %; 3 of the 4 held grasps that
        // failed `too_wide` were 1.8-2.7 cm off the axis).
        // Only when the jaws, so centred, would need more than the stroke, are they
        // centred on the base's extent: an attempt instead of a refusal (same
        // evaluation: raw depth stacking 37 -> 44 %; with a4t depth 3 held grasps were
        // refused, 0.094 m for a 0.067 m base, and now fail the criterion instead).
        let (lo, hi) = extent_across_jaws(ctx, object, &points, &pose);
        let (mid, pose) = match rim.filter(|r| rim_locates_the_axis(r, hi - lo)) {
            Some(r) => centred_on_axis(pose, r.rim_centre_m),
            None => (0.0, pose),
        };
        let opening = 2.0 * (lo - mid).abs().max((hi - mid).abs());
        if opening + ctx.config.jaw_clearance_m > ctx.config.gripper.stroke_m {
            centred_on_extent(pose, (lo - mid, hi - mid))
        } else {
            (hi - lo, opening, pose)
        }
    };
    let stroke = ctx.config.gripper.stroke_m;
    if opening + ctx.config.jaw_clearance_m > stroke {
        return Err(NoProposal::TooWide {
            opening_needed_m: opening,
            stroke_m: stroke,
        });
    }
    ctx.check_table(&pose)?;
    let w = ctx.inputs.depth.width();
    Ok(Grasp {
        region,
        height_above_table_m: ctx.vertical.height_above_table(t),
        pose: ctx.both_frames(pose)?,
        points: PointSummary::of(&points).ok_or(NoProposal::TooFewPoints {
            region,
            points: 0,
            needed,
        })?,
        centre_pixel_xy: [centre % w, centre / w],
        width_across_jaws_m: width,
        opening_needed_m: opening,
        up: ctx.vertical.source,
    })
}

/// The approach: into the surface (`into`, the negated normal), except on the support
/// region, where it is levelled (its component along `up` removed). The support band is
/// the lowest centimetre or two of the wall, and a tapered or flared wall tilts its normal
/// by 5–15°: an approach along it brings the pre-grasp point, `approach_distance_m` back,
/// below the table (measured: 4 of the 27 stacking attempts of `a4t eval manipulation
/// --data /tmp/ds200` refused as hitting the table, with the true depth too). A gripper
/// takes a cup at its base from the side, level with the table. Only with the table's
/// `up`: the camera's up (without a table plane) is off by the camera's elevation, and
/// levelling to it would tilt the approach by as much. Falls back to `into` when it is
/// nearly vertical.
fn approach(into: [f64; 3], region: Affordance, up: Option<[f64; 3]>) -> [f64; 3] {
    let Some(up) = up.filter(|_| region == Affordance::Support) else {
        return into;
    };
    let along_up = dot(into, up);
    let level: [f64; 3] = std::array::from_fn(|k| into[k] - along_up * up[k]);
    normalize(level).unwrap_or(into)
}

/// The region pixel with a valid normal nearest the centroid of the region's pixels.
fn centre_pixel(ctx: &Context<'_>, pixels: &[usize]) -> Option<usize> {
    let w = ctx.inputs.depth.width();
    let n = pixels.len() as f64;
    let (sx, sy) = pixels.iter().fold((0.0, 0.0), |(sx, sy), &i| {
        (sx + (i % w) as f64, sy + (i / w) as f64)
    });
    let (cx, cy) = (sx / n, sy / n);
    pixels
        .iter()
        .copied()
        .filter(|&i| ctx.inputs.normal(i).is_some())
        .min_by(|&a, &b| {
            let d = |i: usize| ((i % w) as f64 - cx).powi(2) + ((i / w) as f64 - cy).powi(2);
            d(a).total_cmp(&d(b))
        })
}

/// Mean of the valid normals of the region's pixels in the window around `centre`.
fn window_normal(
    ctx: &Context<'_>,
    object: &ObjectPixels,
    region: Affordance,
    centre: usize,
) -> Option<[f64; 3]> {
    let (w, h) = (ctx.inputs.depth.width(), ctx.inputs.depth.height());
    let r = ctx.config.normal_window_px;
    let (cy, cx) = (centre / w, centre % w);
    let (inst, aff) = (
        ctx.inputs.instances.as_slice(),
        ctx.inputs.affordance.as_slice(),
    );
    let mut sum = [0.0; 3];
    for y in cy.saturating_sub(r)..=(cy + r).min(h - 1) {
        for x in cx.saturating_sub(r)..=(cx + r).min(w - 1) {
            let i = y * w + x;
            if inst[i] != object.id || aff[i] != region.id() {
                continue;
            }
            if let Some(n) = ctx.inputs.normal(i) {
                for k in 0..3 {
                    sum[k] += n[k];
                }
            }
        }
    }
    normalize(sum)
}

/// The 3D point of pixel `i` unless it lies within `table_band_m` of the table plane
/// (then it is the table's, whatever the mask says).
fn object_point(ctx: &Context<'_>, i: usize) -> Option<[f64; 3]> {
    let p = ctx.inputs.point(i)?;
    match ctx.vertical.height_above_table(p) {
        Some(h) if h.abs() < ctx.config.table_band_m => None,
        _ => Some(p),
    }
}

/// The pose moved across the jaws (along x) to the middle of the object's extent there,
/// with the object's width and the opening it then needs: a two-finger gripper closes
/// symmetrically about its centre, so a centre off the object's middle (the mean of the
/// visible region's points, with part of the region occluded or out of the mask) asks for
/// twice the offset more opening and pushes the object sideways as the jaws close.
/// Measured on `a4t eval manipulation --data /tmp/ds200 --inputs oracle`: picking with
/// a4t's depth 73 → 85 %, with the true depth 85 → 96 %.
fn centre_across_jaws(
    ctx: &Context<'_>,
    object: &ObjectPixels,
    region_points: &[[f64; 3]],
    pose: Pose,
) -> (f64, f64, Pose) {
    let (lo, hi) = extent_across_jaws(ctx, object, region_points, &pose);
    centred_on_extent(pose, (lo, hi))
}

/// Whether the object's own rim centre is trusted as a point of its axis for centring the
/// support grasp, whose visible base extent across the jaws is `base_width_m`: a rim fitted
/// by a circle ([`RimShape::Round`]) is; a rim located by its points' extent is only when
/// its opening measures at least the base's visible width (a stacking cup's rim is at least
/// as wide as its base, so a narrower one is a partly seen rim, such as the far sliver
/// showing behind a bowl in front, whose extent middle is off the axis: measured 1.6–2 cm
/// in `a4t eval manipulation --data /tmp/ds200`, scene 000022 object 3).
fn rim_locates_the_axis(rim: &Pour, base_width_m: f64) -> bool {
    matches!(rim.rim_shape, RimShape::Round { .. }) || rim.opening_width_m >= base_width_m
}

/// `pose` moved by `d` across the jaws (along its x, horizontal); `None` if that pose is
/// not valid (a non-finite translation).
fn moved_across_jaws(pose: &Pose, d: f64) -> Option<Pose> {
    let x = pose.axis(0);
    let t: [f64; 3] = std::array::from_fn(|k| pose.translation_m[k] + d * x[k]);
    Pose::try_new(pose.rotation, t, &pose.frame_id).ok()
}

/// `pose` moved across the jaws onto the vertical line through `axis`, with how far it
/// moved.
fn centred_on_axis(pose: Pose, axis: [f64; 3]) -> (f64, Pose) {
    let mid = dot(sub(axis, pose.translation_m), pose.axis(0));
    match moved_across_jaws(&pose, mid) {
        Some(centred) => (mid, centred),
        None => (0.0, pose),
    }
}

/// `pose` moved across the jaws to the middle of the extent `(lo, hi)` (along its x), with
/// the width and the opening the centred jaws need (both `hi − lo`).
fn centred_on_extent(pose: Pose, (lo, hi): (f64, f64)) -> (f64, f64, Pose) {
    let centred = moved_across_jaws(&pose, 0.5 * (lo + hi)).unwrap_or(pose);
    (hi - lo, hi - lo, centred)
}

/// The object's extent across the jaws (x) relative to the pose, `(lo, hi)`: quantiles of the instance's outer points (contain pixels see the
/// inside and never reach the extent) along x within a slab of `width_slab_m` around the
/// pose's height and within a stroke of the pose along the approach (farther points are
/// the background a mask spilled onto), or the region's own points if the slab is nearly
/// empty. Seen from the front, the silhouette shows the widest extent across the line of
/// sight, so the visible points measure it.
fn extent_across_jaws(
    ctx: &Context<'_>,
    object: &ObjectPixels,
    region_points: &[[f64; 3]],
    pose: &Pose,
) -> (f64, f64) {
    let t = pose.translation_m;
    let x = pose.axis(0);
    let level = ctx.vertical.level(t);
    let slab = ctx.config.width_slab_m;
    let contain = Affordance::Contain.id();
    let aff = ctx.inputs.affordance.as_slice();
    let (z, reach) = (pose.axis(2), ctx.config.gripper.stroke_m);
    let mut along: Vec<f64> = object
        .all
        .iter()
        .filter(|&&i| aff[i] != contain)
        .filter_map(|&i| object_point(ctx, i))
        .filter(|p| (ctx.vertical.level(*p) - level).abs() <= slab)
        .filter(|p| dot(sub(*p, t), z).abs() <= reach)
        .map(|p| dot(sub(p, t), x))
        .collect();
    if along.len() < 3 {
        along = region_points.iter().map(|p| dot(sub(*p, t), x)).collect();
    }
    let q = ctx.config.width_quantile;
    let lo = quantile(&mut along, q).unwrap_or(0.0);
    let hi = quantile(&mut along, 1.0 - q).unwrap_or(0.0);
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_support_approach_is_levelled_and_wrap_grasp_keeps_the_normal() {
        let up = [0.0, -0.8, -0.6]; // the camera looks down at the table
        // Into a flared wall: 12° towards up from level.
        let level = normalize([0.3, 0.6 * 0.8, -0.8 * 0.8]).unwrap();
        let level = normalize(sub(level, up.map(|u| u * dot(level, up)))).unwrap();
        let tilt = 12f64.to_radians();
        let into: [f64; 3] = std::array::from_fn(|k| tilt.cos() * level[k] + tilt.sin() * up[k]);
        let s = approach(into, Affordance::Support, Some(up));
        assert!(dot(s, up).abs() < 1e-12, "{s:?}");
        assert!((dot(s, level) - 1.0).abs() < 1e-12, "{s:?}");
        assert_eq!(approach(into, Affordance::WrapGrasp, Some(up)), into);
        // Without the table's up, nothing is levelled.
        assert_eq!(approach(into, Affordance::Support, None), into);
        // Straight down: nothing to level, the normal stays.
        let down = up.map(|u| -u);
        assert_eq!(approach(down, Affordance::Support, Some(up)), down);
    }
}
