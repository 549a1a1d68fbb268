//! `a4t eval depth`: the layout of the A4T paper's Table II (Jiang et al., RA-L 2022):
//! methods × regions (all, contain, wrap-grasp, support) × RMSE, REL, MAE, δ1.05/1.10/1.25,
//! computed per image and averaged over images (DESIGN.md "Metrics"; the protocol is
//! `a4t_pipeline::eval`).
//!
//! - `--data DIR --split test --inputs oracle`: the three baselines and a4t's multi-step
//!   reconstruction on an `a4t synth` dataset, with the ground truth's affordances,
//!   normals and boundaries as the networks' outputs ("oracle").
//! - `--inputs predicted`: the oracle table, then the same four methods with the
//!   networks' predictions (`--predict` chooses which inputs are predicted; all three by
//!   default), scored on the true object pixels.
//! - `--cleargrasp DIR`: ClearGrasp's real frames (ClearGrasp's protocol: resized to
//!   640x360 with nearest-neighbour, input depth < 0.1 m dropped and > 1.5 m clipped,
//!   evaluated on mask ∧ valid ground truth): the one-step methods with the files'
//!   ground-truth normals and mask and B = 1 (that data has no boundary labels), and, with
//!   `--inputs predicted`, all four methods on the networks' predictions alone
//!   (`--predict boundaries,affordance`: the files' true normals with the rest predicted,
//!   which says what a perfect normals network would give on real glass; the frames have
//!   no boundary or affordance labels, so those two are always predicted).
//!
//! The tables are printed and, with `--out`, written as JSON and Markdown, plus one PNG
//! panel per object of the first scenes (and a frame panel per scene).

use super::write_table;
use crate::commands::args::{InputsArg, SplitArg, open_split};
use crate::commands::perception::NetworkArgs;
use a4t_depth::Method;
use a4t_depth::baselines::{self, FrameInput};
use a4t_depth::multistep::{MultistepParams, RawReadings, panel};
use a4t_eval::depth::DepthAccumulator;
use a4t_eval::table::Table;
use a4t_io::dataset::{SceneId, Shard};
use a4t_pipeline::eval::{DepthEvaluation, EvaluatedFrame, FrameScores, evaluate_depth};
use a4t_pipeline::{MixedPerception, OraclePerception, Perceive, PipelineError, frames};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};

/// An input the networks can predict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PredictArg {
    /// Normals (the normals network).
    Normals,
    /// Boundary labels and B_p (the boundary network).
    Boundaries,
    /// Instances, affordance maps and the transparent mask (the AffordanceNet).
    Affordance,
}

/// When the multi-step reconstruction observes an object's own raw readings
/// (`MultistepParams::raw_readings`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RawReadingsArg {
    /// The pipeline's choice: every step with predicted inputs, the last resort with exact.
    Auto,
    /// Only when nothing else anchors a step (the paper's choice).
    LastResort,
    /// In every step's first attempt.
    EveryStep,
}

/// Whether a4t's solves damp the normal term by B_p (`MultistepParams::boundary_damping`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BoundaryDampingArg {
    /// The pipeline's choice: off with predicted boundaries, on with exact ones.
    Auto,
    /// Damped, as ClearGrasp.
    On,
    /// Not damped (links across occlusion labels are still cut).
    Off,
}

/// Arguments of `a4t eval depth`.
#[derive(clap::Args)]
pub struct Args {
    /// An `a4t synth` dataset folder.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Which split to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    split: SplitArg,
    /// Source of affordances, normals and boundaries.
    #[arg(long, value_enum, default_value = "oracle")]
    inputs: InputsArg,
    /// With `--inputs predicted`: which inputs the networks replace (comma-separated;
    /// the others stay oracle).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "normals,boundaries,affordance"
    )]
    predict: Vec<PredictArg>,
    /// With `--inputs predicted`: the networks.
    #[command(flatten)]
    networks: NetworkArgs,
    /// Evaluate at most this many scenes of the split (all by default).
    #[arg(long)]
    limit: Option<usize>,
    /// Also evaluate ClearGrasp's real frames in this folder (real layout).
    #[arg(long)]
    cleargrasp: Option<PathBuf>,
    /// Write the tables (JSON, Markdown) and the panels here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// With `--out`: write the panels of this many scenes.
    #[arg(long, default_value_t = 2)]
    panels: usize,
    /// Ablation: DESIGN.md's literal order, one continuous propagation step per region
    /// instead of solving the regions joined by continuous edges together.
    #[arg(long)]
    literal_order: bool,
    /// Ablation: keep the links across occlusion boundaries (as a whole-image solve).
    #[arg(long)]
    keep_occlusion_links: bool,
    /// The rim plane gives the contain region plane depths; `--rim-plane false` is the
    /// ablation without it.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    rim_plane: bool,
    /// Contact edges from the table plane too, for objects whose labels give none
    /// (`MultistepParams::geometric_contact_tol_m`, 1 cm).
    #[arg(long)]
    geometric_contacts: bool,
    /// Replace implausible multi-step results by the object's one-step solve
    /// (`MultistepParams::plausibility`).
    #[arg(long)]
    plausibility: bool,
    /// When the objects' own raw readings are observations (ablation of the pipeline's
    /// choice).
    #[arg(long, value_enum, default_value_t = RawReadingsArg::Auto)]
    raw_readings: RawReadingsArg,
    /// Whether a4t's solves damp the normals by B_p (`MultistepParams::boundary_damping`;
    /// ablation of the pipeline's choice: off with predicted boundaries, on with exact ones).
    #[arg(long, value_enum, default_value_t = BoundaryDampingArg::Auto)]
    boundary_weight: BoundaryDampingArg,
    /// The frame's remaining holes are filled at the end; `--hole-fill false` is the
    /// ablation that leaves them at 0.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    hole_fill: bool,
    /// Evaluate only shard K of N of the split's scenes (those at positions p with
    /// p mod N = K), e.g. one task of a Slurm job array; writes the shard's scores into
    /// --out, and `a4t eval merge --out DIR` then writes exactly the tables of one run.
    #[arg(long, value_parser = Shard::parse, requires = "out", conflicts_with = "cleargrasp")]
    shard: Option<Shard>,
}

/// `<stem>.shard-KKKK-of-NNNN.json`: one shard's per-frame scores of an `a4t eval depth`
/// table, merged by `a4t eval merge`.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthShardScores {
    /// Which shard.
    pub shard: Shard,
    /// The table's title (that of the whole run).
    pub title: String,
    /// Scenes of the whole run.
    pub total: usize,
    /// The methods, in row order.
    pub methods: Vec<Method>,
    /// (position in the run's scene list, scene id, scores), ascending.
    pub frames: Vec<(usize, SceneId, FrameScores)>,
}

/// Suffix of a shard's scores file.
pub(super) const SHARD_SUFFIX: &str = ".shard-";

/// Runs `a4t eval depth`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.data.is_none() && args.cleargrasp.is_none() {
        bail!("nothing to evaluate: give --data DIR and/or --cleargrasp DIR");
    }
    if args.cleargrasp.is_some()
        && args.inputs == InputsArg::Predicted
        && !(args.predict.contains(&PredictArg::Boundaries)
            && args.predict.contains(&PredictArg::Affordance))
    {
        bail!(
            "--cleargrasp: ClearGrasp's real frames have no boundary or affordance labels, so \
             --predict must include boundaries and affordance (only the normals can be the \
             files' own)"
        );
    }
    let networks = match args.inputs {
        InputsArg::Predicted => Some(args.networks.load()?),
        InputsArg::Oracle => None,
    };
    let mut params = MultistepParams::default();
    params.regions.merge_continuous = !args.literal_order;
    params.cut_occlusion_links = !args.keep_occlusion_links;
    params.use_rim_plane = args.rim_plane;
    if args.geometric_contacts {
        params.geometric_contact_tol_m = Some(0.01);
    }
    if args.plausibility {
        params.plausibility = Some(Default::default());
    }
    params.fill_frame_holes = args.hole_fill;
    params.raw_readings = match args.raw_readings {
        RawReadingsArg::Auto => None,
        RawReadingsArg::LastResort => Some(RawReadings::LastResort),
        RawReadingsArg::EveryStep => Some(RawReadings::EveryStep),
    };
    params.boundary_damping = match args.boundary_weight {
        BoundaryDampingArg::Auto => None,
        BoundaryDampingArg::On => Some(true),
        BoundaryDampingArg::Off => Some(false),
    };
    if let Some(dir) = &args.data {
        eval_synthetic(dir, &args, &params, &OraclePerception, "oracle", "table_ii")?;
        if let Some(nets) = networks.as_deref() {
            let pick = |what: PredictArg| -> &dyn Perceive {
                if args.predict.contains(&what) {
                    nets
                } else {
                    &OraclePerception
                }
            };
            let mixed = MixedPerception {
                normals: pick(PredictArg::Normals),
                boundaries: pick(PredictArg::Boundaries),
                objects: pick(PredictArg::Affordance),
            };
            let what = predicted_label(&args.predict);
            eval_synthetic(dir, &args, &params, &mixed, &what, "table_ii_predicted")?;
        }
    }
    if let Some(dir) = &args.cleargrasp {
        eval_cleargrasp(dir, &args, &params, networks.as_deref())?;
    }
    Ok(())
}

/// "predicted normals, boundaries and affordances" for the table title.
fn predicted_label(predict: &[PredictArg]) -> String {
    let names: Vec<&str> = [
        (PredictArg::Affordance, "affordances"),
        (PredictArg::Normals, "normals"),
        (PredictArg::Boundaries, "boundaries"),
    ]
    .iter()
    .filter(|(p, _)| predict.contains(p))
    .map(|(_, n)| *n)
    .collect();
    match names.as_slice() {
        [] => "oracle (nothing predicted)".into(),
        [a] => format!("predicted {a}, the rest oracle"),
        [init @ .., last] => format!("predicted {} and {last}", init.join(", ")),
    }
}

fn eval_synthetic(
    dir: &Path,
    args: &Args,
    params: &MultistepParams,
    perception: &dyn Perceive,
    inputs: &str,
    stem: &str,
) -> anyhow::Result<()> {
    let (ds, split, ids) = open_split(dir, args.split, args.limit)?;
    let shard = args.shard.unwrap_or(Shard::ALL);
    // Positions in the split's list that this shard evaluates (all without --shard).
    let positions: Vec<usize> = (0..ids.len())
        .filter(|&p| shard.contains(p as u32))
        .collect();
    let panel_dir = args.out.as_ref().map(|o| o.join("panels").join(stem));
    tracing::info!(scenes = positions.len(), split = ?split, inputs, %shard, "evaluating depth reconstruction");
    let load = |i: usize| -> Result<_, PipelineError> {
        frames::scene_frame(&ds.load(ids[positions[i]])?)
    };
    let visit = |f: &EvaluatedFrame<'_>| -> Result<(), PipelineError> {
        let position = positions[f.index];
        if let Some(pd) = panel_dir.as_ref().filter(|_| position < args.panels) {
            write_scene_panels(pd, ids[position], f)?;
        }
        Ok(())
    };
    let eval = evaluate_depth(
        positions.len(),
        load,
        perception,
        &Method::ALL,
        params,
        visit,
    )
    .with_context(|| format!("evaluating {}", dir.display()))?;
    let title = format!(
        "Table II layout: depth reconstruction on {} ({:?} split, {} scenes, {inputs} inputs)",
        dir.display(),
        split,
        ids.len()
    );
    if shard != Shard::ALL {
        let out = args.out.as_deref().context("--shard needs --out")?;
        let scores = DepthShardScores {
            shard,
            title,
            total: ids.len(),
            methods: eval.methods.clone(),
            frames: positions
                .iter()
                .zip(&eval.per_frame)
                .map(|(&p, f)| (p, ids[p], f.clone()))
                .collect(),
        };
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let name = format!(
            "{stem}{SHARD_SUFFIX}{:04}-of-{:04}.json",
            shard.index, shard.count
        );
        a4t_io::atomic::write_json(&out.join(&name), &scores)?;
        println!(
            "shard {shard}: {} of {} scenes scored into {}; when all {} are done: a4t eval merge --out {}",
            positions.len(),
            ids.len(),
            out.join(&name).display(),
            shard.count,
            out.display()
        );
        return Ok(());
    }
    print_evaluation(&eval, &title, args.out.as_deref(), stem)
}

/// Prints the table and the seconds per frame; writes `<stem>.json/.md` into `out`.
pub(super) fn print_evaluation(
    eval: &DepthEvaluation,
    title: &str,
    out: Option<&Path>,
    stem: &str,
) -> anyhow::Result<()> {
    let table = eval.table(title)?;
    println!("{}", table.to_text());
    for (i, m) in eval.methods.iter().enumerate() {
        println!(
            "{:<22} {:.3} s per scene",
            m.name(),
            eval.seconds_per_frame(i)
        );
    }
    let n = eval.frames.max(1) as f64;
    let p = &eval.perception;
    if p.normals_s + p.boundaries_s + p.objects_s > 0.0 {
        println!(
            "{:<22} {:.3} s per scene (normals {:.3}, boundaries {:.3}, objects {:.3})",
            "perception",
            (p.normals_s + p.boundaries_s + p.objects_s) / n,
            p.normals_s / n,
            p.boundaries_s / n,
            p.objects_s / n
        );
    }
    if eval.fallbacks > 0 {
        println!(
            "a4t: {} object(s) fell back to the one-step solve (see the log)",
            eval.fallbacks
        );
    }
    if let Some(out) = out {
        write_table(&table, out, stem)?;
        tracing::info!(dir = %out.display(), "wrote {stem}.json, {stem}.md");
    }
    Ok(())
}

/// The frame panel of a scene and the step panel of each of its objects (a4t's
/// reconstruction), into `dir`.
fn write_scene_panels(
    dir: &Path,
    id: SceneId,
    f: &EvaluatedFrame<'_>,
) -> Result<(), PipelineError> {
    let Some(a4t) = f
        .output
        .reconstructions
        .iter()
        .find(|r| r.reconstruction.method == Method::A4t)
    else {
        return Ok(());
    };
    let gt = f.truth.depth.as_ref();
    for tr in &a4t.reconstruction.traces {
        let crop = gt.map(|g| tr.window.crop(g));
        let path = dir.join(format!("{id}-object{}.png", tr.instance_id));
        panel::write_panel(&path, tr, crop.as_ref())?;
    }
    let img = a4t_pipeline::panel::render_frame_panel(
        f.frame,
        f.perception,
        &a4t.reconstruction.depth,
        Some(f.truth),
    );
    a4t_io::png::write_rgb(&dir.join(format!("{id}-frame.png")), &img)?;
    Ok(())
}

/// ClearGrasp's real frames at 640x360 (module doc).
fn eval_cleargrasp(
    dir: &Path,
    args: &Args,
    params: &MultistepParams,
    networks: Option<&dyn Perceive>,
) -> anyhow::Result<()> {
    let out = args.out.as_deref();
    let loaded = super::cleargrasp_frames(dir)?;
    let methods = [Method::RawDepth, Method::DeepCompletion, Method::ClearGrasp];
    let mut accs: Vec<DepthAccumulator> = methods.iter().map(|_| DepthAccumulator::new()).collect();
    for (_, (frame, truth)) in &loaded {
        let (Some(gt), Some(normals), Some(labels)) = (
            truth.depth.as_ref(),
            truth.normals.as_ref(),
            truth.evaluation_labels(),
        ) else {
            bail!("ClearGrasp frame without ground truth");
        };
        let f = FrameInput {
            intrinsics: &frame.intrinsics,
            raw_depth: &frame.depth,
            transparent: &labels,
            normals,
            boundary_weight: None,
        };
        for (m, acc) in methods.iter().zip(accs.iter_mut()) {
            let pred = match m {
                Method::RawDepth => baselines::raw_depth(&f),
                Method::DeepCompletion => baselines::deep_completion_style(&f, &params.completion)?,
                _ => baselines::cleargrasp_style(&f, &params.completion)?,
            };
            acc.add_image(&pred, gt, &labels)?;
        }
    }
    let title = format!(
        "ClearGrasp real frames ({}, {} frames, 640x360, GT normals and mask, B = 1): transparent pixels",
        dir.display(),
        loaded.len()
    );
    let mut table = Table::depth_table_ii(&title);
    for (m, acc) in methods.iter().zip(&accs) {
        table.push_depth_row(m.name(), acc)?;
    }
    println!("{}", table.to_text());
    if let Some(out) = out {
        write_table(&table, out, "cleargrasp_real")?;
    }
    let Some(nets) = networks else {
        return Ok(());
    };
    let true_normals = !args.predict.contains(&PredictArg::Normals);
    let mixed = MixedPerception {
        normals: if true_normals {
            &OraclePerception
        } else {
            nets
        },
        boundaries: nets,
        objects: nets,
    };
    let panel_dir = out.map(|o| o.join("panels").join("cleargrasp_real_predicted"));
    let visit = |f: &EvaluatedFrame<'_>| -> Result<(), PipelineError> {
        if let Some(pd) = &panel_dir
            && let Some(a4t) = f.output.reconstructions.last()
        {
            let img = a4t_pipeline::panel::render_frame_panel(
                f.frame,
                f.perception,
                &a4t.reconstruction.depth,
                Some(f.truth),
            );
            let id = &loaded[f.index].0;
            a4t_io::png::write_rgb(&pd.join(format!("{id}-frame.png")), &img)?;
        }
        Ok(())
    };
    let eval = evaluate_depth(
        loaded.len(),
        |i| Ok(loaded[i].1.clone()),
        &mixed,
        &Method::ALL,
        params,
        visit,
    )?;
    let inputs = if true_normals {
        "the files' true normals, boundaries and objects predicted"
    } else {
        "whole pipeline on the networks' predictions"
    };
    let title = format!(
        "ClearGrasp real frames ({}, {} frames, 640x360), {inputs} (trained on synthetic scenes only): transparent pixels",
        dir.display(),
        eval.frames
    );
    print_evaluation(&eval, &title, out, "cleargrasp_real_predicted")?;
    let ids: Vec<&str> = loaded.iter().map(|(id, _)| id.as_str()).collect();
    let per_frame = per_frame_rmse_table(&eval, &ids, &format!("{title}, RMSE (m) per frame"))?;
    println!("{}", per_frame.to_text());
    if let Some(out) = out {
        write_table(&per_frame, out, "cleargrasp_real_predicted_per_frame")?;
    }
    Ok(())
}

/// Each frame's RMSE over its transparent pixels, one column per method: with two real
/// frames the mean hides which one moved.
fn per_frame_rmse_table(
    eval: &DepthEvaluation,
    ids: &[&str],
    title: &str,
) -> anyhow::Result<Table> {
    let columns = eval
        .methods
        .iter()
        .map(|m| a4t_eval::table::Column::new(m.name(), 4))
        .collect();
    let mut table = Table::new(title, "frame", &[], columns);
    for (id, frame) in ids.iter().zip(&eval.per_frame) {
        // Region 0 of `DepthRegion::ALL`: all transparent pixels.
        let rmse = frame
            .metrics
            .iter()
            .map(|m| m[0].map(|d| d.rmse_m))
            .collect();
        table.push_row(id, rmse)?;
    }
    Ok(table)
}
