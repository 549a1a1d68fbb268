//! The baselines of the paper's Table II, in the same code as a4t's method so that they
//! see exactly the same inputs and solver.
//!
//! - [`Method::RawDepth`]: the sensor's depth as it is (invalid → 0).
//! - [`Method::DeepCompletion`]: Zhang & Funkhouser, "Deep Depth Completion of a Single
//!   RGB-D Image" (CVPR 2018): one global optimisation over the whole image that keeps
//!   every raw depth value, the transparent ones included, as an observation.
//! - [`Method::ClearGrasp`]: Sajjan et al., "ClearGrasp" (ICRA 2020): the transparent
//!   pixels' depth is removed, then one global optimisation over the whole image, with
//!   B = (1 − P_occlusion)³ from the occlusion boundaries.
//! - [`Method::A4t`]: the multi-step, affordance-guided reconstruction
//!   ([`crate::multistep`]).
//!
//! All of them use the depth2depth energy of [`crate::solver`] with the same weights.

use crate::DepthError;
use crate::multistep::{MultistepParams, SceneEvidence, boundary_weight_from_labels};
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
        if d.size() != self.transparent.size() {
            return Err(DepthError::SizeMismatch {
                what: "transparent mask",
                expected_width: d.width(),
                expected_height: d.height(),
                actual_width: self.transparent.width(),
                actual_height: self.transparent.height(),
            });
        }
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

/// The methods of the paper's Table II.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Raw sensor depth.
    RawDepth,
    /// DeepCompletion-style one-step solve with raw transparent depth kept.
    DeepCompletion,
    /// ClearGrasp-style one-step solve with transparent depth removed.
    ClearGrasp,
    /// a4t's multi-step, affordance-guided reconstruction.
    A4t,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 4] = [
        Method::RawDepth,
        Method::DeepCompletion,
        Method::ClearGrasp,
        Method::A4t,
    ];

    /// The row label in tables.
    pub const fn name(self) -> &'static str {
        match self {
            Method::RawDepth => "Raw depth",
            Method::DeepCompletion => "DeepCompletion-style",
            Method::ClearGrasp => "ClearGrasp-style",
            Method::A4t => "a4t (multi-step)",
        }
    }

    /// Runs the method on a frame. The baselines use `params.completion`; B defaults to
    /// [`boundary_weight_from_labels`] of the scene's boundary map for every method.
    pub fn run(
        self,
        scene: &SceneEvidence<'_>,
        params: &MultistepParams,
    ) -> Result<DepthMap, DepthError> {
        scene.validate()?;
        let derived;
        let scene = if scene.boundary_weight.is_none() {
            derived = boundary_weight_from_labels(scene.boundary);
            SceneEvidence {
                boundary_weight: Some(&derived),
                ..*scene
            }
        } else {
            *scene
        };
        let f = FrameInput::from(&scene);
        match self {
            Method::RawDepth => Ok(raw_depth(&f)),
            Method::DeepCompletion => deep_completion_style(&f, &params.completion),
            Method::ClearGrasp => cleargrasp_style(&f, &params.completion),
            Method::A4t => crate::multistep::reconstruct_scene(&scene, params).map(|r| r.depth),
        }
    }
}
