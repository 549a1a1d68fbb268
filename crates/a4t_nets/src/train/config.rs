//! The training configuration (`configs/train/*.toml`), read with `deny_unknown_fields` so a
//! misspelt key is an error that names it, validated once, then embedded whole in every
//! checkpoint (the model part resolved, so a checkpoint alone rebuilds its network).
//!
//! ```toml
//! version = 1
//! task = "normals"            # normals | boundaries | affordance
//! seed = 7
//!
//! [model]
//! input_size = [256, 144]     # (width, height) the network sees; frames are resized to it
//! deeplab = "small"           # preset (tiny | small | paper) or a full DeepLabConfig table
//! # affordance = { preset = "small", mode = "aff_c_fusion" }   # instead, for task affordance
//!
//! [train]
//! epochs = 20
//! batch_size = 8
//!
//! [optim]
//! kind = "sgd"                # sgd | adamw
//! lr = 0.001
//! ```
//!
//! Every other section has defaults (see each type's `Default`).
//!
//! A file may start from another: `base = "affordance.toml"` (a path relative to the file)
//! takes every key of that file, and the keys given here override it, tables merged key by
//! key (inline tables too), as detectron2's `_BASE_`. So an ablation is its base plus the
//! lines that change; checkpoints embed the resolved configuration, never the `base` key.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::det::AffordanceNetConfig;
pub use crate::model::{
    AffordancePreset, AffordancePresetSpec, AffordanceSpec, DeepLabPreset, DeepLabSpec,
    MAX_INPUT_SIDE, ModelConfig, Network, TaskKind,
};
use crate::seg::{BoundaryLoss, DeepLabConfig};
use crate::train::error::{TrainError, TrainResult};
use crate::train::optim::{LrSchedule, OptimConfig};

/// Value of [`TrainConfig::version`] this build reads (the model configuration's).
pub const TRAIN_CONFIG_VERSION: u32 = crate::model::CONFIG_VERSION;

/// `[data]`: which scenes feed the run (every scene of both splits by default).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// Use at most this many scenes of the training split (all by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_train_scenes: Option<usize>,
    /// Validate on at most this many scenes of the validation split (all by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_val_scenes: Option<usize>,
}

/// `[train]`: the epoch loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Epochs in total (a resumed run continues up to this count). The paper: 20.
    pub epochs: usize,
    /// Images per step; at least 2 (batch norm of ASPP's image pooling).
    pub batch_size: usize,
    /// Clip the global gradient norm to this value (none by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grad_clip_norm: Option<f64>,
    /// libtorch intra-op threads (libtorch's default, one per core, when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<i32>,
    /// Also keep every epoch's checkpoint, `epoch-NNN.safetensors` (for weight averaging,
    /// `a4t average`); off by default.
    #[serde(default, skip_serializing_if = "is_false")]
    pub keep_epochs: bool,
}

/// `[augment]`: training-time augmentation (seeded; validation sees the plain images).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentConfig {
    /// Probability of a horizontal flip (normals' x component is negated with it).
    pub hflip_prob: f64,
    /// Brightness jitter b: factor uniform in [max(0, 1 − b), 1 + b] (torchvision ColorJitter).
    pub brightness: f64,
    /// Contrast jitter, same convention.
    pub contrast: f64,
    /// Saturation jitter, same convention.
    pub saturation: f64,
    /// White-balance jitter w: each channel times its own factor uniform in [1 − w, 1 + w]
    /// (a camera's colour temperature and auto white balance; 0 = off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub white_balance: f64,
    /// Sensor noise: Gaussian noise of a standard deviation uniform in [0, noise_std] per
    /// image, on [0, 1] intensities (0 = off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub noise_std: f64,
    /// Probability of a Gaussian blur (defocus, motion) with σ uniform in [0.5, blur_sigma]
    /// pixels (0 = off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub blur_prob: f64,
    /// Largest blur σ, pixels (at most 2: the kernel is 5 wide at σ ≤ 1, else 9).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub blur_sigma: f64,
    /// Train on crops of this `(width, height)` of the frames at `model.input_size`
    /// (issue #15): a step costs what a frame of the crop's size costs while every object
    /// keeps the input size's resolution, and the network (fully convolutional, or for
    /// affordance anchors and RoIs laid over whatever size it is given) then runs on whole
    /// frames. For affordance an object the window cuts is the part of it inside, box and
    /// mask, and one outside is no object, as detectron2's `RandomCrop` clips instances
    /// and `filter_empty_instances` drops the empty ones. Validation sees whole frames.
    /// Absent: whole frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crop: Option<[usize; 2]>,
    /// Probability that a crop holds a randomly chosen object whole (where it fits; else it
    /// is centred on it) instead of lying anywhere in the frame.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub crop_on_object: f64,
    /// Scale jitter of the crops, `[lo, hi]`: the window cut from the frame is the crop's
    /// size times a factor drawn log-uniformly in this range (clamped to the frame), then
    /// resized to the crop's size, so objects appear 1/factor times as large (scale jitter
    /// as detectron2's `ResizeScale` and torchvision's `RandomResizedCrop`). Tried because
    /// the shipped normals score better on the real frames at 5/6 of the input size (issue
    /// #15); it did not help there (README "Networks": the normals with it, not shipped).
    /// Absent: windows of the crop's own size.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crop_scale: Option<[f64; 2]>,
    /// Probability per image that a network reading the raw depth (`model.depth_input`)
    /// sees none on the objects' pixels (both its channels zero, as where the sensor
    /// returns nothing): the generator's readings on glass need not be a real sensor's, so
    /// the network must not need them (issue #15). 0: off.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub object_depth_dropout: f64,
}

/// Whether an optional switch is off (kept out of the serialised config, as [`is_zero`]).
fn is_false(v: &bool) -> bool {
    !*v
}

/// Whether an optional jitter is off (kept out of the serialised config, so configs and
/// checkpoints written before it existed stay byte for byte the same).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for AugmentConfig {
    /// Flip half the images; ±20 % brightness, contrast and saturation.
    fn default() -> Self {
        Self {
            hflip_prob: 0.5,
            brightness: 0.2,
            contrast: 0.2,
            saturation: 0.2,
            white_balance: 0.0,
            noise_std: 0.0,
            blur_prob: 0.0,
            blur_sigma: 0.0,
            crop: None,
            crop_on_object: 0.0,
            crop_scale: None,
            object_depth_dropout: 0.0,
        }
    }
}

impl AugmentConfig {
    /// No augmentation at all.
    pub fn none() -> Self {
        Self {
            hflip_prob: 0.0,
            brightness: 0.0,
            contrast: 0.0,
            saturation: 0.0,
            ..Self::default()
        }
    }
}

/// `[normals]`: options of the normals task (normals only; the defaults are the plain
/// ClearGrasp cosine loss and selection by the mean angle over all valid pixels).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalsConfig {
    /// Loss weight of the transparent-object pixels (instance id > 0); every other pixel
    /// weighs 1, and the loss is the weighted mean. 1 (the default) is the unweighted loss.
    #[serde(default = "NormalsConfig::default_object_weight")]
    pub object_weight: f64,
    /// Which validation mean angle picks `best.safetensors`.
    #[serde(default)]
    pub select_by: NormalsSelectBy,
    /// The per-pixel loss: ClearGrasp's `1 − cos` (the default) or the angle itself.
    #[serde(default)]
    pub loss: NormalsLoss,
}

impl NormalsConfig {
    fn default_object_weight() -> f64 {
        1.0
    }
}

impl Default for NormalsConfig {
    /// Object weight 1, selection over all valid pixels.
    fn default() -> Self {
        Self {
            object_weight: Self::default_object_weight(),
            select_by: NormalsSelectBy::default(),
            loss: NormalsLoss::default(),
        }
    }
}

/// The pixels whose validation mean angular error selects the best normals checkpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalsSelectBy {
    /// Every pixel with a ground-truth normal (`val_mean_deg`).
    #[default]
    All,
    /// The transparent objects only (`val_transparent_mean_deg`).
    Transparent,
}

/// The normals network's per-pixel training loss (`[normals] loss`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalsLoss {
    /// `1 − cos θ`, ClearGrasp's `loss_fn_cosine` ([`crate::seg::cosine_loss`]).
    #[default]
    Cosine,
    /// `θ` in radians, Bae et al.'s angular loss ([`crate::seg::angular_loss`]).
    Angular,
}

/// A whole training run (see the module docs for the file layout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Format version, [`TRAIN_CONFIG_VERSION`].
    pub version: u32,
    /// What is trained.
    pub task: TaskKind,
    /// Seeds the initial weights, the shuffling and the augmentation.
    pub seed: u64,
    /// The network.
    pub model: ModelConfig,
    /// The boundary loss (boundaries only; ClearGrasp's weighted cross-entropy by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<BoundaryLoss>,
    /// Normals-task options (normals only; [`NormalsConfig::default`] when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normals: Option<NormalsConfig>,
    /// Which scenes.
    #[serde(default)]
    pub data: DataConfig,
    /// The epoch loop.
    pub train: LoopConfig,
    /// The optimiser.
    pub optim: OptimConfig,
    /// The learning-rate schedule.
    #[serde(default)]
    pub schedule: LrSchedule,
    /// Augmentation.
    #[serde(default)]
    pub augment: AugmentConfig,
}

impl TrainConfig {
    /// Reads and validates a TOML file; errors name the file and the key.
    pub fn load(path: &Path) -> TrainResult<Self> {
        let config: TrainConfig = a4t_io::config::load_toml(path)?;
        config.validate(&path.display().to_string())?;
        Ok(config.resolved())
    }

    /// Parses and validates TOML text; `source_name` names it in errors. A `base` key needs
    /// a file to be relative to: use [`TrainConfig::load`].
    pub fn from_toml(text: &str, source_name: &str) -> TrainResult<Self> {
        let config: TrainConfig = a4t_io::config::parse_toml(text, source_name)?;
        config.validate(source_name)?;
        Ok(config.resolved())
    }

    /// The same configuration with the model spelt out (presets replaced by their full
    /// configuration) and the task's default loss filled in: what checkpoints embed.
    pub fn resolved(mut self) -> Self {
        self.model = self.model.resolved();
        if self.task == TaskKind::Boundaries && self.loss.is_none() {
            self.loss = Some(BoundaryLoss::default());
        }
        self
    }

    /// The network of the run, resolved for its task ([`ModelConfig::network`]).
    pub fn network(&self) -> TrainResult<Network> {
        self.model
            .network(self.task)
            .map_err(|(key, reason)| TrainError::config_value("configuration", &key, reason))
    }

    /// The DeepLabv3+ of a normals, boundaries or glass run.
    pub fn deeplab(&self) -> TrainResult<DeepLabConfig> {
        match self.network()? {
            Network::Normals(c) | Network::Boundaries(c) | Network::Glass(c) => Ok(c),
            Network::Affordance(_) => Err(self.required("model.deeplab")),
        }
    }

    /// The AffordanceNet of an affordance run.
    pub fn affordance_net(&self) -> TrainResult<AffordanceNetConfig> {
        match self.network()? {
            Network::Affordance(c) => Ok(*c),
            Network::Normals(_) | Network::Boundaries(_) | Network::Glass(_) => {
                Err(self.required("model.affordance"))
            }
        }
    }

    fn required(&self, key: &str) -> TrainError {
        TrainError::config_value(
            "configuration",
            key,
            format!("is required for task {}", self.task),
        )
    }

    /// Checks every value, with upper bounds where libtorch would otherwise abort on an
    /// allocation; the error names the key.
    pub fn validate(&self, source_name: &str) -> TrainResult<()> {
        let bad =
            |key: &str, reason: String| Err(TrainError::config_value(source_name, key, reason));
        if self.version != TRAIN_CONFIG_VERSION {
            return bad(
                "version",
                format!(
                    "is {}, this build reads version {TRAIN_CONFIG_VERSION}",
                    self.version
                ),
            );
        }
        if let Err((key, reason)) = self.model.network(self.task) {
            return bad(&key, reason);
        }
        if self.loss.is_some() && self.task != TaskKind::Boundaries {
            return bad(
                "loss",
                format!("applies to task boundaries only, not {}", self.task),
            );
        }
        if let Some(loss) = &self.loss {
            let (weights, gamma) = match loss {
                BoundaryLoss::WeightedCrossEntropy { class_weights } => (class_weights, 0.0),
                BoundaryLoss::Focal {
                    gamma,
                    class_weights,
                } => (class_weights, *gamma),
            };
            if weights.iter().any(|w| !w.is_finite() || *w < 0.0)
                || weights.iter().sum::<f64>() <= 0.0
            {
                return bad(
                    "loss.class_weights",
                    format!("{weights:?} must be finite, non-negative and not all zero"),
                );
            }
            if !(gamma.is_finite() && gamma >= 0.0) {
                return bad("loss.gamma", format!("{gamma} must be finite and >= 0"));
            }
        }
        if let Some(normals) = &self.normals {
            if self.task != TaskKind::Normals {
                return bad(
                    "normals",
                    format!("applies to task normals only, not {}", self.task),
                );
            }
            let w = normals.object_weight;
            if !(w.is_finite() && w > 0.0) {
                return bad(
                    "normals.object_weight",
                    format!("{w} must be finite and > 0"),
                );
            }
        }
        if self.train.epochs == 0 {
            return bad("train.epochs", "must be at least 1".into());
        }
        if self.train.batch_size < 2 {
            return bad(
                "train.batch_size",
                format!(
                    "is {}; it must be at least 2 (batch norm in training)",
                    self.train.batch_size
                ),
            );
        }
        if let Some(c) = self.train.grad_clip_norm
            && !(c.is_finite() && c > 0.0)
        {
            return bad(
                "train.grad_clip_norm",
                format!("{c} must be finite and > 0"),
            );
        }
        if let Some(t) = self.train.threads
            && t < 1
        {
            return bad("train.threads", format!("{t} must be at least 1"));
        }
        for (key, v) in [
            ("data.max_train_scenes", self.data.max_train_scenes),
            ("data.max_val_scenes", self.data.max_val_scenes),
        ] {
            if v == Some(0) {
                return bad(key, "must be at least 1 when given".into());
            }
        }
        let a = &self.augment;
        if !(0.0..=1.0).contains(&a.hflip_prob) {
            return bad(
                "augment.hflip_prob",
                format!("{} is not in [0, 1]", a.hflip_prob),
            );
        }
        for (key, v) in [
            ("augment.brightness", a.brightness),
            ("augment.contrast", a.contrast),
            ("augment.saturation", a.saturation),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("{v} must be finite and >= 0"));
            }
        }
        let p = a.object_depth_dropout;
        if !(0.0..=1.0).contains(&p) {
            return bad(
                "augment.object_depth_dropout",
                format!("{p} must be between 0 and 1"),
            );
        }
        if p > 0.0 && !self.model.depth_input {
            return bad(
                "augment.object_depth_dropout",
                "needs model.depth_input".into(),
            );
        }
        if let Some([cw, ch]) = a.crop {
            let [w, h] = self.model.input_size;
            if !(16..=w).contains(&cw) || !(16..=h).contains(&ch) {
                return bad(
                    "augment.crop",
                    format!(
                        "is [{cw}, {ch}]; each side must be at least 16 and at most model.input_size [{w}, {h}]"
                    ),
                );
            }
        }
        if let Some([lo, hi]) = a.crop_scale {
            if a.crop.is_none() {
                return bad("augment.crop_scale", "needs augment.crop".into());
            }
            if !(lo.is_finite() && hi.is_finite() && 0.25 <= lo && lo <= hi && hi <= 4.0) {
                return bad(
                    "augment.crop_scale",
                    format!("is [{lo}, {hi}]; it must satisfy 0.25 <= lo <= hi <= 4"),
                );
            }
        }
        if !(0.0..=1.0).contains(&a.crop_on_object) {
            return bad(
                "augment.crop_on_object",
                format!("{} is not in [0, 1]", a.crop_on_object),
            );
        }
        if let Err((key, reason)) = self.optim.validate() {
            return bad(&format!("optim.{key}"), reason);
        }
        if let Err((key, reason)) = self.schedule.validate() {
            return bad(&format!("schedule.{key}"), reason);
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::det::{AffordanceMode, DetectionScore, MaskFeatures};

    /// The smallest valid config; other modules' tests build theirs on it.
    pub(crate) const MINIMAL: &str = r#"
        version = 1
        task = "normals"
        seed = 3
        [model]
        input_size = [64, 48]
        deeplab = "tiny"
        [train]
        epochs = 2
        batch_size = 4
        [optim]
        kind = "sgd"
        lr = 0.001
    "#;

    fn err(text: &str) -> String {
        TrainConfig::from_toml(text, "test.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn test_minimal_config_resolves_preset_and_defaults() {
        let c = TrainConfig::from_toml(MINIMAL, "test.toml").unwrap();
        assert_eq!(c.task, TaskKind::Normals);
        assert_eq!(
            c.model.deeplab,
            Some(DeepLabSpec::Custom(DeepLabConfig::tiny()))
        );
        assert_eq!(c.augment, AugmentConfig::default());
        assert_eq!(c.schedule, LrSchedule::default());
        // The resolved form round-trips through JSON (what checkpoints embed).
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<TrainConfig>(&json).unwrap(), c);
        // Boundaries get ClearGrasp's loss by default.
        let b =
            TrainConfig::from_toml(&MINIMAL.replace("\"normals\"", "\"boundaries\""), "t").unwrap();
        assert_eq!(b.loss, Some(BoundaryLoss::default()));
    }

    #[test]
    fn test_config_errors_name_the_key() {
        let unknown = err(&MINIMAL.replace("batch_size = 4", "batch_size = 4\nbatchsize = 4"));
        assert!(
            unknown.contains("batchsize") && unknown.contains("test.toml"),
            "{unknown}"
        );
        let bs = err(&MINIMAL.replace("batch_size = 4", "batch_size = 1"));
        assert!(
            bs.contains("`train.batch_size`") && bs.contains("at least 2"),
            "{bs}"
        );
        let lr = err(&MINIMAL.replace("lr = 0.001", "lr = -1.0"));
        assert!(lr.contains("`optim.lr`"), "{lr}");
        let size = err(&MINIMAL.replace("[64, 48]", "[8, 48]"));
        assert!(size.contains("`model.input_size`"), "{size}");
        // Issue: an unbounded size reached libtorch, whose failed allocation panicked.
        let huge = err(&MINIMAL.replace("[64, 48]", "[100000, 100000]"));
        assert!(
            huge.contains("`model.input_size`") && huge.contains("4096"),
            "{huge}"
        );
        let version = err(&MINIMAL.replace("version = 1", "version = 2"));
        assert!(version.contains("`version`"), "{version}");
        let loss = err(&format!(
            "{MINIMAL}\n[loss]\nkind = \"weighted_cross_entropy\"\nclass_weights = [1.0, 5.0, 3.0]\n"
        ));
        assert!(
            loss.contains("`loss`") && loss.contains("boundaries only"),
            "{loss}"
        );
        let preset = err(&MINIMAL.replace("\"tiny\"", "\"huge\""));
        assert!(preset.contains("deeplab"), "{preset}");
        let no_model = err(&MINIMAL.replace("deeplab = \"tiny\"", ""));
        assert!(no_model.contains("`model.deeplab`"), "{no_model}");
        let flip = err(&format!(
            "{MINIMAL}\n[augment]\nhflip_prob = 2.0\nbrightness = 0.0\ncontrast = 0.0\nsaturation = 0.0\n"
        ));
        assert!(flip.contains("`augment.hflip_prob`"), "{flip}");
        let aug =
            "[augment]\nhflip_prob = 0.5\nbrightness = 0.0\ncontrast = 0.0\nsaturation = 0.0\n";
        // MINIMAL with this [augment] and `extra` lines: refused (its message) or parsed.
        let bad_augment = |extra: &str| err(&format!("{MINIMAL}\n{aug}{extra}"));
        let augmented = |extra: &str| {
            TrainConfig::from_toml(&format!("{MINIMAL}\n{aug}{extra}"), "test.toml").unwrap()
        };
        let crop = bad_augment("crop = [65, 32]\n");
        assert!(
            crop.contains("`augment.crop`") && crop.contains("[64, 48]"),
            "{crop}"
        );
        let on_object = bad_augment("crop = [32, 32]\ncrop_on_object = 1.5\n");
        assert!(
            on_object.contains("`augment.crop_on_object`"),
            "{on_object}"
        );
        let ok = augmented("crop = [32, 24]\ncrop_on_object = 0.8\n");
        assert_eq!(ok.augment.crop, Some([32, 24]));
        let scale_alone = bad_augment("crop_scale = [0.8, 1.2]\n");
        assert!(
            scale_alone.contains("`augment.crop_scale`") && scale_alone.contains("augment.crop"),
            "{scale_alone}"
        );
        let reversed = bad_augment("crop = [32, 24]\ncrop_scale = [1.2, 0.8]\n");
        assert!(reversed.contains("`augment.crop_scale`"), "{reversed}");
        let scaled = augmented("crop = [32, 24]\ncrop_scale = [0.8, 1.25]\n");
        assert_eq!(scaled.augment.crop_scale, Some([0.8, 1.25]));
        // The objects' depth dropout: a probability, for a network that reads the depth.
        let rgb_only = bad_augment("object_depth_dropout = 0.5\n");
        assert!(
            rgb_only.contains("`augment.object_depth_dropout`")
                && rgb_only.contains("model.depth_input"),
            "{rgb_only}"
        );
        let with_depth = |extra: &str| {
            let text = MINIMAL.replace(
                "deeplab = \"tiny\"",
                "deeplab = \"tiny\"\ndepth_input = true",
            );
            TrainConfig::from_toml(&format!("{text}\n{aug}{extra}"), "test.toml")
        };
        let over = with_depth("object_depth_dropout = 1.5\n")
            .unwrap_err()
            .to_string();
        assert!(over.contains("`augment.object_depth_dropout`"), "{over}");
        let half = with_depth("object_depth_dropout = 0.5\n").unwrap();
        assert_eq!(half.augment.object_depth_dropout, 0.5);
    }

    #[test]
    fn test_affordance_preset_takes_scoring_threshold_and_mask_head() {
        let text = MINIMAL.replace("\"normals\"", "\"affordance\"").replace(
            "deeplab = \"tiny\"",
            "affordance = { preset = \"tiny\", score = \"objectness\", score_threshold = 0.5, mask_features = \"fpn_c2\", mask_channels = 12, mask_pool = 28, mask_stages = 2 }",
        );
        let c = TrainConfig::from_toml(&text, "t").unwrap();
        let net = c.affordance_net().unwrap();
        assert_eq!(net.detection_score, DetectionScore::Objectness);
        assert_eq!(net.score_threshold, 0.5);
        assert_eq!(net.mask_features, MaskFeatures::FpnC2);
        assert_eq!(net.mask_stride(), 4);
        assert_eq!(net.heads.mode, AffordanceMode::AffCFusion);
        assert_eq!(net.heads.mask_channels, 12);
        assert_eq!((net.heads.mask_pool, net.heads.mask_stages), (28, 2));
        assert_eq!(net.heads.mask_size(), 112);
        // Without the keys: the preset's per-class scoring at 0.05, masks from C3.
        let plain = text.replace(
            ", score = \"objectness\", score_threshold = 0.5, mask_features = \"fpn_c2\", mask_channels = 12, mask_pool = 28, mask_stages = 2",
            "",
        );
        let net = TrainConfig::from_toml(&plain, "t")
            .unwrap()
            .affordance_net()
            .unwrap();
        assert_eq!(net.detection_score, DetectionScore::Class);
        assert_eq!(net.score_threshold, 0.05);
        assert_eq!(net.mask_features, MaskFeatures::Detection);
        assert_eq!(net.mask_stride(), 8);
        assert_eq!(net.heads.mask_channels, 8);
        assert_eq!((net.heads.mask_pool, net.heads.mask_stages), (14, 3));
        let bad = err(&text.replace("score_threshold = 0.5", "score_threshold = 1.5"));
        assert!(bad.contains("score_threshold"), "{bad}");
        let bad = err(&text.replace("mask_channels = 12", "mask_channels = 0"));
        assert!(bad.contains("mask_channels"), "{bad}");
        let bad = err(&text.replace("mask_stages = 2", "mask_stages = 6"));
        assert!(bad.contains("mask_stages"), "{bad}");
    }

    #[test]
    fn test_base_files_merge_and_cycles_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| std::fs::write(dir.path().join(name), text).unwrap();
        write("base.toml", MINIMAL);
        write(
            "child.toml",
            "base = \"base.toml\"\nseed = 99\n[train]\nepochs = 3\n",
        );
        let base = TrainConfig::load(&dir.path().join("base.toml")).unwrap();
        let child = TrainConfig::load(&dir.path().join("child.toml")).unwrap();
        assert_eq!(child.seed, 99);
        assert_eq!(child.train.epochs, 3);
        // Everything else (the rest of [train] too) comes from the base.
        assert_eq!(child.train.batch_size, base.train.batch_size);
        assert_eq!(child.model, base.model);
        assert_eq!(child.optim, base.optim);
        write("a.toml", "base = \"b.toml\"\n");
        write("b.toml", "base = \"a.toml\"\n");
        let e = TrainConfig::load(&dir.path().join("a.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cycle"), "{e}");
        write("orphan.toml", "base = \"missing.toml\"\n");
        let e = TrainConfig::load(&dir.path().join("orphan.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.toml"), "{e}");
        write("typo.toml", "base = \"base.toml\"\n[train]\nepochz = 3\n");
        let e = TrainConfig::load(&dir.path().join("typo.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("epochz"), "{e}");
    }

    /// The ablation files are their base plus the changed keys (`base = …`, issue #16):
    /// `affordance-aff_c_loss.toml` is exactly `affordance-no_aff_c.toml` with AFF-C as a loss.
    #[test]
    fn test_ablation_config_is_its_base_plus_the_changed_key() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/train");
        let base = TrainConfig::load(&dir.join("affordance-no_aff_c.toml")).unwrap();
        let loss = TrainConfig::load(&dir.join("affordance-aff_c_loss.toml")).unwrap();
        let mut expected = base.clone();
        let net = base
            .affordance_net()
            .unwrap()
            .with_mode(AffordanceMode::AffCLoss);
        expected.model.affordance = Some(AffordanceSpec::Custom(Box::new(net)));
        assert_eq!(loss, expected);
    }

    #[test]
    fn test_shipped_configs_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/train");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                TrainConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
                seen += 1;
            }
        }
        assert!(seen >= 2, "no configs in {}", dir.display());
    }
}
