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

use std::path::PathBuf;

use super::eval_depth::SplitArg;

/// Arguments of `a4t eval affordance`.
#[derive(clap::Args)]
pub struct Args {
    /// An `a4t synth` dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// Which split to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// Checkpoints written by `a4t train affordance`, one table row each (e.g. the three
    /// shipped ablation variants weights/affordance-*.safetensors).
    #[arg(long, num_args = 1.., required = true)]
    pub weights: Vec<PathBuf>,
    /// Keep detections scoring at least this. The checkpoint's own threshold (0.05, as
    /// torchvision's) suits box mAP; a full-image map is hurt by low-score false positives.
    /// 0.15 gave the best average F^w on the val split of data/train320 among 0.05, 0.1,
    /// 0.15, 0.2, 0.3 for all three shipped-recipe variants.
    #[arg(long, default_value_t = 0.15)]
    pub score_threshold: f32,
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
    use a4t_eval::fmeasure::AffordanceFwAccumulator;
    use a4t_eval::table::Table;
    use a4t_nets::det::AffordanceMode;
    use a4t_nets::infer::AffordancePredictor;
    use anyhow::Context;
    use indicatif::ProgressBar;
    use std::time::Instant;

    let (ds, split, ids) = super::eval_depth::open_split(&args.data, args.split, args.limit)?;
    let device = a4t_nets::default_device();
    // Load every network first, so that a bad checkpoint fails before any work.
    let nets = args
        .weights
        .iter()
        .map(|p| {
            AffordancePredictor::load(p, device, Some(args.score_threshold))
                .with_context(|| format!("loading AffordanceNet checkpoint {}", p.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut table = Table::affordance_table_i(&format!(
        "Affordance F^w_β ({split:?} split of {}, {} scenes at {}, detections scoring ≥ {})",
        args.data.display(),
        ids.len(),
        ds.manifest().intrinsics.size(),
        args.score_threshold
    ));
    let mut accs = vec![AffordanceFwAccumulator::new(); nets.len()];
    let mut seconds = vec![0.0f64; nets.len()];
    let pb = ProgressBar::new(ids.len() as u64);
    for &id in &ids {
        let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
        for (k, net) in nets.iter().enumerate() {
            let t = Instant::now();
            let pred = net.predict(&s.rgb)?;
            seconds[k] += t.elapsed().as_secs_f64();
            accs[k].add_image(&pred, &s.affordance)?;
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    for ((net, acc), path) in nets.iter().zip(&accs).zip(&args.weights) {
        let mode = match net.net().config().heads.mode {
            AffordanceMode::NoAffC => "no AFF-C",
            AffordanceMode::AffCLoss => "AFF-C loss only",
            AffordanceMode::AffCFusion => "AFF-C + fusion",
        };
        let name = path
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        table.push_affordance_row(&format!("{mode} ({name})"), acc)?;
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

/// Runs `a4t eval affordance` in a build without networks: explains why it cannot.
#[cfg(not(feature = "nets"))]
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = (
        args.data,
        args.split,
        args.weights,
        args.score_threshold,
        args.limit,
        args.out,
    );
    anyhow::bail!("{}", super::NO_NETS)
}
