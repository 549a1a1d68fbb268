//! The two DeepLabv3+ models of a4t, as ClearGrasp uses them (Sajjan et al., "ClearGrasp: 3D
//! Shape Estimation of Transparent Objects for Manipulation", ICRA 2020, arXiv:1910.02550):
//! camera-frame surface normals (3 channels, L2-normalised, cosine loss) and boundaries
//! (background / occlusion boundary / contact edge, class-weighted cross-entropy with
//! weights [1, 5, 3], or a focal loss).

use serde::{Deserialize, Serialize};
use tch::{Kind, Reduction, Tensor, nn};

use crate::error::{NetsError, Result};
use crate::layers::nchw;
use crate::seg::deeplab::{DeepLabConfig, DeepLabV3Plus};

/// Normal components per pixel.
pub const NORMAL_CHANNELS: i64 = 3;
/// Boundary classes: 0 background, 1 occlusion boundary, 2 contact edge (ClearGrasp's ids).
pub const BOUNDARY_CLASSES: i64 = 3;

/// `x / max(‖x‖₂, 1e-12)` over dimension 1, as `torch.nn.functional.normalize`.
pub fn l2_normalize(xs: &Tensor) -> Tensor {
    let norm = xs
        .square()
        .sum_dim_intlist([1i64].as_slice(), true, xs.kind())
        .clamp_min(1e-24)
        .sqrt();
    xs / norm
}

/// The surface-normal network: DeepLabv3+ with 3 outputs, L2-normalised per pixel.
#[derive(Debug)]
pub struct NormalsNet {
    net: DeepLabV3Plus,
}

impl NormalsNet {
    /// Builds the network under `path`.
    pub fn new(path: nn::Path, config: &DeepLabConfig) -> Result<Self> {
        Ok(Self {
            net: DeepLabV3Plus::new(path, config, NORMAL_CHANNELS)?,
        })
    }

    /// The underlying DeepLabv3+.
    pub fn deeplab(&self) -> &DeepLabV3Plus {
        &self.net
    }

    /// Folds the batch norms into the convolutions, for inference
    /// ([`DeepLabV3Plus::fold_batch_norms`]).
    pub fn fold_batch_norms(&mut self) {
        self.net.fold_batch_norms();
    }

    /// Unit normals `[N, 3, H, W]` of `image` `[N, 3, H, W]`, in the frame of the training
    /// targets (a4t uses the camera frame, pointing towards the camera).
    pub fn forward_t(&self, image: &Tensor, train: bool) -> Result<Tensor> {
        Ok(l2_normalize(&self.net.forward_t(image, train)?))
    }
}

/// The boundary network: DeepLabv3+ with 3 class logits per pixel.
#[derive(Debug)]
pub struct BoundaryNet {
    net: DeepLabV3Plus,
}

impl BoundaryNet {
    /// Builds the network under `path`.
    pub fn new(path: nn::Path, config: &DeepLabConfig) -> Result<Self> {
        Ok(Self {
            net: DeepLabV3Plus::new(path, config, BOUNDARY_CLASSES)?,
        })
    }

    /// The underlying DeepLabv3+.
    pub fn deeplab(&self) -> &DeepLabV3Plus {
        &self.net
    }

    /// Folds the batch norms into the convolutions, for inference
    /// ([`DeepLabV3Plus::fold_batch_norms`]).
    pub fn fold_batch_norms(&mut self) {
        self.net.fold_batch_norms();
    }

    /// Class logits `[N, 3, H, W]` of `image` `[N, 3, H, W]`; softmax over dim 1 gives
    /// P(background / occlusion / contact).
    pub fn forward_t(&self, image: &Tensor, train: bool) -> Result<Tensor> {
        self.net.forward_t(image, train)
    }
}

fn shape_error(name: &str, expected: String, actual: &Tensor) -> NetsError {
    NetsError::InputShape {
        name: name.into(),
        expected,
        actual: actual.size(),
    }
}

/// Mean of `1 − cos(pred, target)` over the pixels with a target normal (non-zero target
/// vector; ClearGrasp stores missing normals as zeros) and `valid` (if given), as ClearGrasp's
/// `loss_fn_cosine`. Zero (with a graph) when no pixel counts.
///
/// `valid` may also be a float map of per-pixel weights `v ≥ 0`: the loss is then the
/// weighted mean `Σ m·v·(1 − cos) / max(1, Σ m·v)` with `m` the has-a-target mask (a 0/1 map
/// is the plain mean over its pixels). The normals task uses this to up-weight the
/// transparent objects (`[normals] object_weight`). With weights below 1 the
/// denominator's clamp at 1 can bite, so keep every weight ≥ 1 or the sum large.
///
/// # Shapes
/// `pred`, `target` `[N, 3, H, W]`; `valid` `[N, H, W]` (bool, 0/1 or float weights).
pub fn cosine_loss(pred: &Tensor, target: &Tensor, valid: Option<&Tensor>) -> Result<Tensor> {
    let (cos, weight) = weighted_cosines(pred, target, valid)?;
    Ok(weighted_mean(1.0 - cos, &weight))
}

/// Cosines beyond which [`angular_loss`] is flat: `acos` has an infinite slope at ±1, so
/// the angle is taken of the cosine clamped to ±0.999 (below 2.6° or above 177.4° the pixel
/// adds a constant and no gradient), as Bae et al.'s `AL` loss masks `|cos| ≥ 0.999` out.
pub const ANGULAR_LOSS_MAX_COS: f64 = 0.999;

/// Mean angle in radians, `acos(cos(pred, target))`, over the same pixels and with the same
/// weights as [`cosine_loss`]: the angular loss of Bae, Budvytis and Cipolla, "Estimating and
/// Exploiting the Aleatoric Uncertainty in Surface Normal Estimation" (ICCV 2021, Table 1:
/// it beats L2 and `1 − cos` on every angular metric). Its gradient has the same size at
/// every error where `1 − cos` fades as `sin θ` near 0°, so it keeps pulling the many
/// pixels a few degrees off, which the mean angle of DESIGN.md "Metrics" counts linearly.
/// The cosine is clamped to ±[`ANGULAR_LOSS_MAX_COS`].
///
/// # Shapes
/// As [`cosine_loss`].
pub fn angular_loss(pred: &Tensor, target: &Tensor, valid: Option<&Tensor>) -> Result<Tensor> {
    let (cos, weight) = weighted_cosines(pred, target, valid)?;
    let angle = cos
        .clamp(-ANGULAR_LOSS_MAX_COS, ANGULAR_LOSS_MAX_COS)
        .acos();
    Ok(weighted_mean(angle, &weight))
}

/// The per-pixel cosine of `pred` and `target` `[N, H, W]` and the pixels' weights: the
/// has-a-target mask times `valid` (see [`cosine_loss`]).
fn weighted_cosines(
    pred: &Tensor,
    target: &Tensor,
    valid: Option<&Tensor>,
) -> Result<(Tensor, Tensor)> {
    let Some([n, 3, h, w]) = nchw(pred) else {
        return Err(shape_error("pred", "[N, 3, H, W]".into(), pred));
    };
    if target.size() != [n, 3, h, w] {
        return Err(shape_error(
            "target",
            format!("[{n}, 3, {h}, {w}] (as pred)"),
            target,
        ));
    }
    let dim = [1i64];
    let dot = (pred * target).sum_dim_intlist(dim.as_slice(), false, Kind::Float); // [N, H, W]
    let norm = |t: &Tensor| {
        t.square()
            .sum_dim_intlist(dim.as_slice(), false, Kind::Float)
            .sqrt()
    };
    let (pn, tn) = (norm(pred), norm(target));
    let mut weight = tn.gt(1e-6).to_kind(Kind::Float);
    if let Some(valid) = valid {
        if valid.size() != [n, h, w] {
            return Err(shape_error("valid", format!("[{n}, {h}, {w}]"), valid));
        }
        weight *= valid.to_kind(Kind::Float);
    }
    Ok((dot / (pn * tn).clamp_min(1e-8), weight))
}

/// `Σ weight·loss / max(1, Σ weight)`.
fn weighted_mean(loss: Tensor, weight: &Tensor) -> Tensor {
    let count = weight.sum(Kind::Float).clamp_min(1.0);
    (loss * weight).sum(Kind::Float) / count
}

/// Glass classes: 0 background, 1 transparent object.
pub const GLASS_CLASSES: i64 = 2;

/// Weights of background and glass in [`glass_loss`]: objects cover about a tenth of a
/// frame, and an unweighted cross-entropy under-segments the rarer class (ClearGrasp's
/// boundary weights [1, 5, 3] answer the same imbalance for thinner classes).
pub const GLASS_CLASS_WEIGHTS: [f64; 2] = [1.0, 3.0];

/// The glass network (ClearGrasp's mask network, Sajjan et al. 2020): DeepLabv3+ with 2
/// class logits per pixel, background and transparent object.
#[derive(Debug)]
pub struct GlassNet {
    net: DeepLabV3Plus,
}

impl GlassNet {
    /// Builds the network under `path`.
    pub fn new(path: nn::Path, config: &DeepLabConfig) -> Result<Self> {
        Ok(Self {
            net: DeepLabV3Plus::new(path, config, GLASS_CLASSES)?,
        })
    }

    /// The underlying DeepLabv3+.
    pub fn deeplab(&self) -> &DeepLabV3Plus {
        &self.net
    }

    /// Folds the batch norms into the convolutions, for inference
    /// ([`DeepLabV3Plus::fold_batch_norms`]).
    pub fn fold_batch_norms(&mut self) {
        self.net.fold_batch_norms();
    }

    /// Class logits `[N, 2, H, W]` of `image` `[N, 3, H, W]`; softmax over dim 1 gives
    /// P(background / glass).
    pub fn forward_t(&self, image: &Tensor, train: bool) -> Result<Tensor> {
        self.net.forward_t(image, train)
    }
}

/// The glass loss: cross-entropy weighted by [`GLASS_CLASS_WEIGHTS`], normalised by the
/// summed weights (PyTorch's `CrossEntropyLoss(weight=...)` mean).
///
/// # Shapes
/// `logits` `[N, 2, H, W]`; `target` `[N, H, W]` integer ids, 0 background, 1 glass.
pub fn glass_loss(logits: &Tensor, target: &Tensor) -> Result<Tensor> {
    let Some([n, GLASS_CLASSES, h, w]) = nchw(logits) else {
        return Err(shape_error("logits", "[N, 2, H, W]".into(), logits));
    };
    if target.size() != [n, h, w] || target.is_floating_point() {
        return Err(shape_error(
            "target",
            format!("[{n}, {h}, {w}] (integer ids 0 or 1)"),
            target,
        ));
    }
    let weights = Tensor::from_slice(&GLASS_CLASS_WEIGHTS)
        .to_kind(logits.kind())
        .to_device(logits.device());
    let target = target.to_kind(Kind::Int64).clamp(0, GLASS_CLASSES - 1);
    Ok(logits.cross_entropy_loss(&target, Some(weights), Reduction::Mean, -100, 0.0))
}

/// The boundary loss; targets outside `0..3` are ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BoundaryLoss {
    /// Cross-entropy weighted per target class, normalised by the summed weights (PyTorch's
    /// `CrossEntropyLoss(weight=...)` mean). ClearGrasp uses [1, 5, 3].
    WeightedCrossEntropy {
        /// Weight of background, occlusion boundary, contact edge.
        class_weights: [f64; 3],
    },
    /// Focal loss (Lin, Goyal, Girshick, He, Dollár, "Focal Loss for Dense Object
    /// Detection", ICCV 2017, arXiv:1708.02002): `−w_t (1 − p_t)^γ log p_t`, normalised by
    /// the summed weights, so γ = 0 is the weighted cross-entropy.
    Focal {
        /// Focusing parameter γ (2 in the paper).
        gamma: f64,
        /// Per-class weights (the paper's α_t).
        class_weights: [f64; 3],
    },
}

impl Default for BoundaryLoss {
    /// ClearGrasp's class-weighted cross-entropy, weights [1, 5, 3].
    fn default() -> Self {
        BoundaryLoss::WeightedCrossEntropy {
            class_weights: [1.0, 5.0, 3.0],
        }
    }
}

/// The boundary loss of `logits` against label ids.
///
/// # Shapes
/// `logits` `[N, 3, H, W]`; `target` `[N, H, W]` integer label ids.
pub fn boundary_loss(logits: &Tensor, target: &Tensor, loss: &BoundaryLoss) -> Result<Tensor> {
    let Some([n, BOUNDARY_CLASSES, h, w]) = nchw(logits) else {
        return Err(shape_error("logits", "[N, 3, H, W]".into(), logits));
    };
    if target.size() != [n, h, w] || target.is_floating_point() {
        return Err(shape_error(
            "target",
            format!("[{n}, {h}, {w}] (integer label ids)"),
            target,
        ));
    }
    let target = target.to_kind(Kind::Int64);
    let in_range = target.ge(0).logical_and(&target.lt(BOUNDARY_CLASSES));
    let options = (logits.kind(), logits.device());
    match loss {
        BoundaryLoss::WeightedCrossEntropy { class_weights } => {
            let weights = Tensor::from_slice(class_weights)
                .to_kind(options.0)
                .to_device(options.1);
            let ignore = -100;
            let target = target.where_self(
                &in_range,
                &Tensor::full([], ignore, (Kind::Int64, options.1)),
            );
            Ok(logits.cross_entropy_loss(&target, Some(weights), Reduction::Mean, ignore, 0.0))
        }
        BoundaryLoss::Focal {
            gamma,
            class_weights,
        } => {
            let weights = Tensor::from_slice(class_weights)
                .to_kind(options.0)
                .to_device(options.1);
            let safe = target.clamp(0, BOUNDARY_CLASSES - 1);
            let log_pt = logits
                .log_softmax(1, options.0)
                .gather(1, &safe.unsqueeze(1), false)
                .squeeze_dim(1);
            let w = weights
                .index_select(0, &safe.flatten(0, -1))
                .view([n, h, w])
                * in_range.to_kind(options.0);
            let one_minus_pt: Tensor = 1.0 - log_pt.exp();
            let focal = one_minus_pt.clamp_min(0.0).pow_tensor_scalar(*gamma);
            Ok(-(w.shallow_clone() * focal * log_pt).sum(options.0)
                / w.sum(options.0).clamp_min(1e-12))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;
    use tch::nn::OptimizerConfig;

    fn t(values: &[f32], shape: &[i64]) -> Tensor {
        Tensor::from_slice(values).view(shape)
    }

    fn scalar(x: &Tensor) -> f64 {
        x.double_value(&[])
    }

    /// Three pixels, channel-major: pred (1,0,0), (1,1,0), (0,0,1); target (0,1,0),
    /// (1,0,0), (0,0,0). Pixel 3 has no target; 1 − cos is 1 and 1 − 1/√2.
    #[test]
    fn test_cosine_loss_by_hand() {
        let pred = t(&[1., 1., 0., 0., 1., 0., 0., 0., 1.], &[1, 3, 1, 3]);
        let target = t(&[0., 1., 0., 1., 0., 0., 0., 0., 0.], &[1, 3, 1, 3]);
        let want = (1.0 + (1.0 - 0.5f64.sqrt())) / 2.0;
        assert!((scalar(&cosine_loss(&pred, &target, None).unwrap()) - want).abs() < 1e-6);
        let valid = Tensor::from_slice(&[false, true, true]).view([1, 1, 3]);
        let want = 1.0 - 0.5f64.sqrt();
        assert!((scalar(&cosine_loss(&pred, &target, Some(&valid)).unwrap()) - want).abs() < 1e-6);
        let bad = t(&[0.; 6], &[1, 3, 1, 2]);
        assert!(matches!(
            cosine_loss(&pred, &bad, None),
            Err(NetsError::InputShape { .. })
        ));
    }

    /// A 2x2 image (row-major): pred (1,0,0), (0,1,0), (0,0,1), (1,1,0); target (1,0,0),
    /// (0,0,0), (0,1,0), (1,0,1).
    fn two_by_two() -> (Tensor, Tensor) {
        let pred = t(
            &[1., 0., 0., 1., 0., 1., 0., 1., 0., 0., 1., 0.],
            &[1, 3, 2, 2],
        );
        let target = t(
            &[1., 0., 0., 1., 0., 0., 1., 0., 0., 0., 0., 1.],
            &[1, 3, 2, 2],
        );
        (pred, target)
    }

    /// [`two_by_two`], per-pixel weights 1 + (w − 1)·[instance > 0] with w = 10 on the
    /// bottom-right pixel (an object) and no target on the top-right one: checked against
    /// the weighted mean of 1 − cos computed here by hand.
    #[test]
    fn test_cosine_loss_weighted_by_hand() {
        let (pred, target) = two_by_two();
        let instances = Tensor::from_slice(&[0u8, 0, 0, 3]).view([1, 2, 2]);
        let w = 10.0;
        let weight = instances.gt(0).to_kind(Kind::Float) * (w - 1.0) + 1.0;
        // 1 − cos: 0, (no target), 1, 1 − 1/2; weights 1, 1, 1, 10 (pixel 2 not counted).
        let want = (1.0 * 0.0 + 1.0 * 1.0 + w * 0.5) / (1.0 + 1.0 + w);
        let got = scalar(&cosine_loss(&pred, &target, Some(&weight)).unwrap());
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        // Weight 1 everywhere is the unweighted loss.
        let ones = Tensor::ones([1, 2, 2], (Kind::Float, Device::Cpu));
        let plain = scalar(&cosine_loss(&pred, &target, None).unwrap());
        let got1 = scalar(&cosine_loss(&pred, &target, Some(&ones)).unwrap());
        assert!((plain - 1.5 / 3.0).abs() < 1e-6 && (got1 - plain).abs() < 1e-7);
    }

    /// [`two_by_two`]: angles 0 (clamped to acos 0.999), 90° and 60° (one pixel without a
    /// target), weights 1, 1, 10; and a gradient that stays finite at a perfect prediction.
    #[test]
    fn test_angular_loss_by_hand() {
        let (pred, target) = two_by_two();
        let weight = Tensor::from_slice(&[1f32, 1., 1., 10.]).view([1, 2, 2]);
        let (zero, right, third) = (
            ANGULAR_LOSS_MAX_COS.acos(),
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_3,
        );
        let want = (zero + right + 10.0 * third) / 12.0;
        let got = scalar(&angular_loss(&pred, &target, Some(&weight)).unwrap());
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        let plain = scalar(&angular_loss(&pred, &target, None).unwrap());
        assert!((plain - (zero + right + third) / 3.0).abs() < 1e-6);

        let exact = t(&[0., 0., 1.], &[1, 3, 1, 1]).set_requires_grad(true);
        let loss = angular_loss(&exact, &t(&[0., 0., 1.], &[1, 3, 1, 1]), None).unwrap();
        loss.backward();
        let grad = Vec::<f32>::try_from(exact.grad().view([-1])).unwrap();
        assert!(grad.iter().all(|g| g.is_finite()), "{grad:?}");
        assert!(matches!(
            angular_loss(&pred, &t(&[0.; 6], &[1, 3, 1, 2]), None),
            Err(NetsError::InputShape { .. })
        ));
    }

    #[test]
    fn test_l2_normalize_gives_unit_vectors() {
        let x = t(&[3., 0., 4., 0., 0., 0.], &[1, 3, 1, 2]);
        let got = Vec::<f32>::try_from(l2_normalize(&x).view([-1])).unwrap();
        assert_eq!(got, [0.6, 0.0, 0.8, 0.0, 0.0, 0.0]);
    }

    /// Two pixels, logits (0, 0, 0) with label 1 (weight 5) and (2, 0, 0) with label 0
    /// (weight 1), a third with label 7 (ignored).
    fn two_pixel_case() -> (Tensor, Tensor, f64, f64) {
        let logits = t(&[0., 2., 9., 0., 0., 1., 0., 0., 3.], &[1, 3, 1, 3]);
        let target = Tensor::from_slice(&[1i64, 0, 7]).view([1, 1, 3]);
        let nll0 = 3f64.ln();
        let nll1 = (2f64.exp() + 2.0).ln() - 2.0;
        let p0: f64 = 1.0 / 3.0;
        let p1: f64 = 2f64.exp() / (2f64.exp() + 2.0);
        let wce = (5.0 * nll0 + nll1) / 6.0;
        let focal2 = (5.0 * (1.0 - p0).powi(2) * nll0 + (1.0 - p1).powi(2) * nll1) / 6.0;
        (logits, target, wce, focal2)
    }

    #[test]
    fn test_weighted_cross_entropy_by_hand() {
        let (logits, target, wce, _) = two_pixel_case();
        let got = scalar(&boundary_loss(&logits, &target, &BoundaryLoss::default()).unwrap());
        assert!((got - wce).abs() < 1e-6, "{got} vs {wce}");
    }

    #[test]
    fn test_focal_loss_by_hand() {
        let (logits, target, wce, focal2) = two_pixel_case();
        let focal = |gamma| BoundaryLoss::Focal {
            gamma,
            class_weights: [1.0, 5.0, 3.0],
        };
        let got0 = scalar(&boundary_loss(&logits, &target, &focal(0.0)).unwrap());
        assert!((got0 - wce).abs() < 1e-6, "{got0} vs {wce}");
        let got2 = scalar(&boundary_loss(&logits, &target, &focal(2.0)).unwrap());
        assert!((got2 - focal2).abs() < 1e-6, "{got2} vs {focal2}");
    }

    #[test]
    fn test_glass_loss_by_hand() {
        // Two pixels: logits (0, 1) with target glass, (2, 0) with target background.
        let logits = t(&[0., 2., 1., 0.], &[1, 2, 1, 2]);
        let target = Tensor::from_slice(&[1i64, 0]).view([1, 1, 2]);
        let nll = |l: [f64; 2], k: usize| -(l[k].exp() / (l[0].exp() + l[1].exp())).ln();
        let [wb, wg] = GLASS_CLASS_WEIGHTS;
        let want = (wg * nll([0., 1.], 1) + wb * nll([2., 0.], 0)) / (wg + wb);
        let got = scalar(&glass_loss(&logits, &target).unwrap());
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        let three = t(&[0.; 6], &[1, 3, 1, 2]);
        assert!(glass_loss(&three, &target).is_err());
    }

    #[test]
    fn test_boundary_loss_shape_errors() {
        let (logits, _, _, _) = two_pixel_case();
        let float_target = t(&[0., 1., 2.], &[1, 1, 3]);
        assert!(boundary_loss(&logits, &float_target, &BoundaryLoss::default()).is_err());
        let short = Tensor::from_slice(&[0i64, 1]).view([1, 1, 2]);
        let msg = boundary_loss(&logits, &short, &BoundaryLoss::default())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("target") && msg.contains("[1, 1, 3]"), "{msg}");
    }

    /// A smooth random batch (4x4 noise, upsampled): targets that are functions of it are
    /// spatially coherent, so a network with stride-4 features can fit them. Per-pixel noise
    /// could not be fitted, and whether 12 steps got below 0.7 of the first loss then depended
    /// on the initialisation, i.e. on which other test drew from torch's global generator
    /// first (CI failed at 0.86 once). With this batch, 24 initialisations all reached
    /// <= 0.47 in 12 steps for both heads.
    fn fixed_batch() -> Tensor {
        tch::manual_seed(7);
        Tensor::rand([2, 3, 4, 4], (Kind::Float, Device::Cpu)).upsample_bilinear2d(
            [32, 32],
            false,
            None,
            None,
        )
    }

    /// A few Adam steps on one fixed batch lower the loss well below its start.
    fn assert_loss_falls(mut step_loss: impl FnMut() -> Tensor, vs: &nn::VarStore) {
        let mut opt = nn::Adam::default().build(vs, 5e-3).unwrap();
        let mut losses = Vec::new();
        for _ in 0..12 {
            let loss = step_loss();
            opt.backward_step(&loss);
            losses.push(scalar(&loss));
        }
        let (first, last) = (losses[0], losses[losses.len() - 1]);
        assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
        assert!(last < 0.7 * first, "loss {first} -> {last}: {losses:?}");
    }

    #[test]
    fn test_normals_training_lowers_loss() {
        let image = fixed_batch();
        // Targets: a fixed smooth unit-normal field that depends on the image.
        let target = l2_normalize(
            &(image.shallow_clone() * 2.0 - 1.0
                + Tensor::from_slice(&[0f32, 0., 1.5]).view([1, 3, 1, 1])),
        );
        let vs = nn::VarStore::new(Device::Cpu);
        let net = NormalsNet::new(vs.root(), &DeepLabConfig::tiny()).unwrap();
        assert_loss_falls(
            || cosine_loss(&net.forward_t(&image, true).unwrap(), &target, None).unwrap(),
            &vs,
        );
        // Outputs are unit vectors.
        let out = net.forward_t(&image, false).unwrap();
        let norm = out
            .square()
            .sum_dim_intlist([1i64].as_slice(), false, Kind::Float)
            .sqrt();
        assert!(scalar(&(norm - 1.0).abs().max()) < 1e-5);
    }

    #[test]
    fn test_boundary_training_lowers_loss() {
        let image = fixed_batch();
        let red = image.select(1, 0);
        let target = red.gt(0.5).to_kind(Kind::Int64) + red.gt(0.8).to_kind(Kind::Int64); // 0, 1, 2
        let vs = nn::VarStore::new(Device::Cpu);
        let net = BoundaryNet::new(vs.root(), &DeepLabConfig::tiny()).unwrap();
        let loss = BoundaryLoss::default();
        assert_loss_falls(
            || boundary_loss(&net.forward_t(&image, true).unwrap(), &target, &loss).unwrap(),
            &vs,
        );
    }
}
