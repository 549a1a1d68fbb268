//! `a4t eval manipulation`: the layout of the A4T paper's Table III (Jiang et al., RA-L
//! 2022, Sec. V-C): success of picking, pouring and stacking with proposals computed from
//! the raw sensor depth, the ClearGrasp-style reconstruction and a4t's, judged by the
//! geometric criteria of `a4t_manip::eval` against each scene's exact geometry, and pour
//! and stack also by the physics check (`a4t_manip::eval::physics`: candies poured, the
//! held cup released, in rapier3d); the paper used a UR5, 40 attempts per task.
//!
//! - `--inputs oracle`: the proposals read the ground truth's instance and affordance maps
//!   and normals; only the depth differs between the rows.
//! - `--inputs predicted`: everything from the networks (instances, affordances, normals,
//!   boundaries for the reconstruction); a predicted instance answers the true object it
//!   overlaps most, and a true object no instance overlaps fails its attempts.
//!
//! The depth comes from the pipeline's evaluation path (`a4t_pipeline::eval`), the table
//! plane from the frame's opaque depth, as `a4t run` has them. A last row uses the true
//! depth with the same perception: what the proposals can do with perfect depth.

use super::merge::{ShardScores, check_shard_set};
use super::write_table;
use crate::commands::args::{InputsArg, SplitArg, open_split};
use crate::commands::perception::load_networks;
use a4t_depth::Method;
use a4t_depth::multistep::MultistepParams;
use a4t_eval::table::{Column, Table};
use a4t_io::dataset::SceneAnnotation;
use a4t_io::dataset::Shard;
use a4t_manip::eval::physics::PhysicsConfig;
use a4t_manip::eval::{CriteriaConfig, SceneScore, TaskScore, Truth, score_frame_with_physics};
use a4t_manip::{ProposalConfig, SceneInputs, propose};
use a4t_pipeline::eval::{EvaluatedFrame, evaluate_depth};
use a4t_pipeline::{OraclePerception, Perceive, PipelineError, frames};
use anyhow::{Context, bail};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The rows of Table III.
const METHODS: [Method; 3] = [Method::RawDepth, Method::ClearGrasp, Method::A4t];
/// A last row with the same perception and the true depth: the bound of the proposals.
const REFERENCE_ROW: &str = "(true depth)";

/// The paper's Table III (real UR5, 40 attempts per task), for comparison.
const PAPER: &str = "paper (real UR5, 40 attempts each), picking / pouring / stacking: \
    RealSense 20 / 0 / 25 %, ClearGrasp 82.5 / 15 / 57.5 %, A4T 82.5 / 80 / 87.5 %";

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
    /// With `--inputs predicted`: folder of the three checkpoints (the shipped weights/ by
    /// default).
    #[arg(long)]
    weights: Option<PathBuf>,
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
        InputsArg::Predicted => Some(load_networks(args.weights.as_deref())?),
        InputsArg::Oracle => None,
    };
    let perception: &dyn Perceive = networks.as_deref().unwrap_or(&OraclePerception);
    let inputs = match args.inputs {
        InputsArg::Oracle => "oracle",
        InputsArg::Predicted => "predicted",
    };
    tracing::info!(scenes = ids.len(), split = ?split, inputs, "evaluating manipulation");
    let config = ProposalConfig::default();
    let criteria = CriteriaConfig::default();
    let physics = PhysicsConfig::default();
    // The loader keeps each scene's annotation for the visitor (the truth of the criteria).
    let annotations: RefCell<BTreeMap<usize, SceneAnnotation>> = RefCell::default();
    let load = |i: usize| -> Result<_, PipelineError> {
        let sample = ds.load(ids[positions[i]])?;
        let frame = frames::scene_frame(&sample)?;
        annotations.borrow_mut().insert(i, sample.annotation);
        Ok(frame)
    };
    let mut totals = vec![SceneScore::default(); METHODS.len() + 1];
    let mut failure: Option<anyhow::Error> = None;
    let visit = |f: &EvaluatedFrame<'_>| -> Result<(), PipelineError> {
        let Some(annotation) = annotations.borrow_mut().remove(&f.index) else {
            return Ok(());
        };
        if failure.is_none()
            && let Err(e) =
                score_methods(f, &annotation, (&config, &criteria, &physics), &mut totals)
        {
            failure = Some(e.context(format!("scene {}", ids[positions[f.index]])));
        }
        Ok(())
    };
    let params = MultistepParams::default();
    evaluate_depth(positions.len(), load, perception, &METHODS, &params, visit)
        .with_context(|| format!("evaluating {}", args.data.display()))?;
    if let Some(e) = failure {
        return Err(e);
    }
    let title = format!(
        "Table III layout: manipulation success (geometric criteria; pour and stack also simulated) on {} ({:?} split, {} scenes, {inputs} inputs, {})",
        args.data.display(),
        split,
        ids.len(),
        config.gripper.name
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
    println!("{PAPER}");
    if let Some(out) = out {
        write_table(&table, out, stem)?;
        let counts: BTreeMap<&str, &SceneScore> =
            METHODS.iter().map(|m| m.key()).zip(totals.iter()).collect();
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

/// Proposals from each method's depth and the frame's perception, scored against the
/// scene's annotation and true instance map.
fn score_methods(
    f: &EvaluatedFrame<'_>,
    annotation: &SceneAnnotation,
    (config, criteria, physics): (&ProposalConfig, &CriteriaConfig, &PhysicsConfig),
    totals: &mut [SceneScore],
) -> anyhow::Result<()> {
    let Some(true_instances) = f.truth.instances.as_ref() else {
        bail!("the scene has no true instance map");
    };
    let objects = &f.perception.objects;
    let truth = Truth {
        annotation,
        instances: true_instances,
    };
    let Some(true_depth) = f.truth.depth.as_ref() else {
        bail!("the scene has no true depth");
    };
    let depths = f
        .output
        .reconstructions
        .iter()
        .map(|r| &r.reconstruction.depth)
        .chain([true_depth]);
    for ((depth, total), method) in depths.zip(totals.iter_mut()).zip(row_names()) {
        let _span = tracing::debug_span!("method", name = method, frame = f.index).entered();
        let inputs = SceneInputs {
            depth,
            instances: &objects.instances,
            affordance: &objects.affordance,
            normals: &f.perception.normals,
            intrinsics: &f.frame.intrinsics,
            table: f.output.prepared.table.as_ref(),
            robot_from_camera: None,
        };
        let proposals = propose(&inputs, config)?;
        let score = score_frame_with_physics(
            &proposals,
            &objects.instances,
            &truth,
            &config.gripper,
            criteria,
            physics,
        )?;
        total.merge(&score);
    }
    Ok(())
}

/// The table's row names: the methods, then the reference row.
fn row_names() -> impl Iterator<Item = &'static str> {
    METHODS.iter().map(|m| m.name()).chain([REFERENCE_ROW])
}

/// Methods × {picking, pouring, stacking, pouring and stacking simulated} × {success %,
/// attempts}.
fn table_iii(title: &str, totals: &[SceneScore]) -> anyhow::Result<Table> {
    let mut table = Table::new(
        title,
        "method",
        &[
            "picking",
            "pouring",
            "stacking",
            "pouring, physics",
            "stacking, physics",
        ],
        vec![Column::new("success %", 1), Column::new("attempts", 0)],
    );
    for (name, s) in row_names().zip(totals) {
        let cells = |t: &TaskScore| [t.rate_percent(), Some(t.attempts as f64)];
        let values = [
            &s.pick,
            &s.pour,
            &s.stack,
            &s.pour_physics,
            &s.stack_physics,
        ]
        .into_iter()
        .flat_map(cells)
        .collect();
        table.push_row(name, values)?;
    }
    Ok(table)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_table_iii_has_one_row_per_method_and_the_reference() {
        let mut totals = vec![SceneScore::default(); METHODS.len() + 1];
        totals[2].pour.attempts = 4;
        totals[2].pour.successes = 3;
        let table = table_iii("t", &totals).unwrap();
        let names: Vec<&str> = table.rows.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "Raw depth",
                "ClearGrasp-style",
                "a4t (multi-step)",
                REFERENCE_ROW
            ]
        );
        // picking, pouring, stacking, then pouring and stacking simulated: (rate, attempts)
        assert_eq!(
            table.rows[2].values,
            vec![
                None,
                Some(0.0),
                Some(75.0),
                Some(4.0),
                None,
                Some(0.0),
                None,
                Some(0.0),
                None,
                Some(0.0)
            ]
        );
    }
}
