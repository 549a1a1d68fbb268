//! Finer features for the mask head. AffordanceNet pools its masks from the detection
//! level (C3 at stride 8 in the small models), where the support band, the bottom tenth of
//! a container's outer wall, is one or two feature cells high. One top-down step of a
//! Feature Pyramid Network (Lin et al., CVPR 2017, arXiv:1612.03144, Section 3) merges
//! layer1 (C2, stride 4) into it: `P = conv3x3(conv1x1(C2) + up(C))`, and the mask RoIs
//! are pooled from `P`. The RPN and the box head keep the detection level.
//!
//! Two departures from the FPN paper, both so that a network trained without this step
//! starts, when its weights are loaded into one with it (`a4t train --init`), exactly
//! where it was:
//! - `up` is bilinear (align_corners = false, as RoIAlign's aligned sampling) instead of
//!   nearest, so that RoIAlign on `up(C)` samples nearly what RoIAlign on `C` did;
//! - the lateral 1x1 convolution starts at zero and the 3x3 smoothing at the identity (its
//!   centre tap), so `P = up(C)` before training. The gradient of the lateral weights is
//!   not zero there (it is C2 times the gradient of `P`), so C2 enters as training goes.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::error::{NetsError, Result};
use crate::layers::{ConvSpec, conv2d, nchw};

/// Where the mask head's RoIs are pooled from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskFeatures {
    /// The detection level itself (AffordanceNet, Mask R-CNN's C4 head).
    #[default]
    Detection,
    /// The detection level merged top-down with C2 (stride 4): [`MaskFpn`].
    FpnC2,
}

/// The top-down merge of C2 into the detection level. Variables: `lateral.{weight,bias}`
/// (1x1, C2 channels → C), `smooth.{weight,bias}` (3x3, C → C).
#[derive(Debug)]
pub struct MaskFpn {
    lateral: nn::Conv2D,
    smooth: nn::Conv2D,
    /// Detection stride / C2 stride (2 for C3, 4 for C4).
    factor: i64,
}

impl MaskFpn {
    /// The merge of `c2_channels` C2 features into `channels` features of a level `factor`
    /// times coarser, with variables under `path`, initialised to `P = up(C)`.
    pub fn new(path: nn::Path, c2_channels: i64, channels: i64, factor: i64) -> Self {
        let lateral = conv2d(
            &path / "lateral",
            ConvSpec::new(c2_channels, channels, 1).with_bias(),
        );
        let smooth = conv2d(
            &path / "smooth",
            ConvSpec::new(channels, channels, 3).with_bias(),
        );
        tch::no_grad(|| {
            let _ = lateral.ws.shallow_clone().zero_();
            let mut w = smooth.ws.shallow_clone();
            let _ = w.zero_();
            // weight[o, i, 1, 1] = δ(o, i): the centre tap passes each channel through.
            let eye = Tensor::eye(channels, (Kind::Float, path.device()));
            w.select(3, 1).select(2, 1).copy_(&eye);
        });
        Self {
            lateral,
            smooth,
            factor,
        }
    }

    /// `P = smooth(lateral(c2) + up(top))` at C2's size.
    ///
    /// # Shapes
    /// `c2` `[N, C2, H, W]`, `top` `[N, C, h, w]` with `factor·h ≥ H`, `factor·w ≥ W` (the
    /// backbone's strided convolutions round up) → `[N, C, H, W]`.
    pub fn forward(&self, c2: &Tensor, top: &Tensor) -> Result<Tensor> {
        let four_d = |name: &str, t: &Tensor| {
            nchw(t).ok_or_else(|| NetsError::InputShape {
                name: format!("mask_fpn {name}"),
                expected: "[N, C, H, W]".into(),
                actual: t.size(),
            })
        };
        let [n, _, h, w] = four_d("c2", c2)?;
        let [tn, _, th, tw] = four_d("top", top)?;
        let f = self.factor;
        if tn != n || f * th < h || f * tw < w {
            return Err(NetsError::InputShape {
                name: "mask_fpn top".into(),
                expected: format!(
                    "[{n}, C, ≥{}, ≥{}] (C2 is {h}x{w}, factor {f})",
                    h / f,
                    w / f
                ),
                actual: top.size(),
            });
        }
        let up = top
            .upsample_bilinear2d([f * th, f * tw], false, f as f64, f as f64)
            .narrow(2, 0, h)
            .narrow(3, 0, w);
        Ok(self.smooth.forward(&(self.lateral.forward(c2) + up)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn test_starts_as_the_upsampled_top_level() {
        let vs = nn::VarStore::new(Device::Cpu);
        let fpn = MaskFpn::new(vs.root(), 3, 4, 2);
        tch::manual_seed(0);
        let c2 = Tensor::randn([1, 3, 5, 6], (Kind::Float, Device::Cpu));
        let top = Tensor::randn([1, 4, 3, 3], (Kind::Float, Device::Cpu));
        let p = fpn.forward(&c2, &top).unwrap();
        assert_eq!(p.size(), vec![1, 4, 5, 6]);
        // Bilinear ×2 with align_corners = false, by hand: fine pixel x samples the coarse
        // map at (x + 0.5) / 2 − 0.5, clamped at 0. Fine (0, 0) → coarse (0, 0) exactly;
        // fine (1, 1) → (0.25, 0.25); fine (2, 3) → (0.75, 1.25).
        let t = |c: i64, y: i64, x: i64| top.double_value(&[0, c, y, x]);
        for c in 0..4 {
            let p = |y: i64, x: i64| p.double_value(&[0, c, y, x]);
            assert!((p(0, 0) - t(c, 0, 0)).abs() < 1e-6);
            let bilinear = |y: f64, x: f64| {
                let (y0, x0) = (y.floor() as i64, x.floor() as i64);
                let (fy, fx) = (y - y0 as f64, x - x0 as f64);
                (1.0 - fy) * ((1.0 - fx) * t(c, y0, x0) + fx * t(c, y0, x0 + 1))
                    + fy * ((1.0 - fx) * t(c, y0 + 1, x0) + fx * t(c, y0 + 1, x0 + 1))
            };
            assert!((p(1, 1) - bilinear(0.25, 0.25)).abs() < 1e-5);
            assert!((p(2, 3) - bilinear(0.75, 1.25)).abs() < 1e-5);
        }
    }

    #[test]
    fn test_roi_align_on_the_fine_map_matches_the_coarse_one() {
        use crate::roi_align::{RoiAlignParams, roi_align};
        // On a linear ramp, bilinear sampling is exact, so RoIAlign at stride 4 on up(C)
        // must equal RoIAlign at stride 8 on C wherever no border clamping enters: this
        // pins the pixel-centre convention (coarse j at 8j + 4, fine i at 4i + 2).
        let vs = nn::VarStore::new(Device::Cpu);
        let fpn = MaskFpn::new(vs.root(), 2, 1, 2);
        let (h, w) = (8, 10);
        let ramp = Tensor::arange(w, (Kind::Float, Device::Cpu)).view([1, 1, 1, w]) * 1.5
            + Tensor::arange(h, (Kind::Float, Device::Cpu)).view([1, 1, h, 1]) * 0.25;
        let c2 = Tensor::zeros([1, 2, 2 * h, 2 * w], (Kind::Float, Device::Cpu));
        let fine = fpn.forward(&c2, &ramp).unwrap();
        let rois = Tensor::from_slice(&[0.0f32, 13.0, 11.0, 61.0, 50.0]).view([1, 5]);
        let coarse = roi_align(&ramp, &rois, &RoiAlignParams::new([5, 5], 1.0 / 8.0)).unwrap();
        let fine = roi_align(&fine, &rois, &RoiAlignParams::new([5, 5], 1.0 / 4.0)).unwrap();
        let diff = (&coarse - &fine).abs().max().double_value(&[]);
        assert!(diff < 1e-4, "max difference {diff}");
        // The ramp itself: x-slope 1.5 per coarse cell, 1.5/8 per image pixel.
        let step = coarse.double_value(&[0, 0, 0, 1]) - coarse.double_value(&[0, 0, 0, 0]);
        assert!((step - 1.5 / 8.0 * 48.0 / 5.0).abs() < 1e-4, "{step}");
    }

    #[test]
    fn test_c2_enters_through_the_lateral_gradient() {
        let vs = nn::VarStore::new(Device::Cpu);
        let fpn = MaskFpn::new(&vs.root() / "mask_fpn", 3, 4, 2);
        let c2 = Tensor::ones([1, 3, 4, 4], (Kind::Float, Device::Cpu));
        let top = Tensor::ones([1, 4, 2, 2], (Kind::Float, Device::Cpu));
        fpn.forward(&c2, &top).unwrap().sum(Kind::Float).backward();
        let vars = vs.variables();
        let grad = vars["mask_fpn.lateral.weight"].grad();
        assert!(grad.abs().sum(Kind::Float).double_value(&[]) > 0.0);
    }

    #[test]
    fn test_a_too_small_top_level_is_refused() {
        let vs = nn::VarStore::new(Device::Cpu);
        let fpn = MaskFpn::new(vs.root(), 3, 4, 2);
        let c2 = Tensor::zeros([1, 3, 8, 8], (Kind::Float, Device::Cpu));
        let top = Tensor::zeros([1, 4, 3, 4], (Kind::Float, Device::Cpu));
        let err = fpn.forward(&c2, &top).unwrap_err().to_string();
        assert!(err.contains("mask_fpn top"), "{err}");
    }
}
