//! Scoring a frame's proposals against its scene annotation: which attempts the truth
//! poses, which perceived instance answers each true object, and the success counts per
//! task (the paper's Table III, judged by [`super::criteria`]).
//!
//! Attempts (what a person would ask the robot to do in the scene):
//! - pick: every visible object whose wrap-grasp region is visible in the true labels and
//!   which fits the gripper on its whole wrap-grasp band: its widest true section there
//!   (support band to rim), across the jaws of a horizontal approach from the camera's
//!   side, leaves `min_jaw_clearance_m` of the stroke free (a bowl wider than 85 mm is no
//!   attempt for a 2F-85, nor is a tapered cup that fits only near its base), and whose
//!   wall there is nowhere steeper than the approach tolerance
//!   ([`TrueContainer::steepest_wall_tilt_deg`]);
//! - pour: every visible object whose contain region is visible in the true labels;
//! - stack: every ordered pair of distinct visible objects that can nest — the held cup's
//!   base fits through the target's opening with at least `min_clearance_m` to spare
//!   ([`super::criteria::StackTolerances`]) — with the held cup's
//!   support region and the target's contain region visible, and the held cup as narrow
//!   and as upright on its whole support band (a bowl's foot, 40–60° from vertical, holds
//!   no level grasp, and a grasp tilted to its normal comes up through the table). The
//!   paper stacks a cup into one "of the same kind" because such cups nest; the generator
//!   rarely puts two of a kind in a scene, so nesting itself defines the pairs.
//!
//! A perceived instance answers the true object it overlaps most
//! ([`match_instances`]); a true object that no perceived instance overlaps fails its
//! attempts, as does a missing proposal.

use super::criteria::{
    CriteriaConfig, PickFailure, PourFailure, StackFailure, check_pick, check_pour, check_stack,
};
use super::solid::TrueContainer;
use crate::ManipError;
use crate::config::GripperConfig;
use crate::proposal::FrameProposals;
use a4t_core::LabelMap;
use a4t_core::labels::Affordance;
use a4t_io::dataset::{ObjectAnnotation, SceneAnnotation};
use serde::Serialize;
use std::collections::BTreeMap;

/// Attempts and successes of one task, with the failures counted by reason.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct TaskScore {
    /// Attempts the truth poses.
    pub attempts: usize,
    /// Of which succeeded.
    pub successes: usize,
    /// Failed attempts by reason (`no_match`, `no_proposal:<kind>`, criterion names).
    pub failures: BTreeMap<String, usize>,
    /// Objects (pairs for stacking) of the scenes that pose no attempt, by reason.
    pub not_posed: BTreeMap<String, usize>,
}

impl TaskScore {
    /// Success rate, percent; `None` without attempts.
    pub fn rate_percent(&self) -> Option<f64> {
        (self.attempts > 0).then(|| 100.0 * self.successes as f64 / self.attempts as f64)
    }

    /// Adds another score's counts.
    pub fn merge(&mut self, other: &TaskScore) {
        self.attempts += other.attempts;
        self.successes += other.successes;
        for (k, v) in &other.failures {
            *self.failures.entry(k.clone()).or_default() += v;
        }
        for (k, v) in &other.not_posed {
            *self.not_posed.entry(k.clone()).or_default() += v;
        }
    }

    fn skip(&mut self, why: &str) {
        *self.not_posed.entry(why.to_string()).or_default() += 1;
    }

    fn record(&mut self, outcome: Result<(), String>) {
        self.attempts += 1;
        match outcome {
            Ok(()) => self.successes += 1,
            Err(why) => *self.failures.entry(why).or_default() += 1,
        }
    }
}

/// The three tasks' scores by the geometric criteria, and pour and stack by the physics
/// check (empty unless it ran: [`score_frame_with_physics`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct SceneScore {
    /// Picking.
    pub pick: TaskScore,
    /// Pouring.
    pub pour: TaskScore,
    /// Stacking.
    pub stack: TaskScore,
    /// Pouring, candies simulated.
    pub pour_physics: TaskScore,
    /// Stacking, the held cup simulated.
    pub stack_physics: TaskScore,
}

impl SceneScore {
    /// Adds another scene's counts.
    pub fn merge(&mut self, other: &SceneScore) {
        self.pick.merge(&other.pick);
        self.pour.merge(&other.pour);
        self.stack.merge(&other.stack);
        self.pour_physics.merge(&other.pour_physics);
        self.stack_physics.merge(&other.stack_physics);
    }
}

/// The physics check's knobs when it is built, else nothing can be asked of it.
#[cfg(feature = "physics")]
type Physics = super::physics::PhysicsConfig;
#[cfg(not(feature = "physics"))]
#[derive(Debug)]
enum Physics {}

/// What is true about the frame.
#[derive(Debug, Clone, Copy)]
pub struct Truth<'a> {
    /// The exact scene.
    pub annotation: &'a SceneAnnotation,
    /// The true instance map (0 background, k = `annotation.objects[k-1]`).
    pub instances: &'a LabelMap,
}

/// For each true object k (index k − 1), the perceived instance id with the largest
/// overlap with it in the true instance map; `None` when nothing overlaps. Ties go to the
/// smaller id.
pub fn match_instances(perceived: &LabelMap, truth: &LabelMap, objects: usize) -> Vec<Option<u8>> {
    let mut overlap = vec![[0usize; 256]; objects];
    for (&p, &t) in perceived.as_slice().iter().zip(truth.as_slice()) {
        if p != 0 && t != 0 && (t as usize) <= objects {
            overlap[t as usize - 1][p as usize] += 1;
        }
    }
    overlap
        .iter()
        .map(|row| {
            let (best, &n) = row
                .iter()
                .enumerate()
                .rev()
                .max_by_key(|(_, n)| **n)
                .unwrap_or((0, &0));
            (n > 0).then_some(best as u8)
        })
        .collect()
}

/// Scores one frame's proposals (computed on `perceived_instances`) against the truth by
/// the geometric criteria.
pub fn score_frame(
    proposals: &FrameProposals,
    perceived_instances: &LabelMap,
    truth: &Truth<'_>,
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
) -> Result<SceneScore, ManipError> {
    score(
        proposals,
        perceived_instances,
        truth,
        gripper,
        criteria,
        None,
    )
}

/// [`score_frame`], and the same pour and stack attempts acted out by the physics check
/// ([`super::physics`]) into [`SceneScore::pour_physics`] and
/// [`SceneScore::stack_physics`].
#[cfg(feature = "physics")]
pub fn score_frame_with_physics(
    proposals: &FrameProposals,
    perceived_instances: &LabelMap,
    truth: &Truth<'_>,
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
    physics: &super::physics::PhysicsConfig,
) -> Result<SceneScore, ManipError> {
    let p = Some(physics);
    score(proposals, perceived_instances, truth, gripper, criteria, p)
}

fn score(
    proposals: &FrameProposals,
    perceived_instances: &LabelMap,
    truth: &Truth<'_>,
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
    physics: Option<&Physics>,
) -> Result<SceneScore, ManipError> {
    a4t_core::SizeMismatch::check(
        "perceived instance map",
        truth.instances.size(),
        perceived_instances.size(),
    )?;
    let annotations = &truth.annotation.objects;
    let solids = annotations
        .iter()
        .map(TrueContainer::from_annotation)
        .collect::<Result<Vec<_>, _>>()?;
    let matches = match_instances(perceived_instances, truth.instances, annotations.len());
    let mut score = SceneScore::default();
    for (k, (ann, solid)) in annotations.iter().zip(&solids).enumerate() {
        match pick_is_posed(ann, solid, gripper, criteria) {
            Ok(()) => score
                .pick
                .record(judge_pick(proposals, matches[k], solid, gripper, criteria)),
            Err(why) => score.pick.skip(why),
        }
        match pour_is_posed(ann) {
            Ok(()) => {
                score
                    .pour
                    .record(judge_pour(proposals, matches[k], solid, criteria));
                #[cfg(feature = "physics")]
                if let Some(cfg) = physics {
                    score
                        .pour_physics
                        .record(simulate_pour(proposals, matches[k], solid, cfg));
                }
            }
            Err(why) => {
                score.pour.skip(why);
                if physics.is_some() {
                    score.pour_physics.skip(why);
                }
            }
        }
    }
    for (h, held) in annotations.iter().zip(&solids).enumerate() {
        for (t, target) in annotations.iter().zip(&solids).enumerate() {
            if h == t {
                continue;
            }
            match stack_is_posed(held, target, gripper, criteria) {
                Ok(()) => {
                    let pair = (matches[h], matches[t]);
                    let solids = (held.1, target.1);
                    score
                        .stack
                        .record(judge_stack(proposals, pair, solids, gripper, criteria));
                    #[cfg(feature = "physics")]
                    if let Some(cfg) = physics {
                        score.stack_physics.record(simulate_stack(
                            proposals, pair, solids, gripper, criteria, cfg,
                        ));
                    }
                }
                Err(why) => {
                    score.stack.skip(why);
                    if physics.is_some() {
                        score.stack_physics.skip(why);
                    }
                }
            }
        }
    }
    Ok(score)
}

fn visible_with(ann: &ObjectAnnotation, region: Affordance) -> Result<(), &'static str> {
    if ann.pixel_count == 0 {
        return Err("not_visible");
    }
    if !ann.affordances.contains(&region) {
        return Err(match region {
            Affordance::Contain => "contain_not_visible",
            Affordance::Support => "support_not_visible",
            _ => "wrap_grasp_not_visible",
        });
    }
    Ok(())
}

/// True width across the jaws of a horizontal approach from the camera's side, at height
/// `z`, twice the section's reach along the jaw axis.
fn camera_side_width(solid: &TrueContainer, z: f64) -> f64 {
    // The jaws close across the direction towards the camera.
    let (ux, uy) = solid
        .towards_camera_xy()
        .map_or((1.0, 0.0), |(x, y)| (-y, x));
    2.0 * solid.outer_at(z).reach(ux, uy)
}

/// The band's widest section is at one of the listed heights (linear in between) or at
/// the band's ends.
fn widest_on_band(solid: &TrueContainer, lo: f64, hi: f64) -> f64 {
    solid
        .band_heights(lo, hi)
        .into_iter()
        .map(|z| camera_side_width(solid, z))
        .fold(0.0, f64::max)
}

/// Why a band between `lo` and `hi` holds no level grasp of the gripper from the camera's
/// side: too wide for the stroke with the clearance, or steeper than the approach
/// tolerance somewhere.
#[derive(Clone, Copy)]
enum BandFault {
    TooWide,
    TooSteep,
}

fn band_fault(
    solid: &TrueContainer,
    (lo, hi): (f64, f64),
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
) -> Option<BandFault> {
    let widest = widest_on_band(solid, lo, hi);
    if widest + criteria.pick.min_jaw_clearance_m > gripper.stroke_m {
        return Some(BandFault::TooWide);
    }
    (solid.steepest_wall_tilt_deg(lo, hi) > criteria.pick.max_approach_error_deg)
        .then_some(BandFault::TooSteep)
}

fn pick_is_posed(
    ann: &ObjectAnnotation,
    solid: &TrueContainer,
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
) -> Result<(), &'static str> {
    visible_with(ann, Affordance::WrapGrasp)?;
    let band = (solid.support_band_height_m, solid.height_m);
    match band_fault(solid, band, gripper, criteria) {
        Some(BandFault::TooWide) => Err("wider_than_the_stroke"),
        Some(BandFault::TooSteep) => Err("wall_too_steep"),
        None => Ok(()),
    }
}

fn pour_is_posed(ann: &ObjectAnnotation) -> Result<(), &'static str> {
    visible_with(ann, Affordance::Contain)
}

fn stack_is_posed(
    (held_ann, held): (&ObjectAnnotation, &TrueContainer),
    (target_ann, target): (&ObjectAnnotation, &TrueContainer),
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
) -> Result<(), &'static str> {
    visible_with(held_ann, Affordance::Support)?;
    visible_with(target_ann, Affordance::Contain)?;
    let clearance = target.opening.inscribed_radius() - held.base.circumscribed_radius();
    if clearance < criteria.stack.min_clearance_m {
        return Err("does_not_nest");
    }
    match band_fault(held, (0.0, held.support_band_height_m), gripper, criteria) {
        Some(BandFault::TooWide) => Err("held_wider_than_the_stroke"),
        Some(BandFault::TooSteep) => Err("held_support_too_steep"),
        None => Ok(()),
    }
}

fn failure_names<T: Copy>(failures: &[T], name: fn(T) -> &'static str) -> String {
    let names: Vec<&str> = failures.iter().map(|&f| name(f)).collect();
    names.join("+")
}

fn judge_pick(
    proposals: &FrameProposals,
    matched: Option<u8>,
    solid: &TrueContainer,
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
) -> Result<(), String> {
    let id = matched.ok_or("no_match")?;
    let object = proposals.object(id).ok_or("no_match")?;
    let grasp = match object.pick.reason() {
        Some(r) => return Err(format!("no_proposal:{}", r.kind())),
        None => object.pick.proposed().ok_or("no_proposal")?,
    };
    let check = check_pick(&grasp.pose.camera, solid, gripper, &criteria.pick);
    tracing::debug!(
        object = solid.instance_id,
        failures = failure_names(&check.failures, PickFailure::name),
        height_m = check.height_m,
        depth_behind_surface_m = check.depth_behind_surface_m,
        approach_error_deg = check.approach_error_deg,
        opening_needed_m = check.opening_needed_m,
        proposed_opening_m = grasp.opening_needed_m,
        "pick attempt"
    );
    check
        .success()
        .then_some(())
        .ok_or_else(|| failure_names(&check.failures, PickFailure::name))
}

fn judge_pour(
    proposals: &FrameProposals,
    matched: Option<u8>,
    solid: &TrueContainer,
    criteria: &CriteriaConfig,
) -> Result<(), String> {
    let pose = pour_pose(proposals, matched)?;
    let check = check_pour(pose, solid, &criteria.pour);
    tracing::debug!(
        object = solid.instance_id,
        failures = failure_names(&check.failures, PourFailure::name),
        offset_from_axis_m = check.offset_from_axis_m,
        inside_opening_m = check.inside_opening_m,
        height_above_rim_m = check.height_above_rim_m,
        "pour attempt"
    );
    check
        .success()
        .then_some(())
        .ok_or_else(|| failure_names(&check.failures, PourFailure::name))
}

/// The pour proposal answering `solid`, or why there is none.
fn pour_pose(proposals: &FrameProposals, matched: Option<u8>) -> Result<&a4t_core::Pose, String> {
    let id = matched.ok_or("no_match")?;
    let object = proposals.object(id).ok_or("no_match")?;
    match object.pour.reason() {
        Some(r) => Err(format!("no_proposal:{}", r.kind())),
        None => Ok(&object.pour.proposed().ok_or("no_proposal")?.pose.camera),
    }
}

/// The stack's (held grasp, release) poses for the pair, or why there are none.
fn stack_poses(
    proposals: &FrameProposals,
    matched: (Option<u8>, Option<u8>),
) -> Result<(&a4t_core::Pose, &a4t_core::Pose), String> {
    let (Some(h), Some(t)) = matched else {
        return Err("no_match".into());
    };
    if h == t {
        return Err("held_and_target_merged".into());
    }
    let stack = proposals.stack(h, t).ok_or("no_match")?;
    let place = match stack.place.reason() {
        Some(r) => return Err(format!("no_proposal:{}", r.detailed_kind())),
        None => stack.place.proposed().ok_or("no_proposal")?,
    };
    let grasp = proposals
        .object(h)
        .and_then(|o| o.support_grasp.proposed())
        .ok_or("no_proposal:held_not_graspable")?;
    Ok((&grasp.pose.camera, &place.pose.camera))
}

#[cfg(feature = "physics")]
fn simulate_pour(
    proposals: &FrameProposals,
    matched: Option<u8>,
    solid: &TrueContainer,
    cfg: &Physics,
) -> Result<(), String> {
    let pose = pour_pose(proposals, matched)?;
    let sim =
        super::physics::simulate_pour(pose, solid, cfg).map_err(|e| format!("physics:{e}"))?;
    sim.success
        .then_some(())
        .ok_or_else(|| "candies_outside".to_string())
}

/// The held cup must first be grasped: the pick criterion judges that (a physics grasp
/// is optional in the issue and not simulated), then the release is simulated.
#[cfg(feature = "physics")]
fn simulate_stack(
    proposals: &FrameProposals,
    matched: (Option<u8>, Option<u8>),
    (held, target): (&TrueContainer, &TrueContainer),
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
    cfg: &Physics,
) -> Result<(), String> {
    let (grasp, release) = stack_poses(proposals, matched)?;
    if !check_pick(grasp, held, gripper, &criteria.pick).success() {
        return Err(StackFailure::HeldGraspFails.name().into());
    }
    let sim = super::physics::simulate_stack(grasp, release, held, target, cfg)
        .map_err(|e| format!("physics:{e}"))?;
    tracing::debug!(
        held = held.instance_id,
        target = target.instance_id,
        success = sim.success,
        base_above_rim_m = sim.base_above_rim_m,
        axis_offset_m = sim.axis_offset_m,
        tilt_deg = sim.tilt_deg,
        "stack simulation"
    );
    sim.success
        .then_some(())
        .ok_or_else(|| "not_nested".to_string())
}

fn judge_stack(
    proposals: &FrameProposals,
    matched: (Option<u8>, Option<u8>),
    solids: (&TrueContainer, &TrueContainer),
    gripper: &GripperConfig,
    criteria: &CriteriaConfig,
) -> Result<(), String> {
    let (grasp, release) = stack_poses(proposals, matched).inspect_err(|why| {
        let refusal = matched
            .0
            .zip(matched.1)
            .and_then(|(h, t)| proposals.stack(h, t))
            .and_then(|s| s.place.reason().map(ToString::to_string));
        tracing::debug!(
            held = solids.0.instance_id,
            target = solids.1.instance_id,
            why,
            refusal,
            true_held_base_width_m = 2.0 * solids.0.base.circumscribed_radius(),
            true_target_opening_m = 2.0 * solids.1.opening.inscribed_radius(),
            "stack attempt without poses"
        );
    })?;
    let check = check_stack(grasp, release, solids.0, solids.1, gripper, criteria);
    trace_stack(proposals, matched, solids, grasp, &check);
    check
        .success()
        .then_some(())
        .ok_or_else(|| failure_names(&check.failures, StackFailure::name))
}

/// `--log debug`: where a stack's error comes from, each estimate against the truth
/// (object frames, z up from the base): the target's rim centre (horizontal offset from
/// its axis, height above its rim), the held cup's axis estimate (the held rim centre's
/// horizontal offset from the held axis) and the grasp's height above the held base.
fn trace_stack(
    proposals: &FrameProposals,
    (h, t): (Option<u8>, Option<u8>),
    (held, target): (&TrueContainer, &TrueContainer),
    grasp: &a4t_core::Pose,
    check: &super::criteria::StackCheck,
) {
    if !tracing::enabled!(tracing::Level::DEBUG) {
        return;
    }
    let pour_of = |id: Option<u8>| {
        id.and_then(|i| proposals.object(i))
            .and_then(|o| o.pour.proposed())
    };
    let rim = |solid: &TrueContainer, id| {
        pour_of(id).map(|p| {
            let c = solid.to_object(p.rim_centre_m);
            (c[0].hypot(c[1]), c[2] - solid.height_m, p.opening_width_m)
        })
    };
    let placement = h
        .zip(t)
        .and_then(|(h, t)| proposals.stack(h, t))
        .and_then(|s| s.place.proposed());
    let grasp_in_held = held.to_object(grasp.translation_m);
    let jaws_in_held = held.dir_to_object(grasp.axis(0));
    let held_section = held.outer_at(grasp_in_held[2].clamp(0.0, held.height_m));
    let held_grasp = h
        .and_then(|i| proposals.object(i))
        .and_then(|o| o.support_grasp.proposed());
    tracing::debug!(
        held = held.instance_id,
        target = target.instance_id,
        failures = failure_names(&check.failures, StackFailure::name),
        held_grasp_failures = failure_names(&check.grasp.failures, PickFailure::name),
        held_grasp_approach_error_deg = check.grasp.approach_error_deg,
        held_grasp_height_m = check.grasp.height_m,
        held_grasp_depth_behind_surface_m = check.grasp.depth_behind_surface_m,
        held_grasp_opening_needed_m = check.grasp.opening_needed_m,
        axis_offset_m = check.axis_offset_m,
        clearance_m = check.clearance_m,
        base_above_rim_m = check.base_above_rim_m,
        target_rim = ?rim(target, t),
        target_true_opening_m = 2.0 * target.opening.inscribed_radius(),
        held_rim = ?rim(held, h),
        held_axis = ?placement.map(|p| p.held_axis),
        grasp_axis_offset_m = grasp_in_held[0].hypot(grasp_in_held[1]),
        grasp_above_base_m = ?placement.map(|p| p.grasp_above_base_m),
        true_grasp_above_base_m = grasp_in_held[2],
        held_grasp_xy_m = ?(grasp_in_held[0], grasp_in_held[1]),
        held_jaw_angle_deg = jaws_in_held[1].atan2(jaws_in_held[0]).to_degrees(),
        held_section_half_m = ?(held_section.half_x_m, held_section.half_y_m),
        held_grasp_width_m = ?held_grasp.map(|g| g.width_across_jaws_m),
        held_grasp_opening_m = ?held_grasp.map(|g| g.opening_needed_m),
        held_rim_shape = ?pour_of(h).map(|p| (p.rim_shape, p.rim_inliers)),
        "stack attempt"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    #[test]
    fn test_match_by_largest_overlap_and_unmatched() {
        let size = ImageSize::new(4, 1);
        let truth = LabelMap::try_new(size, vec![1, 1, 1, 2]).unwrap();
        let perceived = LabelMap::try_new(size, vec![3, 5, 5, 0]).unwrap();
        assert_eq!(
            match_instances(&perceived, &truth, 3),
            vec![Some(5), None, None]
        );
    }
}
