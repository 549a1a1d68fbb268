//! Neural networks of a4t on libtorch through `tch` (the only crate of the workspace that
//! sees libtorch).
//!
//! - [`backbone::resnet`]: ResNet-18/34/50 and small variants with torchvision's parameter
//!   names, returning C2–C5, with dilation for DeepLab's atrous backbone.
//! - [`seg`]: DeepLabv3+ and its normals and boundary models with their losses.
//! - [`roi_align`]: torchvision-exact RoIAlign as two matrix products per box.
//! - [`det`]: anchors, box coding, NMS, RPN head, matcher and proposals, and the RoI heads of
//!   the hierarchical AffordanceNet (box, affordance classification, masks, fusion).
//! - [`checkpoint`]: safetensors checkpoints with the configuration embedded.
//! - [`model`]: which network at what size ([`model::ModelConfig`], resolved per task into
//!   a [`model::Network`]): all that inference reads of a checkpoint's configuration.
//! - [`train`]: training of the three networks, normals, boundaries and the AffordanceNet
//!   (TOML configuration with `base =`, seeded data pipeline and augmentation, SGD/AdamW,
//!   validation, checkpoints, resume, logs; one task per network in `train/tasks/`).
//! - [`infer`]: the three trained networks at any frame size (normals, boundaries, and the
//!   AffordanceNet's detections with their affordance masks).
//! - [`device::default_device`]: CUDA when libtorch sees a GPU, else the CPU.
//!
//! Where to start reading: [`backbone::ResNetConfig`], then [`backbone::ResNet`].
//!
//! Building needs libtorch 2.11: run `scripts/setup-libtorch.sh` once (a lean CPU install in
//! `.venv`); `.cargo/config.toml` points `LIBTORCH` there and `build.rs` sets the rpath.

pub mod backbone;
pub mod checkpoint;
pub mod det;
pub mod device;
pub mod error;
pub mod infer;
pub mod layers;
pub mod model;
pub mod roi_align;
pub mod seg;
pub mod train;

pub use device::default_device;
pub use error::{NetsError, Result};
