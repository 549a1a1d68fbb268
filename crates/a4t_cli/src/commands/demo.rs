//! `a4t demo`: the README's main job. Generates a few seeded scenes, runs the whole
//! pipeline on them with the shipped networks, and prints how far the depth on the
//! transparent objects is from the truth: raw sensor, ClearGrasp-style and a4t, with
//! oracle (ground-truth) and predicted inputs, and the time per frame. Every frame's
//! outputs (panel, depth, maps, point clouds, result.json) go to `OUT/run/<scene>/`.

use super::perception::NetworkArgs;
use a4t_depth::Method;
use a4t_depth::multistep::MultistepParams;
use a4t_eval::depth::DepthRegion;
use a4t_io::dataset::Dataset;
use a4t_pipeline::eval::{DepthEvaluation, EvaluatedFrame, evaluate_depth};
use a4t_pipeline::output::write_frame_outputs;
use a4t_pipeline::pipeline::frame_result;
use a4t_pipeline::{OraclePerception, Perceive, PipelineError, frames};
use anyhow::Context;
use std::path::PathBuf;

/// The methods the demo compares.
const METHODS: [Method; 3] = [Method::RawDepth, Method::ClearGrasp, Method::A4t];

/// Arguments of `a4t demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder: `data/` (the generated scenes) and `run/` (the pipeline's outputs).
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Number of generated scenes.
    #[arg(long, default_value_t = 4)]
    scenes: u32,
    /// Generator seed (the shipped networks never saw seed 0's scenes).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The networks.
    #[command(flatten)]
    networks: NetworkArgs,
}

/// Runs `a4t demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let start = std::time::Instant::now();
    anyhow::ensure!(args.scenes >= 1, "--scenes must be at least 1");
    let networks = args.networks.load()?;
    let data = args.out.join("data");
    let cfg = super::synth::resolve_config(None, None, None)?;
    a4t_synth::generate_dataset(&data, &cfg, args.seed, args.scenes, &|| {})
        .with_context(|| format!("generating {}", data.display()))?;
    let ds = Dataset::open(&data)?;
    let ids = ds.all_ids();
    let params = MultistepParams::default();
    let load = |i: usize| -> Result<_, PipelineError> { frames::scene_frame(&ds.load(ids[i])?) };
    let oracle = evaluate_depth(
        ids.len(),
        load,
        &OraclePerception,
        &METHODS,
        &params,
        |_| Ok(()),
    )?;
    let run_dir = args.out.join("run");
    let write = |f: &EvaluatedFrame<'_>| -> Result<(), PipelineError> {
        let a4t = f
            .output
            .reconstructions
            .iter()
            .find(|r| r.reconstruction.method == Method::A4t)
            .expect("the demo runs a4t");
        let result = frame_result(
            f.frame,
            f.perception.clone(),
            f.output.prepared.clone(),
            f.output.evidence_s,
            a4t.clone(),
            &Default::default(),
        )?;
        let dir = run_dir.join(ids[f.index].dir_name());
        write_frame_outputs(&dir, f.frame, &result, Some(f.truth), 4000.0)?;
        Ok(())
    };
    // libtorch's first forward passes are slow (allocations, kernel selection); a robot
    // loop pays them once, so the demo's timing starts after one untimed frame.
    let (f, t) = load(0)?;
    networks.perceive(&f, Some(&t))?;
    let predicted = evaluate_depth(ids.len(), load, networks.as_ref(), &METHODS, &params, write)?;
    let size = (cfg.image.width, cfg.image.height);
    print_summary(&args, size, &oracle, &predicted, &*networks);
    println!(
        "pictures: {}/<scene>/panel.png (and steps/, PLY point clouds, result.json); {:.1} s in all",
        run_dir.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

fn rmse(e: &DepthEvaluation, i: usize, region: DepthRegion) -> String {
    e.accumulators[i]
        .mean(region)
        .map_or("-".into(), |m| format!("{:.4}", m.rmse_m))
}

fn print_summary(
    args: &Args,
    (width, height): (usize, usize),
    oracle: &DepthEvaluation,
    predicted: &DepthEvaluation,
    nets: &dyn Perceive,
) {
    println!(
        "a4t demo: {} generated scenes ({}x{}, seed {}), depth RMSE (m) on the transparent objects",
        oracle.frames, width, height, args.seed
    );
    println!(
        "{:<22} {:>10} {:>10}   {:>10} {:>10}",
        "", "oracle", "", "predicted", ""
    );
    println!(
        "{:<22} {:>10} {:>10}   {:>10} {:>10}",
        "method", "all", "contain", "all", "contain"
    );
    for (i, m) in METHODS.iter().enumerate() {
        println!(
            "{:<22} {:>10} {:>10}   {:>10} {:>10}",
            m.name(),
            rmse(oracle, i, DepthRegion::All),
            rmse(oracle, i, DepthRegion::Contain),
            rmse(predicted, i, DepthRegion::All),
            rmse(predicted, i, DepthRegion::Contain),
        );
    }
    let n = predicted.frames.max(1) as f64;
    let p = &predicted.perception;
    let perception_s = (p.normals_s + p.boundaries_s + p.objects_s) / n;
    let a4t = METHODS.len() - 1;
    println!(
        "time per frame ({}): perception {:.3} s (normals {:.3}, boundaries {:.3}, objects {:.3}), \
         a4t reconstruction {:.3} s, ClearGrasp-style {:.3} s; end to end ≈ {:.3} s",
        nets.name(),
        perception_s,
        p.normals_s / n,
        p.boundaries_s / n,
        p.objects_s / n,
        predicted.seconds_per_frame(a4t),
        predicted.seconds_per_frame(1),
        perception_s + predicted.seconds_per_frame(a4t),
    );
}
