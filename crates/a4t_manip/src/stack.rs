//! Stacking one cup into another.
//!
//! A4T [Jiang, Cao, Do, Luo, RA-L 2022, Sec. III-D]: the held object's support region is
//! grasped as for pick, and the target's contain region gives the pose as for pour.
//! "Stacking puts one cup into a cup of the same kind"; the pipeline does not know the
//! kinds, so every ordered pair of distinct instances is proposed and a pair that cannot
//! work says why (no support grasp, no opening, or a held base measured wider than the
//! target's opening).
//!
//! The release pose keeps the held grasp's orientation (the cup is carried upright, the
//! gripper only translates) and moves the gripper so that
//! - the held cup's axis passes through the target's rim centre (`Pour::rim_centre_m`,
//!   the middle of the rim's extent, not the pour point T: the mean leans to the near
//!   rim). The axis is estimated by the held cup's own rim centre when it has a pour pose
//!   (the grasp centre, a mean of visible wall points, lies in front of the axis); else
//!   the grasp centre is taken to be on it ([`AxisEstimate`]);
//! - the held cup's base is `release_gap_m` above the target's rim: the grasp's height
//!   above the held base is its height above the table when the table is known, else
//!   above the held instance's lowest points.

use crate::context::{Context, quantile};
use crate::proposal::{AxisEstimate, Grasp, NoProposal, ObjectProposals, Placement, Pour};
use crate::scene::ObjectPixels;
use a4t_core::Pose;
use a4t_core::pose::{add, dot, scale, sub};

/// The release pose for stacking `held` (with its proposals) into `target`.
pub(crate) fn place(
    ctx: &Context<'_>,
    held: (&ObjectPixels, &ObjectProposals),
    target: &ObjectProposals,
) -> Result<Placement, NoProposal> {
    let (held_pixels, held_props) = held;
    let grasp = grasp_of(held_props)?;
    let opening = opening_of(target)?;
    if grasp.width_across_jaws_m > opening.opening_width_m {
        return Err(NoProposal::HeldWiderThanOpening {
            held_width_m: grasp.width_across_jaws_m,
            opening_width_m: opening.opening_width_m,
        });
    }
    let up = ctx.vertical.up;
    let g = grasp.pose.camera.translation_m;
    let (axis, held_axis) = match held_props.pour.proposed() {
        Some(own) => {
            let r = own.rim_centre_m;
            (
                sub(r, scale(up, dot(sub(r, g), up))),
                AxisEstimate::RimCentre,
            )
        }
        None => (g, AxisEstimate::GraspCentre),
    };
    let grasp_above_base_m = match grasp.height_above_table_m {
        Some(h) => h.max(0.0),
        None => {
            let mut levels: Vec<f64> = held_pixels
                .all
                .iter()
                .filter_map(|&i| ctx.inputs.point(i))
                .map(|p| ctx.vertical.level(p))
                .collect();
            let low = quantile(&mut levels, ctx.config.width_quantile).unwrap_or(0.0);
            (ctx.vertical.level(g) - low).max(0.0)
        }
    };
    let rim_centre = opening.rim_centre_m;
    let lift = grasp_above_base_m + ctx.config.release_gap_m;
    let t = add(add(rim_centre, sub(g, axis)), scale(up, lift));
    let camera = Pose::try_new(grasp.pose.camera.rotation, t, &grasp.pose.camera.frame_id)
        .map_err(|e| NoProposal::Degenerate {
            what: "release pose",
            detail: e.to_string(),
        })?;
    Ok(Placement {
        pose: ctx.both_frames(camera)?,
        held_axis,
        grasp_above_base_m,
    })
}

fn grasp_of(held: &ObjectProposals) -> Result<&Grasp, NoProposal> {
    match held.support_grasp.reason() {
        Some(cause) => Err(NoProposal::HeldNotGraspable {
            cause: Box::new(cause.clone()),
        }),
        None => held.support_grasp.proposed().ok_or(NoProposal::Degenerate {
            what: "held grasp",
            detail: "missing".into(),
        }),
    }
}

fn opening_of(target: &ObjectProposals) -> Result<&Pour, NoProposal> {
    match target.pour.reason() {
        Some(cause) => Err(NoProposal::TargetHasNoOpening {
            cause: Box::new(cause.clone()),
        }),
        None => target.pour.proposed().ok_or(NoProposal::Degenerate {
            what: "target opening",
            detail: "missing".into(),
        }),
    }
}
