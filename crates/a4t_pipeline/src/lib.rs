//! The whole a4t pipeline in-process: one RGB-D frame → objects with their affordance maps
//! → completed depth (and, with the manipulation crate, gripper poses).
//!
//! Data flows one way (DESIGN.md "Pipeline"): frame → [`perception`] (normals, boundaries
//! and B_p, objects with instance and affordance maps) → evidence prepared once per frame
//! (opaque depth, table plane, B_p: [`a4t_depth::evidence`]) → reconstruction by one
//! [`Method`] → [`FrameResult`].
//!
//! Perception is a seam ([`Perceive`]): [`OraclePerception`] reads a synthetic scene's
//! ground truth, `NetworkPerception` (feature `nets`, on by default) runs the three
//! trained networks, and [`MixedPerception`] takes each part from either, so every stage
//! can be measured alone. [`eval`] scores any perception with the paper's Table II.
//!
//! # The robot loop
//!
//! Load the networks once, then call [`Pipeline::run`] per frame; no files are involved.
//!
//! ```no_run
//! # #[cfg(feature = "nets")]
//! # fn main() -> Result<(), a4t_pipeline::PipelineError> {
//! use a4t_core::{DepthMap, ImageSize, Intrinsics, RgbImage, RgbdFrame};
//! use a4t_pipeline::{NetworkPerception, NetworkWeights, Pipeline, PipelineConfig};
//!
//! let networks = NetworkPerception::load(&NetworkWeights::shipped())?;
//! let pipeline = Pipeline::new(networks, PipelineConfig::default());
//! let camera = Intrinsics::d415_like(ImageSize::new(640, 360));
//! loop {
//!     // From the camera driver: 8-bit RGB and depth in metres (0 = missing).
//!     let (rgb, depth): (RgbImage, DepthMap) = grab_frame();
//!     let frame = RgbdFrame::try_new(rgb, depth, camera)?;
//!     let result = pipeline.run(&frame)?;
//!     for object in &result.objects {
//!         println!(
//!             "object {} (score {:.2}): {:?}",
//!             object.detection.instance_id, object.detection.score, object.detection.affordances
//!         );
//!     }
//!     let _depth_on_glass = &result.depth; // metres, the transparent objects filled in
//! #   break;
//! }
//! # Ok(())
//! # }
//! # #[cfg(feature = "nets")]
//! # fn grab_frame() -> (a4t_core::RgbImage, a4t_core::DepthMap) { unimplemented!() }
//! # #[cfg(not(feature = "nets"))]
//! # fn main() {}
//! ```
//!
//! Oracle inputs for one synthetic scene, the same path `a4t eval depth --inputs oracle`
//! scores:
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use a4t_io::dataset::{Dataset, SceneId};
//! use a4t_pipeline::{OraclePerception, Pipeline, PipelineConfig, frames};
//!
//! let dataset = Dataset::open(std::path::Path::new("out/demo/data"))?;
//! let (frame, truth) = frames::scene_frame(&dataset.load(SceneId(0))?)?;
//! let result = Pipeline::new(OraclePerception, PipelineConfig::default())
//!     .run_with_truth(&frame, Some(&truth))?;
//! println!("{}", serde_json::to_string_pretty(&result.report())?);
//! # Ok(())
//! # }
//! ```

pub mod error;
pub mod eval;
pub mod frames;
pub mod output;
pub mod panel;
pub mod perception;
pub mod pipeline;
pub mod result;

pub use a4t_depth::Method;
pub use error::PipelineError;
pub use perception::{GroundTruth, MixedPerception, OraclePerception, Perceive, Perception};
#[cfg(feature = "nets")]
pub use perception::{NetworkPerception, NetworkWeights};
pub use pipeline::{Pipeline, PipelineConfig, reconstruct_methods, scene_evidence};
pub use result::{FrameReport, FrameResult, ObjectResult, StageTimings};
