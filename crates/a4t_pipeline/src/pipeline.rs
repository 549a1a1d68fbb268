//! The pipeline: frame → perception → evidence (prepared once) → reconstruction →
//! manipulation proposals → result.

use crate::PipelineError;
use crate::perception::{GroundTruth, OraclePerception, Perceive, Perception};
use crate::result::{FrameResult, StageTimings};
use a4t_core::RgbdFrame;
use a4t_depth::multistep::{MultistepParams, RawReadings};
use a4t_depth::{DepthError, Method, PreparedEvidence, Reconstruction, SceneEvidence};
use a4t_manip::ProposalConfig;
use std::time::Instant;

/// How the pipeline reconstructs depth.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineConfig {
    /// The reconstruction method (a4t's multi-step one by default).
    pub method: Method,
    /// Its knobs (the one-step methods use `multistep.completion`).
    pub multistep: MultistepParams,
    /// The gripper and the knobs of the pick, pour and stack proposals.
    pub manipulation: ProposalConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            method: Method::A4t,
            multistep: MultistepParams::default(),
            manipulation: ProposalConfig::default(),
        }
    }
}

/// Perception plus reconstruction, set up once and run per frame ([`Pipeline::run`]).
#[derive(Debug)]
pub struct Pipeline<P> {
    perception: P,
    config: PipelineConfig,
}

impl<P: Perceive> Pipeline<P> {
    /// A pipeline with this perception (e.g. the loaded networks) and configuration.
    pub fn new(perception: P, config: PipelineConfig) -> Self {
        Self { perception, config }
    }

    /// The perception.
    pub fn perception(&self) -> &P {
        &self.perception
    }

    /// The configuration.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Runs the whole pipeline on one frame.
    pub fn run(&self, frame: &RgbdFrame) -> Result<FrameResult, PipelineError> {
        self.run_with_truth(frame, None)
    }

    /// [`Pipeline::run`] for a frame with ground truth (needed by oracle perception; the
    /// networks ignore it).
    pub fn run_with_truth(
        &self,
        frame: &RgbdFrame,
        truth: Option<&GroundTruth>,
    ) -> Result<FrameResult, PipelineError> {
        let start = Instant::now();
        let perception = self.perception.perceive(frame, truth)?;
        let mut out = reconstruct_methods(
            frame,
            &perception,
            &[self.config.method],
            &self.config.multistep,
        )?;
        let timed = out
            .reconstructions
            .pop()
            .expect("one method asked, one returned");
        let mut result = frame_result(
            frame,
            perception,
            out.prepared,
            out.evidence_s,
            timed,
            &self.config.manipulation,
        )?;
        result.timings.total_s = start.elapsed().as_secs_f64();
        Ok(result)
    }
}

/// One method's reconstruction of a frame put together with its perception and evidence,
/// the manipulation proposals computed; `timings.total_s` is the sum of the stages (a
/// caller that timed the whole frame overwrites it with its wall time).
pub fn frame_result(
    frame: &RgbdFrame,
    perception: Perception,
    prepared: PreparedEvidence,
    evidence_s: f64,
    timed: TimedReconstruction,
    manipulation: &ProposalConfig,
) -> Result<FrameResult, PipelineError> {
    let p = perception.timings;
    let stages = p.normals_s + p.boundaries_s + p.objects_s + evidence_s + timed.seconds;
    let timings = StageTimings {
        perception: p,
        evidence_s,
        reconstruction_s: timed.seconds,
        total_s: stages,
    };
    let mut result = FrameResult::assemble(timed.reconstruction, perception, prepared, timings);
    let t = Instant::now();
    result.propose(&frame.intrinsics, manipulation)?;
    result.timings.total_s += t.elapsed().as_secs_f64();
    Ok(result)
}

/// The reconstruction's view of a frame and its perception.
/// Its instance and affordance maps are [`crate::perception::Objects::reconstruction_maps`].
pub fn scene_evidence<'a>(frame: &'a RgbdFrame, perception: &'a Perception) -> SceneEvidence<'a> {
    let (instances, affordance) = perception.objects.reconstruction_maps();
    SceneEvidence {
        intrinsics: &frame.intrinsics,
        raw_depth: &frame.depth,
        instances,
        affordance,
        boundary: &perception.boundaries.labels,
        normals: &perception.normals,
        boundary_weight: Some(&perception.boundaries.weight),
    }
}

/// One method's reconstruction and the seconds it took.
#[derive(Debug, Clone)]
pub struct TimedReconstruction {
    /// What the method made of the frame.
    pub reconstruction: Reconstruction,
    /// Wall time of the method alone.
    pub seconds: f64,
}

/// Several methods on one frame from one perception.
#[derive(Debug, Clone)]
pub struct MethodsOutput {
    /// The frame's evidence, prepared once for all methods.
    pub prepared: PreparedEvidence,
    /// Seconds to prepare it.
    pub evidence_s: f64,
    /// One per method asked, in order.
    pub reconstructions: Vec<TimedReconstruction>,
}

/// The multi-step knobs for this perception: `params` as they are, except that when any
/// input is predicted (not the oracle's) and `params` does not choose, the object's
/// plausible raw readings are observations in every step ([`RawReadings::EveryStep`]: its
/// doc has the measurements). With every input exact the paper's choice stays, so the
/// oracle Table II is today's. Likewise, when the boundaries are predicted and `params`
/// does not choose, a4t's solves do not damp the normals by B_p
/// ([`MultistepParams::boundary_damping`]: its doc has why); exact boundaries keep
/// ClearGrasp's damping.
pub fn reconstruction_params(perception: &Perception, params: &MultistepParams) -> MultistepParams {
    let mut p = params.clone();
    if p.raw_readings.is_none() && !perception.sources.all_oracle() {
        p.raw_readings = Some(RawReadings::EveryStep);
    }
    if p.boundary_damping.is_none() && perception.sources.boundaries != OraclePerception::NAME {
        p.boundary_damping = Some(false);
    }
    p
}

/// Prepares the frame's evidence once and runs each method on it (the multi-step knobs
/// adapted to the perception by [`reconstruction_params`]). A frame in which no
/// depth at all anchors a solve (every reading missing) is not an error: the method's
/// depth is then the opaque raw depth (0 where missing) and every object gets the reason.
pub fn reconstruct_methods(
    frame: &RgbdFrame,
    perception: &Perception,
    methods: &[Method],
    params: &MultistepParams,
) -> Result<MethodsOutput, PipelineError> {
    let scene = scene_evidence(frame, perception);
    let params = &reconstruction_params(perception, params);
    let t = Instant::now();
    let prepared = scene.prepare()?;
    let evidence_s = t.elapsed().as_secs_f64();
    let mut reconstructions = Vec::with_capacity(methods.len());
    for &method in methods {
        let t = Instant::now();
        let reconstruction = match method.reconstruct(&scene, &prepared, params) {
            Ok(r) => r,
            Err(e @ DepthError::NoObservations { .. }) => Reconstruction {
                method,
                depth: prepared.opaque_depth.clone(),
                traces: Vec::new(),
                fallbacks: scene
                    .instance_ids()
                    .into_iter()
                    .map(|id| (id, format!("not reconstructed: {e}")))
                    .collect(),
            },
            Err(e) => return Err(e.into()),
        };
        reconstructions.push(TimedReconstruction {
            reconstruction,
            seconds: t.elapsed().as_secs_f64(),
        });
    }
    Ok(MethodsOutput {
        prepared,
        evidence_s,
        reconstructions,
    })
}
