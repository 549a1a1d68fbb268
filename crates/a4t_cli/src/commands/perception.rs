//! Where the CLI's perception comes from: the networks (the shipped weights unless
//! `--weights DIR` names others) or the ground truth.

use a4t_pipeline::Perceive;
use std::path::PathBuf;

/// The networks' arguments, shared by every command that runs the pipeline's networks
/// (`run`, `demo`, `eval depth`, `eval manipulation`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct NetworkArgs {
    /// Folder of the checkpoints (normals-, boundaries-, affordance-small.safetensors, and
    /// the region detector affordance-real-small.safetensors if present); the shipped
    /// weights/ by default.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Decide the boundary labels with this occlusion offset (ln of the factor on
    /// P_occlusion; 0 = the argmax) instead of the pipeline's
    /// (`a4t_pipeline::perception::OCCLUSION_LOG_OFFSET`).
    #[arg(long)]
    pub occlusion_offset: Option<f32>,
    /// Decide the detectors' masks with this foreground offset (ln of the factor on the
    /// affordance channels against the background; 0 = the argmax) instead of the
    /// pipeline's (`a4t_pipeline::perception::MASK_FOREGROUND_LOG_OFFSET`).
    #[arg(long)]
    pub mask_offset: Option<f32>,
}

impl NetworkArgs {
    /// Loads the three networks from `--weights` (the shipped `weights/` when absent), the
    /// boundary labels decided with `--occlusion-offset` and the masks with `--mask-offset`
    /// where given (`NetworkPerception::with_occlusion_log_offset`,
    /// `with_mask_foreground_log_offset`; else the pipeline's).
    #[cfg(feature = "nets")]
    pub fn load(&self) -> anyhow::Result<Box<dyn Perceive>> {
        use a4t_pipeline::{NetworkPerception, NetworkWeights};
        let weights = match &self.weights {
            Some(d) => NetworkWeights::in_dir(d),
            None => NetworkWeights::shipped(),
        };
        for (flag, value) in [
            ("--occlusion-offset", self.occlusion_offset),
            ("--mask-offset", self.mask_offset),
        ] {
            if let Some(b) = value
                && !b.is_finite()
            {
                anyhow::bail!("{flag} must be finite; got {b}");
            }
        }
        let t = std::time::Instant::now();
        let mut nets = NetworkPerception::load(&weights)?;
        if let Some(b) = self.occlusion_offset {
            nets = nets.with_occlusion_log_offset(b);
        }
        if let Some(b) = self.mask_offset {
            nets = nets.with_mask_foreground_log_offset(b)?;
        }
        tracing::debug!(seconds = t.elapsed().as_secs_f64(), "networks loaded");
        Ok(Box::new(nets))
    }

    /// Without the `nets` feature there are no networks to load.
    #[cfg(not(feature = "nets"))]
    pub fn load(&self) -> anyhow::Result<Box<dyn Perceive>> {
        anyhow::bail!(super::NO_NETS)
    }
}
