//! `a4t bench synth`: scenes per second of the generator with every output written
//! (RGB, raw and GT depth, normals, labels, annotation, preview), median over runs.
//! Issue #2's target: ≥ 1 scene/s at 640x360 on the 2-core CI machine.

use a4t_synth::generate_dataset;
use anyhow::Context;
use std::path::PathBuf;

/// Arguments of `a4t bench synth`.
#[derive(clap::Args)]
pub struct Args {
    /// Scenes per run.
    #[arg(long, default_value_t = 8)]
    scenes: u32,
    /// Runs (the median is reported).
    #[arg(long, default_value_t = 3)]
    runs: u32,
    /// Image width.
    #[arg(long, default_value_t = 640)]
    width: usize,
    /// Image height.
    #[arg(long, default_value_t = 360)]
    height: usize,
    /// TOML configuration.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Master seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

/// Runs the benchmark and prints its figures.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = crate::commands::synth::resolve_config(
        args.config.as_deref(),
        Some(args.width),
        Some(args.height),
    )?;
    anyhow::ensure!(
        args.scenes >= 1 && args.runs >= 1,
        "--scenes and --runs must be ≥ 1"
    );
    let dir = std::env::temp_dir().join(format!("a4t-bench-synth-{}", std::process::id()));
    let threads = rayon::current_num_threads();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "a4t bench synth: {} scenes x {} runs at {}x{}, {threads} threads, loadavg before: {}",
        args.scenes,
        args.runs,
        args.width,
        args.height,
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    let mut rates = Vec::new();
    let mut stage = [Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for r in 0..args.runs {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let t0 = std::time::Instant::now();
        let info = generate_dataset(&dir, &cfg, args.seed + r as u64, args.scenes, &|| {})?;
        let secs = t0.elapsed().as_secs_f64();
        rates.push(args.scenes as f64 / secs);
        for t in &info.times {
            stage[0].push(t.scene_s);
            stage[1].push(t.render_s);
            stage[2].push(t.labels_sensor_s);
            stage[3].push(t.preview_s);
            stage[4].push(t.write_s);
        }
        println!(
            "  run {}: {:.2} scenes/s ({secs:.2} s)",
            r + 1,
            args.scenes as f64 / secs
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    let names = ["scene+mesh", "render", "labels+sensor", "preview", "write"];
    let per: Vec<String> = names
        .iter()
        .zip(stage)
        .map(|(n, v)| format!("{n} {:.0} ms", 1e3 * median(v)))
        .collect();
    println!(
        "median per scene (wall, scenes overlap on {threads} threads): {}",
        per.join(", ")
    );
    println!(
        "synth throughput: {:.2} scenes/s (median of {} runs; target ≥ 1 at 640x360 on 2 cores)",
        median(rates),
        args.runs
    );
    Ok(())
}
