//! The reconstruction methods of the paper's Table II as one enum, so that the pipeline,
//! the evaluation and the CLI name a method and never special-case one.
//!
//! Dependencies run one way: [`crate::evidence`] ← [`crate::baselines`] ←
//! [`crate::multistep`] ← this module.

use crate::DepthError;
use crate::baselines::{self, FrameInput};
use crate::evidence::{PreparedEvidence, SceneEvidence};
use crate::multistep::{self, MultistepParams, ReconstructionTrace};
use a4t_core::DepthMap;

/// The methods of the paper's Table II (Jiang et al., RA-L 2022).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Raw sensor depth.
    RawDepth,
    /// DeepCompletion-style one-step solve with raw transparent depth kept
    /// ([`baselines::deep_completion_style`]).
    DeepCompletion,
    /// ClearGrasp-style one-step solve with transparent depth removed
    /// ([`baselines::cleargrasp_style`]).
    ClearGrasp,
    /// a4t's multi-step, affordance-guided reconstruction ([`crate::multistep`]).
    A4t,
}

/// What a method made of a frame.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// The method.
    pub method: Method,
    /// The frame's depth, metres, 0 = none; never NaN.
    pub depth: DepthMap,
    /// One trace per object the multi-step method reconstructed (empty for the one-step
    /// methods).
    pub traces: Vec<ReconstructionTrace>,
    /// Objects that fell back to the one-step whole-frame solve, with the reason.
    pub fallbacks: Vec<(u8, String)>,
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

    /// The short name in files and on the command line (`raw_depth`, `deep_completion`,
    /// `clear_grasp`, `a4t`), as serde writes it.
    pub const fn key(self) -> &'static str {
        match self {
            Method::RawDepth => "raw_depth",
            Method::DeepCompletion => "deep_completion",
            Method::ClearGrasp => "clear_grasp",
            Method::A4t => "a4t",
        }
    }

    /// Runs the method on a frame whose evidence is already prepared (the B_p and opaque
    /// depth of `prepared` serve every method).
    pub fn reconstruct(
        self,
        scene: &SceneEvidence<'_>,
        prepared: &PreparedEvidence,
        params: &MultistepParams,
    ) -> Result<Reconstruction, DepthError> {
        let frame = FrameInput {
            boundary_weight: Some(&prepared.boundary_weight),
            ..FrameInput::from(scene)
        };
        let one_step = |depth| Reconstruction {
            method: self,
            depth,
            traces: Vec::new(),
            fallbacks: Vec::new(),
        };
        match self {
            Method::RawDepth => Ok(one_step(baselines::raw_depth(&frame))),
            Method::DeepCompletion => {
                baselines::deep_completion_style(&frame, &params.completion).map(one_step)
            }
            Method::ClearGrasp => {
                baselines::cleargrasp_style(&frame, &params.completion).map(one_step)
            }
            Method::A4t => {
                let r = multistep::reconstruct_prepared(scene, prepared, params)?;
                Ok(Reconstruction {
                    method: self,
                    depth: r.depth,
                    traces: r.traces,
                    fallbacks: r.fallbacks,
                })
            }
        }
    }

    /// Prepares the frame's evidence and runs the method; only the depth is returned. The
    /// baselines use `params.completion`; B defaults to
    /// [`crate::evidence::boundary_weight_from_labels`] of the scene's boundary map.
    pub fn run(
        self,
        scene: &SceneEvidence<'_>,
        params: &MultistepParams,
    ) -> Result<DepthMap, DepthError> {
        let prepared = scene.prepare()?;
        self.reconstruct(scene, &prepared, params).map(|r| r.depth)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

impl std::str::FromStr for Method {
    type Err = String;

    /// Parses [`Method::key`] (also `cleargrasp` and `raw`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "raw_depth" | "raw" => Ok(Method::RawDepth),
            "deep_completion" => Ok(Method::DeepCompletion),
            "clear_grasp" | "cleargrasp" => Ok(Method::ClearGrasp),
            "a4t" => Ok(Method::A4t),
            other => Err(format!(
                "unknown method `{other}` (expected raw_depth, deep_completion, clear_grasp or a4t)"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_keys_parse_back_and_match_serde() {
        for m in Method::ALL {
            assert_eq!(m.key().parse::<Method>().unwrap(), m);
            assert_eq!(
                serde_json::to_string(&m).unwrap(),
                format!("\"{}\"", m.key())
            );
        }
        assert!("depth2depth".parse::<Method>().is_err());
    }
}
