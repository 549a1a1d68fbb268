//! The RoI heads of the hierarchical AffordanceNet (A4T, Jiang et al., RA-L 2022, Section
//! III-A, on AffordanceNet, Do et al., ICRA 2018, arXiv:1709.07326): the box head (object
//! class and box deltas on 7x7 RoIs, torchvision's `TwoMLPHead` + `FastRCNNPredictor`), the
//! affordance classifier (2× FC-1024 then N sigmoids `A_c`, mean binary cross-entropy), and
//! the mask head on 14x14 RoIs (three conv + deconv stages 14→28→56→112, then a 1x1 conv to
//! N+1 channels `A_m`, pixel-wise softmax cross-entropy inside the RoI), with the fusion
//! `A_m^F = [1, A_c] ⊙ A_m` applied before the softmax.

use a4t_core::LabelMap;
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Reduction, Tensor};

use crate::error::{NetsError, Result};
use crate::layers::{ConvSpec, conv2d, nchw};

/// The label of mask-target pixels that do not enter the loss.
pub const IGNORE_LABEL: i64 = -100;

/// The ablation of the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AffordanceMode {
    /// No affordance classification branch (plain AffordanceNet).
    NoAffC,
    /// The branch is trained as an auxiliary loss only.
    AffCLoss,
    /// The branch is trained and fused into the masks.
    AffCFusion,
}

/// Sizes of the RoI heads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffordanceHeadsConfig {
    /// Channels of the RoI features.
    pub in_channels: i64,
    /// RoIAlign output of the box and affordance heads (7).
    pub box_pool: i64,
    /// RoIAlign output of the mask head (14); masks come out `2^mask_stages` times larger.
    pub mask_pool: i64,
    /// Convolution + 2× deconvolution stages of the mask head (3, Mask R-CNN's 14 → 112
    /// of AffordanceNet, Do et al. 2018 Section III-C); absent in files written before the
    /// key, which have 3.
    #[serde(default = "default_mask_stages")]
    pub mask_stages: i64,
    /// Width of the fully connected layers (1024).
    pub fc_dim: i64,
    /// Object classes including background.
    pub num_object_classes: i64,
    /// Affordance classes N, without background (3: contain, wrap-grasp, support).
    pub num_affordances: i64,
    /// Channels of the mask head's convolutions.
    pub mask_channels: i64,
    /// Which ablation variant.
    pub mode: AffordanceMode,
}

fn default_mask_stages() -> i64 {
    3
}

impl AffordanceHeadsConfig {
    /// The paper's sizes over `in_channels` RoI features.
    pub fn paper(in_channels: i64, num_object_classes: i64) -> Self {
        Self {
            in_channels,
            box_pool: 7,
            mask_pool: 14,
            mask_stages: default_mask_stages(),
            fc_dim: 1024,
            num_object_classes,
            num_affordances: 3,
            mask_channels: 256,
            mode: AffordanceMode::AffCFusion,
        }
    }

    /// Checks the values that cannot build the heads.
    pub fn validate(&self) -> Result<()> {
        // Upper bounds far above any real head (the paper: 7, 14, 1024, 256) so that an
        // absurd config is an error naming the key, not libtorch's failed allocation.
        for (field, v, max) in [
            ("in_channels", self.in_channels, 4096),
            ("box_pool", self.box_pool, 64),
            ("mask_pool", self.mask_pool, 64),
            ("mask_stages", self.mask_stages, 5),
            ("fc_dim", self.fc_dim, 16384),
            ("num_object_classes", self.num_object_classes, 1024),
            ("num_affordances", self.num_affordances, 64),
            ("mask_channels", self.mask_channels, 4096),
        ] {
            if !(1..=max).contains(&v) {
                return Err(NetsError::InvalidConfig {
                    field: format!("affordance_heads.{field}"),
                    reason: format!("{v} must be in 1..={max}"),
                });
            }
        }
        Ok(())
    }

    /// Side of the masks the head predicts: `mask_pool · 2^mask_stages` (112 for the paper's
    /// 14 and 3 stages).
    pub fn mask_size(&self) -> i64 {
        self.mask_pool << self.mask_stages
    }
}

/// Two ReLU fully connected layers over flattened RoI features (`fc6`, `fc7`).
#[derive(Debug)]
struct TwoMlp {
    fc6: nn::Linear,
    fc7: nn::Linear,
}

impl TwoMlp {
    fn new(p: &nn::Path, in_dim: i64, dim: i64) -> Self {
        Self {
            fc6: nn::linear(p / "fc6", in_dim, dim, Default::default()),
            fc7: nn::linear(p / "fc7", dim, dim, Default::default()),
        }
    }

    fn forward(&self, xs: &Tensor) -> Tensor {
        self.fc7
            .forward(&self.fc6.forward(&xs.flatten(1, -1)).relu())
            .relu()
    }
}

/// Outputs of the RoI heads for K RoIs.
#[derive(Debug)]
pub struct AffordanceHeadsOutput {
    /// Object class logits `[K, classes]`.
    pub class_logits: Tensor,
    /// Per-class box deltas `[K, classes·4]` (RoI-head coder, weights 10, 10, 5, 5).
    pub box_deltas: Tensor,
    /// Affordance logits `[K, N]` (`A_c` = sigmoid), absent in [`AffordanceMode::NoAffC`].
    pub affordance_logits: Option<Tensor>,
    /// Mask logits `[K, N+1, S, S]` (S = [`AffordanceHeadsConfig::mask_size`]), fused with `A_c` in
    /// [`AffordanceMode::AffCFusion`].
    pub mask_logits: Tensor,
}

/// The three RoI heads. Variables: `box_head.fc6/fc7`, `box_predictor.cls_score/bbox_pred`,
/// `affordance.fc6/fc7/out`, `mask.{conv,deconv}{1,…,mask_stages}`, `mask.logits`.
#[derive(Debug)]
pub struct AffordanceHeads {
    config: AffordanceHeadsConfig,
    box_head: TwoMlp,
    cls_score: nn::Linear,
    bbox_pred: nn::Linear,
    affordance: Option<(TwoMlp, nn::Linear)>,
    mask_stages: Vec<(nn::Conv2D, nn::ConvTranspose2D)>,
    mask_logits: nn::Conv2D,
}

impl AffordanceHeads {
    /// Builds the heads under `path`.
    pub fn new(path: nn::Path, config: &AffordanceHeadsConfig) -> Result<Self> {
        config.validate()?;
        let c = config.in_channels;
        let box_in = c * config.box_pool * config.box_pool;
        let box_head = TwoMlp::new(&(&path / "box_head"), box_in, config.fc_dim);
        let pred = &path / "box_predictor";
        let cls_score = nn::linear(
            &pred / "cls_score",
            config.fc_dim,
            config.num_object_classes,
            Default::default(),
        );
        let bbox_pred = nn::linear(
            &pred / "bbox_pred",
            config.fc_dim,
            4 * config.num_object_classes,
            Default::default(),
        );
        let affordance = (config.mode != AffordanceMode::NoAffC).then(|| {
            let p = &path / "affordance";
            (
                TwoMlp::new(&p, box_in, config.fc_dim),
                nn::linear(
                    &p / "out",
                    config.fc_dim,
                    config.num_affordances,
                    Default::default(),
                ),
            )
        });
        let m = &path / "mask";
        let mc = config.mask_channels;
        // Deconvolution 4x4, stride 2, padding 1 doubles the size exactly.
        let deconv = nn::ConvTransposeConfig {
            stride: 2,
            padding: 1,
            ..Default::default()
        };
        let mask_stages = (1..=config.mask_stages)
            .map(|i| {
                let in_c = if i == 1 { c } else { mc };
                (
                    conv2d(
                        &m / format!("conv{i}"),
                        ConvSpec::new(in_c, mc, 3).with_bias(),
                    ),
                    nn::conv_transpose2d(&m / format!("deconv{i}"), mc, mc, 4, deconv),
                )
            })
            .collect();
        let mask_logits = conv2d(
            &m / "logits",
            ConvSpec::new(mc, config.num_affordances + 1, 1).with_bias(),
        );
        Ok(Self {
            config: config.clone(),
            box_head,
            cls_score,
            bbox_pred,
            affordance,
            mask_stages,
            mask_logits,
        })
    }

    /// The configuration the heads were built from.
    pub fn config(&self) -> &AffordanceHeadsConfig {
        &self.config
    }

    /// Runs the heads on RoI features.
    ///
    /// # Shapes
    /// `box_features` `[K, C, box_pool, box_pool]`, `mask_features` `[K, C, mask_pool,
    /// mask_pool]` (RoIAlign outputs of the same K RoIs).
    pub fn forward(
        &self,
        box_features: &Tensor,
        mask_features: &Tensor,
    ) -> Result<AffordanceHeadsOutput> {
        self.check_features("box_features", box_features, self.config.box_pool)?;
        self.check_features("mask_features", mask_features, self.config.mask_pool)?;
        if box_features.size()[0] != mask_features.size()[0] {
            return Err(NetsError::InputShape {
                name: "mask_features".into(),
                expected: format!(
                    "[{}, ..] (one per RoI, as box_features)",
                    box_features.size()[0]
                ),
                actual: mask_features.size(),
            });
        }
        let boxes = self.forward_boxes(box_features)?;
        let mask_logits = self.forward_masks(mask_features, boxes.affordance_logits.as_ref())?;
        let BoxHeadOutput {
            class_logits,
            box_deltas,
            affordance_logits,
        } = boxes;
        Ok(AffordanceHeadsOutput {
            class_logits,
            box_deltas,
            affordance_logits,
            mask_logits,
        })
    }

    /// The box head and the affordance classifier alone, on `box_features`
    /// `[K, C, box_pool, box_pool]`. Training runs them on every sampled RoI but the mask
    /// head only on the positives (torchvision's `RoIHeads.forward`), hence the split.
    pub fn forward_boxes(&self, box_features: &Tensor) -> Result<BoxHeadOutput> {
        self.check_features("box_features", box_features, self.config.box_pool)?;
        let h = self.box_head.forward(box_features); // [K, fc]
        Ok(BoxHeadOutput {
            class_logits: self.cls_score.forward(&h), // [K, classes]
            box_deltas: self.bbox_pred.forward(&h),   // [K, 4·classes]
            affordance_logits: self
                .affordance
                .as_ref()
                .map(|(mlp, out)| out.forward(&mlp.forward(box_features))), // [K, N]
        })
    }

    /// The mask head alone on `mask_features` `[K, C, mask_pool, mask_pool]`, fused with
    /// `sigmoid(affordance_logits)` `[K, N]` of the same RoIs in
    /// [`AffordanceMode::AffCFusion`] (required there, ignored otherwise).
    pub fn forward_masks(
        &self,
        mask_features: &Tensor,
        affordance_logits: Option<&Tensor>,
    ) -> Result<Tensor> {
        self.check_features("mask_features", mask_features, self.config.mask_pool)?;
        let mut xs = mask_features.shallow_clone();
        for (conv, deconv) in &self.mask_stages {
            xs = deconv.forward(&conv.forward(&xs).relu()).relu(); // [K, mc, 2s, 2s]
        }
        let mask_logits = self.mask_logits.forward(&xs); // [K, N+1, S, S]
        match (self.config.mode, affordance_logits) {
            (AffordanceMode::AffCFusion, Some(logits)) => {
                fuse_affordances(&logits.sigmoid(), &mask_logits)
            }
            (AffordanceMode::AffCFusion, None) => Err(NetsError::InvalidInput {
                name: "affordance_logits".into(),
                reason: "required by the fusion mode (aff_c_fusion)".into(),
            }),
            _ => Ok(mask_logits),
        }
    }

    fn check_features(&self, name: &str, t: &Tensor, pool: i64) -> Result<()> {
        let c = self.config.in_channels;
        match nchw(t) {
            Some([_, ch, h, w]) if ch == c && h == pool && w == pool => Ok(()),
            _ => Err(NetsError::InputShape {
                name: name.into(),
                expected: format!("[K, {c}, {pool}, {pool}]"),
                actual: t.size(),
            }),
        }
    }
}

/// Outputs of the box head and affordance classifier for K RoIs
/// ([`AffordanceHeads::forward_boxes`]).
#[derive(Debug)]
pub struct BoxHeadOutput {
    /// Object class logits `[K, classes]`.
    pub class_logits: Tensor,
    /// Per-class box deltas `[K, classes·4]` (RoI-head coder, weights 10, 10, 5, 5).
    pub box_deltas: Tensor,
    /// Affordance logits `[K, N]`, absent in [`AffordanceMode::NoAffC`].
    pub affordance_logits: Option<Tensor>,
}

/// `A_m^F = [1, A_c] ⊙ A_m`: channel 0 (background) kept, channel i+1 scaled by `A_c[i]`.
///
/// # Shapes
/// `a_c` `[K, N]` probabilities, `a_m` `[K, N+1, H, W]` → `[K, N+1, H, W]`.
pub fn fuse_affordances(a_c: &Tensor, a_m: &Tensor) -> Result<Tensor> {
    let (k, n) = match a_c.size().as_slice() {
        &[k, n] => (k, n),
        _ => {
            return Err(NetsError::InputShape {
                name: "a_c".into(),
                expected: "[K, N]".into(),
                actual: a_c.size(),
            });
        }
    };
    match nchw(a_m) {
        Some([km, c, _, _]) if km == k && c == n + 1 => {}
        _ => {
            return Err(NetsError::InputShape {
                name: "a_m".into(),
                expected: format!("[{k}, {}, H, W]", n + 1),
                actual: a_m.size(),
            });
        }
    }
    let ones = Tensor::ones([k, 1], (a_c.kind(), a_c.device()));
    Ok(a_m * Tensor::cat(&[ones, a_c.shallow_clone()], 1).view([k, n + 1, 1, 1]))
}

/// Mean binary cross-entropy of affordance logits `[K, N]` against 0/1 targets `[K, N]`.
pub fn affordance_class_loss(logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
    if targets.size() != logits.size() || logits.dim() != 2 {
        return Err(NetsError::InputShape {
            name: "targets".into(),
            expected: format!("{:?} (as the logits [K, N])", logits.size()),
            actual: targets.size(),
        });
    }
    Ok(logits.binary_cross_entropy_with_logits::<Tensor>(
        &targets.to_kind(logits.kind()),
        None,
        None,
        Reduction::Mean,
    ))
}

/// Pixel-wise softmax cross-entropy of mask logits `[K, N+1, S, S]` against label ids
/// `[K, S, S]`, over the pixels not marked [`IGNORE_LABEL`] (zero when none counts).
pub fn mask_loss(logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
    let Some([k, _, s1, s2]) = nchw(logits) else {
        return Err(NetsError::InputShape {
            name: "logits".into(),
            expected: "[K, N+1, S, S]".into(),
            actual: logits.size(),
        });
    };
    if targets.size() != [k, s1, s2] {
        return Err(NetsError::InputShape {
            name: "targets".into(),
            expected: format!("[{k}, {s1}, {s2}] (label ids)"),
            actual: targets.size(),
        });
    }
    let targets = targets.to_kind(Kind::Int64);
    if targets.ne(IGNORE_LABEL).any().int64_value(&[]) == 0 {
        return Ok(logits.sum(logits.kind()) * 0.0);
    }
    Ok(logits.cross_entropy_loss::<Tensor>(&targets, None, Reduction::Mean, IGNORE_LABEL, 0.0))
}

/// The mask target of one RoI: `labels` (the instance's affordance ids, 0 elsewhere)
/// cropped to `proposal` and resized to `size`x`size` by nearest neighbour (sample at each
/// target pixel's centre, pixel `p` covering `[p, p + 1)`); samples outside the image or the
/// ground-truth box `gt_box` are [`IGNORE_LABEL`] (DESIGN.md, "Details worth knowing").
/// Row-major `size·size` ids.
pub fn mask_target(
    labels: &LabelMap,
    proposal: [f32; 4],
    gt_box: [f32; 4],
    size: usize,
) -> Vec<i64> {
    let (w, h) = (labels.width() as f64, labels.height() as f64);
    let [x1, y1, x2, y2] = proposal.map(f64::from);
    let [gx1, gy1, gx2, gy2] = gt_box.map(f64::from);
    let mut out = Vec::with_capacity(size * size);
    for i in 0..size {
        let y = y1 + (i as f64 + 0.5) * (y2 - y1) / size as f64;
        for j in 0..size {
            let x = x1 + (j as f64 + 0.5) * (x2 - x1) / size as f64;
            let inside_gt = (gx1..gx2).contains(&x) && (gy1..gy2).contains(&y);
            let inside_image = (0.0..w).contains(&x) && (0.0..h).contains(&y);
            out.push(if inside_gt && inside_image {
                i64::from(labels.get(y.floor() as usize, x.floor() as usize))
            } else {
                IGNORE_LABEL
            });
        }
    }
    out
}

/// The affordance-classification target of one instance: 1 for each class id `1..=n`
/// present in `labels` (the instance's affordance ids), else 0.
pub fn affordance_presence(labels: &LabelMap, n: usize) -> Vec<f32> {
    let mut present = vec![0.0; n];
    for &id in labels.as_slice() {
        if (1..=n).contains(&(id as usize)) {
            present[id as usize - 1] = 1.0;
        }
    }
    present
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;
    use tch::Device;
    use tch::nn::OptimizerConfig;

    fn tiny(mode: AffordanceMode) -> AffordanceHeadsConfig {
        AffordanceHeadsConfig {
            fc_dim: 16,
            mask_channels: 4,
            mode,
            ..AffordanceHeadsConfig::paper(4, 2)
        }
    }

    fn feats(k: i64, s: i64) -> Tensor {
        Tensor::rand([k, 4, s, s], (Kind::Float, Device::Cpu))
    }

    #[test]
    fn test_head_shapes_and_ablation_switches() {
        for mode in [
            AffordanceMode::NoAffC,
            AffordanceMode::AffCLoss,
            AffordanceMode::AffCFusion,
        ] {
            let vs = nn::VarStore::new(Device::Cpu);
            let heads = AffordanceHeads::new(vs.root(), &tiny(mode)).unwrap();
            let out = heads.forward(&feats(3, 7), &feats(3, 14)).unwrap();
            assert_eq!(out.class_logits.size(), [3, 2]);
            assert_eq!(out.box_deltas.size(), [3, 8]);
            assert_eq!(out.mask_logits.size(), [3, 4, 112, 112]);
            let has_branch = vs.variables().keys().any(|k| k.starts_with("affordance."));
            assert_eq!(has_branch, mode != AffordanceMode::NoAffC);
            assert_eq!(
                out.affordance_logits.as_ref().map(|t| t.size()),
                has_branch.then(|| vec![3, 3])
            );
        }
        let vs = nn::VarStore::new(Device::Cpu);
        let heads = AffordanceHeads::new(vs.root(), &tiny(AffordanceMode::AffCLoss)).unwrap();
        assert!(heads.forward(&feats(3, 7), &feats(3, 7)).is_err());
        assert!(heads.forward(&feats(3, 7), &feats(2, 14)).is_err());
        // Twice the pooled grid through two stages: the same 112x112 masks, one stage fewer.
        let config = AffordanceHeadsConfig {
            mask_pool: 28,
            mask_stages: 2,
            ..tiny(AffordanceMode::AffCFusion)
        };
        let vs = nn::VarStore::new(Device::Cpu);
        let heads = AffordanceHeads::new(vs.root(), &config).unwrap();
        let out = heads.forward(&feats(3, 7), &feats(3, 28)).unwrap();
        assert_eq!(out.mask_logits.size(), [3, 4, 112, 112]);
        assert_eq!(config.mask_size(), 112);
        let stages: Vec<String> = vs
            .variables()
            .into_keys()
            .filter(|k| k.starts_with("mask.deconv") && k.ends_with("weight"))
            .collect();
        assert_eq!(stages.len(), 2, "{stages:?}");
    }

    #[test]
    fn test_fusion_by_hand() {
        let a_c = Tensor::from_slice(&[0.5f32, 0.2, 1.0]).view([1, 3]);
        let a_m = Tensor::full([1, 4, 1, 2], 2.0, (Kind::Float, Device::Cpu));
        let fused = Vec::<f32>::try_from(fuse_affordances(&a_c, &a_m).unwrap().view([-1])).unwrap();
        assert_eq!(fused, [2.0, 2.0, 1.0, 1.0, 0.4, 0.4, 2.0, 2.0]);
        assert!(
            fuse_affordances(
                &a_c,
                &Tensor::ones([1, 3, 1, 1], (Kind::Float, Device::Cpu))
            )
            .is_err()
        );
    }

    #[test]
    fn test_losses_by_hand() {
        // BCE: logit 0 → ln 2 whatever the target; logit ln 3 with target 1 → ln(4/3).
        let logits = Tensor::from_slice(&[0.0f32, 3f32.ln()]).view([1, 2]);
        let targets = Tensor::from_slice(&[0.0f32, 1.0]).view([1, 2]);
        let got = affordance_class_loss(&logits, &targets)
            .unwrap()
            .double_value(&[]);
        let want = (2f64.ln() + (4.0f64 / 3.0).ln()) / 2.0;
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        // Mask CE: two pixels, one ignored; logits (0, ln 3) with label 1 → ln(4/3).
        let logits = Tensor::from_slice(&[0.0f32, 5.0, 3f32.ln(), -5.0]).view([1, 2, 1, 2]);
        let labels = Tensor::from_slice(&[1i64, IGNORE_LABEL]).view([1, 1, 2]);
        let got = mask_loss(&logits, &labels).unwrap().double_value(&[]);
        assert!((got - (4.0f64 / 3.0).ln()).abs() < 1e-6, "{got}");
        let none = Tensor::full([1, 1, 2], IGNORE_LABEL, (Kind::Int64, Device::Cpu));
        assert_eq!(mask_loss(&logits, &none).unwrap().double_value(&[]), 0.0);
    }

    fn labels_4x4() -> LabelMap {
        // Rows: 0 1 1 0 / 0 2 2 0 / 0 3 3 0 / 0 0 0 0
        let ids = [0, 1, 1, 0, 0, 2, 2, 0, 0, 3, 3, 0, 0, 0, 0, 0];
        LabelMap::try_new(
            ImageSize {
                width: 4,
                height: 4,
            },
            ids.to_vec(),
        )
        .unwrap()
    }

    #[test]
    fn test_mask_target_by_hand() {
        let labels = labels_4x4();
        let whole = [0.0, 0.0, 4.0, 4.0];
        // Proposal = GT = image, 8x8: every label repeated 2x2.
        let t = mask_target(&labels, whole, whole, 8);
        assert_eq!(&t[..8], &[0, 0, 1, 1, 1, 1, 0, 0]);
        assert_eq!(&t[8..16], &[0, 0, 1, 1, 1, 1, 0, 0]);
        assert_eq!(&t[16..24], &[0, 0, 2, 2, 2, 2, 0, 0]);
        // Proposal (1, 0, 3, 3) → 2x3 pixels, at size 2: samples at x 1.5, 2.5 and y 0.75, 2.25.
        assert_eq!(
            mask_target(&labels, [1.0, 0.0, 3.0, 3.0], whole, 2),
            [1, 1, 3, 3]
        );
        // GT box (1, 0, 2, 4): the right column of samples is outside it.
        assert_eq!(
            mask_target(&labels, [1.0, 0.0, 3.0, 3.0], [1.0, 0.0, 2.0, 4.0], 2),
            [1, IGNORE_LABEL, 3, IGNORE_LABEL]
        );
        // A proposal hanging off the image: outside samples are ignored.
        // (fixed below)
        assert_eq!(affordance_presence(&labels, 3), [1.0, 1.0, 1.0]);
        let only_contain = LabelMap::try_new(
            ImageSize {
                width: 2,
                height: 1,
            },
            vec![0, 1],
        )
        .unwrap();
        assert_eq!(affordance_presence(&only_contain, 3), [1.0, 0.0, 0.0]);
    }

    /// A few Adam steps on fixed RoI features lower the summed head losses.
    #[test]
    fn test_training_lowers_head_losses() {
        tch::manual_seed(5);
        let vs = nn::VarStore::new(Device::Cpu);
        // mask_pool 7 (masks 56x56) keeps the test fast.
        let config = AffordanceHeadsConfig {
            mask_pool: 7,
            ..tiny(AffordanceMode::AffCFusion)
        };
        let heads = AffordanceHeads::new(vs.root(), &config).unwrap();
        let (bf, mf) = (feats(4, 7), feats(4, 7));
        let classes = Tensor::from_slice(&[0i64, 1, 1, 0]);
        let aff =
            Tensor::from_slice(&[0f32, 0., 0., 1., 1., 0., 1., 0., 1., 0., 0., 0.]).view([4, 3]);
        let masks = (mf
            .narrow(1, 0, 1)
            .upsample_nearest2d([56, 56], None, None)
            .squeeze_dim(1)
            * 3.99)
            .to_kind(Kind::Int64);
        let mut opt = nn::Adam::default().build(&vs, 1e-2).unwrap();
        let mut losses = Vec::new();
        for _ in 0..12 {
            let out = heads.forward(&bf, &mf).unwrap();
            let loss = out.class_logits.cross_entropy_for_logits(&classes)
                + affordance_class_loss(out.affordance_logits.as_ref().unwrap(), &aff).unwrap()
                + mask_loss(&out.mask_logits, &masks).unwrap();
            opt.backward_step(&loss);
            losses.push(loss.double_value(&[]));
        }
        assert!(losses.iter().all(|l| l.is_finite()));
        assert!(losses[11] < 0.7 * losses[0], "{losses:?}");
    }
}
