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
//! panel.png             the frame panel (`crate::panel`)
//! steps/object<k>.png   the multi-step reconstruction of object k, step by step
//! ```

use crate::perception::GroundTruth;
use crate::result::FrameResult;
use a4t_core::{PointCloud, RgbdFrame};
use a4t_depth::multistep::panel::write_panel;
use a4t_io::{IoError, atomic, exr, ply, png};
use std::path::{Path, PathBuf};

/// The files of [`write_frame_outputs`], relative to its folder, in writing order (the
/// step panels come after them).
pub const FRAME_FILES: [&str; 8] = [
    "depth_completed.png",
    "depth_completed.exr",
    "instances.png",
    "affordance.png",
    "result.json",
    "cloud_raw.ply",
    "cloud_completed.ply",
    "panel.png",
];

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
    let panel = crate::panel::render_frame_panel(frame, &result.perception, &result.depth, truth);
    png::write_rgb(&path(FRAME_FILES[7]), &panel)?;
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
