//! Success of proposals against a synthetic scene's exact geometry: the paper's Table III
//! [A4T, Sec. V-C] without a robot.
//!
//! - [`solid`]: the generator's container solids, queried in their object frames;
//! - [`criteria`]: one geometric criterion per task, each tolerance named and reasoned;
//! - [`score`]: which attempts a scene poses, which perceived instance answers which true
//!   object, and the per-task counts ([`score_frame`]).
//!
//! - [`physics`] (feature `physics`): the pour and stack proposals acted out in rapier3d
//!   against the exact containers (candies poured, the held cup released).

pub mod criteria;
#[cfg(feature = "physics")]
pub mod physics;
pub mod score;
pub mod solid;

pub use criteria::{
    CriteriaConfig, PickCheck, PourCheck, StackCheck, check_pick, check_pour, check_stack,
};
#[cfg(feature = "physics")]
pub use score::score_frame_with_physics;
pub use score::{SceneScore, TaskScore, Truth, match_instances, score_frame};
pub use solid::{Section, TrueContainer};
