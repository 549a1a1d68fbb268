//! RoIAlign (He, Gkioxari, Dollár, Girshick, "Mask R-CNN", ICCV 2017, arXiv:1703.06870) with
//! the exact semantics of torchvision 0.26's `ops.roi_align` CPU kernel
//! (`torchvision/csrc/ops/cpu/roi_align_kernel.cpp`), `aligned=True` by default.
//!
//! Per box and axis: the corners are scaled by `spatial_scale` and shifted by −0.5
//! (`aligned`), the bin is box size / output size, each bin is sampled at
//! `start + p·bin + (i + 0.5)·bin/grid` for `i < grid` (`grid` = the sampling ratio, or
//! `⌈box size / output size⌉` when it is ≤ 0), a sample outside `[−1, size]` contributes 0,
//! one inside is clamped to ≥ 0 (and to `size − 1`) and interpolated bilinearly, and a bin is
//! the mean of its `grid_h·grid_w` samples.
//!
//! Bilinear weights factor into a row weight times a column weight, and so does the
//! in-range test, so with a fixed grid one box is exactly two matrix products,
//! `Ay · F · Axᵀ`, with `Ay[p, y]` the mean over the bin's samples of their row weights
//! (DESIGN.md, "Details worth knowing"), computed here on the rows and columns each box
//! reads, for chunks of boxes at once (one einsum). The matrices depend on the boxes only, which are
//! treated as constants (as torchvision, which has no gradient for the boxes), so the
//! operator is differentiable in the features through libtorch's matmul.

use tch::{Device, Kind, Tensor};

use crate::error::{NetsError, Result};
use crate::layers::nchw;

/// Parameters of [`roi_align`], with torchvision's meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoiAlignParams {
    /// Output height and width (`7x7` for box heads, `14x14` for mask heads).
    pub output_size: [i64; 2],
    /// Feature pixels per input pixel (`1/stride` of the feature map).
    pub spatial_scale: f64,
    /// Samples per bin and axis; `<= 0` chooses `⌈box size / output size⌉` per box.
    pub sampling_ratio: i64,
    /// Pixel-centre alignment (shift by −0.5 and no minimum box size); `false` reproduces
    /// the original Mask R-CNN behaviour (box size clamped to ≥ 1).
    pub aligned: bool,
}

impl RoiAlignParams {
    /// `aligned=True`, sampling ratio 2 (Detectron2's default for Mask R-CNN heads).
    pub fn new(output_size: [i64; 2], spatial_scale: f64) -> Self {
        Self {
            output_size,
            spatial_scale,
            sampling_ratio: 2,
            aligned: true,
        }
    }
}

/// The interpolation matrix of one axis, row-major `[out, size]`: row `p` holds the mean
/// over bin `p`'s samples of their linear-interpolation weights (torchvision's
/// `bilinear_interpolate`, one axis at a time).
pub fn axis_weights(start: f64, bin: f64, out: usize, grid: i64, size: usize) -> Vec<f64> {
    let mut weights = vec![0.0; out * size];
    if grid <= 0 || size == 0 {
        return weights;
    }
    let last = size - 1;
    for p in 0..out {
        let row = &mut weights[p * size..(p + 1) * size];
        for i in 0..grid {
            let mut v = start + p as f64 * bin + (i as f64 + 0.5) * bin / grid as f64;
            // torchvision: `if (y < -1.0 || y > height) return 0;` (NaN falls through too).
            if !(-1.0..=size as f64).contains(&v) {
                continue;
            }
            v = v.max(0.0);
            let mut low = v.floor() as usize;
            let high = if low >= last {
                low = last;
                v = low as f64;
                last
            } else {
                low + 1
            };
            let frac = v - low as f64;
            row[low] += (1.0 - frac) / grid as f64;
            row[high] += frac / grid as f64;
        }
    }
    weights
}

/// Start, bin size and samples per bin of one axis of one box, as torchvision computes them.
fn axis_layout(lo: f64, hi: f64, out: i64, params: &RoiAlignParams) -> (f64, f64, i64) {
    let offset = if params.aligned { 0.5 } else { 0.0 };
    let start = lo * params.spatial_scale - offset;
    let end = hi * params.spatial_scale - offset;
    let mut extent = end - start;
    if !params.aligned {
        extent = extent.max(1.0);
    }
    let bin = extent / out as f64;
    let grid = if params.sampling_ratio > 0 {
        params.sampling_ratio
    } else {
        (extent / out as f64).ceil() as i64
    };
    (start, bin, grid)
}

/// Boxes per batched product: bounds the padded windows' memory.
const CHUNK: usize = 32;

/// The rows (or columns) a box's bins read: `len` indices from `lo`, with the weights of
/// those indices, row-major `[out, len]`.
struct Window {
    lo: usize,
    len: usize,
    weights: Vec<f64>,
}

impl Window {
    /// Restricts a full `[out, size]` weight matrix to its non-zero columns.
    fn new(full: Vec<f64>, out: usize, size: usize) -> Self {
        let used = |j: usize| (0..out).any(|p| full[p * size + j] != 0.0);
        let Some(lo) = (0..size).find(|&j| used(j)) else {
            return Self {
                lo: 0,
                len: 1,
                weights: vec![0.0; out],
            };
        };
        let hi = (lo..size).rev().find(|&j| used(j)).unwrap_or(lo);
        let len = hi - lo + 1;
        let weights = (0..out)
            .flat_map(|p| full[p * size + lo..p * size + lo + len].to_vec())
            .collect();
        Self { lo, len, weights }
    }

    /// The weights padded with zeros to `len` columns, and the feature indices they read
    /// (padding repeats the last index, at weight 0).
    fn padded(&self, out: usize, len: usize, size: usize) -> (Vec<f64>, Vec<i64>) {
        let mut w = vec![0.0; out * len];
        for p in 0..out {
            w[p * len..p * len + self.len]
                .copy_from_slice(&self.weights[p * self.len..(p + 1) * self.len]);
        }
        let idx = (0..len)
            .map(|j| (self.lo + j).min(size - 1) as i64)
            .collect();
        (w, idx)
    }
}

/// One box's interpolation weights on both axes.
struct BoxWeights {
    index: usize,
    y: Window,
    x: Window,
}

/// `Ay · F[window] · Axᵀ` for a chunk of boxes of one image: `f` channels-last `[H, W, C]`
/// → `[Kc, C, oh, ow]`.
fn chunk_roi_align(f: &Tensor, chunk: &[BoxWeights], oh: i64, ow: i64, device: Device) -> Tensor {
    let size = f.size();
    let (h, w, c) = (size[0] as usize, size[1] as usize, size[2]);
    let kc = chunk.len() as i64;
    let sh = chunk.iter().map(|b| b.y.len).max().unwrap_or(1);
    let sw = chunk.iter().map(|b| b.x.len).max().unwrap_or(1);
    let (mut ay, mut ax, mut rows, mut cols) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for bw in chunk {
        let (wy, iy) = bw.y.padded(oh as usize, sh, h);
        let (wx, ix) = bw.x.padded(ow as usize, sw, w);
        ay.extend(wy);
        ax.extend(wx);
        rows.extend(iy);
        cols.extend(ix);
    }
    let kind = f.kind();
    let (sh, sw) = (sh as i64, sw as i64);
    let ay = Tensor::from_slice(&ay)
        .view([kc, oh, sh])
        .to_kind(kind)
        .to_device(device);
    let ax = Tensor::from_slice(&ax)
        .view([kc, ow, sw])
        .to_kind(kind)
        .to_device(device);
    let rows = Tensor::from_slice(&rows)
        .view([kc, sh, 1])
        .to_device(device);
    let cols = Tensor::from_slice(&cols)
        .view([kc, 1, sw])
        .to_device(device);
    // Gathered channels-last so that both products are plain batched matmuls.
    let patches = f.index(&[Some(rows), Some(cols)]); // [Kc, Sh, Sw, C]
    let t = ay.bmm(&patches.reshape([kc, sh, sw * c])); // [Kc, oh, Sw·C]
    let t = t
        .view([kc, oh, sw, c])
        .permute([0, 2, 1, 3])
        .reshape([kc, sw, oh * c]); // [Kc, Sw, oh·C]
    let out = ax.bmm(&t).view([kc, ow, oh, c]); // [Kc, ow, oh, C]
    out.permute([0, 3, 2, 1]) // [Kc, C, oh, ow]
}

/// RoIAlign of `boxes` on `features`.
///
/// # Shapes
/// `features` `[N, C, H, W]`; `boxes` `[K, 5]` rows `(batch index, x1, y1, x2, y2)` in input
/// image coordinates (torchvision's `Tensor[K, 5]` form); output `[K, C, out_h, out_w]`.
pub fn roi_align(features: &Tensor, boxes: &Tensor, params: &RoiAlignParams) -> Result<Tensor> {
    let Some([n, c, h, w]) = nchw(features) else {
        return Err(NetsError::InputShape {
            name: "features".into(),
            expected: "[N, C, H, W]".into(),
            actual: features.size(),
        });
    };
    let k = match boxes.size().as_slice() {
        &[k, 5] => k,
        _ => {
            return Err(NetsError::InputShape {
                name: "boxes".into(),
                expected: "[K, 5] (batch index, x1, y1, x2, y2)".into(),
                actual: boxes.size(),
            });
        }
    };
    let [oh, ow] = params.output_size;
    if oh < 1 || ow < 1 {
        return Err(NetsError::InvalidConfig {
            field: "roi_align.output_size".into(),
            reason: format!("{:?} must be positive", params.output_size),
        });
    }
    let options = (features.kind(), features.device());
    if k == 0 {
        return Ok(Tensor::zeros([0, c, oh, ow], options));
    }
    let values = Vec::<f64>::try_from(
        boxes
            .detach()
            .to_device(Device::Cpu)
            .to_kind(Kind::Double)
            .contiguous()
            .view([-1]),
    )?;
    // Group the boxes by image, keeping where each one goes in the output.
    let mut groups: Vec<Vec<usize>> = vec![Vec::new(); n as usize];
    for (i, row) in values.chunks_exact(5).enumerate() {
        if row.iter().any(|v| !v.is_finite()) {
            return Err(NetsError::InvalidInput {
                name: "boxes".into(),
                reason: format!("row {i} {row:?} is not finite"),
            });
        }
        let b = row[0];
        if b < 0.0 || b >= n as f64 || b.fract() != 0.0 {
            return Err(NetsError::InvalidInput {
                name: "boxes".into(),
                reason: format!("row {i} has batch index {b}, the batch holds {n} image(s)"),
            });
        }
        groups[b as usize].push(i);
    }
    let (hu, wu, ohu, owu) = (h as usize, w as usize, oh as usize, ow as usize);
    let mut outputs = Vec::new();
    let mut order = Vec::with_capacity(k as usize);
    for (b, members) in groups.iter().enumerate().filter(|(_, m)| !m.is_empty()) {
        let f = features.get(b as i64).permute([1, 2, 0]).contiguous(); // [H, W, C]
        let mut boxes: Vec<BoxWeights> = members
            .iter()
            .map(|&i| {
                let r = &values[i * 5..i * 5 + 5];
                let (y0, ybin, ygrid) = axis_layout(r[2], r[4], oh, params);
                let (x0, xbin, xgrid) = axis_layout(r[1], r[3], ow, params);
                BoxWeights {
                    index: i,
                    y: Window::new(axis_weights(y0, ybin, ohu, ygrid, hu), ohu, hu),
                    x: Window::new(axis_weights(x0, xbin, owu, xgrid, wu), owu, wu),
                }
            })
            .collect();
        // Boxes of similar support share a chunk, so small boxes do not pay for big ones.
        boxes.sort_by_key(|bw| bw.y.len * bw.x.len);
        for chunk in boxes.chunks(CHUNK) {
            order.extend(chunk.iter().map(|bw| bw.index as i64));
            outputs.push(chunk_roi_align(&f, chunk, oh, ow, options.1));
        }
    }
    // Back to the order of `boxes`.
    let stacked = Tensor::cat(&outputs, 0);
    let mut inverse = vec![0i64; k as usize];
    for (pos, &i) in order.iter().enumerate() {
        inverse[i as usize] = pos as i64;
    }
    let inverse = Tensor::from_slice(&inverse).to_device(options.1);
    Ok(stacked.index_select(0, &inverse))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[1, 1, h, w]` map with values `f(y, x)`.
    fn map(h: i64, w: i64, f: impl Fn(f64, f64) -> f64) -> Tensor {
        let v: Vec<f32> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (y, x)))
            .map(|(y, x)| f(y as f64, x as f64) as f32)
            .collect();
        Tensor::from_slice(&v).view([1, 1, h, w])
    }

    fn run(f: &Tensor, bx: [f64; 4], params: RoiAlignParams) -> Vec<f64> {
        let boxes = Tensor::from_slice(&[0.0, bx[0], bx[1], bx[2], bx[3]]).view([1, 5]);
        let out = roi_align(f, &boxes, &params).unwrap();
        Vec::<f64>::try_from(out.to_kind(Kind::Double).view([-1])).unwrap()
    }

    fn params(out: [i64; 2], scale: f64, ratio: i64) -> RoiAlignParams {
        RoiAlignParams {
            output_size: out,
            spatial_scale: scale,
            sampling_ratio: ratio,
            aligned: true,
        }
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "got {got:?}, want {want:?}");
        }
    }

    /// The case: F[y, x] = x, box (0, 0, 4, 4), 2x2, ratio 2: samples at x = 0, 1 | 2, 3.
    #[test]
    fn test_ramp_box_columns() {
        let f = map(4, 4, |_, x| x);
        assert_close(
            &run(&f, [0.0, 0.0, 4.0, 4.0], params([2, 2], 1.0, 2)),
            &[0.5, 2.5, 0.5, 2.5],
        );
        let f = map(4, 4, |y, _| y);
        assert_close(
            &run(&f, [0.0, 0.0, 4.0, 4.0], params([2, 2], 1.0, 2)),
            &[0.5, 0.5, 2.5, 2.5],
        );
    }

    /// Box (2, 0, 6, 4) on a 4-wide ramp: x samples 2, 3 | 4 (≤ W: clamped to column 3), 5
    /// (> W: zero), so the bins are (2 + 3)/2 and (3 + 0)/2.
    #[test]
    fn test_box_hanging_off_the_right_edge() {
        let f = map(4, 4, |_, x| x);
        assert_close(
            &run(&f, [2.0, 0.0, 6.0, 4.0], params([1, 2], 1.0, 2)),
            &[2.5, 1.5],
        );
    }

    /// Box (−3, −3, 1, 1), 1x1, ratio 2 on F = x + 1: per axis samples at −2.5 (zero) and
    /// −0.5 (clamped to 0); one of the four samples counts, F(0, 0) = 1, so 1/4.
    #[test]
    fn test_box_hanging_off_the_top_left() {
        let f = map(4, 4, |_, x| x + 1.0);
        assert_close(
            &run(&f, [-3.0, -3.0, 1.0, 1.0], params([1, 1], 1.0, 2)),
            &[0.25],
        );
    }

    /// A 0.1-pixel box: one sample at its centre minus 0.5, (0.75, 0.75), bilinear in F.
    #[test]
    fn test_tiny_box() {
        let f = map(4, 4, |y, x| x + 10.0 * y);
        assert_close(
            &run(&f, [1.2, 1.2, 1.3, 1.3], params([1, 1], 1.0, 1)),
            &[8.25],
        );
        // Adaptive ratio: ⌈0.1 / 1⌉ = 1 sample, the same value.
        assert_close(
            &run(&f, [1.2, 1.2, 1.3, 1.3], params([1, 1], 1.0, 0)),
            &[8.25],
        );
    }

    /// Scale 0.5: box (2, 2, 10, 10) → (1, 1, 5, 5) → shifted (0.5 .. 4.5), bins of 2, one
    /// sample per bin at 1.5 and 3.5.
    #[test]
    fn test_spatial_scale() {
        let f = map(6, 6, |_, x| x);
        assert_close(
            &run(&f, [2.0, 2.0, 10.0, 10.0], params([2, 2], 0.5, 1)),
            &[1.5, 3.5, 1.5, 3.5],
        );
    }

    /// A direct transcription of torchvision's CPU kernel (per sample, four corners), to
    /// compare with the factored matrix form on random boxes.
    fn reference(f: &[f64], h: usize, w: usize, bx: [f64; 4], p: &RoiAlignParams) -> Vec<f64> {
        let bilinear = |mut y: f64, mut x: f64| -> f64 {
            if y < -1.0 || y > h as f64 || x < -1.0 || x > w as f64 {
                return 0.0;
            }
            y = y.max(0.0);
            x = x.max(0.0);
            let (mut yl, mut xl) = (y as usize, x as usize);
            let (yh, xh);
            if yl >= h - 1 {
                yl = h - 1;
                yh = h - 1;
                y = yl as f64;
            } else {
                yh = yl + 1;
            }
            if xl >= w - 1 {
                xl = w - 1;
                xh = w - 1;
                x = xl as f64;
            } else {
                xh = xl + 1;
            }
            let (ly, lx) = (y - yl as f64, x - xl as f64);
            let (hy, hx) = (1.0 - ly, 1.0 - lx);
            hy * hx * f[yl * w + xl]
                + hy * lx * f[yl * w + xh]
                + ly * hx * f[yh * w + xl]
                + ly * lx * f[yh * w + xh]
        };
        let offset = if p.aligned { 0.5 } else { 0.0 };
        let (sw, sh) = (
            bx[0] * p.spatial_scale - offset,
            bx[1] * p.spatial_scale - offset,
        );
        let (mut rw, mut rh) = (
            bx[2] * p.spatial_scale - offset - sw,
            bx[3] * p.spatial_scale - offset - sh,
        );
        if !p.aligned {
            rw = rw.max(1.0);
            rh = rh.max(1.0);
        }
        let [oh, ow] = p.output_size;
        let (bh, bw) = (rh / oh as f64, rw / ow as f64);
        let gh = if p.sampling_ratio > 0 {
            p.sampling_ratio
        } else {
            (rh / oh as f64).ceil() as i64
        };
        let gw = if p.sampling_ratio > 0 {
            p.sampling_ratio
        } else {
            (rw / ow as f64).ceil() as i64
        };
        let count = (gh * gw).max(1) as f64;
        let mut out = Vec::new();
        for ph in 0..oh {
            for pw in 0..ow {
                let mut sum = 0.0;
                for iy in 0..gh {
                    let y = sh + ph as f64 * bh + (iy as f64 + 0.5) * bh / gh as f64;
                    for ix in 0..gw {
                        let x = sw + pw as f64 * bw + (ix as f64 + 0.5) * bw / gw as f64;
                        sum += bilinear(y, x);
                    }
                }
                out.push(sum / count);
            }
        }
        out
    }

    #[test]
    fn test_matches_direct_kernel_on_random_boxes() {
        let (h, w) = (7usize, 9usize);
        let mut state = 12345u64;
        let mut rnd = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let values: Vec<f64> = (0..h * w).map(|_| rnd() * 2.0 - 1.0).collect();
        let f = Tensor::from_slice(&values).view([1, 1, h as i64, w as i64]);
        for case in 0..60 {
            let scale = if case % 3 == 0 { 0.5 } else { 1.0 };
            let x1 = rnd() * 24.0 - 6.0;
            let y1 = rnd() * 20.0 - 6.0;
            let bx = [x1, y1, x1 + rnd() * 12.0, y1 + rnd() * 10.0];
            let p = RoiAlignParams {
                output_size: [1 + case % 3, 1 + case % 4],
                spatial_scale: scale,
                sampling_ratio: case % 4 - 1,
                aligned: case % 5 != 0,
            };
            assert_close(&run(&f, bx, p), &reference(&values, h, w, bx, &p));
        }
    }

    /// Many boxes in one call (several chunks of mixed sizes) agree with the direct kernel.
    #[test]
    fn test_many_boxes_in_one_call() {
        let (h, w) = (11usize, 13usize);
        let values: Vec<f64> = (0..h * w).map(|i| ((i * 37) % 17) as f64 - 8.0).collect();
        let f = Tensor::from_slice(&values)
            .view([1, 1, h as i64, w as i64])
            .repeat([1, 2, 1, 1]);
        let p = params([3, 2], 0.5, 2);
        let boxes: Vec<[f64; 4]> = (0..70)
            .map(|i| {
                let (x1, y1) = ((i * 7 % 23) as f64 - 2.0, (i * 5 % 19) as f64 - 2.0);
                let size = 0.5 + (i * 13 % 29) as f64;
                [x1, y1, x1 + size, y1 + 0.7 * size]
            })
            .collect();
        let rows: Vec<f64> = boxes
            .iter()
            .flat_map(|b| [0.0, b[0], b[1], b[2], b[3]])
            .collect();
        let out = roi_align(&f, &Tensor::from_slice(&rows).view([-1, 5]), &p).unwrap();
        assert_eq!(out.size(), [70, 2, 3, 2]);
        for (i, b) in boxes.iter().enumerate() {
            let want = reference(&values, h, w, *b, &p);
            for c in 0..2 {
                let got = Vec::<f64>::try_from(out.get(i as i64).get(c).view([-1])).unwrap();
                assert_close(&got, &want);
            }
        }
    }

    /// Several images and boxes out of batch order: each output row is its own box's.
    #[test]
    fn test_batches_and_order() {
        let f =
            Tensor::cat(&[map(4, 4, |_, x| x), map(4, 4, |_, x| 10.0 + x)], 0).repeat([1, 2, 1, 1]);
        let boxes = Tensor::from_slice(&[
            1.0, 0.0, 0.0, 4.0, 4.0, 0.0, 0.0, 0.0, 4.0, 4.0, 1.0, 2.0, 0.0, 6.0, 4.0,
        ])
        .view([3, 5]);
        let out = roi_align(&f, &boxes, &params([1, 2], 1.0, 2)).unwrap();
        assert_eq!(out.size(), [3, 2, 1, 2]);
        let got = Vec::<f64>::try_from(out.to_kind(Kind::Double).view([-1])).unwrap();
        // Image 1 is 10 + x; its off-edge box gives (12 + 13)/2 and (13 + 0)/2.
        assert_close(
            &got,
            &[
                10.5, 12.5, 10.5, 12.5, 0.5, 2.5, 0.5, 2.5, 12.5, 6.5, 12.5, 6.5,
            ],
        );
    }

    /// Gradients reach the features: for a box whose 4 samples per axis all lie inside, the
    /// weights of each bin sum to 1, so d(sum of the 2x2 output)/dF sums to 4.
    #[test]
    fn test_differentiable_in_features() {
        let f = map(4, 4, |_, x| x).set_requires_grad(true);
        let boxes = Tensor::from_slice(&[0.0, 0.0, 0.0, 4.0, 4.0]).view([1, 5]);
        let out = roi_align(&f, &boxes, &params([2, 2], 1.0, 2)).unwrap();
        out.sum(Kind::Float).backward();
        let grad = f.grad();
        assert!((grad.sum(Kind::Float).double_value(&[]) - 4.0).abs() < 1e-6);
        // The samples sit on integer coordinates 0..3 on both axes: each pixel is sampled
        // once, by one bin, with weight 1/(2·2).
        let g = Vec::<f64>::try_from(grad.to_kind(Kind::Double).view([-1])).unwrap();
        assert_close(&g, &[0.25; 16]);
    }

    #[test]
    fn test_bad_inputs_are_clear_errors() {
        let f = map(4, 4, |_, x| x);
        let p = params([2, 2], 1.0, 2);
        let four = Tensor::zeros([1, 4], (Kind::Float, Device::Cpu));
        assert!(matches!(
            roi_align(&f, &four, &p),
            Err(NetsError::InputShape { .. })
        ));
        let bad_batch = Tensor::from_slice(&[1.0f32, 0.0, 0.0, 1.0, 1.0]).view([1, 5]);
        assert!(matches!(
            roi_align(&f, &bad_batch, &p),
            Err(NetsError::InvalidInput { .. })
        ));
        let nan = Tensor::from_slice(&[0.0f32, f32::NAN, 0.0, 1.0, 1.0]).view([1, 5]);
        assert!(matches!(
            roi_align(&f, &nan, &p),
            Err(NetsError::InvalidInput { .. })
        ));
        let empty = Tensor::zeros([0, 5], (Kind::Float, Device::Cpu));
        assert_eq!(roi_align(&f, &empty, &p).unwrap().size(), [0, 1, 2, 2]);
    }
}
