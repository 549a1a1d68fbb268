//! Inference time per 640x360 frame of the a4t_nets networks on the default device.
//!
//! `cargo bench -p a4t_nets` (set `A4T_BENCH_ITERS`, default 5, after one warm-up run); the
//! PyTorch side of the comparison is `scripts/bench_torch.py` (same architectures, same
//! libtorch). Prints one line per network: median and minimum wall milliseconds per frame,
//! and CPU milliseconds per frame (all threads).

use std::time::Instant;

use a4t_nets::backbone::{ResNet, ResNetConfig};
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

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iters: usize = std::env::var("A4T_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5)
        .max(1);
    let device = a4t_nets::default_device();
    println!(
        "device {} threads {} iters {iters}",
        a4t_nets::device::device_name(device),
        tch::get_num_threads()
    );
    let image = Tensor::rand([1, 3, 360, 640], (Kind::Float, device));
    let _guard = tch::no_grad_guard();
    let report = |name: &str, (median, min, cpu): (f64, f64, f64)| {
        println!(
            "{name:<36} 1x3x360x640  wall median {median:8.1} ms  min {min:8.1} ms  cpu {cpu:8.1} ms"
        );
    };
    for (name, config) in [
        ("resnet18 features", ResNetConfig::resnet18()),
        ("resnet18_w16 features", ResNetConfig::resnet18_w16()),
        ("resnet50 features", ResNetConfig::resnet50()),
    ] {
        let vs = nn::VarStore::new(device);
        let net = ResNet::new(vs.root(), &config)?;
        report(
            name,
            time_ms(iters, || drop(net.forward_features(&image, false))),
        );
    }
    for (name, config) in [
        ("deeplabv3+ normals small (r18_w16)", DeepLabConfig::small()),
        (
            "deeplabv3+ normals paper (r50 os16)",
            DeepLabConfig::paper(),
        ),
    ] {
        let vs = nn::VarStore::new(device);
        let net = NormalsNet::new(vs.root(), &config)?;
        report(name, time_ms(iters, || drop(net.forward_t(&image, false))));
    }
    // RoIAlign of 512 boxes to 7x7 on a 256-channel stride-16 map of a 640x360 frame.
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
    let (median, min, cpu) = time_ms(iters, || drop(roi_align(&features, &boxes, &params)));
    println!(
        "{:<36} 512 boxes    wall median {median:8.1} ms  min {min:8.1} ms  cpu {cpu:8.1} ms",
        "roi_align 7x7 on 256x23x40"
    );
    Ok(())
}
