//! The global optimisation of depth2depth (Zhang & Funkhouser, "Deep Depth Completion of a
//! Single RGB-D Image", CVPR 2018), as ClearGrasp (Sajjan et al., ICRA 2020) uses it.
//!
//! # The energy (DESIGN.md, "Global optimisation"; every residual weighted, then squared)
//!
//! With `P_p = D_p · r_p` the 3D point of pixel p = (row y, column x) on its camera ray
//! `r_p = ((x − cx)/fx, (y − cy)/fy, 1)` (OpenCV frame, pixel centres at integer indices):
//!
//! - E_D, every observed pixel: `w_D · (D_p − d_p)`;
//! - E_S, every pixel p and every in-image 4-neighbour q: `w_S · (D_q − D_p)` (each
//!   unordered pair counted twice), observed or not;
//! - E_N, every pixel p whose normal faces the camera (`n_z < −1e-6` here, `n_z > 1e-6` in
//!   ClearGrasp's convention) and whose boundary weight `B_p ≠ 0`, every in-image
//!   4-neighbour q: `tangent_weight · fx · B_p · (P_q − P_p)·n_p`. Only p's normal and B_p
//!   enter; q's normal is not checked.
//!
//! `AᵀA D = Aᵀb` is solved once (linearised at 0, no depth bounds). In ClearGrasp's frame
//! (y up, z towards the camera, rows counted from the bottom: principal point
//! `(cx, H−1−cy)`) both the ray's and the normal's y and z flip, so `P·n` and therefore the
//! whole system are the same: [`dropin`] converts depth2depth's flags and files.
//!
//! # Entry points
//!
//! [`complete_depth`] with a [`CompletionInput`] and [`CompletionParams`]
//! (`Default` = ClearGrasp's flags). Three modes:
//! - whole image, [`SolveStrategy::FullImage`]: one sparse Cholesky (faer, AMD ordering,
//!   f64) of all pixels, as depth2depth;
//! - whole image, [`SolveStrategy::Decomposed`] (default): the same solution, faster (the
//!   pixels without observation plus a ring are factored, the observed rest is solved by
//!   CG, alternated to convergence);
//! - masked (`solve_mask = Some`): only the masked pixels are unknowns. Every pixel outside
//!   the mask with an observation is hard-pinned at its observed depth (the limit
//!   `w_D → ∞` there, which is the documented approximation to a whole-image solve: in a
//!   whole-image solve the observed pixels move slightly, by the tangent and smoothness
//!   terms). Terms between a masked pixel and an outside pixel use the outside pixel's
//!   observed depth; terms touching an outside pixel without observation are dropped.
//!   Masked pixels with an observation keep their data term (zero their depth to drop it).
//!   Outside pixels are returned as observed (0 where no observation).
//!
//! # Input assumptions and fallbacks
//!
//! - Depth that is 0, negative or non-finite is "no observation" (counted in
//!   [`CompletionInfo::ignored_depth_pixels`] when not 0).
//! - Normals are used as given (not renormalised, as depth2depth). Zero-length and
//!   non-finite normals are invalid: such pixels emit no tangent terms of their own.
//! - Boundary weights must be finite and ≥ 0 ([`DepthError::InvalidPixel`] otherwise).
//! - Mismatched sizes, invalid intrinsics and weights, and an image without any observation
//!   are errors; an empty mask returns the observed depth unchanged (no unknowns).
//! - Negative solved depths (possible far from observations) are returned as 0 and counted.
//!   The output never contains NaN ([`DepthError::NonFinite`] otherwise).
//! - Regions no observation anchors are reported in [`CompletionInfo::anchoring`] and
//!   handled by [`CompletionParams::poorly_anchored`].

mod anchoring;
mod assembly;
pub mod dropin;
mod params;
mod problem;
mod system;

pub use anchoring::{AnchoringReport, PoorlyAnchoredRegion};
pub use params::{CompletionParams, PoorlyAnchoredPolicy, SolveStrategy};

use crate::DepthError;
use a4t_core::{DepthMap, Image, Intrinsics, LabelMap, NormalMap};
use assembly::{Components, Roles};
use faer::Par;
use problem::Problem;
use serde::{Deserialize, Serialize};
use std::time::Instant;
pub use system::SymbolicCache;
use system::{CgOperator, CgWork, Factor, Stencil};

/// The inputs of one completion. All images must have the observed depth's size.
#[derive(Debug, Clone, Copy)]
pub struct CompletionInput<'a> {
    /// Camera intrinsics, OpenCV meaning (principal point from the top-left pixel centre).
    pub intrinsics: &'a Intrinsics,
    /// Observed depth in metres; 0 (or non-finite) = no observation.
    pub observed_depth: &'a DepthMap,
    /// a4t convention: OpenCV frame, pointing towards the camera; (0,0,0) = invalid.
    pub normals: &'a NormalMap,
    /// B_p, depth2depth's occlusion weight / 1000 (ClearGrasp: (1 − P_occlusion)³);
    /// `None` = 1 everywhere.
    pub boundary_weight: Option<&'a Image<f32, 1>>,
    /// Nonzero = pixel whose depth is unknown and solved; `None` = whole image.
    pub solve_mask: Option<&'a LabelMap>,
}

/// Wall-clock time of each phase, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CompletionTimings {
    /// Validation and per-pixel precomputation.
    pub setup_s: f64,
    /// Building the normal equations.
    pub assembly_s: f64,
    /// Fill-reducing ordering and symbolic factorisation (summed over independent blocks,
    /// which run in parallel).
    pub symbolic_s: f64,
    /// Numeric Cholesky factorisation (summed over blocks, as above).
    pub numeric_s: f64,
    /// Triangular solves (all sweeps).
    pub solve_s: f64,
    /// Conjugate gradients on the observed block (all sweeps).
    pub cg_s: f64,
    /// Anchoring analysis.
    pub anchoring_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// What a completion did, for diagnostics and benchmarks.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CompletionInfo {
    /// Pixels whose depth was solved (all pixels in whole-image modes).
    pub unknowns: usize,
    /// Unknowns that went through the sparse Cholesky factorisation.
    pub factored_unknowns: usize,
    /// Stored entries of the factored matrix's upper triangle.
    pub nonzeros: usize,
    /// Stored values of its Cholesky factor (fill-in included).
    pub factor_nonzeros: usize,
    /// Pixels with an observation.
    pub observed_pixels: usize,
    /// Depth inputs that were negative, non-finite or beyond 1000 m (`problem::MAX_OBSERVED_DEPTH_M`), treated as "no observation".
    pub ignored_depth_pixels: usize,
    /// Normal inputs with a non-finite component, treated as invalid.
    pub non_finite_normals: usize,
    /// Normal inputs whose length was not 1, rescaled to unit length (logged).
    #[serde(default)]
    pub rescaled_normals: usize,
    /// Pixels that emit tangent terms (normal facing the camera and B ≠ 0).
    pub tangent_pixels: usize,
    /// Schwarz sweeps (decomposed strategy: CG solves of the observed block).
    pub sweeps: usize,
    /// Largest change, in the last sweep, of a depth that feeds the factored block (m).
    pub last_sweep_change_m: f64,
    /// Conjugate-gradient iterations, all sweeps together.
    pub cg_iterations: usize,
    /// The iterative part stopped at its iteration or sweep cap before reaching its
    /// tolerance (logged as a warning).
    #[serde(default)]
    pub not_converged: bool,
    /// Solved depths below 0 returned as 0.
    pub clamped_negative: usize,
    /// Regions not anchored by any observation.
    pub anchoring: AnchoringReport,
    /// Time per phase.
    pub timings: CompletionTimings,
}

/// Completes `input.observed_depth` by minimising the depth2depth energy (module docs).
/// Returns the depth in metres (never NaN; ≥ 0) and what the solve did.
pub fn complete_depth(
    input: &CompletionInput<'_>,
    params: &CompletionParams,
) -> Result<(DepthMap, CompletionInfo), DepthError> {
    let (depth, info) = complete_depth_f64(input, params)?;
    let size = input.observed_depth.size();
    let out = DepthMap::try_new(size, depth.iter().map(|d| *d as f32).collect()).map_err(|e| {
        DepthError::Factorization {
            reason: e.to_string(),
        }
    })?;
    Ok((out, info))
}

/// [`complete_depth`] with the depth kept in f64 (row-major), e.g. to quantise exactly.
pub fn complete_depth_f64(
    input: &CompletionInput<'_>,
    params: &CompletionParams,
) -> Result<(Vec<f64>, CompletionInfo), DepthError> {
    complete_depth_cached(input, params, None)
}

/// [`complete_depth_f64`] reusing (and filling) `cache`: repeated solves with the same
/// unknown pixels (same holes, mask and size) skip the ordering and symbolic analysis.
/// The result is identical to an uncached solve.
pub fn complete_depth_cached(
    input: &CompletionInput<'_>,
    params: &CompletionParams,
    cache: Option<&SymbolicCache>,
) -> Result<(Vec<f64>, CompletionInfo), DepthError> {
    // A large image is solved on the pool's own threads (in place when called from one):
    // from any other thread, the caller would compete with the pool's threads for the
    // cores while it runs the solve's sequential parts, and hand every parallel loop over
    // to them and wait. A small one runs on the calling thread without parallel loops
    // (`problem::SEQUENTIAL_BELOW`).
    if problem::runs_in_parallel(input) {
        rayon::scope(|_| complete_in_pool(input, params, cache))
    } else {
        complete_in_pool(input, params, cache)
    }
}

fn complete_in_pool(
    input: &CompletionInput<'_>,
    params: &CompletionParams,
    cache: Option<&SymbolicCache>,
) -> Result<(Vec<f64>, CompletionInfo), DepthError> {
    let t_start = Instant::now();
    let problem = Problem::new(input, params)?;
    let (w, h) = (problem.size.width, problem.size.height);
    let n = w * h;
    let par = faer::get_global_parallelism();
    let mut info = CompletionInfo {
        observed_pixels: problem.observed,
        ignored_depth_pixels: problem.ignored_depth,
        non_finite_normals: problem.non_finite_normals,
        rescaled_normals: problem.rescaled_normals,
        tangent_pixels: problem.tangent_pixels,
        ..Default::default()
    };
    if problem.ignored_depth > 0 {
        tracing::warn!(
            pixels = problem.ignored_depth,
            "depth completion: negative, non-finite or deeper than {} m depths were ignored (no observation)",
            problem::MAX_OBSERVED_DEPTH_M
        );
    }
    if problem.rescaled_normals > 0 {
        tracing::warn!(
            pixels = problem.rescaled_normals,
            "depth completion: normals not of unit length were rescaled to unit length"
        );
    }
    if problem.tangent_pixels == 0 && problem.observed < n {
        tracing::warn!(
            "depth completion: no usable normal (all missing, non-finite or facing away): the holes are filled by smoothness alone"
        );
    }
    info.timings.setup_s = t_start.elapsed().as_secs_f64();
    let no_obs = |unknowns| DepthError::NoObservations {
        width: w,
        height: h,
        unknowns,
    };

    // x holds the current depth of every pixel; fixed pixels keep their observation.
    let mut x = problem.obs.clone();
    let min_w2 = params.anchor_min_weight_sq;
    let anchored = match input.solve_mask {
        Some(mask) => {
            let m = mask.as_slice();
            let roles = Roles::new(n, |p| m[p] != 0, |p| problem.obs[p] > 0.0);
            info.unknowns = roles.pixels.len();
            if roles.pixels.is_empty() {
                info.timings.total_s = t_start.elapsed().as_secs_f64();
                return Ok((x, info));
            }
            let t = Instant::now();
            let stencil = Stencil::scatter(&problem, &roles);
            info.timings.assembly_s = t.elapsed().as_secs_f64();
            let any_obs = roles.pixels.iter().any(|p| problem.obs[*p as usize] > 0.0);
            if !any_obs && stencil.couplings.is_empty() {
                return Err(no_obs(roles.pixels.len()));
            }
            direct_solve(&stencil, &mut x, par, cache, &mut info)?;
            timed_anchoring(&problem, &roles, min_w2, &mut info.timings.anchoring_s)
        }
        None => {
            info.unknowns = n;
            if problem.observed == 0 {
                return Err(no_obs(n));
            }
            match params.strategy {
                SolveStrategy::FullImage => {
                    full_solve(&problem, min_w2, &mut x, par, cache, &mut info)?
                }
                SolveStrategy::Decomposed {
                    ring_px,
                    max_sweeps,
                    tolerance_m,
                } => decomposed_solve(
                    &problem,
                    (ring_px, max_sweeps, tolerance_m),
                    min_w2,
                    &mut x,
                    par,
                    cache,
                    &mut info,
                )?,
            }
        }
    };

    let t = Instant::now();
    info.anchoring = anchoring::report(&problem, &anchored, &x, info.unknowns);
    info.timings.anchoring_s += t.elapsed().as_secs_f64();
    if let Some(r) = info.anchoring.regions.first() {
        let a = &info.anchoring;
        tracing::warn!(
            regions = a.regions.len(),
            pixels = a.poorly_anchored_pixels,
            largest = r.pixels,
            "depth completion: regions not anchored by any observation (their depth drifts towards 0)"
        );
        match params.poorly_anchored {
            PoorlyAnchoredPolicy::Report => {}
            PoorlyAnchoredPolicy::SetZero => {
                for (p, a) in anchored.iter().enumerate() {
                    if !a {
                        x[p] = 0.0;
                    }
                }
            }
            PoorlyAnchoredPolicy::Fail => {
                return Err(DepthError::PoorlyAnchored {
                    regions: a.regions.len(),
                    pixels: a.poorly_anchored_pixels,
                    largest_pixels: r.pixels,
                    y: r.seed_yx[0],
                    x: r.seed_yx[1],
                });
            }
        }
    }

    for (p, v) in x.iter_mut().enumerate() {
        if !v.is_finite() {
            return Err(DepthError::NonFinite { y: p / w, x: p % w });
        }
        if *v < 0.0 {
            *v = 0.0;
            info.clamped_negative += 1;
        }
    }
    info.timings.total_s = t_start.elapsed().as_secs_f64();
    tracing::debug!(
        unknowns = info.unknowns,
        factored = info.factored_unknowns,
        factor_nonzeros = info.factor_nonzeros,
        sweeps = info.sweeps,
        cg_iterations = info.cg_iterations,
        timings = ?info.timings,
        "depth completion"
    );
    Ok((x, info))
}

/// Factors `stencil` and writes its solution (fixed pixels at `x`) into `x`.
fn direct_solve(
    stencil: &Stencil,
    x: &mut [f64],
    par: Par,
    cache: Option<&SymbolicCache>,
    info: &mut CompletionInfo,
) -> Result<Factor, DepthError> {
    let factor = Factor::new(stencil, par, cache)?;
    info.factored_unknowns += stencil.len();
    info.nonzeros += stencil.nonzeros();
    info.factor_nonzeros += factor.factor_nonzeros();
    info.timings.symbolic_s += factor.symbolic_s;
    info.timings.numeric_s += factor.numeric_s;
    let t = Instant::now();
    let mut b = stencil.rhs(x);
    factor.solve_in_place(&mut b, par);
    for (j, &p) in stencil.pixels.iter().enumerate() {
        x[p as usize] = b[j];
    }
    info.timings.solve_s += t.elapsed().as_secs_f64();
    Ok(factor)
}

/// depth2depth's solve: every pixel an unknown, one factorisation. Returns which pixels
/// an observation anchors (over the same roles).
fn full_solve(
    problem: &Problem,
    anchor_min_w2: f64,
    x: &mut [f64],
    par: Par,
    cache: Option<&SymbolicCache>,
    info: &mut CompletionInfo,
) -> Result<Vec<bool>, DepthError> {
    let n = problem.size.area();
    let roles = Roles::new(n, |_| true, |_| false);
    let t = Instant::now();
    let stencil = Stencil::gather(problem, &roles.index, roles.pixels.clone());
    info.timings.assembly_s += t.elapsed().as_secs_f64();
    direct_solve(&stencil, x, par, cache, info)?;
    Ok(timed_anchoring(
        problem,
        &roles,
        anchor_min_w2,
        &mut info.timings.anchoring_s,
    ))
}

/// Alternating Schwarz between two overlapping blocks: U = pixels without observation
/// dilated by `ring_px`, solved by the sparse Cholesky factor, and O = every observed pixel
/// (the ring is in both), solved by CG (well conditioned: each has the data weight). Each
/// block is solved exactly given the other's values outside it, so the sweeps converge to
/// the whole-image solution (Schwarz 1870; Lions 1988); the overlap makes the contraction
/// per sweep about the data-weight damping across the ring, twice (measured: a 4 px ring
/// leaves ~0.3 per sweep at the ring's edge without overlap).
///
/// Returns which pixels an observation anchors ([`anchoring::analyse`] over the whole
/// image), computed beside the factorisations.
fn decomposed_solve(
    problem: &Problem,
    (ring_px, max_sweeps, tolerance_m): (usize, usize, f64),
    anchor_min_w2: f64,
    x: &mut [f64],
    par: Par,
    cache: Option<&SymbolicCache>,
    info: &mut CompletionInfo,
) -> Result<Vec<bool>, DepthError> {
    let (w, h) = (problem.size.width, problem.size.height);
    let n = w * h;
    let ring_px = if ring_px == 0 {
        SolveStrategy::auto_ring_px(w)
    } else {
        ring_px
    };
    let in_u = dilate(&problem.obs, w, h, ring_px);
    let u_count = in_u.iter().filter(|b| **b).count();
    if u_count == n {
        return full_solve(problem, anchor_min_w2, x, par, cache, info);
    }
    let t = Instant::now();
    // Overlapping blocks (alternating Schwarz): O = every observed pixel, ring included,
    // so each sweep contracts the error by the decay across the whole ring twice.
    let (roles_o, components) = rayon::join(
        || Roles::new(n, |p| problem.obs[p] > 0.0, |_| true),
        || Components::of_mask(&in_u, w, h),
    );
    let (stencil_o, parts) = rayon::join(
        || Stencil::gather(problem, &roles_o.index, roles_o.pixels),
        || {
            (u_count > 0).then(|| {
                use rayon::prelude::*;
                components
                    .pixels
                    .into_par_iter()
                    .map(|pixels| Stencil::gather(problem, &components.index, pixels))
                    .collect::<Vec<_>>()
            })
        },
    );
    info.timings.assembly_s += t.elapsed().as_secs_f64();
    // U splits into independent blocks (one per connected group of holes with its ring):
    // factored and solved in parallel, each with its own (smaller) AMD ordering. The
    // anchoring analysis needs only the problem: it is one more job in the same list, so
    // that it fills a thread that would wait for the largest block. O's CG operator is
    // built beside them.
    enum Job<'a> {
        Factor(&'a Stencil),
        Anchoring,
    }
    enum Done {
        Factor(Result<Factor, DepthError>),
        Anchoring(Vec<bool>, f64),
    }
    let parts = parts.unwrap_or_default();
    let mut jobs: Vec<Job> = parts.iter().map(Job::Factor).collect();
    jobs.push(Job::Anchoring);
    // Measured at 640x360: the analysis takes about what factoring a block of n/64
    // unknowns takes (4 ms).
    let cost = |job: &Job| match job {
        Job::Factor(s) => s.len(),
        Job::Anchoring => n / 64,
    };
    let (done, operator_o) = rayon::join(
        || {
            map_largest_first(&jobs, cost, |job| match job {
                Job::Factor(s) => Done::Factor(Factor::new(s, par, cache)),
                Job::Anchoring => {
                    let t = Instant::now();
                    let whole_image = Roles::new(n, |_| true, |_| false);
                    let anchored = anchoring::analyse(problem, &whole_image, anchor_min_w2);
                    Done::Anchoring(anchored, t.elapsed().as_secs_f64())
                }
            })
        },
        || CgOperator::new(&stencil_o),
    );
    let mut factors = Vec::with_capacity(parts.len());
    let mut anchored = Vec::new();
    for d in done {
        match d {
            Done::Factor(f) => factors.push(f?),
            Done::Anchoring(a, seconds) => {
                anchored = a;
                info.timings.anchoring_s += seconds;
            }
        }
    }
    let blocks: Vec<(Stencil, Factor)> = parts.into_iter().zip(factors).collect();
    for (s, f) in &blocks {
        info.factored_unknowns += s.len();
        info.nonzeros += s.nonzeros();
        info.factor_nonzeros += f.factor_nonzeros();
        info.timings.symbolic_s += f.symbolic_s;
        info.timings.numeric_s += f.numeric_s;
    }
    if !blocks.is_empty() {
        solve_blocks(&blocks, x, par, info);
    }
    let mut xo: Vec<f64> = stencil_o.pixels.iter().map(|p| x[*p as usize]).collect();
    let mut work = CgWork::default();
    let mut b = Vec::new();
    for _ in 0..max_sweeps.max(1) {
        let t = Instant::now();
        stencil_o.rhs_into(x, &mut b);
        // A residual r on this block (every pixel observed) means an error of ≈ r / w_D²,
        // spread over a few pixels: aim 10× below the tolerance.
        let residual_tol = 0.1 * tolerance_m * problem.data_w2;
        let iterations = operator_o.cg(&b, &mut xo, residual_tol, MAX_CG_ITERATIONS, &mut work);
        info.cg_iterations += iterations;
        info.not_converged |= iterations >= MAX_CG_ITERATIONS;
        // Only O's values outside U feed the U solve: if they did not move, U is converged.
        let mut change_outside_u = 0.0f64;
        for (j, &p) in stencil_o.pixels.iter().enumerate() {
            let p = p as usize;
            if !in_u[p] {
                change_outside_u = change_outside_u.max((x[p] - xo[j]).abs());
            }
            x[p] = xo[j];
        }
        info.timings.cg_s += t.elapsed().as_secs_f64();
        info.sweeps += 1;
        info.last_sweep_change_m = change_outside_u;
        if blocks.is_empty() {
            break; // O alone: solved exactly by CG in one go.
        }
        if change_outside_u < tolerance_m {
            break;
        }
        solve_blocks(&blocks, x, par, info);
    }
    if !blocks.is_empty() && info.last_sweep_change_m >= tolerance_m {
        info.not_converged = true;
    }
    if info.not_converged {
        tracing::warn!(
            sweeps = info.sweeps,
            cg_iterations = info.cg_iterations,
            last_change_m = info.last_sweep_change_m,
            "depth completion: the iterative part stopped at its cap before converging; the depth may be off by more than the tolerance ({tolerance_m} m); --full-image solves exactly"
        );
    }
    Ok(anchored)
}

/// [`anchoring::analyse`], its time added to `seconds`.
fn timed_anchoring(problem: &Problem, roles: &Roles, min_w2: f64, seconds: &mut f64) -> Vec<bool> {
    let t = Instant::now();
    let anchored = anchoring::analyse(problem, roles, min_w2);
    *seconds += t.elapsed().as_secs_f64();
    anchored
}

/// Conjugate-gradient iterations per sweep before the solve gives up and says so.
const MAX_CG_ITERATIONS: usize = 5000;

/// `f` of every item, in parallel, the costliest first (`cost` estimates it): each thread
/// of the pool takes the next item in that order when it is free, which is Graham's
/// longest-processing-time list schedule (Graham 1969: within 4/3 of the best makespan).
/// The blocks of a frame are a few large ones and many small ones (frame 080 at 640x360:
/// 26k, 15k and 9k unknowns and 200 more below 1k); rayon's halving split of the list
/// put the three large ones on one thread while the other idled. Results are in the
/// items' order, and each is computed alone, so the outcome does not depend on threads.
fn map_largest_first<T: Sync, R: Send>(
    items: &[T],
    cost: impl Fn(&T) -> usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cost(&items[i])));
    let next = AtomicUsize::new(0);
    let results: Vec<Mutex<Option<R>>> = items.iter().map(|_| Mutex::new(None)).collect();
    let worker = || {
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(&i) = order.get(k) else { break };
            let r = f(&items[i]);
            *results[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        }
    };
    rayon::scope(|scope| {
        for _ in 1..rayon::current_num_threads().min(items.len()) {
            scope.spawn(|_| worker());
        }
        worker();
    });
    results
        .into_iter()
        .map(|r| {
            let r = r.into_inner().unwrap_or_else(|e| e.into_inner());
            // Every index in `order` was taken by exactly one worker before the scope ended.
            r.expect("every item was mapped")
        })
        .collect()
}

/// Solves every factored block with the current values of its fixed neighbours, in
/// parallel, and writes the results into `x`.
fn solve_blocks(blocks: &[(Stencil, Factor)], x: &mut [f64], par: Par, info: &mut CompletionInfo) {
    let t = Instant::now();
    let xr: &[f64] = x;
    let sols: Vec<Vec<f64>> = map_largest_first(
        blocks,
        |(s, _)| s.len(),
        |(s, f)| {
            let mut b = s.rhs(xr);
            f.solve_in_place(&mut b, par);
            b
        },
    );
    for ((s, _), b) in blocks.iter().zip(sols) {
        for (j, &p) in s.pixels.iter().enumerate() {
            x[p as usize] = b[j];
        }
    }
    info.timings.solve_s += t.elapsed().as_secs_f64();
}

/// Pixels without observation, dilated by `ring` steps of 4-neighbour distance.
fn dilate(obs: &[f64], w: usize, h: usize, ring: usize) -> Vec<bool> {
    let mut inside: Vec<bool> = obs.iter().map(|d| *d <= 0.0).collect();
    let mut frontier: Vec<usize> = (0..w * h).filter(|p| inside[*p]).collect();
    for _ in 0..ring {
        let mut next = Vec::new();
        for &p in &frontier {
            anchoring::for_neighbours(p, w, h, |q| {
                if !inside[q] {
                    inside[q] = true;
                    next.push(q);
                }
            });
        }
        frontier = next;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_largest_first_maps_every_item_once_in_the_items_order() {
        // Costs in no order, with ties, more items than threads.
        let items: Vec<usize> = (0..97).map(|i| (i * 37) % 11).collect();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let got = map_largest_first(
            &items,
            |c| *c,
            |c| {
                calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                c * 10 + 1
            },
        );
        let want: Vec<usize> = items.iter().map(|c| c * 10 + 1).collect();
        assert_eq!(got, want);
        assert_eq!(calls.into_inner(), items.len());
        assert!(map_largest_first(&[] as &[usize], |c| *c, |c| *c).is_empty());
    }

    #[test]
    fn test_largest_first_starts_with_the_costliest_items() {
        // On a pool of one thread the schedule is the list itself: costliest first.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("a one-thread pool");
        let items = [3usize, 9, 1, 7, 5];
        let started = std::sync::Mutex::new(Vec::new());
        pool.install(|| {
            map_largest_first(
                &items,
                |c| *c,
                |c| {
                    started.lock().expect("not poisoned").push(*c);
                },
            )
        });
        assert_eq!(started.into_inner().expect("not poisoned"), [9, 7, 5, 3, 1]);
    }
}
