//! Optimisers and learning-rate schedules.
//!
//! - SGD with momentum (the A4T paper trains with lr 0.001 for 20 epochs) or AdamW
//!   (Loshchilov & Hutter, "Decoupled Weight Decay Regularization", ICLR 2019,
//!   arXiv:1711.05101), both through tch's `nn::Sgd` / `nn::AdamW`.
//! - Schedules: constant, or cosine annealing without restarts (Loshchilov & Hutter, "SGDR",
//!   ICLR 2017, arXiv:1608.03983, Eq. 5: `η_t = η_min + ½(η_max − η_min)(1 + cos(π t/T))`),
//!   either after an optional linear warm-up from 0 (Goyal et al., "Accurate, Large
//!   Minibatch SGD", 2017, arXiv:1706.02677, Section 2.2). The schedule is a pure function
//!   of the global step, so a resumed run continues it exactly.
//!
//! tch cannot save or restore an optimiser's state (momentum buffers, Adam moments): a
//! resumed run restarts them from zero, which costs a few noisy steps but not the weights.

use serde::{Deserialize, Serialize};
use tch::nn::{self, OptimizerConfig, VarStore};

use crate::train::error::TrainResult;

/// `[optim]`: the optimiser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum OptimConfig {
    /// Stochastic gradient descent with (Nesterov) momentum and L2 weight decay.
    Sgd {
        /// Peak learning rate (the paper: 0.001).
        lr: f64,
        /// Momentum (0.9 by default).
        #[serde(default = "default_momentum")]
        momentum: f64,
        /// L2 weight decay added to the gradient (1e-4 by default).
        #[serde(default = "default_sgd_weight_decay")]
        weight_decay: f64,
        /// Nesterov momentum.
        #[serde(default)]
        nesterov: bool,
    },
    /// Adam with decoupled weight decay.
    Adamw {
        /// Peak learning rate.
        lr: f64,
        /// First-moment decay (0.9).
        #[serde(default = "default_beta1")]
        beta1: f64,
        /// Second-moment decay (0.999).
        #[serde(default = "default_beta2")]
        beta2: f64,
        /// Decoupled weight decay (0.01, PyTorch's default).
        #[serde(default = "default_adamw_weight_decay")]
        weight_decay: f64,
        /// Denominator epsilon (1e-8).
        #[serde(default = "default_eps")]
        eps: f64,
    },
}

fn default_momentum() -> f64 {
    0.9
}
fn default_sgd_weight_decay() -> f64 {
    1e-4
}
fn default_beta1() -> f64 {
    0.9
}
fn default_beta2() -> f64 {
    0.999
}
fn default_adamw_weight_decay() -> f64 {
    0.01
}
fn default_eps() -> f64 {
    1e-8
}

impl OptimConfig {
    /// The peak learning rate.
    pub fn lr(&self) -> f64 {
        match self {
            OptimConfig::Sgd { lr, .. } | OptimConfig::Adamw { lr, .. } => *lr,
        }
    }

    /// Checks the values; on error returns the key (within `optim`) and the reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((key.to_string(), format!("{v} must be finite and > 0")))
            }
        };
        let unit = |key: &str, v: f64| {
            if (0.0..1.0).contains(&v) {
                Ok(())
            } else {
                Err((key.to_string(), format!("{v} is not in [0, 1)")))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((key.to_string(), format!("{v} must be finite and >= 0")))
            }
        };
        match *self {
            OptimConfig::Sgd {
                lr,
                momentum,
                weight_decay,
                nesterov,
            } => {
                positive("lr", lr)?;
                unit("momentum", momentum)?;
                non_negative("weight_decay", weight_decay)?;
                if nesterov && momentum == 0.0 {
                    return Err(("nesterov".into(), "needs momentum > 0".into()));
                }
            }
            OptimConfig::Adamw {
                lr,
                beta1,
                beta2,
                weight_decay,
                eps,
            } => {
                positive("lr", lr)?;
                unit("beta1", beta1)?;
                unit("beta2", beta2)?;
                non_negative("weight_decay", weight_decay)?;
                positive("eps", eps)?;
            }
        }
        Ok(())
    }

    /// An optimiser over the trainable variables of `vs` at the peak learning rate.
    pub fn build(&self, vs: &VarStore) -> TrainResult<nn::Optimizer> {
        let opt = match *self {
            OptimConfig::Sgd {
                lr,
                momentum,
                weight_decay,
                nesterov,
            } => nn::Sgd {
                momentum,
                dampening: 0.0,
                wd: weight_decay,
                nesterov,
            }
            .build(vs, lr)?,
            OptimConfig::Adamw {
                lr,
                beta1,
                beta2,
                weight_decay,
                eps,
            } => nn::AdamW {
                beta1,
                beta2,
                wd: weight_decay,
                eps,
                amsgrad: false,
            }
            .build(vs, lr)?,
        };
        Ok(opt)
    }
}

/// `[schedule]`: the learning rate as a function of the step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LrSchedule {
    /// The peak rate after the warm-up.
    Constant {
        /// Linear warm-up from 0, in epochs (fractions allowed).
        #[serde(default)]
        warmup_epochs: f64,
    },
    /// Cosine annealing from the peak rate to `min_lr_factor` × peak at the last step.
    Cosine {
        /// Linear warm-up from 0, in epochs (fractions allowed).
        #[serde(default)]
        warmup_epochs: f64,
        /// Final rate as a fraction of the peak (0 by default).
        #[serde(default)]
        min_lr_factor: f64,
    },
}

impl Default for LrSchedule {
    /// Constant, no warm-up (the paper's setting).
    fn default() -> Self {
        LrSchedule::Constant { warmup_epochs: 0.0 }
    }
}

impl LrSchedule {
    /// Checks the values; on error returns the key (within `schedule`) and the reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let (warmup, min) = match *self {
            LrSchedule::Constant { warmup_epochs } => (warmup_epochs, 0.0),
            LrSchedule::Cosine {
                warmup_epochs,
                min_lr_factor,
            } => (warmup_epochs, min_lr_factor),
        };
        if !(warmup.is_finite() && warmup >= 0.0) {
            return Err((
                "warmup_epochs".into(),
                format!("{warmup} must be finite and >= 0"),
            ));
        }
        if !(0.0..=1.0).contains(&min) {
            return Err(("min_lr_factor".into(), format!("{min} is not in [0, 1]")));
        }
        Ok(())
    }

    /// The learning rate at global step `step` (0-based) of `total_steps`, with
    /// `steps_per_epoch` steps per epoch and peak rate `peak`.
    pub fn lr_at(&self, peak: f64, step: usize, steps_per_epoch: usize, total_steps: usize) -> f64 {
        let (warmup_epochs, min_factor) = match *self {
            LrSchedule::Constant { warmup_epochs } => (warmup_epochs, None),
            LrSchedule::Cosine {
                warmup_epochs,
                min_lr_factor,
            } => (warmup_epochs, Some(min_lr_factor)),
        };
        let warmup = (warmup_epochs * steps_per_epoch as f64).round() as usize;
        if step < warmup {
            // Goyal et al.: ramp linearly; step 0 gets a small non-zero rate.
            return peak * (step + 1) as f64 / warmup as f64;
        }
        match min_factor {
            None => peak,
            Some(min_factor) => {
                let span = total_steps.saturating_sub(warmup).max(1) as f64;
                let t = ((step - warmup) as f64 / span).min(1.0);
                let min = peak * min_factor;
                min + 0.5 * (peak - min) * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_schedules_by_hand() {
        let c = LrSchedule::Constant { warmup_epochs: 0.5 };
        // 10 steps per epoch: warm-up 5 steps, 0.2, 0.4, ..., then the peak.
        let lrs: Vec<f64> = (0..7).map(|s| c.lr_at(1.0, s, 10, 100)).collect();
        assert_eq!(lrs, [0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0]);
        let cos = LrSchedule::Cosine {
            warmup_epochs: 0.0,
            min_lr_factor: 0.1,
        };
        assert_eq!(cos.lr_at(2.0, 0, 10, 100), 2.0);
        // Half-way: min + (peak − min)/2 = 0.2 + 0.9 = 1.1.
        assert!((cos.lr_at(2.0, 50, 10, 100) - 1.1).abs() < 1e-12);
        assert!((cos.lr_at(2.0, 100, 10, 100) - 0.2).abs() < 1e-12);
        assert!(
            LrSchedule::Cosine {
                warmup_epochs: 0.0,
                min_lr_factor: 2.0
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn test_optimiser_validation() {
        let sgd = OptimConfig::Sgd {
            lr: 0.1,
            momentum: 1.0,
            weight_decay: 0.0,
            nesterov: false,
        };
        assert_eq!(sgd.validate().unwrap_err().0, "momentum");
        let adamw = OptimConfig::Adamw {
            lr: f64::NAN,
            beta1: 0.9,
            beta2: 0.999,
            weight_decay: 0.0,
            eps: 1e-8,
        };
        assert_eq!(adamw.validate().unwrap_err().0, "lr");
    }
}
