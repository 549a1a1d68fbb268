//! One module per subcommand; each has an `Args` (clap) and a `run`.

pub mod bench;
pub mod bench_complete;
pub mod bench_run;
pub mod bench_synth;
pub mod complete;
pub mod demo;
pub mod eval;
pub mod eval_affordance;
pub mod eval_depth;
pub mod eval_manipulation;
pub mod eval_nets;
pub mod perception;
pub mod run;
pub mod synth;
pub mod train;

/// What the commands that need the networks say in a build without them.
#[cfg(not(feature = "nets"))]
pub const NO_NETS: &str = "this build of a4t has no networks: it was built without the cargo \
    feature `nets` (which links libtorch). Rebuild with default features: \
    `cargo build --release -p a4t_cli` (see README, \"Networks\")";
