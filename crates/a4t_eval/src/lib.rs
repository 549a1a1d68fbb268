//! Metrics and benchmark tables of a4t, exactly as DESIGN.md ("Metrics") defines them.
//!
//! - [`depth`]: RMSE, REL, MAE, δ1.05/δ1.10/δ1.25 on mask ∧ valid ground truth, per image
//!   then averaged over images, per region (all, contain, wrap-grasp, support): the paper's
//!   Table II.
//! - [`normals`]: mean and median angular error and % within 11.25°, 22.5°, 30°.
//! - [`fmeasure`]: the weighted F-measure F^w_β of Margolin et al. (CVPR 2014), with the
//!   exact Euclidean distance transform and MATLAB-`imfilter` Gaussian it needs, per
//!   affordance class: the paper's Table I.
//! - [`boundary`]: per-class IoU of boundary label maps.
//! - [`region`]: IoU of a predicted region with a mask (detections against the glass).
//! - [`table`]: a small generic table printed to the terminal and written as JSON and Markdown.
//!
//! ```
//! use a4t_core::{DepthMap, ImageSize, LabelMap};
//! use a4t_eval::depth::{DepthAccumulator, DepthRegion};
//! let s = ImageSize::new(2, 1);
//! let gt = DepthMap::try_new(s, vec![1.0, 2.0])?;
//! let pred = DepthMap::try_new(s, vec![1.1, 0.0])?; // 0 = missing: a failure
//! let labels = LabelMap::try_new(s, vec![1, 2])?; // contain, wrap-grasp
//! let mut acc = DepthAccumulator::new();
//! acc.add_image(&pred, &gt, &labels)?;
//! let all = acc.mean(DepthRegion::All).expect("pixels");
//! assert!((all.mae_m - (0.1 + 2.0) / 2.0).abs() < 1e-6);
//! assert_eq!(all.delta_125_pct, 50.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Where to start reading: [`depth::DepthMetrics::compute`], [`fmeasure::weighted_f_measure`].

pub mod boundary;
pub mod depth;
pub mod error;
pub mod fmeasure;
pub mod normals;
pub mod region;
pub mod table;

pub use error::EvalError;
