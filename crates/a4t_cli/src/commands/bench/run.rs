//! `a4t bench run`: steady-state time per frame of the whole pipeline in-process, per
//! stage and in total, with the networks loaded once (the robot loop). Frames are
//! generated (seeded, 640x360 by default); the first `--warmup` runs are not timed.
//! Also times the same frames with oracle perception in the same run, so the cost of the
//! networks reads as a difference measured on the same machine state.

use crate::commands::perception::NetworkArgs;
use a4t_core::RgbdFrame;
use a4t_pipeline::{GroundTruth, OraclePerception, Perceive, Pipeline, PipelineConfig};
use anyhow::Context;

/// Arguments of `a4t bench run`.
#[derive(clap::Args)]
pub struct Args {
    /// Frames to generate and cycle through.
    #[arg(long, default_value_t = 4)]
    scenes: u32,
    /// Timed runs (frames cycled).
    #[arg(long, default_value_t = 12)]
    iters: usize,
    /// Untimed runs first (allocator and libtorch warm-up).
    #[arg(long, default_value_t = 2)]
    warmup: usize,
    /// Generator seed.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Frame width.
    #[arg(long, default_value_t = 640)]
    width: usize,
    /// Frame height.
    #[arg(long, default_value_t = 360)]
    height: usize,
    /// The networks.
    #[command(flatten)]
    networks: NetworkArgs,
}

/// Per-stage medians of one perception's runs, seconds.
struct Medians {
    normals: f64,
    boundaries: f64,
    objects: f64,
    evidence: f64,
    reconstruction: f64,
    total: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn time_pipeline<P: Perceive>(
    pipeline: &Pipeline<P>,
    frames: &[(RgbdFrame, GroundTruth)],
    warmup: usize,
    iters: usize,
) -> anyhow::Result<Medians> {
    let mut runs = Vec::new();
    for i in 0..warmup + iters {
        let (frame, truth) = &frames[i % frames.len()];
        let r = pipeline.run_with_truth(frame, Some(truth))?;
        if i >= warmup {
            runs.push(r.timings);
        }
    }
    let col = |f: &dyn Fn(&a4t_pipeline::StageTimings) -> f64| median(runs.iter().map(f).collect());
    Ok(Medians {
        normals: col(&|t| t.perception.normals_s),
        boundaries: col(&|t| t.perception.boundaries_s),
        objects: col(&|t| t.perception.objects_s),
        evidence: col(&|t| t.evidence_s),
        reconstruction: col(&|t| t.reconstruction_s),
        total: col(&|t| t.total_s),
    })
}

/// Runs `a4t bench run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.scenes >= 1 && args.iters >= 1,
        "--scenes and --iters must be ≥ 1"
    );
    let cfg = crate::commands::synth::resolve_config(None, Some(args.width), Some(args.height))?;
    let mut frames = Vec::new();
    for i in 0..args.scenes {
        let scene = a4t_synth::generate_scene(&cfg, args.seed, i);
        frames.push(
            a4t_pipeline::frames::scene_frame(&scene.sample)
                .with_context(|| format!("generated scene {i}"))?,
        );
    }
    let networks = Pipeline::new(args.networks.load()?, PipelineConfig::default());
    let oracle = Pipeline::new(OraclePerception, PipelineConfig::default());
    let threads = rayon::current_num_threads();
    let nets = time_pipeline(&networks, &frames, args.warmup, args.iters)?;
    let truth = time_pipeline(&oracle, &frames, args.warmup, args.iters)?;
    println!(
        "a4t bench run: {}x{}, {} frames cycled, median of {} runs after {} warm-up, {threads} threads",
        args.width, args.height, args.scenes, args.iters, args.warmup
    );
    println!(
        "{:<34} {:>10} {:>10}",
        "stage (s per frame)", "networks", "oracle"
    );
    for (name, a, b) in [
        ("normals net", nets.normals, truth.normals),
        ("boundary net", nets.boundaries, truth.boundaries),
        ("AffordanceNet", nets.objects, truth.objects),
        (
            "evidence (opaque depth, table, B)",
            nets.evidence,
            truth.evidence,
        ),
        (
            "a4t multi-step reconstruction",
            nets.reconstruction,
            truth.reconstruction,
        ),
        ("total, end to end", nets.total, truth.total),
    ] {
        println!("{name:<34} {a:>10.4} {b:>10.4}");
    }
    println!(
        "end to end with the networks: {:.3} s per frame = {:.1} frames/s (target ≤ 0.25 s: {}); {:.2}x the oracle run",
        nets.total,
        1.0 / nets.total,
        if nets.total <= 0.25 { "met" } else { "not met" },
        nets.total / truth.total
    );
    // The stages' medians summed: the networks' share of a frame (their own target).
    let networks_s = nets.normals + nets.boundaries + nets.objects;
    println!(
        "the three networks: {networks_s:.3} s per frame (target ≤ 0.25 s: {})",
        if networks_s <= 0.25 { "met" } else { "not met" }
    );
    Ok(())
}
