//! DeepLabv3+ (Chen, Zhu, Papandreou, Schroff, Adam, "Encoder-Decoder with Atrous Separable
//! Convolution for Semantic Image Segmentation", ECCV 2018, arXiv:1802.02611), with a ResNet
//! atrous backbone (Section 3.1; the Xception variant is not ported).
//!
//! - Encoder: a dilated ResNet at output stride 16 (or 8), then ASPP (DeepLabv3, Chen et al.
//!   2017, arXiv:1706.05587, Section 3.3): a 1x1 branch, three 3x3 atrous branches (rates 6,
//!   12, 18 at output stride 16, doubled at 8), image-level pooling (global average, 1x1, BN,
//!   ReLU, upsampled), concatenated and projected by a 1x1 conv with BN, ReLU and dropout, as
//!   torchvision's `models/segmentation/deeplabv3.py` `ASPP`.
//! - Decoder (DeepLabv3+ Section 3.1, Fig. 2): the low-level C2 features (stride 4) reduced
//!   to 48 channels by 1x1 conv+BN+ReLU, the encoder output bilinearly upsampled to C2's size,
//!   concatenated, two 3x3 conv+BN+ReLU of 256 channels, a 1x1 classifier, then bilinear
//!   upsampling to the input size (`align_corners=False`, as torchvision).
//!
//! Variables: `backbone.*` (torchvision ResNet names), `aspp.branches.{i}`, `aspp.pool`,
//! `aspp.project`, `decoder.reduce`, `decoder.fuse.{0,1}` (each `conv`, `bn`) and
//! `classifier`.

use serde::{Deserialize, Serialize};
use tch::Tensor;
use tch::nn::{self, Module, ModuleT};

/// The most channels of any head layer (libtorch aborts on an allocation it cannot make).
pub const MAX_CHANNELS: i64 = 4096;

use crate::backbone::{ResNet, ResNetConfig};
use crate::error::{NetsError, Result};
use crate::layers::{ConvBnRelu, ConvSpec, conv2d};

/// The architecture of a DeepLabv3+ network (the output channels are the model's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeepLabConfig {
    /// The backbone; its `replace_stride_with_dilation` and `num_classes` are set from
    /// `output_stride` (no classifier).
    pub backbone: ResNetConfig,
    /// Encoder output stride: 16 (the paper's training setting) or 8.
    pub output_stride: i64,
    /// Atrous rates of ASPP's 3x3 branches (6, 12, 18 at output stride 16).
    pub aspp_rates: Vec<i64>,
    /// Channels of every ASPP branch and of its projection (256 in the paper).
    pub aspp_channels: i64,
    /// Dropout after the ASPP projection (0.5 in torchvision).
    pub aspp_dropout: f64,
    /// Channels the low-level C2 features are reduced to (48 in the paper).
    pub low_level_channels: i64,
    /// Channels of the decoder's two 3x3 convolutions (256 in the paper).
    pub decoder_channels: i64,
}

impl DeepLabConfig {
    /// The paper's configuration on ResNet-50 at output stride 16.
    pub fn paper() -> Self {
        Self {
            backbone: ResNetConfig::resnet50(),
            output_stride: 16,
            aspp_rates: vec![6, 12, 18],
            aspp_channels: 256,
            aspp_dropout: 0.5,
            low_level_channels: 48,
            decoder_channels: 256,
        }
    }

    /// A CPU-trainable variant: ResNet-18 at width 16, 64-channel ASPP and decoder.
    pub fn small() -> Self {
        Self {
            backbone: ResNetConfig::resnet18_w16(),
            aspp_channels: 64,
            low_level_channels: 16,
            decoder_channels: 64,
            ..Self::paper()
        }
    }

    /// The smallest variant (tests and CI): the tiny ResNet, 16-channel heads, no dropout.
    pub fn tiny() -> Self {
        Self {
            backbone: ResNetConfig::tiny(),
            aspp_channels: 16,
            aspp_dropout: 0.0,
            low_level_channels: 8,
            decoder_channels: 16,
            ..Self::paper()
        }
    }

    /// Checks the values that cannot build a network.
    pub fn validate(&self) -> Result<()> {
        let invalid = |field: &str, reason: String| {
            Err(NetsError::InvalidConfig {
                field: format!("deeplab.{field}"),
                reason,
            })
        };
        if self.aspp_rates.is_empty() || self.aspp_rates.iter().any(|&r| !(1..=256).contains(&r)) {
            return invalid(
                "aspp_rates",
                format!(
                    "{:?} must be non-empty and between 1 and 256",
                    self.aspp_rates
                ),
            );
        }
        for (field, v) in [
            ("aspp_channels", self.aspp_channels),
            ("low_level_channels", self.low_level_channels),
            ("decoder_channels", self.decoder_channels),
        ] {
            if !(1..=MAX_CHANNELS).contains(&v) {
                return invalid(field, format!("{v} must be between 1 and {MAX_CHANNELS}"));
            }
        }
        if !(0.0..1.0).contains(&self.aspp_dropout) {
            return invalid(
                "aspp_dropout",
                format!("{} is not in [0, 1)", self.aspp_dropout),
            );
        }
        self.backbone_config()?.validate()
    }

    /// The backbone configuration actually built: dilated to `output_stride`, no classifier.
    pub fn backbone_config(&self) -> Result<ResNetConfig> {
        let config = ResNetConfig {
            num_classes: None,
            ..self.backbone.clone()
        };
        config.with_output_stride(self.output_stride)
    }
}

/// Atrous spatial pyramid pooling (DeepLabv3 Section 3.3).
#[derive(Debug)]
struct Aspp {
    branches: Vec<ConvBnRelu>,
    pool: ConvBnRelu,
    project: ConvBnRelu,
    dropout: f64,
}

impl Aspp {
    fn new(p: nn::Path, in_channels: i64, config: &DeepLabConfig) -> Self {
        let c = config.aspp_channels;
        let b = &p / "branches";
        let mut branches = vec![ConvBnRelu::new(&b / 0, ConvSpec::new(in_channels, c, 1))];
        for (i, &rate) in config.aspp_rates.iter().enumerate() {
            branches.push(ConvBnRelu::new(
                &b / (i + 1),
                ConvSpec::new(in_channels, c, 3).dilation(rate),
            ));
        }
        let n = branches.len() as i64 + 1;
        Self {
            branches,
            pool: ConvBnRelu::new(&p / "pool", ConvSpec::new(in_channels, c, 1)),
            project: ConvBnRelu::new(&p / "project", ConvSpec::new(n * c, c, 1)),
            dropout: config.aspp_dropout,
        }
    }

    /// Folds every batch norm into its convolution, for inference.
    fn fold_batch_norms(&mut self) {
        for unit in self.branches.iter_mut() {
            unit.fold_batch_norm();
        }
        self.pool.fold_batch_norm();
        self.project.fold_batch_norm();
    }
}

impl ModuleT for Aspp {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        let size = xs.size();
        let mut outs: Vec<Tensor> = self
            .branches
            .iter()
            .map(|b| b.forward_t(xs, train))
            .collect();
        // Image-level features; bilinear upsampling of a 1x1 map is a broadcast.
        let pooled = self.pool.forward_t(&xs.adaptive_avg_pool2d([1, 1]), train); // [N, c, 1, 1]
        outs.push(pooled.expand([size[0], -1, size[2], size[3]], false));
        let ys = self.project.forward_t(&Tensor::cat(&outs, 1), train);
        ys.dropout(self.dropout, train)
    }
}

/// DeepLabv3+ with `out_channels` outputs at the input resolution. See the module docs.
#[derive(Debug)]
pub struct DeepLabV3Plus {
    config: DeepLabConfig,
    backbone: ResNet,
    aspp: Aspp,
    reduce: ConvBnRelu,
    fuse: [ConvBnRelu; 2],
    classifier: nn::Conv2D,
    out_channels: i64,
}

impl DeepLabV3Plus {
    /// Builds the network under `path` with `out_channels` output maps.
    pub fn new(path: nn::Path, config: &DeepLabConfig, out_channels: i64) -> Result<Self> {
        config.validate()?;
        if out_channels < 1 {
            return Err(NetsError::InvalidConfig {
                field: "out_channels".into(),
                reason: format!("{out_channels} must be at least 1"),
            });
        }
        let backbone_config = config.backbone_config()?;
        let [c2, _, _, c5] = backbone_config.feature_specs();
        let backbone = ResNet::new(&path / "backbone", &backbone_config)?;
        let aspp = Aspp::new(&path / "aspp", c5.channels, config);
        let d = &path / "decoder";
        let reduce = ConvBnRelu::new(
            &d / "reduce",
            ConvSpec::new(c2.channels, config.low_level_channels, 1),
        );
        let fuse_in = config.aspp_channels + config.low_level_channels;
        let f = &d / "fuse";
        let fuse = [
            ConvBnRelu::new(&f / 0, ConvSpec::new(fuse_in, config.decoder_channels, 3)),
            ConvBnRelu::new(
                &f / 1,
                ConvSpec::new(config.decoder_channels, config.decoder_channels, 3),
            ),
        ];
        let classifier = conv2d(
            &path / "classifier",
            ConvSpec::new(config.decoder_channels, out_channels, 1).with_bias(),
        );
        Ok(Self {
            config: config.clone(),
            backbone,
            aspp,
            reduce,
            fuse,
            classifier,
            out_channels,
        })
    }

    /// The configuration the network was built from.
    pub fn config(&self) -> &DeepLabConfig {
        &self.config
    }

    /// Output channels.
    pub fn out_channels(&self) -> i64 {
        self.out_channels
    }

    /// Folds every batch norm (backbone, ASPP, decoder) into the convolution before it, for
    /// inference ([`crate::backbone::ResNet::fold_batch_norms`]); do not train after it.
    pub fn fold_batch_norms(&mut self) {
        self.backbone.fold_batch_norms();
        self.aspp.fold_batch_norms();
        self.reduce.fold_batch_norm();
        for unit in self.fuse.iter_mut() {
            unit.fold_batch_norm();
        }
    }

    /// Raw outputs (logits) at the input resolution.
    ///
    /// # Shapes
    /// `image` `[N, 3, H, W]` → `[N, out_channels, H, W]`. In training N must be ≥ 2: the
    /// image-pooling branch normalises one value per channel and image.
    pub fn forward_t(&self, image: &Tensor, train: bool) -> Result<Tensor> {
        let [n, _, h, w] = self.backbone.check_input(image)?;
        if train && n < 2 {
            return Err(NetsError::InputShape {
                name: "image".into(),
                expected: format!(
                    "[N >= 2, {}, H, W] in training (batch norm of ASPP's image pooling)",
                    self.config.backbone.in_channels
                ),
                actual: image.size(),
            });
        }
        let features = self.backbone.forward_features(image, train)?;
        let encoded = self.aspp.forward_t(&features.c5, train); // [N, aspp, H/os, W/os]
        let low = self.reduce.forward_t(&features.c2, train); // [N, low, H/4, W/4]
        let low_size = low.size();
        let up = encoded.upsample_bilinear2d([low_size[2], low_size[3]], false, None, None);
        let mut ys = Tensor::cat(&[up, low], 1); // [N, aspp + low, H/4, W/4]
        for conv in &self.fuse {
            ys = conv.forward_t(&ys, train); // [N, decoder, H/4, W/4]
        }
        let logits = self.classifier.forward(&ys); // [N, out, H/4, W/4]
        Ok(logits.upsample_bilinear2d([h, w], false, None, None)) // [N, out, H, W]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn test_output_has_input_resolution() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = DeepLabV3Plus::new(vs.root(), &DeepLabConfig::tiny(), 5).unwrap();
        for (h, w) in [(40, 56), (33, 47)] {
            let image = Tensor::rand([2, 3, h, w], (Kind::Float, Device::Cpu));
            assert_eq!(net.forward_t(&image, true).unwrap().size(), [2, 5, h, w]);
            let one = Tensor::rand([1, 3, h, w], (Kind::Float, Device::Cpu));
            assert_eq!(net.forward_t(&one, false).unwrap().size(), [1, 5, h, w]);
        }
    }

    /// Folding every batch norm (backbone, ASPP with its image pooling, decoder) leaves the
    /// eval-mode output unchanged, and the var store keeps the trained values.
    #[test]
    fn test_folded_batch_norms_keep_eval_outputs() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let mut net = DeepLabV3Plus::new(vs.root(), &DeepLabConfig::tiny(), 3).unwrap();
        // Non-trivial statistics and affine parameters: a few training passes move the
        // running means and variances, then γ and β are drawn away from 1 and 0.
        for _ in 0..3 {
            let batch = Tensor::rand([2, 3, 40, 56], (Kind::Float, Device::Cpu)) * 2.0;
            let _ = net.forward_t(&batch, true).unwrap();
        }
        tch::no_grad(|| {
            // 1-D weights and biases: the batch norms' γ and β (and the classifier's bias).
            for (name, mut var) in vs.variables() {
                if var.dim() == 1 && name.ends_with("weight") {
                    let _ = var.uniform_(0.5, 1.5);
                } else if var.dim() == 1 && name.ends_with("bias") {
                    let _ = var.uniform_(-0.3, 0.3);
                }
            }
        });
        let image = Tensor::rand([1, 3, 40, 56], (Kind::Float, Device::Cpu));
        let stored = vs.variables()["backbone.conv1.weight"].copy();
        let want = tch::no_grad(|| net.forward_t(&image, false)).unwrap();
        net.fold_batch_norms();
        let got = tch::no_grad(|| net.forward_t(&image, false)).unwrap();
        let scale = want.abs().max().double_value(&[]);
        let err = (&got - &want).abs().max().double_value(&[]);
        assert!(scale > 1e-3, "degenerate output {scale}");
        assert!(
            err < 1e-5 * scale.max(1.0),
            "max abs error {err} (outputs up to {scale})"
        );
        let after = &vs.variables()["backbone.conv1.weight"];
        assert!(after.equal(&stored), "the var store's weights changed");
    }

    #[test]
    fn test_variable_names_and_decoder_widths() {
        let vs = nn::VarStore::new(Device::Cpu);
        let config = DeepLabConfig::tiny();
        DeepLabV3Plus::new(vs.root(), &config, 3).unwrap();
        let vars = vs.variables();
        let shape = |name: &str| {
            vars.get(name)
                .map(|t| t.size())
                .unwrap_or_else(|| panic!("{name}"))
        };
        // Tiny backbone: C2 has 8 channels, C5 64.
        assert_eq!(shape("backbone.conv1.weight"), [8, 3, 7, 7]);
        assert_eq!(shape("aspp.branches.0.conv.weight"), [16, 64, 1, 1]);
        assert_eq!(shape("aspp.branches.3.conv.weight"), [16, 64, 3, 3]);
        assert_eq!(shape("aspp.pool.conv.weight"), [16, 64, 1, 1]);
        assert_eq!(shape("aspp.project.conv.weight"), [16, 5 * 16, 1, 1]);
        assert_eq!(shape("decoder.reduce.conv.weight"), [8, 8, 1, 1]);
        assert_eq!(shape("decoder.fuse.0.conv.weight"), [16, 16 + 8, 3, 3]);
        assert_eq!(shape("decoder.fuse.1.bn.running_var"), [16]);
        assert_eq!(shape("classifier.weight"), [3, 16, 1, 1]);
        assert_eq!(shape("classifier.bias"), [3]);
        assert!(!vars.keys().any(|k| k.starts_with("backbone.fc")));
    }

    #[test]
    fn test_training_batch_of_one_is_a_clear_error() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = DeepLabV3Plus::new(vs.root(), &DeepLabConfig::tiny(), 3).unwrap();
        let one = Tensor::rand([1, 3, 32, 32], (Kind::Float, Device::Cpu));
        let msg = net.forward_t(&one, true).unwrap_err().to_string();
        assert!(msg.contains("N >= 2"), "{msg}");
        let gray = Tensor::rand([2, 1, 32, 32], (Kind::Float, Device::Cpu));
        assert!(matches!(
            net.forward_t(&gray, false),
            Err(NetsError::InputShape { .. })
        ));
    }

    #[test]
    fn test_invalid_configs_are_rejected() {
        let vs = nn::VarStore::new(Device::Cpu);
        for config in [
            DeepLabConfig {
                output_stride: 12,
                ..DeepLabConfig::tiny()
            },
            DeepLabConfig {
                aspp_rates: vec![],
                ..DeepLabConfig::tiny()
            },
            DeepLabConfig {
                aspp_dropout: 1.0,
                ..DeepLabConfig::tiny()
            },
        ] {
            assert!(matches!(
                DeepLabV3Plus::new(vs.root(), &config, 3),
                Err(NetsError::InvalidConfig { .. })
            ));
        }
        // The paper's configuration round-trips through serde.
        let json = serde_json::to_string(&DeepLabConfig::paper()).unwrap();
        assert_eq!(
            serde_json::from_str::<DeepLabConfig>(&json).unwrap(),
            DeepLabConfig::paper()
        );
    }
}
