//! `a4t complete …`: depth completion by the depth2depth global optimisation.
//!
//! - `a4t complete depth2depth <depth2depth's own argv>`: drop-in for ClearGrasp's
//!   `depth2depth` program (same flags, files and output PNG; exits with 255 on success as
//!   depth2depth does, which ClearGrasp's `depth_completion_api.py` checks).
//! - `a4t complete native …`: a4t's own files (depth PNG/EXR, normals EXR/NPY, intrinsics
//!   JSON) → completed depth PNG/EXR.

use a4t_core::{DepthMap, Image, Intrinsics, NormalMap};
use a4t_depth::solver::dropin::{self, Depth2DepthArgs};
use a4t_depth::solver::{
    CompletionInput, CompletionParams, PoorlyAnchoredPolicy, SolveStrategy, complete_depth,
};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};

/// Arguments of `a4t complete`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    mode: Mode,
}

/// Input formats.
#[derive(clap::Subcommand)]
enum Mode {
    /// depth2depth's own command line: `in.png out.png -xres W -yres H -fx … -fy … -cx … -cy …
    /// -inertia_weight 1000 -smoothness_weight 0.001 -tangent_weight 1 -input_normals n.npy
    /// -input_tangent_weight w.png` (normals .npy/.exr in ClearGrasp's convention).
    Depth2depth(Depth2depthMode),
    /// a4t's own files.
    Native(NativeMode),
}

/// `a4t complete depth2depth`.
#[derive(clap::Args)]
struct Depth2depthMode {
    /// Exit with 0 on success instead of depth2depth's 255.
    #[arg(long)]
    exit_zero: bool,
    /// Solve the whole image in one factorisation (as depth2depth) instead of the faster
    /// decomposed solve (same result to < 1e-6 m).
    #[arg(long)]
    full_image: bool,
    /// depth2depth's arguments, unchanged.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, required = true)]
    argv: Vec<String>,
}

/// Normal conventions of an input file.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Convention {
    /// OpenCV frame (x right, y down, z forward), pointing towards the camera.
    A4t,
    /// ClearGrasp's files: x right, y up, z towards the camera.
    Cleargrasp,
}

/// Solve strategies.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Strategy {
    /// Holes + ring factored, observed rest by CG, to convergence (default).
    Decomposed,
    /// One factorisation of the whole image (depth2depth's way).
    Full,
}

/// What to do with regions no observation anchors.
#[derive(Clone, Copy, clap::ValueEnum)]
enum OnPoorlyAnchored {
    /// Keep depth2depth's solution there and warn.
    Report,
    /// Set them to 0 (no depth).
    SetZero,
    /// Fail.
    Fail,
}

/// `a4t complete native`.
#[derive(clap::Args)]
struct NativeMode {
    /// Observed depth: 16-bit PNG (see --depth-scale) or float EXR in metres; 0 = missing.
    #[arg(long)]
    depth: PathBuf,
    /// Units per metre of 16-bit depth PNGs (input and output).
    #[arg(long, default_value_t = 4000.0)]
    depth_scale: f64,
    /// Normals: EXR (R, G, B) or .npy (H, W, 3).
    #[arg(long)]
    normals: PathBuf,
    /// Convention of the normals file.
    #[arg(long, value_enum, default_value = "a4t")]
    normals_convention: Convention,
    /// Intrinsics: ClearGrasp's camera_intrinsics.yaml, Open3D JSON or a4t JSON ({width,
    /// height, fx, fy, cx, cy}, OpenCV meaning: cy from the top); scaled to the depth when
    /// only the resolution differs.
    #[arg(long)]
    intrinsics: PathBuf,
    /// Boundary weight B: 16-bit PNG ×1000 (ClearGrasp's occlusion weight) or .npy floats.
    #[arg(long)]
    boundary_weight: Option<PathBuf>,
    /// Solve only where this 8-bit PNG is nonzero; observed pixels outside stay pinned.
    #[arg(long)]
    mask: Option<PathBuf>,
    /// Output: .png (16-bit, --depth-scale, rounded) or .exr (float metres).
    #[arg(long)]
    out: PathBuf,
    /// Also write the solve's diagnostics (CompletionInfo) as JSON.
    #[arg(long)]
    info: Option<PathBuf>,
    /// w_D.
    #[arg(long, default_value_t = 1000.0)]
    data_weight: f64,
    /// w_S.
    #[arg(long, default_value_t = 0.001)]
    smoothness_weight: f64,
    /// Tangent weight.
    #[arg(long, default_value_t = 1.0)]
    tangent_weight: f64,
    /// Solve strategy.
    #[arg(long, value_enum, default_value = "decomposed")]
    strategy: Strategy,
    /// Regions not anchored by any observation.
    #[arg(long, value_enum, default_value = "report")]
    on_poorly_anchored: OnPoorlyAnchored,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.mode {
        Mode::Depth2depth(m) => run_depth2depth(m),
        Mode::Native(m) => run_native(m),
    }
}

fn run_depth2depth(m: Depth2depthMode) -> anyhow::Result<()> {
    let args = Depth2DepthArgs::parse(&m.argv)?;
    let strategy = if m.full_image {
        SolveStrategy::FullImage
    } else {
        SolveStrategy::DECOMPOSED
    };
    let info = dropin::run_depth2depth(&args, strategy)?;
    if args.verbose {
        println!("{}", dropin::verbose_report(&info));
    }
    if m.exit_zero {
        return Ok(());
    }
    use std::io::Write;
    let _ = std::io::stdout().flush();
    std::process::exit(dropin::SUCCESS_EXIT_STATUS.into());
}

fn ext(p: &Path) -> String {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

fn run_native(m: NativeMode) -> anyhow::Result<()> {
    let depth: DepthMap = match ext(&m.depth).as_str() {
        "png" => a4t_io::png::read_depth_u16(&m.depth, m.depth_scale)?,
        "exr" => a4t_io::exr::read_depth(&m.depth)?,
        e => bail!(
            "{}: depth must be .png or .exr, not .{e}",
            m.depth.display()
        ),
    };
    let raw_normals: NormalMap = match ext(&m.normals).as_str() {
        "exr" | "npy" => dropin::read_cleargrasp_normals(&m.normals)?,
        e => bail!(
            "{}: normals must be .exr or .npy, not .{e}",
            m.normals.display()
        ),
    };
    let normals = match m.normals_convention {
        Convention::A4t => raw_normals,
        Convention::Cleargrasp => dropin::normals_from_cleargrasp(raw_normals),
    };
    // Any format a4t_io reads (ClearGrasp's camera_intrinsics.yaml, Open3D, a4t JSON),
    // scaled to the depth when only the resolution differs.
    let k: Intrinsics = a4t_io::intrinsics::load_intrinsics(&m.intrinsics)?;
    let k = a4t_pipeline::frames::fit_intrinsics(&k, depth.size())
        .map_err(|r| a4t_io::IoError::content(&m.intrinsics, r))?;
    let weight: Option<Image<f32, 1>> = match &m.boundary_weight {
        None => None,
        Some(p) => Some(match ext(p).as_str() {
            "png" => a4t_io::png::read_u16(p)?.map(|v| [v[0] as f32 / 1000.0]),
            "npy" => {
                let a = a4t_io::npy::read_f32(p)?;
                let (h, w) = match a.shape.as_slice() {
                    &[h, w] | &[h, w, 1] => (h, w),
                    s => bail!(
                        "{}: boundary weight shape {s:?}, expected (H, W)",
                        p.display()
                    ),
                };
                Image::try_new(a4t_core::ImageSize::new(w, h), a.data)
                    .with_context(|| p.display().to_string())?
            }
            e => bail!(
                "{}: boundary weight must be .png or .npy, not .{e}",
                p.display()
            ),
        }),
    };
    let mask = match &m.mask {
        Some(p) => Some(a4t_io::png::read_labels(p)?),
        None => None,
    };
    let params = CompletionParams {
        data_weight: m.data_weight,
        smoothness_weight: m.smoothness_weight,
        tangent_weight: m.tangent_weight,
        strategy: match m.strategy {
            Strategy::Decomposed => SolveStrategy::DECOMPOSED,
            Strategy::Full => SolveStrategy::FullImage,
        },
        poorly_anchored: match m.on_poorly_anchored {
            OnPoorlyAnchored::Report => PoorlyAnchoredPolicy::Report,
            OnPoorlyAnchored::SetZero => PoorlyAnchoredPolicy::SetZero,
            OnPoorlyAnchored::Fail => PoorlyAnchoredPolicy::Fail,
        },
        ..CompletionParams::CLEARGRASP
    };
    let input = CompletionInput {
        intrinsics: &k,
        observed_depth: &depth,
        normals: &normals,
        boundary_weight: weight.as_ref(),
        solve_mask: mask.as_ref(),
    };
    let (out, info) = complete_depth(&input, &params)?;
    match ext(&m.out).as_str() {
        "png" => a4t_io::png::write_depth_u16(&m.out, &out, m.depth_scale)?,
        "exr" => a4t_io::exr::write_depth(&m.out, &out)?,
        e => bail!("{}: output must be .png or .exr, not .{e}", m.out.display()),
    }
    if let Some(p) = &m.info {
        a4t_io::atomic::write_json(p, &info)?;
    }
    tracing::info!(
        unknowns = info.unknowns,
        factored = info.factored_unknowns,
        seconds = info.timings.total_s,
        poorly_anchored_pixels = info.anchoring.poorly_anchored_pixels,
        "completed {}",
        m.out.display()
    );
    Ok(())
}
