//! Backbones that return multi-scale feature maps (C2–C5) for the dense and detection heads.

pub mod resnet;

pub use resnet::{BlockKind, FeatureSpec, ResNet, ResNetConfig, ResNetFeatures};
