//! `a4t calibrate boundaries --weights CKPT --data DIR… --split val --out CKPT2`: chooses
//! the boundary network's decision offsets (b_occlusion, b_contact)
//! ([`a4t_core::labels::boundary_label`]) that maximise the pooled mean IoU of the two
//! boundary classes on a split the network did not train on, and writes a copy of the
//! checkpoint carrying them ([`a4t_nets::infer::BOUNDARY_LOG_OFFSETS_KEY`]), which
//! `BoundaryPredictor::load` and `a4t eval boundaries` then decide with (the pipeline
//! decides with its own, `a4t_pipeline::perception::OCCLUSION_LOG_OFFSET`).
//!
//! Why: the network trains with ClearGrasp's class weights (1 : 5 : 3), which tilt its
//! posterior towards the boundary classes by about ln 5 and ln 3, while the thin label
//! bands want a decision of their own; a shift of the decision by a prior ratio is the
//! standard correction (Saerens et al., Neural Computation 2002). Probabilities, and the
//! B_p weight the reconstruction derives from them, are unchanged.

use std::path::PathBuf;

use crate::commands::args::SplitArg;

/// Which network to calibrate.
#[derive(clap::Subcommand)]
pub enum CalibrateCommand {
    /// The boundary network's decision offsets (module doc).
    Boundaries(Args),
}

/// Arguments of `a4t calibrate boundaries`.
#[derive(clap::Args)]
pub struct Args {
    /// A `boundaries` checkpoint written by `a4t train`.
    #[arg(long)]
    pub weights: PathBuf,
    /// `a4t synth` dataset folders whose `--split` scenes are pooled.
    #[arg(long, num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// Which split to calibrate on (not the one the network trained on).
    #[arg(long, value_enum, default_value = "val")]
    pub split: SplitArg,
    /// At most this many scenes of each dataset's split.
    #[arg(long)]
    pub limit: Option<usize>,
    /// The offsets tried for each class, from −range to +range in steps of `--step`.
    #[arg(long, default_value_t = 3.0)]
    pub range: f32,
    /// The grid's step.
    #[arg(long, default_value_t = 0.25)]
    pub step: f32,
    /// Where to write the calibrated checkpoint (may be `--weights` itself); without it the
    /// sweep is printed only.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `a4t calibrate …`.
#[cfg(feature = "nets")]
pub fn run(cmd: CalibrateCommand) -> anyhow::Result<()> {
    match cmd {
        CalibrateCommand::Boundaries(a) => boundaries(a),
    }
}

/// Runs `a4t calibrate …` in a build without the networks.
#[cfg(not(feature = "nets"))]
pub fn run(_cmd: CalibrateCommand) -> anyhow::Result<()> {
    anyhow::bail!(super::NO_NETS)
}

/// The grid −range, −range + step, …, +range (0 included when range is a multiple of step).
#[cfg(feature = "nets")]
fn offset_grid(range: f32, step: f32) -> anyhow::Result<Vec<f32>> {
    if !(range.is_finite() && range >= 0.0 && step.is_finite() && step > 0.0) {
        anyhow::bail!("--range must be ≥ 0 and --step > 0, both finite; got {range} and {step}");
    }
    let n = (range / step).round() as i64;
    if n > 40 {
        anyhow::bail!(
            "--range / --step = {n} gives a grid of {} × {0} points; at most 81 per class",
            2 * n + 1
        );
    }
    Ok((-n..=n).map(|i| i as f32 * step).collect())
}

#[cfg(feature = "nets")]
fn boundaries(args: Args) -> anyhow::Result<()> {
    use a4t_eval::boundary::{OffsetScore, OffsetSweep};
    use a4t_eval::table::Table;
    use a4t_nets::infer::{BOUNDARY_LOG_OFFSETS_KEY, BoundaryPredictor};
    use anyhow::Context;

    let grid = offset_grid(args.range, args.step)?;
    let (net, ckpt) =
        BoundaryPredictor::load_keeping_checkpoint(&args.weights, a4t_nets::default_device())?;
    let mut sweep = OffsetSweep::new(grid);
    let mut scenes = 0;
    for dir in &args.data {
        let (ds, _, ids) = super::args::open_split(dir, args.split, args.limit)?;
        let pb = indicatif::ProgressBar::new(ids.len() as u64);
        for &id in &ids {
            let s = ds
                .load(id)
                .with_context(|| format!("loading scene {id} of {}", dir.display()))?;
            let probabilities = net.predict_probabilities(&s.rgb, &s.raw_depth)?;
            sweep.add_image(&probabilities, &s.boundary)?;
            pb.inc(1);
        }
        pb.finish_and_clear();
        scenes += ids.len();
    }
    let scores = sweep.scores();
    let find = |offsets: [f32; 2]| scores.iter().find(|s| s.log_offsets == offsets).copied();
    let best = sweep.best().context("empty offset grid")?;
    let mut table = Table::new(
        &format!(
            "Boundary decision offsets: {} on {} scenes ({:?} split of {}); pooled IoU",
            args.weights.display(),
            scenes,
            args.split,
            args.data
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        "offsets (occlusion, contact)",
        &[],
        super::eval::nets::boundary_iou_columns(),
    );
    let mut row = |label: String, s: OffsetScore| {
        table.push_row(
            &label,
            vec![
                Some(s.iou[0]),
                Some(s.iou[1]),
                Some(s.iou[2]),
                Some(s.mean_boundary_iou()),
            ],
        )
    };
    let current = net.log_offsets();
    if let Some(plain) = find([0.0, 0.0]) {
        row("argmax (0, 0)".into(), plain)?;
    }
    if current != [0.0, 0.0]
        && let Some(s) = find(current)
    {
        row(
            format!("the checkpoint's ({}, {})", current[0], current[1]),
            s,
        )?;
    }
    row(
        format!("best ({}, {})", best.log_offsets[0], best.log_offsets[1]),
        best,
    )?;
    print!("{table}");
    if let Some(out) = &args.out {
        let value = serde_json::to_string(&best.log_offsets)?;
        ckpt.write_with_metadata(&[(BOUNDARY_LOG_OFFSETS_KEY, value)], out)?;
        println!(
            "wrote {} with offsets ({}, {})",
            out.display(),
            best.log_offsets[0],
            best.log_offsets[1]
        );
    }
    Ok(())
}

#[cfg(all(test, feature = "nets"))]
mod tests {
    use super::*;

    #[test]
    fn test_offset_grid() {
        assert_eq!(
            offset_grid(0.5, 0.25).unwrap(),
            vec![-0.5, -0.25, 0.0, 0.25, 0.5]
        );
        assert_eq!(offset_grid(0.0, 0.25).unwrap(), vec![0.0]);
        assert!(offset_grid(-1.0, 0.25).is_err());
        assert!(offset_grid(1.0, 0.0).is_err());
        assert!(offset_grid(100.0, 0.25).is_err());
    }
}
