//! Oracle perception: the ground truth of a frame used as if the networks had said it, so
//! that each later stage can be measured alone.

use super::{BoundaryEvidence, Objects, Perceive};
use crate::PipelineError;
use a4t_core::{DepthMap, LabelMap, NormalMap, RgbdFrame};
use a4t_depth::evidence::boundary_weight_from_labels;
use a4t_io::dataset::SceneSample;

/// What is known to be true about a frame (each part optional: a real ClearGrasp frame
/// has depth, normals and a transparent mask, but no instances or affordances).
#[derive(Debug, Clone, Default)]
pub struct GroundTruth {
    /// True depth, metres, 0 = none.
    pub depth: Option<DepthMap>,
    /// True normals, OpenCV convention, (0,0,0) = none.
    pub normals: Option<NormalMap>,
    /// Instance ids.
    pub instances: Option<LabelMap>,
    /// Affordance ids.
    pub affordance: Option<LabelMap>,
    /// Boundary ids.
    pub boundary: Option<LabelMap>,
    /// Non-zero = transparent (when there are no instance labels).
    pub transparent: Option<LabelMap>,
}

impl GroundTruth {
    /// The ground truth of an `a4t synth` scene.
    pub fn from_scene(sample: &SceneSample) -> Self {
        Self {
            depth: Some(sample.gt_depth.clone()),
            normals: Some(sample.normals.clone()),
            instances: Some(sample.instances.clone()),
            affordance: Some(sample.affordance.clone()),
            boundary: Some(sample.boundary.clone()),
            transparent: None,
        }
    }

    /// The evaluated pixels' labels: the affordance ids on the instances, background
    /// elsewhere; without affordances, 255 on the transparent mask (only the "all" region
    /// is then scored).
    pub fn evaluation_labels(&self) -> Option<LabelMap> {
        match (&self.instances, &self.affordance, &self.transparent) {
            (Some(inst), Some(aff), _) => {
                let mut l = aff.clone();
                for (v, &k) in l.as_mut_slice().iter_mut().zip(inst.as_slice()) {
                    if k == 0 {
                        *v = 0;
                    }
                }
                Some(l)
            }
            (Some(m), None, _) | (None, _, Some(m)) => {
                Some(m.map(|k| [if k[0] != 0 { 255 } else { 0 }]))
            }
            _ => None,
        }
    }
}

/// Reads every part of perception from the frame's [`GroundTruth`]; B_p from the true
/// boundary labels ([`boundary_weight_from_labels`], as `a4t eval depth --inputs oracle`).
#[derive(Debug, Clone, Copy, Default)]
pub struct OraclePerception;

impl OraclePerception {
    /// Its [`Perceive::name`], which [`super::PerceptionSources`] records per part.
    pub const NAME: &'static str = "oracle";
}

fn need<'a, T>(part: Option<&'a T>, what: &'static str) -> Result<&'a T, PipelineError> {
    part.ok_or(PipelineError::MissingTruth { what })
}

impl Perceive for OraclePerception {
    fn name(&self) -> &str {
        Self::NAME
    }

    fn normals(
        &self,
        _frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<NormalMap, PipelineError> {
        Ok(need(truth.and_then(|t| t.normals.as_ref()), "normals")?.clone())
    }

    fn boundaries(
        &self,
        _frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<BoundaryEvidence, PipelineError> {
        let labels = need(truth.and_then(|t| t.boundary.as_ref()), "boundary labels")?;
        Ok(BoundaryEvidence {
            weight: boundary_weight_from_labels(labels),
            labels: labels.clone(),
        })
    }

    fn objects(
        &self,
        _frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<Objects, PipelineError> {
        let inst = need(truth.and_then(|t| t.instances.as_ref()), "instance labels")?;
        let aff = need(
            truth.and_then(|t| t.affordance.as_ref()),
            "affordance labels",
        )?;
        Ok(Objects::from_labels(inst.clone(), aff.clone()))
    }
}
