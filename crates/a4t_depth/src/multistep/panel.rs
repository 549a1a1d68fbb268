//! A PNG panel of a [`ReconstructionTrace`]: one tile per step, left to right, each the
//! crop's depth after that step, colour-mapped with one depth range for all tiles (so the
//! tiles compare), pixels without depth black, the step's own observations (plane depths
//! on the rim) white, and the object pixels solved in the step outlined in magenta. An optional
//! last tile shows the ground truth in the same colours. Each tile is captioned with its
//! step ("2 rim plane: contain"), and a colour bar gives the depth range in metres.

use super::ReconstructionTrace;
use super::regions::StepKind;
use a4t_core::labels::Affordance;
use a4t_core::{DepthMap, RgbImage};
use a4t_viz::{DepthColours, Panel};
use std::path::Path;

/// Tiles stay one row up to this many; more wrap onto further rows.
const MAX_COLUMNS: usize = 6;

/// The step's name in a caption.
fn step_name(kind: StepKind) -> &'static str {
    match kind {
        StepKind::ContactSolve => "contact",
        StepKind::ContinuousPropagation => "propagate",
        StepKind::RimPlane => "rim plane",
        StepKind::OneStep => "one step",
        StepKind::Fill => "fill",
    }
}

/// A class's name in a caption (short: captions sit above small tiles).
fn class_name(a: Affordance) -> &'static str {
    match a {
        Affordance::WrapGrasp => "wrap",
        other => other.name(),
    }
}

/// Caption of step `i` (0-based): "1 contact: support+wrap".
fn caption(i: usize, kind: StepKind, targets: &[Affordance]) -> String {
    let classes: Vec<&str> = targets.iter().map(|a| class_name(*a)).collect();
    if classes.is_empty() {
        format!("{} {}", i + 1, step_name(kind))
    } else {
        format!("{} {}: {}", i + 1, step_name(kind), classes.join("+"))
    }
}

/// The step's tile at the crop's own resolution (the panel enlarges it).
fn step_tile(trace: &ReconstructionTrace, t: usize, colours: &DepthColours) -> RgbImage {
    let step = &trace.steps[t];
    let size = trace.mask.size();
    // The step's own pixels: its unknowns on the object (filled holes around it are
    // unknowns too, but not outlined).
    let mut solved = step.solve_mask.map(|_| [0u8]);
    for y in 0..size.height {
        for x in 0..size.width {
            if step.solve_mask.get(y, x) != 0 && trace.mask.get(y, x) != 0 {
                solved.set(y, x, 1);
            }
        }
    }
    RgbImage::from_fn(size, |y, x| {
        if solved.get(y, x) != 0 && step.observation.get(y, x) > 0.0 {
            return [255, 255, 255];
        }
        if solved.get(y, x) != 0 {
            let edge = [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)]
                .iter()
                .any(|(dy, dx)| {
                    let (yy, xx) = (y as i64 + dy, x as i64 + dx);
                    !size.contains(yy as isize, xx as isize)
                        || solved.get(yy as usize, xx as usize) == 0
                });
            if edge {
                return [255, 0, 255];
            }
        }
        colours.colour(step.depth.get(y, x))
    })
}

/// The captioned panel, before rendering.
fn build_panel(trace: &ReconstructionTrace, gt: Option<&DepthMap>) -> Panel {
    let size = trace.mask.size();
    let gt = gt.filter(|g| g.size() == size);
    let mut maps: Vec<&DepthMap> = trace.steps.iter().map(|s| &s.depth).collect();
    if let Some(g) = gt {
        maps.push(g);
    }
    let colours = DepthColours::from_percentiles(&maps, 2, 98);
    let tiles = trace.steps.len() + usize::from(gt.is_some());
    let mut panel = Panel::new(tiles.clamp(1, MAX_COLUMNS));
    for (t, step) in trace.steps.iter().enumerate() {
        panel = panel.tile(
            &caption(t, step.kind, &step.targets),
            step_tile(trace, t, &colours),
        );
    }
    if let Some(g) = gt {
        panel = panel.tile("ground truth", colours.render(g));
    }
    panel
        .colour_bar(colours.colour_bar("depth"))
        .note("black: no depth, white: plane depths, magenta: outline of the step's pixels")
}

/// Renders the panel; `gt` (the crop's ground truth, same size) adds a last tile. Tiles
/// are enlarged by an integer factor to at least 96 px high.
pub fn render_panel(trace: &ReconstructionTrace, gt: Option<&DepthMap>) -> RgbImage {
    build_panel(trace, gt).render()
}

/// Renders the panel and writes it as a PNG (atomically).
pub fn write_panel(
    path: &Path,
    trace: &ReconstructionTrace,
    gt: Option<&DepthMap>,
) -> Result<(), a4t_io::IoError> {
    a4t_io::png::write_rgb(path, &render_panel(trace, gt))
}

#[cfg(test)]
mod tests {
    use super::super::{CropWindow, TraceStep};
    use super::*;
    use a4t_core::{ImageSize, LabelMap};

    /// A 20x12 crop, two steps (contact on the lower half, then the rim plane on the
    /// upper half with plane depths on its top row), depths 0.5..0.6 m.
    fn trace() -> ReconstructionTrace {
        let size = ImageSize::new(20, 12);
        let mask = LabelMap::from_fn(size, |y, x| [u8::from((2..18).contains(&x) && y >= 1)]);
        let depth = DepthMap::from_fn(size, |y, x| [0.5 + 0.1 * (y * 20 + x) as f32 / 240.0]);
        let lower = LabelMap::from_fn(size, |y, x| [u8::from(mask.get(y, x) != 0 && y >= 6)]);
        let upper = LabelMap::from_fn(size, |y, x| [u8::from(mask.get(y, x) != 0 && y < 6)]);
        let first = DepthMap::from_fn(size, |y, x| [if y < 6 { 0.0 } else { depth.get(y, x) }]);
        let plane_obs =
            DepthMap::from_fn(size, |y, x| [if y == 1 { depth.get(y, x) } else { 0.0 }]);
        let step = |kind, targets, solve_mask, observation, depth| TraceStep {
            kind,
            targets,
            sources: Vec::new(),
            solve_mask,
            observation,
            depth,
            plane: None,
            rim_points: 0,
            plane_observations: 0,
            note: None,
        };
        ReconstructionTrace {
            instance_id: 1,
            window: CropWindow { x0: 0, y0: 0, size },
            mask,
            steps: vec![
                step(
                    StepKind::ContactSolve,
                    vec![Affordance::Support, Affordance::WrapGrasp],
                    lower,
                    DepthMap::filled(size, 0.0),
                    first,
                ),
                step(
                    StepKind::RimPlane,
                    vec![Affordance::Contain],
                    upper,
                    plane_obs,
                    depth.clone(),
                ),
            ],
            depth,
            unsolved_px: 0,
        }
    }

    #[test]
    fn test_captions_name_the_steps() {
        assert_eq!(
            caption(
                0,
                StepKind::ContactSolve,
                &[Affordance::Support, Affordance::WrapGrasp]
            ),
            "1 contact: support+wrap"
        );
        assert_eq!(
            caption(1, StepKind::RimPlane, &[Affordance::Contain]),
            "2 rim plane: contain"
        );
        assert_eq!(caption(2, StepKind::Fill, &[]), "3 fill");
    }

    #[test]
    fn test_panel_tiles_show_the_steps() {
        let tr = trace();
        let gt = tr.depth.clone();
        let panel = build_panel(&tr, Some(&gt));
        let l = panel.layout();
        let img = render_panel(&tr, Some(&gt));
        assert_eq!(img.size(), l.size);
        assert_eq!(l.tiles.len(), 3);
        assert_eq!(l.bars.len(), 1);
        // 12 px high crops are enlarged 8x to 96 px.
        assert_eq!(l.factors, vec![8, 8, 8]);
        let colours =
            DepthColours::from_percentiles(&[&tr.steps[0].depth, &tr.steps[1].depth, &gt], 2, 98);
        let at = |tile: usize, y: usize, x: usize| {
            let r = l.tiles[tile];
            img.at(r.y + y * 8 + 3, r.x + x * 8 + 3)
        };
        // Step 1: the upper half has no depth yet (black), the solved lower half is
        // outlined in magenta, its inside coloured.
        assert_eq!(at(0, 3, 10), [0, 0, 0]);
        assert_eq!(at(0, 11, 2), [255, 0, 255]);
        assert_eq!(at(0, 8, 10), colours.colour(tr.steps[0].depth.get(8, 10)));
        // Step 2: plane depths white on the rim row; ground truth as is.
        assert_eq!(at(1, 1, 10), [255, 255, 255]);
        assert_eq!(at(2, 5, 7), colours.colour(gt.get(5, 7)));
        // No ground truth, or one of the wrong size: two tiles.
        assert_eq!(build_panel(&tr, None).layout().tiles.len(), 2);
        let wrong = DepthMap::filled(ImageSize::new(3, 3), 0.5);
        assert_eq!(build_panel(&tr, Some(&wrong)).layout().tiles.len(), 2);
    }
}
