//! The pipeline on oracle inputs: the same depth as the depth crate's own evaluation path
//! (`a4t eval depth --inputs oracle` before the pipeline existed: `SceneEvidence::oracle`
//! with B from the boundary labels, then each method), bit for bit; and valid output or a
//! per-object reason for the hard cases of a real frame: no transparent object, all depth
//! missing, an object cut by the image border, touching objects.

use a4t_core::{ImageSize, LabelMap, RgbdFrame};
use a4t_depth::evidence::boundary_weight_from_labels;
use a4t_depth::multistep::{CropWindow, MultistepParams, reconstruct_scene};
use a4t_depth::{Method, SceneEvidence};
use a4t_io::dataset::SceneSample;
use a4t_pipeline::{GroundTruth, OraclePerception, Pipeline, PipelineConfig, frames};
use a4t_synth::{SynthConfig, generate_scene};

fn scene(seed: u64, index: u32) -> SceneSample {
    let mut cfg = SynthConfig::default();
    cfg.image.width = 320;
    cfg.image.height = 180;
    cfg.output.write_preview = false;
    generate_scene(&cfg, seed, index).sample
}

fn pipeline(method: Method) -> Pipeline<OraclePerception> {
    Pipeline::new(
        OraclePerception,
        PipelineConfig {
            method,
            ..PipelineConfig::default()
        },
    )
}

fn bits(d: &a4t_core::DepthMap) -> Vec<u32> {
    d.as_slice().iter().map(|v| v.to_bits()).collect()
}

#[test]
fn test_oracle_pipeline_equals_the_depth_crates_evaluation_path() {
    let params = MultistepParams::default();
    for index in 0..3 {
        let s = scene(21, index);
        let weight = boundary_weight_from_labels(&s.boundary);
        let ev = SceneEvidence::oracle(&s, Some(&weight));
        let (frame, truth) = frames::scene_frame(&s).unwrap();
        for m in Method::ALL {
            let expected = if m == Method::A4t {
                reconstruct_scene(&ev, &params).unwrap().depth
            } else {
                m.run(&ev, &params).unwrap()
            };
            let got = pipeline(m).run_with_truth(&frame, Some(&truth)).unwrap();
            assert_eq!(got.method, m);
            assert!(
                bits(&got.depth) == bits(&expected),
                "scene {index}, {}: the pipeline's depth differs",
                m.name()
            );
        }
    }
}

#[test]
fn test_result_lists_every_instance_with_its_trace_and_boxes() {
    let s = scene(22, 0);
    let (frame, truth) = frames::scene_frame(&s).unwrap();
    let r = pipeline(Method::A4t)
        .run_with_truth(&frame, Some(&truth))
        .unwrap();
    let n = s.annotation.objects.len();
    assert_eq!(r.objects.len(), n, "one result per instance");
    for o in &r.objects {
        let id = o.detection.instance_id;
        // The box is the instance mask's bounding box (exclusive end).
        let w = CropWindow::around_label(&s.instances, id, 0).unwrap();
        assert_eq!(
            o.detection.box_xyxy,
            [
                w.x0 as f32,
                w.y0 as f32,
                (w.x0 + w.size.width) as f32,
                (w.y0 + w.size.height) as f32
            ]
        );
        assert!(
            o.trace.is_some() != o.fallback.is_some(),
            "a trace or a reason"
        );
        let px = o
            .affordance_map
            .as_slice()
            .iter()
            .filter(|&&a| a != 0)
            .count();
        assert_eq!(
            px,
            s.instances.as_slice().iter().filter(|&&k| k == id).count()
        );
    }
    let json = serde_json::to_value(r.report()).unwrap();
    assert_eq!(json["objects"].as_array().unwrap().len(), n);
    assert_eq!(json["method"], "a4t");
    assert!(json["timings"]["total_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn test_no_transparent_object_keeps_the_raw_depth_and_fills_its_holes() {
    let s = scene(23, 0);
    let (frame, mut truth) = frames::scene_frame(&s).unwrap();
    let empty = LabelMap::filled(s.instances.size(), 0);
    truth.instances = Some(empty.clone());
    truth.affordance = Some(empty);
    let r = pipeline(Method::A4t)
        .run_with_truth(&frame, Some(&truth))
        .unwrap();
    assert!(r.objects.is_empty());
    let raw = frame.depth.sanitized();
    for (&d, &r0) in r.depth.as_slice().iter().zip(raw.as_slice()) {
        if r0 > 0.0 {
            assert_eq!(d.to_bits(), r0.to_bits(), "a reading is kept as it is");
        }
    }
    // Sensor holes are filled from their surroundings (MultistepParams::fill_frame_holes).
    let holes = raw.as_slice().iter().filter(|&&d| d == 0.0).count();
    let left = r.depth.as_slice().iter().filter(|&&d| d == 0.0).count();
    assert!(
        holes > 0 && left * 100 < holes,
        "{left} of {holes} holes left"
    );
}

#[test]
fn test_all_depth_missing_gives_a_reason_per_object_not_an_error() {
    let s = scene(24, 0);
    let (frame, truth) = frames::scene_frame(&s).unwrap();
    let blind = RgbdFrame::try_new(
        frame.rgb.clone(),
        a4t_core::DepthMap::filled(frame.depth.size(), 0.0),
        frame.intrinsics,
    )
    .unwrap();
    for m in [Method::A4t, Method::ClearGrasp, Method::DeepCompletion] {
        let r = pipeline(m).run_with_truth(&blind, Some(&truth)).unwrap();
        assert!(
            r.depth.as_slice().iter().all(|&d| d == 0.0),
            "{m}: no depth"
        );
        for o in &r.objects {
            let why = o.fallback.as_deref().unwrap_or_default();
            assert!(why.contains("no depth observation"), "{m}: reason `{why}`");
        }
    }
}

/// The frame and ground truth cut to columns `x0..` (the camera's principal point
/// shifted), so that objects there cross the left border.
fn cut_left(frame: &RgbdFrame, truth: &GroundTruth, x0: usize) -> (RgbdFrame, GroundTruth) {
    let size = ImageSize::new(frame.rgb.width() - x0, frame.rgb.height());
    let w = CropWindow { x0, y0: 0, size };
    let f = RgbdFrame::try_new(
        w.crop(&frame.rgb),
        w.crop(&frame.depth),
        w.intrinsics(&frame.intrinsics),
    )
    .unwrap();
    let t = GroundTruth {
        depth: truth.depth.as_ref().map(|d| w.crop(d)),
        normals: truth.normals.as_ref().map(|d| w.crop(d)),
        instances: truth.instances.as_ref().map(|d| w.crop(d)),
        affordance: truth.affordance.as_ref().map(|d| w.crop(d)),
        boundary: truth.boundary.as_ref().map(|d| w.crop(d)),
        transparent: None,
    };
    (f, t)
}

/// Fraction of the object's pixels with finite depth within 2x of the truth.
fn plausible_fraction(depth: &a4t_core::DepthMap, truth: &GroundTruth, id: u8) -> f64 {
    let inst = truth.instances.as_ref().unwrap();
    let gt = truth.depth.as_ref().unwrap();
    let (mut n, mut ok) = (0, 0);
    for p in 0..inst.as_slice().len() {
        let g = gt.as_slice()[p];
        if inst.as_slice()[p] == id && g > 0.0 {
            n += 1;
            let d = depth.as_slice()[p];
            if d.is_finite() && d > 0.5 * g && d < 2.0 * g {
                ok += 1;
            }
        }
    }
    ok as f64 / n.max(1) as f64
}

#[test]
fn test_an_object_cut_by_the_image_border_is_reconstructed() {
    let s = scene(25, 1);
    let (frame, truth) = frames::scene_frame(&s).unwrap();
    let w = CropWindow::around_label(&s.instances, 1, 0).unwrap();
    // Cut through the middle of object 1.
    let (f, t) = cut_left(&frame, &truth, w.x0 + w.size.width / 2);
    let r = pipeline(Method::A4t).run_with_truth(&f, Some(&t)).unwrap();
    let o = r
        .objects
        .iter()
        .find(|o| o.detection.instance_id == 1)
        .expect("the cut object is still there");
    assert_eq!(o.detection.box_xyxy[0], 0.0, "it touches the border");
    assert!(
        r.depth
            .as_slice()
            .iter()
            .all(|d| d.is_finite() && *d >= 0.0)
    );
    let frac = plausible_fraction(&r.depth, &t, 1);
    assert!(
        frac > 0.9,
        "only {frac:.2} of the cut object has plausible depth"
    );
}

#[test]
fn test_touching_objects_are_reconstructed_separately() {
    let s = scene(26, 0);
    let (frame, mut truth) = frames::scene_frame(&s).unwrap();
    // Split object 1 down the middle of its box: two instances that touch.
    let w = CropWindow::around_label(&s.instances, 1, 0).unwrap();
    let mid = w.x0 + w.size.width / 2;
    let new_id = s.instances.as_slice().iter().max().unwrap() + 1;
    let mut inst = s.instances.clone();
    for y in 0..inst.height() {
        for x in mid..inst.width() {
            if inst.get(y, x) == 1 {
                inst.set(y, x, new_id);
            }
        }
    }
    truth.instances = Some(inst);
    let r = pipeline(Method::A4t)
        .run_with_truth(&frame, Some(&truth))
        .unwrap();
    let ids: Vec<u8> = r.objects.iter().map(|o| o.detection.instance_id).collect();
    assert!(ids.contains(&1) && ids.contains(&new_id), "{ids:?}");
    for id in [1, new_id] {
        let frac = plausible_fraction(&r.depth, &truth, id);
        assert!(frac > 0.9, "object {id}: only {frac:.2} plausible");
    }
}

#[test]
fn test_oracle_perception_names_the_missing_ground_truth() {
    let s = scene(27, 0);
    let (frame, _) = frames::scene_frame(&s).unwrap();
    let err = pipeline(Method::A4t).run(&frame).unwrap_err().to_string();
    assert!(err.contains("ground-truth normals"), "{err}");
}

mod load_frame {
    //! `frames::load_frame`: a user's files, and clear errors that name the file.
    use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, RgbImage};
    use a4t_io::{intrinsics, png};
    use a4t_pipeline::frames::{DepthFile, load_frame};
    use std::path::{Path, PathBuf};

    fn files(dir: &Path, depth_m: f32, k: Intrinsics) -> (PathBuf, PathBuf, PathBuf) {
        let size = ImageSize::new(64, 36);
        let (rgb, depth, kp) = (
            dir.join("rgb.png"),
            dir.join("depth.png"),
            dir.join("k.json"),
        );
        png::write_rgb(&rgb, &RgbImage::filled(size, 128)).unwrap();
        png::write_depth_u16(&depth, &DepthMap::filled(size, depth_m), 4000.0).unwrap();
        intrinsics::save_intrinsics(&kp, &k).unwrap();
        (rgb, depth, kp)
    }

    const PNG4000: DepthFile = DepthFile::Png {
        units_per_m: 4000.0,
    };

    #[test]
    fn test_good_frame_and_scaled_intrinsics() {
        let dir = tempfile::tempdir().unwrap();
        // Intrinsics of the 2x stream: scaled down to the images.
        let k = Intrinsics::d415_like(ImageSize::new(128, 72));
        let (rgb, depth, kp) = files(dir.path(), 0.6, k);
        let f = load_frame(&rgb, &depth, PNG4000, &kp).unwrap();
        assert_eq!(f.intrinsics.size(), ImageSize::new(64, 36));
        assert!((f.intrinsics.fx - k.fx / 2.0).abs() < 1e-12);
        assert!((f.depth.get(3, 3) - 0.6).abs() < 1e-3);
    }

    #[test]
    fn test_bad_inputs_name_the_file_and_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        let k = Intrinsics::d415_like(ImageSize::new(64, 36));
        let (rgb, depth, kp) = files(dir.path(), 0.6, k);
        // A depth scale that makes the median 0.6 mm.
        let e = load_frame(&rgb, &depth, DepthFile::Png { units_per_m: 4e6 }, &kp)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("depth.png") && e.contains("median") && e.contains("0.0006"),
            "{e}"
        );
        // Intrinsics of another aspect ratio.
        let k43 = dir.path().join("k43.json");
        intrinsics::save_intrinsics(&k43, &Intrinsics::d415_like(ImageSize::new(64, 48))).unwrap();
        let e = load_frame(&rgb, &depth, PNG4000, &k43)
            .unwrap_err()
            .to_string();
        assert!(e.contains("k43.json") && e.contains("aspect ratio"), "{e}");
        // A grey image as the colour frame.
        let grey = dir.path().join("grey.png");
        png::write_labels(&grey, &LabelMap::filled(ImageSize::new(64, 36), 3)).unwrap();
        let e = load_frame(&grey, &depth, PNG4000, &kp)
            .unwrap_err()
            .to_string();
        assert!(e.contains("grey.png") && e.contains("8-bit RGB"), "{e}");
        // Depth of another size.
        let small = dir.path().join("small.png");
        png::write_depth_u16(
            &small,
            &DepthMap::filled(ImageSize::new(32, 18), 0.6),
            4000.0,
        )
        .unwrap();
        let e = load_frame(&rgb, &small, PNG4000, &kp)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("small.png") && e.contains("32x18") && e.contains("64x36"),
            "{e}"
        );
        // All depth missing is not an error (the result says why nothing was solved).
        let zero = dir.path().join("zero.png");
        png::write_depth_u16(
            &zero,
            &DepthMap::filled(ImageSize::new(64, 36), 0.0),
            4000.0,
        )
        .unwrap();
        assert!(load_frame(&rgb, &zero, PNG4000, &kp).is_ok());
    }
}

/// Today's oracle Table II must not move: the test split of `a4t synth --scenes 30 --seed 9
/// --width 320 --height 180`, evaluated with the pipeline, gives the RMSE (all, contain)
/// that `a4t eval depth` printed for it before the pipeline existed (commit 7e0daab, in
/// full precision from its `table_ii.json`); a4t's row moved once since, on purpose, when
/// the last-resort raw readings got the behind-their-neighbours filter (0.0148865 /
/// 0.0124239 → 0.0148073 / 0.0124302; on the 640x360 seed-1 test split 0.0102 / 0.0057 →
/// 0.0085 / 0.0041), and once more when those readings got trimmed against a weak fit
/// (`RawTrim`: → 0.0144890 / 0.0124381; 640x360 seed 1 → 0.0063 / 0.0038).
#[test]
fn test_oracle_table_ii_is_unchanged() {
    const BEFORE: [(Method, f64, f64); 4] = [
        (Method::RawDepth, 0.3238861054160724, 0.27365397484655474),
        (
            Method::DeepCompletion,
            0.07427327386050724,
            0.07129449640923798,
        ),
        (Method::ClearGrasp, 0.08632863086655114, 0.18714078445281804),
        (Method::A4t, 0.01448900229330192, 0.01243808853802996),
    ];
    // Written and read back: the raw depth goes through its 16-bit PNG, as in the CLI.
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = SynthConfig::default();
    cfg.image.width = 320;
    cfg.image.height = 180;
    a4t_synth::generate_dataset(dir.path(), &cfg, 9, 30, &|| {}).unwrap();
    let ds = a4t_io::dataset::Dataset::open(dir.path()).unwrap();
    let test_ids = ds.ids(a4t_io::dataset::Split::Test);
    assert_eq!(test_ids.len(), 3);
    let methods: Vec<Method> = BEFORE.iter().map(|b| b.0).collect();
    let load = |i: usize| frames::scene_frame(&ds.load(test_ids[i])?);
    let eval = a4t_pipeline::eval::evaluate_depth(
        test_ids.len(),
        load,
        &OraclePerception,
        &methods,
        &MultistepParams::default(),
        |_| Ok(()),
    )
    .unwrap();
    for (i, (m, all, contain)) in BEFORE.iter().enumerate() {
        let acc = &eval.accumulators[i];
        let got_all = acc.mean(a4t_eval::depth::DepthRegion::All).unwrap().rmse_m;
        let got_contain = acc
            .mean(a4t_eval::depth::DepthRegion::Contain)
            .unwrap()
            .rmse_m;
        // 1e-9 m, not bit-exact: the one-step baselines solve the whole frame with the
        // decomposed solve, converged to 1e-7 m, and its ring width (8 → 4 → 2 px, #14) moved
        // ClearGrasp-style by 4e-11 / 1.5e-10 m; a method that changed moves by far more.
        assert!(
            (got_all - all).abs() < 1e-9 && (got_contain - contain).abs() < 1e-9,
            "{m}: all {got_all} (was {all}), contain {got_contain} (was {contain})"
        );
    }
}
