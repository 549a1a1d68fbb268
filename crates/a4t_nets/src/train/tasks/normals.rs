//! The surface-normals task: DeepLabv3+ with unit outputs, ClearGrasp's cosine loss
//! ([`cosine_loss`], over pixels with a ground-truth normal; `[normals] loss = "angular"`
//! trains on the angle itself, [`angular_loss`]), validated with the angular
//! metrics of DESIGN.md "Metrics" (`a4t_eval::normals`) over all pixels with a valid
//! ground-truth normal and, separately, over the transparent objects (instance id > 0).
//! The model-selection score is minus the mean angle over all valid pixels, or over the
//! transparent objects with `[normals] select_by = "transparent"`.
//!
//! `[normals] object_weight = w` weighs the transparent-object pixels `w` times the rest in
//! the loss (per-pixel weights `1 + (w − 1)·[instance > 0]`, a weighted mean; training and
//! validation loss alike). Objects cover a few percent of a frame, so the plain mean is
//! dominated by table and walls, and the network learns to paint their normals over the
//! objects. Re-weighting classes or regions follows ClearGrasp's class-weighted boundary
//! loss (Sajjan et al., "ClearGrasp: 3D Shape Estimation of Transparent Objects for
//! Manipulation", ICRA 2020); ClearGrasp itself trains normals with the plain mean.

use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use a4t_eval::normals::{AngularAccumulator, AngularMetrics};

use super::validation_pass;
use crate::infer::{tensor_to_labels, tensor_to_normals};
use crate::seg::{NormalsNet, angular_loss, cosine_loss};
use crate::train::config::{NormalsLoss, NormalsSelectBy, TaskKind, TrainConfig};
use crate::train::data::{Batch, SampleCache};
use crate::train::error::{TrainError, TrainResult};
use crate::train::trainer::{Task, Validation};

/// The normals network being trained.
#[derive(Debug)]
pub struct NormalsTask {
    vs: VarStore,
    net: NormalsNet,
    object_weight: f64,
    select_by: NormalsSelectBy,
    loss: NormalsLoss,
}

impl NormalsTask {
    /// A freshly initialised network (`tch::manual_seed(config.seed)`) on `device`.
    pub fn new(config: &TrainConfig, device: Device) -> TrainResult<Self> {
        tch::manual_seed(config.seed as i64);
        let vs = VarStore::new(device);
        let net = NormalsNet::new(vs.root(), &config.deeplab()?)?;
        let options = config.normals.clone().unwrap_or_default();
        Ok(Self {
            vs,
            net,
            object_weight: options.object_weight,
            select_by: options.select_by,
            loss: options.loss,
        })
    }

    /// The network.
    pub fn net(&self) -> &NormalsNet {
        &self.net
    }

    /// The configured loss of `pred` against the batch's normals, objects weighted.
    fn loss(&self, pred: &Tensor, batch: &Batch) -> TrainResult<Tensor> {
        let weights = object_weights(&batch.instances, self.object_weight);
        let loss = match self.loss {
            NormalsLoss::Cosine => cosine_loss,
            NormalsLoss::Angular => angular_loss,
        };
        Ok(loss(pred, target(batch)?, weights.as_ref())?)
    }
}

/// The per-pixel loss weights `1 + (w − 1)·[instance > 0]` `[B, h, w]` float (`instances`
/// are flipped with the image by [`SampleCache::batch`]); `None` when `w` is 1, the plain
/// mean.
pub fn object_weights(instances: &Tensor, object_weight: f64) -> Option<Tensor> {
    (object_weight != 1.0)
        .then(|| instances.gt(0).to_kind(Kind::Float) * (object_weight - 1.0) + 1.0)
}

fn target(batch: &Batch) -> TrainResult<&Tensor> {
    batch.normals.as_ref().ok_or_else(|| {
        TrainError::config_value(
            "normals task",
            "data",
            "batches carry no normal maps (the cache was built without them)",
        )
    })
}

/// The metric names of one [`AngularMetrics`] with a prefix, in table order.
pub fn angular_metric_names(prefix: &str) -> [String; 5] {
    [
        "mean_deg",
        "median_deg",
        "within_11_25_pct",
        "within_22_5_pct",
        "within_30_pct",
    ]
    .map(|n| format!("{prefix}{n}"))
}

impl Task for NormalsTask {
    fn kind(&self) -> TaskKind {
        TaskKind::Normals
    }

    fn var_store(&self) -> &VarStore {
        &self.vs
    }

    fn needs_normals(&self) -> bool {
        true
    }

    fn train_loss(&self, batch: &Batch) -> TrainResult<Tensor> {
        let pred = self.net.forward_t(&batch.images, true)?;
        self.loss(&pred, batch)
    }

    fn validate(&self, data: &SampleCache, batch_size: usize) -> TrainResult<Validation> {
        let mut all = AngularAccumulator::new();
        let mut transparent = AngularAccumulator::new();
        let forward = |x: &Tensor| self.net.forward_t(x, false);
        let loss = validation_pass(
            data,
            batch_size,
            self.vs.device(),
            forward,
            |batch, pred| {
                let gt = target(batch)?;
                for i in 0..pred.size()[0] {
                    let p = tensor_to_normals(&pred.get(i))?;
                    let g = tensor_to_normals(&gt.get(i))?;
                    let inst = tensor_to_labels(&batch.instances.get(i))?;
                    all.add_image(&p, &g, None)?;
                    transparent.add_image(&p, &g, Some(&inst))?;
                }
                Ok(self.loss(pred, batch)?.double_value(&[]))
            },
        )?;
        let mut metrics = Vec::new();
        let mut push = |prefix: &str, m: Option<AngularMetrics>| {
            let values = m.map(|m| m.values());
            for (k, name) in angular_metric_names(prefix).into_iter().enumerate() {
                metrics.push((name, values.map(|v| v[k])));
            }
        };
        let (mean_all, mean_transparent) = (all.mean(), transparent.mean());
        push("val_", mean_all);
        push("val_transparent_", mean_transparent);
        let (score_name, selected) = match self.select_by {
            NormalsSelectBy::All => ("neg_val_mean_deg", mean_all),
            NormalsSelectBy::Transparent => ("neg_val_transparent_mean_deg", mean_transparent),
        };
        Ok(Validation {
            loss: Some(loss),
            score_name,
            score: selected.map(|m| -m.mean_deg),
            metrics,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::train::config::tests::MINIMAL as CONFIG;

    #[test]
    fn test_object_weights() {
        let inst = Tensor::from_slice(&[0u8, 2, 0, 1]).view([1, 2, 2]);
        assert!(object_weights(&inst, 1.0).is_none());
        let w = Vec::<f32>::try_from(object_weights(&inst, 10.0).unwrap().view([-1])).unwrap();
        assert_eq!(w, [1.0, 10.0, 1.0, 10.0]);
    }

    /// The task's loss is the configured one, objects weighted: on a batch whose object
    /// pixel is 90° off and background pixel 45° off, `1 − cos` and the angle weigh them
    /// as computed here by hand.
    #[test]
    fn test_task_loss_follows_config() {
        let (right, half) = (std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_4);
        let s = 0.5f64.sqrt() as f32;
        // Pixel 0 (object): pred x, target y. Pixel 1: pred x, target (x + y)/√2.
        let batch = Batch {
            images: Tensor::zeros([1, 3, 1, 2], (Kind::Float, Device::Cpu)),
            normals: Some(Tensor::from_slice(&[0f32, s, 1., s, 0., 0.]).view([1, 3, 1, 2])),
            boundary: Tensor::zeros([1, 1, 2], (Kind::Int64, Device::Cpu)),
            instances: Tensor::from_slice(&[1u8, 0]).view([1, 1, 2]),
            affordance: Tensor::zeros([1, 1, 2], (Kind::Uint8, Device::Cpu)),
            class_ids: vec![vec![]],
            flipped: vec![false],
        };
        let pred = Tensor::from_slice(&[1f32, 1., 0., 0., 0., 0.]).view([1, 3, 1, 2]);
        let loss_of = |extra: &str| {
            let text = format!("{CONFIG}\n[normals]\nobject_weight = 3.0\n{extra}");
            let task = NormalsTask::new(&TrainConfig::from_toml(&text, "t").unwrap(), Device::Cpu)
                .unwrap();
            task.loss(&pred, &batch).unwrap().double_value(&[])
        };
        let cosine = (3.0 * 1.0 + (1.0 - 0.5f64.sqrt())) / 4.0;
        let angular = (3.0 * right + half) / 4.0;
        assert!((loss_of("") - cosine).abs() < 1e-6);
        assert!((loss_of("loss = \"cosine\"\n") - cosine).abs() < 1e-6);
        assert!((loss_of("loss = \"angular\"\n") - angular).abs() < 1e-6);
    }

    #[test]
    fn test_normals_options_parse_and_default() {
        let plain = TrainConfig::from_toml(CONFIG, "t").unwrap();
        assert_eq!(plain.normals, None);
        let task = NormalsTask::new(&plain, Device::Cpu).unwrap();
        assert_eq!(task.object_weight, 1.0);
        assert_eq!(task.select_by, NormalsSelectBy::All);
        assert_eq!(task.loss, NormalsLoss::Cosine);
        let text = format!(
            "{CONFIG}\n[normals]\nobject_weight = 10.0\nselect_by = \"transparent\"\nloss = \"angular\"\n"
        );
        let c = TrainConfig::from_toml(&text, "t").unwrap();
        let n = c.normals.clone().unwrap();
        assert_eq!(
            (n.object_weight, n.select_by, n.loss),
            (10.0, NormalsSelectBy::Transparent, NormalsLoss::Angular)
        );
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<TrainConfig>(&json).unwrap(), c);
        let err = |t: &str| TrainConfig::from_toml(t, "t").unwrap_err().to_string();
        let neg = err(&format!("{CONFIG}\n[normals]\nobject_weight = -1.0\n"));
        assert!(neg.contains("normals.object_weight"), "{neg}");
        let loss = err(&format!("{CONFIG}\n[normals]\nloss = \"l2\"\n"));
        assert!(loss.contains("l2") && loss.contains("angular"), "{loss}");
        let other = err(&format!("{CONFIG}\n[normals]\nobject_weight = 2.0\n")
            .replace("\"normals\"", "\"boundaries\""));
        assert!(
            other.contains("`normals`") && other.contains("normals only"),
            "{other}"
        );
    }
}
