//! Training end to end on a fixed small synthetic set (issue #4, §5): 20 generated scenes at
//! 96x54, the tiny configurations of `configs/train/ci-*.toml` at 64x48. The normals loss
//! must fall well below its start (final-epoch mean < 0.5 × first-epoch mean); checkpoints,
//! the CSV log (one row per epoch) and the loss curve are written; a reloaded checkpoint
//! holds exactly the trained weights; a resumed run continues the epoch counter and the
//! history; the predictors run at another frame size; wrong and corrupt checkpoints give
//! errors that name the file and what is wrong (§9).

use std::path::{Path, PathBuf};

use a4t_core::ImageSize;
use a4t_io::dataset::{Dataset, SceneSample};
use a4t_nets::checkpoint::{Checkpoint, LoadMode};
use a4t_nets::det::targets::DetTarget;
use a4t_nets::infer::{
    AffordancePredictor, BoundaryPrediction, BoundaryPredictor, DetectionOverrides, GlassPredictor,
    NormalsPredictor, tensor_to_labels,
};
use a4t_nets::model::{AffordanceSpec, DeepLabPreset, DeepLabSpec};
use a4t_nets::seg::DeepLabConfig;
use a4t_nets::train::augment::SampleAugment;
use a4t_nets::train::log::files;
use a4t_nets::train::tasks::{BoundariesTask, GlassTask, NormalsTask};
use a4t_nets::train::{
    SampleCache, Task, TrainConfig, TrainSummary, Trainer, load_caches, load_caches_from,
};
use a4t_synth::{SynthConfig, generate_dataset};
use tch::Device;

fn config(name: &str) -> TrainConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/train")
        .join(name);
    TrainConfig::load(&path).unwrap()
}

/// 20 scenes at 96x54 (14 train, 4 val, 2 test), generated once per test binary run.
fn dataset(dir: &Path) -> PathBuf {
    let mut cfg = SynthConfig::default();
    cfg.image.width = 96;
    cfg.image.height = 54;
    cfg.output.write_preview = false;
    let out = dir.join("data");
    generate_dataset(&out, &cfg, 5, 20, &|| ()).unwrap();
    out
}

/// The first scene of `data`'s test split, for inference on a whole frame.
fn first_test_scene(data: &Path) -> SceneSample {
    let ds = Dataset::open(data).unwrap();
    ds.load(ds.ids(a4t_io::dataset::Split::Test)[0]).unwrap()
}

/// The `name` configuration training on `crop`-sized crops, each holding an object whole
/// 4 times in 5 (issue #15), validated.
fn on_crops(name: &str, crop: [usize; 2]) -> TrainConfig {
    let mut cfg = config(name);
    cfg.augment.crop = Some(crop);
    cfg.augment.crop_on_object = 0.8;
    cfg.validate("test").unwrap();
    cfg
}

/// libtorch's seed is global: the tests take turns so that each run is deterministic.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Creates `run` and trains `task` there for the configured epochs.
fn train_to_end<T: Task>(
    task: T,
    cfg: TrainConfig,
    (train, val): (SampleCache, SampleCache),
    run: &Path,
) -> TrainSummary {
    std::fs::create_dir_all(run).unwrap();
    Trainer::new(task, cfg, train, val, run)
        .unwrap()
        .run()
        .unwrap()
}

fn variables_equal(a: &tch::nn::VarStore, b: &tch::nn::VarStore) -> bool {
    let (va, vb) = (a.variables(), b.variables());
    va.len() == vb.len()
        && va
            .iter()
            .all(|(k, t)| vb.get(k).is_some_and(|u| t.equal(u)))
}

#[test]
fn test_normals_training_learns_checkpoints_and_resumes() {
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let mut cfg = config("ci-normals.toml");
    cfg.train.epochs = 6;
    let (train, val) = load_caches(&cfg, &data, true, false).unwrap();
    assert_eq!(train.size(), ImageSize::new(64, 48));
    let run = tmp.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    let task = NormalsTask::new(&cfg, Device::Cpu).unwrap();
    let mut trainer = Trainer::new(task, cfg.clone(), train, val, &run).unwrap();
    let summary = trainer.run().unwrap();

    // The loss falls well below its start.
    let h = &summary.history;
    assert_eq!(h.len(), 6);
    let (first, last) = (h[0].train_loss, h[5].train_loss);
    eprintln!(
        "normals train loss per epoch: {:?}",
        h.iter().map(|r| r.train_loss).collect::<Vec<_>>()
    );
    assert!(last < 0.5 * first, "train loss {first} -> {last}: {h:#?}");
    assert!(
        h.iter()
            .all(|r| r.val_loss.is_some_and(f64::is_finite) && r.steps == 4)
    );
    let mean_deg = |r: &a4t_nets::train::log::EpochRecord| {
        r.metrics
            .iter()
            .find(|(k, _)| k == "val_mean_deg")
            .unwrap()
            .1
            .unwrap()
    };
    assert!(
        mean_deg(&h[5]) < mean_deg(&h[0]),
        "{} -> {}",
        mean_deg(&h[0]),
        mean_deg(&h[5])
    );

    // Logs: one CSV row per epoch, a decodable loss curve, the resolved configuration.
    let csv = std::fs::read_to_string(run.join(files::METRICS_CSV)).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6);
    let curve = a4t_io::png::read_rgb(&run.join(files::LOSS_CURVE)).unwrap();
    assert_eq!(curve.size(), ImageSize::new(640, 360));
    let saved: TrainConfig = a4t_io::atomic::read_json(&run.join(files::CONFIG)).unwrap();
    assert_eq!(saved, cfg);

    // A reloaded checkpoint holds exactly the trained weights and the configuration.
    let ckpt = Checkpoint::read(&summary.last_checkpoint).unwrap();
    assert_eq!(ckpt.config::<TrainConfig>().unwrap(), cfg);
    assert_eq!(ckpt.metadata("a4t.train.epoch"), Some("6"));
    let fresh = NormalsTask::new(
        &TrainConfig {
            seed: 99,
            ..cfg.clone()
        },
        Device::Cpu,
    )
    .unwrap();
    assert!(!variables_equal(
        fresh.var_store(),
        trainer.task().var_store()
    ));
    ckpt.load_into(fresh.var_store(), LoadMode::Strict).unwrap();
    assert!(variables_equal(
        fresh.var_store(),
        trainer.task().var_store()
    ));
    assert!(summary.best_checkpoint.exists());

    // Resume: epoch counter and history continue.
    let mut more = cfg.clone();
    more.train.epochs = 7;
    let (train, val) = load_caches(&more, &data, true, false).unwrap();
    let run2 = tmp.path().join("run2");
    std::fs::create_dir_all(&run2).unwrap();
    let task = NormalsTask::new(&more, Device::Cpu).unwrap();
    let mut resumed = Trainer::new(task, more, train, val, &run2).unwrap();
    resumed.resume(&summary.last_checkpoint).unwrap();
    assert_eq!(resumed.history(), &h[..]);
    assert!(variables_equal(
        resumed.task().var_store(),
        trainer.task().var_store()
    ));
    let s2 = resumed.run().unwrap();
    assert_eq!(s2.history.len(), 7);
    assert_eq!(s2.history[6].epoch, 7);
    assert_eq!(&s2.history[..6], &h[..]);
    let csv2 = std::fs::read_to_string(run2.join(files::METRICS_CSV)).unwrap();
    assert_eq!(csv2.lines().count(), 1 + 7);

    // Inference at the dataset's own frame size (96x54, not the 64x48 input size).
    let scene = first_test_scene(&data);
    let net = NormalsPredictor::load(&summary.best_checkpoint, Device::Cpu).unwrap();
    let normals = net.predict(&scene.rgb, &scene.raw_depth).unwrap();
    assert_eq!(normals.size(), ImageSize::new(96, 54));
    for px in normals.as_slice().chunks(3) {
        let norm = px.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "{px:?}");
    }

    // Multi-scale: the normalised sum of the unit normals of each scale run alone; the
    // checkpoint's own scale is the default; no scale or a non-positive one is refused.
    let at = |scales: &[f64]| {
        NormalsPredictor::load(&summary.best_checkpoint, Device::Cpu)
            .unwrap()
            .with_scales(scales)
            .unwrap()
            .predict(&scene.rgb, &scene.raw_depth)
            .unwrap()
    };
    assert_eq!(at(&[1.0]), normals);
    let (half, both) = (at(&[0.5]), at(&[0.5, 1.0]));
    assert_ne!(half, normals);
    for ((a, b), m) in half
        .as_slice()
        .chunks(3)
        .zip(normals.as_slice().chunks(3))
        .zip(both.as_slice().chunks(3))
    {
        let sum = [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
        let norm = sum.iter().map(|v| v * v).sum::<f32>().sqrt();
        for k in 0..3 {
            assert!(
                (sum[k] / norm - m[k]).abs() < 1e-4,
                "{a:?} + {b:?} vs {m:?}"
            );
        }
    }
    for bad in [&[][..], &[0.0], &[1.0, f64::NAN]] {
        let err = NormalsPredictor::load(&summary.best_checkpoint, Device::Cpu)
            .unwrap()
            .with_scales(bad)
            .unwrap_err()
            .to_string();
        assert!(err.contains("normals scales"), "{err}");
    }

    // Wrong task, corrupt file, missing file: errors name the file and the problem.
    let err = BoundaryPredictor::load(&summary.best_checkpoint, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("best.safetensors") && err.contains("task `normals`, expected `boundaries`"),
        "{err}"
    );
    let junk = tmp.path().join("junk.safetensors");
    std::fs::write(&junk, b"not a checkpoint").unwrap();
    let err = NormalsPredictor::load(&junk, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("junk.safetensors") && err.contains("not a safetensors file"),
        "{err}"
    );
    let err = resumed.resume(&junk).unwrap_err().to_string();
    assert!(err.contains("junk.safetensors"), "{err}");
    // A checkpoint without a training configuration (e.g. converted torchvision weights).
    let foreign = tmp.path().join("foreign.safetensors");
    a4t_nets::checkpoint::save_checkpoint(trainer.task().var_store(), &"x", &[], &foreign).unwrap();
    let err = NormalsPredictor::load(&foreign, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(err.contains("not an a4t training checkpoint"), "{err}");
}

#[test]
fn test_boundary_training_runs_and_predicts_labels() {
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let mut cfg = config("ci-boundaries.toml");
    cfg.train.epochs = 4;
    let caches = load_caches(&cfg, &data, false, false).unwrap();
    let run = tmp.path().join("run");
    let task = BoundariesTask::new(&cfg, Device::Cpu).unwrap();
    let summary = train_to_end(task, cfg, caches, &run);
    let h = &summary.history;
    assert_eq!(h.len(), 4);
    eprintln!(
        "boundary train loss per epoch: {:?}",
        h.iter().map(|r| r.train_loss).collect::<Vec<_>>()
    );
    assert!(h[3].train_loss < 0.8 * h[0].train_loss, "{h:#?}");
    let names: Vec<&str> = h[0].metrics.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        names,
        [
            "val_iou_background",
            "val_iou_occlusion",
            "val_iou_contact",
            "val_mean_boundary_iou"
        ]
    );
    let scene = first_test_scene(&data);
    let net = BoundaryPredictor::load(&summary.last_checkpoint, Device::Cpu).unwrap();
    let pred = net.predict(&scene.rgb, &scene.raw_depth).unwrap();
    assert_eq!(pred.labels.size(), ImageSize::new(96, 54));
    assert!(pred.labels.as_slice().iter().all(|&l| l < 3));
    for px in pred.probabilities.as_slice().chunks(3) {
        assert!((px.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    }
    check_decision_offsets(&summary.last_checkpoint, &scene, &pred);
    check_depth_reading_boundaries(&summary.last_checkpoint, &data, tmp.path());
    let err = NormalsPredictor::load(&summary.last_checkpoint, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("task `boundaries`, expected `normals`"),
        "{err}"
    );
}

/// A boundary network that reads the raw depth too (`[model] depth_input`): batches carry
/// the depth's two channels after the RGB, moved with the pixels (crop, flip) but not
/// coloured; warm-started from the RGB file `ckpt` it loads every variable, widens the
/// stem's convolution alone and computes the RGB network's function whatever the depth;
/// trained, its predictor reads the depth (another depth, other probabilities) and refuses
/// a depth map of another size than the image.
fn check_depth_reading_boundaries(ckpt: &Path, data: &Path, tmp: &Path) {
    let rgb_cfg = config("ci-boundaries.toml");
    let mut cfg = config("ci-boundaries.toml");
    cfg.model.depth_input = true;
    cfg.train.epochs = 2;
    let (train, val) = load_caches(&cfg, data, false, false).unwrap();
    let s = &train.samples()[0];
    let depth = s.depth.as_ref().expect("depth cached");
    assert_eq!(depth.size(), [2, 48, 64]);
    let aug = SampleAugment {
        flip: true,
        brightness: 0.5,
        ..SampleAugment::IDENTITY
    };
    let batch = train.batch(&[0], &[aug], Device::Cpu);
    assert_eq!(batch.images.size(), [1, 5, 48, 64]);
    assert!(batch.images.get(0).narrow(0, 3, 2).equal(&depth.flip([-1])));
    let rgb = batch.images.get(0).narrow(0, 0, 3);
    assert!(rgb.allclose(&(s.image.flip([-1]) * 0.5), 1e-6, 1e-6, false));
    // Dropped on the objects' pixels (`augment.object_depth_dropout`), kept elsewhere.
    let dropped = SampleAugment {
        drop_object_depth: true,
        ..SampleAugment::IDENTITY
    };
    let cut = train
        .batch(&[0], &[dropped], Device::Cpu)
        .images
        .get(0)
        .narrow(0, 3, 2);
    let background = s.instances.eq(0).to_kind(tch::Kind::Float);
    assert!(cut.equal(&(depth * &background)));
    assert!(
        s.instances.ne(0).any().int64_value(&[]) == 1,
        "an object in the scene"
    );
    assert!(!cut.equal(depth));

    let (rgb_train, rgb_val) = load_caches(&rgb_cfg, data, false, false).unwrap();
    let dir = |name: &str| {
        let d = tmp.join(name);
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    let rgb_task = BoundariesTask::new(&rgb_cfg, Device::Cpu).unwrap();
    let mut rgb_trainer = Trainer::new(rgb_task, rgb_cfg, rgb_train, rgb_val, &dir("rgb")).unwrap();
    rgb_trainer.warm_start(ckpt).unwrap();
    let task = BoundariesTask::new(&cfg, Device::Cpu).unwrap();
    let variables = task.var_store().variables().len();
    let mut trainer = Trainer::new(task, cfg, train, val, &dir("depth")).unwrap();
    let info = trainer.warm_start(ckpt).unwrap();
    assert_eq!(info.loaded, variables, "{info:?}");
    assert_eq!(info.widened, ["backbone.conv1.weight"], "{info:?}");
    let images = &batch.images;
    let with_depth = trainer.task().net().forward_t(images, false).unwrap();
    let rgb_only = rgb_trainer
        .task()
        .net()
        .forward_t(&images.narrow(1, 0, 3), false)
        .unwrap();
    let diff = (&with_depth - &rgb_only).abs().max().double_value(&[]);
    assert!(diff < 1e-5, "the widened network differs by {diff}");

    let summary = trainer.run().unwrap();
    let net = BoundaryPredictor::load(&summary.last_checkpoint, Device::Cpu).unwrap();
    assert!(net.reads_depth());
    let scene = first_test_scene(data);
    let pred = net.predict(&scene.rgb, &scene.raw_depth).unwrap();
    let blind = net
        .predict(
            &scene.rgb,
            &a4t_core::DepthMap::filled(scene.raw_depth.size(), 0.0),
        )
        .unwrap();
    assert_ne!(pred.probabilities, blind.probabilities);
    let small = a4t_core::DepthMap::filled(ImageSize::new(48, 27), 0.0);
    let err = net.predict(&scene.rgb, &small).unwrap_err().to_string();
    assert!(err.contains("raw depth") && err.contains("96x54"), "{err}");
}

/// Decision offsets written into a copy of a boundary checkpoint
/// (`Checkpoint::write_with_metadata`, as `a4t calibrate boundaries --out` does) are read
/// back by `BoundaryPredictor::load` and decide its labels from the same probabilities
/// (`boundary_label`); an entry that is not two numbers is an error naming the key.
fn check_decision_offsets(
    ckpt: &std::path::Path,
    scene: &a4t_io::dataset::SceneSample,
    plain: &BoundaryPrediction,
) {
    use a4t_core::labels::boundary_label;
    use a4t_nets::checkpoint::Checkpoint;
    use a4t_nets::infer::BOUNDARY_LOG_OFFSETS_KEY;
    let dir = tempfile::tempdir().unwrap();
    let read = Checkpoint::read(ckpt).unwrap();
    // Large enough to flip pixels of a barely trained network.
    let offsets = [6.0f32, -1.0];
    let calibrated = dir.path().join("calibrated.safetensors");
    read.write_with_metadata(
        &[(BOUNDARY_LOG_OFFSETS_KEY, "[6.0,-1.0]".into())],
        &calibrated,
    )
    .unwrap();
    let net = BoundaryPredictor::load(&calibrated, Device::Cpu).unwrap();
    assert_eq!(net.log_offsets(), offsets);
    let pred = net.predict(&scene.rgb, &scene.raw_depth).unwrap();
    assert_eq!(pred.probabilities, plain.probabilities);
    let expected = pred
        .probabilities
        .map(|p| [boundary_label([p[0], p[1], p[2]], offsets)]);
    assert_eq!(pred.labels, expected);
    assert_ne!(pred.labels, plain.labels, "the offsets changed no label");
    // The plain decision back on demand.
    let again = net
        .with_log_offsets([0.0, 0.0])
        .predict(&scene.rgb, &scene.raw_depth)
        .unwrap();
    assert_eq!(again.labels, plain.labels);

    let bad = dir.path().join("bad.safetensors");
    read.write_with_metadata(&[(BOUNDARY_LOG_OFFSETS_KEY, "[1.0]".into())], &bad)
        .unwrap();
    let err = BoundaryPredictor::load(&bad, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(BOUNDARY_LOG_OFFSETS_KEY) && err.contains("bad.safetensors"),
        "{err}"
    );
}

#[test]
fn test_glass_training_runs_and_transfers_to_another_deeplab_task() {
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let cfg = config("ci-glass.toml");
    let caches = load_caches(&cfg, &data, false, false).unwrap();
    let run = tmp.path().join("run");
    let task = GlassTask::new(&cfg, Device::Cpu).unwrap();
    let summary = train_to_end(task, cfg, caches, &run);
    let h = &summary.history;
    assert_eq!(h.len(), 4);
    assert!(h[3].train_loss < 0.8 * h[0].train_loss, "{h:#?}");
    let names: Vec<&str> = h[0].metrics.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        names,
        ["val_iou_glass", "val_precision_glass", "val_recall_glass"]
    );
    let scene = first_test_scene(&data);
    let net = GlassPredictor::load(&summary.last_checkpoint, Device::Cpu).unwrap();
    let pred = net.predict(&scene.rgb).unwrap();
    assert_eq!(pred.mask.size(), ImageSize::new(96, 54));
    for (&m, p) in pred.mask.as_slice().iter().zip(pred.probability.as_slice()) {
        assert!((0.0..=1.0).contains(p));
        assert_eq!(m, u8::from(*p > 0.5));
    }

    // A boundary run may start from the glass network: all but the output layer, whose
    // width differs (2 classes against 3), load.
    let mut bcfg = config("ci-boundaries.toml");
    bcfg.train.epochs = 1;
    let (train, val) = load_caches(&bcfg, &data, false, false).unwrap();
    let brun = tmp.path().join("brun");
    std::fs::create_dir_all(&brun).unwrap();
    let task = BoundariesTask::new(&bcfg, Device::Cpu).unwrap();
    let variables = task.var_store().variables().len();
    let mut trainer = Trainer::new(task, bcfg, train, val, &brun).unwrap();
    let info = trainer.warm_start(&summary.last_checkpoint).unwrap();
    assert_eq!(info.missing, ["classifier.bias", "classifier.weight"]);
    assert_eq!(info.loaded, variables - 2);
    assert!(info.widened.is_empty());

    // A glass run with a wider backbone widens the glass file (its function kept,
    // `checkpoint::tests`): every variable loads, the backbone's and its readers' widened.
    let mut wcfg = config("ci-glass.toml");
    let tiny = DeepLabPreset::Tiny.config();
    wcfg.model.deeplab = Some(DeepLabSpec::Custom(DeepLabConfig {
        backbone: tiny.backbone.clone().with_width(2 * tiny.backbone.width),
        ..tiny
    }));
    let (train, val) = load_caches(&wcfg, &data, false, false).unwrap();
    let wrun = tmp.path().join("wrun");
    std::fs::create_dir_all(&wrun).unwrap();
    let task = GlassTask::new(&wcfg, Device::Cpu).unwrap();
    let variables = task.var_store().variables().len();
    let mut trainer = Trainer::new(task, wcfg, train, val, &wrun).unwrap();
    let info = trainer.warm_start(&summary.last_checkpoint).unwrap();
    assert!(
        info.missing.is_empty() && info.unused.is_empty(),
        "{info:?}"
    );
    assert_eq!(info.loaded, variables);
    assert!(
        info.widened.iter().any(|n| n == "backbone.conv1.weight"),
        "{info:?}"
    );
    assert!(
        !info.widened.iter().any(|n| n.starts_with("classifier")),
        "{info:?}"
    );
}

/// A normals network that reads the raw depth (`[model] depth_input`) trains, and its
/// flip-averaged prediction of a mirrored frame is the mirrored prediction with x negated,
/// which holds only if the mirrored view mirrors the depth's channels with the RGB; the
/// depth changes the prediction.
#[test]
fn test_normals_reading_the_depth_train_and_mirror_with_the_frame() {
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let mut cfg = config("ci-normals.toml");
    cfg.model.depth_input = true;
    cfg.train.epochs = 2;
    let caches = load_caches(&cfg, &data, true, false).unwrap();
    let run = tmp.path().join("run");
    let task = NormalsTask::new(&cfg, Device::Cpu).unwrap();
    let summary = train_to_end(task, cfg, caches, &run);
    assert!(summary.history.iter().all(|r| r.train_loss.is_finite()));
    let net = NormalsPredictor::load(&summary.last_checkpoint, Device::Cpu).unwrap();
    assert!(net.reads_depth());
    let scene = first_test_scene(&data);
    let size = scene.rgb.size();
    let mirror_x = |x: usize| size.width - 1 - x;
    let rgb = a4t_core::RgbImage::from_fn(size, |y, x| scene.rgb.at(y, mirror_x(x)));
    let depth = a4t_core::DepthMap::from_fn(size, |y, x| scene.raw_depth.at(y, mirror_x(x)));
    let direct = net.predict(&scene.rgb, &scene.raw_depth).unwrap();
    let mirrored = net.predict(&rgb, &depth).unwrap();
    let mut worst = 0f32;
    for y in 0..size.height {
        for x in 0..size.width {
            let [a, b, c] = direct.at(y, x);
            let m = mirrored.at(y, mirror_x(x));
            worst = worst.max((m[0] + a).abs().max((m[1] - b).abs()).max((m[2] - c).abs()));
        }
    }
    assert!(worst < 1e-4, "mirrored prediction off by {worst}");
    let blind = net
        .predict(&scene.rgb, &a4t_core::DepthMap::filled(size, 0.0))
        .unwrap();
    assert_ne!(blind, direct);
}

#[test]
fn test_training_on_crops_then_predicting_whole_frames() {
    // Issue #15: a DeepLab task trains on crops of the cached frames (64x48 here) and its
    // network then runs on whole frames of any size.
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let cfg = on_crops("ci-glass.toml", [32, 24]);
    let caches = load_caches(&cfg, &data, false, false).unwrap();
    assert!(caches.0.samples().iter().any(|s| !s.objects.is_empty()));
    let run = tmp.path().join("run");
    let task = GlassTask::new(&cfg, Device::Cpu).unwrap();
    let summary = train_to_end(task, cfg, caches, &run);
    let h = &summary.history;
    assert_eq!(h.len(), 4);
    assert!(h.iter().all(|r| r.train_loss.is_finite()), "{h:#?}");
    assert!(h[3].train_loss < h[0].train_loss, "{h:#?}");
    // Validation ran on whole frames: its IoU is a number.
    assert!(h[3].score.is_some(), "{h:#?}");
    let scene = first_test_scene(&data);
    let net = GlassPredictor::load(&summary.last_checkpoint, Device::Cpu).unwrap();
    let pred = net.predict(&scene.rgb).unwrap();
    assert_eq!(pred.mask.size(), ImageSize::new(96, 54));
}

#[test]
fn test_affordance_training_runs_and_validates_with_fw() {
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let cfg = config("ci-affordance.toml");
    let caches = load_caches(&cfg, &data, false, false).unwrap();
    let run = tmp.path().join("run");
    let task = a4t_nets::train::tasks::AffordanceTask::new(&cfg, Device::Cpu).unwrap();
    let summary = train_to_end(task, cfg.clone(), caches, &run);
    let h = &summary.history;
    eprintln!(
        "affordance train loss per epoch: {:?}",
        h.iter().map(|r| r.train_loss).collect::<Vec<_>>()
    );
    assert_eq!(h.len(), 3);
    assert!(
        h.iter()
            .all(|r| r.train_loss.is_finite() && r.val_loss.is_none())
    );
    assert!(h[2].train_loss < h[0].train_loss, "{h:#?}");
    let names: Vec<&str> = h[0].metrics.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        names,
        [
            "val_fw_contain",
            "val_fw_support",
            "val_fw_wrap_grasp",
            "val_fw_average"
        ]
    );
    // The checkpoint rebuilds the same network from its embedded, resolved configuration.
    let ckpt = Checkpoint::read(&summary.last_checkpoint).unwrap();
    let saved: TrainConfig = ckpt.config().unwrap();
    assert_eq!(saved, cfg);
    let again = a4t_nets::train::tasks::AffordanceTask::new(&saved, Device::Cpu).unwrap();
    ckpt.load_into(again.var_store(), LoadMode::Strict).unwrap();
    let csv = std::fs::read_to_string(run.join(files::METRICS_CSV)).unwrap();
    assert_eq!(csv.lines().count(), 4);

    // A wider mask head warm-starts from it: every tensor of another shape (the mask
    // head's convolutions; the logits' bias keeps its shape) starts fresh, the rest loads.
    let mut wide = cfg.clone();
    let mut net = cfg.affordance_net().unwrap();
    assert_eq!(net.heads.mask_channels, 8);
    net.heads.mask_channels = 16;
    wide.model.affordance = Some(AffordanceSpec::Custom(Box::new(net)));
    let task = a4t_nets::train::tasks::AffordanceTask::new(&wide, Device::Cpu).unwrap();
    let variables = task.var_store().variables().len();
    let caches = load_caches(&wide, &data, false, false).unwrap();
    let wide_run = tmp.path().join("wide");
    let mut trainer = Trainer::new(task, wide, caches.0, caches.1, &wide_run).unwrap();
    let info = trainer.warm_start(&summary.last_checkpoint).unwrap();
    let mut want: Vec<String> = ["conv1", "conv2", "conv3", "deconv1", "deconv2", "deconv3"]
        .iter()
        .flat_map(|l| ["bias", "weight"].map(|p| format!("roi_heads.mask.{l}.{p}")))
        .chain(["roi_heads.mask.logits.weight".to_string()])
        .collect();
    want.sort();
    assert_eq!(info.missing, want);
    assert_eq!(info.loaded, variables - want.len());
}

#[test]
fn test_affordance_trains_on_crops_whose_cut_objects_are_their_visible_part() {
    // Issue #15: the affordance task trains on crops too. The targets come from the cut
    // instance map, so an object the window cuts is the part of it inside (box clipped to
    // the window) and an object outside it is no target; validation and detection then
    // run on whole frames.
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let cfg = on_crops("ci-affordance.toml", [48, 32]);
    let caches = load_caches(&cfg, &data, false, false).unwrap();

    // A window whose left edge runs through the middle of an object's box.
    let cuttable = |b: &&[usize; 4]| b[2] - b[0] >= 4 && (b[0] + b[2]) / 2 + 48 <= 96;
    let (i, s, cut) = caches
        .0
        .samples()
        .iter()
        .enumerate()
        .find_map(|(i, s)| s.objects.iter().find(cuttable).map(|b| (i, s, *b)))
        .expect("a scene with an object at least 4 px wide left of the middle");
    let x0 = (cut[0] + cut[2]) / 2;
    let y0 = cut[1].min(54 - 32);
    let aug = SampleAugment {
        crop: Some([x0, y0, 48, 32]),
        ..SampleAugment::IDENTITY
    };
    let batch = caches.0.batch(&[i], &[aug], Device::Cpu);
    assert_eq!(batch.images.size(), [1, 3, 32, 48]);
    let instances = tensor_to_labels(&batch.instances.get(0)).unwrap();
    let affordance = tensor_to_labels(&batch.affordance.get(0)).unwrap();
    let target = DetTarget::from_labels(&instances, &affordance, &batch.class_ids[0], 3).unwrap();
    let full = |b: &[usize; 4]| [b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32];
    let window = [x0 as f32, y0 as f32, (x0 + 48) as f32, (y0 + 32) as f32];
    // Every target is a box of the window's frame, inside the window and inside (the clip
    // of) one of the frame's object boxes; the cut object starts at the window's left edge.
    assert!(!target.boxes.is_empty());
    for b in &target.boxes {
        assert!(
            b[0] >= 0.0 && b[1] >= 0.0 && b[2] <= 48.0 && b[3] <= 32.0,
            "{b:?}"
        );
        let in_frame = [
            b[0] + window[0],
            b[1] + window[1],
            b[2] + window[0],
            b[3] + window[1],
        ];
        assert!(
            s.objects.iter().map(full).any(|o| o[0] <= in_frame[0]
                && o[1] <= in_frame[1]
                && in_frame[2] <= o[2]
                && in_frame[3] <= o[3]),
            "{in_frame:?} in none of {:?}",
            s.objects
        );
    }
    assert!(
        target.boxes.iter().any(|b| b[0] == 0.0),
        "{:?}",
        target.boxes
    );
    // Objects wholly outside the window are no targets.
    let outside = s
        .objects
        .iter()
        .filter(|o| o[2] <= x0 || o[0] >= x0 + 48 || o[3] <= y0 || o[1] >= y0 + 32)
        .count();
    assert!(target.len() <= s.objects.len() - outside);

    let run = tmp.path().join("run");
    let task = a4t_nets::train::tasks::AffordanceTask::new(&cfg, Device::Cpu).unwrap();
    let summary = train_to_end(task, cfg, caches, &run);
    let h = &summary.history;
    assert_eq!(h.len(), 3);
    assert!(h.iter().all(|r| r.train_loss.is_finite()), "{h:#?}");
    // Validation ran on whole frames: its F^w is a number.
    assert!(
        h.iter().all(|r| r.score.is_some_and(f64::is_finite)),
        "{h:#?}"
    );
    let scene = first_test_scene(&data);
    let net = AffordancePredictor::load(
        &summary.last_checkpoint,
        Device::Cpu,
        DetectionOverrides::default(),
    )
    .unwrap();
    let map = net.predict(&scene.rgb).unwrap();
    assert_eq!(map.size(), ImageSize::new(96, 54));
}

/// Issue #13 item 7: `lr = 1e30` used to exit 0 with a NaN `best.safetensors`, and a NaN
/// checkpoint loaded silently (`eval normals` printed 90°). Now the diverged run fails before
/// saving, and NaN weights are refused on load and on resume, by tensor name.
#[test]
fn test_diverged_training_saves_nothing_and_nan_checkpoints_are_refused() {
    let _turn = serial();
    tch::set_num_threads(2);
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/train/ci-normals.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("lr = 0.005", "lr = 1e30")
        .replace("epochs = 4", "epochs = 1");
    let cfg = TrainConfig::from_toml(&text, "diverging").unwrap();
    let (train, val) = load_caches(&cfg, &data, true, false).unwrap();
    let run = tmp.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    let task = NormalsTask::new(&cfg, Device::Cpu).unwrap();
    let mut trainer = Trainer::new(task, cfg.clone(), train, val, &run).unwrap();
    let err = trainer.run().unwrap_err().to_string();
    assert!(err.contains("diverged"), "{err}");
    assert!(!run.join(files::BEST).exists(), "no NaN best checkpoint");
    assert!(!run.join(files::LAST).exists(), "no NaN last checkpoint");

    // A checkpoint whose weights hold a NaN (written directly, as a corrupt file would be).
    let task = NormalsTask::new(&config("ci-normals.toml"), Device::Cpu).unwrap();
    let vs = task.var_store();
    let mut vars: Vec<_> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    let (name, var) = &vars[0];
    tch::no_grad(|| {
        let _ = var.shallow_clone().fill_(f64::NAN);
    });
    let nan = tmp.path().join("nan.safetensors");
    a4t_nets::checkpoint::save_checkpoint(
        vs,
        &config("ci-normals.toml"),
        &[(a4t_nets::train::trainer::META_TASK, "normals".into())],
        &nan,
    )
    .unwrap();
    let err = NormalsPredictor::load(&nan, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nan.safetensors") && err.contains(name.as_str()) && err.contains("NaN"),
        "{err}"
    );
}

/// `a4t train --data A B`: B's train and val scenes follow A's, exactly as each loads alone;
/// a dataset cached at another size is refused by name.
#[test]
fn test_several_datasets_train_as_one() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let cfg = config("ci-normals.toml");
    let (train, val) = load_caches(&cfg, &data, true, false).unwrap();
    let (train2, val2) =
        load_caches_from(&cfg, &data, std::slice::from_ref(&data), true, false).unwrap();
    assert_eq!(train2.len(), 2 * train.len());
    assert_eq!(val2.len(), 2 * val.len());
    let first = &train.samples()[0].image;
    assert!(train2.samples()[train.len()].image.equal(first));
    assert!(train2.samples()[0].image.equal(first));
    let (mut small, _) = load_caches(&cfg, &data, true, false).unwrap();
    let mut other = cfg.clone();
    other.model.input_size = [32, 24];
    let (t32, _) = load_caches(&other, &data, true, false).unwrap();
    let e = small
        .append(t32, Path::new("/data/other"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/data/other") && e.contains("32x24"), "{e}");
}
