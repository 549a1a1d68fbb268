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

use a4t_core::labels::{Boundary, boundary_label};
use a4t_core::{Image, NormalMap};
use a4t_eval::boundary::BoundaryIouAccumulator;
use a4t_eval::fmeasure::AffordanceFwAccumulator;
use a4t_eval::normals::AngularAccumulator;
use a4t_io::dataset::{Dataset, SceneSample};
use a4t_nets::infer::{
    AffordancePredictor, BoundaryPredictor, DetectionOverrides, NormalsPredictor,
};
use a4t_nets::train::TrainConfig;
use a4t_synth::{SynthConfig, generate_dataset};
use tch::Device;

fn weights(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../weights")
        .join(name)
}

/// 8 scenes at 320x180, seed 9001 (the shipped weights trained on seeds 7, 11 and 17).
fn scenes() -> Vec<SceneSample> {
    scenes_at(320, 180)
}

/// 8 scenes of seed 9001 at `width` x `height`.
fn scenes_at(width: usize, height: usize) -> Vec<SceneSample> {
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = SynthConfig::default();
    cfg.image.width = width;
    cfg.image.height = height;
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
        let n = normals.predict(&s.rgb, &s.raw_depth).unwrap();
        all.add_image(&n, &s.normals, None).unwrap();
        objects
            .add_image(&n, &s.normals, Some(&s.instances))
            .unwrap();
        table_on_objects
            .add_image(&table_normal(s), &s.normals, Some(&s.instances))
            .unwrap();
        let predicted = boundaries.predict(&s.rgb, &s.raw_depth).unwrap();
        // The decision at offsets (0, 0) is libtorch's argmax of the logits (computed in
        // Rust, for speed); the labels are decided with the file's calibrated offsets.
        let logits = boundaries
            .predict_logits(
                &a4t_nets::infer::frame_to_tensor(boundaries.model(), &s.rgb, &s.raw_depth)
                    .unwrap(),
            )
            .unwrap()
            .squeeze_dim(0);
        let torch = a4t_nets::infer::tensor_to_labels(&logits.argmax(0, false)).unwrap();
        let decide = |offsets: [f32; 2]| {
            predicted
                .probabilities
                .map(|p| [boundary_label([p[0], p[1], p[2]], offsets)])
        };
        let differing = |a: &a4t_core::LabelMap, b: &a4t_core::LabelMap| {
            let (a, b) = (a.as_slice(), b.as_slice());
            a.iter().zip(b).filter(|(x, y)| x != y).count()
        };
        assert_eq!(
            differing(&decide([0.0, 0.0]), &torch),
            0,
            "argmax of the logits"
        );
        assert_eq!(
            differing(&decide(boundaries.log_offsets()), &predicted.labels),
            0,
            "labels decided with the file's offsets"
        );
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

// Measured here (8 scenes, seed 9001): normals 12.4° over all valid pixels, 25.6° on the
// objects against 84.6° for the table normal, flip-averaged (trained on crops at 480x270,
// 20 epochs and 6 more at a constant rate, configs/train/normals-crop-continue.toml; the
// last release's 20 epochs alone: 13.5° and 25.5°, so [`ALL_MEAN_DEG_MAX`] sits halfway
// between 12.4° and 13.5°; the 10 epochs before: 15.7° and 26.3°, 16.1° and 26.7° in one
// pass; the 320x180 network before it: 10.1°, 30.2°; the first stage alone: 9.1°, 34.4°); occlusion IoU 0.381 (the boundary
// network trained on crops at 480x270, decided with its calibrated offsets; 0.396 at the
// argmax; the 320x180 one before it 0.368: [`OCCLUSION_640_IOU_MIN`] and
// [`CONTACT_640_IOU_MIN`] tell them apart); F^w 0.803
// (the detector trained on crops at 480x270; the 320x180 one before it 0.765, its stage 1
// alone 0.746, the one shipped before that, 12 epochs with per-class scoring at 0.15: 0.473).

/// Halfway between this release's 12.4° here and the last release's 13.5° (README: on seed
/// 4's test split 11.2° and 12.1°); an untrained network is at 40–60°.
const ALL_MEAN_DEG_MAX: f64 = 12.95;
/// About half the measured gap between the network on the objects and the table normal.
const OBJECT_MARGIN_DEG: f64 = 25.0;
/// README: 0.396 on `data/train320`'s test split; an all-background map scores 0.
const OCCLUSION_IOU_MIN: f64 = 0.18;
/// README: 0.78 on the test split; an empty map scores 0. Above the 12-epoch detector's
/// 0.473 here, so that stale file fails too (the 320x180 detectors, at 0.746 and 0.765,
/// would pass: [`FW_640_MIN`] tells them apart).
const FW_MIN: f64 = 0.6;

/// The detector at the pipeline's 640x360 (issue #15): trained on crops of 480x270 frames
/// and run at 480x270, its masks keep detail that a 320x180 network's, upsampled twice,
/// lose (the thin support band most), so here the two files differ by much more than on
/// 320x180 scenes.
#[test]
fn test_shipped_detector_and_boundaries_at_640x360() {
    tch::set_num_threads(2);
    let affordance = AffordancePredictor::load(
        weights("affordance-small.safetensors"),
        Device::Cpu,
        DetectionOverrides::default(),
    )
    .unwrap();
    let boundaries =
        BoundaryPredictor::load(weights("boundaries-small.safetensors"), Device::Cpu).unwrap();
    let mut fw = AffordanceFwAccumulator::new();
    let (mut iou, mut argmax_iou) = (BoundaryIouAccumulator::new(), BoundaryIouAccumulator::new());
    for s in scenes_at(640, 360) {
        fw.add_image(&affordance.predict(&s.rgb).unwrap(), &s.affordance)
            .unwrap();
        let pred = boundaries.predict(&s.rgb, &s.raw_depth).unwrap();
        iou.add_image(&pred.labels, &s.boundary, None).unwrap();
        let argmax = pred
            .probabilities
            .map(|p| [boundary_label([p[0], p[1], p[2]], [0.0, 0.0])]);
        argmax_iou.add_image(&argmax, &s.boundary, None).unwrap();
    }
    let fw = fw.average().unwrap();
    let occlusion = iou.iou(Boundary::Occlusion).unwrap();
    let contact = iou.iou(Boundary::Contact).unwrap();
    let argmax_contact = argmax_iou.iou(Boundary::Contact).unwrap();
    eprintln!(
        "affordance F^w at 640x360: {fw:.3}, occlusion / contact IoU {occlusion:.3} / {contact:.3} (argmax {:.3} / {argmax_contact:.3})",
        argmax_iou.iou(Boundary::Occlusion).unwrap()
    );
    assert!(fw > FW_640_MIN, "affordance F^w at 640x360 {fw:.3}");
    assert!(
        occlusion > OCCLUSION_640_IOU_MIN,
        "occlusion IoU at 640x360 {occlusion:.3}"
    );
    assert!(
        contact > CONTACT_640_IOU_MIN,
        "contact IoU at 640x360 {contact:.3} (argmax {argmax_contact:.3})"
    );
}

/// Measured here (8 scenes of seed 9001 at 640x360): 0.825 for this release's detector
/// (configs/train/affordance-crop.toml), 0.669 for the 320x180 one before it
/// (affordance-fpn.toml); about halfway, so the older file fails.
const FW_640_MIN: f64 = 0.75;
/// Measured here (8 scenes of seed 9001 at 640x360): occlusion IoU 0.259 for this release's
/// boundary network (configs/train/boundaries-crop.toml, run at 480x270), 0.184 for the
/// 320x180 one before it (boundaries.toml); about halfway, so the older file fails.
const OCCLUSION_640_IOU_MIN: f64 = 0.22;
/// Measured here (the same scenes): contact IoU 0.201 with the decision offsets the shipped
/// file carries (`a4t calibrate boundaries`, README "Networks"), 0.145 at the argmax, which
/// the same network decided with before; about halfway, so the uncalibrated file fails.
const CONTACT_640_IOU_MIN: f64 = 0.175;

/// ClearGrasp's real D435 frames (issue #15), at the pipeline's 640x360 (nearest, as
/// `a4t_pipeline::frames::cleargrasp_frame` resizes them): the shipped normals on the
/// glass, mean over the transparent mask, averaged over the frames, against ClearGrasp's
/// own normals, flip-averaged as loaded and in one pass. Scored here with the library's
/// angle. The flip average must beat the single pass over all valid pixels (28.8° vs 30.1°
/// when measured; on the glass 30.4° against 32.2°; the last release's file 29.3° vs 31.3°
/// and 30.4° both).
#[test]
fn test_shipped_normals_on_real_glass() {
    tch::set_num_threads(2);
    let real =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cleargrasp-real-d435");
    let ds = a4t_io::cleargrasp::ClearGraspDataset::open(&real).unwrap();
    let flip_averaged =
        NormalsPredictor::load(weights("normals-small.safetensors"), Device::Cpu).unwrap();
    let single = NormalsPredictor::load(weights("normals-small.safetensors"), Device::Cpu)
        .unwrap()
        .with_flip_average(false);
    let size = a4t_core::ImageSize::new(640, 360);
    let new_acc = || [AngularAccumulator::new(), AngularAccumulator::new()];
    // [glass, all valid pixels] for the flip-averaged and the one-pass predictor.
    let (mut averaged, mut one_pass) = (new_acc(), new_acc());
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let (rgb, gt) = (s.rgb.resize_nearest(size), s.normals.resize_nearest(size));
        let mask = s.mask.resize_nearest(size);
        let depth = s
            .raw_depth
            .as_ref()
            .expect("raw depth")
            .resize_nearest(size);
        for (net, [glass, all]) in [(&flip_averaged, &mut averaged), (&single, &mut one_pass)] {
            let pred = net.predict(&rgb, &depth).unwrap();
            glass.add_image(&pred, &gt, Some(&mask)).unwrap();
            all.add_image(&pred, &gt, None).unwrap();
        }
    }
    assert_eq!(averaged[0].num_images(), 2);
    let mean_of = |acc: &AngularAccumulator| acc.mean().unwrap().mean_deg;
    let (mean, mean_single) = (mean_of(&averaged[0]), mean_of(&one_pass[0]));
    let (all, all_single) = (mean_of(&averaged[1]), mean_of(&one_pass[1]));
    eprintln!(
        "normals on real glass: {mean:.1}° flip-averaged, {mean_single:.1}° one pass; \
         all valid pixels {all:.1}° and {all_single:.1}°"
    );
    assert!(
        all < all_single,
        "flip average {all:.1}° not better than one pass {all_single:.1}° over all pixels"
    );
    assert!(
        mean < REAL_GLASS_MEAN_DEG_MAX,
        "normals on real glass {mean:.1}°"
    );
}

/// The weights trained on the default scenes alone scored 53.5° here; the fine-tunes for
/// real frames: 12 epochs on the real-like scenes alone 38.2°, configs/train/normals-real.toml
/// (20 epochs on those and default scenes) 35.9°, configs/train/normals-crop.toml (crops of
/// 480x270 frames, run at 480x270) at 10 epochs 31.2° in one pass, 30.2° flip-averaged, at
/// 20 epochs 30.4° both, with this release's 6 more (normals-crop-continue.toml) 30.4°
/// flip-averaged. About halfway between the 320x180 ones and the crops,
/// so every file before the crops fails; [`ALL_MEAN_DEG_MAX`] tells the last two apart.
const REAL_GLASS_MEAN_DEG_MAX: f64 = 33.5;

/// The region detector (`affordance-real-small.safetensors`,
/// configs/train/affordance-region-crop.toml: crops of default and real-like scenes, run at
/// 480x270) on ClearGrasp's real D435 frames at 640x360: the IoU of
/// the union of its detection masks (its own threshold) with the transparent mask, mean over
/// the frames, counted here pixel by pixel.
#[test]
fn test_shipped_region_detector_sees_real_glass() {
    tch::set_num_threads(2);
    let real =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cleargrasp-real-d435");
    let ds = a4t_io::cleargrasp::ClearGraspDataset::open(&real).unwrap();
    let detector = AffordancePredictor::load(
        weights("affordance-real-small.safetensors"),
        Device::Cpu,
        DetectionOverrides::default(),
    )
    .unwrap();
    let size = a4t_core::ImageSize::new(640, 360);
    let mut ious = Vec::new();
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let mask = s.mask.resize_nearest(size);
        let mut union = vec![false; size.area()];
        for d in detector.detect(&s.rgb.resize_nearest(size)).unwrap() {
            for (u, &a) in union.iter_mut().zip(d.mask.as_slice()) {
                *u |= a != 0;
            }
        }
        ious.push(pixel_iou(union.iter().copied(), mask.as_slice()));
    }
    assert_eq!(ious.len(), 2);
    let mean = ious.iter().sum::<f64>() / ious.len() as f64;
    eprintln!("region detector on real glass: IoU {mean:.3} ({ious:?})");
    assert!(mean > REAL_REGION_IOU_MIN, "real-glass IoU {mean:.3}");
}

/// |P ∩ M| / |P ∪ M| of a predicted region (one flag per pixel) and a mask (non-zero =
/// inside), counted pixel by pixel; 0 when both are empty.
fn pixel_iou(predicted: impl Iterator<Item = bool>, mask: &[u8]) -> f64 {
    let (mut inter, mut either) = (0usize, 0usize);
    for (p, &m) in predicted.zip(mask) {
        inter += usize::from(p && m != 0);
        either += usize::from(p || m != 0);
    }
    inter as f64 / either.max(1) as f64
}

/// README: 0.698 for the region detector trained on crops (`a4t eval affordance
/// --cleargrasp`), 0.372 for the 320x180 one before it; the main detector, trained on the
/// default scenes alone, scores 0.104. About halfway between the two region detectors, so
/// the older file fails.
const REAL_REGION_IOU_MIN: f64 = 0.53;

/// The glass network (`glass-small.safetensors`, configs/train/glass.toml) on ClearGrasp's
/// real D435 frames at 640x360: the IoU of its mask with the transparent mask, mean over the
/// frames, counted here pixel by pixel. An all-glass mask scores the mask's share of the
/// frame, an empty one 0.
#[test]
fn test_shipped_glass_network_sees_real_glass() {
    tch::set_num_threads(2);
    let real =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cleargrasp-real-d435");
    let ds = a4t_io::cleargrasp::ClearGraspDataset::open(&real).unwrap();
    let net =
        a4t_nets::infer::GlassPredictor::load(weights("glass-small.safetensors"), Device::Cpu)
            .unwrap();
    let size = a4t_core::ImageSize::new(640, 360);
    let (mut ious, mut all_glass) = (Vec::new(), Vec::new());
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let mask = s.mask.resize_nearest(size);
        let pred = net.predict(&s.rgb.resize_nearest(size)).unwrap();
        let predicted = pred.mask.as_slice().iter().map(|&p| p != 0);
        ious.push(pixel_iou(predicted, mask.as_slice()));
        let glass = mask.as_slice().iter().filter(|&&m| m != 0).count();
        all_glass.push(glass as f64 / size.area() as f64);
    }
    assert_eq!(ious.len(), 2);
    let mean = ious.iter().sum::<f64>() / 2.0;
    let trivial = all_glass.iter().sum::<f64>() / 2.0;
    eprintln!("glass network on real glass: IoU {mean:.3} ({ious:?}), all-glass mask {trivial:.3}");
    assert!(mean > REAL_GLASS_IOU_MIN, "real-glass IoU {mean:.3}");
    assert!(
        mean > trivial + 0.1,
        "IoU {mean:.3} vs all-glass {trivial:.3}"
    );
}

/// README: the shipped glass network's real-frame IoU; about halfway down to the region
/// detector's 0.372 less its margin, above any trivial mask.
const REAL_GLASS_IOU_MIN: f64 = 0.25;

/// Each shipped file is what its documented recipe trains (README "Networks"): the
/// configuration embedded in it equals its `configs/train/` file, resolved as `a4t train`
/// resolves it (presets spelt out, `base` files merged). A file trained with an epoch count
/// or data option given on the command line but not written into its recipe fails here.
#[test]
fn test_shipped_weights_embed_their_recipes() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/train");
    for (file, recipe) in [
        ("normals-small.safetensors", "normals-crop-continue.toml"),
        ("boundaries-small.safetensors", "boundaries-crop.toml"),
        ("affordance-small.safetensors", "affordance-crop.toml"),
        (
            "affordance-real-small.safetensors",
            "affordance-region-crop.toml",
        ),
        ("glass-small.safetensors", "glass.toml"),
    ] {
        let ckpt = a4t_nets::checkpoint::Checkpoint::read(weights(file)).unwrap();
        let embedded: TrainConfig = ckpt.config().unwrap();
        let resolved = TrainConfig::load(&configs.join(recipe)).unwrap();
        // Compared as JSON of the same type, so that f32 fields print alike.
        let json = |c: &TrainConfig| serde_json::to_string_pretty(c).unwrap();
        assert_eq!(
            json(&embedded),
            json(&resolved),
            "{file} against configs/train/{recipe}"
        );
    }
}
