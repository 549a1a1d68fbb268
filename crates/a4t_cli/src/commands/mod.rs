//! One module per subcommand; each has an `Args` (clap) and a `run`.

pub mod bench;
pub mod bench_complete;
pub mod bench_synth;
pub mod complete;
pub mod eval;
pub mod eval_depth;
pub mod synth;
