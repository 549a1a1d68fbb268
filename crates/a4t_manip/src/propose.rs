//! A frame's proposals: per object pick, pour and support grasp, then every ordered pair
//! for stacking.

use crate::ManipError;
use crate::config::ProposalConfig;
use crate::context::Context;
use crate::grasp::grasp;
use crate::pour::pour;
use crate::proposal::{FrameProposals, ObjectProposals, StackProposal};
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
            let axis = pour.as_ref().ok();
            ObjectProposals {
                instance_id: o.id,
                pick: grasp(&ctx, o, Affordance::WrapGrasp, None).into(),
                support_grasp: grasp(&ctx, o, Affordance::Support, axis).into(),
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
