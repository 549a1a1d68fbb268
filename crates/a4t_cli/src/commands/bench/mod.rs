//! `a4t bench …`: benchmarks that print their figures (medians and ratios to a baseline
//! measured in the same run, since the machine is shared and noisy).

use clap::Subcommand;

pub mod complete;
pub mod run;
pub mod synth;

/// What to benchmark.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Scenes per second of the synthetic generator, all outputs included.
    Synth(synth::Args),
    /// Depth completion time and memory against a naive full-image solve.
    Complete(complete::Args),
    /// Time per frame of the whole pipeline in-process, per stage, models loaded once.
    Run(run::Args),
}

/// Dispatches a bench subcommand.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Synth(a) => synth::run(a),
        BenchCommand::Complete(a) => complete::run(a),
        BenchCommand::Run(a) => run::run(a),
    }
}
