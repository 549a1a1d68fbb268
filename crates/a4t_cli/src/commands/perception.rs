//! Where the CLI's perception comes from: the networks (the shipped weights unless
//! `--weights DIR` names others) or the ground truth.

use a4t_pipeline::Perceive;
use std::path::Path;

/// Loads the three networks from `weights_dir` (the shipped `weights/` when `None`), the
/// boundary labels decided with `occlusion_offset` where given
/// (`NetworkPerception::with_occlusion_log_offset`; else the pipeline's).
#[cfg(feature = "nets")]
pub fn load_networks(
    weights_dir: Option<&Path>,
    occlusion_offset: Option<f32>,
) -> anyhow::Result<Box<dyn Perceive>> {
    use a4t_pipeline::{NetworkPerception, NetworkWeights};
    let weights = match weights_dir {
        Some(d) => NetworkWeights::in_dir(d),
        None => NetworkWeights::shipped(),
    };
    let t = std::time::Instant::now();
    let mut nets = NetworkPerception::load(&weights)?;
    if let Some(b) = occlusion_offset {
        if !b.is_finite() {
            anyhow::bail!("--occlusion-offset must be finite; got {b}");
        }
        nets = nets.with_occlusion_log_offset(b);
    }
    tracing::debug!(seconds = t.elapsed().as_secs_f64(), "networks loaded");
    Ok(Box::new(nets))
}

/// Without the `nets` feature there are no networks to load.
#[cfg(not(feature = "nets"))]
pub fn load_networks(
    _weights_dir: Option<&Path>,
    _occlusion_offset: Option<f32>,
) -> anyhow::Result<Box<dyn Perceive>> {
    anyhow::bail!(super::NO_NETS)
}
