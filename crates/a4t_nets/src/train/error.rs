//! Errors of training and evaluation runs: each names the file, the configuration key or the
//! tensor that is wrong.

use std::path::PathBuf;

use crate::error::NetsError;

/// What went wrong configuring, feeding, running or logging a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A configuration that cannot be read or parsed (TOML syntax, unknown key, wrong
    /// type), or a value that parses but cannot be used; names the file or source and
    /// the key.
    #[error(transparent)]
    Config(#[from] a4t_io::config::ConfigError),
    /// A dataset that cannot feed this run (no scenes in a split, images of the wrong size).
    #[error("dataset {path}: {reason}")]
    Data {
        /// The dataset folder or file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A checkpoint that belongs to another task or run than the one asked for.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// Weights that became NaN or infinite (diverged training): nothing is saved.
    #[error(
        "epoch {epoch}: variable `{name}` became NaN or infinite (training diverged; lower optim.lr); no checkpoint written"
    )]
    NonFiniteWeights {
        /// 1-based epoch.
        epoch: usize,
        /// The first non-finite variable.
        name: String,
    },
    /// A loss that became NaN or infinite (diverged training).
    #[error("epoch {epoch}, step {step}: the loss is {value} (training diverged; lower optim.lr)")]
    NonFiniteLoss {
        /// 1-based epoch.
        epoch: usize,
        /// 0-based step within the epoch.
        step: usize,
        /// The loss value.
        value: f64,
    },
    /// A network, tensor or checkpoint error.
    #[error(transparent)]
    Nets(#[from] NetsError),
    /// A file error (dataset, logs).
    #[error(transparent)]
    Io(#[from] a4t_io::IoError),
    /// A metric error.
    #[error(transparent)]
    Eval(#[from] a4t_eval::EvalError),
}

impl From<tch::TchError> for TrainError {
    fn from(source: tch::TchError) -> Self {
        TrainError::Nets(NetsError::Torch { source })
    }
}

/// Result alias of the training module.
pub type TrainResult<T> = std::result::Result<T, TrainError>;

impl TrainError {
    /// A configuration value error: `key` of `source_name` is rejected because `reason`.
    pub fn config_value(source_name: &str, key: &str, reason: impl Into<String>) -> Self {
        a4t_io::config::ConfigError::value(source_name, key, reason).into()
    }
}
