//! The boundary task: DeepLabv3+ with three class logits (background, occlusion boundary,
//! contact edge), trained with the configured [`BoundaryLoss`] (ClearGrasp's weighted
//! cross-entropy [1, 5, 3] by default), validated with the per-class IoU of DESIGN.md
//! "Metrics" (`a4t_eval::boundary`, pooled over the split). The model-selection score is
//! the mean IoU of the two boundary classes.

use tch::nn::VarStore;
use tch::{Device, Tensor};

use a4t_core::labels::Boundary;
use a4t_eval::boundary::BoundaryIouAccumulator;

use crate::infer::tensor_to_labels;
use crate::seg::{BoundaryLoss, BoundaryNet, boundary_loss};
use crate::train::config::{TaskKind, TrainConfig};
use crate::train::data::{Batch, SampleCache};
use crate::train::error::TrainResult;
use crate::train::trainer::{Task, Validation};

/// The boundary network being trained.
#[derive(Debug)]
pub struct BoundariesTask {
    vs: VarStore,
    net: BoundaryNet,
    loss: BoundaryLoss,
}

impl BoundariesTask {
    /// A freshly initialised network (`tch::manual_seed(config.seed)`) on `device`.
    pub fn new(config: &TrainConfig, device: Device) -> TrainResult<Self> {
        tch::manual_seed(config.seed as i64);
        let vs = VarStore::new(device);
        let net = BoundaryNet::new(vs.root(), &config.deeplab()?)?;
        Ok(Self {
            vs,
            net,
            loss: config.loss.clone().unwrap_or_default(),
        })
    }

    /// The network.
    pub fn net(&self) -> &BoundaryNet {
        &self.net
    }
}

/// Metric names of the boundary validation, in order.
pub const BOUNDARY_METRICS: [&str; 4] = [
    "val_iou_background",
    "val_iou_occlusion",
    "val_iou_contact",
    "val_mean_boundary_iou",
];

impl Task for BoundariesTask {
    fn kind(&self) -> TaskKind {
        TaskKind::Boundaries
    }

    fn var_store(&self) -> &VarStore {
        &self.vs
    }

    fn needs_normals(&self) -> bool {
        false
    }

    fn train_loss(&self, batch: &Batch) -> TrainResult<Tensor> {
        let logits = self.net.forward_t(&batch.images, true)?;
        Ok(boundary_loss(&logits, &batch.boundary, &self.loss)?)
    }

    fn validate(&self, data: &SampleCache, batch_size: usize) -> TrainResult<Validation> {
        let device = self.vs.device();
        let mut acc = BoundaryIouAccumulator::new();
        let (mut loss_sum, mut count) = (0.0, 0usize);
        for batch in data.plain_batches(batch_size, device) {
            let logits = tch::no_grad(|| self.net.forward_t(&batch.images, false))?;
            let n = logits.size()[0] as usize;
            loss_sum +=
                boundary_loss(&logits, &batch.boundary, &self.loss)?.double_value(&[]) * n as f64;
            count += n;
            let pred = logits.argmax(1, false);
            for i in 0..n as i64 {
                acc.add_image(
                    &tensor_to_labels(&pred.get(i))?,
                    &tensor_to_labels(&batch.boundary.get(i))?,
                    None,
                )?;
            }
        }
        let values = [
            acc.iou(Boundary::Background),
            acc.iou(Boundary::Occlusion),
            acc.iou(Boundary::Contact),
            acc.mean_boundary_iou(),
        ];
        let metrics = BOUNDARY_METRICS
            .iter()
            .zip(values)
            .map(|(n, v)| (n.to_string(), v))
            .collect();
        Ok(Validation {
            loss: Some(loss_sum / count.max(1) as f64),
            score_name: "val_mean_boundary_iou",
            score: values[3],
            metrics,
        })
    }
}
