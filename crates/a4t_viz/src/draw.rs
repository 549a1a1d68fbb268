//! Drawing primitives on RGB images. Every coordinate is signed and every primitive is
//! clipped to the image, so callers can draw with positions computed from geometry
//! (far outside, negative) without checks and without panics.

use a4t_core::{CoreError, Image, ImageSize, LabelMap, RgbImage};

/// The part of `[start, start + len)` inside `[0, limit)`, as a `usize` range.
fn clip_span(start: i64, len: i64, limit: usize) -> std::ops::Range<usize> {
    let lo = start.max(0);
    let hi = start.saturating_add(len.max(0)).min(limit as i64);
    if hi <= lo {
        0..0
    } else {
        lo as usize..hi as usize
    }
}

/// Fills the `w × h` rectangle with top-left corner (`x`, `y`); clipped.
pub fn fill_rect(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, colour: [u8; 3]) {
    let xs = clip_span(x, w, img.width());
    for yy in clip_span(y, h, img.height()) {
        for xx in xs.clone() {
            img.put(yy, xx, colour);
        }
    }
}

/// Draws the outline of the `w × h` rectangle at (`x`, `y`), `thickness` pixels wide
/// inside the rectangle; clipped.
pub fn draw_rect_outline(
    img: &mut RgbImage,
    x: i64,
    y: i64,
    w: i64,
    h: i64,
    thickness: usize,
    colour: [u8; 3],
) {
    if w <= 0 || h <= 0 {
        return;
    }
    let t = (thickness.max(1) as i64).min(w).min(h);
    fill_rect(img, x, y, w, t, colour);
    fill_rect(img, x, y.saturating_add(h - t), w, t, colour);
    fill_rect(img, x, y, t, h, colour);
    fill_rect(img, x.saturating_add(w - t), y, t, h, colour);
}

/// Liang–Barsky clipping (Liang & Barsky 1984) of the segment `a → b` to the box
/// `bounds = (xmin, ymin, xmax, ymax)`: the parameter interval `(t0, t1)` of the part
/// inside, `None` when the segment misses the box.
fn clip_segment(a: (f64, f64), b: (f64, f64), bounds: (f64, f64, f64, f64)) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - bounds.0),
        (dx, bounds.2 - a.0),
        (-dy, a.1 - bounds.1),
        (dy, bounds.3 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Draws the segment from `a` to `b` (pixel `(x, y)` pairs, both ends included) with
/// Bresenham's algorithm (Bresenham 1965), stamping a `thickness × thickness` square
/// centred on every point. The segment is first clipped to the image (grown by the
/// thickness), so lines far outside cost nothing and never panic.
pub fn draw_line(
    img: &mut RgbImage,
    a: (i64, i64),
    b: (i64, i64),
    thickness: usize,
    colour: [u8; 3],
) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    if w == 0 || h == 0 {
        return;
    }
    let t = (thickness.max(1) as i64).min(w + h);
    let grow = t as f64;
    let bounds = (-grow, -grow, (w - 1) as f64 + grow, (h - 1) as f64 + grow);
    let (fa, fb) = ((a.0 as f64, a.1 as f64), (b.0 as f64, b.1 as f64));
    let Some((t0, t1)) = clip_segment(fa, fb, bounds) else {
        return;
    };
    let at = |s: f64| -> (i64, i64) {
        (
            (fa.0 + s * (fb.0 - fa.0)).round() as i64,
            (fa.1 + s * (fb.1 - fa.1)).round() as i64,
        )
    };
    // Unclipped ends stay exact.
    let (x0, y0) = if t0 == 0.0 { a } else { at(t0) };
    let (x1, y1) = if t1 == 1.0 { b } else { at(t1) };
    let off = (t - 1) / 2;
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    loop {
        fill_rect(img, x - off, y - off, t, t, colour);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// `alpha` of `top` over `base` (alpha clamped to [0, 1]), rounded per channel.
pub fn blend(base: [u8; 3], top: [u8; 3], alpha: f64) -> [u8; 3] {
    let a = alpha.clamp(0.0, 1.0);
    std::array::from_fn(|c| (base[c] as f64 * (1.0 - a) + top[c] as f64 * a).round() as u8)
}

/// A copy of `rgb` with every labelled pixel (id ≠ 0) blended towards `palette(id)` by
/// `alpha`; background pixels stay as they are. Fails unless the sizes agree.
pub fn overlay_labels(
    rgb: &RgbImage,
    labels: &LabelMap,
    palette: impl Fn(u8) -> [u8; 3],
    alpha: f64,
) -> Result<RgbImage, CoreError> {
    labels.check_size(rgb.size(), "label map")?;
    Ok(RgbImage::from_fn(rgb.size(), |y, x| {
        match labels.get(y, x) {
            0 => rgb.at(y, x),
            k => blend(rgb.at(y, x), palette(k), alpha),
        }
    }))
}

/// Copies `src` into `dst` with its top-left corner at (`x`, `y`); clipped.
pub fn blit(dst: &mut RgbImage, src: &RgbImage, x: i64, y: i64) {
    let xs = clip_span(x, src.width() as i64, dst.width());
    for dy in clip_span(y, src.height() as i64, dst.height()) {
        let sy = (dy as i64 - y) as usize;
        for dx in xs.clone() {
            dst.put(dy, dx, src.at(sy, (dx as i64 - x) as usize));
        }
    }
}

/// Each pixel repeated as a `factor × factor` block (0 counts as 1), so small crops stay
/// sharp when enlarged.
pub fn upscale_nearest<T: Copy, const C: usize>(img: &Image<T, C>, factor: usize) -> Image<T, C> {
    let f = factor.max(1);
    let size = ImageSize::new(img.width() * f, img.height() * f);
    Image::from_fn(size, |y, x| img.at(y / f, x / f))
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: [u8; 3] = [255, 255, 255];

    fn count(img: &RgbImage, c: [u8; 3]) -> usize {
        img.as_slice().chunks_exact(3).filter(|p| *p == c).count()
    }

    #[test]
    fn test_fill_rect_is_clipped() {
        let mut img = RgbImage::filled(ImageSize::new(10, 8), 0);
        fill_rect(&mut img, -3, -2, 5, 4, W); // covers x 0..2, y 0..2
        assert_eq!(count(&img, W), 4);
        fill_rect(&mut img, 8, 6, 100, 100, W); // x 8..10, y 6..8
        assert_eq!(count(&img, W), 8);
        fill_rect(&mut img, i64::MAX, i64::MIN, i64::MAX, i64::MAX, W);
        fill_rect(&mut img, 3, 3, -5, 2, W);
        assert_eq!(count(&img, W), 8);
    }

    #[test]
    fn test_rect_outline() {
        let mut img = RgbImage::filled(ImageSize::new(10, 10), 0);
        draw_rect_outline(&mut img, 1, 1, 6, 5, 1, W);
        // Perimeter of a 6x5 rectangle: 2*6 + 2*3.
        assert_eq!(count(&img, W), 18);
        assert_eq!(img.at(1, 1), W);
        assert_eq!(img.at(5, 6), W);
        assert_eq!(img.at(3, 3), [0; 3]);
        draw_rect_outline(&mut img, 0, 0, 10, 10, 100, W); // thickness clamps: all filled
        assert_eq!(count(&img, W), 100);
    }

    #[test]
    fn test_line_endpoints_and_pixels() {
        let mut img = RgbImage::filled(ImageSize::new(20, 20), 0);
        draw_line(&mut img, (2, 3), (17, 9), 1, W);
        assert_eq!(img.at(3, 2), W);
        assert_eq!(img.at(9, 17), W);
        // Bresenham: one pixel per column for a shallow line, 16 in all.
        assert_eq!(count(&img, W), 16);
        for x in 2..=17 {
            let ys: Vec<usize> = (0..20).filter(|y| img.at(*y, x) == W).collect();
            assert_eq!(ys.len(), 1, "column {x}");
            let ideal = 3.0 + (x as f64 - 2.0) * 6.0 / 15.0;
            assert!(
                (ys[0] as f64 - ideal).abs() <= 0.5 + 1e-9,
                "column {x}: {ys:?}"
            );
        }
    }

    #[test]
    fn test_thick_line() {
        let mut img = RgbImage::filled(ImageSize::new(20, 20), 0);
        draw_line(&mut img, (5, 10), (14, 10), 3, W);
        // A horizontal 3-px line: x 4..=15, y 9..=11.
        assert_eq!(count(&img, W), 12 * 3);
        assert_eq!(img.at(9, 4), W);
        assert_eq!(img.at(11, 15), W);
    }

    #[test]
    fn test_line_clipping_never_panics() {
        let mut img = RgbImage::filled(ImageSize::new(16, 12), 0);
        let far = [
            (i64::MIN, i64::MIN),
            (i64::MAX, i64::MAX),
            (-1_000_000_000_000, 5),
            (1_000_000_000_000, 6),
            (-50, -50),
            (100, -3),
            (8, 1 << 40),
        ];
        for a in far {
            for b in far {
                draw_line(&mut img, a, b, 2, W);
            }
        }
        // One long horizontal line alone: exactly row 5, every column.
        let mut img = RgbImage::filled(ImageSize::new(16, 12), 0);
        draw_line(
            &mut img,
            (-1_000_000_000_000, 5),
            (1_000_000_000_000, 5),
            1,
            W,
        );
        assert_eq!(count(&img, W), 16);
        assert!((0..16).all(|x| img.at(5, x) == W));
        let mut empty = RgbImage::filled(ImageSize::new(0, 0), 0);
        draw_line(&mut empty, (0, 0), (3, 3), 1, W);
        // A line wholly outside leaves the image untouched.
        let mut img = RgbImage::filled(ImageSize::new(16, 12), 0);
        draw_line(&mut img, (-40, -5), (40, -5), 3, W);
        assert_eq!(count(&img, W), 0);
    }

    #[test]
    fn test_clipped_line_stays_on_the_ideal_line() {
        // The segment (0, 50) → (299, 250) seen through the window [100, 200)²: every
        // pixel drawn lies within a pixel of the ideal line, and every column has one.
        let mut small = RgbImage::filled(ImageSize::new(100, 100), 0);
        draw_line(&mut small, (-100, -50), (199, 150), 1, W);
        for x in 0..100 {
            let ideal = -50.0 + (x as f64 + 100.0) * 200.0 / 299.0;
            let ys: Vec<usize> = (0..100).filter(|y| small.at(*y, x) == W).collect();
            assert!(!ys.is_empty(), "column {x} empty");
            for y in ys {
                assert!((y as f64 - ideal).abs() <= 1.0, "({y}, {x}) vs {ideal}");
            }
        }
    }

    #[test]
    fn test_blend_and_overlay() {
        assert_eq!(blend([0, 100, 200], [200, 100, 0], 0.5), [100, 100, 100]);
        assert_eq!(blend([10, 20, 30], [0, 0, 0], -1.0), [10, 20, 30]);
        assert_eq!(blend([10, 20, 30], [1, 2, 3], 7.0), [1, 2, 3]);
        let rgb = RgbImage::filled(ImageSize::new(3, 1), 100);
        let labels = LabelMap::try_new(ImageSize::new(3, 1), vec![0, 1, 2]).unwrap();
        let out = overlay_labels(&rgb, &labels, |k| [k * 100, 0, 0], 0.25).unwrap();
        assert_eq!(out.at(0, 0), [100, 100, 100]);
        assert_eq!(out.at(0, 1), [100, 75, 75]);
        assert_eq!(out.at(0, 2), [125, 75, 75]);
        let wrong = LabelMap::filled(ImageSize::new(1, 3), 1);
        assert!(overlay_labels(&rgb, &wrong, |_| W, 0.5).is_err());
    }

    #[test]
    fn test_blit_and_upscale() {
        let src = RgbImage::from_fn(ImageSize::new(3, 2), |y, x| [y as u8, x as u8, 7]);
        let up = upscale_nearest(&src, 3);
        assert_eq!(up.size(), ImageSize::new(9, 6));
        assert_eq!(up.at(5, 8), [1, 2, 7]);
        assert_eq!(up.at(2, 3), [0, 1, 7]);
        let mut dst = RgbImage::filled(ImageSize::new(4, 4), 255);
        blit(&mut dst, &src, -1, 3);
        assert_eq!(dst.at(3, 0), [0, 1, 7]);
        assert_eq!(dst.at(3, 1), [0, 2, 7]);
        assert_eq!(dst.at(3, 2), [255; 3]);
        assert_eq!(dst.at(2, 0), [255; 3]);
        blit(&mut dst, &src, i64::MIN, i64::MAX);
    }
}
