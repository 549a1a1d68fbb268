//! Geometric success criteria, one per task, judged against the generator's exact solid
//! ([`TrueContainer`]). They stand in for the paper's robot trials [A4T, Sec. V-C]: pick
//! = grasped and lifted, pour = the content falls into the container, stack = the held cup
//! ends in the target cup. Every tolerance is a named knob with its reason.
//!
//! Gripper model: a parallel-jaw gripper whose pads meet at the TCP (the pose's origin),
//! approaching along z and closing along x ([`crate::GripperConfig`]); the pads' own size
//! is not modelled.

use super::solid::{TrueContainer, horizontal_offset};
use crate::config::GripperConfig;
use a4t_core::Pose;
use a4t_core::pose::{add, dot, sub};
use serde::{Deserialize, Serialize};

/// Pick tolerances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickTolerances {
    /// The grasp centre must lie at least this far below the rim. 5 mm keeps most of a
    /// 2F-85 pad (22 mm wide) on the wall and off the rim's edge.
    pub rim_margin_m: f64,
    /// The grasp centre may lie at most this far in front of the true outer surface
    /// (along the approach). The depth data behind a pose is a surface seen by the camera;
    /// 5 mm is a few times the sensor noise at 0.5 m (≈ 1 mm) plus the mesh facets, and
    /// less than the pads' half width, so the pads still reach the wall.
    pub max_in_front_m: f64,
    /// Largest angle between the approach and the true inward normal where the approach
    /// enters the object, degrees. A parallel-jaw grasp holds while the contact normals
    /// stay in the friction cone; atan(μ) ≈ 26.6° for μ ≈ 0.5 (rubber-like pads on glass
    /// or plastic), rounded down to 25°.
    pub max_approach_error_deg: f64,
    /// An object is a pick attempt only when its widest true section on the band leaves
    /// the open jaws at least this much room (2.5 mm a side for the arm's positioning and
    /// the camera's calibration): a cup within a few mm of the stroke is no fair trial.
    pub min_jaw_clearance_m: f64,
}

impl Default for PickTolerances {
    fn default() -> Self {
        Self {
            rim_margin_m: 0.005,
            max_in_front_m: 0.005,
            max_approach_error_deg: 25.0,
            min_jaw_clearance_m: 0.005,
        }
    }
}

/// Pour tolerances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PourTolerances {
    /// The pour point, projected along the true axis onto the rim plane, must lie at least
    /// this far inside the opening's edge: half the width (≈ 2 cm) of a stream of small
    /// candies poured from a cup's lip.
    pub opening_margin_m: f64,
    /// The pour point may lie at most this far below the rim plane: the rim points are on
    /// the rim, so lower means a depth error, and a lip lower than this would touch the rim.
    pub max_below_rim_m: f64,
    /// … and at most this far above it: content released higher than 3 cm scatters and
    /// bounces out of a cup-sized opening.
    pub max_above_rim_m: f64,
}

impl Default for PourTolerances {
    fn default() -> Self {
        Self {
            opening_margin_m: 0.01,
            max_below_rim_m: 0.005,
            max_above_rim_m: 0.03,
        }
    }
}

/// Stack tolerances (the axis tolerance is the pair's own clearance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StackTolerances {
    /// A pair is a stacking attempt only when its clearance is at least this: with less,
    /// a cup does not nest reliably even when placed exactly (a 2° tilt of a 10 cm cup
    /// moves its base by 3.5 mm). Same-kind tapered cups, the paper's pairs, have 5–15 mm.
    pub min_clearance_m: f64,
    /// The held base may be released at most this far below the target's rim: the
    /// clearance check assumes the base enters from above; 1 cm lower and a base that is
    /// off by the clearance meets the rim instead.
    pub max_below_rim_m: f64,
    /// … and at most this far above it: a cup dropped from higher than 2 cm can tip on the
    /// rim or bounce out.
    pub max_above_rim_m: f64,
}

impl Default for StackTolerances {
    fn default() -> Self {
        Self {
            min_clearance_m: 0.005,
            max_below_rim_m: 0.01,
            max_above_rim_m: 0.02,
        }
    }
}

/// Every criterion's tolerances.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CriteriaConfig {
    /// Pick (and the held cup's grasp for stacking).
    pub pick: PickTolerances,
    /// Pour.
    pub pour: PourTolerances,
    /// Stack.
    pub stack: StackTolerances,
}

/// Why a grasp fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PickFailure {
    /// The centre is below the base or within the rim margin of the rim (or above it).
    OffWallBand,
    /// The centre is in front of the outer surface by more than the tolerance.
    InFrontOfWall,
    /// The centre is deeper behind the surface than the fingers reach.
    PalmHitsObject,
    /// The approach is off the inward normal by more than the tolerance.
    ApproachOffNormal,
    /// The jaws centred on the pose cannot open around the object.
    TooWide,
}

impl PickFailure {
    /// The failure's name, as serialised.
    pub fn name(self) -> &'static str {
        match self {
            PickFailure::OffWallBand => "off_wall_band",
            PickFailure::InFrontOfWall => "in_front_of_wall",
            PickFailure::PalmHitsObject => "palm_hits_object",
            PickFailure::ApproachOffNormal => "approach_off_normal",
            PickFailure::TooWide => "too_wide",
        }
    }
}

/// A grasp judged against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PickCheck {
    /// Height of the grasp centre above the object's base, m.
    pub height_m: f64,
    /// Distance from where the approach enters the object to the centre, m (negative: the
    /// centre is in front of the surface).
    pub depth_behind_surface_m: f64,
    /// Angle between the approach and the inward normal there, degrees.
    pub approach_error_deg: f64,
    /// Jaw opening the true section needs, centred on the pose, m.
    pub opening_needed_m: f64,
    /// What failed (empty: success).
    pub failures: Vec<PickFailure>,
}

impl PickCheck {
    /// Whether every criterion holds.
    pub fn success(&self) -> bool {
        self.failures.is_empty()
    }
}

/// The pick criterion: the grasp centre lies on the true outer wall band (height between
/// the base and the rim margin, at most `max_in_front_m` in front of the surface where the
/// approach enters it and at most `finger_length_m` behind it), the approach is within
/// `max_approach_error_deg` of the true inward normal there, and the object's true width
/// across the jaws at that height (the section's extent along the jaw axis, measured from
/// the pose) fits the stroke.
pub fn check_pick(
    pose: &Pose,
    object: &TrueContainer,
    gripper: &GripperConfig,
    tol: &PickTolerances,
) -> PickCheck {
    let t = object.to_object(pose.translation_m);
    let z = object.dir_to_object(pose.axis(2));
    let x = object.dir_to_object(pose.axis(0));
    let mut failures = Vec::new();
    let height_m = t[2];
    if !(height_m >= 0.0 && height_m <= object.height_m - tol.rim_margin_m) {
        failures.push(PickFailure::OffWallBand);
    }
    let travel = gripper.approach_distance_m.max(gripper.finger_length_m);
    let (depth, normal) = match object.entry(t, z, travel) {
        Some((s, q)) => (s, object.outer_normal(q)),
        None => (-object.outer_distance(t), object.outer_normal(t)),
    };
    if depth < -tol.max_in_front_m {
        failures.push(PickFailure::InFrontOfWall);
    }
    if depth > gripper.finger_length_m {
        failures.push(PickFailure::PalmHitsObject);
    }
    let approach_error_deg =
        normal.map_or(180.0, |n| (-dot(z, n)).clamp(-1.0, 1.0).acos().to_degrees());
    if approach_error_deg > tol.max_approach_error_deg {
        failures.push(PickFailure::ApproachOffNormal);
    }
    let jaw_len = x[0].hypot(x[1]);
    let opening_needed_m = if jaw_len > 1e-9 {
        let (ux, uy) = (x[0] / jaw_len, x[1] / jaw_len);
        let section = object.outer_at(height_m.clamp(0.0, object.height_m));
        let offset = t[0] * ux + t[1] * uy;
        2.0 * (offset.abs() + section.reach(ux, uy))
    } else {
        f64::INFINITY
    };
    if opening_needed_m > gripper.stroke_m {
        failures.push(PickFailure::TooWide);
    }
    PickCheck {
        height_m,
        depth_behind_surface_m: depth,
        approach_error_deg,
        opening_needed_m: opening_needed_m.min(1e3),
        failures,
    }
}

/// Why a pour fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PourFailure {
    /// Not inside the opening by the margin.
    OutsideOpening,
    /// Below the rim by more than the tolerance.
    BelowRim,
    /// Above the rim by more than the tolerance.
    TooHigh,
}

impl PourFailure {
    /// The failure's name, as serialised.
    pub fn name(self) -> &'static str {
        match self {
            PourFailure::OutsideOpening => "outside_opening",
            PourFailure::BelowRim => "below_rim",
            PourFailure::TooHigh => "too_high",
        }
    }
}

/// A pour pose judged against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PourCheck {
    /// Horizontal distance of the pour point from the true axis, m.
    pub offset_from_axis_m: f64,
    /// How far inside the opening's edge the projected point lies, m (negative: outside).
    pub inside_opening_m: f64,
    /// Height of the pour point above the true rim plane, m.
    pub height_above_rim_m: f64,
    /// Angle between the pose's z and the true axis pointing down, degrees (reported,
    /// not judged: the content falls where T is).
    pub tilt_deg: f64,
    /// What failed (empty: success).
    pub failures: Vec<PourFailure>,
}

impl PourCheck {
    /// Whether every criterion holds.
    pub fn success(&self) -> bool {
        self.failures.is_empty()
    }
}

/// The pour criterion: T projected along the true axis onto the rim plane lies inside the
/// true opening by at least `opening_margin_m`, and T is between `max_below_rim_m` below
/// and `max_above_rim_m` above the rim plane.
pub fn check_pour(pose: &Pose, object: &TrueContainer, tol: &PourTolerances) -> PourCheck {
    let t = object.to_object(pose.translation_m);
    let z = object.dir_to_object(pose.axis(2));
    let inside_opening_m = -object.opening.signed_distance(t[0], t[1]);
    let height_above_rim_m = t[2] - object.height_m;
    let mut failures = Vec::new();
    if inside_opening_m < tol.opening_margin_m {
        failures.push(PourFailure::OutsideOpening);
    }
    if height_above_rim_m < -tol.max_below_rim_m {
        failures.push(PourFailure::BelowRim);
    }
    if height_above_rim_m > tol.max_above_rim_m {
        failures.push(PourFailure::TooHigh);
    }
    PourCheck {
        offset_from_axis_m: t[0].hypot(t[1]),
        inside_opening_m,
        height_above_rim_m,
        tilt_deg: (-z[2]).clamp(-1.0, 1.0).acos().to_degrees(),
        failures,
    }
}

/// Why a stack fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StackFailure {
    /// The held cup's grasp fails the pick criterion.
    HeldGraspFails,
    /// The held base is wider than the target's opening: it cannot nest at all.
    NoClearance,
    /// The held axis lands farther from the target's axis than the clearance.
    AxisOutsideClearance,
    /// The held base is released too far below the target's rim.
    BelowRim,
    /// … or too far above it.
    TooHigh,
}

impl StackFailure {
    /// The failure's name, as serialised.
    pub fn name(self) -> &'static str {
        match self {
            StackFailure::HeldGraspFails => "held_grasp_fails",
            StackFailure::NoClearance => "no_clearance",
            StackFailure::AxisOutsideClearance => "axis_outside_clearance",
            StackFailure::BelowRim => "below_rim",
            StackFailure::TooHigh => "too_high",
        }
    }
}

/// A stack judged against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StackCheck {
    /// The held cup's grasp.
    pub grasp: PickCheck,
    /// Horizontal distance of the released held axis from the target's axis, m.
    pub axis_offset_m: f64,
    /// The pair's clearance: the opening's inscribed radius minus the held base's
    /// circumscribed radius, m (orientation-free, so conservative for rectangles).
    pub clearance_m: f64,
    /// Height of the released held base above the target's rim plane, m.
    pub base_above_rim_m: f64,
    /// What failed (empty: success).
    pub failures: Vec<StackFailure>,
}

impl StackCheck {
    /// Whether every criterion holds.
    pub fn success(&self) -> bool {
        self.failures.is_empty()
    }
}

/// The stack criterion. The held cup is grasped at `grasp` (which must pass
/// [`check_pick`]) and moves rigidly with the gripper to `release` (same orientation): its
/// true base centre lands at `base + (release − grasp)`. There the held cup's axis must be
/// within the pair's clearance of the target's true axis, and its base between
/// `max_below_rim_m` below and `max_above_rim_m` above the target's true rim.
pub fn check_stack(
    grasp: &Pose,
    release: &Pose,
    held: &TrueContainer,
    target: &TrueContainer,
    gripper: &GripperConfig,
    tol: &CriteriaConfig,
) -> StackCheck {
    let grasp_check = check_pick(grasp, held, gripper, &tol.pick);
    let moved = sub(release.translation_m, grasp.translation_m);
    let landed = target.to_object(add(held.base_centre_in_camera(), moved));
    let axis_offset_m = horizontal_offset(landed, [0.0; 3]);
    let clearance_m = target.opening.inscribed_radius() - held.base.circumscribed_radius();
    let base_above_rim_m = landed[2] - target.height_m;
    let mut failures = Vec::new();
    if !grasp_check.success() {
        failures.push(StackFailure::HeldGraspFails);
    }
    if clearance_m <= 0.0 {
        failures.push(StackFailure::NoClearance);
    } else if axis_offset_m > clearance_m {
        failures.push(StackFailure::AxisOutsideClearance);
    }
    if base_above_rim_m < -tol.stack.max_below_rim_m {
        failures.push(StackFailure::BelowRim);
    }
    if base_above_rim_m > tol.stack.max_above_rim_m {
        failures.push(StackFailure::TooHigh);
    }
    StackCheck {
        grasp: grasp_check,
        axis_offset_m,
        clearance_m,
        base_above_rim_m,
        failures,
    }
}
