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
//! The table is printed and, with `--out`, written as `normals.json`/`normals.md` (or
//! `boundaries.*`).

use std::path::PathBuf;

use crate::commands::args::SplitArg;

/// Arguments of `a4t eval normals` and `a4t eval boundaries`.
#[derive(clap::Args)]
pub struct Args {
    /// An `a4t synth` dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// Which split to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// A checkpoint written by `a4t train` (e.g. weights/normals-small.safetensors).
    #[arg(long)]
    pub weights: PathBuf,
    /// Evaluate at most this many scenes of the split.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Write the table as JSON and Markdown here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Which network is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// The normals network.
    Normals,
    /// The boundary network.
    Boundaries,
}

/// Runs `a4t eval normals` or `a4t eval boundaries`.
#[cfg(feature = "nets")]
pub fn run(which: Which, args: Args) -> anyhow::Result<()> {
    use a4t_core::labels::Boundary;
    use a4t_eval::boundary::BoundaryIouAccumulator;
    use a4t_eval::normals::AngularAccumulator;
    use a4t_eval::table::{Column, Table};
    use a4t_nets::infer::{BoundaryPredictor, NormalsPredictor};
    use anyhow::Context;
    use indicatif::ProgressBar;
    use std::time::Instant;

    let (ds, split, ids) = crate::commands::args::open_split(&args.data, args.split, args.limit)?;
    let device = a4t_nets::default_device();
    let size = ds.manifest().intrinsics.size();
    let name = match which {
        Which::Normals => "normals",
        Which::Boundaries => "boundaries",
    };
    let pb = ProgressBar::new(ids.len() as u64);
    let mut seconds = 0.0;
    let table = match which {
        Which::Normals => {
            let net = NormalsPredictor::load(&args.weights, device)?;
            let (mut all, mut transparent) = (AngularAccumulator::new(), AngularAccumulator::new());
            for &id in &ids {
                let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
                let t = Instant::now();
                let pred = net.predict(&s.rgb)?;
                seconds += t.elapsed().as_secs_f64();
                all.add_image(&pred, &s.normals, None)?;
                transparent.add_image(&pred, &s.normals, Some(&s.instances))?;
                pb.inc(1);
            }
            let [w, h] = net.config().model.input_size;
            let mut table = Table::new(
                &format!(
                    "Surface normals: {} on {} ({split:?} split, {} scenes at {size}, network input {w}x{h})",
                    args.weights.display(),
                    args.data.display(),
                    ids.len()
                ),
                "pixels",
                &[],
                vec![
                    Column::new("mean °", 2),
                    Column::new("median °", 2),
                    Column::new("< 11.25° %", 1),
                    Column::new("< 22.5° %", 1),
                    Column::new("< 30° %", 1),
                ],
            );
            for (row, acc) in [("all valid", &all), ("transparent objects", &transparent)] {
                let values = match acc.mean() {
                    Some(m) => m.values().map(Some).to_vec(),
                    None => vec![None; 5],
                };
                table.push_row(row, values)?;
            }
            table
        }
        Which::Boundaries => {
            let net = BoundaryPredictor::load(&args.weights, device)?;
            let mut acc = BoundaryIouAccumulator::new();
            for &id in &ids {
                let s = ds.load(id).with_context(|| format!("loading scene {id}"))?;
                let t = Instant::now();
                let pred = net.predict(&s.rgb)?;
                seconds += t.elapsed().as_secs_f64();
                acc.add_image(&pred.labels, &s.boundary, None)?;
                pb.inc(1);
            }
            let [w, h] = net.config().model.input_size;
            let mut table = Table::new(
                &format!(
                    "Boundaries IoU: {} on {} ({split:?} split, {} scenes at {size}, network input {w}x{h})",
                    args.weights.display(),
                    args.data.display(),
                    ids.len()
                ),
                "metric",
                &[],
                ["background", "occlusion", "contact", "mean (boundaries)"]
                    .iter()
                    .map(|n| Column::new(n, 3))
                    .collect(),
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
        args.split,
        args.weights,
        args.limit,
        args.out,
    );
    anyhow::bail!("{}", crate::commands::NO_NETS)
}
