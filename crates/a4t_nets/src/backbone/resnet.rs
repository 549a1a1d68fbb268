//! ResNet (He, Zhang, Ren, Sun, "Deep Residual Learning for Image Recognition", CVPR 2016,
//! arXiv:1512.03385), ported from torchvision 0.26 `torchvision/models/resnet.py` with its
//! layout and parameter names (`conv1`, `bn1`, `layer1.0.conv1`, `layer1.0.downsample.0`,
//! `fc`), so that torchvision weights converted to safetensors load without renaming.
//!
//! As in torchvision ("ResNet v1.5"), a Bottleneck puts its stride on the 3x3 convolution,
//! and `replace_stride_with_dilation` turns the stride of layer2..layer4 into dilation
//! (DeepLab's atrous backbone, Chen et al. 2017, arXiv:1706.05587): the first block of a
//! dilated stage keeps the previous dilation, the following ones use the new one.
//! Extensions over torchvision, for small CPU models: a base `width` other than 64 and
//! dilation in BasicBlocks (torchvision refuses dilation > 1 there).
//!
//! The forward pass returns the four stage outputs C2–C5 ([`ResNetFeatures`]) rather than an
//! opaque module, so DeepLabv3+ and the detector can tap them; the classifier is optional.

/// The widest ResNet this crate builds: C5 then has 8 × 512 = 4096 channels (ResNet-18
/// has width 64).
pub const MAX_WIDTH: i64 = 512;
/// The most residual blocks per stage (ResNet-152 has 36).
pub const MAX_STAGE_BLOCKS: usize = 64;
/// The most input channels.
pub const MAX_IN_CHANNELS: i64 = 64;

use serde::{Deserialize, Serialize};
use tch::Tensor;
use tch::nn::{self, Module, ModuleT};

use crate::error::{NetsError, Result};
use crate::layers::{BatchNorm2d, ConvSpec, conv2d, fold_batch_norm, nchw};

/// The residual block type of a ResNet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlockKind {
    /// Two 3x3 convolutions (ResNet-18/34), expansion 1.
    Basic,
    /// 1x1, 3x3, 1x1 convolutions (ResNet-50/101/152), expansion 4.
    Bottleneck,
}

impl BlockKind {
    /// Output channels of a block over its `planes` (torchvision's `expansion`).
    pub fn expansion(self) -> i64 {
        match self {
            BlockKind::Basic => 1,
            BlockKind::Bottleneck => 4,
        }
    }
}

/// One row of the ResNet table (He et al. 2016, Table 1) plus the knobs a4t needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResNetConfig {
    /// Blocks in layer1..layer4 (`[2, 2, 2, 2]` for ResNet-18, `[3, 4, 6, 3]` for ResNet-50).
    pub stage_blocks: [usize; 4],
    /// Residual block type.
    pub block: BlockKind,
    /// Channels of the stem and planes of layer1; later stages double it (64 in the paper;
    /// smaller values give CPU-trainable variants).
    pub width: i64,
    /// Input image channels.
    pub in_channels: i64,
    /// Replace the stride of layer2, layer3, layer4 by dilation (torchvision's argument).
    pub replace_stride_with_dilation: [bool; 3],
    /// Classes of the `fc` classifier after global average pooling; `None` for a backbone.
    pub num_classes: Option<i64>,
}

impl ResNetConfig {
    /// ResNet-18 as in torchvision, without classifier.
    pub fn resnet18() -> Self {
        Self {
            stage_blocks: [2, 2, 2, 2],
            block: BlockKind::Basic,
            width: 64,
            in_channels: 3,
            replace_stride_with_dilation: [false; 3],
            num_classes: None,
        }
    }

    /// ResNet-34 as in torchvision, without classifier.
    pub fn resnet34() -> Self {
        Self {
            stage_blocks: [3, 4, 6, 3],
            ..Self::resnet18()
        }
    }

    /// ResNet-50 as in torchvision, without classifier.
    pub fn resnet50() -> Self {
        Self {
            stage_blocks: [3, 4, 6, 3],
            block: BlockKind::Bottleneck,
            ..Self::resnet18()
        }
    }

    /// A ResNet-18 layout at a quarter of the width (16 base channels), trainable on a CPU.
    pub fn resnet18_w16() -> Self {
        Self::resnet18().with_width(16)
    }

    /// The smallest useful variant: one BasicBlock per stage, 8 base channels (tests, CI).
    pub fn tiny() -> Self {
        Self {
            stage_blocks: [1, 1, 1, 1],
            ..Self::resnet18()
        }
        .with_width(8)
    }

    /// The same network with another base width.
    pub fn with_width(self, width: i64) -> Self {
        Self { width, ..self }
    }

    /// The same network with an ImageNet-style classifier over `num_classes`.
    pub fn with_classifier(self, num_classes: i64) -> Self {
        Self {
            num_classes: Some(num_classes),
            ..self
        }
    }

    /// The same network dilated to an output stride of 8, 16 or 32 (DeepLab uses 16 or 8).
    pub fn with_output_stride(self, output_stride: i64) -> Result<Self> {
        let replace_stride_with_dilation = match output_stride {
            8 => [false, true, true],
            16 => [false, false, true],
            32 => [false, false, false],
            _ => {
                return Err(NetsError::InvalidConfig {
                    field: "output_stride".into(),
                    reason: format!("{output_stride} is not one of 8, 16, 32"),
                });
            }
        };
        Ok(Self {
            replace_stride_with_dilation,
            ..self
        })
    }

    /// Checks the values that cannot build a network, or would ask libtorch for more
    /// memory than any machine has.
    pub fn validate(&self) -> Result<()> {
        let invalid = |field: &str, reason: String| {
            Err(NetsError::InvalidConfig {
                field: format!("resnet.{field}"),
                reason,
            })
        };
        if self.stage_blocks.contains(&0) {
            return invalid(
                "stage_blocks",
                format!("{:?} has an empty stage", self.stage_blocks),
            );
        }
        // Upper bounds: libtorch aborts on an allocation it cannot make, so a config (or a
        // checkpoint's embedded one) asking for an absurd network must fail here.
        if let Some(&b) = self.stage_blocks.iter().find(|&&b| b > MAX_STAGE_BLOCKS) {
            return invalid(
                "stage_blocks",
                format!("{b} blocks in a stage; at most {MAX_STAGE_BLOCKS}"),
            );
        }
        if !(1..=MAX_WIDTH).contains(&self.width) {
            return invalid(
                "width",
                format!("{} must be between 1 and {MAX_WIDTH}", self.width),
            );
        }
        if !(1..=MAX_IN_CHANNELS).contains(&self.in_channels) {
            return invalid(
                "in_channels",
                format!(
                    "{} must be between 1 and {MAX_IN_CHANNELS}",
                    self.in_channels
                ),
            );
        }
        if let Some(n) = self.num_classes.filter(|&n| n < 1) {
            return invalid("num_classes", format!("{n} must be at least 1"));
        }
        Ok(())
    }

    /// Channels and stride of C2..C5.
    pub fn feature_specs(&self) -> [FeatureSpec; 4] {
        let mut stride = 4;
        let mut specs = [FeatureSpec {
            channels: 0,
            stride: 0,
        }; 4];
        for (i, spec) in specs.iter_mut().enumerate() {
            if i > 0 && !self.replace_stride_with_dilation[i - 1] {
                stride *= 2;
            }
            *spec = FeatureSpec {
                channels: self.width * (1 << i) * self.block.expansion(),
                stride,
            };
        }
        specs
    }
}

/// Channels and stride (input pixels per feature pixel) of a feature map, as detectron2's
/// `ShapeSpec`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeatureSpec {
    /// Channels.
    pub channels: i64,
    /// Stride relative to the input image.
    pub stride: i64,
}

/// The outputs of layer1..layer4.
#[derive(Debug)]
pub struct ResNetFeatures {
    /// layer1 output, stride 4: `[N, width·e, H/4, W/4]` (e = block expansion).
    pub c2: Tensor,
    /// layer2 output, stride 8: `[N, 2·width·e, H/8, W/8]`.
    pub c3: Tensor,
    /// layer3 output, stride 16 (8 when dilated).
    pub c4: Tensor,
    /// layer4 output, stride 32 (16 or 8 when dilated).
    pub c5: Tensor,
}

/// torchvision's `downsample` branch: `0` a strided 1x1 convolution, `1` a batch norm.
#[derive(Debug)]
struct Downsample {
    conv: nn::Conv2D,
    bn: BatchNorm2d,
}

/// One residual block; `conv3`/`bn3` exist for Bottlenecks only.
#[derive(Debug)]
struct Block {
    conv1: nn::Conv2D,
    bn1: BatchNorm2d,
    conv2: nn::Conv2D,
    bn2: BatchNorm2d,
    conv3: Option<(nn::Conv2D, BatchNorm2d)>,
    downsample: Option<Downsample>,
}

/// Arguments of one block, as torchvision's block constructors.
#[derive(Debug, Clone, Copy)]
struct BlockSpec {
    kind: BlockKind,
    in_channels: i64,
    planes: i64,
    stride: i64,
    dilation: i64,
    downsample: bool,
}

impl Block {
    fn new(p: nn::Path, s: BlockSpec) -> Self {
        let out = s.planes * s.kind.expansion();
        let (conv1, conv2, conv3) = match s.kind {
            // BasicBlock: conv3x3(inplanes, planes, stride), conv3x3(planes, planes).
            BlockKind::Basic => (
                ConvSpec::new(s.in_channels, s.planes, 3)
                    .stride(s.stride)
                    .dilation(s.dilation),
                ConvSpec::new(s.planes, s.planes, 3).dilation(s.dilation),
                None,
            ),
            // Bottleneck (v1.5): conv1x1(inplanes, width), conv3x3(width, width, stride,
            // dilation), conv1x1(width, planes * 4), with width = planes (groups 1, base 64).
            BlockKind::Bottleneck => (
                ConvSpec::new(s.in_channels, s.planes, 1),
                ConvSpec::new(s.planes, s.planes, 3)
                    .stride(s.stride)
                    .dilation(s.dilation),
                Some(ConvSpec::new(s.planes, out, 1)),
            ),
        };
        Self {
            conv1: conv2d(&p / "conv1", conv1),
            bn1: BatchNorm2d::new(&p / "bn1", conv1.out_channels),
            conv2: conv2d(&p / "conv2", conv2),
            bn2: BatchNorm2d::new(&p / "bn2", conv2.out_channels),
            conv3: conv3.map(|c| (conv2d(&p / "conv3", c), BatchNorm2d::new(&p / "bn3", out))),
            downsample: s.downsample.then(|| {
                let d = &p / "downsample";
                Downsample {
                    conv: conv2d(
                        &d / "0",
                        ConvSpec::new(s.in_channels, out, 1).stride(s.stride),
                    ),
                    bn: BatchNorm2d::new(&d / "1", out),
                }
            }),
        }
    }

    /// Folds every batch norm into its convolution, for inference ([`fold_batch_norm`]).
    fn fold_batch_norms(&mut self) {
        fold_batch_norm(&mut self.conv1, &mut self.bn1);
        fold_batch_norm(&mut self.conv2, &mut self.bn2);
        if let Some((conv3, bn3)) = &mut self.conv3 {
            fold_batch_norm(conv3, bn3);
        }
        if let Some(d) = &mut self.downsample {
            fold_batch_norm(&mut d.conv, &mut d.bn);
        }
    }
}

impl ModuleT for Block {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        // In-place ReLUs and residual sum, as torchvision (`ReLU(inplace=True)`, `out += identity`).
        let mut ys = self.bn1.forward_t(&self.conv1.forward(xs), train);
        let _ = ys.relu_();
        ys = self.bn2.forward_t(&self.conv2.forward(&ys), train);
        if let Some((conv3, bn3)) = &self.conv3 {
            let _ = ys.relu_();
            ys = bn3.forward_t(&conv3.forward(&ys), train);
        }
        match &self.downsample {
            Some(d) => ys += d.bn.forward_t(&d.conv.forward(xs), train),
            None => ys += xs,
        };
        let _ = ys.relu_();
        ys
    }
}

/// A ResNet backbone (optionally with its classifier). See the module docs.
#[derive(Debug)]
pub struct ResNet {
    config: ResNetConfig,
    conv1: nn::Conv2D,
    bn1: BatchNorm2d,
    layers: [Vec<Block>; 4],
    fc: Option<nn::Linear>,
}

impl ResNet {
    /// Builds the network with its variables under `path` (use the var store's root for
    /// torchvision names).
    pub fn new(path: nn::Path, config: &ResNetConfig) -> Result<Self> {
        config.validate()?;
        let conv1 = conv2d(
            &path / "conv1",
            ConvSpec::new(config.in_channels, config.width, 7).stride(2),
        );
        let bn1 = BatchNorm2d::new(&path / "bn1", config.width);
        // torchvision's `_make_layer`, with its running `inplanes` and `dilation`.
        let mut in_channels = config.width;
        let mut dilation = 1;
        let layers = std::array::from_fn(|i| {
            let planes = config.width << i;
            let mut stride = if i == 0 { 1 } else { 2 };
            let previous_dilation = dilation;
            if i > 0 && config.replace_stride_with_dilation[i - 1] {
                dilation *= stride;
                stride = 1;
            }
            let out = planes * config.block.expansion();
            let layer = &path / format!("layer{}", i + 1);
            let blocks = (0..config.stage_blocks[i])
                .map(|b| {
                    let spec = if b == 0 {
                        BlockSpec {
                            kind: config.block,
                            in_channels,
                            planes,
                            stride,
                            dilation: previous_dilation,
                            downsample: stride != 1 || in_channels != out,
                        }
                    } else {
                        BlockSpec {
                            kind: config.block,
                            in_channels: out,
                            planes,
                            stride: 1,
                            dilation,
                            downsample: false,
                        }
                    };
                    Block::new(&layer / b, spec)
                })
                .collect();
            in_channels = out;
            blocks
        });
        let fc = config
            .num_classes
            .map(|n| nn::linear(&path / "fc", in_channels, n, Default::default()));
        Ok(Self {
            config: config.clone(),
            conv1,
            bn1,
            layers,
            fc,
        })
    }

    /// The configuration the network was built from.
    pub fn config(&self) -> &ResNetConfig {
        &self.config
    }

    /// Folds every batch norm into the convolution before it, for inference: the same
    /// outputs in eval mode (to rounding) with one pass less per convolution
    /// ([`fold_batch_norm`]). The var store keeps the trained values; do not train after it.
    pub fn fold_batch_norms(&mut self) {
        fold_batch_norm(&mut self.conv1, &mut self.bn1);
        for block in self.layers.iter_mut().flatten() {
            block.fold_batch_norms();
        }
    }

    /// Checks that `image` is `[N, in_channels, H, W]` with N, H, W ≥ 1 and floating point.
    pub fn check_input(&self, image: &Tensor) -> Result<[i64; 4]> {
        let expected = format!("[N, {}, H, W] (float)", self.config.in_channels);
        match nchw(image) {
            Some(shape @ [n, c, h, w])
                if c == self.config.in_channels
                    && n >= 1
                    && h >= 1
                    && w >= 1
                    && image.is_floating_point() =>
            {
                Ok(shape)
            }
            _ => Err(NetsError::InputShape {
                name: "image".into(),
                expected,
                actual: image.size(),
            }),
        }
    }

    /// C2–C5 of `image` (`[N, in_channels, H, W]`).
    ///
    /// # Shapes
    /// With base width `w` and block expansion `e`: C2 `[N, w·e, ⌈H/4⌉, ⌈W/4⌉]`, C3
    /// `[N, 2w·e, ·/8]`, C4 `[N, 4w·e, ·/16]`, C5 `[N, 8w·e, ·/32]` (see
    /// [`ResNetConfig::feature_specs`] for the dilated strides).
    pub fn forward_features(&self, image: &Tensor, train: bool) -> Result<ResNetFeatures> {
        let [c2, c3, c4, c5] = <[Tensor; 4]>::try_from(self.forward_stages(image, train, 4)?)
            .expect("four stages asked, four returned");
        Ok(ResNetFeatures { c2, c3, c4, c5 })
    }

    /// The outputs of layer1 up to layer`stages` (C2 … C`stages + 1`), the later layers not
    /// run: a detector on C3 needs two of the four, and layer3 and layer4 would cost about
    /// as much again as layer1 and layer2 (each stage halves the resolution and doubles the
    /// channels, so its 3x3 convolutions cost the same). Errors unless `stages` is 1 to 4.
    pub fn forward_stages(
        &self,
        image: &Tensor,
        train: bool,
        stages: usize,
    ) -> Result<Vec<Tensor>> {
        self.check_input(image)?;
        if !(1..=self.layers.len()).contains(&stages) {
            return Err(NetsError::InvalidInput {
                name: "stages".into(),
                reason: format!("{stages} must be between 1 and {}", self.layers.len()),
            });
        }
        let mut xs = self.bn1.forward_t(&self.conv1.forward(image), train); // [N, w, H/2, W/2]
        let _ = xs.relu_();
        let mut xs = xs.max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false); // [N, w, H/4, W/4]
        let mut outputs = Vec::with_capacity(stages);
        for layer in &self.layers[..stages] {
            xs = layer
                .iter()
                .fold(xs, |acc, block| block.forward_t(&acc, train));
            outputs.push(xs.shallow_clone());
        }
        Ok(outputs)
    }

    /// Class logits `[N, num_classes]` (global average pooling then `fc`), or an error when
    /// the network was built without classifier.
    pub fn forward_logits(&self, image: &Tensor, train: bool) -> Result<Tensor> {
        let Some(fc) = &self.fc else {
            return Err(NetsError::InvalidConfig {
                field: "resnet.num_classes".into(),
                reason: "the network was built without classifier".into(),
            });
        };
        let c5 = self.forward_features(image, train)?.c5;
        Ok(fc.forward(&c5.adaptive_avg_pool2d([1, 1]).flatten(1, -1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue: an unbounded width (from a TOML or a checkpoint's embedded config) reached
    /// libtorch, whose failed allocation panicked; it must be a config error.
    #[test]
    fn test_absurd_sizes_are_config_errors() {
        for (c, field) in [
            (
                ResNetConfig {
                    width: 100_000,
                    ..ResNetConfig::resnet18()
                },
                "resnet.width",
            ),
            (
                ResNetConfig {
                    stage_blocks: [2, 2, 100_000, 2],
                    ..ResNetConfig::resnet18()
                },
                "resnet.stage_blocks",
            ),
            (
                ResNetConfig {
                    in_channels: 1 << 20,
                    ..ResNetConfig::resnet18()
                },
                "resnet.in_channels",
            ),
        ] {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        assert!(ResNetConfig::resnet50().validate().is_ok());
    }
    use std::collections::{BTreeMap, HashMap};
    use tch::{Device, Kind};

    fn fixture(name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures")
            .join(name)
    }

    /// `name -> (dtype, shape)` from a layout fixture written by `scripts/gen_fixtures.py`.
    fn read_layout(name: &str) -> BTreeMap<String, (String, Vec<i64>)> {
        let text = std::fs::read_to_string(fixture(name)).expect("fixture");
        text.lines()
            .map(|line| {
                let mut parts = line.split(' ');
                let key = parts.next().expect("name").to_string();
                let dtype = parts.next().expect("dtype").to_string();
                let shape = parts
                    .next()
                    .unwrap_or("")
                    .split(',')
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse().expect("dim"))
                    .collect();
                (key, (dtype, shape))
            })
            .collect()
    }

    fn layout_of(vs: &nn::VarStore) -> BTreeMap<String, (String, Vec<i64>)> {
        vs.variables()
            .into_iter()
            .map(|(k, t)| {
                let dtype = match t.kind() {
                    Kind::Float => "float32",
                    Kind::Int64 => "int64",
                    other => panic!("unexpected kind {other:?}"),
                };
                (k, (dtype.to_string(), t.size()))
            })
            .collect()
    }

    fn assert_same_layout(
        expected: &BTreeMap<String, (String, Vec<i64>)>,
        actual: &BTreeMap<String, (String, Vec<i64>)>,
    ) {
        for (name, want) in expected {
            assert_eq!(actual.get(name), Some(want), "entry {name}");
        }
        for name in actual.keys() {
            assert!(expected.contains_key(name), "extra entry {name}");
        }
    }

    #[test]
    fn test_resnet50_matches_torchvision_state_dict_layout() {
        let expected = read_layout("resnet50_state_dict_layout.txt");
        assert_eq!(expected.len(), 320);
        assert_eq!(
            expected["conv1.weight"],
            ("float32".to_string(), vec![64, 3, 7, 7])
        );
        let vs = nn::VarStore::new(Device::Cpu);
        ResNet::new(vs.root(), &ResNetConfig::resnet50().with_classifier(1000)).unwrap();
        assert_same_layout(&expected, &layout_of(&vs));
    }

    #[test]
    fn test_resnet18_matches_torchvision_state_dict_layout() {
        let expected = read_layout("resnet18_state_dict_layout.txt");
        let vs = nn::VarStore::new(Device::Cpu);
        ResNet::new(vs.root(), &ResNetConfig::resnet18().with_classifier(1000)).unwrap();
        assert_same_layout(&expected, &layout_of(&vs));
    }

    #[test]
    fn test_resnet50_feature_shapes_match_torchvision_with_dilation() {
        let text = std::fs::read_to_string(fixture("resnet50_features_1x3x64x96.txt")).unwrap();
        let image = Tensor::zeros([1, 3, 64, 96], (Kind::Float, Device::Cpu));
        let mut rows = 0;
        for line in text.lines() {
            let mut parts = line.split(' ');
            let dil: Vec<bool> = parts.next().unwrap()["dilation=".len()..]
                .split(',')
                .map(|d| d == "1")
                .collect();
            let expected: Vec<Vec<i64>> = parts
                .map(|s| s.split(',').map(|d| d.parse().unwrap()).collect())
                .collect();
            // A quarter of the width keeps the test fast: strides do not depend on it, and
            // the channels scale with it (the full-width layout is checked above).
            let config = ResNetConfig {
                replace_stride_with_dilation: [dil[0], dil[1], dil[2]],
                ..ResNetConfig::resnet50().with_width(16)
            };
            let expected: Vec<Vec<i64>> = expected
                .into_iter()
                .map(|s| vec![s[0], s[1] / 4, s[2], s[3]])
                .collect();
            let vs = nn::VarStore::new(Device::Cpu);
            let net = ResNet::new(vs.root(), &config).unwrap();
            let f = tch::no_grad(|| net.forward_features(&image, false)).unwrap();
            let actual = vec![f.c2.size(), f.c3.size(), f.c4.size(), f.c5.size()];
            assert_eq!(actual, expected, "dilation {dil:?}");
            // The declared strides agree with the tensors.
            for (spec, shape) in config.feature_specs().iter().zip(&actual) {
                assert_eq!(spec.channels, shape[1]);
                assert_eq!(64 / spec.stride, shape[2]);
            }
            rows += 1;
        }
        assert_eq!(rows, 3);
    }

    /// The Rust blocks reproduce torchvision's BasicBlock/Bottleneck outputs (eval mode) with
    /// torchvision's weights and batch-norm statistics, stride/dilation/downsample included, and
    /// still do with the batch norms folded into the convolutions.
    #[test]
    fn test_blocks_match_torchvision_outputs() {
        let tensors: HashMap<String, Tensor> =
            Tensor::read_safetensors(fixture("f32_blocks_torchvision.safetensors"))
                .unwrap()
                .into_iter()
                .collect();
        let cases = [
            ("basic_s1", BlockKind::Basic, 8, 8, 1, 1, false),
            ("basic_s2_down", BlockKind::Basic, 8, 16, 2, 1, true),
            (
                "bottleneck_s2_down",
                BlockKind::Bottleneck,
                8,
                4,
                2,
                1,
                true,
            ),
            ("bottleneck_d2", BlockKind::Bottleneck, 16, 4, 1, 2, false),
        ];
        for (case, kind, in_channels, planes, stride, dilation, downsample) in cases {
            let vs = nn::VarStore::new(Device::Cpu);
            let spec = BlockSpec {
                kind,
                in_channels,
                planes,
                stride,
                dilation,
                downsample,
            };
            let mut block = Block::new(vs.root() / case, spec);
            let mut loaded = 0;
            tch::no_grad(|| {
                for (name, mut var) in vs.variables() {
                    if name.ends_with("num_batches_tracked") {
                        continue;
                    }
                    let src = tensors
                        .get(&name)
                        .unwrap_or_else(|| panic!("{name} in fixture"));
                    assert_eq!(src.size(), var.size(), "{name}");
                    var.copy_(src);
                    loaded += 1;
                }
            });
            let expected_count = match (kind, downsample) {
                (BlockKind::Basic, false) => 10,
                (BlockKind::Basic, true) => 15,
                (BlockKind::Bottleneck, false) => 15,
                (BlockKind::Bottleneck, true) => 20,
            };
            assert_eq!(loaded, expected_count, "{case}");
            let input = &tensors[&format!("{case}.input")];
            let want = &tensors[&format!("{case}.output")];
            let got = tch::no_grad(|| block.forward_t(input, false));
            assert_eq!(got.size(), want.size(), "{case}");
            let err = (got - want).abs().max().double_value(&[]);
            assert!(err < 1e-5, "{case}: max abs error {err}");
            // Batch norms folded into the convolutions: still torchvision's outputs.
            block.fold_batch_norms();
            let folded = tch::no_grad(|| block.forward_t(input, false));
            let err = (folded - want).abs().max().double_value(&[]);
            assert!(err < 1e-5, "{case}, folded: max abs error {err}");
        }
    }

    #[test]
    fn test_small_variants_have_declared_shapes() {
        for config in [ResNetConfig::tiny(), ResNetConfig::resnet18_w16()] {
            let vs = nn::VarStore::new(Device::Cpu);
            let net = ResNet::new(vs.root(), &config).unwrap();
            let image = Tensor::rand([2, 3, 40, 56], (Kind::Float, Device::Cpu));
            let f = net.forward_features(&image, true).unwrap();
            let w = config.width;
            assert_eq!(f.c2.size(), [2, w, 10, 14]);
            assert_eq!(f.c3.size(), [2, 2 * w, 5, 7]);
            assert_eq!(f.c4.size(), [2, 4 * w, 3, 4]);
            assert_eq!(f.c5.size(), [2, 8 * w, 2, 2]);
        }
    }

    #[test]
    fn test_forward_stages_are_the_leading_features() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ResNet::new(vs.root(), &ResNetConfig::tiny()).unwrap();
        let image = Tensor::rand([2, 3, 40, 56], (Kind::Float, Device::Cpu));
        let f = tch::no_grad(|| net.forward_features(&image, false)).unwrap();
        let all = [&f.c2, &f.c3, &f.c4, &f.c5];
        for stages in 1..=4 {
            let got = tch::no_grad(|| net.forward_stages(&image, false, stages)).unwrap();
            assert_eq!(got.len(), stages);
            for (g, want) in got.iter().zip(all) {
                assert!(g.equal(want), "{stages} stages");
            }
        }
        for stages in [0, 5] {
            assert!(matches!(
                net.forward_stages(&image, false, stages),
                Err(NetsError::InvalidInput { .. })
            ));
        }
    }

    #[test]
    fn test_wrong_channel_count_is_a_clear_error() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ResNet::new(vs.root(), &ResNetConfig::tiny()).unwrap();
        let image = Tensor::zeros([1, 4, 32, 32], (Kind::Float, Device::Cpu));
        let err = net.forward_features(&image, false).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("image") && msg.contains("[N, 3, H, W]") && msg.contains("[1, 4, 32, 32]"),
            "{msg}"
        );
        let flat = Tensor::zeros([3, 32, 32], (Kind::Float, Device::Cpu));
        assert!(matches!(
            net.forward_features(&flat, false),
            Err(NetsError::InputShape { .. })
        ));
    }

    #[test]
    fn test_invalid_configs_are_rejected() {
        let vs = nn::VarStore::new(Device::Cpu);
        let bad = ResNetConfig {
            stage_blocks: [1, 0, 1, 1],
            ..ResNetConfig::tiny()
        };
        assert!(matches!(
            ResNet::new(vs.root(), &bad),
            Err(NetsError::InvalidConfig { .. })
        ));
        assert!(ResNetConfig::tiny().with_output_stride(4).is_err());
        let json = r#"{"stage_blocks":[1,1,1,1],"block":"basic","width":8,"in_channels":3,
            "replace_stride_with_dilation":[false,false,false],"num_classes":null,"depth":18}"#;
        assert!(
            serde_json::from_str::<ResNetConfig>(json).is_err(),
            "unknown field accepted"
        );
    }

    #[test]
    fn test_classifier_logits_shape() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ResNet::new(vs.root(), &ResNetConfig::tiny().with_classifier(5)).unwrap();
        let image = Tensor::rand([2, 3, 32, 32], (Kind::Float, Device::Cpu));
        assert_eq!(net.forward_logits(&image, false).unwrap().size(), [2, 5]);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ResNet::new(vs.root(), &ResNetConfig::tiny()).unwrap();
        assert!(net.forward_logits(&image, false).is_err());
    }
    /// End-to-end check against torchvision with converted weights (100 MB for ResNet-50, so
    /// not a committed fixture): make them with
    /// `scripts/convert_torchvision.py --random-resnet 50 /tmp/r50.safetensors`, then run
    /// `A4T_TORCHVISION_RESNET=/tmp/r50.safetensors cargo test --release -p a4t_nets -- --ignored`.
    #[test]
    #[ignore = "needs weights made by scripts/convert_torchvision.py (A4T_TORCHVISION_RESNET)"]
    fn test_converted_torchvision_weights_reproduce_torchvision() {
        use crate::checkpoint::{Checkpoint, LoadMode};
        let path = std::env::var("A4T_TORCHVISION_RESNET").expect("A4T_TORCHVISION_RESNET");
        let reference =
            path.trim_end_matches(".safetensors").to_string() + ".reference.safetensors";
        let refs = Checkpoint::read(&reference).unwrap();
        let config = match refs.metadata("depth") {
            Some("18") => ResNetConfig::resnet18(),
            Some("34") => ResNetConfig::resnet34(),
            Some("50") => ResNetConfig::resnet50(),
            other => panic!("unknown depth {other:?}"),
        }
        .with_classifier(1000);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ResNet::new(vs.root(), &config).unwrap();
        let info = Checkpoint::read(&path)
            .unwrap()
            .load_into(&vs, LoadMode::Strict)
            .unwrap();
        assert_eq!(info.loaded, vs.variables().len());
        let tensors: HashMap<String, Tensor> = Tensor::read_safetensors(&reference)
            .unwrap()
            .into_iter()
            .collect();
        let image = &tensors["image"];
        let f = tch::no_grad(|| net.forward_features(image, false)).unwrap();
        let logits = tch::no_grad(|| net.forward_logits(image, false)).unwrap();
        for (name, got) in [
            ("c2", &f.c2),
            ("c3", &f.c3),
            ("c4", &f.c4),
            ("c5", &f.c5),
            ("logits", &logits),
        ] {
            let want = &tensors[name];
            let scale = want.abs().max().double_value(&[]);
            let err = (got - want).abs().max().double_value(&[]);
            eprintln!("{name}: max |rust - torchvision| = {err:.3e} (max |value| {scale:.3e})");
            assert!(err <= 1e-4 * scale.max(1.0), "{name}: {err}");
        }
    }
}
