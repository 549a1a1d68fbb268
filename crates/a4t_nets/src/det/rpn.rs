//! Region proposal network pieces (Faster R-CNN, Ren et al. 2015, Section 3.1), as
//! torchvision 0.26 `models/detection/rpn.py` and `_utils.py`: the head (3x3 conv + ReLU,
//! then 1x1 objectness and 1x1 box deltas), proposal filtering (top-k by objectness,
//! decode, clip, drop tiny boxes, NMS, top-k), and the RPN's anchor sampling and losses.
//! Anchors are labelled by the IoU [`Matcher`] of [`crate::det::matcher`].

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Device, Kind, Reduction, Tensor};

use crate::det::box_coder::{BoxCoder, SMOOTH_L1_BETA};
use crate::det::matcher::{Match, Matcher};
use crate::det::nms::{boxes_from_tensor, nms};
use crate::det::targets::{DetTarget, match_boxes, sample_balanced};
use crate::error::{NetsError, Result};
use crate::layers::nchw;

/// The RPN head, with torchvision's variable names (`conv.0.0`, `cls_logits`, `bbox_pred`)
/// and initialisation (normal, std 0.01, zero bias).
#[derive(Debug)]
pub struct RpnHead {
    conv: nn::Conv2D,
    cls_logits: nn::Conv2D,
    bbox_pred: nn::Conv2D,
    anchors_per_cell: i64,
}

/// The RPN head's outputs for one feature map, flattened in anchor order (cell-major, then
/// the cell's anchors, as [`crate::det::AnchorGenerator::grid_anchors`]).
#[derive(Debug)]
pub struct RpnOutput {
    /// Objectness logits `[N, H·W·A]`.
    pub objectness: Tensor,
    /// Box deltas `[N, H·W·A, 4]` against the anchors.
    pub deltas: Tensor,
}

impl RpnHead {
    /// A head over `in_channels` features with `anchors_per_cell` anchors per cell.
    pub fn new(path: nn::Path, in_channels: i64, anchors_per_cell: i64) -> Self {
        let config = nn::ConvConfig {
            padding: 1,
            ws_init: nn::Init::Randn {
                mean: 0.0,
                stdev: 0.01,
            },
            bs_init: nn::Init::Const(0.0),
            ..Default::default()
        };
        let one = nn::ConvConfig {
            padding: 0,
            ..config
        };
        Self {
            conv: nn::conv2d(&path / "conv" / 0 / 0, in_channels, in_channels, 3, config),
            cls_logits: nn::conv2d(&path / "cls_logits", in_channels, anchors_per_cell, 1, one),
            bbox_pred: nn::conv2d(
                &path / "bbox_pred",
                in_channels,
                4 * anchors_per_cell,
                1,
                one,
            ),
            anchors_per_cell,
        }
    }

    /// Objectness and deltas of `features` `[N, C, H, W]`.
    pub fn forward(&self, features: &Tensor) -> Result<RpnOutput> {
        let Some([n, _, h, w]) = nchw(features) else {
            return Err(NetsError::InputShape {
                name: "features".into(),
                expected: "[N, C, H, W]".into(),
                actual: features.size(),
            });
        };
        let a = self.anchors_per_cell;
        let t = self.conv.forward(features).relu();
        let objectness = self
            .cls_logits
            .forward(&t)
            .permute([0, 2, 3, 1])
            .reshape([n, h * w * a]);
        let deltas = self
            .bbox_pred
            .forward(&t)
            .view([n, a, 4, h, w])
            .permute([0, 3, 4, 1, 2])
            .reshape([n, h * w * a, 4]);
        Ok(RpnOutput { objectness, deltas })
    }
}

/// Proposal selection knobs (torchvision's defaults for training in brackets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProposalParams {
    /// Boxes kept by objectness before NMS (2000).
    pub pre_nms_top_n: usize,
    /// Boxes kept after NMS (2000).
    pub post_nms_top_n: usize,
    /// NMS IoU threshold (0.7).
    pub nms_threshold: f32,
    /// Minimum width and height in pixels (1e-3).
    pub min_size: f32,
    /// Minimum objectness probability (0).
    pub score_threshold: f32,
}

impl Default for ProposalParams {
    fn default() -> Self {
        Self {
            pre_nms_top_n: 2000,
            post_nms_top_n: 2000,
            nms_threshold: 0.7,
            min_size: 1e-3,
            score_threshold: 0.0,
        }
    }
}

/// The proposals of one image: boxes `[P, 4]` and objectness probabilities `[P]`, detached.
#[derive(Debug)]
pub struct Proposals {
    /// `(x1, y1, x2, y2)` boxes clipped to the image.
    pub boxes: Tensor,
    /// Sigmoid of the objectness logits.
    pub scores: Tensor,
}

/// Proposals of one image from its objectness logits `[A_total]`, deltas `[A_total, 4]` and
/// anchors `[A_total, 4]`, for an image of `height`x`width` pixels (torchvision's
/// `filter_proposals` for one feature level).
pub fn select_proposals(
    objectness: &Tensor,
    deltas: &Tensor,
    anchors: &Tensor,
    image_size: [i64; 2],
    params: &ProposalParams,
) -> Result<Proposals> {
    let n = anchors.size()[0];
    if objectness.size() != [n] || deltas.size() != [n, 4] {
        return Err(NetsError::InputShape {
            name: "objectness/deltas".into(),
            expected: format!("[{n}] and [{n}, 4] (one per anchor)"),
            actual: [objectness.size(), deltas.size()].concat(),
        });
    }
    let (objectness, deltas, anchors) = (objectness.detach(), deltas.detach(), anchors.detach());
    let top = (params.pre_nms_top_n as i64).min(n);
    let (logits, idx) = objectness.topk(top, 0, true, true);
    let boxes = BoxCoder::rpn().decode(
        &deltas.index_select(0, &idx),
        &anchors.index_select(0, &idx),
    )?;
    let [h, w] = image_size;
    let x = boxes.narrow(1, 0, 1).clamp(0.0, w as f64);
    let y = boxes.narrow(1, 1, 1).clamp(0.0, h as f64);
    let x2 = boxes.narrow(1, 2, 1).clamp(0.0, w as f64);
    let y2 = boxes.narrow(1, 3, 1).clamp(0.0, h as f64);
    let boxes = Tensor::cat(&[x, y, x2, y2], 1);
    let scores = logits.sigmoid();
    let cpu_boxes = boxes_from_tensor(&boxes)?;
    let cpu_scores = Vec::<f32>::try_from(scores.to_device(Device::Cpu).to_kind(Kind::Float))?;
    let candidates: Vec<usize> = (0..cpu_boxes.len())
        .filter(|&i| {
            let b = cpu_boxes[i];
            b[2] - b[0] >= params.min_size
                && b[3] - b[1] >= params.min_size
                && cpu_scores[i] >= params.score_threshold
        })
        .collect();
    let kb: Vec<[f32; 4]> = candidates.iter().map(|&i| cpu_boxes[i]).collect();
    let ks: Vec<f32> = candidates.iter().map(|&i| cpu_scores[i]).collect();
    let mut keep: Vec<i64> = nms(&kb, &ks, params.nms_threshold)?
        .into_iter()
        .map(|k| candidates[k] as i64)
        .collect();
    keep.truncate(params.post_nms_top_n);
    let keep = Tensor::from_slice(&keep).to_device(boxes.device());
    Ok(Proposals {
        boxes: boxes.index_select(0, &keep),
        scores: scores.index_select(0, &keep),
    })
}

/// How anchors are sampled for the RPN losses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RpnSampling<'a> {
    /// Anchor ↔ ground-truth matching.
    pub matcher: &'a Matcher,
    /// Anchors sampled per image.
    pub batch_size_per_image: usize,
    /// Largest positive share of them.
    pub positive_fraction: f64,
}

/// The RPN's objectness and box losses over the sampled anchors of all images
/// (torchvision's `rpn.py`): binary cross-entropy on the sampled objectness logits (mean),
/// smooth L1 (β = 1/9) on the positives' deltas, summed and divided by the number of
/// sampled anchors. `objectness` `[N, A]`, `deltas` `[N, A, 4]`, `anchors` `[A, 4]` (and
/// the same as `anchor_boxes`).
pub(crate) fn rpn_losses(
    (objectness, deltas): (&Tensor, &Tensor),
    (anchors, anchor_boxes): (&Tensor, &[[f32; 4]]),
    targets: &[DetTarget],
    sampling: &RpnSampling<'_>,
    device: Device,
) -> Result<(Tensor, Tensor)> {
    let a = anchor_boxes.len();
    let mut sampled: Vec<i64> = Vec::new();
    let mut labels: Vec<f32> = Vec::new();
    let mut positives: Vec<i64> = Vec::new();
    let mut pos_anchor: Vec<i64> = Vec::new();
    let mut pos_gt: Vec<[f32; 4]> = Vec::new();
    for (i, t) in targets.iter().enumerate() {
        let matches = match_boxes(&t.boxes, anchor_boxes, sampling.matcher)?;
        let (pos, neg) = sample_balanced(
            &matches,
            sampling.batch_size_per_image,
            sampling.positive_fraction,
        )?;
        for &j in &pos {
            let Match::Gt(g) = matches[j] else {
                continue;
            };
            sampled.push((i * a + j) as i64);
            labels.push(1.0);
            positives.push((i * a + j) as i64);
            pos_anchor.push(j as i64);
            pos_gt.push(t.boxes[g]);
        }
        for &j in &neg {
            sampled.push((i * a + j) as i64);
            labels.push(0.0);
        }
    }
    let index = |v: &[i64]| Tensor::from_slice(v).to_device(device);
    let logits = objectness.reshape([-1]).index_select(0, &index(&sampled));
    let labels = Tensor::from_slice(&labels).to_device(device);
    let objectness_loss = if sampled.is_empty() {
        objectness.sum(Kind::Float) * 0.0
    } else {
        logits.binary_cross_entropy_with_logits::<Tensor>(&labels, None, None, Reduction::Mean)
    };
    let pred = deltas.reshape([-1, 4]).index_select(0, &index(&positives));
    let gt = Tensor::from_slice(&pos_gt.concat())
        .view([-1, 4])
        .to_device(device);
    let reference = anchors.index_select(0, &index(&pos_anchor));
    let box_targets = BoxCoder::rpn().encode(&gt, &reference)?;
    let box_loss = pred.smooth_l1_loss(&box_targets, Reduction::Sum, SMOOTH_L1_BETA)
        / sampled.len().max(1) as f64;
    Ok((objectness_loss, box_loss))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_head_shapes_and_names() {
        let vs = nn::VarStore::new(Device::Cpu);
        let head = RpnHead::new(vs.root() / "rpn", 8, 3);
        let out = head
            .forward(&Tensor::rand([2, 8, 5, 7], (Kind::Float, Device::Cpu)))
            .unwrap();
        assert_eq!(out.objectness.size(), [2, 5 * 7 * 3]);
        assert_eq!(out.deltas.size(), [2, 5 * 7 * 3, 4]);
        let vars = vs.variables();
        assert_eq!(vars["rpn.conv.0.0.weight"].size(), [8, 8, 3, 3]);
        assert_eq!(vars["rpn.cls_logits.weight"].size(), [3, 8, 1, 1]);
        assert_eq!(vars["rpn.bbox_pred.bias"].size(), [12]);
    }

    /// The flattening matches the anchor order: anchor a of cell (y, x) is row (y·W + x)·A + a,
    /// and its 4 deltas are channels 4a..4a+4 of the 1x1 box conv.
    #[test]
    fn test_flattening_matches_anchor_order() {
        let vs = nn::VarStore::new(Device::Cpu);
        let head = RpnHead::new(vs.root(), 4, 2);
        let feats = Tensor::rand([1, 4, 3, 5], (Kind::Float, Device::Cpu));
        let out = head.forward(&feats).unwrap();
        let t = head.conv.forward(&feats).relu();
        let raw_cls = head.cls_logits.forward(&t); // [1, 2, 3, 5]
        let raw_box = head.bbox_pred.forward(&t); // [1, 8, 3, 5]
        let (y, x, a) = (2, 3, 1);
        let row = (y * 5 + x) * 2 + a;
        let want = raw_cls.double_value(&[0, a, y, x]);
        assert!((out.objectness.double_value(&[0, row]) - want).abs() < 1e-7);
        for j in 0..4 {
            let want = raw_box.double_value(&[0, 4 * a + j, y, x]);
            assert!((out.deltas.double_value(&[0, row, j]) - want).abs() < 1e-7);
        }
    }

    /// Three anchors with zero deltas: the best (highest logit) anchor suppresses its
    /// neighbour (IoU 0.82), a distant one survives, boxes are clipped to the image.
    #[test]
    fn test_select_proposals_by_hand() {
        let anchors =
            Tensor::from_slice(&[0f32, 0., 10., 10., 1., 0., 11., 10., 30., 30., 50., 50.])
                .view([3, 4]);
        let deltas = Tensor::zeros([3, 4], (Kind::Float, Device::Cpu));
        let logits = Tensor::from_slice(&[2.0f32, 3.0, 1.0]);
        let p = select_proposals(
            &logits,
            &deltas,
            &anchors,
            [40, 45],
            &ProposalParams::default(),
        )
        .unwrap();
        let boxes = Vec::<f32>::try_from(p.boxes.view([-1])).unwrap();
        assert_eq!(boxes, [1., 0., 11., 10., 30., 30., 45., 40.]);
        let scores = Vec::<f32>::try_from(p.scores).unwrap();
        assert!((scores[0] - 1.0 / (1.0 + (-3.0f32).exp())).abs() < 1e-6);
        // post_nms_top_n keeps the best one only; pre_nms_top_n = 1 sees only anchor 1.
        let one = ProposalParams {
            post_nms_top_n: 1,
            ..Default::default()
        };
        assert_eq!(
            select_proposals(&logits, &deltas, &anchors, [40, 45], &one)
                .unwrap()
                .boxes
                .size(),
            [1, 4]
        );
        // A box clipped to zero width is dropped by min_size.
        let outside = Tensor::from_slice(&[60f32, 0., 70., 10.]).view([1, 4]);
        let p = select_proposals(
            &Tensor::from_slice(&[1f32]),
            &Tensor::zeros([1, 4], (Kind::Float, Device::Cpu)),
            &outside,
            [40, 45],
            &ProposalParams::default(),
        )
        .unwrap();
        assert_eq!(p.boxes.size(), [0, 4]);
    }
}
