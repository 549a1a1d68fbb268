//! `a4t eval depth`: the layout of the A4T paper's Table II (Jiang et al., RA-L 2022):
//! methods × regions (all, contain, wrap-grasp, support) × RMSE, REL, MAE, δ1.05/1.10/1.25,
//! computed per image and averaged over images (DESIGN.md "Metrics", `a4t_eval::depth`).
//!
//! - `--data DIR --split test --inputs oracle`: the three baselines and a4t's multi-step
//!   reconstruction on an `a4t synth` dataset, with the ground truth's affordances,
//!   normals and boundaries as the networks' outputs ("oracle").
//! - `--cleargrasp DIR`: ClearGrasp's real frames (ClearGrasp's protocol: resized to
//!   640x360 with nearest-neighbour, input depth < 0.1 m dropped and > 1.5 m clipped,
//!   evaluated on mask ∧ valid ground truth), with their ground-truth normals and mask and
//!   B = 1 (that data has no boundary labels); only the one-step methods, since it has no
//!   affordance labels.
//!
//! The table is printed and, with `--out`, written as `table_ii.json`, `table_ii.md` (and
//! `cleargrasp_real.json/.md`), plus one PNG panel per object of the first scenes.

use a4t_core::{DepthMap, ImageSize, LabelMap};
use a4t_depth::baselines::{self, FrameInput, Method};
use a4t_depth::multistep::{MultistepParams, SceneEvidence, boundary_weight_from_labels, panel};
use a4t_eval::depth::DepthAccumulator;
use a4t_eval::table::Table;
use a4t_io::cleargrasp::ClearGraspDataset;
use a4t_io::dataset::{Dataset, SceneId, Split};
use anyhow::{Context, bail};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which split of the dataset.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SplitArg {
    /// Training scenes.
    Train,
    /// Validation scenes.
    Val,
    /// Test scenes.
    Test,
}

impl From<SplitArg> for Split {
    fn from(split: SplitArg) -> Self {
        match split {
            SplitArg::Train => Split::Train,
            SplitArg::Val => Split::Val,
            SplitArg::Test => Split::Test,
        }
    }
}

/// Opens the dataset at `dir` and lists the scenes of `split`, at most `limit` of them;
/// an error names the folder, or the split when it has no scenes. Shared by every
/// `a4t eval` subcommand.
pub fn open_split(
    dir: &Path,
    split: SplitArg,
    limit: Option<usize>,
) -> anyhow::Result<(Dataset, Split, Vec<SceneId>)> {
    let ds = Dataset::open(dir).with_context(|| format!("opening dataset {}", dir.display()))?;
    let split = Split::from(split);
    let mut ids = ds.ids(split);
    if let Some(n) = limit {
        ids.truncate(n);
    }
    if ids.is_empty() {
        bail!("split {split:?} of {} has no scenes", dir.display());
    }
    Ok((ds, split, ids))
}

/// Where the affordances, normals and boundaries come from.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum InputsArg {
    /// The dataset's ground truth.
    Oracle,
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
    /// Evaluate at most this many scenes of the split (all by default).
    #[arg(long)]
    limit: Option<usize>,
    /// Also evaluate ClearGrasp's real frames in this folder (real layout).
    #[arg(long)]
    cleargrasp: Option<PathBuf>,
    /// Write the tables (JSON, Markdown) and the panels here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// With `--out`: write the multi-step panels of the objects of this many scenes.
    #[arg(long, default_value_t = 2)]
    panels: usize,
    /// Ablation: DESIGN.md's literal order, one continuous propagation step per region
    /// instead of solving the regions joined by continuous edges together.
    #[arg(long)]
    literal_order: bool,
    /// Ablation: keep the links across occlusion boundaries (as a whole-image solve).
    #[arg(long)]
    keep_occlusion_links: bool,
    /// Ablation: no rim plane (the contain region gets no plane depths).
    #[arg(long)]
    no_rim_plane: bool,
}

/// Per-method results of one scene.
struct SceneResult {
    /// One prediction per method of [`Method::ALL`].
    preds: Vec<DepthMap>,
    /// The ground truth.
    gt: DepthMap,
    /// Evaluated labels: affordance ids on the instances, 0 elsewhere.
    labels: LabelMap,
    seconds: Vec<f64>,
    fallbacks: usize,
}

/// Runs `a4t eval depth`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.data.is_none() && args.cleargrasp.is_none() {
        bail!("nothing to evaluate: give --data DIR and/or --cleargrasp DIR");
    }
    let InputsArg::Oracle = args.inputs;
    if let Some(dir) = &args.data {
        eval_synthetic(dir, &args)?;
    }
    if let Some(dir) = &args.cleargrasp {
        eval_cleargrasp(dir, args.out.as_deref())?;
    }
    Ok(())
}

fn eval_synthetic(dir: &Path, args: &Args) -> anyhow::Result<()> {
    let (ds, split, ids) = open_split(dir, args.split, args.limit)?;
    let mut params = MultistepParams::default();
    params.regions.merge_continuous = !args.literal_order;
    params.cut_occlusion_links = !args.keep_occlusion_links;
    params.use_rim_plane = !args.no_rim_plane;
    let panel_dir = args.out.as_ref().map(|o| o.join("panels"));
    tracing::info!(scenes = ids.len(), split = ?split, "evaluating depth reconstruction");
    let results: Vec<(usize, anyhow::Result<SceneResult>)> = ids
        .par_iter()
        .enumerate()
        .map(|(i, &id)| {
            let r = (|| {
                let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
                let weight = boundary_weight_from_labels(&s.boundary);
                let ev = SceneEvidence::oracle(&s, Some(&weight));
                let mut preds = Vec::new();
                let mut seconds = Vec::new();
                let mut fallbacks = 0;
                for m in Method::ALL {
                    let t = Instant::now();
                    let d = if m == Method::A4t {
                        let r = a4t_depth::multistep::reconstruct_scene(&ev, &params)
                            .with_context(|| format!("scene {id}: {}", m.name()))?;
                        fallbacks += r.fallbacks.len();
                        if let Some(pd) = panel_dir.as_ref().filter(|_| i < args.panels) {
                            for tr in &r.traces {
                                let gt = tr.window.crop(&s.gt_depth);
                                let path = pd.join(format!("{id}-object{}.png", tr.instance_id));
                                panel::write_panel(&path, tr, Some(&gt))?;
                            }
                        }
                        r.depth
                    } else {
                        m.run(&ev, &params)
                            .with_context(|| format!("scene {id}: {}", m.name()))?
                    };
                    seconds.push(t.elapsed().as_secs_f64());
                    preds.push(d);
                }
                // Score only the instances' pixels: the affordance map restricted to them.
                let labels = object_labels(&s.affordance, &s.instances);
                Ok(SceneResult {
                    preds,
                    gt: s.gt_depth.sanitized(),
                    labels,
                    seconds,
                    fallbacks,
                })
            })();
            (i, r)
        })
        .collect();

    let mut accs: Vec<DepthAccumulator> = Method::ALL
        .iter()
        .map(|_| DepthAccumulator::new())
        .collect();
    let mut seconds = vec![0.0; Method::ALL.len()];
    let mut fallbacks = 0;
    for (_, r) in &results {
        let r = match r {
            Ok(r) => r,
            Err(e) => bail!("{e:#}"),
        };
        for (m, acc) in accs.iter_mut().enumerate() {
            acc.add_image(&r.preds[m], &r.gt, &r.labels)?;
            seconds[m] += r.seconds[m];
        }
        fallbacks += r.fallbacks;
    }
    let title = format!(
        "Table II layout: depth reconstruction on {} ({:?} split, {} scenes, oracle affordances, normals and boundaries)",
        dir.display(),
        split,
        results.len()
    );
    let mut table = Table::depth_table_ii(&title);
    for (m, acc) in Method::ALL.iter().zip(&accs) {
        table.push_depth_row(m.name(), acc)?;
    }
    println!("{}", table.to_text());
    for (m, s) in Method::ALL.iter().zip(&seconds) {
        println!(
            "{:<22} {:.3} s per scene",
            m.name(),
            s / results.len() as f64
        );
    }
    if fallbacks > 0 {
        println!("a4t: {fallbacks} object(s) fell back to the one-step solve (see the log)");
    }
    if let Some(out) = &args.out {
        write_table(&table, out, "table_ii")?;
        tracing::info!(dir = %out.display(), "wrote table_ii.json, table_ii.md");
    }
    Ok(())
}

/// The affordance map where an instance is, background elsewhere: the evaluated pixels
/// (object mask; the "all" region is every labelled object pixel).
fn object_labels(affordance: &LabelMap, instances: &LabelMap) -> LabelMap {
    let mut l = affordance.clone();
    for (v, &k) in l.as_mut_slice().iter_mut().zip(instances.as_slice()) {
        if k == 0 {
            *v = 0;
        }
    }
    l
}

/// ClearGrasp's real frames at 640x360 (module doc).
fn eval_cleargrasp(dir: &Path, out: Option<&Path>) -> anyhow::Result<()> {
    let ds = ClearGraspDataset::open(dir).with_context(|| format!("opening {}", dir.display()))?;
    let size = ImageSize::new(640, 360);
    let params = MultistepParams::default();
    let methods = [Method::RawDepth, Method::DeepCompletion, Method::ClearGrasp];
    let mut accs: Vec<DepthAccumulator> = methods.iter().map(|_| DepthAccumulator::new()).collect();
    for id in ds.ids() {
        let s = ds
            .load(id)
            .with_context(|| format!("loading ClearGrasp frame {id}"))?;
        let raw = s
            .raw_depth
            .as_ref()
            .with_context(|| format!("frame {id} has no raw depth (synthetic layout?)"))?;
        let k = s
            .intrinsics
            .with_context(|| format!("frame {id} has no intrinsics"))?
            .scaled_to(size);
        // ClearGrasp's input handling: depth < 0.1 m dropped, > 1.5 m clipped to 1.5 m.
        let raw = raw
            .resize_nearest(size)
            .map(|d| [if d[0] < 0.1 { 0.0 } else { d[0].min(1.5) }]);
        let gt = s.gt_depth.resize_nearest(size);
        let normals = s.normals.resize_nearest(size);
        // 255 on the objects: evaluated only in the "all" region (no affordance labels).
        let mask = s
            .mask
            .resize_nearest(size)
            .map(|m| [if m[0] != 0 { 255 } else { 0 }]);
        let f = FrameInput {
            intrinsics: &k,
            raw_depth: &raw,
            transparent: &mask,
            normals: &normals,
            boundary_weight: None,
        };
        for (m, acc) in methods.iter().zip(accs.iter_mut()) {
            let pred = match m {
                Method::RawDepth => baselines::raw_depth(&f),
                Method::DeepCompletion => baselines::deep_completion_style(&f, &params.completion)?,
                _ => baselines::cleargrasp_style(&f, &params.completion)?,
            };
            acc.add_image(&pred, &gt, &mask)?;
        }
    }
    let title = format!(
        "ClearGrasp real frames ({}, {} frames, 640x360, GT normals and mask, B = 1): transparent pixels",
        dir.display(),
        ds.ids().len()
    );
    let mut table = Table::depth_table_ii(&title);
    for (m, acc) in methods.iter().zip(&accs) {
        table.push_depth_row(m.name(), acc)?;
    }
    println!("{}", table.to_text());
    if let Some(out) = out {
        write_table(&table, out, "cleargrasp_real")?;
    }
    Ok(())
}

/// Writes `<stem>.json` and `<stem>.md` into `out`, atomically.
fn write_table(table: &Table, out: &Path, stem: &str) -> anyhow::Result<()> {
    a4t_io::atomic::write_bytes(
        &out.join(format!("{stem}.json")),
        table.to_json().as_bytes(),
    )?;
    a4t_io::atomic::write_bytes(
        &out.join(format!("{stem}.md")),
        table.to_markdown().as_bytes(),
    )?;
    Ok(())
}
