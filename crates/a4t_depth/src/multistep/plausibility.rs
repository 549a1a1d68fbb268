//! Whether an object's reconstructed depth is physically possible, judged without ground
//! truth, so that the multi-step reconstruction can fall back to the one-step solve where
//! its evidence (predicted boundaries, masks, affordances) misled it.
//!
//! A container stands on the table and the sensor reads glass from behind, almost never
//! in front (DESIGN.md "Details worth knowing": ≈ 0 % of transparent pixels read too
//! shallow; most read the background through the object). So on the object's pixels a
//! reconstruction is implausible where its 3D point
//! - lies behind the table plane (below the table) by more than `table_tol_m`,
//! - lies more than `max_height_m` above the table (no container of the kind is taller),
//! - or lies behind the raw reading of that pixel by more than `raw_tol_m` — except on
//!   the contain region, whose visible surface (the inner wall and floor) lies behind the
//!   front wall's glass, which the sensor may read.
//!
//! Pixels without depth are counted but not held against a result: the frame's hole fill
//! solves them afterwards from what surrounds them.

use super::ObjectEvidence;
use a4t_core::DepthMap;
use a4t_core::labels::Affordance;

/// Tolerances of the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlausibilityParams {
    /// Points this far below the table plane still count as on it (metres; sensor noise
    /// and the plane fit).
    pub table_tol_m: f64,
    /// Tallest plausible container (metres above the table).
    pub max_height_m: f64,
    /// A reconstruction may lie this far behind a raw reading (metres; the D4xx noise at
    /// 1 m is a few mm, so 2 cm is several sigma).
    pub raw_tol_m: f64,
    /// The multi-step result is replaced when more than this fraction of the object's
    /// pixels is implausible and the one-step result is clearly better.
    pub max_violations: f64,
}

impl Default for PlausibilityParams {
    fn default() -> Self {
        Self {
            table_tol_m: 0.01,
            max_height_m: 0.35,
            raw_tol_m: 0.02,
            max_violations: 0.05,
        }
    }
}

/// Fractions of an object's pixels that break each rule.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Plausibility {
    /// Below the table.
    pub below_table: f64,
    /// Higher above the table than any container.
    pub too_high: f64,
    /// Behind the raw reading.
    pub behind_raw: f64,
    /// Without depth.
    pub missing: f64,
}

impl Plausibility {
    /// The fraction of pixels that break a rule (each pixel counted once; missing depth
    /// is not a violation).
    pub fn violations(&self) -> f64 {
        self.below_table + self.too_high + self.behind_raw
    }
}

/// Checks `depth` (the crop's depth, as a trace holds it) on the object's pixels.
pub fn assess(ev: &ObjectEvidence, depth: &DepthMap, p: &PlausibilityParams) -> Plausibility {
    let (w, h) = (ev.mask.width(), ev.mask.height());
    let mut counts = [0usize; 4];
    let mut n = 0usize;
    for y in 0..h {
        for x in 0..w {
            if ev.mask.get(y, x) == 0 {
                continue;
            }
            n += 1;
            let d = depth.get(y, x);
            if !(d.is_finite() && d > 0.0) {
                counts[3] += 1;
                continue;
            }
            let raw = ev.raw_depth.get(y, x);
            let behind_glass = ev.affordance.get(y, x) == Affordance::Contain as u8;
            if raw > 0.0 && !behind_glass && (d - raw) as f64 > p.raw_tol_m {
                counts[2] += 1;
                continue;
            }
            if let Some(t) = &ev.table {
                // Height above the table, positive on the camera's side of it.
                let point = ev.intrinsics.unproject(x as f64, y as f64, d as f64);
                let camera_side = t.offset.signum();
                let height = t.signed_distance(point) * camera_side;
                if height < -p.table_tol_m {
                    counts[0] += 1;
                } else if height > p.max_height_m {
                    counts[1] += 1;
                }
            }
        }
    }
    let f = |c: usize| c as f64 / n.max(1) as f64;
    Plausibility {
        below_table: f(counts[0]),
        too_high: f(counts[1]),
        behind_raw: f(counts[2]),
        missing: f(counts[3]),
    }
}
