//! `a4t eval affordance --data DIR --split test --weights CKPT...`: the layout of the A4T
//! paper's Table I — F^w_β per affordance class (contain, support, wrap-grasp) and their
//! average — one row per trained AffordanceNet, named by its ablation mode (no AFF-C /
//! AFF-C as auxiliary loss / AFF-C + fusion).
//!
//! Each frame's detections are painted into one full-image affordance map (higher score
//! wins, `a4t_nets::det::affordance_map`) and scored against `affordance.png` with the
//! weighted F-measure of Margolin et al. (CVPR 2014) per class on binary maps, averaged over
//! the images whose ground truth has the class, then over classes (DESIGN.md "Metrics",
//! `a4t_eval::fmeasure`).
//!
//! `--cleargrasp DIR`: on ClearGrasp's real frames, which have a transparent-object mask
//! but no affordance labels, how much of the glass the detector finds: the detections kept
//! and the IoU of the union of their masks with the mask (`a4t_eval::region`), per frame
//! and averaged (issue #15). With `--region-detector FILE`, one more row per checkpoint: the
//! glass the pipeline reconstructs when that detector confirms and widens the checkpoint's
//! objects (`a4t_pipeline::perception::candidates_of`).

use std::path::PathBuf;

use crate::commands::args::SplitArg;

/// `--score`: how detections are scored.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ScoreArg {
    /// Each object class's softmax probability, per-class NMS.
    Class,
    /// 1 − P(background) for the most likely class, NMS across classes.
    Objectness,
}

#[cfg(feature = "nets")]
impl From<ScoreArg> for a4t_nets::det::DetectionScore {
    fn from(s: ScoreArg) -> Self {
        match s {
            ScoreArg::Class => Self::Class,
            ScoreArg::Objectness => Self::Objectness,
        }
    }
}

/// Arguments of `a4t eval affordance`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("frames").required(true).multiple(true).args(["data", "cleargrasp"])))]
pub struct Args {
    /// An `a4t synth` dataset folder.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// ClearGrasp's real frames in this folder (real layout), at 640x360 as `a4t eval
    /// depth` reads them: per frame, the detections kept and the IoU of their masks' union
    /// with the transparent-object mask (the frames carry no affordance labels).
    #[arg(long)]
    pub cleargrasp: Option<PathBuf>,
    /// Which split to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// Checkpoints written by `a4t train affordance`, one table row each (e.g. the three
    /// shipped ablation variants weights/affordance-*.safetensors).
    #[arg(long, num_args = 1.., required = true)]
    pub weights: Vec<PathBuf>,
    /// Keep detections scoring above this (default: each checkpoint's own, which its
    /// training config sets). A full-image map is hurt by low-score false positives: for
    /// per-class scoring, 0.15 gave the best average F^w on the val split of
    /// data/train320 among 0.05, 0.1, 0.15, 0.2, 0.3 (torchvision's 0.05 suits box mAP).
    #[arg(long)]
    pub score_threshold: Option<f32>,
    /// Score detections per class (torchvision) or by objectness, 1 − P(background)
    /// (default: each checkpoint's own).
    #[arg(long, value_enum)]
    pub score: Option<ScoreArg>,
    /// Also score each network's second stage alone on the ground-truth boxes (one more
    /// row each): what a perfect detector would leave to the mask head.
    #[arg(long)]
    pub gt_boxes: bool,
    /// With `--cleargrasp`: also score, for each checkpoint, the region the pipeline
    /// reconstructs when this AffordanceNet checkpoint widens its objects (the shipped
    /// weights/affordance-real-small.safetensors; same scoring and threshold).
    #[arg(long)]
    pub region_detector: Option<PathBuf>,
    /// With `--cleargrasp`: the same region with this glass network's glass added, as the
    /// pipeline adds it (the shipped weights/glass-small.safetensors).
    #[arg(long)]
    pub glass: Option<PathBuf>,
    /// Evaluate at most this many scenes of the split.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Write the table as JSON and Markdown here (affordance.json, affordance.md).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `a4t eval affordance`.
#[cfg(feature = "nets")]
pub fn run(args: Args) -> anyhow::Result<()> {
    use a4t_nets::infer::{AffordancePredictor, DetectionOverrides};
    use anyhow::Context;

    let device = a4t_nets::default_device();
    // Load every network first, so that a bad checkpoint fails before any work.
    let nets = args
        .weights
        .iter()
        .map(|p| {
            let overrides = DetectionOverrides {
                score: args.score.map(Into::into),
                score_threshold: args.score_threshold,
            };
            AffordancePredictor::load(p, device, overrides)
                .with_context(|| format!("loading AffordanceNet checkpoint {}", p.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let region_detector = match &args.region_detector {
        Some(p) => Some(
            AffordancePredictor::load(
                p,
                device,
                DetectionOverrides {
                    score: args.score.map(Into::into),
                    score_threshold: args.score_threshold,
                },
            )
            .with_context(|| format!("loading the region detector {}", p.display()))?,
        ),
        None => None,
    };
    let glass = match &args.glass {
        Some(p) => Some(
            a4t_nets::infer::GlassPredictor::load(p, device)
                .with_context(|| format!("loading the glass network {}", p.display()))?,
        ),
        None => None,
    };
    if let Some(data) = &args.data {
        table_i(&args, data, &nets)?;
    }
    if let Some(dir) = &args.cleargrasp {
        detections_on_cleargrasp(&args, dir, &nets, region_detector.as_ref(), glass.as_ref())?;
    }
    Ok(())
}

/// The detector on ClearGrasp's real frames (module doc).
#[cfg(feature = "nets")]
fn detections_on_cleargrasp(
    args: &Args,
    dir: &std::path::Path,
    nets: &[a4t_nets::infer::AffordancePredictor],
    region_detector: Option<&a4t_nets::infer::AffordancePredictor>,
    glass: Option<&a4t_nets::infer::GlassPredictor>,
) -> anyhow::Result<()> {
    use a4t_eval::region::RegionIouAccumulator;
    use a4t_eval::table::{Column, Table};
    use a4t_pipeline::perception::networks::{GLASS_PROBABILITY_THRESHOLD, MIN_OBJECT_PIXELS};

    let frames = super::cleargrasp_frames(dir)?;
    let size = a4t_pipeline::frames::CLEARGRASP_FRAME_SIZE;
    let mut table = Table::new(
        &format!(
            "Detections on real frames: {} ({} frames at {size}); IoU of the detection masks' union with ClearGrasp's transparent mask",
            dir.display(),
            frames.len()
        ),
        "checkpoint, frame",
        &[],
        vec![Column::new("detections", 0), Column::new("IoU", 3)],
    );
    for (net, path) in nets.iter().zip(&args.weights) {
        let name = checkpoint_name(path);
        let mut acc = RegionIouAccumulator::new();
        let mut count = 0usize;
        for (id, (frame, truth)) in &frames {
            let Some(mask) = truth.transparent.as_ref() else {
                anyhow::bail!("ClearGrasp frame {id} without a transparent mask");
            };
            let detections = net.detect(&frame.rgb)?;
            let union = a4t_nets::det::affordance_map(&detections, size);
            let iou = acc.add_image(&union, mask)?;
            count += detections.len();
            table.push_row(
                &format!("{name}, {id}"),
                vec![Some(detections.len() as f64), iou],
            )?;
        }
        table.push_row(
            &format!("{name}, mean"),
            vec![Some(count as f64 / frames.len().max(1) as f64), acc.mean()],
        )?;
        if region_detector.is_some() || glass.is_some() {
            let mut acc = RegionIouAccumulator::new();
            let name = format!(
                "{name}{}{}",
                if region_detector.is_some() {
                    " + region detector"
                } else {
                    ""
                },
                if glass.is_some() {
                    " + glass network"
                } else {
                    ""
                }
            );
            for (id, (frame, truth)) in &frames {
                let Some(mask) = truth.transparent.as_ref() else {
                    anyhow::bail!("ClearGrasp frame {id} without a transparent mask");
                };
                let regions = match region_detector {
                    Some(r) => Some(r.detect(&frame.rgb)?),
                    None => None,
                };
                let pooled =
                    a4t_pipeline::perception::candidates_of(net.detect(&frame.rgb)?, regions);
                let mut objects = a4t_pipeline::perception::Objects::from_candidates(
                    pooled,
                    size,
                    MIN_OBJECT_PIXELS,
                );
                if let Some(g) = glass {
                    let p = g.predict(&frame.rgb)?;
                    objects.add_glass(
                        &p.mask_above(GLASS_PROBABILITY_THRESHOLD),
                        MIN_OBJECT_PIXELS,
                    );
                }
                let iou = acc.add_image(objects.reconstruction_maps().0, mask)?;
                table.push_row(
                    &format!("{name}, {id}"),
                    vec![Some(objects.detections.len() as f64), iou],
                )?;
            }
            table.push_row(&format!("{name}, mean"), vec![None, acc.mean()])?;
        }
    }
    print!("{table}");
    if let Some(out) = &args.out {
        super::write_table(&table, out, "affordance_cleargrasp_real")?;
    }
    Ok(())
}

/// A checkpoint's row name: its file stem.
#[cfg(feature = "nets")]
fn checkpoint_name(path: &std::path::Path) -> String {
    path.file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
}

/// The paper's Table I on a synthetic split (module doc).
#[cfg(feature = "nets")]
fn table_i(
    args: &Args,
    data: &std::path::Path,
    nets: &[a4t_nets::infer::AffordancePredictor],
) -> anyhow::Result<()> {
    use a4t_eval::fmeasure::AffordanceFwAccumulator;
    use a4t_eval::table::Table;
    use a4t_nets::det::AffordanceMode;
    use a4t_nets::det::DetectionScore;
    use anyhow::Context;
    use indicatif::ProgressBar;
    use std::time::Instant;

    let (ds, split, ids) = crate::commands::args::open_split(data, args.split, args.limit)?;
    let device = a4t_nets::default_device();
    let mut table = Table::affordance_table_i(&format!(
        "Affordance F^w_β ({split:?} split of {}, {} scenes at {})",
        data.display(),
        ids.len(),
        ds.manifest().intrinsics.size(),
    ));
    let mut accs = vec![AffordanceFwAccumulator::new(); nets.len()];
    let mut gt_accs = vec![AffordanceFwAccumulator::new(); nets.len()];
    let mut seconds = vec![0.0f64; nets.len()];
    let pb = ProgressBar::new(ids.len() as u64);
    for &id in &ids {
        let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
        let boxes = if args.gt_boxes {
            ground_truth_boxes(&s.instances, &s.affordance)?
        } else {
            Vec::new()
        };
        for (k, net) in nets.iter().enumerate() {
            let t = Instant::now();
            let pred = net.predict(&s.rgb)?;
            seconds[k] += t.elapsed().as_secs_f64();
            accs[k].add_image(&pred, &s.affordance)?;
            if args.gt_boxes {
                let instances = net.detect_in_boxes(&s.rgb, &boxes)?;
                let pred = a4t_nets::det::affordance_map(&instances, s.rgb.size());
                gt_accs[k].add_image(&pred, &s.affordance)?;
            }
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    for (((net, acc), gt_acc), path) in nets.iter().zip(&accs).zip(&gt_accs).zip(&args.weights) {
        let mode = match net.net().config().heads.mode {
            AffordanceMode::NoAffC => "no AFF-C",
            AffordanceMode::AffCLoss => "AFF-C loss only",
            AffordanceMode::AffCFusion => "AFF-C + fusion",
        };
        let name = checkpoint_name(path);
        let det = net.net().config();
        let score = match det.detection_score {
            DetectionScore::Class => "class",
            DetectionScore::Objectness => "objectness",
        };
        table.push_affordance_row(
            &format!("{mode} ({name}; {score} > {})", det.score_threshold),
            acc,
        )?;
        if args.gt_boxes {
            table.push_affordance_row(&format!("{mode} ({name}; ground-truth boxes)"), gt_acc)?;
        }
    }
    print!("{table}");
    for (path, s) in args.weights.iter().zip(&seconds) {
        println!(
            "{:.1} ms per frame: {} on {}",
            1e3 * s / ids.len() as f64,
            path.display(),
            a4t_nets::device::device_name(device)
        );
    }
    if let Some(out) = &args.out {
        a4t_io::atomic::write_bytes(&out.join("affordance.json"), table.to_json().as_bytes())?;
        a4t_io::atomic::write_bytes(&out.join("affordance.md"), table.to_markdown().as_bytes())?;
        tracing::info!(
            "wrote affordance.json and affordance.md into {}",
            out.display()
        );
    }
    Ok(())
}

/// The box of every instance in `instances` (`[x1, y1, x2 + 1, y2 + 1]` of its pixels, the
/// detector's training targets, `a4t_nets::det::DetTarget::from_labels`).
#[cfg(feature = "nets")]
fn ground_truth_boxes(
    instances: &a4t_core::LabelMap,
    affordance: &a4t_core::LabelMap,
) -> anyhow::Result<Vec<[f32; 4]>> {
    let mut ids: Vec<u8> = instances
        .as_slice()
        .iter()
        .copied()
        .filter(|&i| i != 0)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    // The class does not matter to the second stage; every instance gets class 1.
    let classes: Vec<(u8, i64)> = ids.into_iter().map(|i| (i, 1)).collect();
    let n = a4t_core::labels::Affordance::FOREGROUND.len();
    let target = a4t_nets::det::DetTarget::from_labels(instances, affordance, &classes, n)?;
    Ok(target.boxes)
}

/// Runs `a4t eval affordance` in a build without networks: explains why it cannot.
#[cfg(not(feature = "nets"))]
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = (
        args.data,
        args.cleargrasp,
        args.split,
        args.weights,
        args.score_threshold,
        args.score,
        args.gt_boxes,
        args.limit,
        args.out,
    );
    anyhow::bail!("{}", crate::commands::NO_NETS)
}
