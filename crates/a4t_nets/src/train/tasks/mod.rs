//! The trainable tasks: one [`crate::train::Task`] per network.

pub mod affordance;
pub mod boundaries;
pub mod glass;
pub mod normals;

pub use affordance::AffordanceTask;
pub use boundaries::BoundariesTask;
pub use glass::GlassTask;
pub use normals::NormalsTask;
