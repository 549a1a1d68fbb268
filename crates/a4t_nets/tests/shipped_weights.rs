//! The weights shipped in `weights/` are the trained ones (issue #4, §7): on synthetic
//! scenes none of them saw (another generator seed than the training set's), each must beat
//! a trivial predictor, computed independently here, by a clear margin.
//!
//! - normals: the constant prediction "every pixel has the table's normal" (what an untrained
//!   or collapsed network outputs) on the transparent objects, and a mean error over all
//!   valid pixels near the README's figure;
//! - boundaries: occlusion-boundary IoU well above 0 (an all-background map scores 0);
//! - affordance: the average weighted F-measure well above that of an empty map (0).
//!
//! The bounds sit about halfway between the trivial predictor and the README's test-split
//! figures, so a wrong, stale or corrupt file fails while libtorch rounding does not.

use std::path::{Path, PathBuf};

use a4t_core::labels::Boundary;
use a4t_core::{Image, NormalMap};
use a4t_eval::boundary::BoundaryIouAccumulator;
use a4t_eval::fmeasure::AffordanceFwAccumulator;
use a4t_eval::normals::AngularAccumulator;
use a4t_io::dataset::{Dataset, SceneSample};
use a4t_nets::infer::{
    AffordancePredictor, BoundaryPredictor, DetectionOverrides, NormalsPredictor,
};
use a4t_synth::{SynthConfig, generate_dataset};
use tch::Device;

fn weights(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../weights")
        .join(name)
}

/// 8 scenes at the networks' 320x180, seed 9001 (the shipped weights trained on seed 7).
fn scenes() -> Vec<SceneSample> {
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = SynthConfig::default();
    cfg.image.width = 320;
    cfg.image.height = 180;
    cfg.output.write_preview = false;
    let out = tmp.path().join("data");
    generate_dataset(&out, &cfg, 9001, 8, &|| ()).unwrap();
    let ds = Dataset::open(&out).unwrap();
    ds.all_ids()
        .into_iter()
        .map(|id| ds.load(id).unwrap())
        .collect()
}

/// The table's normal in the camera frame, from the exact annotation.
fn table_normal(s: &SceneSample) -> NormalMap {
    let n = s.annotation.table_plane_camera.normal;
    let n = [n[0] as f32, n[1] as f32, n[2] as f32];
    Image::from_fn(s.rgb.size(), |_, _| n)
}

#[test]
fn test_shipped_weights_beat_trivial_predictors_on_unseen_scenes() {
    tch::set_num_threads(2);
    let scenes = scenes();
    let normals =
        NormalsPredictor::load(weights("normals-small.safetensors"), Device::Cpu).unwrap();
    let boundaries =
        BoundaryPredictor::load(weights("boundaries-small.safetensors"), Device::Cpu).unwrap();
    let affordance = AffordancePredictor::load(
        weights("affordance-small.safetensors"),
        Device::Cpu,
        DetectionOverrides::default(),
    )
    .unwrap();
    let (mut all, mut objects, mut table_on_objects) = (
        AngularAccumulator::new(),
        AngularAccumulator::new(),
        AngularAccumulator::new(),
    );
    let mut iou = BoundaryIouAccumulator::new();
    let mut fw = AffordanceFwAccumulator::new();
    for s in &scenes {
        let n = normals.predict(&s.rgb).unwrap();
        all.add_image(&n, &s.normals, None).unwrap();
        objects
            .add_image(&n, &s.normals, Some(&s.instances))
            .unwrap();
        table_on_objects
            .add_image(&table_normal(s), &s.normals, Some(&s.instances))
            .unwrap();
        let predicted = boundaries.predict(&s.rgb).unwrap();
        // The labels are libtorch's argmax of the logits (computed in Rust, for speed).
        let logits = boundaries
            .predict_logits(&a4t_nets::infer::rgb_to_tensor(&s.rgb))
            .unwrap()
            .squeeze_dim(0);
        let torch = a4t_nets::infer::tensor_to_labels(&logits.argmax(0, false)).unwrap();
        assert_eq!(predicted.labels, torch, "labels = argmax of the logits");
        iou.add_image(&predicted.labels, &s.boundary, None).unwrap();
        fw.add_image(&affordance.predict(&s.rgb).unwrap(), &s.affordance)
            .unwrap();
    }
    let (all, objects, trivial) = (
        all.mean().unwrap().mean_deg,
        objects.mean().unwrap().mean_deg,
        table_on_objects.mean().unwrap().mean_deg,
    );
    let occlusion = iou.iou(Boundary::Occlusion).unwrap();
    let fw = fw.average().unwrap();
    eprintln!(
        "normals mean {all:.1}° (objects {objects:.1}°, table normal on objects {trivial:.1}°), \
         occlusion IoU {occlusion:.3}, affordance F^w {fw:.3}"
    );
    assert!(all < ALL_MEAN_DEG_MAX, "normals mean error {all:.1}°");
    assert!(
        objects < trivial - OBJECT_MARGIN_DEG,
        "normals on objects {objects:.1}° vs constant table normal {trivial:.1}°"
    );
    assert!(
        occlusion > OCCLUSION_IOU_MIN,
        "occlusion IoU {occlusion:.3}"
    );
    assert!(fw > FW_MIN, "affordance F^w {fw:.3}");
}

// Measured here (8 scenes, seed 9001): normals 9.1° over all valid pixels, 34.4° on the
// objects against 84.6° for the table normal; occlusion IoU 0.368; F^w 0.765 (stage 1 of the
// shipped detector alone: 0.746; the one shipped before it, 12 epochs with per-class
// scoring at 0.15: 0.473).

/// README: 10.4° on the test split; an untrained network is at 40–60°.
const ALL_MEAN_DEG_MAX: f64 = 20.0;
/// About half the measured gap between the network on the objects and the table normal.
const OBJECT_MARGIN_DEG: f64 = 25.0;
/// README: 0.332 on the test split; an all-background map scores 0.
const OCCLUSION_IOU_MIN: f64 = 0.18;
/// README: 0.758 on the test split; an empty map scores 0. Above the 12-epoch detector's
/// 0.473 here, so that stale file fails too (stage 1 alone, at 0.746, would pass).
const FW_MIN: f64 = 0.6;
