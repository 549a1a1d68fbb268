//! The manipulation evaluation protocol: the layout of the A4T paper's Table III (Jiang et
//! al., RA-L 2022, Sec. V-C). Per scene, proposals are computed from the depth of each of
//! [`TABLE_III_METHODS`] (and, as a last row, the true depth: what the proposals can do
//! with perfect depth) and the frame's perception, and judged against the scene's exact
//! geometry by the geometric criteria of `a4t_manip::eval` and, for pour and stack, by the
//! physics check (`a4t_manip::eval::physics`: candies poured, the held cup released, in
//! rapier3d); the paper used a UR5, 40 attempts per task.
//!
//! The depth comes from the depth evaluation's path ([`super::evaluate_depth`]), the table
//! plane from the frame's opaque depth, as `a4t run` has them; a predicted instance answers
//! the true object it overlaps most, and a true object no instance overlaps fails its
//! attempts.

use super::{EvaluatedFrame, evaluate_depth};
use crate::PipelineError;
use crate::perception::{GroundTruth, Perceive};
use a4t_core::RgbdFrame;
use a4t_depth::Method;
use a4t_depth::multistep::MultistepParams;
use a4t_eval::EvalError;
use a4t_eval::table::{Column, Table};
use a4t_io::dataset::SceneAnnotation;
use a4t_manip::eval::physics::PhysicsConfig;
use a4t_manip::eval::{CriteriaConfig, SceneScore, TaskScore, Truth, score_frame_with_physics};
use a4t_manip::{ProposalConfig, SceneInputs, propose};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// The rows of Table III whose depth a method reconstructs.
pub const TABLE_III_METHODS: [Method; 3] = [Method::RawDepth, Method::ClearGrasp, Method::A4t];

/// The last row: the same perception with the true depth, the bound of the proposals.
pub const REFERENCE_ROW: &str = "(true depth)";

/// The paper's Table III (real UR5, 40 attempts per task), for comparison.
pub const PAPER_TABLE_III: &str = "paper (real UR5, 40 attempts each), picking / pouring / \
    stacking: RealSense 20 / 0 / 25 %, ClearGrasp 82.5 / 15 / 57.5 %, A4T 82.5 / 80 / 87.5 %";

/// What the protocol proposes with and judges by.
#[derive(Debug, Clone, Default)]
pub struct ManipulationProtocol {
    /// The proposals' knobs (gripper included).
    pub proposal: ProposalConfig,
    /// The geometric criteria's tolerances.
    pub criteria: CriteriaConfig,
    /// The physics check.
    pub physics: PhysicsConfig,
}

/// The table's row names: [`TABLE_III_METHODS`], then [`REFERENCE_ROW`].
pub fn row_names() -> impl Iterator<Item = &'static str> {
    TABLE_III_METHODS
        .iter()
        .map(|m| m.name())
        .chain([REFERENCE_ROW])
}

/// Scores `count` scenes, loaded by `load` (frame, ground truth and the annotation with
/// the exact geometry), perceived by `perception`: one [`SceneScore`] per row of
/// [`row_names`], summed over the scenes.
pub fn evaluate_manipulation<L>(
    count: usize,
    load: L,
    perception: &dyn Perceive,
    params: &MultistepParams,
    protocol: &ManipulationProtocol,
) -> Result<Vec<SceneScore>, PipelineError>
where
    L: Fn(usize) -> Result<(RgbdFrame, GroundTruth, SceneAnnotation), PipelineError>,
{
    // The loader keeps each scene's annotation for the visitor (the truth of the criteria).
    let annotations: RefCell<BTreeMap<usize, SceneAnnotation>> = RefCell::default();
    let load_frame = |i: usize| -> Result<(RgbdFrame, GroundTruth), PipelineError> {
        let (frame, truth, annotation) = load(i)?;
        annotations.borrow_mut().insert(i, annotation);
        Ok((frame, truth))
    };
    let mut totals = vec![SceneScore::default(); TABLE_III_METHODS.len() + 1];
    let visit = |f: &EvaluatedFrame<'_>| -> Result<(), PipelineError> {
        let Some(annotation) = annotations.borrow_mut().remove(&f.index) else {
            return Ok(());
        };
        score_frame_methods(f, &annotation, protocol, &mut totals)
    };
    evaluate_depth(
        count,
        load_frame,
        perception,
        &TABLE_III_METHODS,
        params,
        visit,
    )?;
    Ok(totals)
}

/// Proposals from each method's depth (and the true depth) and the frame's perception,
/// scored against the scene's annotation and true instance map into `totals`.
fn score_frame_methods(
    f: &EvaluatedFrame<'_>,
    annotation: &SceneAnnotation,
    protocol: &ManipulationProtocol,
    totals: &mut [SceneScore],
) -> Result<(), PipelineError> {
    let true_instances = f
        .truth
        .instances
        .as_ref()
        .ok_or(PipelineError::MissingTruth {
            what: "instance map",
        })?;
    let true_depth = f
        .truth
        .depth
        .as_ref()
        .ok_or(PipelineError::MissingTruth { what: "depth" })?;
    let objects = &f.perception.objects;
    let truth = Truth {
        annotation,
        instances: true_instances,
    };
    let depths = f
        .output
        .reconstructions
        .iter()
        .map(|r| &r.reconstruction.depth)
        .chain([true_depth]);
    for ((depth, total), method) in depths.zip(totals.iter_mut()).zip(row_names()) {
        let _span = tracing::debug_span!("method", name = method, frame = f.index).entered();
        let inputs = SceneInputs {
            depth,
            instances: &objects.instances,
            affordance: &objects.affordance,
            normals: &f.perception.normals,
            intrinsics: &f.frame.intrinsics,
            table: f.output.prepared.table.as_ref(),
            robot_from_camera: None,
        };
        let proposals = propose(&inputs, &protocol.proposal)?;
        let score = score_frame_with_physics(
            &proposals,
            &objects.instances,
            &truth,
            &protocol.proposal.gripper,
            &protocol.criteria,
            &protocol.physics,
        )?;
        total.merge(&score);
    }
    Ok(())
}

/// Table III: the rows of [`row_names`] × {picking, pouring, stacking, pouring and
/// stacking simulated} × {success %, attempts}.
pub fn table_iii(title: &str, totals: &[SceneScore]) -> Result<Table, EvalError> {
    let mut table = Table::new(
        title,
        "method",
        &[
            "picking",
            "pouring",
            "stacking",
            "pouring, physics",
            "stacking, physics",
        ],
        vec![Column::new("success %", 1), Column::new("attempts", 0)],
    );
    for (name, s) in row_names().zip(totals) {
        let cells = |t: &TaskScore| [t.rate_percent(), Some(t.attempts as f64)];
        let values = [
            &s.pick,
            &s.pour,
            &s.stack,
            &s.pour_physics,
            &s.stack_physics,
        ]
        .into_iter()
        .flat_map(cells)
        .collect();
        table.push_row(name, values)?;
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_table_iii_has_one_row_per_method_and_the_reference() {
        let mut totals = vec![SceneScore::default(); TABLE_III_METHODS.len() + 1];
        totals[2].pour.attempts = 4;
        totals[2].pour.successes = 3;
        let table = table_iii("t", &totals).unwrap();
        let names: Vec<&str> = table.rows.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "Raw depth",
                "ClearGrasp-style",
                "a4t (multi-step)",
                REFERENCE_ROW
            ]
        );
        // picking, pouring, stacking, then pouring and stacking simulated: (rate, attempts)
        assert_eq!(
            table.rows[2].values,
            vec![
                None,
                Some(0.0),
                Some(75.0),
                Some(4.0),
                None,
                Some(0.0),
                None,
                Some(0.0),
                None,
                Some(0.0)
            ]
        );
    }
}
