//! A frame's proposals: per object pick, pour and support grasp, then every ordered pair
//! for stacking.

use crate::ManipError;
use crate::config::ProposalConfig;
use crate::context::Context;
use crate::grasp::grasp;
use crate::pour::pour;
use crate::proposal::{FrameProposals, Grasp, NoProposal, ObjectProposals, StackProposal};
use crate::scene::{SceneInputs, object_pixels};
use crate::stack::place;
use crate::vertical::Vertical;
use a4t_core::labels::Affordance;

/// Every proposal of a frame. Errors only on inputs that make the whole frame unusable
/// (mismatched sizes, invalid intrinsics or configuration); an object without a pose gets
/// its reason instead.
pub fn propose(
    inputs: &SceneInputs<'_>,
    config: &ProposalConfig,
) -> Result<FrameProposals, ManipError> {
    inputs.validate()?;
    config.validate()?;
    let ctx = Context {
        inputs,
        config,
        vertical: Vertical::new(inputs.table),
    };
    let pixels = object_pixels(inputs);
    let objects: Vec<ObjectProposals> = pixels
        .iter()
        .map(|o| {
            let pour = pour(&ctx, o);
            let pick = grasp(&ctx, o, Affordance::WrapGrasp, None);
            let support = grasp(&ctx, o, Affordance::Support, pour.as_ref().ok());
            ObjectProposals {
                instance_id: o.id,
                support_grasp: held_grasp(support, &pick).into(),
                pick: pick.into(),
                pour: pour.into(),
            }
        })
        .collect();
    let mut stacks = Vec::new();
    for (held_px, held) in pixels.iter().zip(&objects) {
        for target in objects.iter().filter(|t| t.instance_id != held.instance_id) {
            stacks.push(StackProposal {
                held_id: held.instance_id,
                target_id: target.instance_id,
                place: place(&ctx, (held_px, held), target).into(),
            });
        }
    }
    Ok(FrameProposals { objects, stacks })
}

/// The grasp of an object held for stacking: on its support region, or, where the support
/// band shows too little to grasp (no region, too few points: hidden behind a cup in
/// front, or missed by the labels), by its wall as for pick; the cup is still carried
/// upright and released above the target's rim, so the fingers stay clear of it.
/// Measured with `a4t eval manipulation --data /tmp/ds200` (oracle inputs): a square jar
/// whose support band showed 8 points of the 10 needed (000024, object 3) was refused.
fn held_grasp(
    support: Result<Grasp, NoProposal>,
    pick: &Result<Grasp, NoProposal>,
) -> Result<Grasp, NoProposal> {
    match (support, pick) {
        (Err(NoProposal::NoRegion { .. } | NoProposal::TooFewPoints { .. }), Ok(wall)) => {
            Ok(wall.clone())
        }
        (support, _) => support,
    }
}
