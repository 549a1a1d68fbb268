//! The tiny hierarchical AffordanceNet overfits two fixed hand-drawn scenes (issue #4, §5:
//! "the loss falling well below its starting value on a fixed small synthetic set"): AdamW
//! on both images for a few hundred steps, then every ground-truth object is detected with
//! IoU > 0.5, the right class, and the right affordance on the majority of each of its
//! affordance regions, also when the second stage alone runs on the ground-truth boxes.

mod det_common;

use a4t_core::{ImageSize, LabelMap};
use a4t_nets::default_device;
use a4t_nets::det::nms::iou;
use a4t_nets::det::{AffordanceNet, AffordanceNetConfig, ScoredBox, affordance_map};
use tch::Tensor;
use tch::nn::{self, OptimizerConfig};

const STEPS: usize = 200;

#[test]
fn test_overfits_two_scenes() {
    tch::manual_seed(0);
    // One intra-op thread: on a shared 2-core machine, libtorch's spinning worker threads
    // are descheduled by other processes and make the step time erratic (2–8x).
    tch::set_num_threads(1);
    let device = default_device();
    let vs = nn::VarStore::new(device);
    let net = AffordanceNet::new(vs.root(), &AffordanceNetConfig::tiny()).unwrap();
    let scenes = det_common::two_scenes();
    let images = Tensor::stack(
        &scenes
            .iter()
            .map(|s| s.0.shallow_clone())
            .collect::<Vec<_>>(),
        0,
    )
    .to_device(device);
    let targets: Vec<_> = scenes.iter().map(|s| s.1.clone()).collect();
    let mut opt = nn::AdamW::default().build(&vs, 3e-3).unwrap();
    let mut losses = Vec::with_capacity(STEPS);
    let start = std::time::Instant::now();
    for _ in 0..STEPS {
        let total = net.forward_train(&images, &targets).unwrap().total();
        opt.backward_step(&total);
        losses.push(total.double_value(&[]));
    }
    let per_step_ms = start.elapsed().as_secs_f64() * 1e3 / STEPS as f64;
    let last: f64 = losses[STEPS - 10..].iter().sum::<f64>() / 10.0;
    eprintln!(
        "losses every 25 steps {:?}, mean of last 10 {:.3} ({per_step_ms:.0} ms/step); final parts {:?}",
        losses
            .iter()
            .step_by(25)
            .map(|l| (l * 1e3).round() / 1e3)
            .collect::<Vec<_>>(),
        last,
        net.forward_train(&images, &targets).unwrap().scalars()
    );
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    assert!(last < 0.3 * losses[0], "loss {} → {last}", losses[0]);

    for (k, (image, target)) in scenes.iter().enumerate() {
        let dets = net.detect(&image.to_device(device)).unwrap();
        let map = affordance_map(&dets, det_common::SIZE);
        for (g, gt) in target.boxes.iter().enumerate() {
            let best = dets
                .iter()
                .max_by(|a, b| iou(&a.box_xyxy, gt).total_cmp(&iou(&b.box_xyxy, gt)))
                .unwrap_or_else(|| panic!("scene {k}: no detection at all"));
            let overlap = iou(&best.box_xyxy, gt);
            eprintln!(
                "scene {k} object {g}: IoU {overlap:.3}, score {:.3}, A_c {:?}",
                best.score, best.affordance_scores
            );
            assert!(
                overlap > 0.5,
                "scene {k} object {g}: best IoU {overlap} ({dets:?})"
            );
            assert_eq!(best.class_id, target.classes[g], "scene {k} object {g}");
            // Majority vote of the painted map over each affordance region of the object.
            let id = target.instance_ids[g];
            for a in 1..=3u8 {
                let mut votes = [0usize; 4];
                for y in 0..det_common::SIZE.height {
                    for x in 0..det_common::SIZE.width {
                        if target.instance_map.get(y, x) == id
                            && target.affordance_map.get(y, x) == a
                        {
                            votes[map.get(y, x) as usize] += 1;
                        }
                    }
                }
                let total: usize = votes.iter().sum();
                if total == 0 {
                    continue;
                }
                let winner = (0..4).max_by_key(|&v| votes[v]).unwrap();
                eprintln!("  affordance {a}: votes {votes:?}");
                assert_eq!(
                    winner, a as usize,
                    "scene {k} object {g} affordance {a}: votes {votes:?}"
                );
            }
            if let Some(scores) = &best.affordance_scores {
                for (a, &s) in scores.iter().enumerate() {
                    let want = target.affordance_presence[g][a];
                    assert!(
                        (s - want).abs() < 0.5,
                        "scene {k} object {g}: A_c {scores:?}"
                    );
                }
            }
        }
    }

    // The second stage alone on the ground-truth boxes: one instance per box, in that box,
    // with the object pixels' affordances mostly right.
    for (k, (image, target)) in scenes.iter().enumerate() {
        let boxes = ground_truth_boxes(target);
        let dets = net
            .detect_in_boxes(&image.to_device(device), &boxes)
            .unwrap();
        assert_eq!(dets.len(), boxes.len(), "scene {k}");
        for (d, b) in dets.iter().zip(&target.boxes) {
            assert_eq!(d.box_xyxy, *b, "scene {k}");
        }
        let map = affordance_map(&dets, det_common::SIZE);
        let (mut right, mut total) = (0usize, 0usize);
        for (&gt, &pred) in target.affordance_map.as_slice().iter().zip(map.as_slice()) {
            if gt != 0 {
                total += 1;
                right += usize::from(gt == pred);
            }
        }
        let accuracy = right as f64 / total as f64;
        eprintln!("scene {k}: ground-truth boxes, object pixel accuracy {accuracy:.3}");
        assert!(accuracy > 0.9, "scene {k}: accuracy {accuracy}");
    }

    // Results in a frame of another size (2x wide, 3x high: a swapped axis shows): the
    // same detections with boxes scaled per axis, and masks pasted at the frame's size that
    // match the ground truth upscaled as well as the input-size masks match it.
    let frame = ImageSize::new(2 * det_common::SIZE.width, 3 * det_common::SIZE.height);
    for (k, (image, target)) in scenes.iter().enumerate() {
        let image = image.to_device(device);
        let small = net.detect(&image).unwrap();
        let large = net.detect_at(&image, frame).unwrap();
        assert_eq!(small.len(), large.len(), "scene {k}");
        for (a, b) in small.iter().zip(&large) {
            let [x1, y1, x2, y2] = a.box_xyxy;
            assert_eq!(b.box_xyxy, [2.0 * x1, 3.0 * y1, 2.0 * x2, 3.0 * y2]);
            assert_eq!((a.score, a.class_id), (b.score, b.class_id));
            assert_eq!(a.affordance_scores, b.affordance_scores);
            assert_eq!(b.mask.size(), frame);
        }
        let truth = target.affordance_map.resize_nearest(frame);
        let accuracy = |map: &LabelMap| {
            let (mut right, mut total) = (0usize, 0usize);
            for (&gt, &pred) in truth.as_slice().iter().zip(map.as_slice()) {
                if gt != 0 {
                    total += 1;
                    right += usize::from(gt == pred);
                }
            }
            right as f64 / total as f64
        };
        let upscaled = accuracy(&affordance_map(&small, det_common::SIZE).resize_nearest(frame));
        let pasted = accuracy(&affordance_map(&large, frame));
        eprintln!(
            "scene {k}: object pixel accuracy in the frame {pasted:.3} (upscaled {upscaled:.3})"
        );
        assert!(
            pasted > 0.9 && pasted > upscaled - 0.02,
            "scene {k}: {pasted} vs {upscaled}"
        );
        // The second stage alone: boxes given in the frame's pixels, results in them too;
        // each box comes back as given (through the input's pixels and back: rounding).
        let boxes: Vec<ScoredBox> = ground_truth_boxes(target)
            .into_iter()
            .map(|b| {
                let [x1, y1, x2, y2] = b.box_xyxy;
                ScoredBox {
                    box_xyxy: [2.0 * x1, 3.0 * y1, 2.0 * x2, 3.0 * y2],
                    ..b
                }
            })
            .collect();
        let dets = net.detect_in_boxes_at(&image, &boxes, frame).unwrap();
        assert_eq!(dets.len(), boxes.len(), "scene {k}");
        for (d, b) in dets.iter().zip(&boxes) {
            for (got, given) in d.box_xyxy.iter().zip(b.box_xyxy) {
                assert!(
                    (got - given).abs() <= 1e-4 * given.abs().max(1.0),
                    "{got} vs {given}"
                );
            }
        }
        // The same boxes in the input's pixels, results there: the masks of the frame call
        // are these pasted at the frame's size (same instances, same affordance scores).
        let at_input = net
            .detect_in_boxes(&image, &ground_truth_boxes(target))
            .unwrap();
        assert_eq!(at_input.len(), dets.len(), "scene {k}");
        for (a, b) in at_input.iter().zip(&dets) {
            let (a, b) = (a.affordance_scores.as_ref(), b.affordance_scores.as_ref());
            for (x, y) in a.unwrap().iter().zip(b.unwrap()) {
                assert!((x - y).abs() < 1e-4, "scene {k}: {x} vs {y}");
            }
        }
        let in_boxes = accuracy(&affordance_map(&dets, frame));
        assert!(
            in_boxes > 0.9,
            "scene {k}: ground-truth boxes in the frame {in_boxes}"
        );
    }

    // Masks decided with the foreground favoured: the same detections, every pixel of the
    // argmax masks kept with the same affordance; disfavoured, fewer pixels. Offsets of ±8:
    // after overfitting, the masks' probabilities are saturated (±3 changes no pixel).
    let argmax: Vec<_> = scenes
        .iter()
        .map(|(image, _)| net.detect(&image.to_device(device)).unwrap())
        .collect();
    let mut net = net;
    for b in [8.0f32, -8.0] {
        net.set_mask_foreground_log_offset(b);
        assert_eq!(net.mask_foreground_log_offset(), b);
        let (mut more, mut fewer) = (0usize, 0usize);
        for ((image, _), plain) in scenes.iter().zip(&argmax) {
            let offset = net.detect(&image.to_device(device)).unwrap();
            assert_eq!(offset.len(), plain.len());
            for (o, p) in offset.iter().zip(plain) {
                assert_eq!((o.box_xyxy, o.score), (p.box_xyxy, p.score));
                for (&a, &q) in o.mask.as_slice().iter().zip(p.mask.as_slice()) {
                    match (q, a) {
                        (0, 0) => {}
                        (0, _) => more += 1,
                        (_, 0) => fewer += 1,
                        // Inside both the same affordance wins: every foreground channel
                        // is scaled alike.
                        _ => assert_eq!(a, q, "b = {b}"),
                    }
                }
            }
        }
        eprintln!("b = {b}: +{more} −{fewer} mask pixels");
        if b > 0.0 {
            // These boxes are the objects' own rectangles, so nothing is left to gain here
            // (the shipped detector's masks grow: network_pipeline.rs).
            assert_eq!(fewer, 0, "b = {b}: +{more} −{fewer} pixels");
        } else {
            assert!(more == 0 && fewer > 0, "b = {b}: +{more} −{fewer} pixels");
        }
    }
}

/// The ground-truth boxes of `target` as the second stage's input (class 1, score 1).
fn ground_truth_boxes(target: &a4t_nets::det::DetTarget) -> Vec<ScoredBox> {
    target
        .boxes
        .iter()
        .map(|&b| ScoredBox {
            box_xyxy: b,
            score: 1.0,
            class_id: 1,
        })
        .collect()
}
