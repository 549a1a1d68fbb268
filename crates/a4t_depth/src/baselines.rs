//! The baselines of the paper's Table II, in the same code as a4t's method so that they
//! see exactly the same inputs and solver.
//!
//! - [`raw_depth`]: the sensor's depth as it is (invalid → 0).
//! - [`deep_completion_style`]: Zhang & Funkhouser, "Deep Depth Completion of a Single
//!   RGB-D Image" (CVPR 2018): one global optimisation over the whole image that keeps
//!   every raw depth value, the transparent ones included, as an observation.
//! - [`cleargrasp_style`]: Sajjan et al., "ClearGrasp" (ICRA 2020): the transparent
//!   pixels' depth is removed, then one global optimisation over the whole image, with
//!   B = (1 − P_occlusion)³ from the occlusion boundaries.
//!
//! All of them use the depth2depth energy of [`crate::solver`] with the same weights; the
//! multi-step reconstruction falls back to [`cleargrasp_style`] per object.
//! [`crate::method::Method`] names all four for callers.

use crate::DepthError;
use crate::evidence::SceneEvidence;
use crate::solver::{CompletionInput, CompletionParams, complete_depth};
use a4t_core::{DepthMap, Image, Intrinsics, LabelMap, NormalMap};

/// The inputs the one-step baselines need: no affordances.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// The camera.
    pub intrinsics: &'a Intrinsics,
    /// Raw sensor depth, metres; 0 or non-finite = missing.
    pub raw_depth: &'a DepthMap,
    /// Non-zero = transparent pixel (its raw depth is unreliable).
    pub transparent: &'a LabelMap,
    /// Normals, a4t (OpenCV) convention.
    pub normals: &'a NormalMap,
    /// B_p; `None` = 1 everywhere.
    pub boundary_weight: Option<&'a Image<f32, 1>>,
}

impl<'a> From<&SceneEvidence<'a>> for FrameInput<'a> {
    /// The scene's raw depth, its instances as the transparent mask, normals and B.
    fn from(s: &SceneEvidence<'a>) -> Self {
        Self {
            intrinsics: s.intrinsics,
            raw_depth: s.raw_depth,
            transparent: s.instances,
            normals: s.normals,
            boundary_weight: s.boundary_weight,
        }
    }
}

impl FrameInput<'_> {
    /// The raw depth with non-finite and negative values set to 0.
    fn raw(&self) -> DepthMap {
        self.raw_depth.sanitized()
    }

    /// The raw depth with the transparent pixels removed.
    fn opaque(&self) -> Result<DepthMap, DepthError> {
        let mut d = self.raw();
        a4t_core::SizeMismatch::check("transparent mask", d.size(), self.transparent.size())?;
        for (v, &m) in d.as_mut_slice().iter_mut().zip(self.transparent.as_slice()) {
            if m != 0 {
                *v = 0.0;
            }
        }
        Ok(d)
    }
}

fn whole_image(
    f: &FrameInput<'_>,
    obs: &DepthMap,
    params: &CompletionParams,
) -> Result<DepthMap, DepthError> {
    let input = CompletionInput {
        intrinsics: f.intrinsics,
        observed_depth: obs,
        normals: f.normals,
        boundary_weight: f.boundary_weight,
        solve_mask: None,
    };
    complete_depth(&input, params).map(|(d, _)| d)
}

/// The raw sensor depth (invalid → 0).
pub fn raw_depth(f: &FrameInput<'_>) -> DepthMap {
    f.raw()
}

/// DeepCompletion-style: whole-image global optimisation keeping the raw transparent
/// depth as observations.
pub fn deep_completion_style(
    f: &FrameInput<'_>,
    params: &CompletionParams,
) -> Result<DepthMap, DepthError> {
    whole_image(f, &f.raw(), params)
}

/// ClearGrasp-style: transparent pixels' depth removed, then one whole-image global
/// optimisation. Fails with [`DepthError::NoObservations`] when no depth is left.
pub fn cleargrasp_style(
    f: &FrameInput<'_>,
    params: &CompletionParams,
) -> Result<DepthMap, DepthError> {
    whole_image(f, &f.opaque()?, params)
}
