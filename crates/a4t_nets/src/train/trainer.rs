//! The epoch loop, generic over a [`Task`]: seeded shuffling and augmentation, the
//! learning-rate schedule, a progress bar with the running loss, validation after every
//! epoch, `last.safetensors` and `best.safetensors` (and every epoch's with
//! `train.keep_epochs`) with the whole [`TrainConfig`] embedded, and the logs of
//! [`crate::train::log`].
//!
//! Reproducibility: the initial weights come from `tch::manual_seed(seed)`; epoch `e`
//! shuffles and augments from ChaCha8 keyed by `seed` with stream `e` and reseeds libtorch
//! (dropout) with `seed + e`, so a run resumed after epoch `e − 1` sees the same batches as
//! an uninterrupted one. Only the optimiser state differs on resume: tch cannot save or
//! restore it (momentum and Adam moments restart from zero; see [`crate::train::optim`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use tch::Tensor;
use tch::nn::VarStore;

use crate::checkpoint::{Checkpoint, LoadInfo, LoadMode, save_checkpoint};
use crate::train::augment::{SampleAugment, shuffle};
use crate::train::config::{TaskKind, TrainConfig};
use crate::train::data::{Batch, SampleCache};
use crate::train::error::{TrainError, TrainResult};
use crate::train::log::{EpochRecord, files, write_logs};

/// Checkpoint metadata: epochs completed.
pub const META_EPOCH: &str = "a4t.train.epoch";
/// Checkpoint metadata: the [`EpochRecord`] history as JSON.
pub const META_HISTORY: &str = "a4t.train.history";
/// Checkpoint metadata: the task name.
pub const META_TASK: &str = "a4t.task";

/// The result of validating on a split.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// Mean loss (`None` where the task has no evaluation-mode loss).
    pub loss: Option<f64>,
    /// Name of the model-selection score (higher is better).
    pub score_name: &'static str,
    /// Its value (`None` when undefined, e.g. no class occurred; never selected as best).
    pub score: Option<f64>,
    /// Every metric, in a fixed order (`None` when undefined).
    pub metrics: Vec<(String, Option<f64>)>,
}

/// One trainable task: a network in a var store, its loss and its validation metrics.
pub trait Task {
    /// Which task.
    fn kind(&self) -> TaskKind;
    /// The network's variables.
    fn var_store(&self) -> &VarStore;
    /// Whether batches need the normal maps.
    fn needs_normals(&self) -> bool;
    /// The loss of a training batch (network in training mode), a scalar with a graph.
    fn train_loss(&self, batch: &Batch) -> TrainResult<Tensor>;
    /// Loss and metrics on `data` (network in evaluation mode, no graph).
    fn validate(&self, data: &SampleCache, batch_size: usize) -> TrainResult<Validation>;
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Every epoch, including those of the run that was resumed.
    pub history: Vec<EpochRecord>,
    /// 1-based epoch of the best validation score.
    pub best_epoch: usize,
    /// `last.safetensors`.
    pub last_checkpoint: PathBuf,
    /// `best.safetensors`.
    pub best_checkpoint: PathBuf,
}

/// A metric for the log line: three decimals, `—` when undefined.
pub fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), |v| format!("{v:.3}"))
}

/// The epoch loop over one task (see the module docs).
pub struct Trainer<T: Task> {
    task: T,
    config: TrainConfig,
    train: SampleCache,
    val: SampleCache,
    out_dir: PathBuf,
    history: Vec<EpochRecord>,
    show_progress: bool,
}

impl<T: Task> Trainer<T> {
    /// A trainer writing into `out_dir` (created), which receives the resolved
    /// configuration as `config.json` at once.
    pub fn new(
        task: T,
        config: TrainConfig,
        train: SampleCache,
        val: SampleCache,
        out_dir: &Path,
    ) -> TrainResult<Self> {
        config.validate("configuration")?;
        if task.kind() != config.task {
            return Err(TrainError::config_value(
                "configuration",
                "task",
                format!("is {}, but the task given is {}", config.task, task.kind()),
            ));
        }
        if train.len() < 2 {
            return Err(TrainError::Data {
                path: out_dir.to_path_buf(),
                reason: format!(
                    "the training split has {} scene(s); a batch needs at least 2",
                    train.len()
                ),
            });
        }
        if val.is_empty() {
            return Err(TrainError::Data {
                path: out_dir.to_path_buf(),
                reason: "the validation split has no scenes".into(),
            });
        }
        a4t_io::atomic::write_json(&out_dir.join(files::CONFIG), &config)?;
        Ok(Self {
            task,
            config,
            train,
            val,
            out_dir: out_dir.to_path_buf(),
            history: Vec::new(),
            show_progress: false,
        })
    }

    /// Shows a progress bar on the terminal (off by default).
    pub fn with_progress(mut self, show: bool) -> Self {
        self.show_progress = show;
        self
    }

    /// The task (its network holds the current weights).
    pub fn task(&self) -> &T {
        &self.task
    }

    /// The epochs completed so far.
    pub fn history(&self) -> &[EpochRecord] {
        &self.history
    }

    /// Restores weights, epoch counter and history from a checkpoint of this trainer's
    /// task whose model configuration equals this run's.
    pub fn resume(&mut self, path: &Path) -> TrainResult<()> {
        let ckpt = Checkpoint::read(path)?;
        let bad = |reason: String| TrainError::Checkpoint {
            path: path.to_path_buf(),
            reason,
        };
        let saved: TrainConfig = ckpt.config()?;
        self.check_same_task(&saved, path)?;
        if saved.model != self.config.model {
            return Err(bad(
                "its [model] differs from this run's configuration (resume needs the same network)"
                    .into(),
            ));
        }
        let history: Vec<EpochRecord> = match ckpt.metadata(META_HISTORY) {
            Some(json) => serde_json::from_str(json)
                .map_err(|e| bad(format!("metadata `{META_HISTORY}`: {e}")))?,
            None => {
                return Err(bad(format!(
                    "no training history (metadata `{META_HISTORY}`)"
                )));
            }
        };
        ckpt.load_into(self.task.var_store(), LoadMode::Strict)?;
        self.history = history;
        Ok(())
    }

    /// A warm start: the weights of another run of this task (its `best.safetensors`, a
    /// shipped file) wherever names and shapes agree; variables the file lacks keep their
    /// initial values. The epoch counter and the history start at zero, unlike
    /// [`Self::resume`]. This grows a trained network, e.g. `mask_features = "fpn_c2"` on
    /// a checkpoint trained without it, or widens a layer (`mask_channels`: the layers whose
    /// shape changed start fresh and are reported missing). The DeepLabv3+ tasks (normals,
    /// boundaries, glass) may start from each other: they share the backbone, ASPP and
    /// decoder names, and the output layer, of another width, keeps its initialisation. A
    /// network of the same task with a narrower backbone (a DeepLabv3+ or an AffordanceNet)
    /// is widened into this one with its function kept ([`LoadMode::Widen`], [`crate::model::Network::widens`]).
    pub fn warm_start(&mut self, path: &Path) -> TrainResult<LoadInfo> {
        let ckpt = Checkpoint::read(path)?;
        let bad = |reason: String| TrainError::Checkpoint {
            path: path.to_path_buf(),
            reason,
        };
        // Files without an embedded training configuration (converted weights) may serve.
        let mut mode = LoadMode::WarmStart;
        if let Ok(saved) = ckpt.config::<TrainConfig>() {
            let deeplab = |t: TaskKind| t != TaskKind::Affordance;
            if saved.task != self.config.task && deeplab(saved.task) && deeplab(self.config.task) {
                mode = LoadMode::Transfer;
            } else {
                self.check_same_task(&saved, path)?;
                // Another width of a layer (e.g. `mask_channels`) is a new layer: it keeps
                // its initialisation. A narrower backbone widens, keeping the file's
                // function. The same network's file (whatever its input size) must fit
                // exactly.
                let (saved_net, net) = (saved.network().ok(), self.config.network().ok());
                if saved_net != net {
                    mode = match (&saved_net, &net) {
                        (Some(s), Some(n)) if n.widens(s) => LoadMode::Widen,
                        _ => LoadMode::Transfer,
                    };
                }
            }
        }
        let info = ckpt.load_into(self.task.var_store(), mode)?;
        if info.loaded == 0 {
            return Err(bad("shares no tensor name with this run's network".into()));
        }
        Ok(info)
    }

    /// Refuses a checkpoint (at `path`, configuration `saved`) of another task than this run's.
    fn check_same_task(&self, saved: &TrainConfig, path: &Path) -> TrainResult<()> {
        if saved.task == self.config.task {
            return Ok(());
        }
        Err(TrainError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!(
                "is a checkpoint of task `{}`, this run trains `{}`",
                saved.task, self.config.task
            ),
        })
    }

    /// Batches of one epoch: the shuffled order cut into `batch_size` pieces, a last piece
    /// of one image dropped (batch norm needs two).
    fn epoch_batches(&self, rng: &mut ChaCha8Rng) -> Vec<Vec<usize>> {
        let mut order: Vec<usize> = (0..self.train.len()).collect();
        shuffle(&mut order, rng);
        order
            .chunks(self.config.train.batch_size)
            .filter(|c| c.len() >= 2)
            .map(<[usize]>::to_vec)
            .collect()
    }

    fn steps_per_epoch(&self) -> usize {
        let (n, b) = (self.train.len(), self.config.train.batch_size);
        n / b + usize::from(n % b >= 2)
    }

    fn save(&self, path: &Path) -> TrainResult<()> {
        // A diverged step can leave NaN weights behind a still-finite loss: never save them.
        let mut vars = self
            .task
            .var_store()
            .variables()
            .into_iter()
            .collect::<Vec<_>>();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        if let Some((name, _)) = vars.iter().find(|(_, t)| !crate::checkpoint::all_finite(t)) {
            return Err(TrainError::NonFiniteWeights {
                epoch: self.history.len(),
                name: name.clone(),
            });
        }
        let history = serde_json::to_string(&self.history).map_err(|e| TrainError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("history: {e}"),
        })?;
        save_checkpoint(
            self.task.var_store(),
            &self.config,
            &[
                (META_EPOCH, self.history.len().to_string()),
                (META_HISTORY, history),
                (META_TASK, self.config.task.name().to_string()),
            ],
            path,
        )?;
        Ok(())
    }

    /// Trains the remaining epochs up to `train.epochs`.
    pub fn run(&mut self) -> TrainResult<TrainSummary> {
        let vs = self.task.var_store();
        let device = vs.device();
        let mut opt = self.config.optim.build(vs)?;
        let peak = self.config.optim.lr();
        let spe = self.steps_per_epoch();
        let epochs = self.config.train.epochs;
        let total_steps = spe * epochs;
        let last = self.out_dir.join(files::LAST);
        let best = self.out_dir.join(files::BEST);
        let mut best_score = self
            .history
            .iter()
            .filter_map(|r| r.score)
            .fold(f64::NEG_INFINITY, f64::max);
        for epoch in self.history.len() + 1..=epochs {
            let t0 = Instant::now();
            tch::manual_seed(self.config.seed.wrapping_add(epoch as u64) as i64);
            let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
            rng.set_stream(epoch as u64);
            let batches = self.epoch_batches(&mut rng);
            let pb = self.progress_bar(epoch, batches.len());
            let mut step_losses = Vec::with_capacity(batches.len());
            let mut lr = peak;
            for (s, chunk) in batches.iter().enumerate() {
                let step = (epoch - 1) * spe + s;
                lr = self.config.schedule.lr_at(peak, step, spe, total_steps);
                opt.set_lr(lr);
                let a = &self.config.augment;
                let augment: Vec<SampleAugment> = chunk
                    .iter()
                    .map(|&i| {
                        let objects = &self.train.samples()[i].objects;
                        SampleAugment::draw(a, &mut rng).with_crop(
                            a,
                            self.train.size(),
                            objects,
                            &mut rng,
                        )
                    })
                    .collect();
                let batch = self.train.batch(chunk, &augment, device);
                let loss = self.task.train_loss(&batch)?;
                let value = loss.double_value(&[]);
                if !value.is_finite() {
                    return Err(TrainError::NonFiniteLoss {
                        epoch,
                        step: s,
                        value,
                    });
                }
                opt.zero_grad();
                loss.backward();
                if let Some(max) = self.config.train.grad_clip_norm {
                    opt.clip_grad_norm(max);
                }
                opt.step();
                step_losses.push(value);
                let mean = step_losses.iter().sum::<f64>() / step_losses.len() as f64;
                pb.set_message(format!("loss {value:.4} (epoch mean {mean:.4})"));
                pb.inc(1);
            }
            pb.finish_and_clear();
            let val = self
                .task
                .validate(&self.val, self.config.train.batch_size)?;
            let train_loss = step_losses.iter().sum::<f64>() / step_losses.len().max(1) as f64;
            let record = EpochRecord {
                epoch,
                steps: step_losses.len(),
                lr,
                train_loss,
                val_loss: val.loss,
                score_name: val.score_name.to_string(),
                score: val.score,
                metrics: val.metrics.clone(),
                seconds: t0.elapsed().as_secs_f64(),
                step_losses,
            };
            let summary: Vec<String> = record
                .metrics
                .iter()
                .map(|(k, v)| format!("{k} {}", fmt_opt(*v)))
                .collect();
            tracing::info!(
                "epoch {epoch}/{epochs}: train loss {train_loss:.4}, val loss {}, {} ({:.0} s, {:.0} ms/step)",
                fmt_opt(val.loss),
                summary.join(", "),
                record.seconds,
                1e3 * record.seconds / record.steps.max(1) as f64,
            );
            self.history.push(record);
            self.save(&last)?;
            if self.config.train.keep_epochs {
                self.save(&self.out_dir.join(files::epoch(epoch)))?;
            }
            let score = val.score.unwrap_or(f64::NEG_INFINITY);
            if score > best_score || !best.exists() {
                best_score = best_score.max(score);
                self.save(&best)?;
            }
            write_logs(&self.out_dir, &self.history)?;
        }
        let best_epoch = self
            .history
            .iter()
            .max_by(|a, b| {
                let s = |r: &EpochRecord| r.score.unwrap_or(f64::NEG_INFINITY);
                s(a).total_cmp(&s(b))
            })
            .map_or(0, |r| r.epoch);
        Ok(TrainSummary {
            history: self.history.clone(),
            best_epoch,
            last_checkpoint: last,
            best_checkpoint: best,
        })
    }

    fn progress_bar(&self, epoch: usize, steps: usize) -> ProgressBar {
        if !self.show_progress {
            return ProgressBar::hidden();
        }
        let pb = ProgressBar::new(steps as u64);
        pb.set_style(
            ProgressStyle::with_template(
                "{prefix} {bar:30} {pos}/{len} {msg}  {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        pb.set_prefix(format!("epoch {epoch}/{}", self.config.train.epochs));
        pb
    }
}
