//! Inference time per 640x360 frame of the a4t_nets networks on the default device.
//!
//! `cargo bench -p a4t_nets` (set `A4T_BENCH_ITERS`, default 5, after one warm-up run); the
//! PyTorch side of the comparison is `scripts/bench_torch.py` (same architectures, same
//! libtorch), and `scripts/bench-nets.sh` at the repository root runs both alternately and
//! prints the table of issue #4, §8. Prints one line per network: median and minimum wall
//! milliseconds per frame, and CPU milliseconds per frame (all threads).
//!
//! Environment:
//! - `A4T_BENCH_ITERS`: timed calls per network (default 5).
//! - `A4T_BENCH_ONLY`: comma-separated substrings; only networks whose name contains one run.
//! - `A4T_BENCH_SKIP`: comma-separated substrings; networks whose name contains one are
//!   skipped (the paper detector takes many seconds per frame).
//! - `A4T_BENCH_LAYOUT`: a folder; each network's variables are written there as
//!   `<slug>.txt` (`name shape` lines, sorted), which `bench_torch.py` compares with the
//!   state dict of its PyTorch model, to check that both sides time the same architecture;
//!   for the two small networks that `bench_torch.py` builds by hand (resnet18_w16 and
//!   DeepLabv3+ small) also `<slug>.safetensors` with the weights, the frame and the Rust
//!   outputs, which `bench_torch.py` loads into its model and compares with its own outputs.

use std::io::Write;
use std::time::Instant;

use a4t_nets::backbone::{ResNet, ResNetConfig};
use a4t_nets::det::{AffordanceNet, AffordanceNetConfig};
use a4t_nets::roi_align::{RoiAlignParams, roi_align};
use a4t_nets::seg::{DeepLabConfig, NormalsNet};
use tch::{Kind, Tensor, nn};

/// CPU seconds (user + system, all threads) of this process so far, from `/proc/self/stat`
/// (clock ticks of 10 ms); `None` off Linux. On a loaded machine this is steadier than wall
/// time, and it is what `scripts/bench_torch.py` reports too (`time.process_time`).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Median and minimum wall milliseconds, and mean CPU milliseconds, per call after a warm-up.
fn time_ms(iters: usize, mut f: impl FnMut()) -> (f64, f64, f64) {
    f(); // warm-up
    let cpu0 = cpu_seconds();
    let mut times: Vec<f64> = (0..iters)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let cpu = match (cpu0, cpu_seconds()) {
        (Some(a), Some(b)) => (b - a) * 1e3 / iters as f64,
        _ => f64::NAN,
    };
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[0], cpu)
}

/// The benchmark's settings from the environment.
struct Bench {
    iters: usize,
    only: Vec<String>,
    skip: Vec<String>,
    layout: Option<std::path::PathBuf>,
}

impl Bench {
    fn from_env() -> Self {
        let iters = std::env::var("A4T_BENCH_ITERS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(5usize)
            .max(1);
        let list = |var: &str| -> Vec<String> {
            std::env::var(var)
                .unwrap_or_default()
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect()
        };
        let layout = std::env::var_os("A4T_BENCH_LAYOUT").map(std::path::PathBuf::from);
        Self {
            iters,
            only: list("A4T_BENCH_ONLY"),
            skip: list("A4T_BENCH_SKIP"),
            layout,
        }
    }

    fn wants(&self, name: &str) -> bool {
        (self.only.is_empty() || self.only.iter().any(|s| name.contains(s.as_str())))
            && !self.skip.iter().any(|s| name.contains(s.as_str()))
    }

    /// Writes the variables of `vs` as `<slug>.txt` under the layout folder, if one is set.
    fn write_layout(&self, slug: &str, vs: &nn::VarStore) -> std::io::Result<()> {
        let Some(dir) = &self.layout else {
            return Ok(());
        };
        std::fs::create_dir_all(dir)?;
        let mut vars: Vec<(String, Vec<i64>)> = vs
            .variables()
            .into_iter()
            .map(|(name, t)| (name, t.size()))
            .collect();
        vars.sort();
        let mut file = std::fs::File::create(dir.join(format!("{slug}.txt")))?;
        for (name, shape) in vars {
            let dims: Vec<String> = shape.iter().map(i64::to_string).collect();
            writeln!(file, "{name} {}", dims.join(","))?;
        }
        Ok(())
    }

    /// With a layout folder: the variables of `vs`, the frame and `outputs` as
    /// `<slug>.safetensors`, for `bench_torch.py`'s numerical check.
    fn write_reference(
        &self,
        slug: &str,
        vs: &nn::VarStore,
        image: &Tensor,
        outputs: &[(&str, &Tensor)],
    ) -> Result<(), tch::TchError> {
        let Some(dir) = &self.layout else {
            return Ok(());
        };
        let mut tensors: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        tensors.push(("__image__".into(), image.shallow_clone()));
        for (name, t) in outputs {
            tensors.push((format!("__output__.{name}"), t.shallow_clone()));
        }
        Tensor::write_safetensors(&tensors, dir.join(format!("{slug}.safetensors")))
    }

    fn report(&self, name: &str, input: &str, (median, min, cpu): (f64, f64, f64)) {
        println!(
            "{name:<36} {input:<12} wall median {median:8.1} ms  min {min:8.1} ms  cpu {cpu:8.1} ms"
        );
    }
}

/// File name of a network's layout: its name up to the first space or bracket.
fn slug(name: &str) -> String {
    name.split([' ', '('])
        .filter(|s| !s.is_empty() && *s != "features")
        .take(3)
        .collect::<Vec<_>>()
        .join("_")
        .replace('+', "p")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let bench = Bench::from_env();
    let iters = bench.iters;
    let device = a4t_nets::default_device();
    println!(
        "device {} threads {} iters {iters}",
        a4t_nets::device::device_name(device),
        tch::get_num_threads()
    );
    let image = Tensor::rand([1, 3, 360, 640], (Kind::Float, device));
    let frame = "1x3x360x640";
    let _guard = tch::no_grad_guard();
    for (name, config) in [
        ("resnet18 features", ResNetConfig::resnet18()),
        ("resnet18_w16 features", ResNetConfig::resnet18_w16()),
        ("resnet50 features", ResNetConfig::resnet50()),
    ] {
        if !bench.wants(name) {
            continue;
        }
        let vs = nn::VarStore::new(device);
        let net = ResNet::new(vs.root(), &config)?;
        bench.write_layout(&slug(name), &vs)?;
        if config == ResNetConfig::resnet18_w16() {
            let f = net.forward_features(&image, false)?;
            let outputs = [("c2", &f.c2), ("c3", &f.c3), ("c4", &f.c4), ("c5", &f.c5)];
            bench.write_reference(&slug(name), &vs, &image, &outputs)?;
        }
        let time = time_ms(iters, || drop(net.forward_features(&image, false)));
        bench.report(name, frame, time);
    }
    for (name, config) in [
        ("deeplabv3+ normals small (r18_w16)", DeepLabConfig::small()),
        (
            "deeplabv3+ normals paper (r50 os16)",
            DeepLabConfig::paper(),
        ),
    ] {
        if !bench.wants(name) {
            continue;
        }
        let vs = nn::VarStore::new(device);
        let net = NormalsNet::new(vs.root(), &config)?;
        bench.write_layout(&slug(name), &vs)?;
        if config == DeepLabConfig::small() {
            // The logits: the L2 normalisation magnifies rounding-level differences at
            // pixels whose logits are near zero (once seen: 3e-4 on a unit normal, in one
            // PyTorch run out of several that matched bit for bit).
            let logits = net.deeplab().forward_t(&image, false)?;
            bench.write_reference(&slug(name), &vs, &image, &[("logits", &logits)])?;
        }
        let time = time_ms(iters, || drop(net.forward_t(&image, false)));
        bench.report(name, frame, time);
    }
    // The whole detector (backbone, RPN, proposal selection, RoIAlign, heads, per-class NMS,
    // masks pasted into the frame), random weights; Rust only (no PyTorch twin).
    for (name, config) in [
        ("affordancenet small detect", AffordanceNetConfig::small()),
        ("affordancenet paper detect", AffordanceNetConfig::paper()),
    ] {
        if !bench.wants(name) {
            continue;
        }
        tch::manual_seed(0);
        let vs = nn::VarStore::new(device);
        let net = AffordanceNet::new(vs.root(), &config)?;
        let mut detections = net.detect(&image)?.len(); // errors surface here
        let time = time_ms(iters, || {
            detections = net.detect(&image).map_or(0, |d| d.len());
        });
        bench.report(name, frame, time);
        println!("  ({detections} detections with random weights; Rust only)");
    }
    // RoIAlign of 512 boxes to 7x7 on a 256-channel stride-16 map of a 640x360 frame.
    let name = "roi_align 7x7 on 256x23x40";
    if bench.wants(name) {
        let features = Tensor::rand([1, 256, 23, 40], (Kind::Float, device));
        let xy = Tensor::rand([512, 2], (Kind::Float, device)) * 500.0;
        let wh = Tensor::rand([512, 2], (Kind::Float, device)) * 200.0 + 8.0;
        let boxes = Tensor::cat(
            &[
                Tensor::zeros([512, 1], (Kind::Float, device)),
                xy.shallow_clone(),
                xy + wh,
            ],
            1,
        );
        let params = RoiAlignParams::new([7, 7], 1.0 / 16.0);
        let time = time_ms(iters, || drop(roi_align(&features, &boxes, &params)));
        bench.report(name, "512 boxes", time);
    }
    Ok(())
}
