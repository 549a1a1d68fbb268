//! `a4t train` and `a4t eval normals|boundaries|affordance` through the binary. With the
//! `nets` feature: a tiny dataset, two epochs of the CI normals configuration and one of the
//! CI AffordanceNet, a warm start of it grown by the mask head's C2 merge, evaluation of the
//! checkpoints, and the errors for a mismatched task or checkpoint. Without it (`cargo test
//! -p a4t_cli --no-default-features`, as `.ci/run` does): the commands exist and say that
//! this build has no networks.

mod common;

#[cfg(feature = "nets")]
use common::stdout;
use common::{a4t, repo_file, stderr};

#[cfg(not(feature = "nets"))]
#[test]
fn test_network_commands_explain_a_build_without_networks() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().display().to_string();
    let config = repo_file("configs/train/ci-normals.toml");
    for args in [
        vec![
            "train", "normals", "--data", &out, "--config", &config, "--out", &out,
        ],
        vec!["eval", "normals", "--data", &out, "--weights", &config],
        vec!["eval", "boundaries", "--data", &out, "--weights", &config],
        vec!["eval", "affordance", "--data", &out, "--weights", &config],
        vec![
            "calibrate",
            "boundaries",
            "--data",
            &out,
            "--weights",
            &config,
        ],
        vec!["average", "--out", &out, &config, &config],
    ] {
        let o = a4t(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = stderr(&o);
        assert!(err.contains("no networks") && err.contains("nets"), "{err}");
    }
}

/// `a4t calibrate boundaries --out` on the shipped boundary network: the checkpoint it
/// writes carries the offsets it chose, and `a4t eval boundaries` with it scores on the
/// same split exactly the IoU the sweep printed for them (the sweep counts every grid
/// point in one pass; the evaluation decides and counts on its own).
#[cfg(feature = "nets")]
#[test]
fn test_calibrate_boundaries_through_the_cli() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data").display().to_string();
    let o = a4t(&[
        "synth", "--out", &data, "--scenes", "10", "--seed", "5", "--width", "160", "--height",
        "90",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let weights = repo_file("weights/boundaries-small.safetensors");
    let calibrated = tmp
        .path()
        .join("calibrated.safetensors")
        .display()
        .to_string();
    let o = a4t(&[
        "calibrate",
        "boundaries",
        "--weights",
        &weights,
        "--data",
        &data,
        "--split",
        "val",
        "--out",
        &calibrated,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    let best: Vec<f64> = table
        .lines()
        .find(|l| l.starts_with("best ("))
        .and_then(|l| l.split('|').nth(1))
        .map(|v| v.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|| panic!("no best row: {table}"));
    assert_eq!(best.len(), 4, "{table}");
    let eval_out = tmp.path().join("eval");
    let o = a4t(&[
        "eval",
        "boundaries",
        "--data",
        &data,
        "--split",
        "val",
        "--weights",
        &calibrated,
        "--out",
        &eval_out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_out.join("boundaries.json")).unwrap())
            .unwrap();
    let values = json["rows"][0]["values"].as_array().unwrap();
    for (b, v) in best.iter().zip(values) {
        // A class in neither map scores 0 in the sweep and null in the table.
        let v = v.as_f64().unwrap_or(0.0);
        assert!((b - v).abs() <= 5e-4, "sweep {best:?} vs eval {values:?}");
    }
    // Bad grids are errors before any work.
    let o = a4t(&[
        "calibrate",
        "boundaries",
        "--weights",
        &weights,
        "--data",
        &data,
        "--step",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--step"), "{}", stderr(&o));
}

/// `[train] keep_epochs` keeps every epoch's checkpoint and `a4t average` writes their mean,
/// a checkpoint like any other (the arithmetic is `Checkpoint::average`'s unit test).
#[cfg(feature = "nets")]
#[test]
fn test_keep_epochs_then_average_through_the_cli() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data").display().to_string();
    let o = a4t(&[
        "synth", "--out", &data, "--scenes", "12", "--seed", "3", "--width", "96", "--height", "54",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let config = tmp.path().join("keep.toml");
    let base = repo_file("configs/train/ci-normals.toml");
    std::fs::write(
        &config,
        format!("base = {base:?}\n[train]\nkeep_epochs = true\n"),
    )
    .unwrap();
    let run = tmp.path().join("run");
    let o = a4t(&[
        "train",
        "normals",
        "--data",
        &data,
        "--config",
        &config.display().to_string(),
        "--out",
        &run.display().to_string(),
        "--epochs",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The angles a checkpoint scores on the test split (the table without its title).
    let scores = |weights: &str| {
        let o = a4t(&[
            "eval",
            "normals",
            "--data",
            &data,
            "--split",
            "test",
            "--weights",
            weights,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let rows: Vec<String> = stdout(&o)
            .lines()
            .filter(|l| l.starts_with("all valid") || l.starts_with("transparent objects"))
            .map(String::from)
            .collect();
        assert_eq!(rows.len(), 2, "{}", stdout(&o));
        rows
    };
    let file = |f: &str| run.join(f).display().to_string();
    let epochs = [file("epoch-001.safetensors"), file("epoch-002.safetensors")];
    assert_eq!(scores(&epochs[1]), scores(&file("last.safetensors")));
    assert!(scores(&epochs[0]) != scores(&epochs[1]));
    let mean = tmp.path().join("mean.safetensors").display().to_string();
    let o = a4t(&["average", "--out", &mean, &epochs[0], &epochs[1]]);
    assert!(o.status.success(), "{}", stderr(&o));
    let averaged = scores(&mean);
    assert!(averaged != scores(&epochs[0]) && averaged != scores(&epochs[1]));

    // Another network's checkpoint is refused, naming it; so is writing over an input.
    let boundaries = repo_file("weights/boundaries-small.safetensors");
    let o = a4t(&["average", "--out", &mean, &epochs[0], &boundaries]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("boundaries-small.safetensors"),
        "{}",
        stderr(&o)
    );
    let o = a4t(&["average", "--out", &epochs[1], &epochs[0], &epochs[1]]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("one of the checkpoints"),
        "{}",
        stderr(&o)
    );
    // Also when spelt another way.
    let again = run.join("..").join("run").join("epoch-002.safetensors");
    let o = a4t(&[
        "average",
        "--out",
        &again.display().to_string(),
        &epochs[0],
        &epochs[1],
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(scores(&epochs[1]), scores(&file("last.safetensors")));
}

#[cfg(feature = "nets")]
#[test]
fn test_train_then_eval_through_the_cli() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data").display().to_string();
    let run = tmp.path().join("run");
    let run_s = run.display().to_string();
    let o = a4t(&[
        "synth", "--out", &data, "--scenes", "12", "--seed", "3", "--width", "96", "--height", "54",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let config = repo_file("configs/train/ci-normals.toml");
    let o = a4t(&[
        "train", "normals", "--data", &data, "--config", &config, "--out", &run_s, "--epochs", "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "last.safetensors",
        "best.safetensors",
        "metrics.csv",
        "metrics.json",
        "loss_curve.png",
    ] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");

    // Resume without --config: the checkpoint's configuration, one more epoch.
    let last = run.join("last.safetensors").display().to_string();
    let o = a4t(&[
        "train", "normals", "--data", &data, "--resume", &last, "--out", &run_s, "--epochs", "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");

    let eval_out = tmp.path().join("eval");
    let best = run.join("best.safetensors").display().to_string();
    let o = a4t(&[
        "eval",
        "normals",
        "--data",
        &data,
        "--split",
        "test",
        "--weights",
        &best,
        "--out",
        &eval_out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    assert!(
        table.contains("all valid") && table.contains("transparent objects"),
        "{table}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_out.join("normals.json")).unwrap())
            .unwrap();
    let mean = json["rows"][0]["values"][0].as_f64().unwrap();
    assert!((0.0..=180.0).contains(&mean), "{json}");
    assert!(eval_out.join("normals.md").is_file());

    // Mismatches are errors that name the file and the two tasks.
    let o = a4t(&[
        "train",
        "boundaries",
        "--data",
        &data,
        "--config",
        &config,
        "--out",
        &run_s,
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("ci-normals.toml") && err.contains("`boundaries`"),
        "{err}"
    );
    let o = a4t(&["eval", "boundaries", "--data", &data, "--weights", &best]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("best.safetensors") && err.contains("task `normals`"),
        "{err}"
    );
    let o = a4t(&["eval", "affordance", "--data", &data, "--weights", &best]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("task `normals`"), "{}", stderr(&o));

    // One epoch of the tiny AffordanceNet, then Table I with the scoring overridden and the
    // ground-truth-box row of the second stage.
    let det_run = tmp.path().join("det");
    let config = repo_file("configs/train/ci-affordance.toml");
    let o = a4t(&[
        "train",
        "affordance",
        "--data",
        &data,
        "--config",
        &config,
        "--out",
        &det_run.display().to_string(),
        "--epochs",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let det_best = det_run.join("best.safetensors").display().to_string();
    let o = a4t(&[
        "eval",
        "affordance",
        "--data",
        &data,
        "--weights",
        &det_best,
        "--score",
        "objectness",
        "--score-threshold",
        "0.3",
        "--gt-boxes",
        "--out",
        &eval_out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    assert!(
        table.contains("AFF-C + fusion (best; objectness > 0.3)")
            && table.contains("AFF-C + fusion (best; ground-truth boxes)"),
        "{table}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_out.join("affordance.json")).unwrap())
            .unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "{json}");
    for row in rows {
        for v in row["values"].as_array().unwrap() {
            assert!((0.0..=1.0).contains(&v.as_f64().unwrap()), "{json}");
        }
    }

    // A warm start of the same network grown by the C2 merge of the mask head: every old
    // tensor loads, the four of `mask_fpn` are new, and the epochs count from zero.
    let fpn_config = tmp.path().join("ci-affordance-fpn.toml");
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "mode = \"aff_c_fusion\" }",
        "mode = \"aff_c_fusion\", mask_features = \"fpn_c2\" }",
    );
    assert!(
        text.contains("fpn_c2"),
        "ci-affordance.toml changed: {text}"
    );
    std::fs::write(&fpn_config, text).unwrap();
    let fpn_run = tmp.path().join("fpn");
    let fpn_args = |extra: &[&str]| {
        let mut args = vec![
            "train".to_string(),
            "affordance".into(),
            "--data".into(),
            data.clone(),
            "--config".into(),
            fpn_config.display().to_string(),
            "--out".into(),
            fpn_run.display().to_string(),
            "--epochs".into(),
            "1".into(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        args
    };
    let args = fpn_args(&["--init", &det_best]);
    let o = a4t(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let log = stderr(&o);
    assert!(
        log.contains("warm start")
            && log.contains("4 new (mask_fpn.")
            && log.contains("0 of the file unused"),
        "{log}"
    );
    let csv = std::fs::read_to_string(fpn_run.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    // --init starts a run, --resume continues one: not both.
    let args = fpn_args(&["--init", &det_best, "--resume", &det_best]);
    let o = a4t(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--init"), "{}", stderr(&o));
    // A checkpoint of another task is refused by name.
    let args = fpn_args(&["--init", &best]);
    let o = a4t(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("task `normals`"), "{}", stderr(&o));
}
