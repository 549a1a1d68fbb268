//! `a4t bench …`: benchmarks that print their figures (medians and ratios to a baseline
//! measured in the same run, since the machine is shared and noisy).

use clap::Subcommand;

/// What to benchmark.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Scenes per second of the synthetic generator, all outputs included.
    Synth(super::bench_synth::Args),
    /// Depth completion time and memory against a naive full-image solve.
    Complete(super::bench_complete::Args),
    /// Time per frame of the whole pipeline in-process, per stage, models loaded once.
    Run(super::bench_run::Args),
}

/// Dispatches a bench subcommand.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Synth(a) => super::bench_synth::run(a),
        BenchCommand::Complete(a) => super::bench_complete::run(a),
        BenchCommand::Run(a) => super::bench_run::run(a),
    }
}
