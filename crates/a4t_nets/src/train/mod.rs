//! Training of the normals and boundary networks and of the hierarchical AffordanceNet on an
//! `a4t synth` dataset (`a4t train normals|boundaries|affordance --data DIR --config FILE
//! --out DIR`).
//!
//! - [`config`]: the TOML [`TrainConfig`] (`configs/train/*.toml`), validated, errors name
//!   the key.
//! - [`data`]: scenes → tensors at the model's input size, cached in memory, seeded
//!   batches; [`augment`]: horizontal flip (normals' x negated) and colour jitter.
//! - [`optim`]: SGD with momentum (the A4T paper: lr 0.001, 20 epochs) or AdamW; constant
//!   or cosine schedules with warm-up.
//! - [`trainer`]: the epoch loop over a [`Task`], validation every epoch, `last` and `best`
//!   checkpoints with the configuration embedded, `--resume`; [`log`]: `metrics.csv`,
//!   `metrics.json`, `loss_curve.png`.
//! - [`tasks`]: the normals, boundary and affordance tasks.
//!
//! Resuming restores the weights, the epoch counter and the history, not the optimiser
//! state: tch cannot save it, so momentum (or Adam's moments) restarts from zero.
//!
//! Where to start reading: [`train`], then [`trainer::Trainer::run`].

pub mod augment;
pub mod config;
pub mod data;
pub mod error;
pub mod log;
pub mod optim;
pub mod tasks;
pub mod trainer;

use std::path::{Path, PathBuf};

use a4t_io::dataset::{Dataset, SceneId, Split};
use indicatif::{ProgressBar, ProgressStyle};
use tch::Device;

pub use config::{TaskKind, TrainConfig};
pub use data::{CachedParts, SampleCache};
pub use error::{TrainError, TrainResult};
pub use trainer::{Task, TrainSummary, Trainer, Validation};

/// What `a4t train` passes besides the configuration.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The `a4t synth` dataset.
    pub data_dir: PathBuf,
    /// Further datasets whose train and val splits are appended to `data_dir`'s (each
    /// capped by `data.max_*_scenes` on its own).
    pub more_data: Vec<PathBuf>,
    /// The run directory (checkpoints, logs, resolved configuration).
    pub out_dir: PathBuf,
    /// Continue from this checkpoint (weights, epoch counter, history).
    pub resume: Option<PathBuf>,
    /// Start from this checkpoint's weights where names and shapes agree (a warm start;
    /// epochs count from zero). Excludes `resume`.
    pub init: Option<PathBuf>,
    /// Override `train.epochs`.
    pub epochs: Option<usize>,
    /// Override `data.max_train_scenes` and `data.max_val_scenes`.
    pub max_scenes: Option<usize>,
    /// Show progress bars.
    pub progress: bool,
    /// The device (the default device, CUDA when available, if `None`).
    pub device: Option<Device>,
}

impl TrainOptions {
    /// Options with everything else at its default (no resume, no overrides, no bars).
    pub fn new(data_dir: impl Into<PathBuf>, out_dir: impl Into<PathBuf>) -> Self {
        Self {
            data_dir: data_dir.into(),
            more_data: Vec::new(),
            out_dir: out_dir.into(),
            resume: None,
            init: None,
            epochs: None,
            max_scenes: None,
            progress: false,
            device: None,
        }
    }

    /// `config` with the command-line overrides applied and validated.
    pub fn apply(&self, mut config: TrainConfig) -> TrainResult<TrainConfig> {
        if self.resume.is_some() && self.init.is_some() {
            return Err(TrainError::config_value(
                "command line",
                "init",
                "--init starts a new run and --resume continues one: give one",
            ));
        }
        if let Some(e) = self.epochs {
            config.train.epochs = e;
        }
        if let Some(n) = self.max_scenes {
            config.data.max_train_scenes = Some(n);
            config.data.max_val_scenes = Some(n);
        }
        config.validate("command line")?;
        Ok(config)
    }
}

/// The first few names of a list in brackets, for a log line (empty for none).
fn summarize_names(names: &[String]) -> String {
    const SHOWN: usize = 4;
    if names.is_empty() {
        return String::new();
    }
    let mut out = names
        .iter()
        .take(SHOWN)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        out.push_str(", …");
    }
    format!(" ({out})")
}

/// Scene ids of `split`, capped at `max`.
fn split_ids(dataset: &Dataset, split: Split, max: Option<usize>) -> Vec<SceneId> {
    let mut ids = dataset.ids(split);
    if let Some(n) = max {
        ids.truncate(n);
    }
    ids
}

/// Loads the training and validation caches of `config` from `data_dir` and then each of
/// `more`, appended in that order.
pub fn load_caches_from(
    config: &TrainConfig,
    data_dir: &Path,
    more: &[PathBuf],
    with_normals: bool,
    progress: bool,
) -> TrainResult<(SampleCache, SampleCache)> {
    let (mut train, mut val) = load_caches(config, data_dir, with_normals, progress)?;
    for dir in more {
        let (t, v) = load_caches(config, dir, with_normals, progress)?;
        train.append(t, dir)?;
        val.append(v, dir)?;
    }
    Ok((train, val))
}

/// Loads the training and validation caches of `config` from `data_dir`.
pub fn load_caches(
    config: &TrainConfig,
    data_dir: &Path,
    with_normals: bool,
    progress: bool,
) -> TrainResult<(SampleCache, SampleCache)> {
    let dataset = Dataset::open(data_dir)?;
    let size = config.model.input_image_size();
    let mut caches = Vec::with_capacity(2);
    for (split, max, name) in [
        (Split::Train, config.data.max_train_scenes, "train"),
        (Split::Val, config.data.max_val_scenes, "val"),
    ] {
        let ids = split_ids(&dataset, split, max);
        if ids.is_empty() {
            return Err(TrainError::Data {
                path: data_dir.to_path_buf(),
                reason: format!("the {name} split has no scenes"),
            });
        }
        let pb = if progress {
            let pb = ProgressBar::new(ids.len() as u64);
            pb.set_style(
                ProgressStyle::with_template("loading {prefix} {bar:30} {pos}/{len} scenes")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            pb.set_prefix(name);
            pb
        } else {
            ProgressBar::hidden()
        };
        let parts = CachedParts {
            normals: with_normals,
            depth: config.model.depth_input,
        };
        caches.push(SampleCache::load(&dataset, &ids, size, parts, &|| {
            pb.inc(1)
        })?);
        pb.finish_and_clear();
    }
    let val = caches.pop().expect("two caches");
    let train = caches.pop().expect("two caches");
    Ok((train, val))
}

fn run_task<T: Task>(
    task: T,
    config: TrainConfig,
    options: &TrainOptions,
) -> TrainResult<TrainSummary> {
    let (train, val) = load_caches_from(
        &config,
        &options.data_dir,
        &options.more_data,
        task.needs_normals(),
        options.progress,
    )?;
    tracing::info!(
        "{}: {} training and {} validation scenes at {}, {} epochs of batch {}",
        config.task,
        train.len(),
        val.len(),
        train.size(),
        config.train.epochs,
        config.train.batch_size
    );
    let mut trainer =
        Trainer::new(task, config, train, val, &options.out_dir)?.with_progress(options.progress);
    if let Some(path) = &options.init {
        let info = trainer.warm_start(path)?;
        tracing::info!(
            "warm start from {}: {} variables loaded ({} widened, function kept), {} new{}, {} of the file unused",
            path.display(),
            info.loaded,
            info.widened.len(),
            info.missing.len(),
            summarize_names(&info.missing),
            info.unused.len()
        );
    }
    if let Some(path) = &options.resume {
        trainer.resume(path)?;
        tracing::info!(
            "resumed from {} after epoch {} (optimiser state restarts: tch cannot restore it)",
            path.display(),
            trainer.history().len()
        );
    }
    trainer.run()
}

/// Trains `config` (command-line overrides in `options` applied) and returns the summary.
pub fn train(config: TrainConfig, options: &TrainOptions) -> TrainResult<TrainSummary> {
    let config = options.apply(config)?;
    std::fs::create_dir_all(&options.out_dir)
        .map_err(|e| a4t_io::IoError::io(&options.out_dir, e))?;
    if let Some(t) = config.train.threads {
        tch::set_num_threads(t);
    }
    let device = options.device.unwrap_or_else(crate::default_device);
    match config.task {
        TaskKind::Normals => run_task(tasks::NormalsTask::new(&config, device)?, config, options),
        TaskKind::Boundaries => run_task(
            tasks::BoundariesTask::new(&config, device)?,
            config,
            options,
        ),
        TaskKind::Glass => run_task(tasks::GlassTask::new(&config, device)?, config, options),
        TaskKind::Affordance => run_task(
            tasks::AffordanceTask::new(&config, device)?,
            config,
            options,
        ),
    }
}

/// The configuration embedded in a training checkpoint (for `--resume` without `--config`).
pub fn checkpoint_config(path: &Path) -> TrainResult<TrainConfig> {
    let ckpt = crate::checkpoint::Checkpoint::read(path)?;
    let config: TrainConfig = ckpt.config().map_err(|e| TrainError::Checkpoint {
        path: path.to_path_buf(),
        reason: format!("not an a4t training checkpoint: {e}"),
    })?;
    config.validate(&path.display().to_string())?;
    Ok(config)
}
