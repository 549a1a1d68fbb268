//! `a4t`: see transparent containers and handle them. The binary is thin: it parses the
//! command line, sets up logging and calls into the library crates.
//!
//! Feature `nets` (default): the networks (`a4t demo`, `a4t run`, `a4t train`, `a4t average`,
//! `a4t calibrate`, `a4t eval normals|boundaries|affordance`, `a4t eval depth --inputs
//! predicted`) through `a4t_nets`, which links libtorch. Without it every other command
//! builds and runs with no PyTorch install, and those commands exit with a message saying so.

mod commands;

use clap::{Parser, Subcommand};

/// a4t: affordance-guided depth reconstruction and manipulation for transparent containers.
#[derive(Parser)]
#[command(name = "a4t", version, about, long_about = None)]
struct Cli {
    /// Log level filter (error, warn, info, debug, trace), or a tracing filter directive.
    #[arg(long, global = true, default_value = "info")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The whole pipeline with the shipped networks on a few generated scenes: depth errors
    /// on glass (raw, ClearGrasp-style, a4t; oracle and predicted inputs), time per frame,
    /// and the pictures.
    Demo(commands::demo::Args),
    /// Run the pipeline on an RGB-D frame or a folder of frames: affordances, completed
    /// depth, point clouds, a panel.
    Run(commands::run::Args),
    /// Generate a synthetic dataset of transparent containers (RGB, raw and true depth, labels).
    Synth(commands::synth::Args),
    /// Complete a depth map (global optimisation; also a drop-in for depth2depth).
    Complete(commands::complete::Args),
    /// Train a network (normals, boundaries, affordance) on a synthetic dataset.
    Train(commands::train::Args),
    /// Calibrate a trained network's decisions on a validation split (the boundary
    /// network's class offsets), writing them into the checkpoint.
    #[command(subcommand)]
    Calibrate(commands::calibrate::CalibrateCommand),
    /// Average the weights of checkpoints of one network (stochastic weight averaging).
    Average(commands::average::Args),
    /// Evaluate a method on a dataset and print the paper's tables.
    #[command(subcommand)]
    Eval(commands::eval::EvalCommand),
    /// Benchmarks that print their figures.
    #[command(subcommand)]
    Bench(commands::bench::BenchCommand),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_new(&cli.log)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .init();
    let result = match cli.command {
        Command::Demo(a) => commands::demo::run(a),
        Command::Run(a) => commands::run::run(a),
        Command::Synth(a) => commands::synth::run(a),
        Command::Complete(a) => commands::complete::run(a),
        Command::Train(a) => commands::train::run(a),
        Command::Calibrate(c) => commands::calibrate::run(c),
        Command::Average(a) => commands::average::run(a),
        Command::Eval(c) => commands::eval::run(c),
        Command::Bench(c) => commands::bench::run(c),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by ": ", skipping a cause whose text the message before
/// it already ends with (our library errors print their source inline, e.g. `path: os error`).
fn error_chain(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    let mut last = out.clone();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !last.ends_with(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        last = text;
    }
    out
}
