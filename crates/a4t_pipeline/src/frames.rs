//! Frames with their ground truth from the datasets a4t reads.

use crate::PipelineError;
use crate::perception::GroundTruth;
use a4t_core::{DepthMap, ImageSize, Intrinsics, RgbdFrame};
use a4t_io::cleargrasp::ClearGraspSample;
use a4t_io::dataset::SceneSample;
use a4t_io::{IoError, exr, intrinsics, png};
use std::path::Path;

/// An `a4t synth` scene as a frame (its simulated raw depth) and its ground truth.
pub fn scene_frame(sample: &SceneSample) -> Result<(RgbdFrame, GroundTruth), PipelineError> {
    let frame = RgbdFrame::try_new(
        sample.rgb.clone(),
        sample.raw_depth.clone(),
        sample.intrinsics,
    )?;
    Ok((frame, GroundTruth::from_scene(sample)))
}

/// ClearGrasp drops input depth nearer than this (Sajjan et al., ICRA 2020; DESIGN.md
/// "Details worth knowing")…
pub const CLEARGRASP_MIN_DEPTH_M: f32 = 0.1;
/// … and clips depth farther than this to it.
pub const CLEARGRASP_MAX_DEPTH_M: f32 = 1.5;

/// The size ClearGrasp's real frames are evaluated and run at here (the D435's 1280x720
/// halved; ClearGrasp itself uses 256x144, at which depth2depth's output is coarser).
pub const CLEARGRASP_FRAME_SIZE: ImageSize = ImageSize {
    width: 640,
    height: 360,
};

/// A ClearGrasp real frame under ClearGrasp's protocol: every image resized to `size`
/// with nearest-neighbour, input depth < [`CLEARGRASP_MIN_DEPTH_M`] dropped and >
/// [`CLEARGRASP_MAX_DEPTH_M`] clipped, the intrinsics scaled to match. The ground truth is
/// the opaque twin's depth, the normals and the transparent mask. `None` when the sample
/// has no raw depth or no intrinsics (the synthetic layout).
pub fn cleargrasp_frame(
    sample: &ClearGraspSample,
    size: ImageSize,
) -> Result<Option<(RgbdFrame, GroundTruth)>, PipelineError> {
    let (Some(raw), Some(k)) = (&sample.raw_depth, sample.intrinsics) else {
        return Ok(None);
    };
    let raw = raw.resize_nearest(size).map(|d| {
        [if d[0] < CLEARGRASP_MIN_DEPTH_M {
            0.0
        } else {
            d[0].min(CLEARGRASP_MAX_DEPTH_M)
        }]
    });
    let frame = RgbdFrame::try_new(sample.rgb.resize_nearest(size), raw, k.scaled_to(size))?;
    let truth = GroundTruth {
        depth: Some(sample.gt_depth.resize_nearest(size)),
        normals: Some(sample.normals.resize_nearest(size)),
        transparent: Some(sample.mask.resize_nearest(size)),
        ..GroundTruth::default()
    };
    Ok(Some((frame, truth)))
}

/// A depth whose median valid reading lies outside this range (metres) is taken to have
/// the wrong scale: RGB-D cameras for manipulation see 0.1–10 m.
pub const PLAUSIBLE_MEDIAN_DEPTH_M: (f64, f64) = (0.1, 10.0);

/// How a depth file is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthFile {
    /// 16-bit PNG, value / `units_per_m` metres (ClearGrasp: 4000; RealSense: 1000).
    Png {
        /// Units per metre.
        units_per_m: f64,
    },
    /// OpenEXR in metres.
    Exr,
}

impl DepthFile {
    /// By extension: `.exr` is metres, anything else a 16-bit PNG at `units_per_m`.
    pub fn for_path(path: &Path, units_per_m: f64) -> Self {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if ext == "exr" {
            DepthFile::Exr
        } else {
            DepthFile::Png { units_per_m }
        }
    }
}

/// Loads a user's frame: an 8-bit RGB image, a depth map and intrinsics in any format
/// `a4t_io::intrinsics` reads. Errors name the file and the problem: RGB and depth of
/// different sizes; intrinsics of another aspect ratio (of the same one, they are scaled
/// to the images, e.g. 1280x720 intrinsics for a 640x360 stream); a depth scale that puts
/// the median reading outside [`PLAUSIBLE_MEDIAN_DEPTH_M`]. A depth with no valid reading
/// at all is accepted (the result then says why nothing was reconstructed).
pub fn load_frame(
    rgb_path: &Path,
    depth_path: &Path,
    depth_file: DepthFile,
    intrinsics_path: &Path,
) -> Result<RgbdFrame, IoError> {
    let rgb = png::read_rgb8_strict(rgb_path)?;
    let depth = match depth_file {
        DepthFile::Png { units_per_m } => png::read_depth_u16(depth_path, units_per_m)?,
        DepthFile::Exr => exr::read_depth(depth_path)?,
    };
    if depth.size() != rgb.size() {
        return Err(IoError::content(
            depth_path,
            format!(
                "depth is {}, but the RGB image {} is {}",
                depth.size(),
                rgb_path.display(),
                rgb.size()
            ),
        ));
    }
    check_depth_scale(&depth, depth_path, depth_file)?;
    let k = intrinsics::load_intrinsics(intrinsics_path)?;
    let k = fit_intrinsics(&k, rgb.size()).map_err(|r| IoError::content(intrinsics_path, r))?;
    RgbdFrame::try_new(rgb, depth, k).map_err(|e| IoError::content(rgb_path, e))
}

/// `k` for images of `size`: as it is, or scaled when only the resolution differs.
pub fn fit_intrinsics(k: &Intrinsics, size: ImageSize) -> Result<Intrinsics, String> {
    if k.size() == size {
        return Ok(*k);
    }
    let (a, b) = (
        k.width as f64 / k.height as f64,
        size.width as f64 / size.height as f64,
    );
    if (a / b - 1.0).abs() > 0.01 {
        return Err(format!(
            "intrinsics are for {}x{}, the images are {size}: another aspect ratio, so they \
             cannot be scaled (give the intrinsics of this stream)",
            k.width, k.height
        ));
    }
    tracing::info!(from = %k.size(), to = %size, "intrinsics scaled to the image size");
    Ok(k.scaled_to(size))
}

fn check_depth_scale(depth: &DepthMap, path: &Path, file: DepthFile) -> Result<(), IoError> {
    let mut v: Vec<f32> = depth
        .as_slice()
        .iter()
        .copied()
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if v.is_empty() {
        tracing::warn!(file = %path.display(), "the depth map has no valid reading");
        return Ok(());
    }
    let mid = v.len() / 2;
    let median = *v.select_nth_unstable_by(mid, f32::total_cmp).1 as f64;
    let (lo, hi) = PLAUSIBLE_MEDIAN_DEPTH_M;
    if (lo..=hi).contains(&median) {
        return Ok(());
    }
    let hint = match file {
        DepthFile::Png { units_per_m } => format!(
            "with --depth-scale {units_per_m} (units per metre; ClearGrasp writes 4000, \
             RealSense 1000), so the scale is likely about {:.0}",
            units_per_m * median / 0.8
        ),
        DepthFile::Exr => "an EXR depth must be in metres".into(),
    };
    Err(IoError::content(
        path,
        format!(
            "implausible depth: the median valid reading is {median:.4} m, expected \
             {lo}–{hi} m; {hint}"
        ),
    ))
}
