//! `a4t eval …`: the paper's tables.

use clap::Subcommand;

/// What to evaluate.
#[derive(Subcommand)]
pub enum EvalCommand {
    /// Depth reconstruction: the layout of the paper's Table II.
    Depth(super::eval_depth::Args),
    /// Picking, pouring and stacking success (geometric criteria): the layout of the
    /// paper's Table III.
    Manipulation(super::eval_manipulation::Args),
    /// Trained AffordanceNets: the layout of the paper's Table I, one row per checkpoint.
    Affordance(super::eval_affordance::Args),
    /// A trained normals network: angular errors over all pixels and transparent objects.
    Normals(super::eval_nets::Args),
    /// A trained boundary network: per-class IoU.
    Boundaries(super::eval_nets::Args),
    /// Merge the scores of sharded `a4t eval depth|manipulation --shard K/N` runs into their
    /// tables.
    Merge(super::eval_depth::MergeArgs),
}

/// Dispatches an eval subcommand.
pub fn run(cmd: EvalCommand) -> anyhow::Result<()> {
    match cmd {
        EvalCommand::Depth(a) => super::eval_depth::run(a),
        EvalCommand::Manipulation(a) => super::eval_manipulation::run(a),
        EvalCommand::Affordance(a) => super::eval_affordance::run(a),
        EvalCommand::Normals(a) => super::eval_nets::run(super::eval_nets::Which::Normals, a),
        EvalCommand::Boundaries(a) => super::eval_nets::run(super::eval_nets::Which::Boundaries, a),
        EvalCommand::Merge(a) => super::eval_depth::run_merge(a),
    }
}
