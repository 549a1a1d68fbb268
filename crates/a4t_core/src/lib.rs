//! Core types of a4t: image sizes, typed images (depth in metres, normals, labels),
//! camera intrinsics, poses, point clouds and RGB-D frames.
//!
//! Conventions (see `DESIGN.md`): camera frame is OpenCV's (x right, y down, z forward),
//! lengths in metres, images stored row-major HWC and indexed `(y, x)`. Depth `0` or a
//! non-finite value means "no measurement". Normals are unit vectors in the camera frame
//! that point towards the camera; ClearGrasp's files use x right, y up, z towards the
//! camera and are converted in [`normals`] only.
//!
//! Where to start reading: [`image::Image`], [`camera::Intrinsics`], [`frame::RgbdFrame`].
//! This crate has no heavy dependencies on purpose: everything else builds on it.

pub mod camera;
pub mod error;
pub mod frame;
pub mod geometry;
pub mod image;
pub mod labels;
pub mod normals;
pub mod pointcloud;
pub mod pose;

pub use camera::Intrinsics;
pub use error::{CoreError, SizeMismatch};
pub use frame::RgbdFrame;
pub use geometry::{Iso3, Vec3};
pub use image::{DepthMap, Image, ImageSize, LabelMap, NormalMap, RgbImage};
pub use pointcloud::PointCloud;
pub use pose::Pose;
