//! The boundary task: DeepLabv3+ with three class logits (background, occlusion boundary,
//! contact edge), trained with the configured [`BoundaryLoss`] (ClearGrasp's weighted
//! cross-entropy [1, 5, 3] by default), validated with the per-class IoU of DESIGN.md
//! "Metrics" (`a4t_eval::boundary`, pooled over the split). The model-selection score is
//! the mean IoU of the two boundary classes.

use tch::nn::VarStore;
use tch::{Device, Tensor};

use a4t_core::labels::Boundary;
use a4t_eval::boundary::BoundaryIouAccumulator;

use super::{named_metrics, validation_pass};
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
        let mut acc = BoundaryIouAccumulator::new();
        let forward = |x: &Tensor| self.net.forward_t(x, false);
        let loss = validation_pass(
            data,
            batch_size,
            self.vs.device(),
            forward,
            |batch, logits| {
                let pred = logits.argmax(1, false);
                for i in 0..logits.size()[0] {
                    acc.add_image(
                        &tensor_to_labels(&pred.get(i))?,
                        &tensor_to_labels(&batch.boundary.get(i))?,
                        None,
                    )?;
                }
                Ok(boundary_loss(logits, &batch.boundary, &self.loss)?.double_value(&[]))
            },
        )?;
        let values = [
            acc.iou(Boundary::Background),
            acc.iou(Boundary::Occlusion),
            acc.iou(Boundary::Contact),
            acc.mean_boundary_iou(),
        ];
        Ok(Validation {
            loss: Some(loss),
            score_name: "val_mean_boundary_iou",
            score: values[3],
            metrics: named_metrics(&BOUNDARY_METRICS, values),
        })
    }
}
