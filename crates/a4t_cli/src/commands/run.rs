//! `a4t run`: the whole pipeline (perception, evidence, reconstruction) on one RGB-D frame
//! or a folder of them, writing every output (`a4t_pipeline::output`).
//!
//! - One frame: `--rgb`, `--depth` (16-bit PNG at `--depth-scale` units per metre, or EXR
//!   in metres), `--intrinsics` (ClearGrasp YAML, Open3D JSON or a4t JSON; scaled when
//!   only the resolution differs from the images').
//! - A folder (`--dir`): an `a4t synth` dataset (its `manifest.json`; `--split`,
//!   `--limit`), or ClearGrasp's real layout, run under ClearGrasp's protocol at 640x360
//!   (`a4t_pipeline::frames::cleargrasp_frame`). One sub-folder of `--out` per frame.

use super::args::SplitArg;
use super::perception::NetworkArgs;
use a4t_core::RgbdFrame;
use a4t_depth::Method;
use a4t_io::cleargrasp::ClearGraspDataset;
use a4t_io::dataset::{Dataset, Split};
use a4t_pipeline::frames::{self, DepthFile};
use a4t_pipeline::output::write_frame_outputs;
use a4t_pipeline::{GroundTruth, OraclePerception, Perceive, Pipeline, PipelineConfig};
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Where perception comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PerceptionArg {
    /// The three networks (`--weights`, the shipped ones by default).
    Networks,
    /// The ground truth of an `a4t synth` dataset (to see one stage alone).
    Oracle,
}

/// The reconstruction method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The raw sensor depth.
    Raw,
    /// DeepCompletion-style one-step solve.
    DeepCompletion,
    /// ClearGrasp-style one-step solve.
    Cleargrasp,
    /// a4t's affordance-guided multi-step reconstruction.
    A4t,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Raw => Method::RawDepth,
            MethodArg::DeepCompletion => Method::DeepCompletion,
            MethodArg::Cleargrasp => Method::ClearGrasp,
            MethodArg::A4t => Method::A4t,
        }
    }
}

/// Arguments of `a4t run`.
#[derive(clap::Args)]
pub struct Args {
    /// Colour frame (8-bit RGB PNG or JPEG).
    #[arg(long, requires_all = ["depth", "intrinsics"], conflicts_with = "dir")]
    rgb: Option<PathBuf>,
    /// Depth frame: 16-bit PNG (see --depth-scale) or EXR in metres.
    #[arg(long, requires = "rgb")]
    depth: Option<PathBuf>,
    /// 16-bit depth PNG units per metre (ClearGrasp 4000, RealSense 1000); also the scale
    /// of the written depth_completed.png.
    #[arg(long, default_value_t = 4000.0)]
    depth_scale: f64,
    /// Camera intrinsics (ClearGrasp camera_intrinsics.yaml, Open3D JSON, a4t JSON).
    #[arg(long, requires = "rgb")]
    intrinsics: Option<PathBuf>,
    /// A folder of frames: an `a4t synth` dataset or ClearGrasp's real layout.
    #[arg(long)]
    dir: Option<PathBuf>,
    /// With an `a4t synth` dataset: which split (all scenes when not given).
    #[arg(long, value_enum)]
    split: Option<SplitArg>,
    /// With --dir: at most this many frames.
    #[arg(long)]
    limit: Option<usize>,
    /// Output folder (one sub-folder per frame with --dir).
    #[arg(long)]
    out: PathBuf,
    /// Reconstruction method.
    #[arg(long, value_enum, default_value = "a4t")]
    method: MethodArg,
    /// Source of normals, boundaries and objects.
    #[arg(long, value_enum, default_value = "networks")]
    perception: PerceptionArg,
    /// The networks.
    #[command(flatten)]
    networks: NetworkArgs,
}

/// Runs `a4t run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.rgb.is_none() && args.dir.is_none() {
        bail!("nothing to run on: give --rgb/--depth/--intrinsics for one frame, or --dir DIR");
    }
    // Inputs first, so that a bad file is reported before the networks load.
    let single = match (&args.rgb, &args.depth, &args.intrinsics) {
        (Some(rgb), Some(depth), Some(k)) => {
            if args.perception == PerceptionArg::Oracle {
                bail!(
                    "--perception oracle needs ground truth: use --dir with an `a4t synth` dataset"
                );
            }
            let file = DepthFile::for_path(depth, args.depth_scale);
            Some(frames::load_frame(rgb, depth, file, k)?)
        }
        _ => None,
    };
    let folder = match &args.dir {
        Some(dir) if single.is_none() => Some(FolderFrames::open(dir, args.split, args.limit)?),
        _ => None,
    };
    let perception: Box<dyn Perceive> = match args.perception {
        PerceptionArg::Networks => args.networks.load()?,
        PerceptionArg::Oracle => Box::new(OraclePerception),
    };
    let config = PipelineConfig {
        method: args.method.into(),
        ..PipelineConfig::default()
    };
    let pipeline = Pipeline::new(perception, config);
    if let Some(frame) = single {
        run_frame(&pipeline, &frame, None, &args.out, args.depth_scale)?;
        println!("wrote {} (panel.png shows what it did)", args.out.display());
        return Ok(());
    }
    let frames = folder.context("--dir is required")?;
    let dir = args.dir.as_ref().context("--dir is required")?;
    let pb = ProgressBar::new(frames.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut seconds = 0.0;
    for i in 0..frames.len() {
        let (name, frame, truth) = frames.load(i)?;
        let out = args.out.join(&name);
        seconds += run_frame(&pipeline, &frame, Some(&truth), &out, args.depth_scale)
            .with_context(|| format!("frame {name}"))?;
        pb.inc(1);
    }
    pb.finish_and_clear();
    println!(
        "{} frame(s) from {} → {} ({:.3} s per frame end to end; open <frame>/panel.png)",
        frames.len(),
        dir.display(),
        args.out.display(),
        seconds / frames.len().max(1) as f64
    );
    Ok(())
}

/// Runs the pipeline on one frame and writes its outputs; returns its end-to-end seconds.
fn run_frame(
    pipeline: &Pipeline<Box<dyn Perceive>>,
    frame: &RgbdFrame,
    truth: Option<&GroundTruth>,
    out: &Path,
    depth_scale: f64,
) -> anyhow::Result<f64> {
    let result = pipeline.run_with_truth(frame, truth)?;
    write_frame_outputs(out, frame, &result, truth, depth_scale)?;
    for o in &result.objects {
        if let Some(why) = &o.fallback {
            tracing::info!(object = o.detection.instance_id, reason = %why, "one-step fallback");
        }
    }
    tracing::debug!(
        objects = result.objects.len(),
        seconds = result.timings.total_s,
        "frame done"
    );
    Ok(result.timings.total_s)
}

/// The frames of a folder (module doc).
enum FolderFrames {
    Synth(Dataset, Vec<a4t_io::dataset::SceneId>),
    ClearGrasp(ClearGraspDataset, Vec<String>),
}

impl FolderFrames {
    fn open(dir: &Path, split: Option<SplitArg>, limit: Option<usize>) -> anyhow::Result<Self> {
        let mut frames = if dir.join("manifest.json").is_file() {
            let ds = Dataset::open(dir).with_context(|| format!("opening {}", dir.display()))?;
            let ids = match split {
                Some(s) => ds.ids(Split::from(s)),
                None => ds.all_ids(),
            };
            FolderFrames::Synth(ds, ids)
        } else {
            let ds = ClearGraspDataset::open(dir).with_context(|| {
                format!(
                    "{}: neither an `a4t synth` dataset (no manifest.json) nor a ClearGrasp folder",
                    dir.display()
                )
            })?;
            let ids = ds.ids().to_vec();
            FolderFrames::ClearGrasp(ds, ids)
        };
        let n = limit.unwrap_or(usize::MAX);
        match &mut frames {
            FolderFrames::Synth(_, ids) => ids.truncate(n),
            FolderFrames::ClearGrasp(_, ids) => ids.truncate(n),
        }
        if frames.len() == 0 {
            bail!("{}: no frames to run on", dir.display());
        }
        Ok(frames)
    }

    fn len(&self) -> usize {
        match self {
            FolderFrames::Synth(_, ids) => ids.len(),
            FolderFrames::ClearGrasp(_, ids) => ids.len(),
        }
    }

    /// Frame `i`: its output folder name, the frame, its ground truth.
    fn load(&self, i: usize) -> anyhow::Result<(String, RgbdFrame, GroundTruth)> {
        match self {
            FolderFrames::Synth(ds, ids) => {
                let s = ds
                    .load(ids[i])
                    .with_context(|| format!("loading scene {}", ids[i]))?;
                let (frame, truth) = frames::scene_frame(&s)?;
                Ok((ids[i].dir_name(), frame, truth))
            }
            FolderFrames::ClearGrasp(ds, ids) => {
                let s = ds
                    .load(&ids[i])
                    .with_context(|| format!("loading ClearGrasp frame {}", ids[i]))?;
                let (frame, truth) = frames::cleargrasp_frame(&s, frames::CLEARGRASP_FRAME_SIZE)?
                    .with_context(|| {
                    format!("frame {} has no raw depth or no intrinsics", ids[i])
                })?;
                Ok((ids[i].clone(), frame, truth))
            }
        }
    }
}
