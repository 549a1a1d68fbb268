//! `a4t synth`: generate a synthetic dataset (a4t_synth), or with `--stats` measure the
//! sensor model's statistics on transparent objects next to real D435 frames.

use a4t_io::dataset::Shard;
use a4t_synth::{SynthConfig, generate_shard};
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Arguments of `a4t synth`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder (created; existing scene files are overwritten).
    #[arg(long, required_unless_present = "stats")]
    out: Option<PathBuf>,
    /// Number of scenes.
    #[arg(long, default_value_t = 10)]
    scenes: u32,
    /// Master seed: scene i depends only on (seed, i, config).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image width (overrides `image.width` of the config).
    #[arg(long)]
    width: Option<usize>,
    /// Image height (overrides `image.height` of the config).
    #[arg(long)]
    height: Option<usize>,
    /// TOML configuration (defaults: configs/synth.toml documents every key).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write nothing; print the raw-depth statistics of the generated scenes on
    /// transparent pixels, next to the real frames of `--real` if given.
    #[arg(long)]
    stats: bool,
    /// Folder of depth2depth-reference frames (`<frame>_<W>x<H>/` with raw-depth-m.npy,
    /// gt-depth-m.npy, mask.png), e.g. ../shared/data/depth2depth-reference.
    #[arg(long, requires = "stats")]
    real: Option<PathBuf>,
    /// Generate only shard K of N (scenes i with i mod N = K), e.g. one task of a Slurm job
    /// array; every shard writes into the same --out (or copy the folders together), then
    /// `--merge-shards` writes the manifest. The result is byte-identical to one run.
    #[arg(long, value_parser = Shard::parse, conflicts_with = "stats")]
    shard: Option<Shard>,
    /// Check that every shard of a sharded run in --out is complete and of one run, and
    /// write the dataset's manifest (nothing is generated).
    #[arg(long, conflicts_with_all = ["stats", "shard"])]
    merge_shards: bool,
}

/// Loads the configuration and applies the command-line overrides.
pub fn resolve_config(
    config: Option<&Path>,
    width: Option<usize>,
    height: Option<usize>,
) -> anyhow::Result<SynthConfig> {
    let mut cfg = match config {
        Some(p) => SynthConfig::load(p)?,
        None => SynthConfig::default(),
    };
    if let Some(w) = width {
        cfg.image.width = w;
    }
    if let Some(h) = height {
        cfg.image.height = h;
    }
    cfg.validate("command line")?;
    Ok(cfg)
}

/// Runs `a4t synth`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = resolve_config(args.config.as_deref(), args.width, args.height)?;
    if args.scenes == 0 {
        bail!("--scenes must be at least 1");
    }
    if args.stats {
        return print_stats(&cfg, args.seed, args.scenes, args.real.as_deref());
    }
    let out = args.out.context("--out is required")?;
    if args.merge_shards {
        let m = a4t_io::dataset::merge_shards(&out)?;
        tracing::info!(
            "merged: {} scenes (seed {}) in {}; manifest written",
            m.scene_count,
            m.seed,
            out.display()
        );
        return Ok(());
    }
    let shard = args.shard.unwrap_or(Shard::ALL);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let pb = ProgressBar::new(shard.ids(args.scenes).count() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes  {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = std::time::Instant::now();
    let info = generate_shard(&out, &cfg, args.seed, args.scenes, shard, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if shard != Shard::ALL {
        tracing::info!(
            "shard {shard}: {} of {} scenes in {:.1} s into {}; run --merge-shards when all {} are done",
            info.times.len(),
            args.scenes,
            t0.elapsed().as_secs_f64(),
            out.display(),
            shard.count
        );
        return Ok(());
    }
    let s = &info.manifest.split;
    tracing::info!(
        "{} scenes ({}x{}) in {:.1} s into {} (train {}, val {}, test {})",
        args.scenes,
        cfg.image.width,
        cfg.image.height,
        t0.elapsed().as_secs_f64(),
        out.display(),
        s.train.len(),
        s.val.len(),
        s.test.len()
    );
    Ok(())
}

fn print_stats(cfg: &SynthConfig, seed: u64, n: u32, real: Option<&Path>) -> anyhow::Result<()> {
    let pb = ProgressBar::new(n as u64);
    let table = a4t_synth::stats::report(cfg, seed, n, real, &|| pb.inc(1))?;
    pb.finish_and_clear();
    print!("{table}");
    Ok(())
}
