//! `a4t eval normals|boundaries --data DIR --split test --weights CKPT [--out DIR]`: scores
//! a trained network on a split of an `a4t synth` dataset, at the dataset's frame size
//! (the network resizes each frame to its input size and its output back,
//! `a4t_nets::infer`).
//!
//! - Normals: mean and median angle and % of pixels under 11.25°, 22.5°, 30° (DESIGN.md
//!   "Metrics", `a4t_eval::normals`), per image then averaged over images, over every pixel
//!   with a valid ground-truth normal, and separately over the transparent objects
//!   (instance id > 0).
//! - Boundaries: per-class IoU (`a4t_eval::boundary`, pooled over the split) and the mean
//!   over the two boundary classes.
//!
//! - Glass: the IoU of the predicted glass mask with the transparent objects (instance id
//!   > 0), per image then averaged (`a4t_eval::region`).
//!
//! - `--cleargrasp DIR` (normals; glass: the IoU with the transparent mask): ClearGrasp's real frames, per frame and averaged, on the
//!   transparent mask and over every valid pixel (issue #15: how far synthetic training
//!   carries to real glass).
//!
//! The table is printed and, with `--out`, written as `normals.json`/`normals.md` (or
//! `boundaries.*`; `normals_cleargrasp_real.*` for the real frames).

use std::path::PathBuf;

use crate::commands::args::SplitArg;

/// Arguments of `a4t eval normals` and `a4t eval boundaries`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("frames").required(true).multiple(true).args(["data", "cleargrasp"])))]
pub struct Args {
    /// An `a4t synth` dataset folder.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// ClearGrasp's real frames in this folder (real layout, e.g.
    /// ../shared/data/cleargrasp-real-d435), at 640x360 as `a4t eval depth` reads them:
    /// normals only (the frames carry no boundary labels).
    #[arg(long)]
    pub cleargrasp: Option<PathBuf>,
    /// Which split to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// A checkpoint written by `a4t train` (e.g. weights/normals-small.safetensors).
    #[arg(long)]
    pub weights: PathBuf,
    /// Normals: average each prediction with the mirrored image's, mirrored back
    /// (`NormalsPredictor::with_flip_average`; `false`: one pass, half the time).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub flip_average: bool,
    /// Normals: the input scales whose predictions are averaged
    /// (`NormalsPredictor::with_scales`; comma-separated factors of the checkpoint's input size).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub scales: Vec<f64>,
    /// Evaluate at most this many scenes of the split.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Write the table as JSON and Markdown here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[cfg(feature = "nets")]
impl Args {
    /// What a normals table's title adds for `--flip-average` and `--scales`.
    fn inference_note(&self) -> String {
        let mut note = String::new();
        if self.flip_average {
            note.push_str(", flip-averaged");
        }
        if self.scales != [1.0] {
            let scales: Vec<String> = self.scales.iter().map(|s| format!("{s}")).collect();
            note.push_str(&format!(", scales {} averaged", scales.join(", ")));
        }
        note
    }
}

/// Which network is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// The normals network.
    Normals,
    /// The boundary network.
    Boundaries,
    /// The glass (transparent-object mask) network.
    Glass,
}

/// Runs `a4t eval normals` or `a4t eval boundaries`.
#[cfg(feature = "nets")]
pub fn run(which: Which, args: Args) -> anyhow::Result<()> {
    if args.cleargrasp.is_some() && which == Which::Boundaries {
        anyhow::bail!(
            "--cleargrasp: ClearGrasp's real frames carry no boundary labels; real frames are scored for normals (a4t eval normals) and detections (a4t eval affordance)"
        );
    }
    if let Some(data) = &args.data {
        run_synthetic(which, &args, data)?;
    }
    if let Some(dir) = &args.cleargrasp {
        if which == Which::Glass {
            glass_on_cleargrasp(&args.weights, dir, args.out.as_deref())?;
        } else {
            normals_on_cleargrasp(&args, dir)?;
        }
    }
    Ok(())
}

/// The thresholds on P(glass) the glass tables score, one column each (0.5 is the
/// argmax; the network trains with the glass class weighted 3×, which moves its posterior
/// up, so higher thresholds may fit better).
#[cfg(feature = "nets")]
const GLASS_THRESHOLDS: [f32; 4] = [0.5, 0.6, 0.7, 0.8];

#[cfg(feature = "nets")]
fn threshold_columns() -> Vec<a4t_eval::table::Column> {
    GLASS_THRESHOLDS
        .iter()
        .map(|t| a4t_eval::table::Column::new(&format!("IoU, P > {t}"), 3))
        .collect()
}

/// The columns of a boundary IoU table: each class, then the mean of the two boundary
/// classes (`a4t eval boundaries`, `a4t calibrate boundaries`).
#[cfg(feature = "nets")]
pub fn boundary_iou_columns() -> Vec<a4t_eval::table::Column> {
    ["background", "occlusion", "contact", "mean (boundaries)"]
        .iter()
        .map(|n| a4t_eval::table::Column::new(n, 3))
        .collect()
}

/// The glass network on ClearGrasp's real frames: the IoU of its mask with the transparent
/// mask, per frame and averaged.
#[cfg(feature = "nets")]
fn glass_on_cleargrasp(
    weights: &std::path::Path,
    dir: &std::path::Path,
    out: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    use a4t_eval::region::RegionIouAccumulator;
    use a4t_eval::table::Table;
    use a4t_nets::infer::GlassPredictor;

    let frames = super::cleargrasp_frames(dir)?;
    let net = GlassPredictor::load(weights, a4t_nets::default_device())?;
    let mut table = Table::new(
        &format!(
            "Glass on real frames: {} on {} ({} frames at {}); IoU of the glass mask with ClearGrasp's transparent mask",
            weights.display(),
            dir.display(),
            frames.len(),
            a4t_pipeline::frames::CLEARGRASP_FRAME_SIZE
        ),
        "frame",
        &[],
        threshold_columns(),
    );
    let mut accs: Vec<RegionIouAccumulator> = GLASS_THRESHOLDS
        .iter()
        .map(|_| RegionIouAccumulator::new())
        .collect();
    for (id, (frame, truth)) in &frames {
        let Some(mask) = truth.transparent.as_ref() else {
            anyhow::bail!("ClearGrasp frame {id} without a transparent mask");
        };
        let pred = net.predict(&frame.rgb)?;
        let mut row = Vec::new();
        for (acc, &t) in accs.iter_mut().zip(&GLASS_THRESHOLDS) {
            row.push(acc.add_image(&pred.mask_above(t), mask)?);
        }
        table.push_row(id, row)?;
    }
    table.push_row("mean", accs.iter().map(|a| a.mean()).collect())?;
    print!("{table}");
    if let Some(out) = out {
        super::write_table(&table, out, "glass_cleargrasp_real")?;
    }
    Ok(())
}

/// The normals network on ClearGrasp's real frames (module doc).
#[cfg(feature = "nets")]
fn normals_on_cleargrasp(args: &Args, dir: &std::path::Path) -> anyhow::Result<()> {
    use a4t_eval::normals::AngularAccumulator;
    use a4t_eval::table::Table;
    use a4t_nets::infer::NormalsPredictor;
    use anyhow::Context;

    let frames = super::cleargrasp_frames(dir)?;
    let (weights, out) = (&args.weights, args.out.as_deref());
    let net = NormalsPredictor::load(weights, a4t_nets::default_device())?
        .with_flip_average(args.flip_average)
        .with_scales(&args.scales)?;
    let mut table = Table::normals_table(&format!(
        "Surface normals on real frames: {} on {} ({} frames at {}{}, ClearGrasp's normals and transparent mask)",
        weights.display(),
        dir.display(),
        frames.len(),
        a4t_pipeline::frames::CLEARGRASP_FRAME_SIZE,
        args.inference_note()
    ));
    let (mut all, mut glass) = (AngularAccumulator::new(), AngularAccumulator::new());
    for (id, (frame, truth)) in &frames {
        let (Some(gt), Some(mask)) = (truth.normals.as_ref(), truth.transparent.as_ref()) else {
            anyhow::bail!("ClearGrasp frame {id} without normals or transparent mask");
        };
        let pred = net.predict(&frame.rgb, &frame.depth)?;
        for (acc, m, what) in [
            (&mut glass, Some(mask), "transparent"),
            (&mut all, None, "all valid"),
        ] {
            let mut one = AngularAccumulator::new();
            one.add_image(&pred, gt, m)
                .with_context(|| format!("scoring frame {id}"))?;
            table.push_normals_row(&format!("{id}, {what}"), &one)?;
            acc.merge(&one);
        }
    }
    table.push_normals_row("mean, transparent", &glass)?;
    table.push_normals_row("mean, all valid", &all)?;
    print!("{table}");
    if let Some(out) = out {
        super::write_table(&table, out, "normals_cleargrasp_real")?;
    }
    Ok(())
}

/// `a4t eval normals|boundaries --data DIR`.
#[cfg(feature = "nets")]
fn run_synthetic(which: Which, args: &Args, data: &std::path::Path) -> anyhow::Result<()> {
    use a4t_core::labels::Boundary;
    use a4t_eval::boundary::BoundaryIouAccumulator;
    use a4t_eval::normals::AngularAccumulator;
    use a4t_eval::region::RegionIouAccumulator;
    use a4t_eval::table::Table;
    use a4t_nets::infer::{BoundaryPredictor, GlassPredictor, NormalsPredictor};
    use anyhow::Context;
    use indicatif::ProgressBar;
    use std::time::Instant;

    let (ds, split, ids) = crate::commands::args::open_split(data, args.split, args.limit)?;
    let device = a4t_nets::default_device();
    let size = ds.manifest().intrinsics.size();
    let name = match which {
        Which::Normals => "normals",
        Which::Boundaries => "boundaries",
        Which::Glass => "glass",
    };
    let pb = ProgressBar::new(ids.len() as u64);
    let mut seconds = 0.0;
    let table = match which {
        Which::Normals => {
            let net = NormalsPredictor::load(&args.weights, device)?
                .with_flip_average(args.flip_average)
                .with_scales(&args.scales)?;
            let (mut all, mut transparent) = (AngularAccumulator::new(), AngularAccumulator::new());
            for &id in &ids {
                let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
                let t = Instant::now();
                let pred = net.predict(&s.rgb, &s.raw_depth)?;
                seconds += t.elapsed().as_secs_f64();
                all.add_image(&pred, &s.normals, None)?;
                transparent.add_image(&pred, &s.normals, Some(&s.instances))?;
                pb.inc(1);
            }
            let [w, h] = net.model().input_size;
            let mut table = Table::normals_table(&format!(
                "Surface normals: {} on {} ({split:?} split, {} scenes at {size}, network input {w}x{h}{})",
                args.weights.display(),
                data.display(),
                ids.len(),
                args.inference_note()
            ));
            table.push_normals_row("all valid", &all)?;
            table.push_normals_row("transparent objects", &transparent)?;
            table
        }
        Which::Boundaries => {
            let net = BoundaryPredictor::load(&args.weights, device)?;
            let mut acc = BoundaryIouAccumulator::new();
            for &id in &ids {
                let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
                let t = Instant::now();
                let pred = net.predict(&s.rgb, &s.raw_depth)?;
                seconds += t.elapsed().as_secs_f64();
                acc.add_image(&pred.labels, &s.boundary, None)?;
                pb.inc(1);
            }
            let [w, h] = net.model().input_size;
            let offsets = match net.log_offsets() {
                [0.0, 0.0] => String::new(),
                [a, b] => format!(", decided with the checkpoint's offsets ({a}, {b})"),
            };
            let mut table = Table::new(
                &format!(
                    "Boundaries IoU: {} on {} ({split:?} split, {} scenes at {size}, network input {w}x{h}{offsets})",
                    args.weights.display(),
                    data.display(),
                    ids.len()
                ),
                "metric",
                &[],
                boundary_iou_columns(),
            );
            table.push_row(
                "IoU",
                vec![
                    acc.iou(Boundary::Background),
                    acc.iou(Boundary::Occlusion),
                    acc.iou(Boundary::Contact),
                    acc.mean_boundary_iou(),
                ],
            )?;
            table
        }
        Which::Glass => {
            let net = GlassPredictor::load(&args.weights, device)?;
            let mut accs: Vec<RegionIouAccumulator> = GLASS_THRESHOLDS
                .iter()
                .map(|_| RegionIouAccumulator::new())
                .collect();
            for &id in &ids {
                let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
                let t = Instant::now();
                let pred = net.predict(&s.rgb)?;
                seconds += t.elapsed().as_secs_f64();
                for (acc, &t) in accs.iter_mut().zip(&GLASS_THRESHOLDS) {
                    acc.add_image(&pred.mask_above(t), &s.instances)?;
                }
                pb.inc(1);
            }
            let [w, h] = net.model().input_size;
            let mut table = Table::new(
                &format!(
                    "Glass IoU with the transparent objects: {} on {} ({split:?} split, {} scenes at {size}, network input {w}x{h}; per image, averaged)",
                    args.weights.display(),
                    data.display(),
                    ids.len()
                ),
                "metric",
                &[],
                threshold_columns(),
            );
            table.push_row("IoU", accs.iter().map(|a| a.mean()).collect())?;
            table
        }
    };
    pb.finish_and_clear();
    print!("{table}");
    println!(
        "{:.1} ms per frame ({} on {})",
        1e3 * seconds / ids.len() as f64,
        name,
        a4t_nets::device::device_name(device)
    );
    if let Some(out) = &args.out {
        a4t_io::atomic::write_bytes(
            &out.join(format!("{name}.json")),
            table.to_json().as_bytes(),
        )?;
        a4t_io::atomic::write_bytes(
            &out.join(format!("{name}.md")),
            table.to_markdown().as_bytes(),
        )?;
        tracing::info!("wrote {name}.json and {name}.md into {}", out.display());
    }
    Ok(())
}

/// Runs `a4t eval normals|boundaries` in a build without networks: explains why it cannot.
#[cfg(not(feature = "nets"))]
pub fn run(which: Which, args: Args) -> anyhow::Result<()> {
    let _ = (
        which,
        args.data,
        args.cleargrasp,
        args.split,
        args.weights,
        args.limit,
        args.out,
    );
    anyhow::bail!("{}", crate::commands::NO_NETS)
}
