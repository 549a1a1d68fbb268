//! The energy's per-pixel data and the normal-equation coefficients of one 4-neighbour pair.
//!
//! Source of every formula: DESIGN.md, "Global optimisation", which transcribes what
//! depth2depth (Zhang & Funkhouser, "Deep Depth Completion of a Single RGB-D Image",
//! CVPR 2018; program `depth2depth` in their repository, as called by ClearGrasp, Sajjan
//! et al., ICRA 2020) computes.

use super::{CompletionInput, CompletionParams};
use crate::DepthError;
use a4t_core::ImageSize;
use a4t_core::pose::dot;
use rayon::prelude::*;

/// Per-pixel inputs in the form the assembly needs, all f64.
pub(crate) struct Problem {
    /// Image size.
    pub size: ImageSize,
    /// Observed depth in metres; 0 = no observation (non-finite and negative inputs too).
    pub obs: Vec<f64>,
    /// Normal per pixel (OpenCV frame), only meaningful where `tangent[p] != 0`.
    pub normal: Vec<[f64; 3]>,
    /// `tangent_weight · fx · B_p` where the pixel emits tangent terms, else 0.
    pub tangent: Vec<f64>,
    /// `w_D²`.
    pub data_w2: f64,
    /// `2·w_S²` (each unordered pair is counted once from each side).
    pub smooth_w2x2: f64,
    /// The rays' x component per column, `(x − cx)/fx`, and y component per row,
    /// `(y − cy)/fy` (tabulated: the assembly asks for every pixel's ray four times).
    ray_x: Vec<f64>,
    ray_y: Vec<f64>,
    /// Pixels with an observation.
    pub observed: usize,
    /// Depth inputs that were non-finite or negative and were ignored.
    pub ignored_depth: usize,
    /// Normal inputs with a non-finite component, treated as invalid.
    pub non_finite_normals: usize,
    /// Normal inputs whose length was not 1 (beyond 1e-3), rescaled to unit length.
    pub rescaled_normals: usize,
    /// Pixels that emit tangent terms (normal facing the camera and B ≠ 0).
    pub tangent_pixels: usize,
}

/// Deepest observation kept, metres: no depth camera measures 1 km, so a reading beyond is a
/// unit mistake or garbage, and it is ignored (counted in `ignored_depth`, logged).
pub const MAX_OBSERVED_DEPTH_M: f64 = 1000.0;

impl Problem {
    /// Validates `input` and converts it.
    pub fn new(input: &CompletionInput<'_>, params: &CompletionParams) -> Result<Self, DepthError> {
        params.validate()?;
        let size = input.observed_depth.size();
        let k = input.intrinsics;
        // A window's checks, not a whole camera's: the multi-step reconstruction (and any
        // caller) solves on crops, whose principal point lies outside them (measured: 6
        // objects of `a4t eval depth --data DIR --inputs predicted` on seed 3 fell back to
        // the one-step solve on "cx = -136 px ... far outside the 78x108 image"). Whole
        // frames are checked in full where they enter (loading, `SceneEvidence`).
        k.validate_window()
            .map_err(|e| DepthError::InvalidIntrinsics {
                reason: e.to_string(),
            })?;
        let mismatch = |what: &'static str, w: usize, h: usize| {
            a4t_core::SizeMismatch::check(what, size, ImageSize::new(w, h))
        };
        mismatch("intrinsics", k.width, k.height)?;
        mismatch("normals", input.normals.width(), input.normals.height())?;
        if let Some(b) = input.boundary_weight {
            mismatch("boundary_weight", b.width(), b.height())?;
        }
        if let Some(m) = input.solve_mask {
            mismatch("solve_mask", m.width(), m.height())?;
        }

        let n = size.area();
        // Per pixel and independent: in parallel (rayon's ordered collect and chunked
        // zips keep every value where the sequential loop put it).
        let keep = |d: f32| d.is_finite() && d > 0.0 && (d as f64) <= MAX_OBSERVED_DEPTH_M;
        let depth = input.observed_depth.as_slice();
        let obs: Vec<f64> = depth
            .par_iter()
            .map(|&d| if keep(d) { d as f64 } else { 0.0 })
            .collect();
        let ignored_depth = depth.par_iter().filter(|&&d| !keep(d) && d != 0.0).count();
        let observed = obs.par_iter().filter(|d| **d > 0.0).count();

        let weights = input.boundary_weight.map(|b| b.as_slice());
        if let Some(w) = weights {
            // The first invalid weight in row-major order is the one reported.
            if let Some(p) = w
                .par_iter()
                .position_first(|b| !(b.is_finite() && *b >= 0.0))
            {
                return Err(DepthError::InvalidPixel {
                    what: "boundary_weight",
                    y: p / size.width,
                    x: p % size.width,
                    value: w[p],
                });
            }
        }
        let mut normal = vec![[0.0f64; 3]; n];
        let mut tangent = vec![0.0f64; n];
        let t_fx = params.tangent_weight * k.fx;
        let normals = input.normals.as_slice();
        const CHUNK: usize = 8192;
        let (non_finite_normals, rescaled_normals) = normal
            .par_chunks_mut(CHUNK)
            .zip(tangent.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (normal, tangent))| {
                let (mut non_finite, mut rescaled) = (0usize, 0usize);
                for (k, (normal, tangent)) in normal.iter_mut().zip(tangent.iter_mut()).enumerate()
                {
                    let p = c * CHUNK + k;
                    let nv = [normals[3 * p], normals[3 * p + 1], normals[3 * p + 2]];
                    let b = weights.map_or(1.0, |w| w[p] as f64);
                    let finite = nv.iter().all(|v| v.is_finite());
                    if !finite {
                        non_finite += 1;
                    }
                    let mut nf = [nv[0] as f64, nv[1] as f64, nv[2] as f64];
                    // The energy weighs each tangent term by |n|² (depth2depth uses the
                    // normals as given): a normal of length 1e10 would outweigh everything
                    // and stall the solve, so non-unit normals are rescaled (zero stays
                    // zero: no normal there).
                    let len = (nf[0] * nf[0] + nf[1] * nf[1] + nf[2] * nf[2]).sqrt();
                    if finite && len > 0.0 && (len - 1.0).abs() > 1e-3 {
                        nf = nf.map(|v| v / len);
                        rescaled += 1;
                    }
                    // Facing the camera: n_z > 1e-6 in ClearGrasp's convention (z towards
                    // the camera), i.e. n_z < −1e-6 in the OpenCV frame. Zero-length
                    // (invalid) normals fail this test and emit no terms, as in depth2depth.
                    let facing = finite && -nf[2] > 1e-6;
                    *tangent = if facing && b != 0.0 { t_fx * b } else { 0.0 };
                    if finite {
                        *normal = nf;
                    }
                }
                (non_finite, rescaled)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let tangent_pixels = tangent.par_iter().filter(|c| **c != 0.0).count();
        Ok(Self {
            size,
            obs,
            normal,
            tangent,
            data_w2: params.data_weight * params.data_weight,
            smooth_w2x2: 2.0 * params.smoothness_weight * params.smoothness_weight,
            ray_x: (0..size.width).map(|x| (x as f64 - k.cx) / k.fx).collect(),
            ray_y: (0..size.height).map(|y| (y as f64 - k.cy) / k.fy).collect(),
            observed,
            ignored_depth,
            non_finite_normals,
            rescaled_normals,
            tangent_pixels,
        })
    }

    /// The camera ray with unit z through pixel `(y, x)` (OpenCV frame, pixel centres at
    /// integer indices, no +0.5, as depth2depth).
    #[inline]
    pub fn ray(&self, y: usize, x: usize) -> [f64; 3] {
        [self.ray_x[x], self.ray_y[y], 1.0]
    }

    /// Normal-equation contributions `(h_pp, h_qq, h_pq)` of every residual that involves
    /// the 4-neighbours `p` and `q` (with rays `rp`, `rq`):
    /// - E_S from p and from q: `w_S (D_q − D_p)` twice → `2w_S²·[1, 1, −1]`;
    /// - E_N from p's normal: `c_p (D_q r_q − D_p r_p)·n_p` (only p's normal and B_p);
    /// - E_N from q's normal: `c_q (D_p r_p − D_q r_q)·n_q`.
    ///
    /// A residual `α D_p + β D_q` contributes `α²`, `β²`, `αβ`.
    #[inline]
    pub fn pair(&self, p: usize, q: usize, rp: [f64; 3], rq: [f64; 3]) -> [f64; 3] {
        let s = self.smooth_w2x2;
        let (mut hpp, mut hqq, mut hpq) = (s, s, -s);
        let cp = self.tangent[p];
        if cp != 0.0 {
            let n = self.normal[p];
            let alpha = -cp * dot(rp, n);
            let beta = cp * dot(rq, n);
            hpp += alpha * alpha;
            hqq += beta * beta;
            hpq += alpha * beta;
        }
        let cq = self.tangent[q];
        if cq != 0.0 {
            let n = self.normal[q];
            let alpha = cq * dot(rp, n);
            let beta = -cq * dot(rq, n);
            hpp += alpha * alpha;
            hqq += beta * beta;
            hpq += alpha * beta;
        }
        [hpp, hqq, hpq]
    }

    /// Whether the link p–q anchors scale: a tangent row across it with weight² at least
    /// `min_w2` (see `CompletionParams::anchor_min_weight_sq`).
    #[inline]
    pub fn strong_link(&self, p: usize, q: usize, min_w2: f64) -> bool {
        let (a, b) = (self.tangent[p], self.tangent[q]);
        (a != 0.0 && a * a >= min_w2) || (b != 0.0 && b * b >= min_w2)
    }
}
