//! Box regression targets (Girshick et al., "Rich feature hierarchies...", CVPR 2014,
//! arXiv:1311.2524, Appendix C; Faster R-CNN Eq. 2), as torchvision's `BoxCoder`:
//! `dx = wx·(gx − ax)/aw`, `dy = wy·(gy − ay)/ah`, `dw = ww·ln(gw/aw)`, `dh = wh·ln(gh/ah)`
//! on centres and sizes; decoding clamps `dw, dh` to `ln(1000/16)` before `exp`.

use serde::{Deserialize, Serialize};
use tch::Tensor;

use crate::error::{NetsError, Result};

/// Smooth-L1 β of both box losses (torchvision's `rpn.py` and `roi_heads.py`: 1/9).
pub(crate) const SMOOTH_L1_BETA: f64 = 1.0 / 9.0;

/// Encodes boxes relative to reference boxes (anchors or proposals) and back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxCoder {
    /// `(wx, wy, ww, wh)`: (1, 1, 1, 1) for the RPN, (10, 10, 5, 5) for the RoI box head.
    pub weights: [f64; 4],
    /// Upper bound of `dw/ww`, `dh/wh` when decoding, `ln(1000/16)` in torchvision.
    pub scale_clamp: f64,
}

impl BoxCoder {
    /// The RPN's coder.
    pub fn rpn() -> Self {
        Self {
            weights: [1.0; 4],
            scale_clamp: (1000.0f64 / 16.0).ln(),
        }
    }

    /// The RoI box head's coder.
    pub fn roi_heads() -> Self {
        Self {
            weights: [10.0, 10.0, 5.0, 5.0],
            ..Self::rpn()
        }
    }

    fn check(name: &str, boxes: &Tensor) -> Result<()> {
        match boxes.size().as_slice() {
            &[_, 4] => Ok(()),
            _ => Err(NetsError::InputShape {
                name: name.into(),
                expected: "[K, 4]".into(),
                actual: boxes.size(),
            }),
        }
    }

    fn centre_size(boxes: &Tensor) -> [Tensor; 4] {
        let (x1, y1, x2, y2) = (
            boxes.select(1, 0),
            boxes.select(1, 1),
            boxes.select(1, 2),
            boxes.select(1, 3),
        );
        let (w, h) = (&x2 - &x1, &y2 - &y1);
        [x1 + 0.5 * &w, y1 + 0.5 * &h, w, h]
    }

    /// Regression targets `[K, 4]` of `boxes` `[K, 4]` against `reference` `[K, 4]`.
    pub fn encode(&self, boxes: &Tensor, reference: &Tensor) -> Result<Tensor> {
        Self::check("boxes", boxes)?;
        Self::check("reference", reference)?;
        if boxes.size() != reference.size() {
            return Err(NetsError::InputShape {
                name: "boxes".into(),
                expected: format!("{:?} (as reference)", reference.size()),
                actual: boxes.size(),
            });
        }
        let [wx, wy, ww, wh] = self.weights;
        let [gx, gy, gw, gh] = Self::centre_size(boxes);
        let [ax, ay, aw, ah] = Self::centre_size(reference);
        let dx = wx * (gx - &ax) / &aw;
        let dy = wy * (gy - &ay) / &ah;
        let dw = ww * (gw / aw).log();
        let dh = wh * (gh / ah).log();
        Ok(Tensor::stack(&[dx, dy, dw, dh], 1))
    }

    /// Boxes `[K, 4]` from regression `deltas` `[K, 4]` against `reference` `[K, 4]`.
    pub fn decode(&self, deltas: &Tensor, reference: &Tensor) -> Result<Tensor> {
        Self::check("deltas", deltas)?;
        Self::check("reference", reference)?;
        if deltas.size() != reference.size() {
            return Err(NetsError::InputShape {
                name: "deltas".into(),
                expected: format!("{:?} (as reference)", reference.size()),
                actual: deltas.size(),
            });
        }
        let [wx, wy, ww, wh] = self.weights;
        let [ax, ay, aw, ah] = Self::centre_size(reference);
        let dx = deltas.select(1, 0) / wx;
        let dy = deltas.select(1, 1) / wy;
        let dw = (deltas.select(1, 2) / ww).clamp_max(self.scale_clamp);
        let dh = (deltas.select(1, 3) / wh).clamp_max(self.scale_clamp);
        let cx = dx * &aw + ax;
        let cy = dy * &ah + ay;
        let half_w = 0.5 * dw.exp() * aw;
        let half_h = 0.5 * dh.exp() * ah;
        Ok(Tensor::stack(
            &[&cx - &half_w, &cy - &half_h, cx + half_w, cy + half_h],
            1,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    fn boxes(v: &[f32]) -> Tensor {
        Tensor::from_slice(v).view([-1, 4])
    }

    #[test]
    fn test_encode_by_hand() {
        // Anchor centre (5, 5) size 10x10; box centre (10, 7.5) size 10x5.
        let d = BoxCoder::rpn()
            .encode(&boxes(&[5., 5., 15., 10.]), &boxes(&[0., 0., 10., 10.]))
            .unwrap();
        let got = Vec::<f32>::try_from(d.view([-1])).unwrap();
        let want = [0.5, 0.25, 0.0, 0.5f32.ln()];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
        let d = BoxCoder::roi_heads()
            .encode(&boxes(&[5., 5., 15., 10.]), &boxes(&[0., 0., 10., 10.]))
            .unwrap();
        let got = Vec::<f32>::try_from(d.view([-1])).unwrap();
        assert!(
            (got[0] - 5.0).abs() < 1e-5 && (got[3] - 5.0 * 0.5f32.ln()).abs() < 1e-5,
            "{got:?}"
        );
    }

    #[test]
    fn test_decode_inverts_encode() {
        tch::manual_seed(3);
        let opts = (Kind::Double, Device::Cpu);
        let xy = Tensor::rand([50, 2], opts) * 100.0;
        let reference = Tensor::cat(&[&xy, &(&xy + Tensor::rand([50, 2], opts) * 50.0 + 1.0)], 1);
        let xy = Tensor::rand([50, 2], opts) * 100.0;
        let target = Tensor::cat(&[&xy, &(&xy + Tensor::rand([50, 2], opts) * 50.0 + 1.0)], 1);
        for coder in [BoxCoder::rpn(), BoxCoder::roi_heads()] {
            let d = coder.encode(&target, &reference).unwrap();
            let back = coder.decode(&d, &reference).unwrap();
            let err = (back - &target).abs().max().double_value(&[]);
            assert!(err < 1e-9, "max error {err}");
        }
    }

    #[test]
    fn test_decode_clamps_sizes() {
        let coder = BoxCoder::rpn();
        let huge = boxes(&[0., 0., 100., 100.]);
        let out = coder.decode(&huge, &boxes(&[0., 0., 16., 16.])).unwrap();
        let w = Vec::<f32>::try_from(out.view([-1])).unwrap();
        // dw = 100 is capped at ln(1000/16): width 62.5 · 16 = 1000 px around the centre x = 8.
        assert!(
            (w[2] - w[0] - 1000.0).abs() < 1e-2 && (w[0] + w[2] - 16.0).abs() < 1e-3,
            "{w:?}"
        );
        assert!(
            coder
                .decode(
                    &boxes(&[0., 0., 1., 1.]),
                    &Tensor::zeros([2, 4], (Kind::Float, Device::Cpu))
                )
                .is_err()
        );
    }
}
