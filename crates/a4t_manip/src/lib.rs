//! Manipulation for a4t: SE(3) gripper poses for picking, pouring and stacking transparent
//! containers from any depth map with its instance, affordance and normal maps, and their
//! success judged against a synthetic scene's exact geometry.
//!
//! This is the third contribution of A4T (Jiang, Cao, Do, Luo, "A4T: Hierarchical
//! Affordance Detection for Transparent Objects Depth Reconstruction and Manipulation",
//! IEEE RA-L 2022, Sec. III-D; DESIGN.md "Affordance-based manipulation"): the completed
//! depth is what makes the poses right, so the proposals take *any* depth (ground truth,
//! raw sensor, ClearGrasp-style, a4t) and each stage can be measured alone. No network
//! code: the affordance and normal maps come from the caller (oracle or predicted).
//!
//! - Pick ([`grasp`]): T = mean of the wrap-grasp points, z along the inward surface normal
//!   at the region's centre pixel, y in the vertical plane (jaws close horizontally).
//! - Pour ([`pour`]): T = mean of the rim points (the contain region's boundary), z
//!   perpendicular to their RANSAC plane, pointing down into the container.
//! - Stack ([`stack`]): the held object's support region grasped as for pick (its wall,
//!   as the pick grasp, where the support band shows too little), released so
//!   that its axis meets the target's rim centre (the target's pour point), for every
//!   ordered pair of instances.
//!
//! Where "no proposal" is the answer (no contain region, too few points, a degenerate
//! plane, an object wider than the gripper's stroke, an approach into the table) the
//! [`Outcome`] carries a [`NoProposal`] reason; no pose is ever NaN.
//!
//! Frames: every input and pose is in the OpenCV camera frame (x right, y down, z
//! forward, metres); normals point towards the camera; "vertical" is the table's normal
//! when the table plane is given, else the camera's up ([`vertical`]). Given
//! `robot_from_camera`, every pose is also given in the robot frame.
//!
//! Where to start reading: [`propose()`] and [`SceneInputs`]; [`eval::score_frame`] for the
//! Table III protocol and [`eval::criteria`] for the criteria and their tolerances.
//! The crate has no cargo features (the physics check is not implemented).

pub mod config;
mod context;
pub mod error;
pub mod eval;
pub mod grasp;
pub mod pour;
pub mod proposal;
mod propose;
pub mod scene;
pub mod stack;
pub mod transform;
pub mod vertical;

pub use config::{GripperConfig, PourPoint, ProposalConfig, RimPlaneFit};
pub use error::ManipError;
pub use proposal::{
    FrameProposals, Grasp, GripperPose, NoProposal, ObjectProposals, Outcome, Placement, Pour,
    RimShape, StackProposal, Task,
};
pub use propose::propose;
pub use scene::SceneInputs;
pub use vertical::{UpSource, Vertical};
