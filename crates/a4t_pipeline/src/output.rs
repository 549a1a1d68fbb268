//! Writes a frame's result to a folder, every file atomically (write, then rename):
//!
//! ```text
//! depth_completed.png   16-bit, at the input's depth scale (units per metre), 0 = none
//! depth_completed.exr   float32 metres
//! instances.png         0 background, k = object k
//! affordance.png        0 background, 1 contain, 2 wrap-grasp, 3 support
//! result.json           objects (box, score, classes, affordances, steps, fallbacks), timings
//! cloud_raw.ply         the raw depth's points, coloured by the RGB
//! cloud_completed.ply   the completed depth's points, coloured
//! proposals.ply         each pick, pour and stack pose as coloured axis points (x red,
//!                       y green, z blue, 5 cm; no points when there is no proposal)
//! panel.png             the frame panel (`crate::panel`), the poses drawn over the RGB
//! steps/object<k>.png   the multi-step reconstruction of object k, step by step
//! ```

use crate::perception::GroundTruth;
use crate::result::FrameResult;
use a4t_core::pose::{add, scale};
use a4t_core::{PointCloud, RgbdFrame};
use a4t_depth::multistep::panel::write_panel;
use a4t_io::{IoError, atomic, exr, ply, png};
use a4t_manip::FrameProposals;
use std::path::{Path, PathBuf};

/// The files of [`write_frame_outputs`], relative to its folder, in writing order (the
/// step panels come after them).
pub const FRAME_FILES: [&str; 9] = [
    "depth_completed.png",
    "depth_completed.exr",
    "instances.png",
    "affordance.png",
    "result.json",
    "cloud_raw.ply",
    "cloud_completed.ply",
    "proposals.ply",
    "panel.png",
];

/// Points per drawn axis of a pose in `proposals.ply` (every 2.5 mm of 5 cm).
const AXIS_POINTS: usize = 21;
/// Length of a drawn axis, metres.
const AXIS_LENGTH_M: f64 = 0.05;
/// Axis colours x, y, z.
const AXIS_COLOURS: [[u8; 3]; 3] = [[230, 30, 30], [30, 200, 30], [40, 80, 255]];

/// Every proposed pose as points along its three axes, coloured x red, y green, z blue
/// (camera frame, metres): the gripper frames next to `cloud_completed.ply`.
pub fn proposals_cloud(proposals: &FrameProposals) -> PointCloud {
    let mut cloud = PointCloud {
        colors: Some(Vec::new()),
        ..PointCloud::default()
    };
    for (_, _, pose) in proposals.poses() {
        for (axis, colour) in AXIS_COLOURS.iter().enumerate() {
            let dir = pose.axis(axis);
            for i in 0..AXIS_POINTS {
                let s = AXIS_LENGTH_M * i as f64 / (AXIS_POINTS - 1) as f64;
                let p = add(pose.translation_m, scale(dir, s));
                cloud.points.push(p.map(|v| v as f32));
                if let Some(c) = cloud.colors.as_mut() {
                    c.push(*colour);
                }
            }
        }
    }
    cloud
}

/// Writes every output of one frame into `dir` (created); `depth_scale` is the input's
/// 16-bit units per metre. Returns the paths written.
pub fn write_frame_outputs(
    dir: &Path,
    frame: &RgbdFrame,
    result: &FrameResult,
    truth: Option<&GroundTruth>,
    depth_scale: f64,
) -> Result<Vec<PathBuf>, IoError> {
    std::fs::create_dir_all(dir).map_err(|e| IoError::io(dir, e))?;
    let path = |name: &str| dir.join(name);
    let k = &frame.intrinsics;
    png::write_depth_u16(&path(FRAME_FILES[0]), &result.depth, depth_scale)?;
    exr::write_depth(&path(FRAME_FILES[1]), &result.depth)?;
    png::write_labels(&path(FRAME_FILES[2]), &result.perception.objects.instances)?;
    png::write_labels(&path(FRAME_FILES[3]), &result.perception.objects.affordance)?;
    atomic::write_json(&path(FRAME_FILES[4]), &result.report())?;
    let raw = PointCloud::from_depth(&frame.depth, k, Some(&frame.rgb), None);
    ply::write_ply(&path(FRAME_FILES[5]), &raw)?;
    let completed = PointCloud::from_depth(&result.depth, k, Some(&frame.rgb), None);
    ply::write_ply(&path(FRAME_FILES[6]), &completed)?;
    ply::write_ply(&path(FRAME_FILES[7]), &proposals_cloud(&result.proposals))?;
    let panel = crate::panel::render_result_panel(frame, result, truth);
    png::write_rgb(&path(FRAME_FILES[8]), &panel)?;
    let mut written: Vec<PathBuf> = FRAME_FILES.iter().map(|f| path(f)).collect();
    for o in &result.objects {
        if let Some(trace) = &o.trace {
            let gt = truth
                .and_then(|t| t.depth.as_ref())
                .map(|g| trace.window.crop(g));
            let p = dir
                .join("steps")
                .join(format!("object{}.png", trace.instance_id));
            write_panel(&p, trace, gt.as_ref())?;
            written.push(p);
        }
    }
    Ok(written)
}
