//! Readers and writers for a4t's files.
//!
//! Every reader returns an [`IoError`] that names the file and what is wrong with it;
//! every writer writes to a temporary name beside the target and renames it, so a crash
//! never leaves a half-written file ([`atomic`]).
//!
//! - [`png`]: 8-bit RGB and label PNGs (JPEG read too), 16-bit depth PNGs with a depth scale.
//! - [`exr`]: OpenEXR float depth (`Y`, else ClearGrasp's `R`) and 3-channel float images
//!   (normals); half or float samples in, deterministic float32 ZIP files out.
//! - [`hdf5`]: float and integer datasets of HDF5 files as h5py writes them (ClearGrasp's
//!   normals for depth2depth), pure Rust.
//! - [`npy`]: NumPy `.npy` float32 arrays (depth2depth fixtures, ClearGrasp normals).
//! - [`ply`]: PLY point clouds with optional colours and normals (binary LE out; binary LE
//!   and ASCII in).
//! - [`intrinsics`]: camera intrinsics from ClearGrasp's YAML, Open3D's JSON or a4t's JSON.
//! - [`pose`]: JSON lists of named poses.
//! - [`cleargrasp`]: both ClearGrasp dataset layouts (real and synthetic), converted to
//!   a4t's conventions on load.
//! - [`dataset`]: a4t's own dataset format (written by `a4t synth`).
//! - [`config`]: TOML configurations (`base = "other.toml"` chains) and their one error
//!   type, for the generator's, training and detector configs.
//!
//! Where to start reading: [`cleargrasp::ClearGraspDataset`] for data, [`atomic`] for how
//! every file is written.

pub mod atomic;
pub mod cleargrasp;
pub mod config;
pub mod dataset;
pub mod error;
pub mod exr;
pub mod hdf5;
pub mod intrinsics;
pub mod npy;
pub mod ply;
pub mod png;
pub mod pose;

pub use error::IoError;
