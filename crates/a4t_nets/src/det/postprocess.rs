//! From RoI-head outputs to detections (torchvision 0.26 `roi_heads.py`,
//! `postprocess_detections` and `paste_masks_in_image`): per-class boxes with a score
//! threshold, small-box removal, per-class NMS and top-k; then each instance's 112x112
//! affordance probabilities pasted into a full-image label map, and all instances painted
//! into one affordance map.

use a4t_core::{ImageSize, LabelMap};
use serde::{Deserialize, Serialize};

use crate::det::nms::batched_nms;
use crate::error::{NetsError, Result};

/// One detected instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// `(x1, y1, x2, y2)` in pixels, clipped to the image.
    pub box_xyxy: [f32; 4],
    /// Softmax probability of `class_id`, or `1 − P(background)` (see [`DetectionScore`]).
    pub score: f32,
    /// Object class, `1..num_object_classes`.
    pub class_id: i64,
    /// The affordance classifier's sigmoids `A_c` (N values); `None` without AFF-C.
    pub affordance_scores: Option<Vec<f32>>,
    /// Full-image affordance ids of this instance (0 = background, and outside the box).
    pub mask: LabelMap,
}

/// How a RoI's class probabilities become detection scores.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectionScore {
    /// torchvision's: every object class with its own softmax probability, per-class NMS.
    #[default]
    Class,
    /// One candidate per RoI, the most likely object class, scored by the probability of
    /// being any object, `1 − P(background)`, with NMS across classes. The affordance map
    /// does not care which kind of container it is, and a softmax spread over similar
    /// kinds (disposable vs highball cup) keeps every class probability low although the
    /// RoI is surely an object (the "objectness" of Faster R-CNN's class-agnostic variants;
    /// Ren et al., NeurIPS 2015, Section 3.1, scores RPN boxes the same way).
    Objectness,
}

/// Rewrites RoI-major softmax `probs` (`[K·C]`, column 0 the background) per `scoring`:
/// for [`DetectionScore::Objectness`] each RoI keeps only its most likely object class,
/// scored `1 − P(background)`, and every other entry becomes 0.
pub fn detection_scores(probs: &[f32], num_classes: usize, scoring: DetectionScore) -> Vec<f32> {
    match scoring {
        DetectionScore::Class => probs.to_vec(),
        DetectionScore::Objectness => {
            let mut out = vec![0.0; probs.len()];
            if num_classes < 2 {
                return out;
            }
            for (row, dst) in probs
                .chunks_exact(num_classes)
                .zip(out.chunks_exact_mut(num_classes))
            {
                let best = (1..num_classes)
                    .max_by(|&a, &b| row[a].total_cmp(&row[b]))
                    .unwrap_or(1);
                dst[best] = 1.0 - row[0];
            }
            out
        }
    }
}

/// Knobs of [`select_detections`] (torchvision's `box_score_thresh`, `box_nms_thresh`,
/// `box_detections_per_img`, and the 1e-2 of its `remove_small_boxes` call).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectionParams {
    /// Keep class scores strictly above this (0.05).
    pub score_threshold: f32,
    /// Per-class NMS IoU threshold (0.5).
    pub nms_threshold: f32,
    /// Detections kept per image, best first (100).
    pub max_detections: usize,
    /// Minimum width and height in pixels (1e-2).
    pub min_size: f32,
    /// NMS across classes instead of per class (with [`DetectionScore::Objectness`]).
    pub class_agnostic_nms: bool,
}

/// A candidate detection before masks: box, score, class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoredBox {
    /// `(x1, y1, x2, y2)` clipped to the image.
    pub box_xyxy: [f32; 4],
    /// Class probability.
    pub score: f32,
    /// Object class (never 0).
    pub class_id: i64,
}

/// torchvision's `postprocess_detections` for one image: `boxes[k·C + c]` is RoI k decoded
/// with class c's deltas and `scores[k·C + c]` its softmax probability; the background
/// column c = 0 is dropped, boxes are clipped to `size`, and the survivors of the score
/// threshold, the size filter and per-class (or class-agnostic) NMS are returned by
/// decreasing score.
pub fn select_detections(
    boxes: &[[f32; 4]],
    scores: &[f32],
    num_classes: usize,
    size: ImageSize,
    params: &DetectionParams,
) -> Result<Vec<ScoredBox>> {
    if boxes.len() != scores.len() || num_classes == 0 || !boxes.len().is_multiple_of(num_classes) {
        return Err(NetsError::InputShape {
            name: "boxes/scores".into(),
            expected: format!("[K·{num_classes}] each (one per RoI and class)"),
            actual: vec![boxes.len() as i64, scores.len() as i64],
        });
    }
    let (w, h) = (size.width as f32, size.height as f32);
    let mut candidates = Vec::new();
    for (i, (b, &score)) in boxes.iter().zip(scores).enumerate() {
        let class_id = (i % num_classes) as i64;
        if class_id == 0 || score <= params.score_threshold || !score.is_finite() {
            continue;
        }
        let b = [
            b[0].clamp(0.0, w),
            b[1].clamp(0.0, h),
            b[2].clamp(0.0, w),
            b[3].clamp(0.0, h),
        ];
        if b.iter().all(|v| v.is_finite())
            && b[2] - b[0] >= params.min_size
            && b[3] - b[1] >= params.min_size
        {
            candidates.push(ScoredBox {
                box_xyxy: b,
                score,
                class_id,
            });
        }
    }
    let kb: Vec<[f32; 4]> = candidates.iter().map(|c| c.box_xyxy).collect();
    let ks: Vec<f32> = candidates.iter().map(|c| c.score).collect();
    let ids: Vec<i64> = candidates
        .iter()
        .map(|c| {
            if params.class_agnostic_nms {
                1
            } else {
                c.class_id
            }
        })
        .collect();
    let mut keep = batched_nms(&kb, &ks, &ids, params.nms_threshold)?;
    keep.truncate(params.max_detections);
    Ok(keep.into_iter().map(|k| candidates[k]).collect())
}

/// Pastes one RoI's per-channel probabilities `probs` (`channels` maps of `s`x`s`,
/// row-major, channel 0 the background) into a full-image label map: every pixel whose
/// centre lies in `box_xyxy` samples the maps bilinearly (as `F.interpolate(...,
/// mode="bilinear", align_corners=False)` resized to the box) and takes the argmax channel
/// of (P_0, e^b·P_1, …, e^b·P_N), b = `foreground_log_offset` (0: the plain argmax; b > 0
/// grows the instance without changing which affordance wins inside it, a shift of the
/// decision by a prior ratio, Saerens et al., Neural Computation 2002); pixels outside the
/// box are 0. The mapping inverts [`crate::det::affordance::mask_target`]'s, so a mask
/// trained on a box's target pastes back onto the same pixels.
pub fn paste_mask(
    probs: &[f32],
    channels: usize,
    s: usize,
    box_xyxy: [f32; 4],
    size: ImageSize,
    foreground_log_offset: f32,
) -> Result<LabelMap> {
    if probs.len() != channels * s * s || channels == 0 || s == 0 {
        return Err(NetsError::InputShape {
            name: "probs".into(),
            expected: format!("[{channels}, {s}, {s}]"),
            actual: vec![probs.len() as i64],
        });
    }
    let mut out = LabelMap::filled(size, 0);
    let [x1, y1, x2, y2] = box_xyxy.map(f64::from);
    let (bw, bh) = (x2 - x1, y2 - y1);
    if !(bw > 0.0 && bh > 0.0) {
        return Ok(out);
    }
    let (w, h) = (size.width as f64, size.height as f64);
    // Pixels whose centre p + 0.5 lies in [x1, x2): p from ⌈x1 − 0.5⌉ to ⌈x2 − 0.5⌉ − 1.
    let range = |lo: f64, hi: f64, len: f64| {
        let a = (lo - 0.5).ceil().clamp(0.0, len) as usize;
        let b = (hi - 0.5).ceil().clamp(0.0, len) as usize;
        a..b
    };
    // Source coordinate of a target position, align_corners=False, clamped to the map.
    let source = |centre: f64, lo: f64, extent: f64| {
        let u = ((centre - lo) / extent * s as f64 - 0.5).clamp(0.0, (s - 1) as f64);
        let i0 = u.floor() as usize;
        let i1 = (i0 + 1).min(s - 1);
        (i0, i1, (u - i0 as f64) as f32)
    };
    let foreground_weight = foreground_log_offset.exp();
    let cols: Vec<(usize, (usize, usize, f32))> = range(x1, x2, w)
        .map(|x| (x, source(x as f64 + 0.5, x1, bw)))
        .collect();
    for y in range(y1, y2, h) {
        let (r0, r1, fy) = source(y as f64 + 0.5, y1, bh);
        for &(x, (c0, c1, fx)) in &cols {
            let mut best = (0u8, f32::NEG_INFINITY);
            for ch in 0..channels {
                let m = &probs[ch * s * s..(ch + 1) * s * s];
                let top = m[r0 * s + c0] * (1.0 - fx) + m[r0 * s + c1] * fx;
                let bottom = m[r1 * s + c0] * (1.0 - fx) + m[r1 * s + c1] * fx;
                let p = top * (1.0 - fy) + bottom * fy;
                let v = if ch == 0 { p } else { p * foreground_weight };
                if v > best.1 {
                    best = (ch as u8, v);
                }
            }
            out.set(y, x, best.0);
        }
    }
    Ok(out)
}

/// The full-image affordance map of `detections`: their masks painted in ascending score, so
/// that where instances overlap the higher-scoring one wins; background (0) never paints.
/// Masks of another size than `size` are skipped.
pub fn affordance_map(detections: &[Detection], size: ImageSize) -> LabelMap {
    let mut order: Vec<usize> = (0..detections.len()).collect();
    order.sort_by(|&i, &j| detections[i].score.total_cmp(&detections[j].score));
    let mut out = LabelMap::filled(size, 0);
    for i in order {
        let mask = &detections[i].mask;
        if mask.size() != size {
            continue;
        }
        for (dst, &src) in out.as_mut_slice().iter_mut().zip(mask.as_slice()) {
            if src != 0 {
                *dst = src;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(score: f32, mask: LabelMap) -> Detection {
        Detection {
            box_xyxy: [0.0, 0.0, 1.0, 1.0],
            score,
            class_id: 1,
            affordance_scores: None,
            mask,
        }
    }

    #[test]
    fn test_affordance_map_higher_score_wins() {
        let size = ImageSize::new(4, 1);
        let a = LabelMap::try_new(size, vec![1, 1, 1, 0]).unwrap();
        let b = LabelMap::try_new(size, vec![0, 2, 2, 2]).unwrap();
        // Whatever the order of the list, the higher score paints last.
        let map = affordance_map(&[det(0.9, a.clone()), det(0.5, b.clone())], size);
        assert_eq!(map.as_slice(), [1, 1, 1, 2]);
        let map = affordance_map(&[det(0.5, a.clone()), det(0.9, b.clone())], size);
        assert_eq!(map.as_slice(), [1, 2, 2, 2]);
        // Background never overwrites, wrong sizes are skipped.
        let other = LabelMap::filled(ImageSize::new(2, 2), 3);
        let map = affordance_map(&[det(0.1, a), det(0.2, other)], size);
        assert_eq!(map.as_slice(), [1, 1, 1, 0]);
        assert_eq!(affordance_map(&[], size).as_slice(), [0, 0, 0, 0]);
    }

    #[test]
    fn test_paste_mask_by_hand() {
        // 2 channels of 2x2: channel 1 wins on the left column, channel 0 on the right.
        let probs = [0.2, 0.8, 0.2, 0.8, 0.8, 0.2, 0.8, 0.2];
        let size = ImageSize::new(6, 3);
        // Box covering pixels x 1..=4, y 0..=1: left two columns 1, right two 0.
        let m = paste_mask(&probs, 2, 2, [1.0, 0.0, 5.0, 2.0], size, 0.0).unwrap();
        assert_eq!(
            m.as_slice(),
            [0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]
        );
        // Pixel 1's centre (1.5) is outside a box starting at 1.6.
        let m = paste_mask(&probs, 2, 2, [1.6, 0.0, 5.0, 1.0], size, 0.0).unwrap();
        assert_eq!(&m.as_slice()[..6], [0, 0, 1, 0, 0, 0]);
        // A box hanging off the image is clipped; an empty box paints nothing.
        let m = paste_mask(&probs, 2, 2, [-1.0, 0.0, 3.0, 9.0], size, 0.0).unwrap();
        assert_eq!((m.get(2, 0), m.get(2, 2), m.get(2, 3)), (1, 0, 0));
        let m = paste_mask(&probs, 2, 2, [3.0, 1.0, 3.0, 2.0], size, 0.0).unwrap();
        assert!(m.as_slice().iter().all(|&v| v == 0));
        assert!(paste_mask(&probs, 3, 2, [0.0, 0.0, 1.0, 1.0], size, 0.0).is_err());
    }

    #[test]
    fn test_paste_mask_foreground_offset() {
        // 3 channels of 1x1 (a constant mask): background 0.5, contain 0.3, wrap-grasp 0.2.
        let probs = [0.5, 0.3, 0.2];
        let size = ImageSize::new(2, 1);
        let paste = |b: f32| {
            paste_mask(&probs, 3, 1, [0.0, 0.0, 2.0, 1.0], size, b)
                .unwrap()
                .get(0, 0)
        };
        // e^b · 0.3 > 0.5 from b = ln(5/3) ≈ 0.51 on; contain always beats wrap-grasp.
        assert_eq!(paste(0.0), 0);
        assert_eq!(paste(0.5), 0);
        assert_eq!(paste(0.52), 1);
        assert_eq!(paste(3.0), 1);
        // A negative offset shrinks: contain at 0.6 loses to background 0.3 below ln(1/2).
        let probs = [0.3, 0.6, 0.1];
        let m = paste_mask(&probs, 3, 1, [0.0, 0.0, 2.0, 1.0], size, -0.7).unwrap();
        assert_eq!(m.as_slice(), [0, 0]);
        let m = paste_mask(&probs, 3, 1, [0.0, 0.0, 2.0, 1.0], size, -0.6).unwrap();
        assert_eq!(m.as_slice(), [1, 1]);
    }

    #[test]
    fn test_select_detections_threshold_nms_topk() {
        let size = ImageSize::new(100, 100);
        // Two RoIs x 3 classes: RoI 1's class-1 box nearly duplicates RoI 0's (IoU 0.975,
        // suppressed); its class-2 box equals RoI 0's class-1 box but is another class
        // (kept); background scores are never kept, whatever their value.
        let b = [10.0, 10.0, 50.0, 50.0];
        let boxes = [
            b,
            b,
            [60.0, 60.0, 200.0, 90.0],
            b,
            [11.0, 10.0, 50.0, 50.0],
            b,
        ];
        let scores = [0.9, 0.6, 0.3, 0.9, 0.5, 0.4];
        let params = DetectionParams {
            score_threshold: 0.05,
            nms_threshold: 0.5,
            max_detections: 10,
            min_size: 1e-2,
            class_agnostic_nms: false,
        };
        let got = select_detections(&boxes, &scores, 3, size, &params).unwrap();
        let summary: Vec<(i64, f32)> = got.iter().map(|d| (d.class_id, d.score)).collect();
        assert_eq!(summary, [(1, 0.6), (2, 0.4), (2, 0.3)]);
        assert_eq!(got[2].box_xyxy, [60.0, 60.0, 100.0, 90.0]); // clipped
        // Below the threshold: dropped.
        let low = DetectionParams {
            score_threshold: 0.45,
            ..params
        };
        assert_eq!(
            select_detections(&boxes, &scores, 3, size, &low)
                .unwrap()
                .len(),
            1
        );
        let one = DetectionParams {
            max_detections: 1,
            ..params
        };
        assert_eq!(
            select_detections(&boxes, &scores, 3, size, &one)
                .unwrap()
                .len(),
            1
        );
        assert!(select_detections(&boxes, &scores[..5], 3, size, &params).is_err());
        // Across classes, RoI 1's class-2 copy of box b falls to RoI 0's class-1 box too.
        let agnostic = DetectionParams {
            class_agnostic_nms: true,
            ..params
        };
        let got = select_detections(&boxes, &scores, 3, size, &agnostic).unwrap();
        let summary: Vec<(i64, f32)> = got.iter().map(|d| (d.class_id, d.score)).collect();
        assert_eq!(summary, [(1, 0.6), (2, 0.3)]);
    }

    #[test]
    fn test_objectness_scores_keep_the_best_class_at_one_minus_background() {
        // RoI 0: background 0.2, classes 0.3 / 0.5 → class 2 at 0.8.
        // RoI 1: background 0.7, classes 0.2 / 0.1 → class 1 at 0.3.
        let probs = [0.2, 0.3, 0.5, 0.7, 0.2, 0.1];
        let got = detection_scores(&probs, 3, DetectionScore::Objectness);
        let want = [0.0, 0.0, 0.8, 0.0, 0.3, 0.0];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
        assert_eq!(detection_scores(&probs, 3, DetectionScore::Class), probs);
    }
}
