//! What the predictors' preparation for inference saves (`a4t_nets::infer`): batch norms
//! folded into the convolutions (`a4t_nets::layers::fold_batch_norm`), then the weights and
//! the input stored channels-last (`a4t_nets::layers::to_channels_last`). Three copies of
//! the shipped architectures with the same weights — as trained, folded, folded and
//! channels-last — timed round-robin in one process so that all see the same machine, at
//! the pipeline's 480x270 network input, 2 threads.
//!
//!   cargo run --release -p a4t_nets --example bench_fold_batch_norms
//!
//! Prints the medians and the medians of the paired ratios to the copy as trained.

use std::time::Instant;

use a4t_nets::backbone::{ResNet, ResNetConfig};
use a4t_nets::layers::{store_channels_last, to_channels_last};
use a4t_nets::seg::deeplab::{DeepLabConfig, DeepLabV3Plus};
use tch::{Device, Kind, Tensor, nn};

const WARM_UP: usize = 5;
const TIMED: usize = 55;

fn seconds(f: &dyn Fn()) -> f64 {
    let start = Instant::now();
    f();
    start.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times the three variants round-robin and prints one row.
fn compare(name: &str, variants: [&dyn Fn(); 3]) {
    let mut times = [Vec::new(), Vec::new(), Vec::new()];
    for i in 0..WARM_UP + TIMED {
        for (t, f) in times.iter_mut().zip(variants) {
            let s = seconds(f);
            if i >= WARM_UP {
                t.push(s);
            }
        }
    }
    let ratio = |k: usize| median(times[0].iter().zip(&times[k]).map(|(a, b)| b / a).collect());
    let ms = |k: usize| median(times[k].clone()) * 1e3;
    println!(
        "{name:<45} as trained {:6.2} ms  folded {:6.2} ms ({:.3})  + channels-last {:6.2} ms ({:.3})",
        ms(0),
        ms(1),
        ratio(1),
        ms(2),
        ratio(2)
    );
}

/// Three copies of one network with the same (random) weights: as trained, folded, and
/// channels-last then folded (as the predictors load); the var stores hold the weights.
fn three_copies<T>(
    build: impl Fn(nn::Path) -> T,
    fold: impl Fn(&mut T),
) -> ([nn::VarStore; 3], [T; 3]) {
    let mut vs = [0; 3].map(|_| nn::VarStore::new(Device::Cpu));
    let mut nets = [0, 1, 2].map(|k| build(vs[k].root()));
    let (first, rest) = vs.split_at_mut(1);
    for v in rest {
        v.copy(&first[0]).unwrap();
    }
    store_channels_last(&vs[2]);
    fold(&mut nets[1]);
    fold(&mut nets[2]);
    (vs, nets)
}

fn main() {
    tch::set_num_threads(2);
    let _no_grad = tch::no_grad_guard();
    let cpu = Device::Cpu;
    let (_vs, nets) = three_copies(
        |p| DeepLabV3Plus::new(p, &DeepLabConfig::small(), 3).unwrap(),
        DeepLabV3Plus::fold_batch_norms,
    );
    // Batch 2: the normals run on the frame and its mirror image together.
    let pair = Tensor::rand([2, 3, 270, 480], (Kind::Float, cpu));
    let pair_cl = to_channels_last(&pair);
    compare(
        "DeepLabv3+ small, batch 2, 480x270",
        [
            &|| drop(nets[0].forward_t(&pair, false).unwrap()),
            &|| drop(nets[1].forward_t(&pair, false).unwrap()),
            &|| drop(nets[2].forward_t(&pair_cl, false).unwrap()),
        ],
    );
    let (_vs, nets) = three_copies(
        |p| ResNet::new(p, &ResNetConfig::resnet18_w16()).unwrap(),
        ResNet::fold_batch_norms,
    );
    let frame = Tensor::rand([1, 3, 270, 480], (Kind::Float, cpu));
    let frame_cl = to_channels_last(&frame);
    compare(
        "ResNet-18 w16 features (detectors), 480x270",
        [
            &|| drop(nets[0].forward_features(&frame, false).unwrap()),
            &|| drop(nets[1].forward_features(&frame, false).unwrap()),
            &|| drop(nets[2].forward_features(&frame_cl, false).unwrap()),
        ],
    );
}
