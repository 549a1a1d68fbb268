//! What every proposal of a frame shares: the inputs, the configuration, the vertical, and
//! small helpers (poses in both frames, quantiles, means).

use crate::config::ProposalConfig;
use crate::proposal::{ApproachPoint, GripperPose, NoProposal};
use crate::scene::SceneInputs;
use crate::transform::compose;
use crate::vertical::Vertical;
use a4t_core::Pose;
use a4t_core::pose::{scale, sub};

/// The frame id of every camera-frame pose.
pub const CAMERA_FRAME: &str = "camera_opencv";

/// One frame's shared state.
pub struct Context<'a> {
    /// The inputs.
    pub inputs: &'a SceneInputs<'a>,
    /// The knobs.
    pub config: &'a ProposalConfig,
    /// Up and the table.
    pub vertical: Vertical,
}

impl Context<'_> {
    /// The pose in the camera frame and, when known, in the robot frame.
    pub fn both_frames(&self, camera: Pose) -> Result<GripperPose, NoProposal> {
        let robot = match self.inputs.robot_from_camera {
            Some(r) => Some(compose(r, &camera).map_err(|e| NoProposal::Degenerate {
                what: "robot-frame pose",
                detail: e.to_string(),
            })?),
            None => None,
        };
        Ok(GripperPose { camera, robot })
    }

    /// Fails when the pose or its approach point (`approach_distance_m` back along −z) is
    /// lower than `min_height_above_table_m` above the table; passes without a table.
    pub fn check_table(&self, pose: &Pose) -> Result<(), NoProposal> {
        let back = scale(pose.axis(2), self.config.gripper.approach_distance_m);
        let points = [
            (ApproachPoint::Pose, pose.translation_m),
            (ApproachPoint::PreGrasp, sub(pose.translation_m, back)),
        ];
        for (point, p) in points {
            if let Some(h) = self.vertical.height_above_table(p)
                && h < self.config.min_height_above_table_m
            {
                return Err(NoProposal::HitsTable { point, height_m: h });
            }
        }
        Ok(())
    }
}

/// Mean of a non-empty point set.
pub fn mean(points: &[[f64; 3]]) -> [f64; 3] {
    let mut s = [0.0; 3];
    for p in points {
        for k in 0..3 {
            s[k] += p[k];
        }
    }
    s.map(|v| v / points.len().max(1) as f64)
}

/// The `q`-quantile (nearest rank) of `values`, sorted in place; `None` when empty.
pub fn quantile(values: &mut [f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let i = (q.clamp(0.0, 1.0) * (values.len() - 1) as f64).round() as usize;
    values.get(i).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_quantile_and_mean() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quantile(&mut v, 0.0), Some(1.0));
        assert_eq!(quantile(&mut v, 0.5), Some(3.0));
        assert_eq!(quantile(&mut v, 1.0), Some(5.0));
        assert_eq!(quantile(&mut [], 0.5), None);
        assert_eq!(mean(&[[0.0, 2.0, 4.0], [2.0, 0.0, 0.0]]), [1.0, 1.0, 2.0]);
    }
}
