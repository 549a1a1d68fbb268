//! Anchors of the region proposal network (Ren, He, Girshick, Sun, "Faster R-CNN", NeurIPS
//! 2015, arXiv:1506.01497, Section 3.1.1), as torchvision's `AnchorGenerator`: per feature
//! cell, one anchor per (aspect ratio, size) pair, ratios outer, centred on the cell's
//! top-left corner `(x·stride, y·stride)`, corners rounded to integers.

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::error::{NetsError, Result};

/// Anchors for one feature map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorGenerator {
    /// Anchor sizes in input pixels (the square root of the anchor area).
    pub sizes: Vec<f64>,
    /// Aspect ratios, height / width.
    pub aspect_ratios: Vec<f64>,
    /// Input pixels per feature cell.
    pub stride: f64,
}

impl AnchorGenerator {
    /// Faster R-CNN's single-map setting: sizes 32..512, ratios 0.5, 1, 2, on stride 16.
    pub fn faster_rcnn_c4() -> Self {
        Self {
            sizes: vec![32.0, 64.0, 128.0, 256.0, 512.0],
            aspect_ratios: vec![0.5, 1.0, 2.0],
            stride: 16.0,
        }
    }

    /// Anchors per feature cell.
    pub fn anchors_per_cell(&self) -> usize {
        self.sizes.len() * self.aspect_ratios.len()
    }

    fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("sizes", &self.sizes),
            ("aspect_ratios", &self.aspect_ratios),
        ] {
            if v.is_empty() || v.len() > 32 || v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(NetsError::InvalidConfig {
                    field: format!("anchors.{field}"),
                    reason: format!("{v:?} must hold 1 to 32 finite, positive values"),
                });
            }
            if field == "sizes" && v.iter().any(|x| *x > 8192.0) {
                return Err(NetsError::InvalidConfig {
                    field: format!("anchors.{field}"),
                    reason: format!("{v:?}: anchors larger than 8192 px"),
                });
            }
        }
        if !(self.stride.is_finite() && self.stride > 0.0 && self.stride <= 1024.0) {
            return Err(NetsError::InvalidConfig {
                field: "anchors.stride".into(),
                reason: format!("{} must be in (0, 1024]", self.stride),
            });
        }
        Ok(())
    }

    /// The anchors of one cell at the origin: `round([−w, −h, w, h] / 2)` with
    /// `h = size·√ratio`, `w = size/√ratio`, ratio-major order (torchvision's
    /// `generate_anchors`).
    pub fn cell_anchors(&self) -> Result<Vec<[f64; 4]>> {
        self.validate()?;
        let mut anchors = Vec::with_capacity(self.anchors_per_cell());
        for &ratio in &self.aspect_ratios {
            let (h_ratio, w_ratio) = (ratio.sqrt(), 1.0 / ratio.sqrt());
            for &size in &self.sizes {
                let (w, h) = (w_ratio * size, h_ratio * size);
                // torch.round rounds half to even, as f64::round_ties_even.
                anchors.push([-w / 2.0, -h / 2.0, w / 2.0, h / 2.0].map(f64::round_ties_even));
            }
        }
        Ok(anchors)
    }

    /// All anchors of a `height`x`width` feature map, `[height·width·A, 4]` (float), in
    /// row-major cell order then cell-anchor order, matching the RPN head's outputs
    /// flattened from `[N, A, H, W]` permuted to `[N, H, W, A]`.
    pub fn grid_anchors(&self, height: i64, width: i64, device: Device) -> Result<Tensor> {
        let cell = self.cell_anchors()?;
        let mut out = Vec::with_capacity((height * width) as usize * cell.len() * 4);
        for y in 0..height {
            for x in 0..width {
                let (sx, sy) = (x as f64 * self.stride, y as f64 * self.stride);
                for a in &cell {
                    out.extend([a[0] + sx, a[1] + sy, a[2] + sx, a[3] + sy].map(|v| v as f32));
                }
            }
        }
        Ok(Tensor::from_slice(&out)
            .view([-1, 4])
            .to_kind(Kind::Float)
            .to_device(device))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_cell_anchors_by_hand() {
        let g = AnchorGenerator {
            sizes: vec![32.0],
            aspect_ratios: vec![0.5, 1.0, 2.0],
            stride: 16.0,
        };
        // ratio 0.5: h = 32/√2 = 22.63, w = 45.25 → ±11.31, ±22.63 → 11, 23.
        assert_eq!(
            g.cell_anchors().unwrap(),
            vec![
                [-23.0, -11.0, 23.0, 11.0],
                [-16.0, -16.0, 16.0, 16.0],
                [-11.0, -23.0, 11.0, 23.0]
            ]
        );
    }

    #[test]
    fn test_grid_anchors_order_and_shift() {
        let g = AnchorGenerator {
            sizes: vec![32.0, 64.0],
            aspect_ratios: vec![1.0],
            stride: 16.0,
        };
        let a = g.grid_anchors(2, 3, Device::Cpu).unwrap();
        assert_eq!(a.size(), [2 * 3 * 2, 4]);
        let v = Vec::<f32>::try_from(a.view([-1])).unwrap();
        let row = |i: usize| [v[4 * i], v[4 * i + 1], v[4 * i + 2], v[4 * i + 3]];
        assert_eq!(row(0), [-16.0, -16.0, 16.0, 16.0]); // cell (0, 0), size 32
        assert_eq!(row(1), [-32.0, -32.0, 32.0, 32.0]); // cell (0, 0), size 64
        assert_eq!(row(2), [0.0, -16.0, 32.0, 16.0]); // cell (y 0, x 1)
        assert_eq!(row(6), [-16.0, 0.0, 16.0, 32.0]); // cell (y 1, x 0)
    }

    #[test]
    fn test_bad_anchor_configs() {
        let g = AnchorGenerator {
            sizes: vec![],
            ..AnchorGenerator::faster_rcnn_c4()
        };
        assert!(g.cell_anchors().is_err());
        let g = AnchorGenerator {
            aspect_ratios: vec![0.0],
            ..AnchorGenerator::faster_rcnn_c4()
        };
        assert!(g.grid_anchors(1, 1, Device::Cpu).is_err());
        assert_eq!(AnchorGenerator::faster_rcnn_c4().anchors_per_cell(), 15);
    }
}
