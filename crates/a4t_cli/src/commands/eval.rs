//! `a4t eval …`: the paper's tables.

use clap::Subcommand;

/// What to evaluate.
#[derive(Subcommand)]
pub enum EvalCommand {
    /// Depth reconstruction: the layout of the paper's Table II.
    Depth(super::eval_depth::Args),
}

/// Dispatches an eval subcommand.
pub fn run(cmd: EvalCommand) -> anyhow::Result<()> {
    match cmd {
        EvalCommand::Depth(a) => super::eval_depth::run(a),
    }
}
