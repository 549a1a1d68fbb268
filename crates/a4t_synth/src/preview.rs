//! The preview panel: RGB | raw depth | ground-truth depth (top row), affordances |
//! normals | boundaries (bottom row), each panel at half resolution for images 320 px wide
//! or more. Both depths share one colour map and one range (turbo, Mikhailov 2019,
//! polynomial fit by the same author); missing depth is black. Colour map and label
//! palettes are a4t_viz's; the image has no captions, so that the generator's files stay
//! byte-identical (`test_preview_bytes_are_pinned`).

use a4t_core::{DepthMap, ImageSize, LabelMap, NormalMap, RgbImage};
use a4t_viz::{AFFORDANCE_COLOURS, BOUNDARY_COLOURS, turbo};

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

    /// The preview of fixed inputs (depths over a fine grid of the colour map, invalid
    /// values of every kind, all label ids) hashes to the value the generator produced
    /// before the colour map moved to a4t_viz: its files must stay byte-identical.
    #[test]
    fn test_preview_bytes_are_pinned() {
        let size = ImageSize::new(320, 200);
        let rgb = RgbImage::from_fn(size, |y, x| {
            [(x % 256) as u8, (y % 256) as u8, ((x * y) % 256) as u8]
        });
        let gt = DepthMap::from_fn(size, |y, x| {
            if (x + y) % 17 == 0 {
                [0.0]
            } else {
                [0.3 + (y * 320 + x) as f32 * 1.1e-5]
            }
        });
        let raw = DepthMap::from_fn(size, |y, x| match (x * 7 + y * 3) % 11 {
            0 => [0.0],
            1 => [f32::NAN],
            2 => [f32::INFINITY],
            3 => [-1.0],
            _ => [0.25 + (x * 200 + y) as f32 * 1.3e-5],
        });
        let aff = LabelMap::from_fn(size, |y, x| [((x / 7 + y / 5) % 6) as u8]);
        let bnd = LabelMap::from_fn(size, |y, x| [((x / 3 + y / 9) % 5) as u8]);
        let nrm = NormalMap::from_fn(size, |y, x| {
            if x % 13 == 0 {
                [0.0; 3]
            } else {
                [(x as f32 / 320.0) - 0.5, (y as f32 / 200.0) - 0.5, -0.7]
            }
        });
        let img = preview(&rgb, &raw, &gt, &aff, &nrm, &bnd);
        // 64-bit FNV-1a of the bytes.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in img.as_slice() {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        assert_eq!(img.size(), ImageSize::new(480, 200));
        assert_eq!(h, 0x17d3_5acb_2b1f_0391, "preview bytes changed: {h:#018x}");
    }
}
