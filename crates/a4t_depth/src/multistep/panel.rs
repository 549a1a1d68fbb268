//! A PNG panel of a [`ReconstructionTrace`]: one tile per step, left to right, each the
//! crop's depth after that step, colour-mapped with one depth range for all tiles (so the
//! tiles compare), pixels without depth black, the step's own observations (plane depths
//! on the rim) white, and the object pixels solved in the step outlined in magenta. An optional
//! last tile shows the ground truth in the same colours.

use super::ReconstructionTrace;
use a4t_core::{DepthMap, ImageSize, RgbImage};
use std::path::Path;

/// Turbo colour map (Mikhailov, "Turbo, An Improved Rainbow Colormap for Visualization",
/// Google AI Blog 2019), evaluated with its published degree-5 polynomial approximation;
/// `t` in [0, 1].
pub fn turbo(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let (t2, t3, t4, t5) = (t * t, t * t * t, t.powi(4), t.powi(5));
    let r = 0.13572138 + 4.61539260 * t - 42.66032258 * t2 + 132.13108234 * t3 - 152.94239396 * t4
        + 59.28637943 * t5;
    let g = 0.09140261 + 2.19418839 * t + 4.84296658 * t2 - 14.18503333 * t3
        + 4.27729857 * t4
        + 2.82956604 * t5;
    let b = 0.10667330 + 12.64194608 * t - 60.58204836 * t2 + 110.36276771 * t3 - 89.90310912 * t4
        + 27.34824973 * t5;
    [r, g, b].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// The 2nd and 98th percentile of the valid depths of `maps` (a robust common range).
fn depth_range(maps: &[&DepthMap]) -> (f64, f64) {
    let mut v: Vec<f32> = maps
        .iter()
        .flat_map(|m| m.as_slice().iter().copied())
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f32::total_cmp);
    let lo = v[v.len() * 2 / 100] as f64;
    let hi = v[(v.len() * 98 / 100).min(v.len() - 1)] as f64;
    if hi > lo { (lo, hi) } else { (lo, lo + 1e-3) }
}

/// Renders the panel; `gt` (the crop's ground truth, same size) adds a last tile. Tiles
/// are enlarged by an integer factor to at least 96 px high.
pub fn render_panel(trace: &ReconstructionTrace, gt: Option<&DepthMap>) -> RgbImage {
    let size = trace.mask.size();
    let (w, h) = (size.width.max(1), size.height.max(1));
    let scale = 96usize.div_ceil(h).max(1);
    let gap = 2;
    let gt = gt.filter(|g| g.size() == size);
    let tiles = trace.steps.len() + usize::from(gt.is_some());
    let tiles = tiles.max(1);
    let (tw, th) = (w * scale, h * scale);
    let out_size = ImageSize::new(tiles * tw + (tiles - 1) * gap, th);
    let mut out = RgbImage::filled(out_size, 255);
    let mut maps: Vec<&DepthMap> = trace.steps.iter().map(|s| &s.depth).collect();
    if let Some(g) = gt {
        maps.push(g);
    }
    let (lo, hi) = depth_range(&maps);
    let colour = |d: f32| -> [u8; 3] {
        if d.is_finite() && d > 0.0 {
            turbo((d as f64 - lo) / (hi - lo))
        } else {
            [0, 0, 0]
        }
    };
    for (t, step) in trace.steps.iter().enumerate() {
        let x_off = t * (tw + gap);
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
        for y in 0..size.height {
            for x in 0..size.width {
                let mut c = colour(step.depth.get(y, x));
                if solved.get(y, x) != 0 && step.observation.get(y, x) > 0.0 {
                    c = [255, 255, 255];
                } else if solved.get(y, x) != 0 {
                    let edge = [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)]
                        .iter()
                        .any(|(dy, dx)| {
                            let (yy, xx) = (y as i64 + dy, x as i64 + dx);
                            !size.contains(yy as isize, xx as isize)
                                || solved.get(yy as usize, xx as usize) == 0
                        });
                    if edge {
                        c = [255, 0, 255];
                    }
                }
                fill(&mut out, x_off + x * scale, y * scale, scale, c);
            }
        }
    }
    if let Some(g) = gt {
        let x_off = trace.steps.len() * (tw + gap);
        for y in 0..size.height {
            for x in 0..size.width {
                fill(
                    &mut out,
                    x_off + x * scale,
                    y * scale,
                    scale,
                    colour(g.get(y, x)),
                );
            }
        }
    }
    out
}

fn fill(img: &mut RgbImage, x0: usize, y0: usize, s: usize, c: [u8; 3]) {
    for y in y0..(y0 + s).min(img.height()) {
        for x in x0..(x0 + s).min(img.width()) {
            img.put(y, x, c);
        }
    }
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
    use super::*;

    #[test]
    fn test_turbo_endpoints() {
        // The published polynomial at 0 and 1 (Mikhailov 2019): dark blue-violet, dark red.
        assert_eq!(turbo(0.0), [35, 23, 27]);
        assert_eq!(turbo(1.0), [144, 13, 0]);
        assert_eq!(turbo(-1.0), turbo(0.0));
    }
}
