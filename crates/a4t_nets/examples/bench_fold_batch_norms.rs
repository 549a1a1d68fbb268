//! What folding the batch norms into the convolutions saves at inference (the predictors do
//! it at load, `a4t_nets::layers::fold_batch_norm`): a folded and an unfolded copy of the
//! shipped architectures, timed alternately in one process so that both see the same
//! machine, at the pipeline's 480x270 network input, 2 threads.
//!
//!   cargo run --release -p a4t_nets --example bench_fold_batch_norms
//!
//! Prints the medians and the median of the paired ratios (folded / unfolded).

use std::time::Instant;

use a4t_nets::backbone::{ResNet, ResNetConfig};
use a4t_nets::seg::deeplab::{DeepLabConfig, DeepLabV3Plus};
use tch::{Device, Kind, Tensor, nn};

const WARM_UP: usize = 5;
const TIMED: usize = 55;

fn seconds(f: impl FnOnce()) -> f64 {
    let start = Instant::now();
    f();
    start.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `unfolded` and `folded` alternately and prints one row.
fn compare(name: &str, unfolded: impl Fn(), folded: impl Fn()) {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..WARM_UP + TIMED {
        let (ta, tb) = (seconds(&unfolded), seconds(&folded));
        if i >= WARM_UP {
            a.push(ta);
            b.push(tb);
        }
    }
    let ratio = median(a.iter().zip(&b).map(|(x, y)| y / x).collect());
    println!(
        "{name:<45} unfolded {:6.2} ms  folded {:6.2} ms  folded / unfolded {ratio:.3}",
        median(a) * 1e3,
        median(b) * 1e3
    );
}

fn main() {
    tch::set_num_threads(2);
    let _no_grad = tch::no_grad_guard();
    let cpu = Device::Cpu;
    let (vs_a, vs_b) = (nn::VarStore::new(cpu), nn::VarStore::new(cpu));
    let deeplab = DeepLabV3Plus::new(vs_a.root(), &DeepLabConfig::small(), 3).unwrap();
    let mut deeplab_folded = DeepLabV3Plus::new(vs_b.root(), &DeepLabConfig::small(), 3).unwrap();
    deeplab_folded.fold_batch_norms();
    // Batch 2: the normals run on the frame and its mirror image together.
    let pair = Tensor::rand([2, 3, 270, 480], (Kind::Float, cpu));
    compare(
        "DeepLabv3+ small, batch 2, 480x270",
        || drop(deeplab.forward_t(&pair, false).unwrap()),
        || drop(deeplab_folded.forward_t(&pair, false).unwrap()),
    );
    let (vs_c, vs_d) = (nn::VarStore::new(cpu), nn::VarStore::new(cpu));
    let resnet = ResNet::new(vs_c.root(), &ResNetConfig::resnet18_w16()).unwrap();
    let mut resnet_folded = ResNet::new(vs_d.root(), &ResNetConfig::resnet18_w16()).unwrap();
    resnet_folded.fold_batch_norms();
    let frame = Tensor::rand([1, 3, 270, 480], (Kind::Float, cpu));
    compare(
        "ResNet-18 w16 features (detectors), 480x270",
        || drop(resnet.forward_features(&frame, false).unwrap()),
        || drop(resnet_folded.forward_features(&frame, false).unwrap()),
    );
}
