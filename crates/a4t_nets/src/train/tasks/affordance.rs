//! The affordance task: the hierarchical AffordanceNet ([`AffordanceNet`], A4T Section
//! III-A) trained on the sum of its losses ([`crate::det::DetLosses::total`]: RPN, box
//! head, AFF-C and masks, weights 1 as the paper), with targets built from each image's
//! instance and affordance maps and the objects' class ids (instance k = object k − 1 of
//! the annotation). Flipped images get targets from the flipped maps, which is
//! [`crate::det::DetTarget::hflip`] of the original.
//!
//! Validation: the full-image affordance map of the detections ([`affordance_map`]) against
//! the ground truth with the weighted F-measure per class (Margolin et al., CVPR 2014;
//! DESIGN.md "Metrics", `a4t_eval::fmeasure`), averaged over the images that contain the
//! class, then over classes: the model-selection score. The detector has no loss in
//! evaluation mode (its training pass updates batch-norm statistics), so no validation loss
//! is reported.

use tch::nn::VarStore;
use tch::{Device, Tensor};

use a4t_core::labels::Affordance;
use a4t_eval::fmeasure::AffordanceFwAccumulator;

use crate::det::{AffordanceNet, DetTarget, affordance_map};
use crate::infer::tensor_to_labels;
use crate::train::config::{TaskKind, TrainConfig};
use crate::train::data::{Batch, SampleCache};
use crate::train::error::TrainResult;
use crate::train::trainer::{Task, Validation};

/// The AffordanceNet being trained.
#[derive(Debug)]
pub struct AffordanceTask {
    vs: VarStore,
    net: AffordanceNet,
}

/// Metric names of the affordance validation, in the order of the paper's Table I.
pub const AFFORDANCE_METRICS: [&str; 4] = [
    "val_fw_contain",
    "val_fw_support",
    "val_fw_wrap_grasp",
    "val_fw_average",
];

impl AffordanceTask {
    /// A freshly initialised network (`tch::manual_seed(config.seed)`) on `device`.
    pub fn new(config: &TrainConfig, device: Device) -> TrainResult<Self> {
        tch::manual_seed(config.seed as i64);
        let vs = VarStore::new(device);
        let net = AffordanceNet::new(vs.root(), &config.affordance_net()?)?;
        Ok(Self { vs, net })
    }

    /// The network.
    pub fn net(&self) -> &AffordanceNet {
        &self.net
    }

    fn targets(&self, batch: &Batch) -> TrainResult<Vec<DetTarget>> {
        let n = self.net.config().heads.num_affordances as usize;
        (0..batch.class_ids.len())
            .map(|i| {
                let instances = tensor_to_labels(&batch.instances.get(i as i64))?;
                let affordance = tensor_to_labels(&batch.affordance.get(i as i64))?;
                Ok(DetTarget::from_labels(
                    &instances,
                    &affordance,
                    &batch.class_ids[i],
                    n,
                )?)
            })
            .collect()
    }
}

impl Task for AffordanceTask {
    fn kind(&self) -> TaskKind {
        TaskKind::Affordance
    }

    fn var_store(&self) -> &VarStore {
        &self.vs
    }

    fn needs_normals(&self) -> bool {
        false
    }

    fn train_loss(&self, batch: &Batch) -> TrainResult<Tensor> {
        let targets = self.targets(batch)?;
        Ok(self.net.forward_train(&batch.images, &targets)?.total())
    }

    fn validate(&self, data: &SampleCache, _batch_size: usize) -> TrainResult<Validation> {
        let device = self.vs.device();
        let mut acc = AffordanceFwAccumulator::new();
        for s in data.samples() {
            let detections = self.net.detect(&s.image.to_device(device))?;
            let pred = affordance_map(&detections, data.size());
            acc.add_image(&pred, &tensor_to_labels(&s.affordance)?)?;
        }
        let values = [
            acc.class_mean(Affordance::Contain),
            acc.class_mean(Affordance::Support),
            acc.class_mean(Affordance::WrapGrasp),
            acc.average(),
        ];
        Ok(Validation {
            loss: None,
            score_name: "val_fw_average",
            score: values[3],
            metrics: AFFORDANCE_METRICS
                .iter()
                .zip(values)
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
        })
    }
}
