//! The crate's error: bad input that makes a whole frame unusable. A single object without
//! a proposal is not an error but a [`crate::NoProposal`] reason.

use a4t_core::{CoreError, SizeMismatch};

/// What can go wrong before any proposal is computed.
#[derive(Debug, thiserror::Error)]
pub enum ManipError {
    /// An input map does not have the intrinsics' size (or the true instance map's).
    #[error(transparent)]
    SizeMismatch(#[from] SizeMismatch),
    /// A configuration value is out of range.
    #[error("configuration key {key} = {value}: {reason}")]
    InvalidConfig {
        /// The key, as in the serde form.
        key: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// A pose (input transform or annotation) or the intrinsics are invalid.
    #[error(transparent)]
    Core(#[from] CoreError),
}
