//! Greedy non-maximum suppression and IoU, as torchvision's `ops.nms`, `ops.batched_nms` and
//! `ops.box_iou`: boxes are visited by decreasing score, and a box is dropped when its IoU
//! with an already kept box is strictly greater than the threshold. Equal scores keep the
//! lower index first (a stable order; torchvision leaves ties to its sort). A CPU loop: a
//! few thousand proposals take well under a millisecond per hundred kept (DESIGN.md).

use tch::{Device, Kind, Tensor};

use crate::error::{NetsError, Result};

/// Intersection over union of two `(x1, y1, x2, y2)` boxes; 0 when the union is empty.
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = area(a) + area(b) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Indices of the kept boxes, by decreasing score.
pub fn nms(boxes: &[[f32; 4]], scores: &[f32], iou_threshold: f32) -> Result<Vec<usize>> {
    if boxes.len() != scores.len() {
        return Err(NetsError::InputShape {
            name: "scores".into(),
            expected: format!("[{}] (one per box)", boxes.len()),
            actual: vec![scores.len() as i64],
        });
    }
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&i, &j| scores[j].total_cmp(&scores[i]));
    let mut suppressed = vec![false; boxes.len()];
    let mut keep = Vec::new();
    for (pos, &i) in order.iter().enumerate() {
        if suppressed[i] {
            continue;
        }
        keep.push(i);
        for &j in &order[pos + 1..] {
            if !suppressed[j] && iou(&boxes[i], &boxes[j]) > iou_threshold {
                suppressed[j] = true;
            }
        }
    }
    Ok(keep)
}

/// NMS within each class (or image) id independently, kept indices by decreasing score
/// across all ids, as torchvision's `batched_nms`.
pub fn batched_nms(
    boxes: &[[f32; 4]],
    scores: &[f32],
    ids: &[i64],
    iou_threshold: f32,
) -> Result<Vec<usize>> {
    if ids.len() != boxes.len() {
        return Err(NetsError::InputShape {
            name: "ids".into(),
            expected: format!("[{}] (one per box)", boxes.len()),
            actual: vec![ids.len() as i64],
        });
    }
    let mut distinct: Vec<i64> = ids.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    let mut keep = Vec::new();
    for id in distinct {
        let members: Vec<usize> = (0..boxes.len()).filter(|&i| ids[i] == id).collect();
        let b: Vec<[f32; 4]> = members.iter().map(|&i| boxes[i]).collect();
        let s: Vec<f32> = members.iter().map(|&i| scores[i]).collect();
        keep.extend(nms(&b, &s, iou_threshold)?.into_iter().map(|k| members[k]));
    }
    keep.sort_by(|&i, &j| scores[j].total_cmp(&scores[i]).then(i.cmp(&j)));
    Ok(keep)
}

/// `[K, 4]` tensor (any float kind or device) as CPU boxes.
pub fn boxes_from_tensor(boxes: &Tensor) -> Result<Vec<[f32; 4]>> {
    if !matches!(boxes.size().as_slice(), &[_, 4]) {
        return Err(NetsError::InputShape {
            name: "boxes".into(),
            expected: "[K, 4]".into(),
            actual: boxes.size(),
        });
    }
    let v = Vec::<f32>::try_from(
        boxes
            .detach()
            .to_device(Device::Cpu)
            .to_kind(Kind::Float)
            .contiguous()
            .view([-1]),
    )?;
    Ok(v.chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect())
}

/// Pairwise IoU `[K, M]` of `a` `[K, 4]` and `b` `[M, 4]` on tensors (for matching anchors
/// to ground truth), as torchvision's `box_iou`.
pub fn box_iou(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    for (name, t) in [("a", a), ("b", b)] {
        if !matches!(t.size().as_slice(), &[_, 4]) {
            return Err(NetsError::InputShape {
                name: name.into(),
                expected: "[K, 4]".into(),
                actual: t.size(),
            });
        }
    }
    let area = |t: &Tensor| (t.select(1, 2) - t.select(1, 0)) * (t.select(1, 3) - t.select(1, 1));
    let (area_a, area_b) = (area(a), area(b));
    let lt = a
        .narrow(1, 0, 2)
        .unsqueeze(1)
        .maximum(&b.narrow(1, 0, 2).unsqueeze(0)); // [K, M, 2]
    let rb = a
        .narrow(1, 2, 2)
        .unsqueeze(1)
        .minimum(&b.narrow(1, 2, 2).unsqueeze(0));
    let wh = (rb - lt).clamp_min(0.0);
    let inter = wh.select(2, 0) * wh.select(2, 1);
    let union = area_a.unsqueeze(1) + area_b.unsqueeze(0) - &inter;
    Ok(inter / union)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_iou_by_hand() {
        let a = [0.0, 0.0, 10.0, 10.0];
        assert_eq!(iou(&a, &[1.0, 0.0, 11.0, 10.0]), 90.0 / 110.0);
        assert_eq!(iou(&a, &[5.0, 0.0, 15.0, 10.0]), 50.0 / 150.0);
        assert_eq!(iou(&a, &[10.0, 0.0, 20.0, 10.0]), 0.0);
        assert_eq!(iou(&a, &a), 1.0);
    }

    #[test]
    fn test_nms_hand_cases() {
        let boxes = [
            [0.0, 0.0, 10.0, 10.0],   // 0: score 0.9
            [1.0, 0.0, 11.0, 10.0],   // 1: IoU 0.82 with 0 → dropped
            [5.0, 0.0, 15.0, 10.0],   // 2: IoU 1/3 with 0 → kept at 0.5
            [20.0, 20.0, 30.0, 30.0], // 3: alone
        ];
        let scores = [0.9, 0.8, 0.7, 0.95];
        assert_eq!(nms(&boxes, &scores, 0.5).unwrap(), vec![3, 0, 2]);
        // A stricter threshold also drops 2 (IoU 1/3 > 0.3).
        assert_eq!(nms(&boxes, &scores, 0.3).unwrap(), vec![3, 0]);
        // IoU exactly at the threshold is kept (strictly greater suppresses).
        assert_eq!(
            nms(&boxes[..3], &[0.9, 0.1, 0.8], 50.0 / 150.0).unwrap(),
            vec![0, 2]
        );
        // At 0.7: box 1 (IoU 0.82 with 0) is dropped, box 2 (IoU 1/3) kept.
        assert_eq!(nms(&boxes[..3], &scores[..3], 0.7).unwrap(), vec![0, 2]);
        assert!(nms(&boxes, &scores[..2], 0.5).is_err());
        assert!(nms(&[], &[], 0.5).unwrap().is_empty());
    }

    #[test]
    fn test_batched_nms_separates_classes() {
        let boxes = [
            [0.0, 0.0, 10.0, 10.0],
            [1.0, 0.0, 11.0, 10.0],
            [1.0, 0.0, 11.0, 10.0],
        ];
        let scores = [0.9, 0.8, 0.7];
        assert_eq!(
            batched_nms(&boxes, &scores, &[0, 1, 0], 0.5).unwrap(),
            vec![0, 1]
        );
        assert_eq!(
            batched_nms(&boxes, &scores, &[0, 0, 0], 0.5).unwrap(),
            vec![0]
        );
    }

    #[test]
    fn test_box_iou_matches_scalar_iou() {
        let a = [[0.0f32, 0.0, 10.0, 10.0], [2.0, 3.0, 7.0, 12.0]];
        let b = [
            [1.0f32, 0.0, 11.0, 10.0],
            [5.0, 0.0, 15.0, 10.0],
            [40.0, 0.0, 50.0, 5.0],
        ];
        let t = |v: &[[f32; 4]]| Tensor::from_slice(&v.concat()).view([-1, 4]);
        let m = box_iou(&t(&a), &t(&b)).unwrap();
        assert_eq!(m.size(), [2, 3]);
        let got = Vec::<f32>::try_from(m.view([-1])).unwrap();
        let want: Vec<f32> = a
            .iter()
            .flat_map(|x| b.iter().map(move |y| iou(x, y)))
            .collect();
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-6, "{got:?} vs {want:?}");
        }
        assert_eq!(boxes_from_tensor(&t(&a)).unwrap(), a.to_vec());
    }
}
