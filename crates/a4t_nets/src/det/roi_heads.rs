//! The RoI heads' training half, as torchvision 0.26's `roi_heads.py` has it: RoI sampling
//! from the proposals (ground-truth boxes appended, matched at IoU 0.5, balanced), and the
//! heads' losses: class cross-entropy on every sampled RoI, smooth L1 of the true class's
//! deltas on the positives, A4T's AFF-C loss on the positives, the affordance masks on at
//! most `mask_rois_per_image` positives of each image. [`crate::det::AffordanceNet`]'s
//! `forward_train` composes them; the heads themselves are in [`crate::det::affordance`].

use tch::{Device, Reduction, Tensor};

use crate::det::affordance::{BoxHeadOutput, affordance_class_loss, mask_target};
use crate::det::box_coder::{BoxCoder, SMOOTH_L1_BETA};
use crate::det::matcher::{Match, Matcher};
use crate::det::nms::boxes_from_tensor;
use crate::det::rpn::{ProposalParams, RpnOutput, select_proposals};
use crate::det::targets::{DetTarget, match_boxes, random_subset, sample_balanced};
use crate::error::Result;

/// How the RoIs of a batch are sampled for the heads' losses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RoiSampling<'a> {
    /// The training proposals taken from the RPN per image.
    pub proposals: &'a ProposalParams,
    /// Proposal ↔ ground-truth matching.
    pub matcher: &'a Matcher,
    /// RoIs sampled per image.
    pub batch_size_per_image: usize,
    /// Largest positive share of them.
    pub positive_fraction: f64,
}

/// The RoIs sampled for the head losses of a batch.
#[derive(Debug, Default)]
pub(crate) struct RoiSamples {
    /// `(batch index, x1, y1, x2, y2)` of every sampled RoI, positives of each image first.
    pub rois: Vec<f32>,
    /// Object class of every sampled RoI (0 = background).
    pub labels: Vec<i64>,
    /// Positives: (row in the sampled RoIs, image, ground-truth index, proposal box).
    pub positives: Vec<(usize, usize, usize, [f32; 4])>,
}

impl RoiSamples {
    /// Rows of the positives among the sampled RoIs, on `device`.
    pub fn positive_rows(&self, device: Device) -> Tensor {
        let rows: Vec<i64> = self.positives.iter().map(|s| s.0 as i64).collect();
        Tensor::from_slice(&rows).to_device(device)
    }
}

/// Samples the RoIs of every image: its training proposals from the RPN's output
/// (`rpn`, over `anchors`, on an `[h, w]` image) with its ground-truth boxes appended,
/// matched and balanced.
pub(crate) fn sample_rois(
    rpn: &RpnOutput,
    anchors: &Tensor,
    [h, w]: [i64; 2],
    targets: &[DetTarget],
    sampling: &RoiSampling<'_>,
) -> Result<RoiSamples> {
    let mut samples = RoiSamples::default();
    for (i, t) in targets.iter().enumerate() {
        let i64_i = i as i64;
        let proposals = select_proposals(
            &rpn.objectness.get(i64_i),
            &rpn.deltas.get(i64_i),
            anchors,
            [h, w],
            sampling.proposals,
        )?;
        let mut boxes = boxes_from_tensor(&proposals.boxes)?;
        boxes.extend_from_slice(&t.boxes);
        let matches = match_boxes(&t.boxes, &boxes, sampling.matcher)?;
        let (pos, neg) = sample_balanced(
            &matches,
            sampling.batch_size_per_image,
            sampling.positive_fraction,
        )?;
        for (j, is_pos) in pos
            .iter()
            .map(|&j| (j, true))
            .chain(neg.iter().map(|&j| (j, false)))
        {
            let row = samples.labels.len();
            let b = boxes[j];
            samples.rois.extend([i as f32, b[0], b[1], b[2], b[3]]);
            match (is_pos, matches[j]) {
                (true, Match::Gt(g)) => {
                    samples.labels.push(t.classes[g]);
                    samples.positives.push((row, i, g, b));
                }
                _ => samples.labels.push(0),
            }
        }
    }
    Ok(samples)
}

/// The box head's losses: class cross-entropy over the `k` sampled RoIs, and smooth L1
/// (β = 1/9) of the true class's deltas on the positives, summed and divided by `k`, for
/// `classes` object classes.
pub(crate) fn box_losses(
    out: &BoxHeadOutput,
    samples: &RoiSamples,
    targets: &[DetTarget],
    classes: i64,
    device: Device,
) -> Result<(Tensor, Tensor)> {
    let k = samples.labels.len() as i64;
    let labels = Tensor::from_slice(&samples.labels).to_device(device);
    let classifier = out.class_logits.cross_entropy_for_logits(&labels);
    // Class-specific deltas of the positives: row r, class l is r·C + l of [K·C, 4].
    let delta_rows: Vec<i64> = samples
        .positives
        .iter()
        .map(|s| s.0 as i64 * classes + samples.labels[s.0])
        .collect();
    let flat = |v: Vec<[f32; 4]>| {
        Tensor::from_slice(&v.concat())
            .view([-1, 4])
            .to_device(device)
    };
    let gt_boxes = flat(
        samples
            .positives
            .iter()
            .map(|&(_, i, g, _)| targets[i].boxes[g])
            .collect(),
    );
    let pos_boxes = flat(samples.positives.iter().map(|s| s.3).collect());
    let box_targets = BoxCoder::roi_heads().encode(&gt_boxes, &pos_boxes)?;
    let box_reg = out
        .box_deltas
        .reshape([k * classes, 4])
        .index_select(0, &Tensor::from_slice(&delta_rows).to_device(device))
        .smooth_l1_loss(&box_targets, Reduction::Sum, SMOOTH_L1_BETA)
        / k as f64;
    Ok((classifier, box_reg))
}

/// A4T's AFF-C loss on the positives' affordance logits `logits` `[P, N]`: mean binary
/// cross-entropy against their instance's affordance presence (`affordances` = N).
pub(crate) fn affordance_presence_loss(
    logits: &Tensor,
    samples: &RoiSamples,
    targets: &[DetTarget],
    affordances: i64,
    device: Device,
) -> Result<Tensor> {
    let p = samples.positives.len() as i64;
    let presence: Vec<f32> = samples
        .positives
        .iter()
        .flat_map(|&(_, i, g, _)| targets[i].affordance_presence[g].iter().copied())
        .collect();
    let presence = Tensor::from_slice(&presence)
        .view([p, affordances])
        .to_device(device);
    affordance_class_loss(logits, &presence)
}

/// At most `per_image` positives of each image, as indices into `samples.positives`: the
/// RoIs the mask loss is computed on.
pub(crate) fn mask_positives(
    samples: &RoiSamples,
    images: usize,
    per_image: usize,
) -> Result<Vec<usize>> {
    let mut chosen = Vec::new();
    for i in 0..images {
        let of_image: Vec<usize> = (0..samples.positives.len())
            .filter(|&q| samples.positives[q].1 == i)
            .collect();
        chosen.extend(random_subset(&of_image, per_image)?);
    }
    Ok(chosen)
}

/// The mask targets of the `chosen` positives: each one's matched instance's affordance
/// ids cut to its RoI at `s`x`s`, as `[M, s, s]` on `device`.
pub(crate) fn mask_targets(
    samples: &RoiSamples,
    chosen: &[usize],
    targets: &[DetTarget],
    s: usize,
    device: Device,
) -> Tensor {
    // Each instance's own affordance ids, built once per instance that has positives.
    let mut instance_maps = std::collections::HashMap::new();
    let mut ids = Vec::with_capacity(chosen.len() * s * s);
    for &(_, i, g, b) in chosen.iter().map(|&q| &samples.positives[q]) {
        let labels = instance_maps
            .entry((i, g))
            .or_insert_with(|| targets[i].instance_affordance(g));
        ids.extend(mask_target(labels, b, targets[i].boxes[g], s));
    }
    Tensor::from_slice(&ids)
        .view([chosen.len() as i64, s as i64, s as i64])
        .to_device(device)
}
