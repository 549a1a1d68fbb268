//! Knobs of the global optimisation, with named presets.

use crate::DepthError;
use serde::{Deserialize, Serialize};

/// How the linear system is solved. Every strategy minimises the same energy; they differ
/// in which pixels enter the sparse factorisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SolveStrategy {
    /// One sparse Cholesky factorisation of the whole image's normal equations, as
    /// depth2depth does. The reference ("naive") solve the benchmark compares against.
    FullImage,
    /// Factor only the pixels without an observation plus a `ring_px`-wide (4-neighbour
    /// distance) ring of observed pixels around them; the observed pixels (ring included)
    /// are well conditioned (every one carries the data weight) and are solved by Jacobi-
    /// preconditioned conjugate gradients. Both overlapping blocks are alternated
    /// (alternating Schwarz, the factorisation reused) until no depth feeding the factored
    /// block moves by more than `tolerance_m`, so the result converges to
    /// [`SolveStrategy::FullImage`]'s, not to an approximation of it.
    Decomposed {
        /// Width of the ring of observed pixels factored with the holes; 0: by the image
        /// width ([`SolveStrategy::auto_ring_px`]).
        ring_px: usize,
        /// At most this many sweeps (one CG solve and one triangular solve each).
        max_sweeps: usize,
        /// Stop when no depth moved by more than this in a sweep (metres).
        tolerance_m: f64,
    },
}

impl SolveStrategy {
    /// The default decomposed solve, its ring by the image width (`ring_px: 0`).
    pub const DECOMPOSED: Self = Self::Decomposed {
        ring_px: 0,
        max_sweeps: 8,
        tolerance_m: 1e-7,
    };

    /// The ring of the default solve for an image `width` pixels wide: 2 px per 640 px
    /// (2 below 960, 4 at 1280, 6 at 1920). A narrower ring factors fewer unknowns and
    /// needs more sweeps; since the CG stores each link once and runs every pass in parallel
    /// (half the time per iteration) the sweeps are cheap enough for 2 px. Measured with the lean drop-in on
    /// the 640x360 fixtures (in process, 8 interleaved runs, median): 4 px → 2 px, frame 080
    /// 0.199 → 0.191 s, frame 123 0.229 → 0.177 s (1 px: 0.197, 0.178), output PNG
    /// byte-identical; at 1280x720 (`a4t bench complete --ring`, 2 interleaved runs) 4 px
    /// against 8: frame 080 0.90–1.04 s against 0.91–0.94 s, frame 123 1.11–1.23 s against
    /// 1.67–1.80 s (2 px: 1.20–1.25 s on both).
    pub fn auto_ring_px(width: usize) -> usize {
        2 * (width as f64 / 640.0).round().max(1.0) as usize
    }
}

/// What to do with regions of unknowns that no observation anchors (see
/// [`crate::solver::AnchoringReport`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoorlyAnchoredPolicy {
    /// Return depth2depth's solution there (it drifts towards 0) and report the regions
    /// in [`crate::solver::CompletionInfo::anchoring`] (and a `tracing` warning).
    Report,
    /// Return the solution but set those regions to 0 ("no depth"), reported as above.
    SetZero,
    /// Fail with [`DepthError::PoorlyAnchored`].
    Fail,
}

/// Weights of the energy and how to solve it. `Default` = depth2depth's flags as ClearGrasp
/// passes them (`-inertia_weight 1000 -smoothness_weight 0.001 -tangent_weight 1`), solved
/// with [`SolveStrategy::DECOMPOSED`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompletionParams {
    /// w_D, depth2depth's `-inertia_weight`: residual weight of every observed pixel.
    pub data_weight: f64,
    /// w_S, depth2depth's `-smoothness_weight`: weight of `D_q − D_p` for every ordered
    /// 4-neighbour pair.
    pub smoothness_weight: f64,
    /// depth2depth's `-tangent_weight`: the normal term is `tangent_weight · fx · B_p ·
    /// (P_q − P_p)·n_p`.
    pub tangent_weight: f64,
    /// How the linear system is solved.
    pub strategy: SolveStrategy,
    /// A 4-neighbour link counts as anchoring when its tangent weight squared,
    /// `(tangent_weight · fx · B)²`, is at least this (the smoothness term alone, 2·w_S² =
    /// 2e-6 by default, cannot hold a region's scale: see DESIGN.md).
    pub anchor_min_weight_sq: f64,
    /// What to do with regions that no observation anchors.
    pub poorly_anchored: PoorlyAnchoredPolicy,
}

impl CompletionParams {
    /// depth2depth's weights as ClearGrasp uses them, solved exactly but fast
    /// ([`SolveStrategy::DECOMPOSED`]). Same as `Default`.
    pub const CLEARGRASP: Self = Self {
        data_weight: 1000.0,
        smoothness_weight: 0.001,
        tangent_weight: 1.0,
        strategy: SolveStrategy::DECOMPOSED,
        anchor_min_weight_sq: 1e-3,
        poorly_anchored: PoorlyAnchoredPolicy::Report,
    };

    /// The same energy solved as depth2depth does: one factorisation of the whole image.
    pub const CLEARGRASP_FULL_IMAGE: Self = Self {
        strategy: SolveStrategy::FullImage,
        ..Self::CLEARGRASP
    };

    /// Checks that every weight is finite and in range.
    pub fn validate(&self) -> Result<(), DepthError> {
        const MIN_WEIGHT: f64 = 1e-6;
        const MAX_WEIGHT: f64 = 1e6;
        let check = |name, value: f64, ok: bool, reason| {
            if ok {
                Ok(())
            } else {
                Err(DepthError::InvalidParams {
                    name,
                    value,
                    reason,
                })
            }
        };
        // The energy depends on the ratios of the weights only; beyond 1e6 between terms
        // the system is so ill-conditioned that the iterative part of the solve stalls
        // (issue #13: -tangent_weight 1e10 took 24 s), and no use needs it (ClearGrasp:
        // 1000, 0.001, 1).
        let in_range =
            |w: f64| w.is_finite() && (w == 0.0 || (MIN_WEIGHT..=MAX_WEIGHT).contains(&w));
        let w = self.data_weight;
        check(
            "data_weight",
            w,
            in_range(w) && w > 0.0,
            "in [1e-6, 1e6] (ClearGrasp: 1000)",
        )?;
        let w = self.smoothness_weight;
        check(
            "smoothness_weight",
            w,
            in_range(w),
            "0 or in [1e-6, 1e6] (ClearGrasp: 0.001)",
        )?;
        let w = self.tangent_weight;
        check(
            "tangent_weight",
            w,
            in_range(w),
            "0 or in [1e-6, 1e6] (ClearGrasp: 1)",
        )?;
        let w = self.anchor_min_weight_sq;
        check(
            "anchor_min_weight_sq",
            w,
            w.is_finite() && w >= 0.0,
            "finite and >= 0",
        )?;
        if let SolveStrategy::Decomposed { tolerance_m, .. } = self.strategy {
            check(
                "strategy.tolerance_m",
                tolerance_m,
                tolerance_m.is_finite() && tolerance_m > 0.0,
                "finite and > 0",
            )?;
        }
        Ok(())
    }
}

impl Default for CompletionParams {
    fn default() -> Self {
        Self::CLEARGRASP
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_auto_ring_grows_with_the_image_width() {
        let ring = SolveStrategy::auto_ring_px;
        assert_eq!([ring(160), ring(640), ring(900)], [2, 2, 2]);
        assert_eq!([ring(1280), ring(1920), ring(3840)], [4, 6, 12]);
    }
}
