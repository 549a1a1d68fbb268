//! The hierarchical AffordanceNet of A4T (Jiang, Cao, Do, Luo, RA-L 2022, Section III-A):
//! AffordanceNet (Do, Nguyen, Reid, ICRA 2018, arXiv:1709.07326) — a Mask R-CNN (He et al.,
//! ICCV 2017, arXiv:1703.06870) whose mask head predicts N+1 affordance classes — with
//! A4T's affordance classification branch `A_c` and its fusion into the masks.
//!
//! One feature map feeds both the RPN and RoIAlign, as Faster R-CNN's C4 detector (Ren et
//! al. 2015): C4 (stride 16) in the paper's configuration, C3 (stride 8) for the small
//! CPU models, whose images are small. Optionally the mask head pools instead from that
//! level merged top-down with C2 (stride 4; [`crate::det::mask_features`]), for thin
//! affordance bands. The training pass follows torchvision 0.26
//! (`models/detection/{generalized_rcnn,rpn,roi_heads}.py`), and as there each part owns its
//! losses: `forward_train` only composes the RPN's ([`crate::det::rpn`]: anchor sampling and
//! `rpn_losses`) and the RoI heads' (`det/roi_heads.rs`: RoI sampling, box, AFF-C and mask
//! losses):
//!
//! - RPN: anchors matched at IoU 0.7 / 0.3 (plus each ground truth's best anchors), 256
//!   sampled per image at most half positive; binary cross-entropy on the sampled
//!   objectness logits (mean), smooth L1 (β = 1/9) on the positives' deltas, summed and
//!   divided by the number of sampled anchors.
//! - Proposals: top-k by objectness, decoded, clipped, NMS 0.7, top-k (detached).
//! - RoI heads: ground-truth boxes appended to the proposals, matched at IoU 0.5, 512 sampled
//!   per image (a quarter positive at most); class cross-entropy on all sampled RoIs;
//!   smooth L1 (β = 1/9) of the true class's deltas on the positives, summed and divided by
//!   the number of sampled RoIs; AFF-C: mean binary cross-entropy of `A_c` on the positives
//!   against their instance's affordance presence; masks on the positives only (at most
//!   [`AffordanceNetConfig::mask_rois_per_image`] of them per image): softmax cross-entropy at 112x112 against the matched instance's affordance ids cut to
//!   the RoI, pixels outside the ground-truth box ignored (DESIGN.md), after the fusion
//!   `[1, A_c] ⊙ A_m` in the fusion mode.
//! - Inference (`postprocess_detections`): softmax scores, per-class decoded boxes, score
//!   threshold, per-class NMS 0.5, top-k; then the affordance classifier and mask head on the
//!   final boxes and the masks pasted into the image ([`crate::det::postprocess`]).
//!
//! All losses have weight 1, as torchvision and the paper. Images enter as RGB in [0, 1];
//! the model subtracts ImageNet's mean and divides by its standard deviation (torchvision's
//! `GeneralizedRCNNTransform`), so that converted torchvision backbones see what they were
//! trained on. Variables: `backbone.*` (torchvision ResNet names), `rpn.*`, `roi_heads.*`,
//! and `mask_fpn.*` with the finer mask features.

use a4t_core::ImageSize;
use tch::nn;
use tch::{Device, Kind, Tensor};

use crate::backbone::ResNet;
use crate::det::affordance::{AffordanceHeads, AffordanceMode, mask_loss};
use crate::det::box_coder::BoxCoder;
use crate::det::mask_features::{MaskFeatures, MaskFpn};
use crate::det::nms::boxes_from_tensor;
use crate::det::postprocess::{ScoredBox, detection_scores, paste_mask, select_detections};
use crate::det::roi_heads::{
    RoiSamples, RoiSampling, affordance_presence_loss, box_losses, mask_positives, mask_targets,
    sample_rois,
};
use crate::det::rpn::{RpnHead, RpnOutput, RpnSampling, rpn_losses, select_proposals};
use crate::error::{NetsError, Result};
use crate::roi_align::{RoiAlignParams, roi_align};

pub use crate::det::config::{AffordanceNetConfig, FeatureLevel};
pub use crate::det::postprocess::{Detection, affordance_map};
pub use crate::det::targets::DetTarget;

/// What the box stage of training hands to the mask stage, with its losses.
struct BoxStage {
    /// The sampled RoIs `[K, 5]` (image index, box).
    rois: Tensor,
    /// Rows of the positives among them `[P]`.
    pos_rows: Tensor,
    /// AFF-C logits of the positives `[P, N]` (none in [`AffordanceMode::NoAffC`]).
    pos_affordance: Option<Tensor>,
    classifier: Tensor,
    box_reg: Tensor,
    affordance_class: Option<Tensor>,
}

/// ImageNet mean of RGB in [0, 1] (torchvision's `image_mean`).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet standard deviation of RGB in [0, 1] (torchvision's `image_std`).
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// The training losses of one batch, each a scalar tensor in the autograd graph.
#[derive(Debug)]
pub struct DetLosses {
    /// RPN objectness binary cross-entropy.
    pub rpn_objectness: Tensor,
    /// RPN box smooth L1.
    pub rpn_box: Tensor,
    /// Object class cross-entropy of the sampled RoIs.
    pub classifier: Tensor,
    /// Class-specific box smooth L1 of the positive RoIs.
    pub box_reg: Tensor,
    /// AFF-C binary cross-entropy; `None` in [`AffordanceMode::NoAffC`].
    pub affordance_class: Option<Tensor>,
    /// Affordance mask softmax cross-entropy of the positive RoIs (0 without positives).
    pub mask: Tensor,
}

impl DetLosses {
    /// The sum of all losses (weights 1, as torchvision and the paper).
    pub fn total(&self) -> Tensor {
        let mut total = &self.rpn_objectness + &self.rpn_box + &self.classifier + &self.box_reg;
        if let Some(a) = &self.affordance_class {
            total += a;
        }
        total + &self.mask
    }

    /// Each loss by name, for logs (`rpn_objectness`, `rpn_box`, `classifier`, `box_reg`,
    /// `affordance_class` when present, `mask`); the total is not included.
    pub fn scalars(&self) -> Vec<(&'static str, f64)> {
        let mut out = vec![
            ("rpn_objectness", self.rpn_objectness.double_value(&[])),
            ("rpn_box", self.rpn_box.double_value(&[])),
            ("classifier", self.classifier.double_value(&[])),
            ("box_reg", self.box_reg.double_value(&[])),
        ];
        if let Some(a) = &self.affordance_class {
            out.push(("affordance_class", a.double_value(&[])));
        }
        out.push(("mask", self.mask.double_value(&[])));
        out
    }
}

/// The hierarchical AffordanceNet. See the module docs.
#[derive(Debug)]
pub struct AffordanceNet {
    config: AffordanceNetConfig,
    device: Device,
    backbone: ResNet,
    rpn: RpnHead,
    heads: AffordanceHeads,
    mask_fpn: Option<MaskFpn>,
    /// ln of the factor on the foreground channels when masks are decided
    /// ([`paste_mask`]); 0, the argmax, unless [`Self::set_mask_foreground_log_offset`].
    mask_foreground_log_offset: f32,
}

/// The feature maps of a batch: the detection level (RPN, box head) and the mask head's.
struct LevelFeatures {
    detection: Tensor,
    mask: Tensor,
}

impl AffordanceNet {
    /// Builds the network with its variables under `path` (on `path`'s device).
    pub fn new(path: nn::Path, config: &AffordanceNetConfig) -> Result<Self> {
        config.validate()?;
        let spec = config.feature_spec();
        Ok(Self {
            config: config.clone(),
            device: path.device(),
            backbone: ResNet::new(&path / "backbone", &config.backbone)?,
            rpn: RpnHead::new(
                &path / "rpn",
                spec.channels,
                config.anchors.anchors_per_cell() as i64,
            ),
            heads: AffordanceHeads::new(&path / "roi_heads", &config.heads)?,
            mask_fpn: match config.mask_features {
                MaskFeatures::Detection => None,
                MaskFeatures::FpnC2 => {
                    let c2 = config.backbone.feature_specs()[0];
                    Some(MaskFpn::new(
                        &path / "mask_fpn",
                        c2.channels,
                        spec.channels,
                        spec.stride / c2.stride,
                    ))
                }
            },
            mask_foreground_log_offset: 0.0,
        })
    }

    /// The configuration the network was built from.
    pub fn config(&self) -> &AffordanceNetConfig {
        &self.config
    }

    /// Decides the masks with the foreground channels' probabilities scaled by e^b
    /// ([`paste_mask`]): b > 0 widens every instance, b = 0 (the default) is the argmax
    /// the network was trained for. An inference setting; training is unaffected.
    pub fn set_mask_foreground_log_offset(&mut self, b: f32) {
        self.mask_foreground_log_offset = b;
    }

    /// The offset masks are decided with ([`Self::set_mask_foreground_log_offset`]).
    pub fn mask_foreground_log_offset(&self) -> f32 {
        self.mask_foreground_log_offset
    }

    /// Folds the backbone's batch norms into its convolutions, for inference (the heads have
    /// none; [`ResNet::fold_batch_norms`]); do not train after it.
    pub fn fold_batch_norms(&mut self) {
        self.backbone.fold_batch_norms();
    }

    /// The normalised images on the model's device and the features of the chosen levels.
    ///
    /// # Shapes
    /// `images` `[N, 3, H, W]` → detection `[N, C, ⌈H/s⌉, ⌈W/s⌉]` (s = the level's stride),
    /// mask `[N, C, ⌈H/m⌉, ⌈W/m⌉]` (m = [`AffordanceNetConfig::mask_stride`]).
    fn features(&self, images: &Tensor, train: bool) -> Result<LevelFeatures> {
        let options = (Kind::Float, self.device);
        let mean = Tensor::from_slice(&IMAGENET_MEAN)
            .view([1, 3, 1, 1])
            .to_device(self.device);
        let std = Tensor::from_slice(&IMAGENET_STD)
            .view([1, 3, 1, 1])
            .to_device(self.device);
        let xs = (images.to_kind(options.0).to_device(options.1) - mean) / std;
        // C2 up to the detection level; the stages after it are not run.
        let level = self.config.feature_level.stage();
        let f = self.backbone.forward_stages(
            &xs,
            train && !self.config.frozen_batch_norm,
            level + 1,
        )?;
        let detection = f[level].shallow_clone();
        let mask = match &self.mask_fpn {
            Some(fpn) => fpn.forward(&f[0], &detection)?,
            None => detection.shallow_clone(),
        };
        Ok(LevelFeatures { detection, mask })
    }

    /// RoIAlign of the box head (and the affordance classifier) on the detection level.
    fn box_roi_params(&self) -> RoiAlignParams {
        let pool = self.config.heads.box_pool;
        RoiAlignParams::new([pool, pool], 1.0 / self.config.feature_spec().stride as f64)
    }

    /// RoIAlign of the mask head on its own level.
    fn mask_roi_params(&self) -> RoiAlignParams {
        let pool = self.config.heads.mask_pool;
        RoiAlignParams::new([pool, pool], 1.0 / self.config.mask_stride() as f64)
    }

    /// The training losses of a batch (BN statistics updated unless frozen).
    ///
    /// # Shapes
    /// `images` `[N, 3, H, W]`, float RGB in [0, 1]; `targets` one per image, label maps of
    /// `W`x`H`. An image without objects trains the RPN and the classifier on negatives.
    pub fn forward_train(&self, images: &Tensor, targets: &[DetTarget]) -> Result<DetLosses> {
        let [_, _, h, w] = self.check_train_batch(images, targets)?;
        let LevelFeatures {
            detection: features,
            mask: mask_level,
        } = self.features(images, true)?; // [N, C, Hf, Wf]
        // A zero that keeps the graph, for losses without any sample.
        let zero = || features.sum(Kind::Float) * 0.0;
        let (rpn, anchors, (rpn_objectness, rpn_box)) = self.rpn_train(&features, targets)?;
        let samples = sample_rois(&rpn, &anchors, [h, w], targets, &self.roi_sampling())?;
        if samples.labels.is_empty() {
            let affordance_class = (self.config.heads.mode != AffordanceMode::NoAffC).then(zero);
            return Ok(DetLosses {
                rpn_objectness,
                rpn_box,
                classifier: zero(),
                box_reg: zero(),
                affordance_class,
                mask: zero(),
            });
        }
        let boxes = self.box_train(&features, &samples, targets, &zero)?;
        let mask = self.mask_train(&mask_level, &boxes, &samples, targets, &zero)?;
        Ok(DetLosses {
            rpn_objectness,
            rpn_box,
            classifier: boxes.classifier,
            box_reg: boxes.box_reg,
            affordance_class: boxes.affordance_class,
            mask,
        })
    }

    /// Checks a training batch: images `[N, 3, H, W]` and one valid target per image.
    fn check_train_batch(&self, images: &Tensor, targets: &[DetTarget]) -> Result<[i64; 4]> {
        let dims @ [n, _, h, w] = self.backbone.check_input(images)?;
        if targets.len() != n as usize {
            return Err(NetsError::InputShape {
                name: "targets".into(),
                expected: format!("[{n}] (one per image of `images`)"),
                actual: vec![targets.len() as i64],
            });
        }
        let size = ImageSize::new(w as usize, h as usize);
        let heads = &self.config.heads;
        for (i, t) in targets.iter().enumerate() {
            t.check(
                &format!("targets[{i}]"),
                size,
                heads.num_object_classes,
                heads.num_affordances as usize,
            )?;
        }
        Ok(dims)
    }

    /// The RPN stage of training: its outputs, the anchors `[A, 4]` and its two losses
    /// (objectness, box).
    fn rpn_train(
        &self,
        features: &Tensor,
        targets: &[DetTarget],
    ) -> Result<(RpnOutput, Tensor, (Tensor, Tensor))> {
        let fsize = features.size();
        let rpn = self.rpn.forward(features)?; // [N, A], [N, A, 4]
        let anchors = self
            .config
            .anchors
            .grid_anchors(fsize[2], fsize[3], self.device)?; // [A, 4]
        let anchor_boxes = boxes_from_tensor(&anchors)?;
        let rpn_sampling = RpnSampling {
            matcher: &self.config.rpn_matcher,
            batch_size_per_image: self.config.rpn_batch_size_per_image,
            positive_fraction: self.config.rpn_positive_fraction,
        };
        let losses = rpn_losses(
            (&rpn.objectness, &rpn.deltas),
            (&anchors, &anchor_boxes),
            targets,
            &rpn_sampling,
            self.device,
        )?;
        Ok((rpn, anchors, losses))
    }

    /// How the RoI heads sample the proposals in training.
    fn roi_sampling(&self) -> RoiSampling<'_> {
        RoiSampling {
            proposals: &self.config.proposals_train,
            matcher: &self.config.roi_matcher,
            batch_size_per_image: self.config.roi_batch_size_per_image,
            positive_fraction: self.config.roi_positive_fraction,
        }
    }

    /// The box stage of training on the sampled RoIs (at least one): class and box losses,
    /// and AFF-C's on the positives.
    fn box_train(
        &self,
        features: &Tensor,
        samples: &RoiSamples,
        targets: &[DetTarget],
        zero: &dyn Fn() -> Tensor,
    ) -> Result<BoxStage> {
        let heads = &self.config.heads;
        let k = samples.labels.len() as i64;
        let rois = Tensor::from_slice(&samples.rois)
            .view([k, 5])
            .to_device(self.device);
        let box_features = roi_align(features, &rois, &self.box_roi_params())?;
        let out = self.heads.forward_boxes(&box_features)?;
        let (classifier, box_reg) = box_losses(
            &out,
            samples,
            targets,
            heads.num_object_classes,
            self.device,
        )?;
        let pos_rows = samples.positive_rows(self.device);
        let pos_affordance = out
            .affordance_logits
            .as_ref()
            .map(|l| l.index_select(0, &pos_rows)); // [P, N]
        let affordance_class = match &pos_affordance {
            None => None,
            Some(_) if samples.positives.is_empty() => Some(zero()),
            Some(logits) => Some(affordance_presence_loss(
                logits,
                samples,
                targets,
                heads.num_affordances,
                self.device,
            )?),
        };
        Ok(BoxStage {
            rois,
            pos_rows,
            pos_affordance,
            classifier,
            box_reg,
            affordance_class,
        })
    }

    /// The mask stage of training: the mask loss of (at most
    /// [`AffordanceNetConfig::mask_rois_per_image`] per image of) the positive RoIs, fused
    /// with their AFF-C logits in the fusion mode; 0 without positives.
    fn mask_train(
        &self,
        mask_level: &Tensor,
        boxes: &BoxStage,
        samples: &RoiSamples,
        targets: &[DetTarget],
        zero: &dyn Fn() -> Tensor,
    ) -> Result<Tensor> {
        if samples.positives.is_empty() {
            return Ok(zero());
        }
        let chosen = mask_positives(samples, targets.len(), self.config.mask_rois_per_image)?;
        let chosen_t = Tensor::from_slice(&chosen.iter().map(|&q| q as i64).collect::<Vec<_>>())
            .to_device(self.device);
        let mask_rois = boxes
            .rois
            .index_select(0, &boxes.pos_rows.index_select(0, &chosen_t));
        let mask_features = roi_align(mask_level, &mask_rois, &self.mask_roi_params())?;
        let mask_affordance = boxes
            .pos_affordance
            .as_ref()
            .map(|l| l.index_select(0, &chosen_t));
        let logits = self
            .heads
            .forward_masks(&mask_features, mask_affordance.as_ref())?; // [M, N+1, S, S]
        let s = self.config.heads.mask_size() as usize;
        mask_loss(
            &logits,
            &mask_targets(samples, &chosen, targets, s, self.device),
        )
    }

    /// Detections of one image, best first (inference: batch norm in eval mode, no grad).
    ///
    /// # Shapes
    /// `image` `[1, 3, H, W]` or `[3, H, W]`, float RGB in [0, 1]; masks are `W`x`H`.
    pub fn detect(&self, image: &Tensor) -> Result<Vec<Detection>> {
        let (image, input) = self.single_image(image)?;
        tch::no_grad(|| self.detect_one(&image, input, input))
    }

    /// [`Self::detect`] with boxes and masks in the pixels of `frame`, an image of the same
    /// view at another size (each axis scaled on its own). The masks' probabilities are
    /// pasted at `frame`'s resolution, as torchvision's `GeneralizedRCNNTransform.postprocess`
    /// pastes them at the original image's size, rather than labels pasted at the input's
    /// size and upsampled: a thin band keeps sub-pixel edges at the finer size.
    pub fn detect_at(&self, image: &Tensor, frame: ImageSize) -> Result<Vec<Detection>> {
        let (image, input) = self.single_image(image)?;
        tch::no_grad(|| self.detect_one(&image, input, frame))
    }

    /// `image` as a batch of one (`[1, 3, H, W]`), with its size.
    fn single_image(&self, image: &Tensor) -> Result<(Tensor, ImageSize)> {
        let image = if image.dim() == 3 {
            image.unsqueeze(0)
        } else {
            image.shallow_clone()
        };
        match self.backbone.check_input(&image) {
            Ok([1, _, h, w]) => Ok((image, ImageSize::new(w as usize, h as usize))),
            _ => Err(NetsError::InputShape {
                name: "image".into(),
                expected: "[1, 3, H, W] or [3, H, W] (float RGB in [0, 1])".into(),
                actual: image.size(),
            }),
        }
    }

    /// `[K, 4]` boxes as RoIs of batch image 0 (`[K, 5]`, RoIAlign's layout).
    fn rois_of_image0(&self, boxes: &Tensor) -> Tensor {
        let m = boxes.size()[0];
        Tensor::cat(
            &[
                Tensor::zeros([m, 1], (Kind::Float, self.device)),
                boxes.shallow_clone(),
            ],
            1,
        )
    }

    /// The affordance classifier and masks of given boxes instead of detected ones (the
    /// second stage alone): scores an upper bound of the detector with ground-truth boxes,
    /// and serves boxes from another detector.
    ///
    /// # Shapes
    /// `image` as [`Self::detect`]; `boxes` in its pixels.
    pub fn detect_in_boxes(&self, image: &Tensor, boxes: &[ScoredBox]) -> Result<Vec<Detection>> {
        let (image, input) = self.single_image(image)?;
        self.instances_in_boxes(&image, boxes, input, input)
    }

    /// [`Self::detect_in_boxes`] for `frame`, an image of the same view at another size
    /// ([`Self::detect_at`]): `boxes` are in `frame`'s pixels, and so are the results. The
    /// boxes are brought to `image`'s pixels by the same [`FrameScale`] that brings the
    /// results back, so a box comes back as given up to rounding.
    pub fn detect_in_boxes_at(
        &self,
        image: &Tensor,
        boxes: &[ScoredBox],
        frame: ImageSize,
    ) -> Result<Vec<Detection>> {
        let (image, input) = self.single_image(image)?;
        let scale = FrameScale::between(input, frame);
        let boxes: Vec<ScoredBox> = boxes
            .iter()
            .map(|b| ScoredBox {
                box_xyxy: scale.to_input(b.box_xyxy),
                ..*b
            })
            .collect();
        self.instances_in_boxes(&image, &boxes, input, frame)
    }

    /// The second stage on `boxes` of the batch-of-one `image` (`input`-sized), results in
    /// `frame`'s pixels.
    fn instances_in_boxes(
        &self,
        image: &Tensor,
        boxes: &[ScoredBox],
        input: ImageSize,
        frame: ImageSize,
    ) -> Result<Vec<Detection>> {
        if boxes.is_empty() {
            return Ok(Vec::new());
        }
        tch::no_grad(|| {
            let features = self.features(image, false)?;
            self.instances(&features, boxes, input, frame)
        })
    }

    /// Detections of `image` (`input`-sized) with boxes and masks in `frame`'s pixels.
    fn detect_one(
        &self,
        image: &Tensor,
        input: ImageSize,
        frame: ImageSize,
    ) -> Result<Vec<Detection>> {
        let (h, w) = (input.height as i64, input.width as i64);
        let heads = &self.config.heads;
        let features = self.features(image, false)?;
        let fsize = features.detection.size();
        let rpn = self.rpn.forward(&features.detection)?;
        let anchors = self
            .config
            .anchors
            .grid_anchors(fsize[2], fsize[3], self.device)?;
        let proposals = select_proposals(
            &rpn.objectness.get(0),
            &rpn.deltas.get(0),
            &anchors,
            [h, w],
            &self.config.proposals_test,
        )?;
        let k = proposals.boxes.size()[0];
        if k == 0 {
            return Ok(Vec::new());
        }
        let box_features = roi_align(
            &features.detection,
            &self.rois_of_image0(&proposals.boxes),
            &self.box_roi_params(),
        )?;
        let out = self.heads.forward_boxes(&box_features)?;
        let c = heads.num_object_classes;
        let scores = out.class_logits.softmax(-1, Kind::Float); // [K, C]
        let reference = proposals
            .boxes
            .unsqueeze(1)
            .expand([k, c, 4], false)
            .reshape([k * c, 4]);
        let decoded =
            BoxCoder::roi_heads().decode(&out.box_deltas.reshape([k * c, 4]), &reference)?;
        let boxes = boxes_from_tensor(&decoded)?;
        let scores = detection_scores(
            &Vec::<f32>::try_from(scores.to_device(Device::Cpu).reshape([-1]))?,
            c as usize,
            self.config.detection_score,
        );
        let kept = select_detections(
            &boxes,
            &scores,
            c as usize,
            input,
            &self.config.detection_params(),
        )?;
        if kept.is_empty() {
            return Ok(Vec::new());
        }
        self.instances(&features, &kept, input, frame)
    }

    /// The affordance classifier and the mask head on the final boxes `kept` (in `input`'s
    /// pixels), returned with boxes and masks in `frame`'s pixels ([`Self::detect_at`]).
    fn instances(
        &self,
        features: &LevelFeatures,
        kept: &[ScoredBox],
        input: ImageSize,
        frame: ImageSize,
    ) -> Result<Vec<Detection>> {
        let heads = &self.config.heads;
        let d = kept.len() as i64;
        let final_boxes =
            Tensor::from_slice(&kept.iter().map(|s| s.box_xyxy).collect::<Vec<_>>().concat())
                .view([d, 4])
                .to_device(self.device);
        let rois = self.rois_of_image0(&final_boxes);
        let box_features = roi_align(&features.detection, &rois, &self.box_roi_params())?;
        let mask_features = roi_align(&features.mask, &rois, &self.mask_roi_params())?;
        let out = self.heads.forward(&box_features, &mask_features)?;
        let n = heads.num_affordances;
        let affordance = match &out.affordance_logits {
            Some(l) => Some(Vec::<f32>::try_from(
                l.sigmoid().to_device(Device::Cpu).reshape([-1]),
            )?),
            None => None,
        };
        let s = out.mask_logits.size()[2] as usize;
        let channels = (n + 1) as usize;
        let probs = Vec::<f32>::try_from(
            out.mask_logits
                .softmax(1, Kind::Float)
                .to_device(Device::Cpu)
                .contiguous()
                .reshape([-1]),
        )?;
        let per = channels * s * s;
        let scale = FrameScale::between(input, frame);
        kept.iter()
            .enumerate()
            .map(|(i, sb)| {
                let box_xyxy = scale.to_frame(sb.box_xyxy);
                Ok(Detection {
                    box_xyxy,
                    score: sb.score,
                    class_id: sb.class_id,
                    affordance_scores: affordance
                        .as_ref()
                        .map(|a| a[i * n as usize..(i + 1) * n as usize].to_vec()),
                    mask: paste_mask(
                        &probs[i * per..(i + 1) * per],
                        channels,
                        s,
                        box_xyxy,
                        frame,
                        self.mask_foreground_log_offset,
                    )?,
                })
            })
            .collect()
    }
}

/// Frame pixels per input pixel, per axis: the one conversion between the network's input
/// and the frame it reports in (exactly 1 when the frame is the input, so boxes pass
/// unchanged).
#[derive(Debug, Clone, Copy, PartialEq)]
struct FrameScale {
    x: f32,
    y: f32,
}

impl FrameScale {
    fn between(input: ImageSize, frame: ImageSize) -> Self {
        Self {
            x: frame.width as f32 / input.width as f32,
            y: frame.height as f32 / input.height as f32,
        }
    }

    /// An `(x1, y1, x2, y2)` box from input to frame pixels.
    fn to_frame(self, [x1, y1, x2, y2]: [f32; 4]) -> [f32; 4] {
        [x1 * self.x, y1 * self.y, x2 * self.x, y2 * self.y]
    }

    /// An `(x1, y1, x2, y2)` box from frame to input pixels.
    fn to_input(self, [x1, y1, x2, y2]: [f32; 4]) -> [f32; 4] {
        [x1 / self.x, y1 / self.y, x2 / self.x, y2 / self.y]
    }
}
