//! `a4t eval manipulation`: the layout of the A4T paper's Table III; the protocol is
//! `a4t_pipeline::eval::manipulation` (proposals from the raw sensor depth, the
//! ClearGrasp-style reconstruction, a4t's and the true depth, judged by the geometric
//! criteria and the physics check against each scene's exact geometry).
//!
//! - `--inputs oracle`: the proposals read the ground truth's instance and affordance maps
//!   and normals; only the depth differs between the rows.
//! - `--inputs predicted`: everything from the networks (instances, affordances, normals,
//!   boundaries for the reconstruction).

use super::merge::{ShardScores, check_shard_set};
use super::write_table;
use crate::commands::args::{InputsArg, SplitArg, open_split};
use crate::commands::perception::NetworkArgs;
use a4t_depth::multistep::MultistepParams;
use a4t_io::dataset::Shard;
use a4t_manip::eval::SceneScore;
use a4t_pipeline::eval::manipulation::{
    ManipulationProtocol, PAPER_TABLE_III, TABLE_III_METHODS, evaluate_manipulation, row_names,
    table_iii,
};
use a4t_pipeline::{OraclePerception, Perceive, PipelineError, frames};
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments of `a4t eval manipulation`.
#[derive(clap::Args)]
pub struct Args {
    /// An `a4t synth` dataset folder.
    #[arg(long)]
    data: PathBuf,
    /// Which split to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    split: SplitArg,
    /// Source of instances, affordances, normals and boundaries.
    #[arg(long, value_enum, default_value = "oracle")]
    inputs: InputsArg,
    /// With `--inputs predicted`: the networks.
    #[command(flatten)]
    networks: NetworkArgs,
    /// Evaluate at most this many scenes of the split (all by default).
    #[arg(long)]
    limit: Option<usize>,
    /// Write the table (JSON, Markdown) and the per-task counts here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Evaluate only shard K of N of the split's scenes (positions p with p mod N = K);
    /// writes the shard's counts into --out, and `a4t eval merge --out DIR` then writes
    /// exactly the tables of one run.
    #[arg(long, value_parser = Shard::parse, requires = "out")]
    shard: Option<Shard>,
}

/// `table_iii_<inputs>.shard-KKKK-of-NNNN.json`: one shard's counts, merged by
/// `a4t eval merge` (counts add up, so the merge is exact whatever the order).
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManipulationShardScores {
    /// Which shard.
    pub shard: Shard,
    /// The table's title (that of the whole run).
    pub title: String,
    /// Scenes of the whole run.
    pub total: usize,
    /// Positions of this shard's scenes in the run's list.
    pub positions: Vec<usize>,
    /// Counts per row (the methods, then the true-depth reference).
    pub totals: Vec<SceneScore>,
}

/// Runs `a4t eval manipulation`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (ds, split, ids) = open_split(&args.data, args.split, args.limit)?;
    let shard = args.shard.unwrap_or(Shard::ALL);
    let positions: Vec<usize> = (0..ids.len())
        .filter(|&p| shard.contains(p as u32))
        .collect();
    let networks = match args.inputs {
        InputsArg::Predicted => Some(args.networks.load()?),
        InputsArg::Oracle => None,
    };
    let perception: &dyn Perceive = networks.as_deref().unwrap_or(&OraclePerception);
    let inputs = match args.inputs {
        InputsArg::Oracle => "oracle",
        InputsArg::Predicted => "predicted",
    };
    tracing::info!(scenes = ids.len(), split = ?split, inputs, "evaluating manipulation");
    let protocol = ManipulationProtocol::default();
    let load = |i: usize| -> Result<_, PipelineError> {
        let sample = ds.load(ids[positions[i]])?;
        let (frame, truth) = frames::scene_frame(&sample)?;
        Ok((frame, truth, sample.annotation))
    };
    let params = MultistepParams::default();
    let totals = evaluate_manipulation(positions.len(), load, perception, &params, &protocol)
        .with_context(|| format!("evaluating {}", args.data.display()))?;
    let title = format!(
        "Table III layout: manipulation success (geometric criteria; pour and stack also simulated) on {} ({:?} split, {} scenes, {inputs} inputs, {})",
        args.data.display(),
        split,
        ids.len(),
        protocol.proposal.gripper.name
    );
    let stem = format!("table_iii_{inputs}");
    if shard != Shard::ALL {
        let out = args.out.as_deref().context("--shard needs --out")?;
        let name = format!("{stem}.shard-{:04}-of-{:04}.json", shard.index, shard.count);
        let scores = ManipulationShardScores {
            shard,
            title,
            total: ids.len(),
            positions,
            totals,
        };
        a4t_io::atomic::write_json(&out.join(&name), &scores)?;
        println!(
            "shard {shard}: {} of {} scenes scored into {}; when all {} are done: a4t eval merge --out {}",
            scores.positions.len(),
            ids.len(),
            out.join(&name).display(),
            shard.count,
            out.display()
        );
        return Ok(());
    }
    report(&title, &totals, args.out.as_deref(), &stem)
}

impl ShardScores for ManipulationShardScores {
    fn shard(&self) -> Shard {
        self.shard
    }
    fn total(&self) -> usize {
        self.total
    }
    fn positions(&self) -> Vec<usize> {
        self.positions.clone()
    }
    fn same_run(&self, o: &Self) -> bool {
        self.title == o.title && self.total == o.total && self.totals.len() == o.totals.len()
    }
}

/// Prints Table III and the failure reasons; writes `<stem>.json/.md/_counts.json` to `out`.
fn report(
    title: &str,
    totals: &[SceneScore],
    out: Option<&std::path::Path>,
    stem: &str,
) -> anyhow::Result<()> {
    let table = table_iii(title, totals)?;
    println!("{}", table.to_text());
    print_reasons(totals);
    println!("{PAPER_TABLE_III}");
    if let Some(out) = out {
        write_table(&table, out, stem)?;
        let counts: BTreeMap<&str, &SceneScore> = TABLE_III_METHODS
            .iter()
            .map(|m| m.key())
            .zip(totals.iter())
            .collect();
        let json = serde_json::to_string_pretty(&counts)?;
        a4t_io::atomic::write_bytes(&out.join(format!("{stem}_counts.json")), json.as_bytes())?;
        tracing::info!(dir = %out.display(), "wrote {stem}.json, .md, _counts.json");
    }
    Ok(())
}

/// Merges the shard files `paths` of table `stem` in `out` (see `a4t eval merge`).
pub fn merge_shards(out: &std::path::Path, stem: &str, paths: &[PathBuf]) -> anyhow::Result<()> {
    let shards: Vec<ManipulationShardScores> = paths
        .iter()
        .map(|p| a4t_io::atomic::read_json(p))
        .collect::<Result<_, _>>()?;
    check_shard_set(out, stem, paths, &shards)?;
    let first = &shards[0];
    let mut totals = vec![SceneScore::default(); first.totals.len()];
    for s in &shards {
        for (t, x) in totals.iter_mut().zip(&s.totals) {
            t.merge(x);
        }
    }
    report(&first.title, &totals, Some(out), stem)
}

/// Why attempts failed, per method and task, and what the scenes did not pose.
fn print_reasons(totals: &[SceneScore]) {
    let line = |counts: &BTreeMap<String, usize>| -> String {
        let parts: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(", ")
        }
    };
    for (name, s) in row_names().zip(totals) {
        for (task, t) in [
            ("picking", &s.pick),
            ("pouring", &s.pour),
            ("stacking", &s.stack),
            ("pouring, physics", &s.pour_physics),
            ("stacking, physics", &s.stack_physics),
        ] {
            println!("{name:<18} {task:<17} failures: {}", line(&t.failures));
        }
    }
    if let Some(s) = totals.first() {
        for (task, t) in [
            ("picking", &s.pick),
            ("pouring", &s.pour),
            ("stacking", &s.stack),
        ] {
            println!("not posed ({task}): {}", line(&t.not_posed));
        }
    }
}
