//! Depth reconstruction for a4t.
//!
//! Where to start reading: [`solver`] — the depth2depth global optimisation (Zhang &
//! Funkhouser, CVPR 2018) as ClearGrasp uses it, solved with faer's sparse Cholesky:
//! [`solver::complete_depth`] with a [`solver::CompletionInput`] and
//! [`solver::CompletionParams`]; [`solver::dropin`] replaces the depth2depth program.
//! The multi-step, affordance-guided reconstruction and the baselines build on it:
//! [`evidence`] (one frame's inputs, prepared once) ← [`baselines`] ← [`multistep`] ←
//! [`method`] ([`Method`] names all four for the pipeline and the evaluation).
//!
//! Errors: one enum for the crate, [`DepthError`] ([`SolveError`] is the same type).

pub mod baselines;
pub mod error;
pub mod evidence;
pub mod method;
pub mod multistep;
pub mod solver;

pub use error::{DepthError, SolveError};
pub use evidence::{PreparedEvidence, SceneEvidence};
pub use method::{Method, Reconstruction};
pub use solver::{
    CompletionInfo, CompletionInput, CompletionParams, PoorlyAnchoredPolicy, SolveStrategy,
    complete_depth,
};
