//! The trainable tasks: one [`crate::train::Task`] per network.

pub mod affordance;
pub mod boundaries;
pub mod glass;
pub mod normals;

pub use affordance::AffordanceTask;
pub use boundaries::BoundariesTask;
pub use glass::GlassTask;
pub use normals::NormalsTask;

use tch::{Device, Tensor};

use crate::train::data::{Batch, SampleCache};
use crate::train::error::TrainResult;

/// The validation pass of the DeepLabv3+ tasks: runs `forward` over the split's batches
/// without gradients, hands each batch and its output to `visit` (which scores them and
/// returns the batch's mean loss) and returns the split's mean loss per image.
fn validation_pass(
    data: &SampleCache,
    batch_size: usize,
    device: Device,
    forward: impl Fn(&Tensor) -> crate::error::Result<Tensor>,
    mut visit: impl FnMut(&Batch, &Tensor) -> TrainResult<f64>,
) -> TrainResult<f64> {
    let (mut loss_sum, mut count) = (0.0, 0usize);
    for batch in data.plain_batches(batch_size, device) {
        let out = tch::no_grad(|| forward(&batch.images))?;
        let n = out.size()[0] as usize;
        loss_sum += visit(&batch, &out)? * n as f64;
        count += n;
    }
    Ok(loss_sum / count.max(1) as f64)
}

/// A validation's `(name, value)` metrics, in the order of `names`.
fn named_metrics<const N: usize>(
    names: &[&str; N],
    values: [Option<f64>; N],
) -> Vec<(String, Option<f64>)> {
    names
        .iter()
        .zip(values)
        .map(|(n, v)| (n.to_string(), v))
        .collect()
}
