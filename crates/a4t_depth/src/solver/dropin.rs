//! Drop-in replacement for ClearGrasp's `depth2depth` program (Zhang & Funkhouser 2018,
//! `gaps/apps/depth2depth/depth2depth.cpp`): the same command line, files and output.
//!
//! ClearGrasp (`api/depth_completion_api.py`) runs
//! `depth2depth in.png out.png -xres W -yres H -fx FX -fy FY -cx CX -cy CY
//! -inertia_weight 1000 -smoothness_weight 0.001 -tangent_weight 1 -input_normals n.h5
//! -input_tangent_weight w.png` and treats exit status 255 as success (depth2depth ends
//! with `exit(-1)` when no error plot is requested, which is always the case there).
//!
//! Normals are read from ClearGrasp's own HDF5 file (dataset `/result`, `(3, H, W)`, read in
//! pure Rust by [`a4t_io::hdf5`]), `.npy` (float32/64, `(H, W, 3)` or `(3, H, W)`) or `.exr`
//! (R, G, B), all in ClearGrasp's convention (x right, y up, z towards the camera).
//! Differences, all reported as errors rather than guessed: flags that ClearGrasp never passes and that change the energy (`-normal_weight > 0`,
//! `-input_duv`, …) are refused. The depth bounds (`-minimum_depth`, `-maximum_depth`) are
//! accepted and ignored, as depth2depth's linear solve ignores them (DESIGN.md).

use super::{CompletionInfo, CompletionInput, CompletionParams, SolveStrategy, complete_depth_f64};
use crate::DepthError;
use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, NormalMap};
use std::path::{Path, PathBuf};

/// depth2depth's command line (its defaults where a flag is absent).
#[derive(Debug, Clone, PartialEq)]
pub struct Depth2DepthArgs {
    /// Input depth PNG (uint16, `png_depth_scale` per metre, 0 = missing).
    pub input_depth: PathBuf,
    /// Output depth PNG.
    pub output_depth: PathBuf,
    /// `-xres` (0 = the input's width).
    pub xres: usize,
    /// `-yres` (0 = the input's height).
    pub yres: usize,
    /// `-fx`.
    pub fx: f64,
    /// `-fy`.
    pub fy: f64,
    /// `-cx` (0 = xres/2, as depth2depth).
    pub cx: f64,
    /// `-cy`, depth2depth's meaning: rows counted from the BOTTOM (0 = yres/2).
    pub cy: f64,
    /// `-inertia_weight` (depth2depth's default 0 is refused: nothing would anchor depth).
    pub inertia_weight: f64,
    /// `-smoothness_weight` (default 0.001).
    pub smoothness_weight: f64,
    /// `-tangent_weight` (default 1).
    pub tangent_weight: f64,
    /// `-input_normals`: `.h5` (dataset `/result`), `.npy` or `.exr`, ClearGrasp convention.
    pub input_normals: Option<PathBuf>,
    /// `-input_tangent_weight`: uint16 PNG, weight × 1000.
    pub input_tangent_weight: Option<PathBuf>,
    /// `-png_depth_scale` (default 4000 per metre).
    pub png_depth_scale: f64,
    /// `-v`: print a summary.
    pub verbose: bool,
}

impl Default for Depth2DepthArgs {
    fn default() -> Self {
        Self {
            input_depth: PathBuf::new(),
            output_depth: PathBuf::new(),
            xres: 0,
            yres: 0,
            fx: 0.0,
            fy: 0.0,
            cx: 0.0,
            cy: 0.0,
            inertia_weight: 0.0,
            smoothness_weight: 1e-3,
            tangent_weight: 1.0,
            input_normals: None,
            input_tangent_weight: None,
            png_depth_scale: 4000.0,
            verbose: false,
        }
    }
}

fn arg_err(reason: impl Into<String>) -> DepthError {
    DepthError::Arguments {
        reason: reason.into(),
    }
}

impl Depth2DepthArgs {
    /// Parses depth2depth's argv (without the program name), flags with one dash.
    pub fn parse<S: AsRef<str>>(argv: &[S]) -> Result<Self, DepthError> {
        let mut a = Self::default();
        let mut positional: Vec<PathBuf> = Vec::new();
        let mut it = argv.iter().map(|s| s.as_ref());
        while let Some(flag) = it.next() {
            if !flag.starts_with('-') || flag.len() == 1 {
                positional.push(PathBuf::from(flag));
                continue;
            }
            let mut value = |name: &str| {
                it.next()
                    .ok_or_else(|| arg_err(format!("{name} needs a value")))
            };
            let mut num = |name: &str| -> Result<f64, DepthError> {
                let v = value(name)?;
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| arg_err(format!("{name} {v}: not a finite number")))
            };
            match flag {
                "-v" => a.verbose = true,
                "-debug" | "-csparse" | "-ceres" | "-splm" => {}
                "-xres" => a.xres = count(num("-xres")?, "-xres")?,
                "-yres" => a.yres = count(num("-yres")?, "-yres")?,
                "-fx" => a.fx = num("-fx")?,
                "-fy" => a.fy = num("-fy")?,
                "-cx" => a.cx = num("-cx")?,
                "-cy" => a.cy = num("-cy")?,
                "-inertia_weight" => a.inertia_weight = num(flag)?,
                "-smoothness_weight" => a.smoothness_weight = num(flag)?,
                "-tangent_weight" => a.tangent_weight = num(flag)?,
                "-png_depth_scale" => a.png_depth_scale = num(flag)?,
                "-minimum_depth" | "-maximum_depth" => {
                    num(flag)?;
                }
                "-normal_weight" | "-range_weight" | "-duv_weight" => {
                    let v = num(flag)?;
                    if v != 0.0 && flag != "-duv_weight" {
                        return Err(arg_err(format!(
                            "{flag} {v}: only ClearGrasp's terms (inertia, smoothness, tangent) are implemented"
                        )));
                    }
                }
                "-input_normals" => a.input_normals = Some(PathBuf::from(value(flag)?)),
                "-input_tangent_weight" => {
                    a.input_tangent_weight = Some(PathBuf::from(value(flag)?))
                }
                other => {
                    return Err(arg_err(format!(
                        "{other}: not supported by the drop-in mode (see the README)"
                    )));
                }
            }
        }
        match positional.len() {
            2 => {
                a.output_depth = positional.pop().unwrap_or_default();
                a.input_depth = positional.pop().unwrap_or_default();
            }
            n => {
                return Err(arg_err(format!(
                    "usage: depth2depth inputdepth outputdepth [options] (got {n} file argument(s))"
                )));
            }
        }
        Ok(a)
    }

    /// The energy's weights (ClearGrasp's flags map one to one) with `strategy`.
    pub fn params(&self, strategy: SolveStrategy) -> CompletionParams {
        CompletionParams {
            data_weight: self.inertia_weight,
            smoothness_weight: self.smoothness_weight,
            tangent_weight: self.tangent_weight,
            strategy,
            ..CompletionParams::CLEARGRASP
        }
    }
}

fn count(v: f64, name: &str) -> Result<usize, DepthError> {
    if v >= 0.0 && v.fract() == 0.0 && v <= 1e6 {
        Ok(v as usize)
    } else {
        Err(arg_err(format!("{name} {v}: not a pixel count")))
    }
}

/// Intrinsics in the OpenCV meaning from depth2depth's flags: depth2depth counts rows
/// from the bottom, so its principal point `(cx, cy)` is `(cx, H − 1 − cy)` here
/// (DESIGN.md; checked against its outputs in `tests/solver_depth2depth.rs`).
pub fn intrinsics_from_depth2depth(
    size: ImageSize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
) -> Result<Intrinsics, DepthError> {
    Intrinsics::try_new(size, fx, fy, cx, size.height as f64 - 1.0 - cy).map_err(|e| {
        let reason = match e {
            a4t_core::CoreError::InvalidIntrinsics { reason } => reason,
            other => other.to_string(),
        };
        arg_err(format!(
            "the camera flags (-fx -fy -cx -cy, -xres -yres) do not describe a camera: {reason}"
        ))
    })
}

/// Normals in ClearGrasp's convention (x right, y up, z towards the camera) to a4t's
/// (OpenCV frame): `(x, −y, −z)`, values kept as they are (invalid markers such as
/// (−1,−1,−1) or (0,0,0) stay invalid: they do not face the camera in either frame).
/// Converted in place (the map is 2.7 MB at 640x360).
pub fn normals_from_cleargrasp(mut normals: NormalMap) -> NormalMap {
    for p in normals.as_mut_slice().chunks_exact_mut(3) {
        let n = a4t_core::normals::cleargrasp_to_opencv([p[0], p[1], p[2]]);
        p.copy_from_slice(&n);
    }
    normals
}

/// depth2depth's output quantisation: `floor(clip(scale · D, 0, 65535))`.
pub fn quantize(depth_m: &[f64], size: ImageSize, scale: f64) -> Image<u16, 1> {
    let data = depth_m
        .iter()
        .map(|d| (d * scale).clamp(0.0, 65535.0).floor() as u16)
        .collect();
    Image::try_new(size, data).unwrap_or_else(|_| Image::filled(size, 0))
}

/// The dataset ClearGrasp writes its normals to (`api/depth_completion_api.py`).
pub const CLEARGRASP_NORMALS_DATASET: &str = "/result";

/// Reads normals in ClearGrasp's convention from HDF5 (`/result`, as ClearGrasp writes them),
/// `.npy` (`(H, W, 3)` or `(3, H, W)`) or `.exr`, as stored (no conversion).
pub fn read_cleargrasp_normals(path: &Path) -> Result<NormalMap, DepthError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "npy" => normals_from_array(path, a4t_io::npy::read_f32(path)?),
        "h5" | "hdf5" => normals_from_array(
            path,
            a4t_io::hdf5::read_f32(path, CLEARGRASP_NORMALS_DATASET)?,
        ),
        "exr" => Ok(a4t_io::exr::read_rgb_f32(path)?),
        _ => Err(arg_err(format!(
            "{}: normals must be .h5, .npy or .exr",
            path.display()
        ))),
    }
}

/// A normal map from an `(H, W, 3)` or `(3, H, W)` array.
fn normals_from_array(path: &Path, arr: a4t_io::npy::NpyArray) -> Result<NormalMap, DepthError> {
    let bad = |shape: &[usize]| {
        a4t_io::IoError::content(
            path,
            format!("normals must have shape (H, W, 3) or (3, H, W), found {shape:?}"),
        )
    };
    match *arr.shape.as_slice() {
        [h, w, 3] => {
            Ok(NormalMap::try_new(ImageSize::new(w, h), arr.data).map_err(|_| bad(&[h, w, 3]))?)
        }
        [3, h, w] => {
            let plane = w * h;
            let data = (0..plane)
                .flat_map(|p| [arr.data[p], arr.data[plane + p], arr.data[2 * plane + p]])
                .collect();
            Ok(NormalMap::try_new(ImageSize::new(w, h), data).map_err(|_| bad(&[3, h, w]))?)
        }
        _ => Err(bad(&arr.shape).into()),
    }
}

/// Nearest resampling exactly as depth2depth's `ResampleImage`: source index
/// `(int)(i · src/dst + 0.5)`, clamped (its rows are bottom-up; the same formula on
/// bottom-up rows is applied here to top-down rows through the flip).
/// The largest output the drop-in solves (8192 x 8192): beyond it the sparse factorisation
/// alone would exhaust any workstation's memory.
pub const MAX_DROPIN_PIXELS: usize = 1 << 26;

fn resample_like_depth2depth(src: Image<u16, 1>, dst: ImageSize) -> Image<u16, 1> {
    let (sw, sh) = (src.width(), src.height());
    if (sw, sh) == (dst.width, dst.height) {
        return src;
    }
    let xs = sw as f64 / dst.width as f64;
    let ys = sh as f64 / dst.height as f64;
    Image::from_fn(dst, |y, x| {
        let ix = ((x as f64 * xs + 0.5) as usize).min(sw - 1);
        let j = dst.height - 1 - y; // bottom-up row
        let jy = ((j as f64 * ys + 0.5) as usize).min(sh - 1);
        [src.get(sh - 1 - jy, ix)]
    })
}

/// depth2depth's exit status after a successful run: it ends with `exit(-1)` when no error
/// plot is requested (no `-true_depth`), and ClearGrasp checks for 255.
pub const SUCCESS_EXIT_STATUS: u8 = 255;

/// What depth2depth prints with `-v` after the solve.
pub fn verbose_report(info: &CompletionInfo) -> String {
    format!(
        "Solved for depth image\n  Time = {:.3} seconds\n  # Variables = {}\n  Poorly anchored pixels = {}",
        info.timings.total_s, info.unknowns, info.anchoring.poorly_anchored_pixels
    )
}

/// Runs depth2depth's job: reads its inputs, completes, writes its output PNG atomically.
pub fn run_depth2depth(
    args: &Depth2DepthArgs,
    strategy: SolveStrategy,
) -> Result<CompletionInfo, DepthError> {
    if !(args.png_depth_scale.is_finite() && args.png_depth_scale > 0.0) {
        return Err(arg_err(format!(
            "-png_depth_scale {} must be > 0",
            args.png_depth_scale
        )));
    }
    if args.inertia_weight <= 0.0 {
        return Err(arg_err(
            "-inertia_weight must be > 0 (depth2depth's default 0 keeps no observation; ClearGrasp passes 1000)",
        ));
    }
    // The three inputs are independent files: read and decoded side by side (about a
    // tenth of a 640x360 run when read one after the other). Errors are reported in the
    // order of the arguments.
    let (raw, (normals_file, weight_file)) = rayon::join(
        || a4t_io::png::read_u16(&args.input_depth),
        || {
            rayon::join(
                || args.input_normals.as_deref().map(read_cleargrasp_normals),
                || {
                    args.input_tangent_weight
                        .as_deref()
                        .map(a4t_io::png::read_u16)
                },
            )
        },
    );
    let raw = raw?;
    let normals_file = normals_file.transpose()?;
    let weight_file = weight_file.transpose()?;
    let w = if args.xres == 0 {
        raw.width()
    } else {
        args.xres
    };
    let h = if args.yres == 0 {
        raw.height()
    } else {
        args.yres
    };
    if w == 0 || h == 0 {
        return Err(arg_err("empty image"));
    }
    if w.checked_mul(h).is_none_or(|n| n > MAX_DROPIN_PIXELS) {
        return Err(arg_err(format!(
            "-xres {w} -yres {h} is more than {MAX_DROPIN_PIXELS} pixels (8192x8192); the solve \
             would need hundreds of GB"
        )));
    }
    let size = ImageSize::new(w, h);
    let cx = if args.cx == 0.0 {
        0.5 * w as f64
    } else {
        args.cx
    };
    let cy = if args.cy == 0.0 {
        0.5 * h as f64
    } else {
        args.cy
    };
    let k = intrinsics_from_depth2depth(size, args.fx, args.fy, cx, cy)?;
    let normals = match (&args.input_normals, normals_file) {
        (Some(p), Some(n)) => {
            if n.size() != size {
                return Err(arg_err(format!(
                    "{}: normals are {}, the depth is {size} (depth2depth: mismatching resolution)",
                    p.display(),
                    n.size()
                )));
            }
            normals_from_cleargrasp(n)
        }
        _ => NormalMap::filled(size, 0.0),
    };
    let weight = match (&args.input_tangent_weight, weight_file) {
        (Some(p), Some(raw)) => {
            if raw.size() != size {
                return Err(arg_err(format!(
                    "{}: tangent weight is {}, the depth is {size}",
                    p.display(),
                    raw.size()
                )));
            }
            Some(raw.map(|v| [(v[0] as f64 / 1000.0) as f32]))
        }
        _ => None,
    };
    // Resampled only now that the other inputs are known to match: a wrong -xres/-yres
    // fails on the size check above instead of after allocating the resampled depth.
    let raw = resample_like_depth2depth(raw, size);
    let depth: DepthMap = raw.map(|v| [(v[0] as f64 / args.png_depth_scale) as f32]);
    let input = CompletionInput {
        intrinsics: &k,
        observed_depth: &depth,
        normals: &normals,
        boundary_weight: weight.as_ref(),
        solve_mask: None,
    };
    let (d, info) = complete_depth_f64(&input, &args.params(strategy))?;
    a4t_io::png::write_u16(
        &args.output_depth,
        &quantize(&d, size, args.png_depth_scale),
    )?;
    Ok(info)
}
