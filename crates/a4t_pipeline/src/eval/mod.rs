//! The depth evaluation protocol (the A4T paper's Table II: methods × regions × RMSE, REL,
//! MAE, δ; per image, then averaged over images; DESIGN.md "Metrics", `a4t_eval::depth`),
//! on any perception, so that the same code scores oracle and predicted inputs.
//!
//! Frames are perceived one after another (the networks use every core themselves), then
//! reconstructed in parallel, in chunks to bound memory. Scoring uses the ground truth's
//! object pixels and regions ([`GroundTruth::evaluation_labels`]), whatever perception
//! said: a method is charged for the object pixels its masks missed.

pub mod manipulation;

use crate::PipelineError;
use crate::perception::{GroundTruth, Perceive, Perception, PerceptionTimings};
use crate::pipeline::{MethodsOutput, reconstruct_methods};
use a4t_core::RgbdFrame;
use a4t_depth::Method;
use a4t_depth::multistep::MultistepParams;
use a4t_eval::depth::{DepthAccumulator, DepthMetrics, DepthRegion};
use a4t_eval::table::Table;
use rayon::prelude::*;

/// Frames reconstructed in parallel at once.
const CHUNK: usize = 8;

/// One frame, perceived and reconstructed, handed to the caller's visitor (for panels).
pub struct EvaluatedFrame<'a> {
    /// Index of the frame in the evaluation.
    pub index: usize,
    /// The frame.
    pub frame: &'a RgbdFrame,
    /// Its ground truth.
    pub truth: &'a GroundTruth,
    /// What perception said.
    pub perception: &'a Perception,
    /// One reconstruction per method.
    pub output: &'a MethodsOutput,
}

/// The accumulated scores of several methods.
#[derive(Debug, Clone)]
pub struct DepthEvaluation {
    /// The methods, in row order.
    pub methods: Vec<Method>,
    /// One accumulator per method.
    pub accumulators: Vec<DepthAccumulator>,
    /// Summed reconstruction seconds per method.
    pub seconds: Vec<f64>,
    /// Summed perception seconds.
    pub perception: PerceptionTimings,
    /// Frames evaluated.
    pub frames: usize,
    /// Objects that fell back to the one-step solve (a4t only).
    pub fallbacks: usize,
    /// Every frame's scores, in the order added (what the accumulators hold, per frame).
    pub per_frame: Vec<FrameScores>,
}

/// One frame's scores: per method (row order) the metrics of each region
/// ([`DepthRegion::ALL`] order; `None` where the frame has no pixel of it), its seconds,
/// its perception time and fallbacks. Kept so that evaluations of disjoint shards of a split
/// merge into exactly the table of one run ([`DepthEvaluation::from_frames`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameScores {
    /// Per method, per region.
    pub metrics: Vec<[Option<DepthMetrics>; 4]>,
    /// Reconstruction seconds per method.
    pub seconds: Vec<f64>,
    /// Perception seconds.
    pub perception: PerceptionTimings,
    /// Objects that fell back to the one-step solve.
    pub fallbacks: usize,
}

impl DepthEvaluation {
    /// An empty evaluation of `methods`.
    pub fn new(methods: &[Method]) -> Self {
        Self {
            methods: methods.to_vec(),
            accumulators: methods.iter().map(|_| DepthAccumulator::new()).collect(),
            seconds: vec![0.0; methods.len()],
            perception: PerceptionTimings::default(),
            frames: 0,
            fallbacks: 0,
            per_frame: Vec::new(),
        }
    }

    /// The evaluation whose frames scored `frames`, in this order: the same accumulators,
    /// hence the same table, as evaluating those frames in one run.
    pub fn from_frames(methods: &[Method], frames: &[FrameScores]) -> Result<Self, PipelineError> {
        let mut eval = Self::new(methods);
        for f in frames {
            eval.push_frame(f.clone())?;
        }
        Ok(eval)
    }

    fn push_frame(&mut self, f: FrameScores) -> Result<(), PipelineError> {
        if f.metrics.len() != self.methods.len() || f.seconds.len() != self.methods.len() {
            return Err(PipelineError::Scores {
                reason: format!(
                    "frame scores of {} methods for an evaluation of {}",
                    f.metrics.len(),
                    self.methods.len()
                ),
            });
        }
        for (i, regions) in f.metrics.iter().enumerate() {
            for (region, m) in DepthRegion::ALL.iter().zip(regions) {
                if let Some(m) = m {
                    self.accumulators[i].add(*region, *m);
                }
            }
            self.seconds[i] += f.seconds[i];
        }
        self.fallbacks += f.fallbacks;
        self.perception.normals_s += f.perception.normals_s;
        self.perception.boundaries_s += f.perception.boundaries_s;
        self.perception.objects_s += f.perception.objects_s;
        self.frames += 1;
        self.per_frame.push(f);
        Ok(())
    }

    /// Scores one frame's reconstructions against its ground truth.
    pub fn add(
        &mut self,
        output: &MethodsOutput,
        perception: &Perception,
        truth: &GroundTruth,
    ) -> Result<(), PipelineError> {
        let gt = truth
            .depth
            .as_ref()
            .ok_or(PipelineError::MissingTruth { what: "depth" })?
            .sanitized();
        let labels = truth
            .evaluation_labels()
            .ok_or(PipelineError::MissingTruth {
                what: "object mask",
            })?;
        let mut frame = FrameScores {
            metrics: Vec::with_capacity(output.reconstructions.len()),
            seconds: Vec::with_capacity(output.reconstructions.len()),
            perception: perception.timings,
            fallbacks: 0,
        };
        for r in &output.reconstructions {
            let mut regions = [None; 4];
            for (slot, region) in regions.iter_mut().zip(DepthRegion::ALL) {
                *slot =
                    DepthMetrics::compute_region(&r.reconstruction.depth, &gt, &labels, region)?;
            }
            frame.metrics.push(regions);
            frame.seconds.push(r.seconds);
            frame.fallbacks += r.reconstruction.fallbacks.len();
        }
        self.push_frame(frame)
    }

    /// The Table II layout with one row per method.
    pub fn table(&self, title: &str) -> Result<Table, PipelineError> {
        let mut table = Table::depth_table_ii(title);
        for (m, acc) in self.methods.iter().zip(&self.accumulators) {
            table.push_depth_row(m.name(), acc)?;
        }
        Ok(table)
    }

    /// Mean reconstruction seconds per frame of method `i`.
    pub fn seconds_per_frame(&self, i: usize) -> f64 {
        self.seconds[i] / self.frames.max(1) as f64
    }
}

/// Evaluates `methods` on `count` frames that `load(i)` gives, perceived by `perception`;
/// `visit` sees every frame after scoring (in order), e.g. to write panels.
pub fn evaluate_depth<L, V>(
    count: usize,
    load: L,
    perception: &dyn Perceive,
    methods: &[Method],
    params: &MultistepParams,
    mut visit: V,
) -> Result<DepthEvaluation, PipelineError>
where
    L: Fn(usize) -> Result<(RgbdFrame, GroundTruth), PipelineError>,
    V: FnMut(&EvaluatedFrame<'_>) -> Result<(), PipelineError>,
{
    let mut eval = DepthEvaluation::new(methods);
    for start in (0..count).step_by(CHUNK) {
        let end = (start + CHUNK).min(count);
        let mut perceived = Vec::with_capacity(end - start);
        for i in start..end {
            let (frame, truth) = load(i)?;
            let p = perception.perceive(&frame, Some(&truth))?;
            perceived.push((i, frame, truth, p));
        }
        let outputs: Vec<Result<MethodsOutput, PipelineError>> = perceived
            .par_iter()
            .map(|(_, frame, _, p)| reconstruct_methods(frame, p, methods, params))
            .collect();
        for ((index, frame, truth, perception), output) in perceived.iter().zip(outputs) {
            let output = output?;
            eval.add(&output, perception, truth)?;
            visit(&EvaluatedFrame {
                index: *index,
                frame,
                truth,
                perception,
                output: &output,
            })?;
        }
    }
    Ok(eval)
}
