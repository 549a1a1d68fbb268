//! Named poses as a JSON list: `[{"name": "...", "pose": PoseRecord}, ...]`, where the
//! record carries the 4x4 matrix, translation, quaternion (x, y, z, w) and axis-angle
//! (DESIGN.md, "Conventions"). The matrix is authoritative; on reading, the redundant
//! fields must agree with it so that a hand-edited file cannot say two things at once.

use crate::{
    IoError,
    atomic::{read_json, write_json},
};
use a4t_core::{Pose, pose::PoseRecord};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A pose with a name (e.g. "pick/cup-0", "pour/bowl-1").
#[derive(Debug, Clone, PartialEq)]
pub struct NamedPose {
    /// What the pose is for.
    pub name: String,
    /// The pose itself.
    pub pose: Pose,
}

/// The JSON form of one entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NamedPoseRecord {
    name: String,
    pose: PoseRecord,
}

/// How far the redundant fields may stray from the matrix (JSON keeps f64 exactly, so
/// only hand edits exceed this).
const AGREE_TOL: f64 = 1e-6;

/// Writes `poses` as a JSON list, atomically.
pub fn write_poses(path: &Path, poses: &[NamedPose]) -> Result<(), IoError> {
    let recs: Vec<NamedPoseRecord> = poses
        .iter()
        .map(|p| NamedPoseRecord {
            name: p.name.clone(),
            pose: p.pose.to_record(),
        })
        .collect();
    write_json(path, &recs)
}

/// Reads a JSON list of named poses, validating each (orthonormal rotation, finite,
/// units "m", redundant fields consistent with the matrix).
pub fn read_poses(path: &Path) -> Result<Vec<NamedPose>, IoError> {
    let recs: Vec<NamedPoseRecord> = read_json(path)?;
    recs.into_iter()
        .enumerate()
        .map(|(i, r)| {
            let what = |reason: String| {
                IoError::content(path, format!("pose {i} ({:?}): {reason}", r.name))
            };
            if r.pose.units != "m" {
                return Err(what(format!("units {:?}, expected \"m\"", r.pose.units)));
            }
            let m = &r.pose.matrix;
            if m[3] != [0.0, 0.0, 0.0, 1.0] {
                return Err(what(format!(
                    "last matrix row is {:?}, expected [0, 0, 0, 1]",
                    m[3]
                )));
            }
            let pose = Pose::from_record(&r.pose).map_err(|e| what(e.to_string()))?;
            let expect = pose.to_record();
            let off = |a: &[f64], b: &[f64]| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max)
            };
            // q and −q are the same rotation.
            let q = &r.pose.quaternion_xyzw;
            let q_off =
                off(q, &expect.quaternion_xyzw).min(off(&q.map(|v| -v), &expect.quaternion_xyzw));
            for (field, d) in [
                ("translation", off(&r.pose.translation, &expect.translation)),
                ("quaternion_xyzw", q_off),
                ("axis_angle", off(&r.pose.axis_angle, &expect.axis_angle)),
            ] {
                if d.is_nan() || d > AGREE_TOL {
                    return Err(what(format!("{field} disagrees with the matrix by {d:e}")));
                }
            }
            Ok(NamedPose { name: r.name, pose })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poses() -> Vec<NamedPose> {
        vec![
            NamedPose {
                name: "pick/cup-0".into(),
                pose: Pose::from_axes(
                    [0.0, 0.3, 1.0],
                    [0.0, 1.0, 0.0],
                    [0.1, -0.05, 0.62],
                    "camera_opencv",
                )
                .unwrap(),
            },
            NamedPose {
                name: "pour/bowl-1".into(),
                pose: Pose::identity("table"),
            },
        ]
    }

    #[test]
    fn test_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("poses.json");
        write_poses(&p, &poses()).unwrap();
        assert_eq!(read_poses(&p).unwrap(), poses());
    }

    #[test]
    fn test_inconsistent_or_invalid_entries_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("poses.json");
        write_poses(&p, &poses()).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v[1]["pose"]["translation"][0] = serde_json::json!(0.5);
        std::fs::write(&p, v.to_string()).unwrap();
        let e = read_poses(&p).unwrap_err().to_string();
        assert!(
            e.contains("poses.json") && e.contains("pose 1") && e.contains("translation"),
            "{e}"
        );
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v[0]["pose"]["matrix"][0][0] = serde_json::json!(2.0);
        std::fs::write(&p, v.to_string()).unwrap();
        let e = read_poses(&p).unwrap_err().to_string();
        assert!(e.contains("pick/cup-0") && e.contains("orthonormal"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v[0]["pose"]["units"] = serde_json::json!("mm");
        std::fs::write(&p, v.to_string()).unwrap();
        let e = read_poses(&p).unwrap_err().to_string();
        assert!(e.contains("units"), "{e}");
    }
}
