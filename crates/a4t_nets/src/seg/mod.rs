//! Dense prediction networks: DeepLabv3+ and its two a4t models (surface normals, boundaries).

pub mod deeplab;
pub mod heads;

pub use deeplab::{DeepLabConfig, DeepLabV3Plus};
pub use heads::{
    ANGULAR_LOSS_MAX_COS, BoundaryLoss, BoundaryNet, GLASS_CLASSES, GlassNet, NormalsNet,
    angular_loss, boundary_loss, cosine_loss, glass_loss,
};
