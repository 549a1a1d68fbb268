//! The model configuration: which network, of what size, at what input size. It is what a
//! checkpoint needs to rebuild its network, so inference reads this module alone; the
//! training configuration ([`crate::train::config::TrainConfig`]) wraps it with the run's
//! settings (detectron2 builds the model from `cfg.MODEL` the same way).
//!
//! In a configuration file it is the top-level `task` and the `[model]` table:
//!
//! ```toml
//! task = "affordance"
//! [model]
//! input_size = [320, 180]
//! affordance = { preset = "small", mode = "aff_c_fusion" }
//! ```
//!
//! [`ModelConfig::network`] checks it once against its task and resolves it into a
//! [`Network`], the tagged form in which the other task's part cannot exist.

use a4t_core::ImageSize;
use serde::{Deserialize, Serialize};

use crate::checkpoint::Checkpoint;
use crate::det::{AffordanceMode, AffordanceNetConfig, DetectionScore, MaskFeatures};
use crate::error::{NetsError, Result};
use crate::seg::DeepLabConfig;

/// Value of the `version` key that checkpoints and configuration files of this build carry.
pub const CONFIG_VERSION: u32 = 1;

/// The largest network input side (4096: a 4K frame), so that a config cannot ask libtorch
/// for activations no machine holds.
pub const MAX_INPUT_SIDE: usize = 4096;

/// Which network: the task a checkpoint was trained for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Camera-frame surface normals (DeepLabv3+, cosine loss).
    Normals,
    /// Background / occlusion boundary / contact edge (DeepLabv3+, weighted cross-entropy).
    Boundaries,
    /// Background / transparent object, the glass of the frame (DeepLabv3+, weighted
    /// cross-entropy; ClearGrasp's mask network).
    Glass,
    /// The hierarchical AffordanceNet (detection, affordance classes and masks).
    Affordance,
}

impl TaskKind {
    /// The snake_case name used in configs, file names and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Normals => "normals",
            TaskKind::Boundaries => "boundaries",
            TaskKind::Glass => "glass",
            TaskKind::Affordance => "affordance",
        }
    }
}

impl std::fmt::Display for TaskKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Named DeepLabv3+ sizes ([`DeepLabConfig::tiny`], [`DeepLabConfig::small`],
/// [`DeepLabConfig::paper`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeepLabPreset {
    /// Tests and CI.
    Tiny,
    /// ResNet-18 at width 16: the shipped CPU models.
    Small,
    /// ResNet-50, as the paper and ClearGrasp.
    Paper,
}

impl DeepLabPreset {
    /// The configuration of the preset.
    pub fn config(self) -> DeepLabConfig {
        match self {
            DeepLabPreset::Tiny => DeepLabConfig::tiny(),
            DeepLabPreset::Small => DeepLabConfig::small(),
            DeepLabPreset::Paper => DeepLabConfig::paper(),
        }
    }
}

/// A DeepLabv3+ given by preset name or spelt out in full.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DeepLabSpec {
    /// `deeplab = "small"`.
    Preset(DeepLabPreset),
    /// `[model.deeplab]` with every field of [`DeepLabConfig`].
    Custom(DeepLabConfig),
}

impl DeepLabSpec {
    /// The configuration described.
    pub fn resolve(&self) -> DeepLabConfig {
        match self {
            DeepLabSpec::Preset(p) => p.config(),
            DeepLabSpec::Custom(c) => c.clone(),
        }
    }
}

/// Named AffordanceNet sizes ([`AffordanceNetConfig::tiny`], [`AffordanceNetConfig::small`],
/// [`AffordanceNetConfig::paper`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AffordancePreset {
    /// Tests and CI.
    Tiny,
    /// ResNet-18 at width 16 on C3: CPU-trainable.
    Small,
    /// ResNet-50 on C4, as the paper.
    Paper,
}

/// A preset AffordanceNet in one ablation mode (`affordance = { preset = "small", mode =
/// "aff_c_fusion" }`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffordancePresetSpec {
    /// The size.
    pub preset: AffordancePreset,
    /// The ablation variant of the paper's Table I (AFF-C with fusion by default).
    #[serde(default = "default_mode")]
    pub mode: AffordanceMode,
    /// Detection scoring, `"class"` (the preset's, torchvision's) or `"objectness"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<DetectionScore>,
    /// Detections need a score above this (the preset's 0.05 when absent); it also
    /// decides the validation score that picks `best.safetensors`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score_threshold: Option<f32>,
    /// Where the mask head pools from, `"detection"` (the preset's) or `"fpn_c2"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_features: Option<MaskFeatures>,
    /// Channels of the mask head's convolutions (the preset's when absent: small 32, the
    /// paper's 256).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_channels: Option<i64>,
    /// RoIAlign output of the mask head (the preset's when absent: 14).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_pool: Option<i64>,
    /// Convolution + deconvolution stages of the mask head (the preset's when absent: 3);
    /// masks come out `mask_pool · 2^mask_stages` wide.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_stages: Option<i64>,
}

fn default_mode() -> AffordanceMode {
    AffordanceMode::AffCFusion
}

/// An AffordanceNet given by preset or spelt out in full.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AffordanceSpec {
    /// A preset and a mode.
    Preset(AffordancePresetSpec),
    /// `[model.affordance]` with every field of [`AffordanceNetConfig`].
    Custom(Box<AffordanceNetConfig>),
}

impl AffordanceSpec {
    /// The configuration described.
    pub fn resolve(&self) -> AffordanceNetConfig {
        match self {
            AffordanceSpec::Preset(p) => {
                let base = match p.preset {
                    AffordancePreset::Tiny => AffordanceNetConfig::tiny(),
                    AffordancePreset::Small => AffordanceNetConfig::small(),
                    AffordancePreset::Paper => AffordanceNetConfig::paper(),
                };
                let mut config = base.with_mode(p.mode);
                if let Some(score) = p.score {
                    config.detection_score = score;
                }
                if let Some(t) = p.score_threshold {
                    config.score_threshold = t;
                }
                if let Some(m) = p.mask_features {
                    config.mask_features = m;
                }
                if let Some(c) = p.mask_channels {
                    config.heads.mask_channels = c;
                }
                if let Some(pool) = p.mask_pool {
                    config.heads.mask_pool = pool;
                }
                if let Some(stages) = p.mask_stages {
                    config.heads.mask_stages = stages;
                }
                config
            }
            AffordanceSpec::Custom(c) => (**c).clone(),
        }
    }
}

/// `[model]`: the network and the image size it sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// `(width, height)` of the network input. Training samples are resized to it
    /// (RGB with antialiased bilinear filtering, targets nearest-neighbour), and inference
    /// resizes any frame to it and the outputs back.
    pub input_size: [usize; 2],
    /// The DeepLabv3+ of the normals and boundaries tasks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deeplab: Option<DeepLabSpec>,
    /// The hierarchical AffordanceNet of the affordance task.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub affordance: Option<AffordanceSpec>,
    /// Whether the network also reads the frame's raw sensor depth, as
    /// [`DEPTH_INPUT_CHANNELS`] more input channels after the RGB ones
    /// (`crate::infer::depth_to_tensor`; the boundaries and normals tasks): occlusion boundaries
    /// are depth jumps by definition (DESIGN.md, ClearGrasp's labels), and on glass the
    /// sensor's holes and the surfaces it reads behind the glass outline the object.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub depth_input: bool,
}

/// Input channels the raw depth adds ([`ModelConfig::depth_input`]): its validity and its
/// normalised value.
pub const DEPTH_INPUT_CHANNELS: i64 = 2;

impl ModelConfig {
    /// `input_size` as an [`ImageSize`].
    pub fn input_image_size(&self) -> ImageSize {
        ImageSize::new(self.input_size[0], self.input_size[1])
    }

    /// Channels of the network's input: RGB, and the raw depth's where
    /// [`ModelConfig::depth_input`].
    pub fn input_channels(&self) -> i64 {
        3 + if self.depth_input {
            DEPTH_INPUT_CHANNELS
        } else {
            0
        }
    }
}

/// A network resolved for its task: what inference builds (the other task's part cannot be
/// present, nothing is optional).
#[derive(Debug, Clone, PartialEq)]
pub enum Network {
    /// A DeepLabv3+ predicting camera-frame normals.
    Normals(DeepLabConfig),
    /// A DeepLabv3+ predicting background / occlusion / contact classes.
    Boundaries(DeepLabConfig),
    /// A DeepLabv3+ predicting background / transparent object.
    Glass(DeepLabConfig),
    /// The hierarchical AffordanceNet.
    Affordance(Box<AffordanceNetConfig>),
}

impl Network {
    /// The task it serves.
    pub fn task(&self) -> TaskKind {
        match self {
            Network::Normals(_) => TaskKind::Normals,
            Network::Boundaries(_) => TaskKind::Boundaries,
            Network::Glass(_) => TaskKind::Glass,
            Network::Affordance(_) => TaskKind::Affordance,
        }
    }

    /// The DeepLabv3+ of a normals, boundaries or glass network.
    pub fn deeplab(&self) -> Option<&DeepLabConfig> {
        match self {
            Network::Normals(c) | Network::Boundaries(c) | Network::Glass(c) => Some(c),
            Network::Affordance(_) => None,
        }
    }

    /// The AffordanceNet of an affordance network.
    pub fn affordance(&self) -> Option<&AffordanceNetConfig> {
        match self {
            Network::Affordance(c) => Some(c),
            _ => None,
        }
    }

    /// Whether this network is `narrower` with a wider backbone and nothing else changed
    /// but what reads the backbone's width (the AffordanceNet's heads' `in_channels`), of
    /// the same task: its checkpoint then loads with
    /// [`crate::checkpoint::LoadMode::Widen`], which keeps its function. Only the backbone:
    /// its new channels are appended on every axis they widen, and the heads read them
    /// through convolutions and channel-major flattening alone (ASPP's branches, the
    /// decoder's reduction; the RPN, the box and affordance MLPs, the mask head, the mask
    /// FPN), never through a concatenation, which would interleave old and new channels,
    /// nor a transposed convolution, whose weights hold their inputs first. A DeepLabv3+
    /// may also read more input channels (the raw depth, [`ModelConfig::depth_input`]):
    /// only the stem's convolution sees them, and their weights start at zero.
    pub fn widens(&self, narrower: &Network) -> bool {
        if self.task() != narrower.task() {
            return false;
        }
        match (self, narrower) {
            (Network::Affordance(wide), Network::Affordance(narrow)) => {
                let mut same_but_width = narrow.as_ref().clone();
                same_but_width.backbone.width = wide.backbone.width;
                same_but_width.heads.in_channels = wide.heads.in_channels;
                wide.backbone.width > narrow.backbone.width && same_but_width == **wide
            }
            _ => {
                let (Some(wide), Some(narrow)) = (self.deeplab(), narrower.deeplab()) else {
                    return false;
                };
                let mut same_but_width = DeepLabConfig {
                    backbone: narrow.backbone.clone().with_width(wide.backbone.width),
                    ..narrow.clone()
                };
                same_but_width.backbone.in_channels = wide.backbone.in_channels;
                let wider = wide.backbone.width > narrow.backbone.width;
                let more_inputs = wide.backbone.in_channels > narrow.backbone.in_channels;
                wide.backbone.width >= narrow.backbone.width
                    && wide.backbone.in_channels >= narrow.backbone.in_channels
                    && (wider || more_inputs)
                    && same_but_width == *wide
            }
        }
    }
}

impl ModelConfig {
    /// Checks the configuration against `task` and resolves it: the input size within
    /// [16, [`MAX_INPUT_SIDE`]], the task's network present and valid (a DeepLabv3+ reading
    /// RGB, and the raw depth's channels where [`ModelConfig::depth_input`], which only the
    /// boundaries and normals tasks take), the other task's absent. The error is
    /// `(key, reason)`, the key under `model`
    /// (as a configuration file spells it).
    pub fn network(&self, task: TaskKind) -> std::result::Result<Network, (String, String)> {
        let bad = |key: &str, reason: String| Err((key.to_string(), reason));
        let [w, h] = self.input_size;
        if !(16..=MAX_INPUT_SIDE).contains(&w) || !(16..=MAX_INPUT_SIDE).contains(&h) {
            return bad(
                "model.input_size",
                format!("is [{w}, {h}]; width and height must be between 16 and {MAX_INPUT_SIDE}"),
            );
        }
        let (key, present) = match task {
            TaskKind::Normals | TaskKind::Boundaries | TaskKind::Glass => {
                ("model.affordance", self.affordance.is_some())
            }
            TaskKind::Affordance => ("model.deeplab", self.deeplab.is_some()),
        };
        match task {
            TaskKind::Normals | TaskKind::Boundaries | TaskKind::Glass => {
                let Some(spec) = &self.deeplab else {
                    return bad("model.deeplab", format!("is required for task {task}"));
                };
                let mut deeplab = spec.resolve();
                if self.depth_input && task == TaskKind::Glass {
                    return bad(
                        "model.depth_input",
                        "applies to tasks boundaries and normals, not glass".into(),
                    );
                }
                // A preset reads RGB; with the depth it reads its channels too.
                if self.depth_input && deeplab.backbone.in_channels == 3 {
                    deeplab.backbone.in_channels = self.input_channels();
                }
                if let Err(e) = deeplab.validate() {
                    return bad("model.deeplab", e.to_string());
                }
                if deeplab.backbone.in_channels != self.input_channels() {
                    let reads = if self.depth_input {
                        "RGB and the raw depth"
                    } else {
                        "RGB images"
                    };
                    return bad(
                        "model.deeplab.backbone.in_channels",
                        format!(
                            "is {}; the network reads {reads} ({} channels)",
                            deeplab.backbone.in_channels,
                            self.input_channels()
                        ),
                    );
                }
                if present {
                    return bad(key, format!("does not apply to task {task}"));
                }
                Ok(match task {
                    TaskKind::Normals => Network::Normals(deeplab),
                    TaskKind::Boundaries => Network::Boundaries(deeplab),
                    _ => Network::Glass(deeplab),
                })
            }
            TaskKind::Affordance => {
                let Some(spec) = &self.affordance else {
                    return bad("model.affordance", "is required for task affordance".into());
                };
                let net = spec.resolve();
                if let Err(e) = net.validate() {
                    return bad("model.affordance", e.to_string());
                }
                if self.depth_input {
                    return bad(
                        "model.depth_input",
                        "does not apply to task affordance".into(),
                    );
                }
                if present {
                    return bad(key, format!("does not apply to task {task}"));
                }
                Ok(Network::Affordance(Box::new(net)))
            }
        }
    }

    /// The same configuration with presets replaced by their full configuration: what
    /// checkpoints embed, so that a later change of a preset cannot change a saved network.
    pub fn resolved(mut self) -> Self {
        if let Some(spec) = &self.deeplab {
            self.deeplab = Some(DeepLabSpec::Custom(spec.resolve()));
        }
        if let Some(spec) = &self.affordance {
            self.affordance = Some(AffordanceSpec::Custom(Box::new(spec.resolve())));
        }
        self
    }
}

/// The model part of the configuration a checkpoint embeds (the training configuration's
/// other keys are not read: inference needs none of them).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EmbeddedModel {
    /// Format version, [`CONFIG_VERSION`].
    pub version: u32,
    /// The task the network was trained for.
    pub task: TaskKind,
    /// The network.
    pub model: ModelConfig,
}

/// A checkpoint's network, checked: `expected` is its task, its version is this build's,
/// its model configuration valid. Returns the model configuration and the resolved network.
pub fn checkpoint_network(ckpt: &Checkpoint, expected: TaskKind) -> Result<(ModelConfig, Network)> {
    let shown = ckpt.path().to_string();
    let bad = |reason: String| NetsError::CheckpointConfig {
        path: shown.clone(),
        reason,
    };
    let embedded: EmbeddedModel = ckpt.config().map_err(|e| match e {
        NetsError::CheckpointConfig { reason, .. } => {
            bad(format!("not an a4t training checkpoint ({reason})"))
        }
        other => other,
    })?;
    if embedded.task != expected {
        return Err(bad(format!(
            "is a checkpoint of task `{}`, expected `{expected}`",
            embedded.task
        )));
    }
    if embedded.version != CONFIG_VERSION {
        return Err(bad(format!(
            "embedded configuration: `version` is {}, this build reads version {CONFIG_VERSION}",
            embedded.version
        )));
    }
    let network = embedded
        .model
        .network(expected)
        .map_err(|(key, reason)| bad(format!("embedded configuration: `{key}` {reason}")))?;
    Ok((embedded.model, network))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(json: &str) -> ModelConfig {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn test_network_resolves_presets_per_task() {
        let m = model(r#"{"input_size": [64, 48], "deeplab": "tiny"}"#);
        assert_eq!(
            m.network(TaskKind::Normals),
            Ok(Network::Normals(DeepLabConfig::tiny()))
        );
        assert_eq!(
            m.network(TaskKind::Boundaries).map(|n| n.task()),
            Ok(TaskKind::Boundaries)
        );
        assert_eq!(
            m.network(TaskKind::Glass),
            Ok(Network::Glass(DeepLabConfig::tiny()))
        );
        let a = model(
            r#"{"input_size": [64, 48], "affordance": {"preset": "tiny", "mode": "aff_c_loss"}}"#,
        );
        let net = a.network(TaskKind::Affordance).unwrap();
        assert_eq!(
            net.affordance(),
            Some(&AffordanceNetConfig::tiny().with_mode(AffordanceMode::AffCLoss))
        );
        assert_eq!(net.deeplab(), None);
        // Resolving spells the presets out and describes the same network.
        let r = a.clone().resolved();
        assert!(matches!(r.affordance, Some(AffordanceSpec::Custom(_))));
        assert_eq!(r.network(TaskKind::Affordance), Ok(net));
    }

    #[test]
    fn test_network_names_the_key_that_does_not_fit_the_task() {
        let key = |json: &str, task| model(json).network(task).unwrap_err().0;
        let both =
            r#"{"input_size": [64, 48], "deeplab": "tiny", "affordance": {"preset": "tiny"}}"#;
        assert_eq!(key(both, TaskKind::Normals), "model.affordance");
        assert_eq!(key(both, TaskKind::Affordance), "model.deeplab");
        let seg = r#"{"input_size": [64, 48], "deeplab": "tiny"}"#;
        assert_eq!(key(seg, TaskKind::Affordance), "model.affordance");
        let small = r#"{"input_size": [8, 48], "deeplab": "tiny"}"#;
        assert_eq!(key(small, TaskKind::Normals), "model.input_size");
    }

    #[test]
    fn test_depth_input_adds_two_channels_to_boundaries_and_normals() {
        let rgb = model(r#"{"input_size": [64, 48], "deeplab": "tiny"}"#);
        let depth = model(r#"{"input_size": [64, 48], "deeplab": "tiny", "depth_input": true}"#);
        assert_eq!((rgb.input_channels(), depth.input_channels()), (3, 5));
        let wide = depth.network(TaskKind::Boundaries).unwrap();
        let narrow = rgb.network(TaskKind::Boundaries).unwrap();
        assert_eq!(wide.deeplab().unwrap().backbone.in_channels, 5);
        // The RGB file widens into the depth network (the stem's new inputs), not back.
        assert!(wide.widens(&narrow) && !narrow.widens(&wide));
        assert!(!wide.widens(&wide));
        // Resolved (presets spelt out, as checkpoints embed it), the same network.
        assert_eq!(
            depth.clone().resolved().network(TaskKind::Boundaries),
            Ok(wide)
        );
        assert_eq!(
            depth.network(TaskKind::Glass).unwrap_err().0,
            "model.depth_input"
        );
        let normals = depth.network(TaskKind::Normals).unwrap();
        assert_eq!(normals.deeplab().unwrap().backbone.in_channels, 5);
        let det = model(
            r#"{"input_size": [64, 48], "affordance": {"preset": "tiny"}, "depth_input": true}"#,
        );
        assert_eq!(
            det.network(TaskKind::Affordance).unwrap_err().0,
            "model.depth_input"
        );
        // Another channel count than RGB + depth's two is refused, naming the key.
        let mut four = DeepLabConfig::tiny();
        four.backbone.in_channels = 4;
        let odd = ModelConfig {
            deeplab: Some(DeepLabSpec::Custom(four)),
            ..depth.clone()
        };
        let (key, reason) = odd.network(TaskKind::Boundaries).unwrap_err();
        assert_eq!(key, "model.deeplab.backbone.in_channels");
        assert!(reason.contains("5 channels"), "{reason}");
        // An RGB configuration serialises as before (no `depth_input` key).
        assert!(!serde_json::to_string(&rgb).unwrap().contains("depth_input"));
    }
}
