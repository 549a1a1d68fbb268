//! A step's solve: links across occlusion boundaries cut, then the fallbacks for pixels
//! that leaves unanchored: the object's own raw readings (filtered, then trimmed against a
//! weak fit), then every link kept (module doc of [`super`], "Fallback attempts per step").

use super::{MultistepParams, ObjectEvidence, RawReadings, StepState, neighbours};
use crate::DepthError;
use crate::solver::{CompletionInput, CompletionParams, PoorlyAnchoredPolicy, complete_depth};
use a4t_core::pose::{dot, norm};
use a4t_core::{DepthMap, Intrinsics, LabelMap, NormalMap};
use a4t_geom::Plane;

/// What a step's attempts left for its trace.
pub(super) struct StepSolve {
    /// The observation and unknowns of the step's first solve.
    pub first_view: Option<(DepthMap, LabelMap)>,
    /// The fallbacks taken, or why the solve failed.
    pub note: Option<String>,
}

/// Solves the step's `target` pixels from `obs` (with the `cut` pixels left out of the
/// cut attempts), best attempt first, each solving what the earlier ones left; writes the
/// solved depths into `state`.
pub(super) fn solve_step(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table: Option<&Plane>,
    (target, cut): (&[bool], &[bool]),
    obs: &[f32],
    state: &mut StepState,
) -> Result<StepSolve, DepthError> {
    let size = ev.mask.size();
    let (w, h) = (size.width, size.height);
    let n = size.area();
    // Attempts, best first: links across occlusion boundaries cut; then the same with
    // the target's own raw sensor depth as a weak anchor (an object whose contact
    // edge is hidden has nothing else); then every link kept, as a whole-image solve.
    // With `RawReadings::EveryStep` the readings come first, before the plain cut.
    let mut attempts = Vec::new();
    if params.raw_readings == Some(RawReadings::EveryStep) {
        attempts.push(Attempt::RawDepthFirst);
    }
    if params.cut_occlusion_links {
        attempts.push(Attempt::Cut);
        attempts.push(Attempt::CutWithRawDepth);
    }
    attempts.push(Attempt::AllLinks);
    // Each attempt solves the target pixels still unsolved, with those solved by an
    // earlier attempt pinned.
    let mut remaining = target.to_vec();
    let mut first_view: Option<(DepthMap, LabelMap)> = None;
    let mut last_err = None;
    let mut used = Vec::new();
    for (ai, &attempt) in attempts.iter().enumerate() {
        if !remaining.iter().any(|&r| r) {
            break;
        }
        let final_try = ai + 1 == attempts.len();
        let mut o = obs.to_vec();
        for p in 0..n {
            if target[p] && !remaining[p] {
                o[p] = state.depth[p];
            }
        }
        let use_cut = attempt != Attempt::AllLinks;
        if use_cut {
            for q in 0..n {
                if cut[q] {
                    o[q] = 0.0;
                }
            }
        }
        // The last-resort attempt's raw readings (trimmed before its solve, below).
        let mut added_readings: Option<Vec<bool>> = None;
        if matches!(attempt, Attempt::CutWithRawDepth | Attempt::RawDepthFirst) {
            // The observations before the readings, to tell which ones were added.
            // Readings are filtered against their neighbours in the last-resort attempt
            // too: there they anchor objects with no contact edge (a base hidden behind
            // a cup in front), and a reading through the glass pulled the thin far-rim
            // band centimetres down (`a4t eval manipulation --data /tmp/ds200`, oracle
            // inputs: a4t all / contain RMSE 0.0102 / 0.0057 → 0.0085 / 0.0041, picking
            // 85 → 96 %; seed 2: 0.0191 / 0.0176 → 0.0183 / 0.0166).
            let before = o.clone();
            let any = add_plausible_raw_readings(ev, params, table, &remaining, &mut o);
            // The front envelope where no trim follows: the trim's fit, shaped by the
            // normals, ends on the front of the readings itself.
            let envelope = (params.raw_local.front_envelope && attempt == Attempt::RawDepthFirst)
                .then_some(FrontEnvelope {
                    normals: &ev.normals,
                    regions: &ev.affordance,
                });
            filter_readings_against_their_neighbours(
                &before,
                &mut o,
                (w, h),
                &ev.intrinsics,
                &params.raw_local,
                envelope,
            );
            if !any {
                // Nothing to add: a first attempt without readings is the cut one.
                continue;
            }
            if attempt == Attempt::CutWithRawDepth {
                added_readings = Some((0..n).map(|p| before[p] <= 0.0 && o[p] > 0.0).collect());
            }
        }
        // Unknowns: the remaining target, plus the crop's opaque pixels without depth
        // (sensor holes, often right at contact edges), solved with it as a
        // whole-image solve would, unless cut.
        let transparent = ev.transparent.as_slice();
        let candidate: Vec<bool> = (0..n)
            .map(|p| {
                params.fill_surround_holes
                    && !remaining[p]
                    && transparent[p] == 0
                    && o[p] <= 0.0
                    && !(use_cut && cut[p])
            })
            .collect();
        let unknown: Vec<bool> = (0..n).map(|p| remaining[p] || candidate[p]).collect();
        let policy = if final_try {
            PoorlyAnchoredPolicy::Report
        } else {
            PoorlyAnchoredPolicy::SetZero
        };
        let keep = anchored_unknowns(&unknown, &o, w, h);
        let mask: Vec<u8> = (0..n).map(|p| u8::from(keep[p])).collect();
        let mask = LabelMap::try_new(size, mask).map_err(|e| ev.error(e.to_string()))?;
        let mut o = DepthMap::try_new(size, o).map_err(|e| ev.error(e.to_string()))?;
        if let (Some(added), Some(trim)) = (&added_readings, &params.raw_trim) {
            o = trim_readings_behind_the_fit(ev, params, o, &mask, added, trim);
        }
        match solve(ev, params, &o, &mask, policy) {
            Ok(sol) => {
                let mut got = 0;
                for (p, (&v, left)) in sol.as_slice().iter().zip(remaining.iter_mut()).enumerate() {
                    if *left && v.is_finite() && v > 0.0 {
                        state.depth[p] = v;
                        state.solved[p] = true;
                        state.weak[p] = attempt.is_fallback();
                        *left = false;
                        got += 1;
                    }
                }
                if got > 0 && attempt.is_fallback() {
                    used.push(attempt.note());
                }
            }
            Err(e) => last_err = Some(e.to_string()),
        }
        if first_view.is_none() {
            first_view = Some((o, mask));
        }
    }
    let note = if !used.is_empty() {
        Some(used.join("; "))
    } else if remaining.iter().any(|&r| r)
        && let Some(e) = last_err
    {
        Some(format!("solve failed: {e}"))
    } else {
        None
    };
    Ok(StepSolve { first_view, note })
}

/// How a step's solve is set up (see the attempts in [`reconstruct_object`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Attempt {
    /// Links cut, the target's own plausible raw readings as observations
    /// ([`RawReadings::EveryStep`]).
    RawDepthFirst,
    Cut,
    CutWithRawDepth,
    AllLinks,
}

impl Attempt {
    /// A last resort: its pixels are weakly anchored and not used as rim points.
    fn is_fallback(self) -> bool {
        matches!(self, Attempt::CutWithRawDepth | Attempt::AllLinks)
    }

    fn note(self) -> &'static str {
        match self {
            Attempt::Cut | Attempt::RawDepthFirst => "",
            Attempt::CutWithRawDepth => {
                "nothing anchors the region across continuous edges: its raw sensor depth was used as observation"
            }
            Attempt::AllLinks => {
                "nothing anchors the region: links across occlusion boundaries kept"
            }
        }
    }
}

/// Puts into `o` the remaining target's raw readings that may be the glass itself. Glass stands on the table, in front of it, so a reading at or
/// behind the table plane along the ray saw the background through the glass; and the
/// sensor almost never reads glass too near (DESIGN.md, "Details worth knowing"), but
/// through the glass it may see a far wall that is in front of the (infinite) table plane,
/// so only observations within the object's plausible depth extent of the nearest tenth
/// are kept (others on the remaining target are removed from `o`). Pixels that already
/// have an observation keep it. Returns whether any reading was in front of the table
/// (before the extent test).
fn add_plausible_raw_readings(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table: Option<&Plane>,
    remaining: &[bool],
    o: &mut [f32],
) -> bool {
    let n = remaining.len();
    let raw = ev.raw_depth.as_slice();
    let mut any = false;
    for p in 0..n {
        if !(remaining[p] && o[p] <= 0.0 && raw[p] > 0.0) {
            continue;
        }
        if table.is_some_and(|t| reads_in_front_of(t, ev, params, p)) {
            o[p] = raw[p];
            any = true;
        }
    }
    let mut zs: Vec<f32> = (0..n)
        .filter(|&p| remaining[p] && o[p] > 0.0)
        .map(|p| o[p])
        .collect();
    if !zs.is_empty() {
        zs.sort_by(f32::total_cmp);
        let far = zs[zs.len() / 10] + params.raw_extent_m as f32;
        for p in 0..n {
            if remaining[p] && o[p] > far {
                o[p] = 0.0;
            }
        }
    }
    any
}

/// How the object's raw readings are judged against the readings around them, whenever
/// they enter a solve (every step or last resort). The sensor almost never reads glass too
/// near, so among the readings of a neighbourhood the nearest ones are the glass: one well
/// behind them saw through it (the table or the background between the object's
/// silhouette edges, which the table test and the extent test of the last-resort filter
/// keep when they are near enough) and is dropped; one a little behind them is a mixed
/// return, the surface plus part of the depth behind it (DESIGN.md "Details worth
/// knowing": most glass readings are 2.3–5.6 cm too deep, almost none too near), which the
/// front envelope moves forward onto the neighbourhood's near surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawLocalFilter {
    /// Half side of the square window at the reading's depth, m (its pixels: this × fx /
    /// depth, at least 1).
    pub window_m: f64,
    /// A reading is dropped if it lies more than [`RawLocalFilter::tolerance_m`] behind
    /// this quantile of its window's readings (0.1: the nearest tenth, not the nearest
    /// one, against noise).
    pub quantile: f64,
    /// A reading more than this behind its window's near depth is dropped, m.
    pub tolerance_m: f64,
    /// In the attempt that observes the readings first ([`RawReadings::EveryStep`], the
    /// pipeline's choice with predicted evidence): windows hold only the readings of the
    /// pixel's own affordance region (the inside seen past the near rim is not the outer
    /// wall in front of it), each carried to the centre pixel's ray along its tangent
    /// plane (the step's normal there), and a kept reading behind the window's
    /// [`RawLocalFilter::envelope_quantile`] is moved forward to it (the front envelope of
    /// the readings). Without it the readings kept within the tolerance hold the glass
    /// back by up to that much: with every input predicted a4t came out 0.9 cm too deep on
    /// average over the objects of seed 1's test split, 29 % of their pixels by more than
    /// 1 cm. Without the tangent plane the near depth of a window on a slanted wall is its
    /// nearest edge's, too near; `tests/multistep_synth.rs` measures both on generated
    /// scenes with exact normals. The last-resort attempt (exact inputs) keeps the drop
    /// alone: its readings are trimmed against the normals' fit after it.
    pub front_envelope: bool,
    /// The front envelope's near depth is this quantile of the window's carried readings
    /// (0.02: about the nearest fiftieth).
    pub envelope_quantile: f64,
}

impl Default for RawLocalFilter {
    /// The window, quantile and tolerance as first measured without the envelope (`a4t
    /// eval depth --inputs predicted`: 0.043 → 0.034 m on the 20 test scenes of seed 1,
    /// 0.036 → 0.027 on seed 2; windows of 3–10 px (0.5–1.2 cm), quantiles 0.05–0.25 and
    /// tolerances of 1.5–5 cm all gave 0.034–0.037 on seed 1). A metric window, not a pixel
    /// one, so that a low-resolution frame's window does not span a whole region (a 15 px
    /// window on a 160x120 box scene dropped the true readings of the inside with the
    /// rest). The envelope's quantile was chosen on the val splits of seeds 1–3 with
    /// everything predicted (mean RMSE 0.0243 m without the envelope), first with the drop
    /// at the same quantile and the envelope facing the camera: 0.2 / 0.1 / 0.05 /
    /// **0.02** / 0 gave 0.0257 / 0.0222 / 0.0197 / **0.0187** / 0.0194 m; at 0.02 windows
    /// of 0.5 / 0.8 / 1.2 cm gave 0.0178 / 0.0187 / 0.0213 m while ClearGrasp's real frames
    /// went the other way (0.0287 / 0.0275 / 0.0264 m), so the window stays. The drop
    /// stays at 0.1: at 0.02 it drops the rim's readings with the rest (README "Table II on
    /// the networks' predictions" and Table III: the measurements of this choice and the
    /// ones tried beside it).
    fn default() -> Self {
        Self {
            window_m: 0.008,
            quantile: 0.1,
            tolerance_m: 0.03,
            front_envelope: true,
            envelope_quantile: 0.02,
        }
    }
}

/// What [`RawLocalFilter::front_envelope`] needs of the step's evidence.
#[derive(Clone, Copy)]
struct FrontEnvelope<'a> {
    /// The step's normals, for each pixel's tangent plane.
    normals: &'a NormalMap,
    /// The affordance map: a window holds only the readings of its pixel's region.
    regions: &'a LabelMap,
}

/// Applies [`RawLocalFilter`] to the readings that `o` has and `before` had not, each judged
/// against the readings of its window as they came in (before any is changed); with
/// `envelope`, the front envelope too, on windows of the pixel's own region.
fn filter_readings_against_their_neighbours(
    before: &[f32],
    o: &mut [f32],
    (w, h): (usize, usize),
    k: &Intrinsics,
    f: &RawLocalFilter,
    envelope: Option<FrontEnvelope<'_>>,
) {
    let regions = envelope.map(|e| e.regions.as_slice());
    let same_region = |p: usize, q: usize| regions.is_none_or(|r| r[p] == r[q]);
    let added = |o: &[f32], p: usize| before[p] <= 0.0 && o[p] > 0.0;
    let mut window = Vec::new();
    let mut changed = Vec::new();
    for p in (0..w * h).filter(|&p| added(o, p)) {
        let r = ((f.window_m * k.fx / o[p] as f64).round() as usize).clamp(1, w.max(h));
        let (py, px) = (p / w, p % w);
        let plane = envelope.and_then(|e| tangent_plane(k, e.normals, px, py));
        window.clear();
        for y in py.saturating_sub(r)..=(py + r).min(h - 1) {
            for x in px.saturating_sub(r)..=(px + r).min(w - 1) {
                let q = y * w + x;
                if added(o, q) && same_region(p, q) {
                    window.push(match &plane {
                        Some(t) => t.depth_on_ray(k.unproject(x as f64, y as f64, o[q] as f64)),
                        None => o[q],
                    });
                }
            }
        }
        if (o[p] - quantile_of(&mut window, f.quantile)) as f64 > f.tolerance_m {
            changed.push((p, 0.0));
        } else if envelope.is_some() {
            let near = quantile_of(&mut window, f.envelope_quantile);
            if near > 0.0 && o[p] > near {
                changed.push((p, near));
            }
        }
    }
    for (p, v) in changed {
        o[p] = v;
    }
}

/// The `q`-quantile of a non-empty window (the element at rank ⌊(len − 1) q⌋).
fn quantile_of(window: &mut [f32], q: f64) -> f32 {
    let i = ((window.len() - 1) as f64 * q) as usize;
    *window.select_nth_unstable_by(i, f32::total_cmp).1
}

/// The plane through a point with pixel `(x, y)`'s normal, to carry a neighbour's reading
/// to that pixel's ray: the depth z on the ray r with n·(z r) = n·X. `None` where the
/// normal is unknown or the ray grazes the plane (|n·r̂| ≤ 0.3, about 73° from the
/// normal), where that depth would swing with the normal's error.
fn tangent_plane(k: &Intrinsics, normals: &NormalMap, x: usize, y: usize) -> Option<TangentPlane> {
    let n = normals.at(y, x).map(f64::from);
    let ray = k.ray(x as f64, y as f64);
    let n_dot_ray = dot(n, ray);
    // Written so that a non-finite normal counts as unknown too.
    let faces_the_ray = n_dot_ray.abs() > 0.3 * norm(ray) * norm(n);
    faces_the_ray.then_some(TangentPlane {
        normal: n,
        n_dot_ray,
    })
}

/// A pixel's tangent plane's normal and its dot product with the pixel's ray.
struct TangentPlane {
    normal: [f64; 3],
    n_dot_ray: f64,
}

impl TangentPlane {
    /// The depth on the pixel's ray of the plane through `point` with this normal.
    fn depth_on_ray(&self, point: [f64; 3]) -> f32 {
        (dot(self.normal, point) / self.n_dot_ray) as f32
    }
}

/// How the raw readings of an attempt are trimmed before its solve. The sensor almost
/// never reads glass too near, but a reading through the glass lies behind the surface by
/// the layer mix times the depth behind it (the container's far wall: a few centimetres),
/// and the local filter keeps such readings where no surface return is near. The step is
/// fitted with a weak data weight (the normals' shape, anchored by all readings together
/// rather than pinned at each), readings more than [`RawTrim::tolerance_m`] behind the fit
/// are dropped, and the fit repeated: a one-sided trimmed fit that ends on the front
/// envelope of the readings that agree with the normals. At most [`RawTrim::rounds`]
/// rounds, and never below [`RawTrim::min_kept`] of the readings.
///
/// Only in the last-resort attempt, where the normals are trusted to shape the object:
/// measured with `a4t eval depth|manipulation --data /tmp/ds200` (README), oracle inputs,
/// RMSE all / contain 0.0085 / 0.0041 → 0.0063 / 0.0038 m (seed 2: 0.0183 / 0.0166 →
/// 0.0178 / 0.0164), pouring 88 → 98 %, stacking 56 → 78 % (seed 2: 91 → 96 %, 64 → 82 %;
/// a tall cup whose base a bowl hides read its far wall 6 cm behind on half its readings
/// and came out 2.7 cm deep). With [`RawReadings::EveryStep`] and predicted normals, whose
/// shape is 30–50° wrong, the fit drops good readings: 0.0344 / 0.0347 → 0.0360 / 0.0437,
/// so that attempt is not trimmed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawTrim {
    /// w_D of the fit (the step's own solve keeps the completion's, 1000 by default).
    pub fit_data_weight: f64,
    /// A reading this far behind the fit is dropped, m.
    pub tolerance_m: f64,
    /// Fits at most.
    pub rounds: usize,
    /// Fraction of the attempt's readings that must survive, else the round is not applied.
    pub min_kept: f64,
}

impl Default for RawTrim {
    fn default() -> Self {
        Self {
            fit_data_weight: 10.0,
            tolerance_m: 0.01,
            rounds: 4,
            min_kept: 0.2,
        }
    }
}

/// The observation `o` with the `added` readings behind the weak fit removed, round by
/// round ([`RawTrim`]).
fn trim_readings_behind_the_fit(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    mut o: DepthMap,
    mask: &LabelMap,
    added: &[bool],
    trim: &RawTrim,
) -> DepthMap {
    let fit_params = MultistepParams {
        completion: CompletionParams {
            data_weight: trim.fit_data_weight,
            ..params.completion
        },
        ..params.clone()
    };
    let unknown = mask.as_slice();
    for _ in 0..trim.rounds {
        let Ok(fit) = solve(ev, &fit_params, &o, mask, PoorlyAnchoredPolicy::Report) else {
            break;
        };
        let (obs, s) = (o.as_slice(), fit.as_slice());
        let readings: Vec<usize> = (0..obs.len())
            .filter(|&p| added[p] && unknown[p] != 0 && obs[p] > 0.0)
            .collect();
        let behind: Vec<usize> = readings
            .iter()
            .copied()
            .filter(|&p| s[p] > 0.0 && (obs[p] - s[p]) as f64 > trim.tolerance_m)
            .collect();
        let kept = readings.len() - behind.len();
        tracing::debug!(readings = readings.len(), behind = behind.len(), "raw trim");
        if behind.is_empty() || (kept as f64) < trim.min_kept * readings.len() as f64 {
            break;
        }
        for p in behind {
            o.as_mut_slice()[p] = 0.0;
        }
    }
    o
}

/// The unknowns connected (4-neighbours, through unknowns) to an observation: an observed
/// unknown or a pinned neighbour. A component cut off from every observation would make
/// the system singular (or drift to 0); its pixels wait for a later attempt.
fn anchored_unknowns(unknown: &[bool], obs: &[f32], w: usize, h: usize) -> Vec<bool> {
    let mut keep = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h)
        .filter(|&p| {
            unknown[p] && (obs[p] > 0.0 || neighbours(p, w, h).any(|q| !unknown[q] && obs[q] > 0.0))
        })
        .collect();
    for &p in &stack {
        keep[p] = true;
    }
    while let Some(p) = stack.pop() {
        for q in neighbours(p, w, h) {
            if unknown[q] && !keep[q] {
                keep[q] = true;
                stack.push(q);
            }
        }
    }
    keep
}

/// The non-target pixels that touch a target pixel across an occlusion boundary (either
/// pixel labelled occlusion): they are left out of the step (module doc).
pub(super) fn occlusion_cut(target: &[bool], occl: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut cut = vec![false; w * h];
    for p in 0..w * h {
        if !target[p] {
            continue;
        }
        for q in neighbours(p, w, h) {
            if !target[q] && (occl[p] || occl[q]) {
                cut[q] = true;
            }
        }
    }
    cut
}

/// Whether the raw reading of crop pixel `p` lies more than `raw_margin_m` in front of
/// the `table` plane along its ray (else it saw the table, or what lies behind it, through
/// the glass; a ray that misses the plane says nothing, and counts as not in front).
fn reads_in_front_of(
    table: &Plane,
    ev: &ObjectEvidence,
    params: &MultistepParams,
    p: usize,
) -> bool {
    let w = ev.mask.width();
    let (y, x) = ((p / w) as f64, (p % w) as f64);
    table
        .intersect_pixel(&ev.intrinsics, x, y)
        .is_some_and(|(zt, _)| (ev.raw_depth.as_slice()[p] as f64) < zt - params.raw_margin_m)
}

/// The depth of the object's front: the nearest tenth of its raw readings in front of the
/// table plane (the sensor almost never reads glass too near, DESIGN.md "Details worth
/// knowing"; readings at or behind the table saw it through the glass). `None` without
/// such a reading.
pub(super) fn object_front_depth(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table: Option<&Plane>,
) -> Option<f32> {
    let (mask, raw) = (ev.mask.as_slice(), ev.raw_depth.as_slice());
    let mut zs: Vec<f32> = (0..mask.len())
        .filter(|&p| mask[p] != 0 && raw[p] > 0.0)
        .filter(|&p| table.is_none_or(|t| reads_in_front_of(t, ev, params, p)))
        .map(|p| raw[p])
        .collect();
    if zs.is_empty() {
        return None;
    }
    let k = zs.len() / 10;
    let (_, near, _) = zs.select_nth_unstable_by(k, f32::total_cmp);
    Some(*near)
}

/// The farthest depth any surface of an object standing on `table` can have: the depth
/// at which the ray through the bottom of its mask meets the table (its contact, the front
/// of its footprint, or a table point behind that when the base is hidden or the object
/// does not stand on the table) plus its width in metres at that depth (a container's
/// footprint is about as deep as it is wide) plus `margin_m`. A point of an upright
/// cylinder of diameter D seen from above the table has z ≤ z_contact + D·cos(elevation),
/// so a pixel observed beyond this is the background past the silhouette. `None` without
/// a table plane or when the ray misses it.
pub(super) fn object_footprint_far_depth(
    ev: &ObjectEvidence,
    table: Option<&Plane>,
    margin_m: f64,
) -> Option<f64> {
    let table = table?;
    let (w, mask) = (ev.mask.width(), ev.mask.as_slice());
    let on: Vec<usize> = (0..mask.len()).filter(|&p| mask[p] != 0).collect();
    let bottom = on.iter().map(|&p| p / w).max()?;
    let (left, right) = on
        .iter()
        .fold((usize::MAX, 0), |(l, r), &p| (l.min(p % w), r.max(p % w)));
    let mut bottom_xs: Vec<usize> = on
        .iter()
        .filter(|&&p| p / w == bottom)
        .map(|&p| p % w)
        .collect();
    let mid = bottom_xs.len() / 2;
    let (_, &mut x, _) = bottom_xs.select_nth_unstable(mid);
    let (z_contact, _) = table.intersect_pixel(&ev.intrinsics, x as f64, bottom as f64)?;
    let width_m = (right - left + 1) as f64 * z_contact / ev.intrinsics.fx;
    Some(z_contact + width_m + margin_m)
}

/// Adds to `cut` the non-target pixels next to a target pixel whose observation lies
/// beyond `far`: the background seen past the object's silhouette, which no surface of the
/// object reaches, so a link to it is an occlusion edge whether or not a boundary label
/// says so (predicted boundaries miss most of them: the top of a tall cup linked to the
/// wall 2 m behind came out 0.5 m deep, `a4t eval depth --inputs predicted`, scene
/// 000022).
pub(super) fn cut_behind_the_object(
    cut: &mut [bool],
    target: &[bool],
    obs: &[f32],
    far: f64,
    (w, h): (usize, usize),
) {
    for p in (0..w * h).filter(|&p| target[p]) {
        for q in neighbours(p, w, h) {
            if !target[q] && obs[q] as f64 > far {
                cut[q] = true;
            }
        }
    }
}

/// One masked global optimisation on the crop.
fn solve(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    obs: &DepthMap,
    mask: &LabelMap,
    policy: PoorlyAnchoredPolicy,
) -> Result<DepthMap, DepthError> {
    let input = CompletionInput {
        intrinsics: &ev.intrinsics,
        observed_depth: obs,
        normals: &ev.normals,
        boundary_weight: params.solve_boundary_weight(&ev.boundary_weight),
        solve_mask: Some(mask),
    };
    let completion = CompletionParams {
        poorly_anchored: policy,
        ..params.completion
    };
    complete_depth(&input, &completion).map(|(d, _)| d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    /// A row of five pixels (fx = 125, cx = 2), so that an 8 mm window at about 1 m is one
    /// pixel either side.
    fn row_camera() -> Intrinsics {
        Intrinsics::try_new(ImageSize::new(5, 1), 125.0, 125.0, 2.0, 0.0).unwrap()
    }

    fn normals_of(n: [f32; 3]) -> NormalMap {
        NormalMap::try_new(ImageSize::new(5, 1), n.repeat(5)).unwrap()
    }

    /// The near depth the window's nearest reading (quantile 0); pixel 2 was observed
    /// before the readings came, so it is neither a reading nor in any window. Facing the
    /// camera, the tangent plane carries every reading to its own depth.
    #[test]
    fn test_readings_are_dropped_or_moved_to_their_windows_near_depth_by_hand() {
        let k = row_camera();
        let facing = normals_of([0.0, 0.0, -1.0]);
        let before = [0.0, 0.0, 0.5, 0.0, 0.0];
        let read = [1.00f32, 1.02, 0.5, 1.05, 1.01];
        let filter = RawLocalFilter {
            window_m: 0.008,
            quantile: 0.0,
            tolerance_m: 0.03,
            front_envelope: true,
            envelope_quantile: 0.0,
        };
        let run = |normals: Option<&NormalMap>, regions: [u8; 5]| {
            let mut o = read;
            let regions = LabelMap::try_new(ImageSize::new(5, 1), regions.to_vec()).unwrap();
            let envelope = normals.map(|normals| FrontEnvelope {
                normals,
                regions: &regions,
            });
            filter_readings_against_their_neighbours(
                &before,
                &mut o,
                (5, 1),
                &k,
                &filter,
                envelope,
            );
            o
        };
        // Pixel 1's window holds 1.00 and 1.02: 2 cm behind, within the tolerance, it moves
        // to 1.00. Pixel 3's holds 1.05 and 1.01: 4 cm behind, dropped. The others are their
        // windows' nearest and stay.
        let one = [1; 5];
        assert_eq!(run(Some(&facing), one), [1.00, 1.00, 0.5, 0.0, 1.01]);
        assert_eq!(run(None, one), [1.00, 1.02, 0.5, 0.0, 1.01]);
        // With the envelope, in a region of its own pixel 3 has no neighbour to be judged
        // against; without it the regions do not count.
        assert_eq!(
            run(Some(&facing), [1, 1, 1, 2, 1]),
            [1.00, 1.00, 0.5, 1.05, 1.01]
        );
        assert_eq!(run(None, [1, 1, 1, 2, 1]), [1.00, 1.02, 0.5, 0.0, 1.01]);
    }

    /// A normal that is unknown (zero, not finite) or seen edge-on gives no plane.
    #[test]
    fn test_no_tangent_plane_without_a_usable_normal() {
        let k = row_camera();
        for n in [[0.0, 0.0, 0.0], [f32::NAN, 0.0, -1.0], [1.0, 0.0, 0.0]] {
            assert!(tangent_plane(&k, &normals_of(n), 2, 0).is_none(), "{n:?}");
        }
        let plane = tangent_plane(&k, &normals_of([0.0, 0.0, -1.0]), 2, 0).unwrap();
        assert!((plane.depth_on_ray([0.1, 0.0, 0.7]) - 0.7).abs() < 1e-6);
    }

    /// Readings exactly on a plane whose depth falls by about 1 cm per pixel stay where
    /// they are with the plane's normal, and move up to the next pixel's depth if the
    /// window is taken as facing the camera.
    #[test]
    fn test_the_tangent_plane_keeps_a_slanted_surface_as_read() {
        let k = row_camera();
        // n·X = −1 with n = (−1.25, 0, −1): z = 1 / (1 + 0.01 (u − 2)).
        let n = [-1.25f64, 0.0, -1.0];
        let read: [f32; 5] =
            std::array::from_fn(|u| (1.0 / (1.0 + 0.01 * (u as f64 - 2.0))) as f32);
        let len = (n[0] * n[0] + n[2] * n[2]).sqrt();
        let slanted = normals_of([(n[0] / len) as f32, 0.0, (n[2] / len) as f32]);
        let facing = normals_of([0.0, 0.0, -1.0]);
        let filter = RawLocalFilter {
            quantile: 0.0,
            envelope_quantile: 0.0,
            ..RawLocalFilter::default()
        };
        let regions = LabelMap::try_new(ImageSize::new(5, 1), vec![1; 5]).unwrap();
        let run = |normals: &NormalMap| {
            let mut o = read;
            let envelope = Some(FrontEnvelope {
                normals,
                regions: &regions,
            });
            filter_readings_against_their_neighbours(
                &[0.0; 5],
                &mut o,
                (5, 1),
                &k,
                &filter,
                envelope,
            );
            o
        };
        for (got, want) in run(&slanted).iter().zip(&read) {
            assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        }
        // Facing the camera, each pixel's nearest neighbour is the one to its right.
        let facing = run(&facing);
        for u in 0..4 {
            assert_eq!(facing[u], read[u + 1], "pixel {u}");
        }
        assert_eq!(facing[4], read[4]);
    }
}
