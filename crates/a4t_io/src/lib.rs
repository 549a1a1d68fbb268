//! Readers and writers for a4t's files.
//!
//! Every reader returns an [`IoError`] that names the file and what is wrong with it;
//! every writer writes to a temporary name beside the target and renames it, so a crash
//! never leaves a half-written file ([`atomic`]).
//!
//! - [`png`]: 8-bit RGB and label PNGs (JPEG read too), 16-bit depth PNGs with a depth scale.
//! - [`exr`]: OpenEXR float depth and 3-channel float images (normals).
//! - [`npy`]: NumPy `.npy` float32 arrays (depth2depth fixtures, ClearGrasp normals).

pub mod atomic;
pub mod error;
pub mod exr;
pub mod npy;
pub mod png;

pub use error::IoError;
