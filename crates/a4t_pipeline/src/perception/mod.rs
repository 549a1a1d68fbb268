//! Perception: what the reconstruction needs to know about a frame, from the networks or
//! from the ground truth ("oracle").
//!
//! [`Perceive`] is the seam. Its three parts (normals; boundaries and B_p; objects with
//! their instance and affordance maps) are separate methods so that any subset can be
//! replaced ([`MixedPerception`]): a table can then show which input costs what.
//! - [`OraclePerception`]: a synthetic scene's ground truth ([`GroundTruth`]).
//! - `NetworkPerception` (feature `nets`): the three trained networks.

pub mod objects;
pub mod oracle;

#[cfg(feature = "nets")]
pub mod networks;

pub use objects::{ObjectDetection, Objects, ReconstructionMaps};
pub use oracle::{GroundTruth, OraclePerception};

#[cfg(feature = "nets")]
pub use networks::{
    DETECTION_SCORE_THRESHOLD, MASK_FOREGROUND_LOG_OFFSET, MIN_CONFIRMED_FRACTION,
    NetworkPerception, NetworkWeights, OCCLUSION_LOG_OFFSET, POOL_BOX_IOU, REGION_DETECTOR_FILE,
    candidates_of, pool_detections,
};

use crate::PipelineError;
use a4t_core::{Image, ImageSize, LabelMap, NormalMap, RgbdFrame};
use std::time::Instant;

/// The boundary evidence of a frame.
#[derive(Debug, Clone)]
pub struct BoundaryEvidence {
    /// 0 none, 1 occlusion boundary, 2 contact edge (ClearGrasp's ids).
    pub labels: LabelMap,
    /// B_p, the tangent term's weight in the depth2depth energy.
    pub weight: Image<f32, 1>,
}

/// Seconds each part of perception took.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PerceptionTimings {
    /// Normals.
    pub normals_s: f64,
    /// Boundaries and B_p.
    pub boundaries_s: f64,
    /// Detection, instance and affordance maps.
    pub objects_s: f64,
}

/// Everything perception says about one frame, at the frame's size.
#[derive(Debug, Clone)]
pub struct Perception {
    /// Camera-frame unit normals (OpenCV convention), (0, 0, 0) = unknown.
    pub normals: NormalMap,
    /// Boundary labels and B_p.
    pub boundaries: BoundaryEvidence,
    /// The objects, with the instance and affordance maps.
    pub objects: Objects,
    /// Where each part came from ([`Perceive::name`]).
    pub sources: PerceptionSources,
    /// Time per part.
    pub timings: PerceptionTimings,
}

/// Which implementation gave each part of a [`Perception`].
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PerceptionSources {
    /// Normals.
    pub normals: String,
    /// Boundaries.
    pub boundaries: String,
    /// Objects.
    pub objects: String,
}

impl PerceptionSources {
    /// Whether every part is ground truth ([`OraclePerception`]): the evidence is exact
    /// ([`crate::pipeline::reconstruction_params`] adapts to predicted evidence).
    pub fn all_oracle(&self) -> bool {
        [&self.normals, &self.boundaries, &self.objects]
            .iter()
            .all(|n| n.as_str() == OraclePerception::NAME)
    }
}

/// A source of perception. `truth` is the frame's ground truth when it has one; only the
/// oracle reads it.
pub trait Perceive {
    /// A short name for logs and result files ("oracle", "networks").
    fn name(&self) -> &str;

    /// Normals at the frame's size.
    fn normals(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<NormalMap, PipelineError>;

    /// Boundary labels and B_p at the frame's size.
    fn boundaries(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<BoundaryEvidence, PipelineError>;

    /// The objects with their instance and affordance maps at the frame's size.
    fn objects(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<Objects, PipelineError>;

    /// All three parts, timed, each checked to have the frame's size.
    fn perceive(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<Perception, PipelineError> {
        let size = frame.intrinsics.size();
        let t = Instant::now();
        let normals = self.normals(frame, truth)?;
        let normals_s = t.elapsed().as_secs_f64();
        check_size("normals", size, normals.size())?;
        let t = Instant::now();
        let boundaries = self.boundaries(frame, truth)?;
        let boundaries_s = t.elapsed().as_secs_f64();
        check_size("boundary labels", size, boundaries.labels.size())?;
        check_size("boundary weight", size, boundaries.weight.size())?;
        let t = Instant::now();
        let objects = self.objects(frame, truth)?;
        let objects_s = t.elapsed().as_secs_f64();
        check_size("instance map", size, objects.instances.size())?;
        check_size("affordance map", size, objects.affordance.size())?;
        Ok(Perception {
            normals,
            boundaries,
            objects,
            sources: self.sources(),
            timings: PerceptionTimings {
                normals_s,
                boundaries_s,
                objects_s,
            },
        })
    }

    /// Where each part comes from (this source's name for all three by default).
    fn sources(&self) -> PerceptionSources {
        PerceptionSources {
            normals: self.name().into(),
            boundaries: self.name().into(),
            objects: self.name().into(),
        }
    }
}

fn check_size(
    what: &'static str,
    expected: ImageSize,
    actual: ImageSize,
) -> Result<(), PipelineError> {
    Ok(a4t_core::SizeMismatch::check(what, expected, actual)?)
}

/// Each part of perception from its own source, e.g. predicted normals with ground-truth
/// boundaries and objects.
pub struct MixedPerception<'a> {
    /// Source of the normals.
    pub normals: &'a dyn Perceive,
    /// Source of the boundaries and B_p.
    pub boundaries: &'a dyn Perceive,
    /// Source of the objects.
    pub objects: &'a dyn Perceive,
}

impl Perceive for MixedPerception<'_> {
    fn name(&self) -> &str {
        "mixed"
    }

    fn normals(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<NormalMap, PipelineError> {
        self.normals.normals(frame, truth)
    }

    fn boundaries(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<BoundaryEvidence, PipelineError> {
        self.boundaries.boundaries(frame, truth)
    }

    fn objects(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<Objects, PipelineError> {
        self.objects.objects(frame, truth)
    }

    fn sources(&self) -> PerceptionSources {
        PerceptionSources {
            normals: self.normals.name().into(),
            boundaries: self.boundaries.name().into(),
            objects: self.objects.name().into(),
        }
    }
}

/// Boxed and borrowed sources perceive as what they hold (so a pipeline can choose its
/// perception at run time, `Pipeline<Box<dyn Perceive>>`, or share one, `Pipeline<&P>`).
macro_rules! forward_perceive {
    ($($ty:ty),*) => {$(
        impl<P: Perceive + ?Sized> Perceive for $ty {
            fn name(&self) -> &str {
                (**self).name()
            }

            fn normals(
                &self,
                frame: &RgbdFrame,
                truth: Option<&GroundTruth>,
            ) -> Result<NormalMap, PipelineError> {
                (**self).normals(frame, truth)
            }

            fn boundaries(
                &self,
                frame: &RgbdFrame,
                truth: Option<&GroundTruth>,
            ) -> Result<BoundaryEvidence, PipelineError> {
                (**self).boundaries(frame, truth)
            }

            fn objects(
                &self,
                frame: &RgbdFrame,
                truth: Option<&GroundTruth>,
            ) -> Result<Objects, PipelineError> {
                (**self).objects(frame, truth)
            }

            fn sources(&self) -> PerceptionSources {
                (**self).sources()
            }
        }
    )*};
}

forward_perceive!(Box<P>, &P);
