//! The hierarchical AffordanceNet's configuration: which backbone level feeds the RPN and
//! RoIAlign, the anchors, matchers, samplers and proposal settings of training and
//! inference, the heads, and the presets (`paper`, `small`, `tiny`), validated with errors
//! naming the key (detectron2 keeps `cfg.MODEL` apart from the model in the same way).

use serde::{Deserialize, Serialize};

use crate::backbone::{FeatureSpec, ResNetConfig};
use crate::det::affordance::{AffordanceHeadsConfig, AffordanceMode};
use crate::det::anchors::AnchorGenerator;
use crate::det::mask_features::MaskFeatures;
use crate::det::matcher::Matcher;
use crate::det::postprocess::{DetectionParams, DetectionScore};
use crate::det::rpn::ProposalParams;
use crate::error::{NetsError, Result};

/// The backbone stage whose output feeds the RPN and RoIAlign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureLevel {
    /// layer2 output, stride 8 (small images).
    C3,
    /// layer3 output, stride 16 (Faster R-CNN's C4 detector).
    C4,
}

impl FeatureLevel {
    /// The backbone stage it is the output of, from 0 (layer1, C2): its index in
    /// [`ResNetConfig::feature_specs`], and one less than the stages a forward pass runs.
    pub fn stage(self) -> usize {
        match self {
            FeatureLevel::C3 => 1,
            FeatureLevel::C4 => 2,
        }
    }
}

/// The architecture and the training and inference knobs of [`AffordanceNet`](crate::det::AffordanceNet)
/// (torchvision's `FasterRCNN`/`MaskRCNN` arguments in brackets where they exist).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffordanceNetConfig {
    /// The backbone (no classifier).
    pub backbone: ResNetConfig,
    /// Which stage feeds the RPN and the RoI heads.
    pub feature_level: FeatureLevel,
    /// Use the batch-norm running statistics in training too (torchvision's
    /// `FrozenBatchNorm2d`, for converted pretrained backbones); `false` trains them.
    pub frozen_batch_norm: bool,
    /// Anchors on the feature map; `stride` must be the feature level's.
    pub anchors: AnchorGenerator,
    /// Anchor labelling (`rpn_fg_iou_thresh` 0.7, `rpn_bg_iou_thresh` 0.3).
    pub rpn_matcher: Matcher,
    /// Anchors sampled per image for the RPN losses (`rpn_batch_size_per_image` 256).
    pub rpn_batch_size_per_image: usize,
    /// Largest positive share of them (`rpn_positive_fraction` 0.5).
    pub rpn_positive_fraction: f64,
    /// Proposal selection in training (`rpn_{pre,post}_nms_top_n_train` 2000, 2000).
    pub proposals_train: ProposalParams,
    /// Proposal selection at inference (`rpn_{pre,post}_nms_top_n_test` 1000, 1000).
    pub proposals_test: ProposalParams,
    /// Proposal labelling (`box_fg_iou_thresh` = `box_bg_iou_thresh` 0.5).
    pub roi_matcher: Matcher,
    /// RoIs sampled per image for the head losses (`box_batch_size_per_image` 512).
    pub roi_batch_size_per_image: usize,
    /// Largest positive share of them (`box_positive_fraction` 0.25).
    pub roi_positive_fraction: f64,
    /// Positive RoIs per image the mask head trains on, drawn at random among the sampled
    /// positives. torchvision uses all of them (up to 128 of 512); fewer keep the 112x112
    /// mask head affordable on a CPU, where it dominates the step time, and lose little,
    /// since the positives of one instance share nearly the same target.
    pub mask_rois_per_image: usize,
    /// The RoI heads: box, affordance classification, masks and the ablation mode.
    pub heads: AffordanceHeadsConfig,
    /// Where the mask head pools from: the detection level, or that level merged with C2
    /// (absent in checkpoints written before it existed: the detection level).
    #[serde(default)]
    pub mask_features: MaskFeatures,
    /// How detections are scored: torchvision's per-class probabilities, or objectness
    /// (absent in checkpoints written before it existed: per class).
    #[serde(default)]
    pub detection_score: DetectionScore,
    /// Detections need a score above this (`box_score_thresh` 0.05).
    pub score_threshold: f32,
    /// Per-class NMS of the detections (`box_nms_thresh` 0.5).
    pub detection_nms_threshold: f32,
    /// Detections kept per image (`box_detections_per_img` 100).
    pub max_detections: usize,
    /// Detections narrower or lower than this many pixels are dropped (1e-2).
    pub min_detection_size: f32,
}

impl AffordanceNetConfig {
    /// The paper's network: ResNet-50, C4, Faster R-CNN's anchors, FC-1024 heads, 256-channel
    /// mask head, 9 object classes (background + 8 kinds), fusion on.
    pub fn paper() -> Self {
        let backbone = ResNetConfig::resnet50();
        let level = FeatureLevel::C4;
        let c = level_spec(&backbone, level).channels;
        Self {
            backbone,
            feature_level: level,
            frozen_batch_norm: false,
            anchors: AnchorGenerator::faster_rcnn_c4(),
            rpn_matcher: Matcher::rpn(),
            rpn_batch_size_per_image: 256,
            rpn_positive_fraction: 0.5,
            proposals_train: ProposalParams::default(),
            proposals_test: ProposalParams {
                pre_nms_top_n: 1000,
                post_nms_top_n: 1000,
                ..ProposalParams::default()
            },
            roi_matcher: Matcher {
                high: 0.5,
                low: 0.5,
                allow_low_quality_matches: false,
            },
            roi_batch_size_per_image: 512,
            roi_positive_fraction: 0.25,
            mask_rois_per_image: 128,
            heads: AffordanceHeadsConfig::paper(c, 9),
            mask_features: MaskFeatures::Detection,
            detection_score: DetectionScore::Class,
            score_threshold: 0.05,
            detection_nms_threshold: 0.5,
            max_detections: 100,
            min_detection_size: 1e-2,
        }
    }

    /// A CPU-trainable network of a few MB: ResNet-18 at width 16 on C3 (stride 8, 32
    /// channels), anchors 16–128 px, FC-256 heads, 32-channel mask head, fewer proposals
    /// and 128 sampled RoIs per image.
    pub fn small() -> Self {
        let backbone = ResNetConfig::resnet18_w16();
        let level = FeatureLevel::C3;
        let c = level_spec(&backbone, level).channels;
        let paper = Self::paper();
        Self {
            backbone,
            feature_level: level,
            anchors: AnchorGenerator {
                sizes: vec![16.0, 32.0, 64.0, 128.0],
                aspect_ratios: vec![0.5, 1.0, 2.0],
                stride: 8.0,
            },
            proposals_train: ProposalParams {
                pre_nms_top_n: 1000,
                post_nms_top_n: 500,
                ..ProposalParams::default()
            },
            proposals_test: ProposalParams {
                pre_nms_top_n: 500,
                post_nms_top_n: 200,
                ..ProposalParams::default()
            },
            roi_batch_size_per_image: 128,
            mask_rois_per_image: 8,
            heads: AffordanceHeadsConfig {
                fc_dim: 256,
                mask_channels: 32,
                ..AffordanceHeadsConfig::paper(c, 9)
            },
            max_detections: 30,
            ..paper
        }
    }

    /// The smallest network (tests and CI): the tiny ResNet on C3 (16 channels), anchors
    /// 16–64 px, FC-64 heads, 8-channel mask head, 64 sampled RoIs per image.
    pub fn tiny() -> Self {
        let backbone = ResNetConfig::tiny();
        let level = FeatureLevel::C3;
        let c = level_spec(&backbone, level).channels;
        Self {
            backbone,
            feature_level: level,
            anchors: AnchorGenerator {
                sizes: vec![16.0, 32.0, 64.0],
                aspect_ratios: vec![0.5, 1.0, 2.0],
                stride: 8.0,
            },
            rpn_batch_size_per_image: 128,
            proposals_train: ProposalParams {
                pre_nms_top_n: 300,
                post_nms_top_n: 100,
                ..ProposalParams::default()
            },
            proposals_test: ProposalParams {
                pre_nms_top_n: 200,
                post_nms_top_n: 50,
                ..ProposalParams::default()
            },
            roi_batch_size_per_image: 64,
            mask_rois_per_image: 4,
            heads: AffordanceHeadsConfig {
                fc_dim: 64,
                mask_channels: 8,
                ..AffordanceHeadsConfig::paper(c, 9)
            },
            max_detections: 20,
            ..Self::small()
        }
    }

    /// The same network in another ablation mode (paper Table I).
    pub fn with_mode(mut self, mode: AffordanceMode) -> Self {
        self.heads.mode = mode;
        self
    }

    /// Channels and stride of the feature map the RPN and the box head see.
    pub fn feature_spec(&self) -> FeatureSpec {
        level_spec(&self.backbone, self.feature_level)
    }

    /// Stride of the feature map the mask head pools from (channels as the detection level).
    pub fn mask_stride(&self) -> i64 {
        match self.mask_features {
            MaskFeatures::Detection => self.feature_spec().stride,
            MaskFeatures::FpnC2 => self.backbone.feature_specs()[0].stride,
        }
    }

    /// Checks the values and combinations that cannot build or train the network: the
    /// parts and how they connect, then the sampling counts, then the thresholds (the first
    /// fault is named, `affordance_net.<field>`).
    pub fn validate(&self) -> Result<()> {
        self.validate_parts()?;
        self.validate_sampling()?;
        self.validate_thresholds()
    }

    /// The backbone, anchors and heads, and that each fits the feature map it reads.
    fn validate_parts(&self) -> Result<()> {
        self.backbone.validate()?;
        if self.backbone.num_classes.is_some() {
            return invalid(
                "backbone.num_classes",
                "must be null: the detector uses the backbone without classifier".into(),
            );
        }
        if self.backbone.in_channels != 3 {
            return invalid(
                "backbone.in_channels",
                format!(
                    "{} (the detector takes RGB images)",
                    self.backbone.in_channels
                ),
            );
        }
        let spec = self.feature_spec();
        self.anchors.cell_anchors()?;
        if self.anchors.stride != spec.stride as f64 {
            return invalid(
                "anchors.stride",
                format!(
                    "{} differs from the {:?} feature stride {}",
                    self.anchors.stride, self.feature_level, spec.stride
                ),
            );
        }
        self.heads.validate()?;
        if self.heads.in_channels != spec.channels {
            return invalid(
                "heads.in_channels",
                format!(
                    "{} differs from the {:?} feature channels {}",
                    self.heads.in_channels, self.feature_level, spec.channels
                ),
            );
        }
        if self.heads.num_object_classes < 2 {
            return invalid(
                "heads.num_object_classes",
                format!(
                    "{} must count the background and at least one class",
                    self.heads.num_object_classes
                ),
            );
        }
        Ok(())
    }

    /// Boxes and RoIs per image within bounds, positive fractions in (0, 1].
    fn validate_sampling(&self) -> Result<()> {
        const MAX_PER_IMAGE: usize = 100_000;
        for (field, v) in [
            ("rpn_batch_size_per_image", self.rpn_batch_size_per_image),
            ("roi_batch_size_per_image", self.roi_batch_size_per_image),
            (
                "proposals_train.post_nms_top_n",
                self.proposals_train.post_nms_top_n,
            ),
            (
                "proposals_test.post_nms_top_n",
                self.proposals_test.post_nms_top_n,
            ),
            ("max_detections", self.max_detections),
            ("mask_rois_per_image", self.mask_rois_per_image),
        ] {
            // detectron2's largest presets use 2000 proposals and 512 RoIs per image.
            if !(1..=MAX_PER_IMAGE).contains(&v) {
                return invalid(field, format!("{v} must be in 1..={MAX_PER_IMAGE}"));
            }
        }
        for (field, v) in [
            ("rpn_positive_fraction", self.rpn_positive_fraction),
            ("roi_positive_fraction", self.roi_positive_fraction),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return invalid(field, format!("{v} is not in (0, 1]"));
            }
        }
        Ok(())
    }

    /// Score and NMS thresholds in [0, 1], matcher thresholds ordered.
    fn validate_thresholds(&self) -> Result<()> {
        for (field, v) in [
            ("score_threshold", self.score_threshold),
            ("detection_nms_threshold", self.detection_nms_threshold),
            (
                "proposals_train.nms_threshold",
                self.proposals_train.nms_threshold,
            ),
            (
                "proposals_test.nms_threshold",
                self.proposals_test.nms_threshold,
            ),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return invalid(field, format!("{v} is not in [0, 1]"));
            }
        }
        for (field, m) in [
            ("rpn_matcher", self.rpn_matcher),
            ("roi_matcher", self.roi_matcher),
        ] {
            if !(0.0 <= m.low && m.low <= m.high && m.high <= 1.0) {
                return invalid(
                    field,
                    format!(
                        "thresholds low {} / high {} need 0 ≤ low ≤ high ≤ 1",
                        m.low, m.high
                    ),
                );
            }
        }
        Ok(())
    }

    pub(crate) fn detection_params(&self) -> DetectionParams {
        DetectionParams {
            score_threshold: self.score_threshold,
            nms_threshold: self.detection_nms_threshold,
            max_detections: self.max_detections,
            min_size: self.min_detection_size,
            class_agnostic_nms: self.detection_score == DetectionScore::Objectness,
        }
    }
}

/// The error of `affordance_net.<field>`.
fn invalid(field: &str, reason: String) -> Result<()> {
    Err(NetsError::InvalidConfig {
        field: format!("affordance_net.{field}"),
        reason,
    })
}

fn level_spec(backbone: &ResNetConfig, level: FeatureLevel) -> FeatureSpec {
    backbone.feature_specs()[level.stage()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_presets_validate_and_round_trip() {
        for config in [
            AffordanceNetConfig::paper(),
            AffordanceNetConfig::small(),
            AffordanceNetConfig::tiny(),
            AffordanceNetConfig {
                mask_features: MaskFeatures::FpnC2,
                ..AffordanceNetConfig::paper()
            },
        ] {
            config.validate().unwrap();
            let json = serde_json::to_string(&config).unwrap();
            let back: AffordanceNetConfig = serde_json::from_str(&json).unwrap();
            assert_eq!(back, config);
        }
        assert_eq!(AffordanceNetConfig::paper().heads.in_channels, 1024);
        assert_eq!(AffordanceNetConfig::small().feature_spec().stride, 8);
        let mut fpn = AffordanceNetConfig::paper();
        assert_eq!(fpn.mask_stride(), 16);
        fpn.mask_features = MaskFeatures::FpnC2;
        assert_eq!(fpn.mask_stride(), 4);
        let noaffc = AffordanceNetConfig::tiny().with_mode(AffordanceMode::NoAffC);
        assert_eq!(noaffc.heads.mode, AffordanceMode::NoAffC);
    }

    #[test]
    fn test_bad_configs_name_the_field() {
        let mut c = AffordanceNetConfig::tiny();
        c.anchors.stride = 16.0;
        assert!(format!("{}", c.validate().unwrap_err()).contains("anchors.stride"));
        let mut c = AffordanceNetConfig::tiny();
        c.heads.in_channels = 7;
        assert!(format!("{}", c.validate().unwrap_err()).contains("heads.in_channels"));
        let mut c = AffordanceNetConfig::tiny();
        c.roi_positive_fraction = 0.0;
        assert!(c.validate().is_err());
        let mut c = AffordanceNetConfig::tiny();
        c.feature_level = FeatureLevel::C4;
        assert!(c.validate().is_err()); // stride and channels of C3
        let json = r#"{"unknown": 1}"#;
        assert!(serde_json::from_str::<AffordanceNetConfig>(json).is_err());
    }

    /// Issue #13: absurd sizes in a detector config (or a checkpoint's embedded one) are
    /// config errors naming the key, before libtorch is asked for the memory.
    #[test]
    fn test_absurd_sizes_are_refused_by_key() {
        let check = |c: AffordanceNetConfig, key: &str| {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{key}: {e}");
        };
        let mut c = AffordanceNetConfig::tiny();
        c.mask_rois_per_image = 1 << 40;
        check(c, "mask_rois_per_image");
        let mut c = AffordanceNetConfig::tiny();
        c.heads.fc_dim = 1 << 40;
        check(c, "fc_dim");
        let mut c = AffordanceNetConfig::tiny();
        c.heads.mask_pool = 100_000;
        check(c, "mask_pool");
        let mut c = AffordanceNetConfig::tiny();
        c.anchors.sizes = vec![1e9];
        check(c, "anchors.sizes");
    }
}
