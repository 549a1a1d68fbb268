//! Small building blocks shared by the networks: named convolution specs (instead of rows of
//! bare integers), a batch norm that carries torchvision's `num_batches_tracked` buffer, and
//! the channels-last layout inference runs in.

use tch::nn::{self, Init, Module, ModuleT};
use tch::{Device, Kind, Tensor};

/// A 2-D convolution, by field name. Padding is derived from the kernel and the dilation
/// ("same" for odd kernels at stride 1), as in torchvision's `conv3x3`/`conv1x1` helpers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvSpec {
    /// Input channels.
    pub in_channels: i64,
    /// Output channels.
    pub out_channels: i64,
    /// Square kernel size.
    pub kernel: i64,
    /// Stride.
    pub stride: i64,
    /// Dilation (atrous rate).
    pub dilation: i64,
    /// Whether the convolution has a bias (false when a batch norm follows).
    pub bias: bool,
}

impl ConvSpec {
    /// A `k`x`k` convolution at stride 1, dilation 1, without bias.
    pub fn new(in_channels: i64, out_channels: i64, kernel: i64) -> Self {
        Self {
            in_channels,
            out_channels,
            kernel,
            stride: 1,
            dilation: 1,
            bias: false,
        }
    }

    /// The same convolution with another stride.
    pub fn stride(self, stride: i64) -> Self {
        Self { stride, ..self }
    }

    /// The same convolution with another dilation.
    pub fn dilation(self, dilation: i64) -> Self {
        Self { dilation, ..self }
    }

    /// The same convolution with a bias.
    pub fn with_bias(self) -> Self {
        Self { bias: true, ..self }
    }

    /// Zero padding on each side: `dilation * (kernel - 1) / 2`.
    pub fn padding(&self) -> i64 {
        self.dilation * (self.kernel - 1) / 2
    }
}

/// Builds a convolution named `weight` (and `bias`) under `path`, initialised as torchvision's
/// ResNet does: Kaiming-normal with fan-out and the ReLU gain (He et al. 2015), zero bias.
pub fn conv2d(path: nn::Path, spec: ConvSpec) -> nn::Conv2D {
    let config = nn::ConvConfig {
        stride: spec.stride,
        padding: spec.padding(),
        dilation: spec.dilation,
        bias: spec.bias,
        ws_init: Init::Kaiming {
            dist: nn::init::NormalOrUniform::Normal,
            fan: nn::init::FanInOut::FanOut,
            non_linearity: nn::init::NonLinearity::ReLU,
        },
        bs_init: Init::Const(0.0),
        ..Default::default()
    };
    nn::conv2d(
        path,
        spec.in_channels,
        spec.out_channels,
        spec.kernel,
        config,
    )
}

/// `BatchNorm2d` with PyTorch's defaults (eps 1e-5, momentum 0.1, weight 1, bias 0) and the
/// int64 `num_batches_tracked` buffer of PyTorch's state dicts, so that parameter names and
/// the state-dict layout match torchvision checkpoints entry for entry.
#[derive(Debug)]
pub struct BatchNorm2d {
    inner: nn::BatchNorm,
    num_batches_tracked: Tensor,
    /// Set by [`fold_batch_norm`]: the preceding convolution applies this batch norm, so
    /// its forward pass is the identity.
    folded: bool,
}

impl BatchNorm2d {
    /// A batch norm over `channels` channels, with variables under `path`.
    pub fn new(path: nn::Path, channels: i64) -> Self {
        let num_batches_tracked = path.add(
            "num_batches_tracked",
            Tensor::zeros([], (Kind::Int64, path.device())),
            false,
        );
        let inner = nn::batch_norm2d(&path, channels, Default::default());
        Self {
            inner,
            num_batches_tracked,
            folded: false,
        }
    }
}

/// Folds `bn`'s inference-time affine map into `conv`, the convolution it follows, so that an
/// inference pass runs one convolution with a bias instead of a convolution and a separate
/// pass over its output (the transform of PyTorch's `torch.nn.utils.fusion.fuse_conv_bn_eval`;
/// batch norm at inference: Ioffe & Szegedy 2015, Algorithm 2):
///
/// `s = γ / sqrt(σ² + ε)`, `W' = W · s` (per output channel), `b' = (b − μ) · s + β`.
///
/// For inference only: the folded weights replace the module's tensors, not the var store's
/// variables, so the var store still holds (and saves) the trained convolution and batch
/// norm; a folded network must not be trained.
pub(crate) fn fold_batch_norm(conv: &mut nn::Conv2D, bn: &mut BatchNorm2d) {
    if bn.folded {
        return;
    }
    let eps = nn::BatchNormConfig::default().eps; // BatchNorm2d::new builds with the default
    tch::no_grad(|| {
        let inner = &bn.inner;
        let inv_std = (&inner.running_var + eps).rsqrt();
        let scale = match &inner.ws {
            Some(gamma) => gamma * inv_std,
            None => inv_std,
        };
        let shifted = match &conv.bs {
            Some(b) => b - &inner.running_mean,
            None => -&inner.running_mean,
        };
        let mut bias = shifted * &scale;
        if let Some(beta) = &inner.bs {
            bias += beta;
        }
        conv.ws = &conv.ws * scale.view([-1, 1, 1, 1]);
        conv.bs = Some(bias);
    });
    bn.folded = true;
}

impl ModuleT for BatchNorm2d {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        if self.folded {
            debug_assert!(!train, "a folded batch norm is for inference only");
            return xs.shallow_clone();
        }
        if train {
            tch::no_grad(|| {
                let mut count = self.num_batches_tracked.shallow_clone();
                let _ = count.g_add_scalar_(1);
            });
        }
        self.inner.forward_t(xs, train)
    }
}

/// Convolution, batch norm and ReLU, the unit of ASPP and the DeepLabv3+ decoder
/// (variables `conv.*` and `bn.*`).
#[derive(Debug)]
pub struct ConvBnRelu {
    conv: nn::Conv2D,
    bn: BatchNorm2d,
}

impl ConvBnRelu {
    /// Builds the unit under `path`.
    pub fn new(path: nn::Path, spec: ConvSpec) -> Self {
        Self {
            conv: conv2d(&path / "conv", spec),
            bn: BatchNorm2d::new(&path / "bn", spec.out_channels),
        }
    }

    /// Folds the batch norm into the convolution, for inference ([`fold_batch_norm`]).
    pub(crate) fn fold_batch_norm(&mut self) {
        fold_batch_norm(&mut self.conv, &mut self.bn);
    }
}

impl ModuleT for ConvBnRelu {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        self.bn.forward_t(&self.conv.forward(xs), train).relu()
    }
}

/// The shape of a 4-D tensor as `[n, c, h, w]`, or `None` if it is not 4-D.
pub(crate) fn nchw(xs: &Tensor) -> Option<[i64; 4]> {
    match xs.size().as_slice() {
        &[n, c, h, w] => Some([n, c, h, w]),
        _ => None,
    }
}

/// `xs` `[N, C, H, W]` with the same shape and values, stored channels-last (`[N, H, W, C]`
/// in memory); other tensors as they are. PyTorch's CPU convolutions (oneDNN) run in the
/// layout of their input or weight and give their output in it, so a network whose input and
/// weights are channels-last runs channels-last throughout, without reordering each
/// convolution's operands (PyTorch's "Channels Last Memory Format" tutorial). Inference only:
/// training steps did not gain (README "Speed").
pub fn to_channels_last(xs: &Tensor) -> Tensor {
    if xs.dim() == 4 {
        xs.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
    } else {
        xs.shallow_clone()
    }
}

/// Whether inference on `device` runs channels-last ([`to_channels_last`]): on the CPU, where
/// it was measured; elsewhere the contiguous layout as trained.
pub(crate) fn infers_channels_last(device: Device) -> bool {
    device == Device::Cpu
}

/// Stores every 4-D variable of `vs` (the convolution weights) channels-last in place
/// ([`to_channels_last`]); values and shapes are unchanged, so the networks built on `vs`
/// see the same weights. Call it before folding the batch norms, whose folded weights then
/// keep the layout.
pub fn store_channels_last(vs: &nn::VarStore) {
    tch::no_grad(|| {
        for (_, mut t) in vs.variables() {
            if t.dim() == 4 {
                let stored = to_channels_last(&t);
                t.set_data(&stored);
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_padding_keeps_size_at_stride_one() {
        assert_eq!(ConvSpec::new(1, 1, 3).padding(), 1);
        assert_eq!(ConvSpec::new(1, 1, 3).dilation(6).padding(), 6);
        assert_eq!(ConvSpec::new(1, 1, 1).padding(), 0);
        assert_eq!(ConvSpec::new(1, 1, 7).stride(2).padding(), 3);
        let vs = nn::VarStore::new(Device::Cpu);
        let conv = conv2d(vs.root(), ConvSpec::new(2, 4, 3).dilation(2).with_bias());
        let ys = conv.forward(&Tensor::zeros([1, 2, 9, 11], (Kind::Float, Device::Cpu)));
        assert_eq!(ys.size(), [1, 4, 9, 11]);
    }

    /// Kaiming-normal with fan-out: std = sqrt(2 / (out · k · k)), as torchvision's ResNet.
    #[test]
    fn test_conv_init_scale() {
        tch::manual_seed(0);
        let vs = nn::VarStore::new(Device::Cpu);
        let conv = conv2d(vs.root(), ConvSpec::new(64, 128, 3));
        let std = conv.ws.std(true).double_value(&[]);
        let want = (2.0f64 / (128.0 * 9.0)).sqrt();
        assert!((std / want - 1.0).abs() < 0.02, "{std} vs {want}");
        assert!(conv.bs.is_none());
    }

    /// Channels-last keeps shape and values and puts C innermost in memory; a convolution
    /// on it gives the contiguous layout's output.
    #[test]
    fn test_channels_last_same_values_and_convolution() {
        tch::manual_seed(3);
        let xs = Tensor::rand([2, 5, 7, 9], (Kind::Float, Device::Cpu));
        let cl = to_channels_last(&xs);
        assert_eq!(cl.size(), xs.size());
        assert_eq!(cl.stride(), [7 * 9 * 5, 1, 9 * 5, 5]);
        assert!(cl.equal(&xs));
        let flat = Tensor::from_slice(&[1f32, 2., 3.]);
        assert_eq!(to_channels_last(&flat).stride(), [1]);
        let (a, mut b) = (
            nn::VarStore::new(Device::Cpu),
            nn::VarStore::new(Device::Cpu),
        );
        let spec = ConvSpec::new(5, 4, 3).dilation(2).with_bias();
        let (conv_a, conv_b) = (conv2d(a.root(), spec), conv2d(b.root(), spec));
        b.copy(&a).unwrap();
        store_channels_last(&b);
        assert_eq!(conv_b.ws.stride(), [5 * 9, 1, 3 * 5, 5]);
        let (ya, yb) = (conv_a.forward(&xs), conv_b.forward(&cl));
        assert!(ya.allclose(&yb, 1e-5, 1e-5, false));
    }

    #[test]
    fn test_batch_norm_buffers_and_counter() {
        let vs = nn::VarStore::new(Device::Cpu);
        let bn = BatchNorm2d::new(vs.root() / "bn", 3);
        let vars = vs.variables();
        let mut names: Vec<_> = vars.keys().cloned().collect();
        names.sort();
        assert_eq!(
            names,
            [
                "bn.bias",
                "bn.num_batches_tracked",
                "bn.running_mean",
                "bn.running_var",
                "bn.weight"
            ]
        );
        let xs = Tensor::rand([2, 3, 4, 4], (Kind::Float, Device::Cpu)) * 4.0 + 1.0;
        let _ = bn.forward_t(&xs, true);
        let _ = bn.forward_t(&xs, true);
        let _ = bn.forward_t(&xs, false);
        assert_eq!(vars["bn.num_batches_tracked"].int64_value(&[]), 2);
        // Running mean moved by momentum 0.1 twice towards the batch mean (≈ 3).
        let mean = xs.mean_dim([0i64, 2, 3].as_slice(), false, Kind::Float);
        let want = &mean * (1.0 - 0.9f64 * 0.9);
        assert!(vars["bn.running_mean"].allclose(&want, 1e-5, 1e-5, false));
    }
}
