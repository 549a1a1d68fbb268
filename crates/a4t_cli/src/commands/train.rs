//! `a4t train normals|boundaries|affordance --data DIR [DIR...] --config FILE --out DIR`: trains a
//! network on an `a4t synth` dataset (library: `a4t_nets::train`). The run directory gets
//! `last.safetensors`, `best.safetensors` (the whole configuration embedded),
//! `metrics.csv`, `metrics.json`, `loss_curve.png` and `config.json`.
//!
//! `--resume CKPT` restores the weights, the epoch counter and the history and trains up
//! to `train.epochs` (raise it with `--epochs`); without `--config` the checkpoint's own
//! configuration is used. The optimiser state is not restored (tch cannot save it).
//! `--init CKPT` instead starts a new run from a checkpoint's weights, wherever the names
//! and shapes agree (new layers keep their initialisation): it grows a trained network.
//!
//! The networks come through the cargo feature `nets` (on by default; it links libtorch).
//! A build without it still parses the command and says so.

use std::path::PathBuf;

/// The network to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskArg {
    /// Camera-frame surface normals (DeepLabv3+).
    Normals,
    /// Occlusion boundaries and contact edges (DeepLabv3+).
    Boundaries,
    /// The transparent-object mask (DeepLabv3+).
    Glass,
    /// The hierarchical AffordanceNet.
    Affordance,
}

/// Arguments of `a4t train`.
#[derive(clap::Args)]
pub struct Args {
    /// What to train.
    #[arg(value_enum)]
    pub task: TaskArg,
    /// `a4t synth` dataset folders (their train and val splits are used, one after the
    /// other: e.g. the default scenes and scenes randomised for real frames together).
    #[arg(long, num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// The training configuration (TOML, see configs/train/). Optional with --resume.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The run directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue from this checkpoint (e.g. OUT/last.safetensors).
    #[arg(long, conflicts_with = "init")]
    pub resume: Option<PathBuf>,
    /// Start a new run from this checkpoint's weights where names and shapes agree (a warm
    /// start; new layers keep their initialisation, epochs count from zero).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Override `train.epochs` (the total, counting resumed epochs).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Use at most this many scenes of the train and of the val split.
    #[arg(long)]
    pub max_scenes: Option<usize>,
}

/// Runs `a4t train`.
#[cfg(feature = "nets")]
pub fn run(args: Args) -> anyhow::Result<()> {
    use a4t_nets::train::{self, TaskKind, TrainConfig, TrainOptions};
    use anyhow::{Context, bail};

    let config = match (&args.config, &args.resume) {
        (Some(path), _) => TrainConfig::load(path)?,
        (None, Some(ckpt)) => train::checkpoint_config(ckpt)?,
        (None, None) => bail!("--config FILE is required (or --resume CKPT to continue a run)"),
    };
    let wanted = match args.task {
        TaskArg::Normals => TaskKind::Normals,
        TaskArg::Boundaries => TaskKind::Boundaries,
        TaskArg::Glass => TaskKind::Glass,
        TaskArg::Affordance => TaskKind::Affordance,
    };
    if config.task != wanted {
        let source = args
            .config
            .as_ref()
            .or(args.resume.as_ref())
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        bail!(
            "{source}: the configuration trains `{}`, but the command asks for `{wanted}`",
            config.task
        );
    }
    let options = TrainOptions {
        resume: args.resume.clone(),
        init: args.init.clone(),
        epochs: args.epochs,
        max_scenes: args.max_scenes,
        more_data: args.data[1..].to_vec(),
        progress: true,
        ..TrainOptions::new(&args.data[0], &args.out)
    };
    let summary = train::train(config, &options)
        .with_context(|| format!("training {wanted} into {}", args.out.display()))?;
    if let Some(best) = summary
        .history
        .iter()
        .find(|r| r.epoch == summary.best_epoch)
    {
        let metrics: Vec<String> = best
            .metrics
            .iter()
            .map(|(k, v)| format!("{k} {}", train::trainer::fmt_opt(*v)))
            .collect();
        tracing::info!(
            "best epoch {} ({} {}): {}",
            best.epoch,
            best.score_name,
            train::trainer::fmt_opt(best.score),
            metrics.join(", ")
        );
    }
    tracing::info!(
        "checkpoints: {} and {}; logs in {}",
        summary.best_checkpoint.display(),
        summary.last_checkpoint.display(),
        args.out.display()
    );
    Ok(())
}

/// Runs `a4t train` in a build without networks: explains why it cannot.
#[cfg(not(feature = "nets"))]
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = (
        args.task,
        args.data,
        args.config,
        args.out,
        args.resume,
        args.init,
        args.epochs,
        args.max_scenes,
    );
    anyhow::bail!("{}", super::NO_NETS)
}
