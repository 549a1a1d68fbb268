//! One frame's evidence for the reconstruction, and what is derived from it once per frame.
//!
//! [`SceneEvidence`] borrows what the networks (or the ground truth, "oracle") say about a
//! frame; [`SceneEvidence::prepare`] derives, once, what every method and every object
//! needs: the reliable (opaque) depth, the table plane and the boundary weight B_p
//! ([`PreparedEvidence`]). The one-step baselines ([`crate::baselines`]) and the
//! multi-step reconstruction ([`crate::multistep`]) both read it; this module imports
//! neither.
//!
//! B_p is the per-pixel weight of the tangent term of the depth2depth energy (DESIGN.md
//! "Global optimisation"). ClearGrasp derives it from its boundary network as
//! (1 − P_occlusion)³, written as uint16 × 1000 with 0 → 1 and 1000 → 999
//! (Sajjan et al., ICRA 2020; `api/depth_completion_api.py`): from labels
//! ([`boundary_weight_from_labels`], P = 0 or 1) or from probabilities
//! ([`boundary_weight_from_probabilities`]).

use crate::DepthError;
use a4t_core::labels::Boundary;
use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, LabelMap, NormalMap};
use a4t_geom::{Plane, RansacConfig, fit_plane_ransac};
use a4t_io::dataset::SceneSample;

/// One frame's evidence: depth, the camera, and the per-pixel labels the networks (or the
/// ground truth, "oracle") provide. All images have the intrinsics' size.
#[derive(Debug, Clone, Copy)]
pub struct SceneEvidence<'a> {
    /// The camera (OpenCV meaning).
    pub intrinsics: &'a Intrinsics,
    /// Raw sensor depth, metres; 0 or non-finite = missing.
    pub raw_depth: &'a DepthMap,
    /// Instance ids: 0 background, k = object k. Every non-zero pixel is transparent.
    pub instances: &'a LabelMap,
    /// Affordance ids (0 background, 1 contain, 2 wrap-grasp, 3 support).
    pub affordance: &'a LabelMap,
    /// Boundary ids (0 none, 1 occlusion, 2 contact edge).
    pub boundary: &'a LabelMap,
    /// Camera-frame normals, a4t (OpenCV) convention; (0,0,0) invalid.
    pub normals: &'a NormalMap,
    /// B_p of the energy; `None` = [`boundary_weight_from_labels`] of `boundary`.
    pub boundary_weight: Option<&'a Image<f32, 1>>,
}

impl<'a> SceneEvidence<'a> {
    /// Oracle evidence: the ground-truth labels and normals of an `a4t synth` scene, with its
    /// simulated raw depth.
    pub fn oracle(sample: &'a SceneSample, boundary_weight: Option<&'a Image<f32, 1>>) -> Self {
        Self {
            intrinsics: &sample.intrinsics,
            raw_depth: &sample.raw_depth,
            instances: &sample.instances,
            affordance: &sample.affordance,
            boundary: &sample.boundary,
            normals: &sample.normals,
            boundary_weight,
        }
    }

    /// Checks intrinsics and sizes.
    pub fn validate(&self) -> Result<(), DepthError> {
        self.intrinsics
            .validate()
            .map_err(|e| DepthError::InvalidIntrinsics {
                reason: e.to_string(),
            })?;
        let size = self.intrinsics.size();
        let check = |what: &'static str, s: ImageSize| a4t_core::SizeMismatch::check(what, size, s);
        check("raw_depth", self.raw_depth.size())?;
        check("instances", self.instances.size())?;
        check("affordance", self.affordance.size())?;
        check("boundary", self.boundary.size())?;
        check("normals", self.normals.size())?;
        if let Some(b) = self.boundary_weight {
            check("boundary_weight", b.size())?;
        }
        Ok(())
    }

    /// The instance ids present, ascending.
    pub fn instance_ids(&self) -> Vec<u8> {
        let mut seen = [false; 256];
        for &v in self.instances.as_slice() {
            seen[v as usize] = true;
        }
        (1..=255u8).filter(|&k| seen[k as usize]).collect()
    }

    /// The raw depth with every transparent (instance) pixel and every invalid value set
    /// to 0: the reliable observation of all methods that distrust the sensor on glass.
    pub fn opaque_depth(&self) -> DepthMap {
        let inst = self.instances.as_slice();
        let mut d = self.raw_depth.sanitized();
        for (v, &k) in d.as_mut_slice().iter_mut().zip(inst) {
            if k != 0 {
                *v = 0.0;
            }
        }
        d
    }
}

/// B_p from boundary labels, as ClearGrasp derives it from its boundary network:
/// B = (1 − P_occlusion)³ written as uint16 × 1000 with 0 → 1 and 1000 → 999 (DESIGN.md,
/// "Global optimisation"), with P_occlusion = 1 on occlusion-boundary pixels and 0
/// elsewhere: 0.001 on the occlusion boundary, 0.999 everywhere else.
pub fn boundary_weight_from_labels(boundary: &LabelMap) -> Image<f32, 1> {
    boundary.map(|b| {
        [if b[0] == Boundary::Occlusion as u8 {
            0.001
        } else {
            0.999
        }]
    })
}

/// The table plane from reliable non-transparent points (RANSAC plane, DESIGN.md
/// "RANSAC plane fitting": the table's normal fitted from the table pixels); `None` when
/// there are fewer than 30 points or the best plane holds less than `min_fraction` of them.
pub(crate) fn fit_table_plane(
    depth: &DepthMap,
    transparent: &LabelMap,
    k: &Intrinsics,
    ransac: &RansacConfig,
    min_fraction: f64,
) -> Option<Plane> {
    let (w, h) = (depth.width(), depth.height());
    let mut pts = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let d = depth.get(y, x);
            if transparent.get(y, x) == 0 && d.is_finite() && d > 0.0 {
                pts.push(k.unproject(x as f64, y as f64, d as f64));
            }
        }
    }
    // Subsample to bound the cost (RANSAC scores every point per hypothesis).
    let stride = (pts.len() / 4000).max(1);
    let pts: Vec<[f64; 3]> = pts.into_iter().step_by(stride).collect();
    if pts.len() < 30 {
        return None;
    }
    let r = fit_plane_ransac(&pts, ransac).ok()?;
    (r.num_inliers() as f64 >= min_fraction * pts.len() as f64)
        .then_some(r.model)
        .flatten()
}

/// B_p from the boundary network's probability of an occlusion boundary, exactly as
/// ClearGrasp writes its occlusion weight: (1 − P_occlusion)³ quantised to uint16 × 1000,
/// with 0 → 1 and 1000 → 999, read back / 1000 (DESIGN.md "Global optimisation").
/// Probabilities are clamped to [0, 1]; a non-finite one counts as certain background
/// (weight 0.999), so no NaN reaches the solver.
///
/// Why probabilities and not the argmax labels: the tangent term of a pixel that is
/// perhaps on an occlusion boundary is damped in proportion to how sure the network is,
/// so a boundary the network half sees still weakens the links that would pull an object
/// onto the surface behind it, and a confident false boundary costs only what it costs in
/// ClearGrasp.
pub fn boundary_weight_from_probabilities(p_occlusion: &Image<f32, 1>) -> Image<f32, 1> {
    p_occlusion.map(|p| {
        let p = if p[0].is_finite() {
            p[0].clamp(0.0, 1.0)
        } else {
            0.0
        } as f64;
        let units = ((1.0 - p).powi(3) * 1000.0).round().clamp(1.0, 999.0);
        [(units / 1000.0) as f32]
    })
}

/// What [`SceneEvidence::prepare`] derives once per frame.
#[derive(Debug, Clone)]
pub struct PreparedEvidence {
    /// The raw depth with every transparent pixel and every invalid value set to 0
    /// ([`SceneEvidence::opaque_depth`]).
    pub opaque_depth: DepthMap,
    /// The table plane (camera frame) fitted to the opaque depth, if one holds at least
    /// 30 % of it: the frame's dominant plane (`fit_table_plane`).
    pub table: Option<Plane>,
    /// B_p: the scene's own weight, else [`boundary_weight_from_labels`] of its boundary
    /// labels; negative and non-finite values set to 0.
    pub boundary_weight: Image<f32, 1>,
}

impl SceneEvidence<'_> {
    /// Validates the evidence and derives, once, what every method and object needs.
    pub fn prepare(&self) -> Result<PreparedEvidence, DepthError> {
        self.validate()?;
        let opaque_depth = self.opaque_depth();
        let table = fit_table_plane(
            &opaque_depth,
            self.instances,
            self.intrinsics,
            &RansacConfig::default(),
            0.3,
        );
        let weight = match self.boundary_weight {
            Some(b) => b.clone(),
            None => boundary_weight_from_labels(self.boundary),
        };
        Ok(PreparedEvidence {
            opaque_depth,
            table,
            boundary_weight: weight.map(|b| [if b[0].is_finite() { b[0].max(0.0) } else { 0.0 }]),
        })
    }
}
