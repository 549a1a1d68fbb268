//! One module per subcommand, one folder per command group (`eval/`, `bench/`); each
//! command has an `Args` (clap) and a `run` that parses, calls the library and prints.
//! Arguments shared by several commands live in [`args`].

pub mod args;
pub mod average;
pub mod bench;
pub mod calibrate;
pub mod complete;
pub mod demo;
pub mod eval;
pub mod perception;
pub mod run;
pub mod synth;
pub mod train;

/// What the commands that need the networks say in a build without them.
#[cfg(not(feature = "nets"))]
pub const NO_NETS: &str = "this build of a4t has no networks: it was built without the cargo \
    feature `nets` (which links libtorch). Rebuild with default features: \
    `cargo build --release -p a4t_cli` (see README, \"Networks\")";
