//! `a4t eval merge`: the tables of sharded `a4t eval depth|manipulation --shard K/N`
//! runs, checked to be one run's complete set of shards and written as one run would.

use super::depth::{DepthShardScores, SHARD_SUFFIX, print_evaluation};
use a4t_io::dataset::{SceneId, Shard};
use a4t_pipeline::eval::{DepthEvaluation, FrameScores};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};

/// `a4t eval merge`: the tables of sharded `a4t eval depth` and `a4t eval manipulation` runs.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// The folder the shards wrote their scores into (their --out).
    #[arg(long)]
    out: PathBuf,
}

/// Merges every table's shard scores in `--out`: checks that the shards are one run and
/// cover every scene once, prints and writes `<stem>.json/.md` exactly as one unsharded run
/// would, and removes the shard files.
pub fn run_merge(args: MergeArgs) -> anyhow::Result<()> {
    let mut by_stem: std::collections::BTreeMap<String, Vec<PathBuf>> = Default::default();
    for entry in
        std::fs::read_dir(&args.out).with_context(|| format!("reading {}", args.out.display()))?
    {
        let path = entry?.path();
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        if let Some((stem, _)) = name.split_once(SHARD_SUFFIX)
            && name.ends_with(".json")
        {
            by_stem.entry(stem.to_string()).or_default().push(path);
        }
    }
    if by_stem.is_empty() {
        bail!(
            "{}: no shard scores (<table>{SHARD_SUFFIX}K-of-N.json) to merge",
            args.out.display()
        );
    }
    for (stem, mut paths) in by_stem {
        paths.sort();
        if stem.starts_with("table_iii") {
            super::manipulation::merge_shards(&args.out, &stem, &paths)?;
            for p in &paths {
                std::fs::remove_file(p).with_context(|| format!("removing {}", p.display()))?;
            }
            continue;
        }
        let shards: Vec<DepthShardScores> = paths
            .iter()
            .map(|p| a4t_io::atomic::read_json(p))
            .collect::<Result<_, _>>()?;
        check_shard_set(&args.out, &stem, &paths, &shards)?;
        let first = &shards[0];
        let mut frames: Vec<&(usize, SceneId, FrameScores)> =
            shards.iter().flat_map(|s| &s.frames).collect();
        frames.sort_by_key(|f| f.0);
        let scores: Vec<FrameScores> = frames.iter().map(|f| f.2.clone()).collect();
        let eval = DepthEvaluation::from_frames(&first.methods, &scores)?;
        print_evaluation(&eval, &first.title, Some(&args.out), &stem)?;
        for p in &paths {
            std::fs::remove_file(p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// What `a4t eval merge` needs of one shard's scores file to check the set.
pub trait ShardScores {
    /// Which shard.
    fn shard(&self) -> Shard;
    /// Scenes of the whole run.
    fn total(&self) -> usize;
    /// Positions of this shard's scenes in the run's list.
    fn positions(&self) -> Vec<usize>;
    /// Whether `other` is a shard of the same run (same table, scenes and rows).
    fn same_run(&self, other: &Self) -> bool;
}

impl ShardScores for DepthShardScores {
    fn shard(&self) -> Shard {
        self.shard
    }
    fn total(&self) -> usize {
        self.total
    }
    fn positions(&self) -> Vec<usize> {
        self.frames.iter().map(|f| f.0).collect()
    }
    fn same_run(&self, o: &Self) -> bool {
        self.title == o.title && self.total == o.total && self.methods == o.methods
    }
}

/// Checks that `shards` (read from `paths`, in `out`) are the complete set of one run's
/// shards of table `stem`: one run, every shard index once, every scene position once.
pub fn check_shard_set<T: ShardScores>(
    out: &Path,
    stem: &str,
    paths: &[PathBuf],
    shards: &[T],
) -> anyhow::Result<()> {
    let first = &shards[0];
    let count = first.shard().count;
    let mut seen = vec![false; count as usize];
    let mut positions = Vec::new();
    for (s, p) in shards.iter().zip(paths) {
        if s.shard().count != count || !s.same_run(first) {
            bail!(
                "{}: shard {} is not of the same run as shard {} (table, scenes or shard count differ)",
                p.display(),
                s.shard(),
                first.shard()
            );
        }
        if std::mem::replace(&mut seen[s.shard().index as usize], true) {
            bail!("{}: shard {} twice", p.display(), s.shard());
        }
        positions.extend(s.positions());
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        bail!(
            "{}: shard {k}/{count} of {stem} has not been written (or not copied here)",
            out.display()
        );
    }
    positions.sort_unstable();
    if positions != (0..first.total()).collect::<Vec<_>>() {
        bail!(
            "{}: the shards of {stem} do not cover the run's {} scenes exactly once",
            out.display(),
            first.total()
        );
    }
    Ok(())
}
