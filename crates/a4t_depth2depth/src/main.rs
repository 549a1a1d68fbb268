//! `depth2depth`: ClearGrasp's depth completion executable, replaced.
//!
//! The same program as `a4t complete depth2depth`, in a binary of its own that links no
//! network code: ClearGrasp starts depth2depth as a new process per frame, and the `a4t`
//! binary spends about 0.3 s loading libtorch before it does anything. Point ClearGrasp's
//! `depth2depth.pathExecutable` (in `live_demo/config/config.yaml` and
//! `eval_depth_completion/config/config.yaml`) at this file; nothing
//! else changes: its HDF5 normals are read as written, and it exits with 255 on success.
//!
//! `depth2depth [--exit-zero] [--full-image] <depth2depth's arguments>`

use a4t_depth::solver::SolveStrategy;
use a4t_depth::solver::dropin::{self, Depth2DepthArgs};
use std::io::IsTerminal;
use std::process::ExitCode;

/// mimalloc instead of glibc's malloc. ClearGrasp starts a new process per frame, so every
/// buffer is fresh memory: on glibc that is ~17k page faults per 640x360 frame (2.5-3 µs each on
/// our VM, a quarter of the CPU time); mimalloc's arenas are backed by transparent huge pages,
/// a few hundred faults. Measured (#14 note, alternated with glibc): 0.122 -> 0.094 s per process
/// (frame 123, 640x360), 0.63 -> 0.50-0.57 s (1280x720), output byte-identical, peak memory
/// 58 -> 105 MB. In a long-running process glibc reuses a warm heap, and the `a4t` binary with
/// mimalloc was no faster in `a4t bench run`, so only this binary uses it. Feature `mimalloc`
/// (default); without it, glibc's malloc and a pure-Rust build.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

const USAGE: &str = "\
usage: depth2depth [--exit-zero] [--full-image] in.png out.png -xres W -yres H -fx FX -fy FY \\
         -cx CX -cy CY -inertia_weight 1000 -smoothness_weight 0.001 -tangent_weight 1 \\
         -input_normals normals.h5 -input_tangent_weight weight.png [-v]

ClearGrasp's depth2depth, by a4t (Rust, no network code). Normals: HDF5 (/result, as ClearGrasp writes
it), .npy or .exr, in ClearGrasp's convention. Exits with 255 on success, as depth2depth
does (ClearGrasp checks it); --exit-zero exits with 0 instead. --full-image solves the whole
image in one factorisation, as depth2depth does (the default gives the same depth faster).";

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("A4T_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
    let mut argv: Vec<String> = std::env::args().skip(1).collect();
    if argv.is_empty() || argv.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return if argv.is_empty() {
            ExitCode::FAILURE
        } else {
            ExitCode::SUCCESS
        };
    }
    let mut take_flag = |flag: &str| {
        let before = argv.len();
        argv.retain(|a| a != flag);
        argv.len() != before
    };
    let exit_zero = take_flag("--exit-zero");
    let strategy = if take_flag("--full-image") {
        SolveStrategy::FullImage
    } else {
        SolveStrategy::DECOMPOSED
    };
    let result = Depth2DepthArgs::parse(&argv).and_then(|args| {
        let info = dropin::run_depth2depth(&args, strategy)?;
        if args.verbose {
            println!("{}", dropin::verbose_report(&info));
        }
        Ok(())
    });
    match result {
        Ok(()) if exit_zero => ExitCode::SUCCESS,
        Ok(()) => ExitCode::from(dropin::SUCCESS_EXIT_STATUS),
        Err(e) => {
            eprintln!("depth2depth: error: {e}");
            ExitCode::FAILURE
        }
    }
}
