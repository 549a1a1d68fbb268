//! `a4t bench complete`: depth completion time and peak memory, the default (decomposed)
//! solve against the naive full-image solve (one factorisation of every pixel, as
//! depth2depth) measured in the same run. Issue #3's targets: 640x360 ≤ 0.25 s,
//! 1280x720 ≤ 1.5 s and ≤ 500 MB peak.
//!
//! Inputs: the depth2depth-reference fixtures (their exact inputs), upscaled by nearest
//! neighbour for 1280x720 and 1920x1080 (intrinsics scaled), and with the holes grown
//! (observations removed in a dilated transparent mask) for the hole-size series. Each case
//! runs in a child process so that its peak RSS (VmHWM) is its own.

use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, NormalMap};
use a4t_depth::solver::dropin;
use a4t_depth::solver::{
    CompletionInput, CompletionParams, SolveStrategy, SymbolicCache, complete_depth_cached,
};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `a4t bench complete`.
#[derive(clap::Args)]
pub struct Args {
    /// The shared data folder (holds depth2depth-reference/).
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    /// Repeats per case (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Also run the 1920x1080 and large-hole cases.
    #[arg(long)]
    extended: bool,
    /// Ring width (px) of the decomposed solve; default: the library's preset.
    #[arg(long)]
    ring: Option<usize>,
    /// Internal: run one case (`frame:scale:strategy:grow_px`) and print its JSON line.
    #[arg(long, hide = true)]
    child: Option<String>,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(case) = &args.child {
        return run_child(&args.data, case, args.repeats, args.ring);
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "a4t bench complete: median of {} repeats per case, {} CPU(s), load average {}",
        args.repeats,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "{:<34} {:>10} {:>9} {:>8} {:>9} {:>8} {:>8} {:>9} {:>8}",
        "case",
        "unknowns",
        "factored",
        "cold_s",
        "median_s",
        "min_s",
        "peak_MB",
        "naive_s",
        "speedup"
    );
    let f80 = "000000080_640x360";
    let f123 = "000000123_640x360";
    let mut cases: Vec<(String, bool)> = vec![
        ("000000080_256x144:1:decomposed:0".into(), true),
        (format!("{f80}:1:decomposed:0"), true),
        (format!("{f123}:1:decomposed:0"), true),
        (format!("{f80}:2:decomposed:0"), true),
        (format!("{f123}:2:decomposed:0"), true),
    ];
    for grow in [4, 16, 32] {
        cases.push((format!("{f80}:1:decomposed:{grow}"), true));
    }
    if args.extended {
        cases.push((format!("{f80}:3:decomposed:0"), false));
        cases.push((format!("{f80}:1:decomposed:64"), true));
        cases.push((format!("{f80}:2:decomposed:64"), true));
    }
    let exe = std::env::current_exe().context("finding the a4t executable")?;
    for (case, with_naive) in &cases {
        let fast = child(&exe, &args.data, case, args.repeats, args.ring)?;
        let naive = if *with_naive {
            let naive_case = case.replace(":decomposed:", ":full:");
            let reps = if case.contains(":1:") {
                args.repeats
            } else {
                args.repeats.min(3)
            };
            Some(child(&exe, &args.data, &naive_case, reps, None)?)
        } else {
            None
        };
        // Cold against cold: the naive solve is what depth2depth does once per frame.
        let ratio = naive.as_ref().map(|n| n.cold_s / fast.cold_s);
        println!(
            "{:<34} {:>10} {:>9} {:>8.3} {:>9.3} {:>8.3} {:>8.0} {:>9} {:>8}",
            case.replace(":decomposed", ""),
            fast.unknowns,
            fast.factored,
            fast.cold_s,
            fast.median_s,
            fast.min_s,
            fast.peak_mb,
            naive
                .as_ref()
                .map_or("-".into(), |n| format!("{:.3}", n.median_s)),
            ratio.map_or("-".into(), |r| format!("{r:.1}x")),
        );
        if let Some(n) = &naive {
            println!(
                "{:<34} {:>10} {:>9} {:>8.3} {:>9.3} {:>8.3} {:>8.0}   (naive full-image solve)",
                "", n.unknowns, n.factored, n.cold_s, n.median_s, n.min_s, n.peak_mb
            );
        }
    }
    println!(
        "cold_s: first solve (ordering and symbolic analysis included); median_s, min_s: later solves of the same input reusing the symbolic factorisation; speedup = naive cold_s / cold_s"
    );
    println!(
        "case = frame:upscale:grow_px (grow_px: observations removed in the transparent mask dilated by that many px)"
    );
    println!(
        "targets: 640x360 <= 0.25 s; 1280x720 <= 1.5 s and <= 500 MB peak (depth2depth: 5.4 s, 36.6 s / 3.9 GB)"
    );
    process_table(&exe, &args.data, args.repeats)
}

/// depth2depth's published time per frame at 640x360 (ClearGrasp's fixtures, DESIGN.md).
const DEPTH2DEPTH_640X360_S: f64 = 5.4;
/// depth2depth's published time per frame at 1280x720 (DESIGN.md).
const DEPTH2DEPTH_1280X720_S: f64 = 36.6;

/// A fixture's three input files upscaled `scale`× by nearest neighbour (each pixel
/// repeated, as [`load`] upscales in process) into `dir`: the depth and weight PNGs and
/// the normals `.npy`, as ClearGrasp would write them at that resolution.
fn upscaled_inputs(fixture: &Path, scale: usize, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for name in ["input-depth.png", "weight-gtbound.png"] {
        let img = a4t_io::png::read_u16(&fixture.join(name))?;
        let big = ImageSize::new(img.width() * scale, img.height() * scale);
        a4t_io::png::write_u16(&dir.join(name), &img.resize_nearest(big))?;
    }
    let name = "normals-cleargrasp-convention.npy";
    let normals = dropin::read_cleargrasp_normals(&fixture.join(name))?;
    let big = ImageSize::new(normals.width() * scale, normals.height() * scale);
    let normals = normals.resize_nearest(big);
    let arr = a4t_io::npy::NpyArray {
        shape: vec![big.height, big.width, 3],
        data: normals.into_vec(),
    };
    a4t_io::npy::write_f32(&dir.join(name), &arr)?;
    Ok(())
}

/// The drop-in as ClearGrasp runs it, a new process per frame: the lean `depth2depth`
/// executable (built beside this one by `cargo build --release -p a4t_depth2depth`) and
/// `a4t complete depth2depth`; median wall time of `repeats` runs, start-up and I/O included.
fn process_table(exe: &Path, data: &Path, repeats: usize) -> anyhow::Result<()> {
    let lean = exe.with_file_name("depth2depth");
    let mut runners: Vec<(String, Vec<String>)> = Vec::new();
    if lean.is_file() {
        runners.push((
            "depth2depth (lean)".into(),
            vec![lean.display().to_string()],
        ));
    }
    runners.push((
        "a4t complete depth2depth".into(),
        vec![
            exe.display().to_string(),
            "complete".into(),
            "depth2depth".into(),
        ],
    ));
    println!();
    println!(
        "{:<28} {:<20} {:>9} {:>9} {:>14}",
        "per process (ClearGrasp)", "frame", "median_s", "min_s", "vs depth2depth"
    );
    let tmp = std::env::temp_dir().join(format!("a4t-bench-process-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let cases = [
        ("000000080_640x360", 1),
        ("000000123_640x360", 1),
        ("000000080_640x360", 2),
        ("000000123_640x360", 2),
    ];
    for (fixture, scale) in cases {
        let fixture_dir = data.join("depth2depth-reference").join(fixture);
        let (dir, frame, depth2depth_s) = if scale == 1 {
            (fixture_dir, fixture.to_string(), DEPTH2DEPTH_640X360_S)
        } else {
            let frame = fixture.replace("640x360", "1280x720");
            let dir = tmp.join(&frame);
            upscaled_inputs(&fixture_dir, scale, &dir)?;
            (dir, frame, DEPTH2DEPTH_1280X720_S)
        };
        // The fixtures' camera (meta.json: fx = fy = 462.5, principal point at the centre)
        // scaled with the image.
        let num = |v: f64| format!("{}", v * scale as f64);
        let argv: Vec<String> = [
            dir.join("input-depth.png").display().to_string(),
            tmp.join("out.png").display().to_string(),
        ]
        .into_iter()
        .chain([
            "-xres".into(),
            num(640.0),
            "-yres".into(),
            num(360.0),
            "-fx".into(),
            num(462.5),
            "-fy".into(),
            num(462.5),
            "-cx".into(),
            num(320.0),
            "-cy".into(),
            num(180.0),
        ])
        .chain(
            [
                "-inertia_weight",
                "1000",
                "-smoothness_weight",
                "0.001",
                "-tangent_weight",
                "1",
            ]
            .map(String::from),
        )
        .chain([
            "-input_normals".into(),
            dir.join("normals-cleargrasp-convention.npy")
                .display()
                .to_string(),
            "-input_tangent_weight".into(),
            dir.join("weight-gtbound.png").display().to_string(),
        ])
        .collect();
        for (name, prefix) in &runners {
            let mut times = Vec::with_capacity(repeats);
            for _ in 0..repeats.max(1) {
                let t0 = Instant::now();
                let out = std::process::Command::new(&prefix[0])
                    .args(&prefix[1..])
                    .arg("--exit-zero")
                    .args(&argv)
                    .env("A4T_LOG", "error")
                    .output()
                    .with_context(|| format!("running {}", prefix[0]))?;
                times.push(t0.elapsed().as_secs_f64());
                if !out.status.success() {
                    bail!(
                        "{name} on {frame}: {}",
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                }
            }
            times.sort_by(f64::total_cmp);
            let median = times[times.len() / 2];
            println!(
                "{:<28} {:<20} {:>9.3} {:>9.3} {:>13.1}x",
                name,
                frame,
                median,
                times[0],
                depth2depth_s / median
            );
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    if !lean.is_file() {
        println!(
            "(the lean depth2depth executable is not built beside {}: cargo build --release -p a4t_depth2depth)",
            exe.display()
        );
    }
    println!(
        "per process: wall time of one run as ClearGrasp starts it (start-up, reading, solve, writing); 1280x720: the fixtures upscaled 2x (nearest); vs depth2depth = {DEPTH2DEPTH_640X360_S} s (640x360) or {DEPTH2DEPTH_1280X720_S} s (1280x720) / median"
    );
    Ok(())
}

struct ChildResult {
    unknowns: usize,
    factored: usize,
    median_s: f64,
    min_s: f64,
    cold_s: f64,
    peak_mb: f64,
}

fn child(
    exe: &Path,
    data: &Path,
    case: &str,
    repeats: usize,
    ring: Option<usize>,
) -> anyhow::Result<ChildResult> {
    let mut cmd = std::process::Command::new(exe);
    cmd.args([
        "bench",
        "complete",
        "--repeats",
        &repeats.to_string(),
        "--data",
    ])
    .arg(data)
    .args(["--child", case]);
    if let Some(r) = ring {
        cmd.args(["--ring", &r.to_string()]);
    }
    let out = cmd
        .output()
        .with_context(|| format!("running case {case}"))?;
    if !out.status.success() {
        bail!(
            "case {case} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    let v: serde_json::Value =
        serde_json::from_str(line).with_context(|| format!("case {case}: bad output {line}"))?;
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    Ok(ChildResult {
        unknowns: f("unknowns") as usize,
        factored: f("factored") as usize,
        median_s: f("median_s"),
        min_s: f("min_s"),
        cold_s: f("cold_s"),
        peak_mb: f("peak_mb"),
    })
}

/// One fixture's inputs, optionally upscaled and with grown holes.
struct Inputs {
    k: Intrinsics,
    depth: DepthMap,
    normals: NormalMap,
    weight: Image<f32, 1>,
}

fn load(data: &Path, frame: &str, scale: usize, grow_px: usize) -> anyhow::Result<Inputs> {
    let dir = data.join("depth2depth-reference").join(frame);
    let mut depth = a4t_io::png::read_depth_u16(&dir.join("input-depth.png"), 4000.0)?;
    let size = depth.size();
    let meta: serde_json::Value =
        a4t_io::atomic::read_json(&data.join("depth2depth-reference").join("meta.json"))?;
    let m = &meta[frame];
    let g = |key: &str| m[key].as_f64().context("meta.json field");
    let k = dropin::intrinsics_from_depth2depth(size, g("fx")?, g("fy")?, g("cx")?, g("cy")?)?;
    let normals = dropin::normals_from_cleargrasp(dropin::read_cleargrasp_normals(
        &dir.join("normals-cleargrasp-convention.npy"),
    )?);
    let weight =
        a4t_io::png::read_u16(&dir.join("weight-gtbound.png"))?.map(|v| [v[0] as f32 / 1000.0]);
    if grow_px > 0 {
        let mask = a4t_io::png::read_labels(&dir.join("mask.png"))?;
        let (w, h) = (size.width, size.height);
        // Chebyshev dilation by grow_px (separable max filter).
        let mut rows = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let (x0, x1) = (x.saturating_sub(grow_px), (x + grow_px).min(w - 1));
                rows[y * w + x] = (x0..=x1).any(|xx| mask.get(y, xx) != 0);
            }
        }
        for y in 0..h {
            let (y0, y1) = (y.saturating_sub(grow_px), (y + grow_px).min(h - 1));
            for x in 0..w {
                if (y0..=y1).any(|yy| rows[yy * w + x]) {
                    depth.set(y, x, 0.0);
                }
            }
        }
    }
    if scale == 1 {
        return Ok(Inputs {
            k,
            depth,
            normals,
            weight,
        });
    }
    let big = ImageSize::new(size.width * scale, size.height * scale);
    Ok(Inputs {
        k: k.scaled_to(big),
        depth: depth.resize_nearest(big),
        normals: normals.resize_nearest(big),
        weight: weight.resize_nearest(big),
    })
}

fn run_child(data: &Path, case: &str, repeats: usize, ring: Option<usize>) -> anyhow::Result<()> {
    let parts: Vec<&str> = case.split(':').collect();
    let [frame, scale, strategy, grow] = parts.as_slice() else {
        bail!("case must be frame:scale:strategy:grow_px, got {case}");
    };
    let scale: usize = scale.parse().context("scale")?;
    let grow: usize = grow.parse().context("grow_px")?;
    let strategy = match *strategy {
        "full" => SolveStrategy::FullImage,
        "decomposed" => match (ring, SolveStrategy::DECOMPOSED) {
            (
                Some(r),
                SolveStrategy::Decomposed {
                    max_sweeps,
                    tolerance_m,
                    ..
                },
            ) => SolveStrategy::Decomposed {
                ring_px: r,
                max_sweeps,
                tolerance_m,
            },
            (_, s) => s,
        },
        other => bail!("unknown strategy {other}"),
    };
    let inp = load(data, frame, scale, grow)?;
    let params = CompletionParams {
        strategy,
        ..CompletionParams::CLEARGRASP
    };
    let input = CompletionInput {
        intrinsics: &inp.k,
        observed_depth: &inp.depth,
        normals: &inp.normals,
        boundary_weight: Some(&inp.weight),
        solve_mask: None,
    };
    // The first run is cold; the others reuse the symbolic factorisation (same pattern).
    let cache = SymbolicCache::new();
    let mut times = Vec::new();
    let mut cold_s = f64::NAN;
    let mut info = None;
    for r in 0..repeats.max(1) + 1 {
        let t = Instant::now();
        let (_, i) = complete_depth_cached(&input, &params, Some(&cache))?;
        let s = t.elapsed().as_secs_f64();
        if r == 0 {
            cold_s = s;
        } else {
            times.push(s);
        }
        info = Some(i);
    }
    times.sort_by(f64::total_cmp);
    let info = info.context("no run")?;
    let peak_kb = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .unwrap_or(f64::NAN);
    let line = serde_json::json!({
        "case": case,
        "unknowns": info.unknowns,
        "factored": info.factored_unknowns,
        "factor_nonzeros": info.factor_nonzeros,
        "median_s": times[times.len() / 2],
        "min_s": times[0],
        "cold_s": cold_s,
        "peak_mb": peak_kb / 1024.0,
        "timings": info.timings,
        "sweeps": info.sweeps,
        "cg_iterations": info.cg_iterations,
    });
    eprintln!("{case}: {:?}", info.timings);
    println!("{line}");
    Ok(())
}
