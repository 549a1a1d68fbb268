//! The glass task: DeepLabv3+ with two class logits (background, transparent object), the
//! mask network of ClearGrasp (Sajjan et al., ICRA 2020), trained with [`glass_loss`] on
//! the instance maps (any object pixel is glass) and validated with the IoU of the glass
//! class over the split (pooled, as `a4t_eval::boundary`), the model-selection score.

use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::{named_metrics, validation_pass};
use crate::seg::{GlassNet, glass_loss};
use crate::train::config::{TaskKind, TrainConfig};
use crate::train::data::{Batch, SampleCache};
use crate::train::error::TrainResult;
use crate::train::trainer::{Task, Validation};

/// The glass network being trained.
#[derive(Debug)]
pub struct GlassTask {
    vs: VarStore,
    net: GlassNet,
}

impl GlassTask {
    /// A freshly initialised network (`tch::manual_seed(config.seed)`) on `device`.
    pub fn new(config: &TrainConfig, device: Device) -> TrainResult<Self> {
        tch::manual_seed(config.seed as i64);
        let vs = VarStore::new(device);
        let net = GlassNet::new(vs.root(), &config.deeplab()?)?;
        Ok(Self { vs, net })
    }

    /// The network.
    pub fn net(&self) -> &GlassNet {
        &self.net
    }
}

/// The glass target of a batch: 1 on every object pixel, else 0, `[B, H, W]` int64.
pub fn glass_target(batch: &Batch) -> Tensor {
    batch.instances.gt(0).to_kind(Kind::Int64)
}

/// Metric names of the glass validation, in order.
pub const GLASS_METRICS: [&str; 3] = ["val_iou_glass", "val_precision_glass", "val_recall_glass"];

impl Task for GlassTask {
    fn kind(&self) -> TaskKind {
        TaskKind::Glass
    }

    fn var_store(&self) -> &VarStore {
        &self.vs
    }

    fn needs_normals(&self) -> bool {
        false
    }

    fn train_loss(&self, batch: &Batch) -> TrainResult<Tensor> {
        let logits = self.net.forward_t(&batch.images, true)?;
        Ok(glass_loss(&logits, &glass_target(batch))?)
    }

    fn validate(&self, data: &SampleCache, batch_size: usize) -> TrainResult<Validation> {
        let (mut inter, mut pred_n, mut true_n) = (0.0f64, 0.0f64, 0.0f64);
        let forward = |x: &Tensor| self.net.forward_t(x, false);
        let loss = validation_pass(
            data,
            batch_size,
            self.vs.device(),
            forward,
            |batch, logits| {
                let target = glass_target(batch);
                let pred = logits.argmax(1, false).eq(1);
                let truth = target.eq(1);
                inter += pred.logical_and(&truth).sum(Kind::Float).double_value(&[]);
                pred_n += pred.sum(Kind::Float).double_value(&[]);
                true_n += truth.sum(Kind::Float).double_value(&[]);
                Ok(glass_loss(logits, &target)?.double_value(&[]))
            },
        )?;
        let ratio = |a: f64, b: f64| (b > 0.0).then(|| a / b);
        let values = [
            ratio(inter, pred_n + true_n - inter),
            ratio(inter, pred_n),
            ratio(inter, true_n),
        ];
        Ok(Validation {
            loss: Some(loss),
            score_name: "val_iou_glass",
            score: values[0],
            metrics: named_metrics(&GLASS_METRICS, values),
        })
    }
}
