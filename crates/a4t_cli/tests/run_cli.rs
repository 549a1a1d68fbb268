//! `a4t run`, `a4t eval depth --inputs predicted` and `a4t demo` through the binary: every
//! output written and readable, bad input reported with the file and the problem. Oracle
//! perception needs no networks, so those tests run in the build without them too.

mod common;

use a4t_io::dataset::Dataset;
#[cfg(feature = "nets")]
use common::repo_file;
use common::{a4t, stderr, stdout};
use std::path::{Path, PathBuf};

/// A small generated dataset.
fn dataset(dir: &Path, scenes: &str) -> String {
    let data = dir.join("data").display().to_string();
    let o = a4t(&[
        "synth", "--out", &data, "--scenes", scenes, "--seed", "5", "--width", "320", "--height",
        "180",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    data
}

/// Every file `a4t_pipeline::output` promises, each non-empty and readable.
fn check_frame_outputs(dir: &Path) {
    for f in a4t_pipeline::output::FRAME_FILES {
        let p = dir.join(f);
        assert!(
            p.metadata().map(|m| m.len() > 0).unwrap_or(false),
            "{} missing or empty",
            p.display()
        );
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("result.json")).unwrap()).unwrap();
    let objects = json["objects"].as_array().unwrap();
    let completed = a4t_io::exr::read_depth(&dir.join("depth_completed.exr")).unwrap();
    let png = a4t_io::png::read_depth_u16(&dir.join("depth_completed.png"), 4000.0).unwrap();
    assert_eq!(completed.size(), png.size());
    // The PNG is the EXR rounded to 0.25 mm.
    let worst = completed
        .as_slice()
        .iter()
        .zip(png.as_slice())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst <= 0.000126, "PNG vs EXR differ by {worst} m");
    let instances = a4t_io::png::read_labels(&dir.join("instances.png")).unwrap();
    let max_id = instances.as_slice().iter().copied().max().unwrap_or(0) as usize;
    assert_eq!(
        max_id,
        objects.len(),
        "instance ids 1..=N, one per listed object"
    );
    for name in ["cloud_raw.ply", "cloud_completed.ply"] {
        let cloud = a4t_io::ply::read_ply(&dir.join(name)).unwrap();
        assert!(!cloud.is_empty() && cloud.colors.is_some(), "{name}");
    }
    let panel = a4t_io::png::read_rgb(&dir.join("panel.png")).unwrap();
    assert!(
        panel.width() > completed.width(),
        "the panel holds several tiles"
    );
    for o in objects {
        if !o["steps"].as_array().unwrap().is_empty() {
            let id = o["instance_id"].as_u64().unwrap();
            assert!(dir.join(format!("steps/object{id}.png")).is_file());
        }
    }
}

#[test]
fn test_run_on_a_dataset_folder_with_oracle_perception() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path(), "3");
    let out = tmp.path().join("out");
    let o = a4t(&[
        "run",
        "--dir",
        &data,
        "--perception",
        "oracle",
        "--limit",
        "2",
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ds = Dataset::open(Path::new(&data)).unwrap();
    for id in ds.all_ids().into_iter().take(2) {
        check_frame_outputs(&out.join(id.dir_name()));
    }
    assert!(!out.join("000002").exists(), "--limit 2");
}

/// The first scene of `data` as user files: its RGB and raw depth PNGs and a4t intrinsics.
fn user_frame(data: &str, dir: &Path) -> (String, String, String) {
    let ds = Dataset::open(Path::new(data)).unwrap();
    let id = ds.all_ids()[0];
    let scene = ds.scene_dir(id);
    let k = dir.join("camera.json");
    a4t_io::intrinsics::save_intrinsics(&k, &ds.load(id).unwrap().intrinsics).unwrap();
    let s = |p: PathBuf| p.display().to_string();
    (
        s(scene.join("rgb.png")),
        s(scene.join("depth_raw.png")),
        s(k),
    )
}

#[test]
fn test_run_rejects_bad_input_before_loading_anything_else() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path(), "1");
    let (rgb, depth, k) = user_frame(&data, tmp.path());
    let out = tmp.path().join("out").display().to_string();
    // A depth scale that makes the readings kilometres.
    let o = a4t(&[
        "run",
        "--rgb",
        &rgb,
        "--depth",
        &depth,
        "--intrinsics",
        &k,
        "--depth-scale",
        "1",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("depth_raw.png") && e.contains("implausible depth"),
        "{e}"
    );
    // A label map given as the colour frame.
    let scene = Path::new(&rgb).parent().unwrap();
    let labels = scene.join("instances.png").display().to_string();
    let o = a4t(&[
        "run",
        "--rgb",
        &labels,
        "--depth",
        &depth,
        "--intrinsics",
        &k,
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("instances.png") && e.contains("8-bit RGB"),
        "{e}"
    );
    // Oracle perception has no ground truth for a user's frame.
    let o = a4t(&[
        "run",
        "--rgb",
        &rgb,
        "--depth",
        &depth,
        "--intrinsics",
        &k,
        "--perception",
        "oracle",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("needs ground truth"));
    assert!(!Path::new(&out).exists(), "nothing written on bad input");
}

#[cfg(feature = "nets")]
#[test]
fn test_run_on_one_user_frame_with_the_networks() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path(), "1");
    let (rgb, depth, k) = user_frame(&data, tmp.path());
    let out = tmp.path().join("out");
    let o = a4t(&[
        "run",
        "--rgb",
        &rgb,
        "--depth",
        &depth,
        "--intrinsics",
        &k,
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_frame_outputs(&out);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(json["perception"]["objects"], "networks");
    // `--occlusion-offset 0`: the boundary labels at the network's argmax instead of the
    // pipeline's favoured occlusion (a much thinner occlusion band): the panel's boundary
    // tile shows it.
    let argmax = tmp.path().join("argmax");
    let frame_args = ["run", "--rgb", &rgb, "--depth", &depth, "--intrinsics", &k];
    let o = a4t(&[
        &frame_args[..],
        &[
            "--occlusion-offset",
            "0",
            "--out",
            &argmax.display().to_string(),
        ],
    ]
    .concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let panel = |d: &Path| std::fs::read(d.join("panel.png")).unwrap();
    assert_ne!(panel(&out), panel(&argmax), "the offset reaches the labels");
    // An offset that is no number is refused before anything is written.
    let bad = tmp.path().join("bad");
    for (flag, value) in [("--occlusion-offset", "NaN"), ("--mask-offset", "inf")] {
        let o = a4t(&[
            &frame_args[..],
            &[flag, value, "--out", &bad.display().to_string()],
        ]
        .concat());
        assert_eq!(o.status.code(), Some(1));
        assert!(
            stderr(&o).contains(&format!("{flag} must be finite")),
            "{}",
            stderr(&o)
        );
        assert!(!bad.exists(), "nothing written on bad input");
    }
}

#[cfg(feature = "nets")]
#[test]
fn test_run_on_the_real_cleargrasp_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let real = repo_file("../shared/data/cleargrasp-real-d435");
    let out = tmp.path().join("out");
    let o = a4t(&["run", "--dir", &real, "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for id in ["000000080", "000000123"] {
        check_frame_outputs(&out.join(id));
    }
}

#[cfg(feature = "nets")]
#[test]
fn test_eval_depth_prints_the_oracle_and_the_predicted_tables() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path(), "10");
    let out = tmp.path().join("tables").display().to_string();
    let o = a4t(&[
        "eval",
        "depth",
        "--data",
        &data,
        "--inputs",
        "predicted",
        "--predict",
        "normals",
        "--out",
        &out,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("oracle inputs"), "{text}");
    assert!(
        text.contains("predicted normals, the rest oracle inputs"),
        "{text}"
    );
    for f in [
        "table_ii.json",
        "table_ii_predicted.json",
        "table_ii_predicted.md",
    ] {
        assert!(Path::new(&out).join(f).is_file(), "{f}");
    }
}

/// The per-frame table of `a4t eval depth --cleargrasp … --out OUT`
/// (`cleargrasp_real_predicted_per_frame.json`): one row per frame, whose raw-depth RMSE
/// is the one computed here from the frame alone (ClearGrasp's protocol,
/// `frames::cleargrasp_frame`; the transparent pixels with a true depth).
#[cfg(feature = "nets")]
fn check_per_frame_raw_depth(out: &Path, real: &str) {
    use a4t_eval::depth::{DepthAccumulator, DepthRegion};
    let table: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("cleargrasp_real_predicted_per_frame.json")).unwrap(),
    )
    .unwrap();
    let rows = table["rows"].as_array().unwrap();
    let ds = a4t_io::cleargrasp::ClearGraspDataset::open(Path::new(real)).unwrap();
    assert_eq!(rows.len(), ds.ids().len(), "{table}");
    for id in ds.ids() {
        let s = ds.load(id).unwrap();
        let size = a4t_pipeline::frames::CLEARGRASP_FRAME_SIZE;
        let (frame, truth) = a4t_pipeline::frames::cleargrasp_frame(&s, size)
            .unwrap()
            .unwrap();
        let mut acc = DepthAccumulator::new();
        let labels = truth.evaluation_labels().unwrap();
        acc.add_image(
            &frame.depth.sanitized(),
            truth.depth.as_ref().unwrap(),
            &labels,
        )
        .unwrap();
        let expected = acc.mean(DepthRegion::All).unwrap().rmse_m;
        let row = rows.iter().find(|r| r["name"] == id.as_str()).unwrap();
        let got = row["values"][0].as_f64().unwrap();
        assert!((got - expected).abs() < 1e-6, "{id}: {got} vs {expected}");
        // The other methods have a figure per frame too.
        assert!(
            row["values"]
                .as_array()
                .unwrap()
                .iter()
                .all(|v| v.as_f64().is_some())
        );
    }
}

/// `a4t eval depth --cleargrasp --inputs predicted`: with the files' true normals
/// (`--predict boundaries,affordance`) and the object's readings as a last resort (the
/// paper's choice for exact normals) the real frames' a4t error drops below the one with
/// every input predicted, by its mean absolute error and its δ1.05 (means over the two
/// frames: MAE 0.0266 → 0.0110 m, δ1.05 58.9 → 99.3 % with the masks pasted at the frame's
/// size), while the raw depth, which no input changes, scores the same in both. Not by
/// the RMSE: a few glass pixels far off dominate frame 080's (true normals 0.058 m at MAE
/// 0.015 m), and its mean, 0.0325 against 0.0331 m all predicted before the paste, is
/// 0.0330 against 0.0322 after it (the last releases: 0.0310 against 0.0377 with the argmax
/// boundary labels; with the readings in every step, the pipeline's default for predicted
/// normals, 0.042 m since the region detector trained on crops). `--predict` without
/// boundaries or affordance is refused, since the real frames have no such labels.
#[cfg(feature = "nets")]
#[test]
fn test_eval_depth_on_the_real_frames_with_their_true_normals() {
    let tmp = tempfile::tempdir().unwrap();
    let real = repo_file("../shared/data/cleargrasp-real-d435");
    let errors = |predict: &str, raw_readings: &str, name: &str| -> ([f64; 2], f64) {
        let out = tmp.path().join(predict.replace(',', "-"));
        let o = a4t(&[
            "eval",
            "depth",
            "--cleargrasp",
            &real,
            "--inputs",
            "predicted",
            "--predict",
            predict,
            "--raw-readings",
            raw_readings,
            "--out",
            &out.display().to_string(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let table: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join("cleargrasp_real_predicted.json")).unwrap(),
        )
        .unwrap();
        let rows = table["rows"].as_array().unwrap();
        // Columns: RMSE, REL, MAE, δ1.05, … (`a4t_eval::table`).
        let value = |row: &str, column: usize| -> f64 {
            let r = rows.iter().find(|r| r["name"] == row).unwrap_or_else(|| {
                panic!("no row {row}: {table}");
            });
            r["values"][column].as_f64().unwrap()
        };
        let a4t = [2, 3].map(|c| value(name, c));
        check_per_frame_raw_depth(&out, &real);
        (a4t, value("Raw depth", 0))
    };
    let ([mae_p, delta_p], raw_p) =
        errors("normals,boundaries,affordance", "auto", "a4t (multi-step)");
    let ([mae_t, delta_t], raw_t) =
        errors("boundaries,affordance", "last-resort", "a4t (multi-step)");
    assert!(
        mae_t < mae_p && delta_t > delta_p,
        "MAE / δ1.05: true normals {mae_t} m / {delta_t} %, predicted {mae_p} m / {delta_p} %"
    );
    assert_eq!(raw_p, raw_t);

    let o = a4t(&[
        "eval",
        "depth",
        "--cleargrasp",
        &real,
        "--inputs",
        "predicted",
        "--predict",
        "normals,affordance",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no boundary or affordance labels"),
        "{}",
        stderr(&o)
    );
}

#[cfg(not(feature = "nets"))]
#[test]
fn test_network_perception_explains_a_build_without_networks() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path(), "1");
    let out = tmp.path().join("out").display().to_string();
    for args in [
        vec!["run", "--dir", data.as_str(), "--out", out.as_str()],
        vec!["demo", "--out", out.as_str()],
        vec![
            "eval",
            "depth",
            "--data",
            data.as_str(),
            "--inputs",
            "predicted",
        ],
    ] {
        let o = a4t(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains("no networks"), "{}", stderr(&o));
    }
}

#[test]
fn test_eval_manipulation_prints_table_iii_with_attempts() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path(), "10");
    let out = tmp.path().join("tables");
    let o = a4t(&[
        "eval",
        "manipulation",
        "--data",
        &data,
        "--split",
        "train",
        "--limit",
        "3",
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("Table III layout"), "{text}");
    for row in [
        "Raw depth",
        "ClearGrasp-style",
        "a4t (multi-step)",
        "(true depth)",
    ] {
        assert!(text.contains(row), "row {row} missing:\n{text}");
    }
    assert!(
        std::fs::read_dir(&out).unwrap().count() >= 2,
        "JSON and Markdown written"
    );
}

/// `a4t eval normals|affordance --cleargrasp`: the table's glass angle of frame 080 against
/// the same network's prediction scored here by the plain acos of the normalised dot
/// product over the transparent mask, the mean row against its two frames, the detection
/// IoU within [0, 1]; boundaries are refused (the real frames have no boundary labels).
#[cfg(feature = "nets")]
#[test]
fn test_eval_normals_and_detections_on_the_real_cleargrasp_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let real = repo_file("../shared/data/cleargrasp-real-d435");
    let weights = repo_file("weights/normals-small.safetensors");
    let out = tmp.path().join("tables");
    let o = a4t(&[
        "eval",
        "normals",
        "--cleargrasp",
        &real,
        "--weights",
        &weights,
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("normals_cleargrasp_real.json")).unwrap())
            .unwrap();
    let mean_of = |row: &str| -> f64 {
        let rows = table["rows"].as_array().unwrap();
        let r = rows.iter().find(|r| r["name"] == row).unwrap_or_else(|| {
            panic!("no row {row}: {table}");
        });
        r["values"][0].as_f64().unwrap()
    };
    let ds = a4t_io::cleargrasp::ClearGraspDataset::open(Path::new(&real)).unwrap();
    let s = ds.load("000000080").unwrap();
    let size = a4t_pipeline::frames::CLEARGRASP_FRAME_SIZE;
    let net =
        a4t_nets::infer::NormalsPredictor::load(&weights, a4t_nets::default_device()).unwrap();
    let depth = s.raw_depth.as_ref().unwrap().resize_nearest(size);
    let pred = net.predict(&s.rgb.resize_nearest(size), &depth).unwrap();
    let (gt, mask) = (s.normals.resize_nearest(size), s.mask.resize_nearest(size));
    let (mut sum, mut count) = (0.0f64, 0usize);
    for y in 0..size.height {
        for x in 0..size.width {
            let g = gt.at(y, x).map(f64::from);
            let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if mask.at(y, x)[0] == 0 || gn == 0.0 {
                continue;
            }
            let p = pred.at(y, x).map(f64::from);
            let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let c = (p[0] * g[0] + p[1] * g[1] + p[2] * g[2]) / (pn * gn);
            sum += c.clamp(-1.0, 1.0).acos().to_degrees();
            count += 1;
        }
    }
    assert!(count > 1000, "{count} glass pixels");
    let glass_080 = mean_of("000000080, transparent");
    assert!((glass_080 - sum / count as f64).abs() < 0.01, "{glass_080}");
    let both = 0.5 * (glass_080 + mean_of("000000123, transparent"));
    assert!((mean_of("mean, transparent") - both).abs() < 1e-9);

    let o = a4t(&[
        "eval",
        "affordance",
        "--cleargrasp",
        &real,
        "--weights",
        &repo_file("weights/affordance-small.safetensors"),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let det: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("affordance_cleargrasp_real.json")).unwrap(),
    )
    .unwrap();
    let rows = det["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3, "{det}");
    for r in rows {
        let iou = r["values"][1].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&iou), "{r}");
    }

    let o = a4t(&[
        "eval",
        "boundaries",
        "--cleargrasp",
        &real,
        "--weights",
        &repo_file("weights/boundaries-small.safetensors"),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no boundary labels"), "{}", stderr(&o));
}
