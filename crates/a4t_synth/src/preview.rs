//! The preview panel: RGB | raw depth | ground-truth depth (top row), affordances |
//! normals | boundaries (bottom row), each panel at half resolution for images 320 px wide
//! or more. Both depths share one colour map and one range (turbo, Mikhailov 2019,
//! polynomial fit by the same author); missing depth is black.

use a4t_core::{DepthMap, ImageSize, LabelMap, NormalMap, RgbImage};

/// Turbo colour map of `t ∈ [0, 1]` (polynomial approximation, A. Mikhailov, Google AI
/// blog 2019, "Turbo, An Improved Rainbow Colormap").
pub fn turbo(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let r = 0.135_725_38
        + t * (4.615_392_6
            + t * (-42.660_322_6 + t * (132.131_082_9 + t * (-152.942_393_9 + t * 59.286_379_9))));
    let g = 0.091_402_61
        + t * (2.194_188_39
            + t * (4.842_966_58 + t * (-14.185_033_3 + t * (4.277_298_55 + t * 2.829_566_04))));
    let b = 0.106_673_3
        + t * (12.641_946_08
            + t * (-60.582_048_36
                + t * (110.362_767_7 + t * (-89.903_109_98 + t * 27.348_249_81))));
    [r, g, b].map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
}

/// Colours of affordance ids 0..=3 (background, contain, wrap-grasp, support).
pub const AFFORDANCE_COLOURS: [[u8; 3]; 4] =
    [[20, 20, 20], [40, 110, 255], [60, 200, 70], [240, 70, 50]];
/// Colours of boundary ids 0..=2 (none, occlusion, contact).
pub const BOUNDARY_COLOURS: [[u8; 3]; 3] = [[20, 20, 20], [255, 220, 0], [255, 0, 200]];

/// One panel: pixel `(y, x)` of the full-size image to a colour.
type Panel<'a> = Box<dyn Fn(usize, usize) -> [u8; 3] + 'a>;

/// Builds the 3x2 panel.
pub fn preview(
    rgb: &RgbImage,
    raw: &DepthMap,
    gt: &DepthMap,
    affordance: &LabelMap,
    normals: &NormalMap,
    boundary: &LabelMap,
) -> RgbImage {
    let size = rgb.size();
    let step = if size.width >= 320 { 2 } else { 1 };
    let pw = size.width / step;
    let ph = size.height / step;
    // Depth range: 2nd–98th percentile of the valid ground truth.
    let mut vals: Vec<f32> = gt.as_slice().iter().copied().filter(|v| *v > 0.0).collect();
    vals.sort_by(f32::total_cmp);
    let (lo, hi) = if vals.is_empty() {
        (0.0, 1.0)
    } else {
        (
            vals[vals.len() / 50] as f64,
            vals[vals.len() * 49 / 50] as f64,
        )
    };
    let span = (hi - lo).max(1e-3);
    let depth_col = |d: f32| {
        if d > 0.0 {
            turbo((d as f64 - lo) / span)
        } else {
            [0, 0, 0]
        }
    };
    let panels: [Panel; 6] = [
        Box::new(|y, x| rgb.at(y, x)),
        Box::new(|y, x| depth_col(raw.get(y, x))),
        Box::new(|y, x| depth_col(gt.get(y, x))),
        Box::new(|y, x| AFFORDANCE_COLOURS[(affordance.get(y, x) as usize).min(3)]),
        Box::new(|y, x| {
            let n = normals.at(y, x);
            if n == [0.0; 3] {
                [0, 0, 0]
            } else {
                // Shown in ClearGrasp's convention (x right, y up, z to the camera).
                let c = [n[0], -n[1], -n[2]];
                c.map(|v| ((v as f64 * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
            }
        }),
        Box::new(|y, x| BOUNDARY_COLOURS[(boundary.get(y, x) as usize).min(2)]),
    ];
    let out = ImageSize::new(pw * 3, ph * 2);
    RgbImage::from_fn(out, |y, x| {
        let (row, col) = (y / ph, x / pw);
        let (py, px) = ((y % ph) * step, (x % pw) * step);
        panels[row * 3 + col](py, px)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_turbo_runs_blue_green_red() {
        // Turbo: blue at a quarter, green in the middle, red at the top end.
        let (q, m, e) = (turbo(0.25), turbo(0.5), turbo(1.0));
        assert!(q[2] > q[0], "{q:?}");
        assert!(m[1] > m[0] && m[1] > m[2], "{m:?}");
        assert!(e[0] > e[1] && e[0] > e[2], "{e:?}");
    }
}
