//! The pipeline on the shipped networks' predictions (no ground truth read): on generated
//! scenes and on the two real ClearGrasp D435 frames of `../shared/data`, every output is
//! finite, the completed depth stays in the range the frame can hold, and the result is
//! consistent with the maps it reports.
#![cfg(feature = "nets")]

use a4t_core::{DepthMap, ImageSize};
use a4t_io::cleargrasp::ClearGraspDataset;
use a4t_pipeline::{
    FrameResult, Method, NetworkPerception, NetworkWeights, Pipeline, PipelineConfig, frames,
};
use a4t_synth::{SynthConfig, generate_scene};
use std::path::Path;

/// The shipped networks (loaded per test: libtorch tensors are not `Sync`).
fn networks() -> Pipeline<NetworkPerception> {
    let nets = NetworkPerception::load(&NetworkWeights::shipped()).expect("shipped weights");
    Pipeline::new(nets, PipelineConfig::default())
}

/// Every depth finite and either 0 or within `lo..hi` metres; the maps consistent.
fn check(result: &FrameResult, lo: f32, hi: f32, what: &str) {
    let bad = result
        .depth
        .as_slice()
        .iter()
        .filter(|&&d| !(d.is_finite() && (d == 0.0 || (lo..=hi).contains(&d))))
        .count();
    assert_eq!(
        bad, 0,
        "{what}: {bad} depth values outside 0 ∪ [{lo}, {hi}] m"
    );
    let inst = &result.perception.objects.instances;
    assert_eq!(
        result.objects.len(),
        result.perception.objects.detections.len()
    );
    for o in &result.objects {
        let id = o.detection.instance_id;
        let px = inst.as_slice().iter().filter(|&&k| k == id).count();
        assert_eq!(px, o.detection.pixels, "{what}: object {id}'s pixel count");
        assert!((0.0..=1.0).contains(&o.detection.score));
    }
    assert!(
        result
            .perception
            .normals
            .as_slice()
            .iter()
            .all(|v| v.is_finite())
    );
    assert!(
        result
            .perception
            .boundaries
            .weight
            .as_slice()
            .iter()
            .all(|b| (0.001..=0.999).contains(b))
    );
}

fn valid_range(d: &DepthMap) -> (f32, f32) {
    let v: Vec<f32> = d.as_slice().iter().copied().filter(|v| *v > 0.0).collect();
    let lo = v.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = v.iter().copied().fold(0.0, f32::max);
    (lo, hi)
}

#[test]
fn test_networks_pipeline_on_generated_scenes() {
    let mut cfg = SynthConfig::default();
    cfg.output.write_preview = false;
    for index in 0..2 {
        let s = generate_scene(&cfg, 31, index).sample;
        let (frame, _) = frames::scene_frame(&s).unwrap();
        let r = networks().run(&frame).unwrap();
        assert_eq!(r.method, Method::A4t);
        assert_eq!(r.depth.size(), ImageSize::new(640, 360));
        // Through glass the completed depth lies between the camera and the table behind.
        let (lo, hi) = valid_range(&s.gt_depth);
        check(&r, 0.5 * lo, 1.5 * hi, &format!("scene {index}"));
        assert!(!r.objects.is_empty(), "scene {index}: no object detected");
    }
}

/// The pipeline's boundary labels are the boundary network's probabilities decided with
/// occlusion favoured by `OCCLUSION_LOG_OFFSET` (an independent decision from the
/// predictor's probabilities here), which labels more occlusion than the argmax.
#[test]
fn test_networks_boundaries_favour_occlusion() {
    use a4t_core::labels::boundary_label;
    use a4t_nets::infer::BoundaryPredictor;
    use a4t_pipeline::Perceive;
    use a4t_pipeline::perception::OCCLUSION_LOG_OFFSET;
    const { assert!(OCCLUSION_LOG_OFFSET > 0.0) };
    let mut cfg = SynthConfig::default();
    cfg.output.write_preview = false;
    let s = generate_scene(&cfg, 31, 0).sample;
    let (frame, _) = frames::scene_frame(&s).unwrap();
    let nets = NetworkPerception::load(&NetworkWeights::shipped()).unwrap();
    let labels = nets.boundaries(&frame, None).unwrap().labels;
    // On the device the pipeline's networks use, so the probabilities are the same.
    let device = a4t_nets::default_device();
    let net = BoundaryPredictor::load(NetworkWeights::shipped().boundaries, device).unwrap();
    let probs = net.predict_probabilities(&frame.rgb, &frame.depth).unwrap();
    let decide = |b: f32| probs.map(|p| [boundary_label([p[0], p[1], p[2]], [b, 0.0])]);
    assert_eq!(labels, decide(OCCLUSION_LOG_OFFSET));
    let occlusion = |m: &a4t_core::LabelMap| m.as_slice().iter().filter(|&&l| l == 1).count();
    let (favoured, argmax) = (occlusion(&labels), occlusion(&decide(0.0)));
    assert!(favoured > argmax, "{favoured} vs {argmax} occlusion pixels");
    // And the override reaches the labels.
    let plain = nets.with_occlusion_log_offset(0.0);
    assert_eq!(plain.boundaries(&frame, None).unwrap().labels, decide(0.0));
}

/// The detectors' masks decided with the foreground favoured (`--mask-offset`; the
/// pipeline's `MASK_FOREGROUND_LOG_OFFSET` is the argmax, 0): the objects cover more of the
/// frame and more of the true glass than with the default; a non-finite offset is refused.
#[test]
fn test_networks_masks_with_the_foreground_favoured() {
    use a4t_pipeline::Perceive;
    let mut cfg = SynthConfig::default();
    cfg.output.write_preview = false;
    let s = generate_scene(&cfg, 31, 0).sample;
    let (frame, _) = frames::scene_frame(&s).unwrap();
    let covered = |nets: &NetworkPerception| {
        let objects = nets.objects(&frame, None).unwrap();
        let (mut all, mut glass) = (0usize, 0usize);
        for (&k, &g) in objects
            .instances
            .as_slice()
            .iter()
            .zip(s.instances.as_slice())
        {
            all += usize::from(k != 0);
            glass += usize::from(k != 0 && g != 0);
        }
        (all, glass)
    };
    let nets = NetworkPerception::load(&NetworkWeights::shipped()).unwrap();
    let default = covered(&nets);
    let favoured = covered(&nets.with_mask_foreground_log_offset(1.5).unwrap());
    eprintln!("object pixels (all, on true glass): default {default:?}, b = 1.5 {favoured:?}");
    assert!(
        favoured.0 > default.0 && favoured.1 > default.1,
        "{favoured:?} vs {default:?}"
    );
    let nets = NetworkPerception::load(&NetworkWeights::shipped()).unwrap();
    assert!(nets.with_mask_foreground_log_offset(f32::NAN).is_err());
}

#[test]
fn test_networks_pipeline_on_the_real_d435_frames() {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cleargrasp-real-d435");
    let ds = ClearGraspDataset::open(&dir).unwrap();
    assert_eq!(ds.ids().len(), 2);
    let nets = networks();
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let (frame, _) = frames::cleargrasp_frame(&s, frames::CLEARGRASP_FRAME_SIZE)
            .unwrap()
            .unwrap();
        for method in Method::ALL {
            let p = Pipeline::new(
                nets.perception(),
                PipelineConfig {
                    method,
                    ..PipelineConfig::default()
                },
            );
            let r = p.run(&frame).unwrap();
            // ClearGrasp's protocol clips the input at 1.5 m.
            check(&r, 0.05, 3.0, &format!("frame {id}, {method}"));
        }
    }
}

/// RMSE of `depth` on the pixels of `mask` with valid true depth (missing = the full true
/// depth as error, as the Table II protocol counts it).
fn masked_rmse(depth: &DepthMap, truth: &DepthMap, mask: &a4t_core::LabelMap) -> f64 {
    let (mut se, mut n) = (0.0f64, 0usize);
    for ((&d, &g), &m) in depth
        .as_slice()
        .iter()
        .zip(truth.as_slice())
        .zip(mask.as_slice())
    {
        if m == 0 || g.is_nan() || g <= 0.0 {
            continue;
        }
        let e = if d > 0.0 { d - g } else { g } as f64;
        se += e * e;
        n += 1;
    }
    (se / n.max(1) as f64).sqrt()
}

#[test]
fn test_a4t_on_predictions_is_no_worse_than_cleargrasp_style_on_real_frames() {
    use a4t_depth::multistep::{MultistepParams, RawReadings};
    use a4t_pipeline::{Perceive, pipeline::reconstruction_params, reconstruct_methods};
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cleargrasp-real-d435");
    let ds = ClearGraspDataset::open(&dir).unwrap();
    let nets = NetworkPerception::load(&NetworkWeights::shipped()).expect("shipped weights");
    let methods = [Method::ClearGrasp, Method::A4t];
    let mut sum = [0.0f64; 2];
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let (frame, truth) = frames::cleargrasp_frame(&s, frames::CLEARGRASP_FRAME_SIZE)
            .unwrap()
            .unwrap();
        let p = nets.perceive(&frame, None).unwrap();
        // Predicted evidence: the object's raw readings enter every step.
        let params = MultistepParams::default();
        assert_eq!(
            reconstruction_params(&p, &params).raw_readings,
            Some(RawReadings::EveryStep)
        );
        // Predicted boundaries: a4t's solves do not damp the normals by B_p; a caller's
        // own choice stays.
        assert_eq!(
            reconstruction_params(&p, &params).boundary_damping,
            Some(false)
        );
        let damped = MultistepParams {
            boundary_damping: Some(true),
            ..MultistepParams::default()
        };
        assert_eq!(
            reconstruction_params(&p, &damped).boundary_damping,
            Some(true)
        );
        let out = reconstruct_methods(&frame, &p, &methods, &params).unwrap();
        let (gt, mask) = (
            truth.depth.as_ref().unwrap(),
            truth.transparent.as_ref().unwrap(),
        );
        for (i, r) in out.reconstructions.iter().enumerate() {
            sum[i] += masked_rmse(&r.reconstruction.depth, gt, mask);
        }
    }
    let [cg, a4t] = sum.map(|s| s / ds.ids().len() as f64);
    eprintln!("real frames, predicted inputs: ClearGrasp-style {cg:.4} m, a4t {a4t:.4} m");
    // Measured with the shipped weights: ClearGrasp-style 0.117 m, a4t 0.033 m (README "Real
    // frames"); the bound leaves room for other weights, not for losing to the baseline.
    assert!(a4t < 0.95 * cg, "a4t {a4t} m vs ClearGrasp-style {cg} m");
}

/// The glass the pipeline reconstructs on the real frames (its reconstruction maps: the
/// objects the region detector confirms, widened by its masks and the glass network's)
/// against the files' transparent mask, IoU counted pixel by pixel and averaged over the
/// two frames (`a4t eval affordance --cleargrasp`, the pipeline row).
#[test]
fn test_the_glass_reconstructed_on_real_frames_is_mostly_glass() {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cleargrasp-real-d435");
    let ds = ClearGraspDataset::open(&dir).unwrap();
    let nets = NetworkPerception::load(&NetworkWeights::shipped()).expect("shipped weights");
    let mut ious = Vec::new();
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let (frame, truth) = frames::cleargrasp_frame(&s, frames::CLEARGRASP_FRAME_SIZE)
            .unwrap()
            .unwrap();
        let p = a4t_pipeline::Perceive::perceive(&nets, &frame, None).unwrap();
        let (glass, _) = p.objects.reconstruction_maps();
        let mask = truth.transparent.as_ref().unwrap();
        let iou = a4t_eval::region::region_iou(glass, mask).unwrap();
        ious.push(iou.unwrap_or(0.0));
    }
    let mean = ious.iter().sum::<f64>() / ious.len() as f64;
    eprintln!("reconstructed glass on real frames: IoU {mean:.3} ({ious:?})");
    // Measured: 0.485 (0.758 / 0.212); 0.361 when the main detector's objects were kept
    // whether or not the region detector saw them (its detections on the cloth of 080 and
    // the wallet of 123).
    assert!(mean > 0.42, "IoU {mean:.3}");
}
