//! What the proposals are, and why there is none: the types [`crate::propose()`] returns
//! and `result.json` holds.
//!
//! Every pose is `frame_from_gripper` in the gripper frame of [`crate::GripperConfig`]
//! (z approach, jaws closing along x), serialised as a4t's pose record: 4x4 matrix,
//! translation + quaternion (x, y, z, w), UR axis-angle vector, frame id and units.

use crate::vertical::UpSource;
use a4t_core::Pose;
use a4t_core::labels::Affordance;
use a4t_geom::Plane;
use serde::{Serialize, Serializer};

/// A gripper pose in the camera frame and, given `robot_from_camera`, in the robot frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperPose {
    /// `camera_from_gripper` (frame "camera_opencv").
    pub camera: Pose,
    /// `robot_from_gripper`, when the camera's placement on the robot is known.
    pub robot: Option<Pose>,
}

impl Serialize for GripperPose {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Record {
            camera: a4t_core::pose::PoseRecord,
            robot: Option<a4t_core::pose::PoseRecord>,
        }
        Record {
            camera: self.camera.to_record(),
            robot: self.robot.as_ref().map(Pose::to_record),
        }
        .serialize(s)
    }
}

/// The 3D points a pose came from, summarised (count, mean, bounding box; camera frame,
/// metres) to keep `result.json` small.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PointSummary {
    /// Number of points.
    pub count: usize,
    /// Their mean.
    pub mean_m: [f64; 3],
    /// Smallest coordinate per axis.
    pub min_m: [f64; 3],
    /// Largest coordinate per axis.
    pub max_m: [f64; 3],
}

impl PointSummary {
    /// Summary of `points`; `None` when empty.
    pub fn of(points: &[[f64; 3]]) -> Option<Self> {
        if points.is_empty() {
            return None;
        }
        let mut sum = [0.0; 3];
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in points {
            for k in 0..3 {
                sum[k] += p[k];
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        Some(Self {
            count: points.len(),
            mean_m: sum.map(|v| v / points.len() as f64),
            min_m: lo,
            max_m: hi,
        })
    }
}

/// A grasp: pick [A4T, Sec. III-D] on the wrap-grasp region, or the held object's grasp
/// for stacking on its support region.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grasp {
    /// Which region it was computed from.
    pub region: Affordance,
    /// The gripper pose; its translation is the mean of the region's points.
    pub pose: GripperPose,
    /// The region's points.
    pub points: PointSummary,
    /// The region's centre pixel `[x, y]`, whose normal gave the approach.
    pub centre_pixel_xy: [usize; 2],
    /// The object's width across the jaws at the grasp height, from the depth points, m.
    pub width_across_jaws_m: f64,
    /// The jaw opening it needs with the jaws centred on the pose, m.
    pub opening_needed_m: f64,
    /// Height of the pose above the table, m (`None` without a table).
    pub height_above_table_m: Option<f64>,
    /// Where "vertical" came from.
    pub up: UpSource,
}

/// A pour pose [A4T, Sec. III-D] over a container's opening.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pour {
    /// The gripper pose; its translation is the mean of the rim points (plane inliers).
    pub pose: GripperPose,
    /// The opening's centre in the rim plane (the middle of the rim's extent; camera
    /// frame, m): where a stacked cup's axis goes.
    pub rim_centre_m: [f64; 3],
    /// The rim points the plane was fitted to.
    pub rim_points: PointSummary,
    /// How many of them are inliers of the rim plane.
    pub rim_inliers: usize,
    /// The rim plane (camera frame, normal towards the camera).
    pub rim_plane: Plane,
    /// How the rim centre was found.
    pub rim_shape: RimShape,
    /// Twice the `opening_quantile` of the inliers' distances from the rim centre in the
    /// rim plane, m.
    pub opening_width_m: f64,
    /// Where "vertical" came from.
    pub up: UpSource,
}

/// How a rim's centre was found (see [`crate::ProposalConfig::max_rim_circle_rms_ratio`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RimShape {
    /// Round: the centre of the circle fitted to the rim points.
    Round {
        /// The circle's radius, m.
        radius_m: f64,
        /// RMS distance of the kept rim points from it, m.
        rms_m: f64,
    },
    /// Not round, or too short an arc to tell: the middle of the rim points' extent.
    Extent,
}

/// How the held cup's axis was estimated for a stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisEstimate {
    /// Its own rim centre (its pour point): the axis passes through it.
    RimCentre,
    /// No rim seen: the grasp centre is taken to be on the axis.
    GraspCentre,
}

/// Where the gripper releases a held cup into a target cup.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Placement {
    /// The gripper pose at release: the held grasp's orientation (the cup stays upright),
    /// moved so that the held cup's estimated axis passes through the target's rim centre
    /// and its base is `release_gap_m` above the target's rim.
    pub pose: GripperPose,
    /// How the held cup's axis was found.
    pub held_axis: AxisEstimate,
    /// Estimated height of the held grasp above the held cup's base, m.
    pub grasp_above_base_m: f64,
}

/// Which point of an approach is too low.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ApproachPoint {
    /// The pose itself.
    Pose,
    /// The pre-grasp point, `approach_distance_m` back along −z.
    PreGrasp,
}

/// Why an object (or a pair) has no proposal for a task.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoProposal {
    /// The object has no pixel of the region (e.g. no contain region: nothing to pour into).
    #[error("no {} region", region.name())]
    NoRegion {
        /// The region.
        region: Affordance,
    },
    /// Too few pixels of the region have depth.
    #[error("the {} region has {points} 3D point(s), {needed} needed", region.name())]
    TooFewPoints {
        /// The region (contain: its rim points).
        region: Affordance,
        /// Points with valid depth.
        points: usize,
        /// The configured minimum.
        needed: usize,
    },
    /// No valid normal near the region's centre pixel.
    #[error("no valid normal at the centre of the {} region", region.name())]
    NoNormal {
        /// The region.
        region: Affordance,
    },
    /// The points do not determine what is needed (a plane, an axis).
    #[error("degenerate {what}: {detail}")]
    Degenerate {
        /// What could not be determined.
        what: &'static str,
        /// Why.
        detail: String,
    },
    /// The rim plane is far from parallel to the table.
    #[error("the rim plane is tilted {tilt_deg:.1}° from the table (at most {max_deg:.1}°)")]
    RimTilted {
        /// Its tilt, degrees.
        tilt_deg: f64,
        /// The configured bound.
        max_deg: f64,
    },
    /// The object is wider across the jaws than the stroke.
    #[error("needs a {opening_needed_m:.3} m jaw opening, the stroke is {stroke_m:.3} m")]
    TooWide {
        /// Opening needed with the jaws centred on the pose, m.
        opening_needed_m: f64,
        /// The gripper's stroke, m.
        stroke_m: f64,
    },
    /// The approach would hit the table.
    #[error("the {point:?} point is {height_m:.3} m above the table")]
    HitsTable {
        /// Which point.
        point: ApproachPoint,
        /// Its height above the table, m.
        height_m: f64,
    },
    /// Stacking: the held object has no support grasp.
    #[error("the held object cannot be grasped: {cause}")]
    HeldNotGraspable {
        /// Why.
        cause: Box<NoProposal>,
    },
    /// Stacking: the target has no pour pose.
    #[error("the target has no opening to stack into: {cause}")]
    TargetHasNoOpening {
        /// Why.
        cause: Box<NoProposal>,
    },
    /// Stacking: the held object's base is wider than the target's opening (as measured).
    #[error("held base {held_width_m:.3} m wider than the target's opening {opening_width_m:.3} m")]
    HeldWiderThanOpening {
        /// The held object's width across the jaws at its support grasp, m.
        held_width_m: f64,
        /// The target's opening width, m.
        opening_width_m: f64,
    },
}

impl NoProposal {
    /// The reason's name, as in the JSON `kind` (for counting failures by reason).
    pub fn kind(&self) -> &'static str {
        match self {
            NoProposal::NoRegion { .. } => "no_region",
            NoProposal::TooFewPoints { .. } => "too_few_points",
            NoProposal::NoNormal { .. } => "no_normal",
            NoProposal::Degenerate { .. } => "degenerate",
            NoProposal::RimTilted { .. } => "rim_tilted",
            NoProposal::TooWide { .. } => "too_wide",
            NoProposal::HitsTable { .. } => "hits_table",
            NoProposal::HeldNotGraspable { .. } => "held_not_graspable",
            NoProposal::TargetHasNoOpening { .. } => "target_has_no_opening",
            NoProposal::HeldWiderThanOpening { .. } => "held_wider_than_opening",
        }
    }

    /// [`NoProposal::kind`], with the cause's kind in brackets for the stacking reasons
    /// that wrap one (`held_not_graspable(hits_table)`).
    pub fn detailed_kind(&self) -> String {
        match self {
            NoProposal::HeldNotGraspable { cause } | NoProposal::TargetHasNoOpening { cause } => {
                format!("{}({})", self.kind(), cause.kind())
            }
            other => other.kind().to_string(),
        }
    }
}

/// A proposal or the reason there is none.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Outcome<T> {
    /// A pose.
    Proposed(T),
    /// No pose, and why.
    NotProposed {
        /// Why.
        reason: NoProposal,
    },
}

impl<T> Outcome<T> {
    /// The proposal, if any.
    pub fn proposed(&self) -> Option<&T> {
        match self {
            Outcome::Proposed(t) => Some(t),
            Outcome::NotProposed { .. } => None,
        }
    }

    /// The reason, if there is no proposal.
    pub fn reason(&self) -> Option<&NoProposal> {
        match self {
            Outcome::Proposed(_) => None,
            Outcome::NotProposed { reason } => Some(reason),
        }
    }
}

impl<T> From<Result<T, NoProposal>> for Outcome<T> {
    fn from(r: Result<T, NoProposal>) -> Self {
        match r {
            Ok(t) => Outcome::Proposed(t),
            Err(reason) => Outcome::NotProposed { reason },
        }
    }
}

/// The proposals of one object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectProposals {
    /// Its instance id.
    pub instance_id: u8,
    /// Pick: the wrap-grasp region.
    pub pick: Outcome<Grasp>,
    /// Pour into it: its contain region's rim.
    pub pour: Outcome<Pour>,
    /// Its grasp as the held object of a stack: the support region, or its wall (the pick
    /// grasp, `region` says which) where the support band shows too little to grasp.
    pub support_grasp: Outcome<Grasp>,
}

/// Stacking `held_id` into `target_id`: the held object is grasped by its
/// [`ObjectProposals::support_grasp`] and released at `place`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StackProposal {
    /// The object picked up.
    pub held_id: u8,
    /// The container it is put into.
    pub target_id: u8,
    /// The release pose.
    pub place: Outcome<Placement>,
}

/// Every proposal of a frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FrameProposals {
    /// One per instance, ascending id.
    pub objects: Vec<ObjectProposals>,
    /// One per ordered pair of distinct instances (the object kind is unknown to the
    /// pipeline, so every pair is proposed; a pair that cannot work carries its reason).
    pub stacks: Vec<StackProposal>,
}

/// A pose to draw, with what it is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// A pick grasp.
    Pick,
    /// A pour pose.
    Pour,
    /// A held object's grasp for stacking.
    StackGrasp,
    /// A stacking release pose.
    StackPlace,
}

impl FrameProposals {
    /// The proposals of instance `id`.
    pub fn object(&self, id: u8) -> Option<&ObjectProposals> {
        self.objects.iter().find(|o| o.instance_id == id)
    }

    /// The stack of `held` into `target`.
    pub fn stack(&self, held: u8, target: u8) -> Option<&StackProposal> {
        self.stacks
            .iter()
            .find(|s| s.held_id == held && s.target_id == target)
    }

    /// Every proposed camera-frame pose with its task and instance id (the held one's
    /// for stacking; a held object's grasp once, however many stacks it is in), e.g. to
    /// draw them.
    pub fn poses(&self) -> Vec<(Task, u8, &Pose)> {
        let mut out = Vec::new();
        for o in &self.objects {
            if let Some(g) = o.pick.proposed() {
                out.push((Task::Pick, o.instance_id, &g.pose.camera));
            }
            if let Some(p) = o.pour.proposed() {
                out.push((Task::Pour, o.instance_id, &p.pose.camera));
            }
        }
        for o in &self.objects {
            let stacked = self
                .stacks
                .iter()
                .any(|s| s.held_id == o.instance_id && s.place.proposed().is_some());
            if let (true, Some(g)) = (stacked, o.support_grasp.proposed()) {
                out.push((Task::StackGrasp, o.instance_id, &g.pose.camera));
            }
        }
        for s in &self.stacks {
            if let Some(p) = s.place.proposed() {
                out.push((Task::StackPlace, s.held_id, &p.pose.camera));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_outcome_json_names_status_and_reason() {
        let o: Outcome<Grasp> = Outcome::NotProposed {
            reason: NoProposal::HeldNotGraspable {
                cause: Box::new(NoProposal::NoRegion {
                    region: Affordance::Support,
                }),
            },
        };
        let json = serde_json::to_value(&o).unwrap();
        assert_eq!(json["status"], "not_proposed");
        assert_eq!(json["reason"]["kind"], "held_not_graspable");
        assert_eq!(json["reason"]["cause"]["region"], "support");
        let msg = o.reason().unwrap().to_string();
        assert_eq!(msg, "the held object cannot be grasped: no support region");
        assert_eq!(o.reason().unwrap().kind(), json["reason"]["kind"]);
        assert_eq!(
            o.reason().unwrap().detailed_kind(),
            "held_not_graspable(no_region)"
        );
        let pose = GripperPose {
            camera: Pose::identity("camera_opencv"),
            robot: None,
        };
        let v = serde_json::to_value(&pose).unwrap();
        assert_eq!(v["camera"]["matrix"][3][3], 1.0);
        assert!(v["robot"].is_null());
    }

    #[test]
    fn test_point_summary() {
        assert!(PointSummary::of(&[]).is_none());
        let s = PointSummary::of(&[[0.0, 1.0, 2.0], [2.0, -1.0, 4.0]]).unwrap();
        assert_eq!(s.count, 2);
        assert_eq!(s.mean_m, [1.0, 0.0, 3.0]);
        assert_eq!(s.min_m, [0.0, -1.0, 2.0]);
        assert_eq!(s.max_m, [2.0, 1.0, 4.0]);
    }
}
