//! What the pipeline returns for a frame, and its JSON report.

use crate::perception::{ObjectDetection, Perception, PerceptionSources, PerceptionTimings};
use a4t_core::labels::Affordance;
use a4t_core::{DepthMap, Intrinsics, LabelMap};
use a4t_depth::multistep::regions::StepKind;
use a4t_depth::multistep::{CropWindow, ReconstructionTrace};
use a4t_depth::{Method, PreparedEvidence, Reconstruction};
use a4t_geom::Plane;
use a4t_manip::{FrameProposals, ManipError, ProposalConfig, SceneInputs};

/// Seconds per stage of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StageTimings {
    /// Normals, boundaries, objects.
    pub perception: PerceptionTimings,
    /// Opaque depth, table plane and B_p, once per frame.
    pub evidence_s: f64,
    /// The reconstruction method.
    pub reconstruction_s: f64,
    /// The whole frame, end to end.
    pub total_s: f64,
}

/// One object of the frame.
#[derive(Debug, Clone)]
pub struct ObjectResult {
    /// Box, score, class, affordance classes.
    pub detection: ObjectDetection,
    /// The object's box in the frame (the mask's bounding box).
    pub window: CropWindow,
    /// The object's affordance ids inside `window` (0 off the object).
    pub affordance_map: LabelMap,
    /// The multi-step reconstruction's steps (`None` for the one-step methods and for an
    /// object that fell back).
    pub trace: Option<ReconstructionTrace>,
    /// Why the object fell back to the one-step solve (or was not reconstructed).
    pub fallback: Option<String>,
}

/// Everything the pipeline says about one frame.
///
/// The manipulation proposals (pick, pour, stack) are computed from `depth`, `perception`
/// and `table` alone ([`FrameResult::propose`]).
#[derive(Debug, Clone)]
pub struct FrameResult {
    /// The reconstruction method.
    pub method: Method,
    /// Completed depth, metres, 0 = none; never NaN.
    pub depth: DepthMap,
    /// Normals, boundaries, instance and affordance maps.
    pub perception: Perception,
    /// One per object, by instance id.
    pub objects: Vec<ObjectResult>,
    /// The table plane fitted to the opaque depth, if any.
    pub table: Option<Plane>,
    /// Pick, pour and stack poses, or why there are none (empty until
    /// [`FrameResult::propose`]; `Pipeline::run` fills them).
    pub proposals: FrameProposals,
    /// Seconds per stage.
    pub timings: StageTimings,
}

impl FrameResult {
    /// Puts a reconstruction and its perception together (no proposals yet).
    pub fn assemble(
        reconstruction: Reconstruction,
        perception: Perception,
        prepared: PreparedEvidence,
        timings: StageTimings,
    ) -> Self {
        let mut traces = reconstruction.traces;
        let objects = perception
            .objects
            .detections
            .iter()
            .filter_map(|d| {
                let id = d.instance_id;
                let window = CropWindow::around_label(&perception.objects.instances, id, 0)?;
                let inst = window.crop(&perception.objects.instances);
                let aff = window.crop(&perception.objects.affordance);
                let affordance_map = LabelMap::from_fn(window.size, |y, x| {
                    [if inst.get(y, x) == id {
                        aff.get(y, x)
                    } else {
                        0
                    }]
                });
                let trace = traces
                    .iter()
                    .position(|t| t.instance_id == id)
                    .map(|i| traces.swap_remove(i));
                let fallback = reconstruction
                    .fallbacks
                    .iter()
                    .find(|(k, _)| *k == id)
                    .map(|(_, why)| why.clone());
                Some(ObjectResult {
                    detection: d.clone(),
                    window,
                    affordance_map,
                    trace,
                    fallback,
                })
            })
            .collect();
        Self {
            method: reconstruction.method,
            depth: reconstruction.depth,
            perception,
            objects,
            table: prepared.table,
            proposals: FrameProposals::default(),
            timings,
        }
    }

    /// Computes the manipulation proposals from the completed depth, the perception's
    /// instance, affordance and normal maps and the table plane (a4t_manip; the
    /// intrinsics are the frame's).
    pub fn propose(
        &mut self,
        intrinsics: &Intrinsics,
        config: &ProposalConfig,
    ) -> Result<(), ManipError> {
        let inputs = SceneInputs {
            depth: &self.depth,
            instances: &self.perception.objects.instances,
            affordance: &self.perception.objects.affordance,
            normals: &self.perception.normals,
            intrinsics,
            table: self.table.as_ref(),
            robot_from_camera: None,
        };
        self.proposals = a4t_manip::propose(&inputs, config)?;
        Ok(())
    }

    /// The JSON-ready summary (no images).
    pub fn report(&self) -> FrameReport {
        FrameReport {
            method: self.method,
            perception: self.perception.sources.clone(),
            table_plane: self.table,
            objects: self.objects.iter().map(ObjectReport::from).collect(),
            proposals: self.proposals.clone(),
            timings: self.timings,
        }
    }
}

/// [`FrameResult`] without images, as `a4t run` writes it to `result.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FrameReport {
    /// The reconstruction method.
    pub method: Method,
    /// Where normals, boundaries and objects came from.
    pub perception: PerceptionSources,
    /// The table plane `n·p + d = 0` (camera frame, metres).
    pub table_plane: Option<Plane>,
    /// Per object.
    pub objects: Vec<ObjectReport>,
    /// Pick, pour and stack poses (camera frame) with the points they came from, or the
    /// reason there is none.
    pub proposals: FrameProposals,
    /// Seconds per stage.
    pub timings: StageTimings,
}

/// One object in [`FrameReport`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct ObjectReport {
    /// Box, score, class, affordances.
    #[serde(flatten)]
    pub detection: ObjectDetection,
    /// Pixels per affordance class on the object.
    pub affordance_pixels: AffordancePixels,
    /// The reconstruction's steps, in order.
    pub steps: Vec<StepReport>,
    /// Object pixels left without depth.
    pub unsolved_px: usize,
    /// Why it fell back to the one-step solve, if it did.
    pub fallback: Option<String>,
}

/// Pixel counts per affordance class.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AffordancePixels {
    /// Contain.
    pub contain: usize,
    /// Wrap-grasp.
    pub wrap_grasp: usize,
    /// Support.
    pub support: usize,
}

/// One step of an object's multi-step reconstruction.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepReport {
    /// What the step did.
    pub kind: StepKind,
    /// Classes solved.
    pub targets: Vec<Affordance>,
    /// Classes propagated from.
    pub sources: Vec<Affordance>,
    /// The rim plane, for a rim step.
    pub plane: Option<Plane>,
    /// Rim points the plane was fitted to.
    pub rim_points: usize,
    /// Target boundary pixels that got a plane depth.
    pub plane_observations: usize,
    /// A fallback the step took, if any.
    pub note: Option<String>,
}

impl From<&ObjectResult> for ObjectReport {
    fn from(o: &ObjectResult) -> Self {
        let mut px = AffordancePixels::default();
        for &a in o.affordance_map.as_slice() {
            match Affordance::from_id(a) {
                Some(Affordance::Contain) => px.contain += 1,
                Some(Affordance::WrapGrasp) => px.wrap_grasp += 1,
                Some(Affordance::Support) => px.support += 1,
                _ => {}
            }
        }
        let steps = o
            .trace
            .iter()
            .flat_map(|t| &t.steps)
            .map(|s| StepReport {
                kind: s.kind,
                targets: s.targets.clone(),
                sources: s.sources.clone(),
                plane: s.plane,
                rim_points: s.rim_points,
                plane_observations: s.plane_observations,
                note: s.note.clone(),
            })
            .collect();
        Self {
            detection: o.detection.clone(),
            affordance_pixels: px,
            steps,
            unsolved_px: o.trace.as_ref().map_or(0, |t| t.unsolved_px),
            fallback: o.fallback.clone(),
        }
    }
}
