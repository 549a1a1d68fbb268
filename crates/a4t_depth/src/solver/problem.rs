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

/// Pixels per parallel piece of the per-pixel loops (and the assembly's).
pub(crate) const PAR_MIN: usize = 8192;

/// Below this many pixels (and for every masked solve) the per-pixel setup runs on the
/// calling thread and the solve is not moved onto the pool (measured: the pipeline's
/// multi-step reconstruction, 98 masked solves on object crops per 18 frames, took
/// 0.60–0.66 s that way and 0.70–0.88 s with its loops handed to the pool, the hand-over
/// and the waiting threads costing more than the loops).
pub(crate) const SEQUENTIAL_BELOW: usize = 1 << 17;

/// Whether a completion runs its loops in parallel: whole images of at least
/// [`SEQUENTIAL_BELOW`] pixels. Masked solves (the multi-step reconstruction's, many per
/// frame on object crops) stay on the calling thread.
pub(crate) fn runs_in_parallel(input: &CompletionInput<'_>) -> bool {
    input.solve_mask.is_none() && input.observed_depth.size().area() >= SEQUENTIAL_BELOW
}

/// What the per-pixel pass counted (summed over chunks in order).
#[derive(Default)]
struct Counts {
    observed: usize,
    ignored_depth: usize,
    non_finite_normals: usize,
    rescaled_normals: usize,
    tangent_pixels: usize,
    /// The first pixel (row-major) whose boundary weight is invalid.
    first_invalid_weight: Option<usize>,
}

impl Counts {
    /// `self` then `other` (a later chunk).
    fn add(self, other: Self) -> Self {
        Self {
            observed: self.observed + other.observed,
            ignored_depth: self.ignored_depth + other.ignored_depth,
            non_finite_normals: self.non_finite_normals + other.non_finite_normals,
            rescaled_normals: self.rescaled_normals + other.rescaled_normals,
            tangent_pixels: self.tangent_pixels + other.tangent_pixels,
            first_invalid_weight: self.first_invalid_weight.or(other.first_invalid_weight),
        }
    }
}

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
        let t_fx = params.tangent_weight * k.fx;
        let depth = input.observed_depth.as_slice();
        let normals = input.normals.as_slice();
        let weights = input.boundary_weight.map(|b| b.as_slice());
        let mut obs = vec![0.0f64; n];
        let mut normal = vec![[0.0f64; 3]; n];
        let mut tangent = vec![0.0f64; n];
        // One pass over pixels base.. of the three outputs' chunks.
        let convert =
            |base: usize, obs: &mut [f64], normal: &mut [[f64; 3]], tangent: &mut [f64]| {
                let mut c = Counts::default();
                for (k, ((obs, normal), tangent)) in obs
                    .iter_mut()
                    .zip(normal.iter_mut())
                    .zip(tangent.iter_mut())
                    .enumerate()
                {
                    let p = base + k;
                    let d = depth[p];
                    if d.is_finite() && d > 0.0 && (d as f64) <= MAX_OBSERVED_DEPTH_M {
                        *obs = d as f64;
                        c.observed += 1;
                    } else if d != 0.0 {
                        c.ignored_depth += 1;
                    }
                    let b = match weights {
                        Some(w) if !(w[p].is_finite() && w[p] >= 0.0) => {
                            c.first_invalid_weight.get_or_insert(p);
                            continue;
                        }
                        Some(w) => w[p] as f64,
                        None => 1.0,
                    };
                    let nv = [normals[3 * p], normals[3 * p + 1], normals[3 * p + 2]];
                    let finite = nv.iter().all(|v| v.is_finite());
                    if !finite {
                        c.non_finite_normals += 1;
                    }
                    let mut nf = [nv[0] as f64, nv[1] as f64, nv[2] as f64];
                    // The energy weighs each tangent term by |n|² (depth2depth uses the normals
                    // as given): a normal of length 1e10 would outweigh everything and stall the
                    // solve, so non-unit normals are rescaled (zero stays zero: no normal there).
                    let len = (nf[0] * nf[0] + nf[1] * nf[1] + nf[2] * nf[2]).sqrt();
                    if finite && len > 0.0 && (len - 1.0).abs() > 1e-3 {
                        nf = nf.map(|v| v / len);
                        c.rescaled_normals += 1;
                    }
                    // Facing the camera: n_z > 1e-6 in ClearGrasp's convention (z towards the
                    // camera), i.e. n_z < −1e-6 in the OpenCV frame. Zero-length (invalid)
                    // normals fail this test and emit no terms, as in depth2depth.
                    let facing = finite && -nf[2] > 1e-6;
                    if facing && b != 0.0 {
                        *tangent = t_fx * b;
                        c.tangent_pixels += usize::from(*tangent != 0.0);
                    }
                    if finite {
                        *normal = nf;
                    }
                }
                c
            };
        // Per pixel and independent: in parallel chunks on a large image, in one go on the
        // calling thread on a small one.
        let counts = if runs_in_parallel(input) {
            obs.par_chunks_mut(PAR_MIN)
                .zip(normal.par_chunks_mut(PAR_MIN))
                .zip(tangent.par_chunks_mut(PAR_MIN))
                .enumerate()
                .map(|(c, ((o, nm), t))| convert(c * PAR_MIN, o, nm, t))
                .reduce(Counts::default, Counts::add)
        } else {
            convert(0, &mut obs, &mut normal, &mut tangent)
        };
        if let (Some(p), Some(w)) = (counts.first_invalid_weight, weights) {
            return Err(DepthError::InvalidPixel {
                what: "boundary_weight",
                y: p / size.width,
                x: p % size.width,
                value: w[p],
            });
        }
        let Counts {
            observed,
            ignored_depth,
            non_finite_normals,
            rescaled_normals,
            tangent_pixels,
            ..
        } = counts;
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

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::{DepthMap, Image, Intrinsics, LabelMap, NormalMap};

    /// The parallel per-pixel pass (a whole image of at least `SEQUENTIAL_BELOW` pixels)
    /// gives what the sequential one gives (the same image, masked), bit for bit, and
    /// reports the same first invalid boundary weight.
    #[test]
    fn test_parallel_setup_equals_the_sequential_one() {
        let size = ImageSize::new(400, 330);
        assert!(size.area() >= SEQUENTIAL_BELOW);
        let mut rng = a4t_geom::rng::SplitMix64::new(5);
        let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let n = size.area();
        let mut depth = Vec::new();
        let mut normals = Vec::new();
        let mut weight = Vec::new();
        for _ in 0..n {
            let u = uniform();
            depth.push(match u {
                u if u < 0.2 => 0.0,
                u if u < 0.22 => -1.0,
                u if u < 0.23 => f32::NAN,
                _ => 0.3 + uniform() as f32,
            });
            let scale = if uniform() < 0.1 { 3.0 } else { 1.0 };
            let v = [uniform() - 0.5, uniform() - 0.5, -uniform() + 0.2];
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            normals.extend(v.map(|c| (scale * c / len) as f32));
            weight.push(if uniform() < 0.3 {
                0.0
            } else {
                uniform() as f32
            });
        }
        normals[3 * 777] = f32::INFINITY;
        let k = Intrinsics::try_new(size, 300.0, 300.0, 199.5, 164.5).expect("valid");
        let depth = DepthMap::try_new(size, depth).expect("size");
        let normals = NormalMap::try_new(size, normals).expect("size");
        let mask: LabelMap = Image::filled(size, 1);
        let params = CompletionParams::default();
        let problem = |weight: &Image<f32, 1>, masked: bool| {
            let input = CompletionInput {
                intrinsics: &k,
                observed_depth: &depth,
                normals: &normals,
                boundary_weight: Some(weight),
                solve_mask: masked.then_some(&mask),
            };
            assert_eq!(runs_in_parallel(&input), !masked);
            Problem::new(&input, &params)
        };
        let good = Image::try_new(size, weight).expect("size");
        let (par, seq) = (
            problem(&good, false).expect("valid"),
            problem(&good, true).expect("valid"),
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&par.obs), bits(&seq.obs));
        assert_eq!(bits(&par.tangent), bits(&seq.tangent));
        let flat = |p: &Problem| bits(&p.normal.iter().flatten().copied().collect::<Vec<_>>());
        assert_eq!(flat(&par), flat(&seq));
        let counts = |p: &Problem| {
            let c = (p.observed, p.ignored_depth, p.non_finite_normals);
            (c, p.rescaled_normals, p.tangent_pixels)
        };
        assert_eq!(counts(&par), counts(&seq));
        assert!(par.ignored_depth > 0 && par.rescaled_normals > 0 && par.non_finite_normals == 1);
        // Two invalid weights in different parallel chunks: the first is reported.
        let mut bad = good.clone();
        bad.as_mut_slice()[3 * PAR_MIN + 5] = f32::NAN;
        bad.as_mut_slice()[PAR_MIN + 7] = -1.0;
        for masked in [false, true] {
            match problem(&bad, masked) {
                Err(DepthError::InvalidPixel { y, x, .. }) => {
                    assert_eq!(y * 400 + x, PAR_MIN + 7, "masked: {masked}")
                }
                other => panic!("expected an invalid weight, got {:?}", other.map(|_| ())),
            }
        }
    }
}
