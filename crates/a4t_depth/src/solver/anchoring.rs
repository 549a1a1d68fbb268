//! Which unknowns are anchored by observations.
//!
//! The tangent term `(P_q − P_p)·n_p` is homogeneous in D: it fixes a surface's shape but
//! not its scale, and the smoothness term (w_S² = 1e-6) is far too weak to carry it
//! (DESIGN.md). A connected set of unknowns whose strong links (tangent rows with
//! weight² ≥ `anchor_min_weight_sq`) reach no observed or reliable pixel is therefore held
//! only by the smoothness term, and depth2depth's solution there drifts towards 0. This
//! module finds those sets. (Unknowns with no strong link at all are a smoothness membrane
//! between their neighbours and are not reported.)

use super::assembly::{ABSENT, FIXED, Roles};
use super::problem::Problem;
use serde::{Deserialize, Serialize};

/// One region of unknowns that no observation anchors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoorlyAnchoredRegion {
    /// Pixels in the region.
    pub pixels: usize,
    /// Bounding box: first row, first column, last row, last column (inclusive).
    pub bbox_yx: [usize; 4],
    /// A pixel of the region `(y, x)`.
    pub seed_yx: [usize; 2],
    /// Mean solved depth in the region (metres), to compare with `surround_depth_m`.
    pub mean_depth_m: f64,
    /// Median solved depth of the 4-neighbours just outside the region (metres; 0 if none):
    /// a region much nearer than its surround has drifted.
    pub surround_depth_m: f64,
}

/// The anchoring diagnostics of a solve.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AnchoringReport {
    /// Unknown pixels reached from an observation through strong links.
    pub anchored_pixels: usize,
    /// Unknown pixels that are not.
    pub poorly_anchored_pixels: usize,
    /// Their regions (4-connected), largest first.
    pub regions: Vec<PoorlyAnchoredRegion>,
}

/// Finds the unknowns of `roles` that no observation anchors. Anchors are unknowns with
/// an observation and unknowns with a strong link to a fixed pixel; anchoring spreads
/// through strong links between unknowns.
pub(crate) fn analyse(problem: &Problem, roles: &Roles, min_w2: f64) -> Vec<bool> {
    let (w, h) = (problem.size.width, problem.size.height);
    let n = w * h;
    let mut anchored = vec![false; n];
    let mut stack = Vec::new();
    let role = &roles.index;
    let is_unknown = |p: usize| role[p] < FIXED;
    for &p in &roles.pixels {
        let p = p as usize;
        let mut a = problem.obs[p] > 0.0;
        if !a {
            for_neighbours(p, w, h, |q| {
                if role[q] == FIXED && problem.strong_link(p, q, min_w2) {
                    a = true;
                }
            });
        }
        if a {
            anchored[p] = true;
            stack.push(p);
        }
    }
    while let Some(p) = stack.pop() {
        for_neighbours(p, w, h, |q| {
            if is_unknown(q) && !anchored[q] && problem.strong_link(p, q, min_w2) {
                anchored[q] = true;
                stack.push(q);
            }
        });
    }
    // Fixed and absent pixels are not unknowns: mark them "anchored" so that only poorly
    // anchored unknowns stay false. An unknown without any strong link is held by the
    // smoothness term alone: a membrane interpolating its neighbours, which does not drift
    // (only a region whose shape the tangent term holds has a free scale), so it counts as
    // anchored too.
    for p in 0..n {
        if role[p] == FIXED || role[p] == ABSENT {
            anchored[p] = true;
        } else if !anchored[p] {
            let mut linked = false;
            for_neighbours(p, w, h, |q| {
                if role[q] != ABSENT && problem.strong_link(p, q, min_w2) {
                    linked = true;
                }
            });
            if !linked {
                anchored[p] = true;
            }
        }
    }
    anchored
}

/// Groups the poorly anchored unknowns into 4-connected regions and describes them.
pub(crate) fn report(
    problem: &Problem,
    anchored: &[bool],
    depth: &[f64],
    unknowns: usize,
) -> AnchoringReport {
    let (w, h) = (problem.size.width, problem.size.height);
    let mut seen = vec![false; w * h];
    let mut regions = Vec::new();
    let mut poorly = 0;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if anchored[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut count, mut sum) = (0usize, 0.0f64);
        let mut bbox = [usize::MAX, usize::MAX, 0, 0];
        let mut surround = Vec::new();
        while let Some(p) = stack.pop() {
            count += 1;
            sum += depth[p];
            let (y, x) = (p / w, p % w);
            bbox = [
                bbox[0].min(y),
                bbox[1].min(x),
                bbox[2].max(y),
                bbox[3].max(x),
            ];
            for_neighbours(p, w, h, |q| {
                if anchored[q] {
                    surround.push(depth[q]);
                } else if !seen[q] {
                    seen[q] = true;
                    stack.push(q);
                }
            });
        }
        poorly += count;
        surround.retain(|d| *d > 0.0);
        surround.sort_by(f64::total_cmp);
        let surround_depth_m = surround.get(surround.len() / 2).copied().unwrap_or(0.0);
        regions.push(PoorlyAnchoredRegion {
            pixels: count,
            bbox_yx: bbox,
            seed_yx: [start / w, start % w],
            mean_depth_m: sum / count as f64,
            surround_depth_m,
        });
    }
    regions.sort_by_key(|r| std::cmp::Reverse(r.pixels));
    AnchoringReport {
        anchored_pixels: unknowns.saturating_sub(poorly),
        poorly_anchored_pixels: poorly,
        regions,
    }
}

/// Calls `f` for each in-image 4-neighbour of pixel `p`.
#[inline]
pub(crate) fn for_neighbours(p: usize, w: usize, h: usize, mut f: impl FnMut(usize)) {
    let (y, x) = (p / w, p % w);
    if x > 0 {
        f(p - 1);
    }
    if x + 1 < w {
        f(p + 1);
    }
    if y > 0 {
        f(p - w);
    }
    if y + 1 < h {
        f(p + w);
    }
}
