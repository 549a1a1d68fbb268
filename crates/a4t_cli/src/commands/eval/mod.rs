//! `a4t eval …`: the paper's tables.

use a4t_eval::table::Table;
use clap::Subcommand;
use std::path::Path;

pub mod affordance;
pub mod depth;
pub mod manipulation;
pub mod merge;
pub mod nets;

/// What to evaluate.
#[derive(Subcommand)]
pub enum EvalCommand {
    /// Depth reconstruction: the layout of the paper's Table II.
    Depth(depth::Args),
    /// Picking, pouring and stacking success (geometric criteria): the layout of the
    /// paper's Table III.
    Manipulation(manipulation::Args),
    /// Trained AffordanceNets: the layout of the paper's Table I, one row per checkpoint.
    Affordance(affordance::Args),
    /// A trained normals network: angular errors over all pixels and transparent objects.
    Normals(nets::Args),
    /// A trained boundary network: per-class IoU.
    Boundaries(nets::Args),
    /// A trained glass network: the IoU of its mask with the transparent objects.
    Glass(nets::Args),
    /// Merge the scores of sharded `a4t eval depth|manipulation --shard K/N` runs into their
    /// tables.
    Merge(merge::MergeArgs),
}

/// Dispatches an eval subcommand.
pub fn run(cmd: EvalCommand) -> anyhow::Result<()> {
    match cmd {
        EvalCommand::Depth(a) => depth::run(a),
        EvalCommand::Manipulation(a) => manipulation::run(a),
        EvalCommand::Affordance(a) => affordance::run(a),
        EvalCommand::Normals(a) => nets::run(nets::Which::Normals, a),
        EvalCommand::Boundaries(a) => nets::run(nets::Which::Boundaries, a),
        EvalCommand::Glass(a) => nets::run(nets::Which::Glass, a),
        EvalCommand::Merge(a) => merge::run_merge(a),
    }
}

/// Writes `<stem>.json` and `<stem>.md` into `out`, atomically.
pub fn write_table(table: &Table, out: &Path, stem: &str) -> anyhow::Result<()> {
    a4t_io::atomic::write_bytes(
        &out.join(format!("{stem}.json")),
        table.to_json().as_bytes(),
    )?;
    a4t_io::atomic::write_bytes(
        &out.join(format!("{stem}.md")),
        table.to_markdown().as_bytes(),
    )?;
    Ok(())
}

/// ClearGrasp's real frames in `dir` at the pipeline's 640x360, under ClearGrasp's
/// protocol (`a4t_pipeline::frames::cleargrasp_frame`): every `eval … --cleargrasp` reads
/// them this way. Fails on a frame without raw depth or intrinsics (the synthetic layout).
pub fn cleargrasp_frames(
    dir: &Path,
) -> anyhow::Result<Vec<(String, (a4t_core::RgbdFrame, a4t_pipeline::GroundTruth))>> {
    use anyhow::Context;
    let ds = a4t_io::cleargrasp::ClearGraspDataset::open(dir)
        .with_context(|| format!("opening {}", dir.display()))?;
    let size = a4t_pipeline::frames::CLEARGRASP_FRAME_SIZE;
    let mut loaded = Vec::new();
    for id in ds.ids() {
        let s = ds
            .load(id)
            .with_context(|| format!("loading ClearGrasp frame {id}"))?;
        let frame = a4t_pipeline::frames::cleargrasp_frame(&s, size)?.with_context(|| {
            format!("frame {id} has no raw depth or no intrinsics (synthetic layout?)")
        })?;
        loaded.push((id.clone(), frame));
    }
    Ok(loaded)
}
