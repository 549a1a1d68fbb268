//! Inference with trained normals, boundary, glass and affordance networks at any frame size.
//!
//! A checkpoint written by [`crate::train`] embeds its training configuration, of which
//! loading reads the model part only ([`crate::model`]): it checks that it is a checkpoint
//! of the expected task and that every tensor fits the network it describes
//! ([`crate::checkpoint`] names the tensor and the shape it expected). A frame of any size
//! is resized to the model's `input_size` (antialiased bilinear when shrinking, as
//! torchvision's `antialias=True`; bilinear when enlarging; `align_corners=False`), run,
//! and the output resized back bilinearly: normals are then renormalised to unit length,
//! boundary logits go through a softmax (probabilities) and an argmax (labels). Bilinear
//! resizing of logits is what DeepLabv3+ itself does to reach its input resolution.
//!
//! The preprocessing helpers ([`rgb_to_tensor`], [`resize_bilinear`], …) are also what
//! training uses, so the network sees the same pixels in both.

use std::path::Path;

use a4t_core::labels::BoundaryDecision;
use a4t_core::{DepthMap, Image, ImageSize, LabelMap, NormalMap, RgbImage};
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::{Checkpoint, LoadMode};
use crate::det::{AffordanceNet, Detection, DetectionScore, ScoredBox, affordance_map};
use crate::error::{NetsError, Result};
use crate::layers::{infers_channels_last, nchw, store_channels_last, to_channels_last};
use crate::model::{DEPTH_INPUT_CHANNELS, ModelConfig, Network, TaskKind, checkpoint_network};
use crate::seg::heads::l2_normalize;
use crate::seg::{BoundaryNet, DeepLabConfig, GlassNet, NormalsNet};
use crate::train::augment::hflip_normals;

/// An 8-bit RGB image as a float tensor `[1, 3, H, W]` in [0, 1].
pub fn rgb_to_tensor(rgb: &RgbImage) -> Tensor {
    let (w, h) = (rgb.width() as i64, rgb.height() as i64);
    Tensor::from_slice(rgb.as_slice())
        .view([h, w, 3])
        .permute([2, 0, 1])
        .to_kind(Kind::Float)
        .unsqueeze(0)
        / 255.0
}

/// Metres of raw depth per unit of the normalised depth channel ([`depth_to_tensor`]): a
/// 1 cm jump (the occlusion labels' threshold, `configs/synth.toml` `occlusion_jump_m`) is
/// 0.1, a container's height about 1.
pub const DEPTH_INPUT_SCALE_M: f32 = 0.1;

/// The normalised depth channel is clamped to ±this (±0.5 m from the frame's median).
pub const DEPTH_INPUT_CLAMP: f32 = 5.0;

/// A raw depth map (metres, 0 = missing) as the [`DEPTH_INPUT_CHANNELS`] input channels of
/// a network that reads it ([`ModelConfig::depth_input`]), `[1, 2, H, W]`: 1 where the
/// sensor returned a depth, else 0; then (d − median) / [`DEPTH_INPUT_SCALE_M`] clamped to
/// ±[`DEPTH_INPUT_CLAMP`] where it returned one, 0 where not. The median of the frame's
/// valid readings takes the camera's distance out (the synthetic views are 0.4–0.7 m
/// away, a user's camera need not be), so the channel carries the relief the boundaries
/// are made of; a frame without any reading has only zeros. Non-finite or negative
/// readings count as missing.
pub fn depth_to_tensor(depth: &DepthMap) -> Tensor {
    let valid = |d: f32| d.is_finite() && d > 0.0;
    let mut readings: Vec<f32> = depth
        .as_slice()
        .iter()
        .copied()
        .filter(|&d| valid(d))
        .collect();
    let median = if readings.is_empty() {
        0.0
    } else {
        let mid = readings.len() / 2;
        *readings.select_nth_unstable_by(mid, f32::total_cmp).1
    };
    let n = depth.as_slice().len();
    let mut data = vec![0f32; 2 * n];
    let (validity, relief) = data.split_at_mut(n);
    for (i, &d) in depth.as_slice().iter().enumerate() {
        if valid(d) {
            validity[i] = 1.0;
            relief[i] =
                ((d - median) / DEPTH_INPUT_SCALE_M).clamp(-DEPTH_INPUT_CLAMP, DEPTH_INPUT_CLAMP);
        }
    }
    let (w, h) = (depth.width() as i64, depth.height() as i64);
    Tensor::from_slice(&data).view([1, DEPTH_INPUT_CHANNELS, h, w])
}

/// What a network of `model` reads of one frame, `[1, C, H, W]`: the RGB
/// ([`rgb_to_tensor`]), then, where it reads the raw depth, [`depth_to_tensor`] (a depth
/// map of another size than the image is an error naming both).
pub fn frame_to_tensor(model: &ModelConfig, rgb: &RgbImage, depth: &DepthMap) -> Result<Tensor> {
    let image = rgb_to_tensor(rgb);
    if !model.depth_input {
        return Ok(image);
    }
    if depth.size() != rgb.size() {
        return Err(NetsError::InputShape {
            name: "raw depth".into(),
            expected: format!("the RGB image's size {}", rgb.size()),
            actual: vec![depth.height() as i64, depth.width() as i64],
        });
    }
    Ok(Tensor::cat(&[image, depth_to_tensor(depth)], 1))
}

/// A normal map (HWC) as a tensor `[3, H, W]`.
pub fn normals_to_tensor(normals: &NormalMap) -> Tensor {
    let (w, h) = (normals.width() as i64, normals.height() as i64);
    Tensor::from_slice(normals.as_slice())
        .view([h, w, 3])
        .permute([2, 0, 1])
        .contiguous()
}

/// A label map as a tensor `[H, W]` of uint8.
pub fn labels_to_tensor(labels: &LabelMap) -> Tensor {
    let (w, h) = (labels.width() as i64, labels.height() as i64);
    Tensor::from_slice(labels.as_slice()).view([h, w])
}

/// A tensor `[3, H, W]` (any float kind, any device) as a normal map.
pub fn tensor_to_normals(t: &Tensor) -> Result<NormalMap> {
    let [c, h, w] = t.size()[..] else {
        return Err(shape_error("normals", "[3, H, W]", t));
    };
    if c != 3 {
        return Err(shape_error("normals", "[3, H, W]", t));
    }
    let data: Vec<f32> = t
        .to_device(Device::Cpu)
        .to_kind(Kind::Float)
        .permute([1, 2, 0])
        .contiguous()
        .view([-1])
        .try_into()?;
    Ok(
        NormalMap::try_new(ImageSize::new(w as usize, h as usize), data)
            .expect("an [H, W, 3] buffer has H·W·3 values"),
    )
}

/// A tensor `[H, W]` of label ids (0..=255) as a label map.
pub fn tensor_to_labels(t: &Tensor) -> Result<LabelMap> {
    let [h, w] = t.size()[..] else {
        return Err(shape_error("labels", "[H, W]", t));
    };
    let data: Vec<u8> = t
        .to_device(Device::Cpu)
        .to_kind(Kind::Uint8)
        .contiguous()
        .view([-1])
        .try_into()?;
    Ok(
        LabelMap::try_new(ImageSize::new(w as usize, h as usize), data)
            .expect("an [H, W] buffer has H·W values"),
    )
}

/// Resizes `[N, C, H, W]` to `size` (see the module docs); the same tensor when the size
/// already matches.
pub fn resize_bilinear(t: &Tensor, size: ImageSize) -> Tensor {
    let s = t.size();
    let (h, w) = (size.height as i64, size.width as i64);
    if s[2] == h && s[3] == w {
        return t.shallow_clone();
    }
    if h < s[2] || w < s[3] {
        t.internal_upsample_bilinear2d_aa([h, w], false, None, None)
    } else {
        t.upsample_bilinear2d([h, w], false, None, None)
    }
}

fn shape_error(name: &str, expected: &str, t: &Tensor) -> NetsError {
    NetsError::InputShape {
        name: name.into(),
        expected: expected.into(),
        actual: t.size(),
    }
}

/// Checks an image batch `[N, channels, H, W]` of floats (3: RGB; 5: RGB and the raw
/// depth, [`frame_to_tensor`]).
fn check_images(images: &Tensor, channels: i64) -> Result<[i64; 4]> {
    match nchw(images) {
        Some(s @ [n, c, h, w])
            if c == channels && n >= 1 && h >= 1 && w >= 1 && images.is_floating_point() =>
        {
            Ok(s)
        }
        _ => {
            let depth = if channels == 3 {
                ""
            } else {
                " and the raw depth's channels"
            };
            let expected = format!("[N, {channels}, H, W] (float RGB in [0, 1]{depth})");
            Err(shape_error("image", &expected, images))
        }
    }
}

/// A checkpoint of task `expected`: the file, its model configuration and its network.
fn load_checkpoint(path: &Path, expected: TaskKind) -> Result<(Checkpoint, ModelConfig, Network)> {
    let ckpt = Checkpoint::read(path)?;
    let (model, network) = checkpoint_network(&ckpt, expected)?;
    Ok((ckpt, model, network))
}

/// The error of a checkpoint whose resolved network is not the kind its task builds (which
/// [`checkpoint_network`] rules out; kept as an error rather than a panic).
fn not_a(path: &Path, kind: &str) -> NetsError {
    NetsError::CheckpointConfig {
        path: path.display().to_string(),
        reason: format!("the embedded network is not a {kind}"),
    }
}

/// A checkpoint of a normals, boundaries or glass network: its model configuration and
/// DeepLabv3+.
fn load_seg_checkpoint(
    path: &Path,
    expected: TaskKind,
) -> Result<(Checkpoint, ModelConfig, DeepLabConfig)> {
    let (ckpt, model, network) = load_checkpoint(path, expected)?;
    let (Network::Normals(deeplab) | Network::Boundaries(deeplab) | Network::Glass(deeplab)) =
        network
    else {
        return Err(not_a(path, "DeepLabv3+"));
    };
    Ok((ckpt, model, deeplab))
}

/// Runs `forward` on `images` resized to `input_size` (channels-last where the device
/// infers so, [`infers_channels_last`]) and resizes its output, contiguous, back.
fn run_resized(
    images: &Tensor,
    model: &ModelConfig,
    input_size: ImageSize,
    device: Device,
    forward: impl Fn(&Tensor) -> Result<Tensor>,
) -> Result<Tensor> {
    let [_, _, h, w] = check_images(images, model.input_channels())?;
    let out = tch::no_grad(|| -> Result<Tensor> {
        let x = resize_bilinear(&images.to_device(device).to_kind(Kind::Float), input_size);
        // Back to the contiguous layout: resizing and normalising 3-channel maps stored
        // channels-last took 3x as long, more than the network gained.
        let y = forward(&inference_layout(&x))?.contiguous();
        Ok(resize_bilinear(&y, ImageSize::new(w as usize, h as usize)))
    })?;
    Ok(out)
}

/// `x` in the layout inference on its device runs in ([`infers_channels_last`]).
fn inference_layout(x: &Tensor) -> Tensor {
    if infers_channels_last(x.device()) {
        to_channels_last(x)
    } else {
        x.shallow_clone()
    }
}

/// Prepares a loaded network for inference: its weights channels-last where the device
/// infers so, then its batch norms folded into the convolutions (predictors only infer: one
/// convolution with a bias instead of convolution + batch norm; the folded weights keep the
/// layout). Both together: 0.75–0.78× (DeepLabv3+ small) and 0.62–0.64× (ResNet-18 w16)
/// the time as trained at 480x270 on 2 cores (`examples/bench_fold_batch_norms.rs`).
fn prepare_for_inference(vs: &VarStore, fold_batch_norms: impl FnOnce()) {
    if infers_channels_last(vs.device()) {
        store_channels_last(vs);
    }
    fold_batch_norms();
}

/// The DeepLabv3+ networks a predictor wraps: the task their checkpoints carry and how
/// each is built and run.
trait SegHead: Sized {
    const TASK: TaskKind;
    fn build(path: tch::nn::Path, config: &DeepLabConfig) -> Result<Self>;
    fn forward(&self, image: &Tensor) -> Result<Tensor>;
    fn fold_batch_norms(&mut self);
}

macro_rules! seg_head {
    ($net:ty, $task:expr) => {
        impl SegHead for $net {
            const TASK: TaskKind = $task;
            fn build(path: tch::nn::Path, config: &DeepLabConfig) -> Result<Self> {
                <$net>::new(path, config)
            }
            fn forward(&self, image: &Tensor) -> Result<Tensor> {
                self.forward_t(image, false)
            }
            fn fold_batch_norms(&mut self) {
                <$net>::fold_batch_norms(self)
            }
        }
    };
}
seg_head!(NormalsNet, TaskKind::Normals);
seg_head!(BoundaryNet, TaskKind::Boundaries);
seg_head!(GlassNet, TaskKind::Glass);

/// A loaded DeepLabv3+ checkpoint: what the normals, boundary and glass predictors share.
#[derive(Debug)]
struct SegModel<N> {
    vs: VarStore,
    net: N,
    model: ModelConfig,
}

impl<N: SegHead> SegModel<N> {
    /// Loads a checkpoint of `N`'s task onto `device`, prepared for inference
    /// ([`prepare_for_inference`]).
    fn load(path: &Path, device: Device) -> Result<Self> {
        Self::load_reading(path, device, |_| Ok(())).map(|(model, ())| model)
    }

    /// [`SegModel::load`], also handing the read checkpoint to `read` (to parse its
    /// metadata, or to keep it) so the file is read once.
    fn load_reading<T>(
        path: &Path,
        device: Device,
        read: impl FnOnce(Checkpoint) -> Result<T>,
    ) -> Result<(Self, T)> {
        let (ckpt, model, deeplab) = load_seg_checkpoint(path, N::TASK)?;
        let vs = VarStore::new(device);
        let mut net = N::build(vs.root(), &deeplab)?;
        ckpt.load_into(&vs, LoadMode::Strict)?;
        prepare_for_inference(&vs, || net.fold_batch_norms());
        let extra = read(ckpt)?;
        Ok((Self { vs, net, model }, extra))
    }

    /// The network's raw output for `images` `[N, 3, H, W]` in [0, 1], at their size.
    fn run(&self, images: &Tensor) -> Result<Tensor> {
        self.run_scaled(images, 1.0)
    }

    /// [`SegModel::run`] with the network's input size scaled by `scale`.
    fn run_scaled(&self, images: &Tensor, scale: f64) -> Result<Tensor> {
        let scaled = self.scaled_input_size(scale);
        run_resized(images, &self.model, scaled, self.vs.device(), |x| {
            self.net.forward(x)
        })
    }

    /// The network's input size scaled by `scale` (at least 1x1).
    fn scaled_input_size(&self, scale: f64) -> ImageSize {
        let size = self.model.input_image_size();
        ImageSize::new(
            ((size.width as f64 * scale).round() as usize).max(1),
            ((size.height as f64 * scale).round() as usize).max(1),
        )
    }
}

/// The normals of a batch `[2N, 3, H, W]` of N images then the same N mirrored, as one
/// sum `[N, 3, H, W]` in the images' frame: each map L2-normalised, the mirrored half
/// mirrored back with x negated ([`hflip_normals`], as training's flip augmentation).
fn mirror_sum(both: &Tensor) -> Tensor {
    let n = both.size()[0] / 2;
    let direct = l2_normalize(&both.narrow(0, 0, n));
    let mirrored = hflip_normals(&l2_normalize(&both.narrow(0, n, n)));
    direct + mirrored
}

/// A trained surface-normals network.
#[derive(Debug)]
pub struct NormalsPredictor {
    model: SegModel<NormalsNet>,
    flip_average: bool,
    scales: Vec<f64>,
}

impl NormalsPredictor {
    /// Loads a `normals` checkpoint onto `device`, averaging each prediction with that of
    /// the mirrored image ([`NormalsPredictor::with_flip_average`]).
    pub fn load(path: impl AsRef<Path>, device: Device) -> Result<Self> {
        let model = SegModel::load(path.as_ref(), device)?;
        Ok(Self {
            model,
            flip_average: true,
            scales: vec![1.0],
        })
    }

    /// The input scales whose predictions are averaged (multi-scale test-time
    /// augmentation, as DeepLab's evaluation, Chen et al. ECCV 2018 Section 4.1): each runs
    /// the network at the checkpoint's input size times the scale. `[1.0]` by default, and
    /// the pipeline's: with the last release's normals (`a4t eval normals --scales 0.8333,1`) the
    /// real frames' glass gains (30.2 → 26.7°) but the synthetic test splits lose (about
    /// +0.5°) and the reconstructed depth does not follow (README "Real frames").
    pub fn with_scales(mut self, scales: &[f64]) -> Result<Self> {
        if scales.is_empty() || scales.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(NetsError::InvalidConfig {
                field: "normals scales".into(),
                reason: format!("need at least one, each positive and finite; got {scales:?}"),
            });
        }
        self.scales = scales.to_vec();
        Ok(self)
    }

    /// Whether each prediction is averaged with the network's prediction on the
    /// left-right mirrored image, mirrored back (flip test-time augmentation, as DeepLab's
    /// evaluation, Chen et al. ECCV 2018 Section 4.1): twice the inference for an error a
    /// single view does not average out. Mean angle on the transparent objects with the
    /// shipped weights (`a4t eval normals --flip-average false|true`): test splits of
    /// seeds 1–3 28.2 / 26.0 / 27.3° → 27.9 / 25.7 / 26.8°, over all pixels 12.3 / 12.8 /
    /// 12.3 → 12.0 / 12.4 / 11.9°; ClearGrasp's real frames 31.3 → 29.3° over all pixels,
    /// 30.4° on the glass either way (the last release's normals: 31.2 → 30.2°).
    pub fn with_flip_average(mut self, on: bool) -> Self {
        self.flip_average = on;
        self
    }

    /// The model configuration embedded in the checkpoint (presets spelt out).
    pub fn model(&self) -> &ModelConfig {
        &self.model.model
    }

    /// The network's variables.
    pub fn var_store(&self) -> &VarStore {
        &self.model.vs
    }

    /// Unit normals `[N, 3, H, W]` (camera frame, OpenCV convention) of `images`
    /// `[N, C, H, W]` at the images' own size: RGB in [0, 1], followed by the raw depth's
    /// channels where the network reads them ([`frame_to_tensor`]; a mirrored view mirrors
    /// them too).
    pub fn predict_batch(&self, images: &Tensor) -> Result<Tensor> {
        // `with_scales` keeps at least one scale.
        let (first, rest) = self.scales.split_first().expect("at least one scale");
        let mut sum = self.predict_at_scale(images, *first)?;
        for &scale in rest {
            sum += self.predict_at_scale(images, scale)?;
        }
        Ok(if rest.is_empty() {
            sum
        } else {
            l2_normalize(&sum)
        })
    }

    /// Unit normals of `images` from the network run at one input scale.
    ///
    /// With the flip average the batch is resized once and mirrored at the network's size,
    /// and the two views are averaged there before the one resize back: bilinear resizing
    /// (antialiased or not, `align_corners = false`) is mirror-symmetric, so this is the
    /// average of the two full-size views for half the resizing
    /// (`tests::test_resize_commutes_with_the_mirror`). Normals stage of `a4t bench run`
    /// 0.081 → 0.067 s (README "Speed").
    fn predict_at_scale(&self, images: &Tensor, scale: f64) -> Result<Tensor> {
        let model = &self.model;
        if !self.flip_average {
            return Ok(l2_normalize(&model.run_scaled(images, scale)?));
        }
        let size = model.scaled_input_size(scale);
        let summed = run_resized(images, &model.model, size, model.vs.device(), |x| {
            let both = Tensor::cat(&[x, &x.flip([3])], 0);
            let y = model.net.forward(&inference_layout(&both))?.contiguous();
            Ok(mirror_sum(&y))
        })?;
        Ok(l2_normalize(&summed))
    }

    /// Whether it reads the raw depth as well as the RGB ([`ModelConfig::depth_input`]).
    pub fn reads_depth(&self) -> bool {
        self.model.model.depth_input
    }

    /// Unit normals of one frame, at its size; `depth` (the sensor's, metres, 0 = missing)
    /// is read only by a network trained with it ([`Self::reads_depth`]).
    pub fn predict(&self, rgb: &RgbImage, depth: &DepthMap) -> Result<NormalMap> {
        let input = frame_to_tensor(&self.model.model, rgb, depth)?;
        tensor_to_normals(&self.predict_batch(&input)?.squeeze_dim(0))
    }
}

/// What the boundary network says about one frame.
#[derive(Debug, Clone)]
pub struct BoundaryPrediction {
    /// Class per pixel, 0 background, 1 occlusion boundary, 2 contact edge, decided with the
    /// predictor's offsets ([`BoundaryPredictor::log_offsets`]; (0, 0): the argmax).
    pub labels: LabelMap,
    /// P(background, occlusion, contact) per pixel.
    pub probabilities: Image<f32, 3>,
}

/// Metadata key of a boundary checkpoint's decision offsets (b_occlusion, b_contact) as a
/// JSON array, written by `a4t calibrate boundaries` ([`BoundaryPredictor::log_offsets`]).
pub const BOUNDARY_LOG_OFFSETS_KEY: &str = "a4t.boundaries.log_offsets";

/// A trained boundary network.
#[derive(Debug)]
pub struct BoundaryPredictor {
    seg: SegModel<BoundaryNet>,
    log_offsets: [f32; 2],
}

impl BoundaryPredictor {
    /// Loads a `boundaries` checkpoint onto `device`, with the decision offsets it carries
    /// ([`BOUNDARY_LOG_OFFSETS_KEY`]; none: the plain argmax).
    pub fn load(path: impl AsRef<Path>, device: Device) -> Result<Self> {
        Self::load_keeping_checkpoint(path, device).map(|(net, _)| net)
    }

    /// [`BoundaryPredictor::load`], also returning the checkpoint as read (CPU tensors and
    /// metadata), so that a copy with other metadata can be written without reading the
    /// file again (`a4t calibrate boundaries --out`).
    pub fn load_keeping_checkpoint(
        path: impl AsRef<Path>,
        device: Device,
    ) -> Result<(Self, Checkpoint)> {
        let (seg, (log_offsets, ckpt)) = SegModel::load_reading(path.as_ref(), device, |ckpt| {
            Ok((checkpoint_log_offsets(&ckpt)?, ckpt))
        })?;
        Ok((Self { seg, log_offsets }, ckpt))
    }

    /// The same network deciding with other offsets (b_occlusion, b_contact)
    /// ([`a4t_core::labels::boundary_label`]); the probabilities do not change.
    pub fn with_log_offsets(mut self, log_offsets: [f32; 2]) -> Self {
        self.log_offsets = log_offsets;
        self
    }

    /// The offsets (b_occlusion, b_contact) its labels are decided with.
    pub fn log_offsets(&self) -> [f32; 2] {
        self.log_offsets
    }

    /// The model configuration embedded in the checkpoint (presets spelt out).
    pub fn model(&self) -> &ModelConfig {
        &self.seg.model
    }

    /// The network's variables.
    pub fn var_store(&self) -> &VarStore {
        &self.seg.vs
    }

    /// Whether it reads the raw depth as well as the RGB ([`ModelConfig::depth_input`]).
    pub fn reads_depth(&self) -> bool {
        self.seg.model.depth_input
    }

    /// Class logits `[N, 3, H, W]` of `images` `[N, C, H, W]` at their size: RGB in [0, 1],
    /// followed by the raw depth's channels where the network reads them
    /// ([`frame_to_tensor`]).
    pub fn predict_logits(&self, images: &Tensor) -> Result<Tensor> {
        self.seg.run(images)
    }

    /// The softmax probabilities of one frame, at its size; `depth` (the sensor's, metres,
    /// 0 = missing) is read only by a network trained with it ([`Self::reads_depth`]).
    pub fn predict_probabilities(&self, rgb: &RgbImage, depth: &DepthMap) -> Result<Image<f32, 3>> {
        let input = frame_to_tensor(&self.seg.model, rgb, depth)?;
        let logits = self.predict_logits(&input)?.squeeze_dim(0); // [3, H, W]
        tensor_to_normals(&logits.softmax(0, Kind::Float)) // any 3-channel f32 map
    }

    /// Labels and probabilities of one frame, at its size (`depth` as in
    /// [`Self::predict_probabilities`]): the labels are
    /// [`a4t_core::labels::boundary_label`] of the probabilities with [`Self::log_offsets`]
    /// (on the CPU here, libtorch's argmax over the channel dimension of a 640x360 map plus
    /// its uint8 copy took 34 ms, this loop well under 1).
    pub fn predict(&self, rgb: &RgbImage, depth: &DepthMap) -> Result<BoundaryPrediction> {
        let probs = self.predict_probabilities(rgb, depth)?;
        let decision = BoundaryDecision::new(self.log_offsets);
        let labels = probs.map(|p| [decision.label([p[0], p[1], p[2]])]);
        Ok(BoundaryPrediction {
            labels,
            probabilities: probs,
        })
    }
}

/// The decision offsets a boundary checkpoint carries ([`BOUNDARY_LOG_OFFSETS_KEY`]; none:
/// the plain argmax's (0, 0)); a bad entry is an error naming the file and the key.
fn checkpoint_log_offsets(ckpt: &Checkpoint) -> Result<[f32; 2]> {
    let Some(json) = ckpt.metadata(BOUNDARY_LOG_OFFSETS_KEY) else {
        return Ok([0.0; 2]);
    };
    parse_log_offsets(json).ok_or_else(|| NetsError::CheckpointFormat {
        path: ckpt.path().to_string(),
        reason: format!("metadata `{BOUNDARY_LOG_OFFSETS_KEY}` is not two finite numbers: {json}"),
    })
}

/// Two finite numbers from a JSON array.
fn parse_log_offsets(json: &str) -> Option<[f32; 2]> {
    let v: Vec<f32> = serde_json::from_str(json).ok()?;
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() => Some([a, b]),
        _ => None,
    }
}

/// What the glass network says about one frame.
#[derive(Debug, Clone)]
pub struct GlassPrediction {
    /// 1 where P(glass) > 0.5 (the argmax), else 0; [`GlassPrediction::mask_above`] for
    /// another threshold.
    pub mask: LabelMap,
    /// P(glass) per pixel.
    pub probability: Image<f32, 1>,
}

/// A trained glass (transparent-object mask) network.
#[derive(Debug)]
pub struct GlassPredictor(SegModel<GlassNet>);

impl GlassPredictor {
    /// Loads a `glass` checkpoint onto `device`.
    pub fn load(path: impl AsRef<Path>, device: Device) -> Result<Self> {
        SegModel::load(path.as_ref(), device).map(Self)
    }

    /// The model configuration embedded in the checkpoint (presets spelt out).
    pub fn model(&self) -> &ModelConfig {
        &self.0.model
    }

    /// The network's variables.
    pub fn var_store(&self) -> &VarStore {
        &self.0.vs
    }

    /// Class logits `[N, 2, H, W]` of `images` `[N, 3, H, W]` in [0, 1], at their size.
    pub fn predict_logits(&self, images: &Tensor) -> Result<Tensor> {
        self.0.run(images)
    }

    /// The glass mask and P(glass) of one RGB frame, at its size.
    pub fn predict(&self, rgb: &RgbImage) -> Result<GlassPrediction> {
        let logits = self.predict_logits(&rgb_to_tensor(rgb))?.squeeze_dim(0); // [2, H, W]
        // P(glass) = softmax(logits)[1] = sigmoid(l1 − l0).
        let p = (logits.get(1) - logits.get(0)).sigmoid();
        let [h, w] = p.size()[..] else {
            return Err(shape_error("glass logits", "[2, H, W]", &logits));
        };
        let values: Vec<f32> = p
            .to_device(Device::Cpu)
            .to_kind(Kind::Float)
            .contiguous()
            .view([-1])
            .try_into()?;
        let probability = Image::<f32, 1>::try_new(ImageSize::new(w as usize, h as usize), values)
            .expect("an [H, W] buffer has H·W values");
        let mask = probability.map(|q| [u8::from(q[0] > 0.5)]);
        Ok(GlassPrediction { mask, probability })
    }
}

impl GlassPrediction {
    /// 1 where P(glass) > `threshold`, else 0.
    pub fn mask_above(&self, threshold: f32) -> LabelMap {
        self.probability.map(|q| [u8::from(q[0] > threshold)])
    }
}

/// Inference settings that replace a checkpoint's own (`None`: keep the checkpoint's).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectionOverrides {
    /// Per-class or objectness scoring.
    pub score: Option<DetectionScore>,
    /// Keep detections scoring above this.
    pub score_threshold: Option<f32>,
}

/// A trained hierarchical AffordanceNet ([`crate::det::AffordanceNet`]).
#[derive(Debug)]
pub struct AffordancePredictor {
    vs: VarStore,
    net: AffordanceNet,
    model: ModelConfig,
}

impl AffordancePredictor {
    /// Loads an `affordance` checkpoint onto `device`, with its scoring and score threshold
    /// unless `overrides` replaces them. torchvision's per-class 0.05 suits box mAP; a
    /// full-image affordance map wants confident instances only, since a low-score false
    /// positive paints affordances onto the background.
    pub fn load(
        path: impl AsRef<Path>,
        device: Device,
        overrides: DetectionOverrides,
    ) -> Result<Self> {
        let path = path.as_ref();
        let (ckpt, model, network) = load_checkpoint(path, TaskKind::Affordance)?;
        let Network::Affordance(det) = network else {
            return Err(not_a(path, "AffordanceNet"));
        };
        let mut det = *det;
        if let Some(score) = overrides.score {
            det.detection_score = score;
        }
        if let Some(t) = overrides.score_threshold {
            det.score_threshold = t;
        }
        let vs = VarStore::new(device);
        let mut net = AffordanceNet::new(vs.root(), &det)?;
        ckpt.load_into(&vs, LoadMode::Strict)?;
        prepare_for_inference(&vs, || net.fold_batch_norms());
        Ok(Self { vs, net, model })
    }

    /// The model configuration embedded in the checkpoint (presets spelt out).
    pub fn model(&self) -> &ModelConfig {
        &self.model
    }

    /// The network.
    pub fn net(&self) -> &AffordanceNet {
        &self.net
    }

    /// The same predictor with its masks decided with the foreground favoured by e^b
    /// ([`AffordanceNet::set_mask_foreground_log_offset`]; 0, the argmax, when loaded).
    /// Errors on a non-finite `b`.
    pub fn with_mask_foreground_log_offset(mut self, b: f32) -> Result<Self> {
        if !b.is_finite() {
            return Err(NetsError::InvalidConfig {
                field: "mask foreground log offset".into(),
                reason: format!("must be finite; got {b}"),
            });
        }
        self.net.set_mask_foreground_log_offset(b);
        Ok(self)
    }

    /// The instances of one RGB frame, in its own pixels: the frame is resized to the
    /// model's input size (as in training), and boxes and masks come back in the frame's
    /// pixels (boxes scaled per axis, mask probabilities pasted at the frame's size,
    /// [`AffordanceNet::detect_at`]).
    pub fn detect(&self, rgb: &RgbImage) -> Result<Vec<Detection>> {
        self.net.detect_at(&self.input_image(rgb), rgb.size())
    }

    /// The affordance classes and masks of the objects in `boxes` (frame pixels, `(x1, y1,
    /// x2, y2)`), skipping the detector: [`AffordanceNet::detect_in_boxes`], e.g. on
    /// ground-truth boxes to see what the second stage alone achieves.
    pub fn detect_in_boxes(&self, rgb: &RgbImage, boxes: &[[f32; 4]]) -> Result<Vec<Detection>> {
        let boxes: Vec<ScoredBox> = boxes
            .iter()
            .map(|&box_xyxy| ScoredBox {
                box_xyxy,
                score: 1.0,
                class_id: 1,
            })
            .collect();
        self.net
            .detect_in_boxes_at(&self.input_image(rgb), &boxes, rgb.size())
    }

    /// The frame as the network's input tensor, resized to its input size, in the inference
    /// layout.
    fn input_image(&self, rgb: &RgbImage) -> Tensor {
        let input = self.model.input_image_size();
        let image = rgb_to_tensor(rgb).to_device(self.vs.device());
        let image = if rgb.size() == input {
            image
        } else {
            resize_bilinear(&image, input)
        };
        inference_layout(&image)
    }

    /// The full-image affordance map of one frame ([`affordance_map`] of [`Self::detect`]).
    pub fn predict(&self, rgb: &RgbImage) -> Result<LabelMap> {
        Ok(affordance_map(&self.detect(rgb)?, rgb.size()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::det::{AffordanceNetConfig, MaskFeatures};

    #[test]
    fn test_tensor_conversions_round_trip() {
        let size = ImageSize::new(3, 2);
        let rgb = RgbImage::from_fn(size, |y, x| [(10 * x) as u8, (100 * y) as u8, 255]);
        let t = rgb_to_tensor(&rgb);
        assert_eq!(t.size(), [1, 3, 2, 3]);
        // Pixel (y=1, x=2): (20, 100, 255) / 255.
        let px: Vec<f32> = t.select(0, 0).select(1, 1).select(1, 2).try_into().unwrap();
        assert_eq!(px, [20.0 / 255.0, 100.0 / 255.0, 1.0]);
        let n = NormalMap::from_fn(size, |y, x| [x as f32, y as f32, -1.0]);
        assert_eq!(tensor_to_normals(&normals_to_tensor(&n)).unwrap(), n);
        let l = LabelMap::from_fn(size, |y, x| [(y * 3 + x) as u8]);
        assert_eq!(tensor_to_labels(&labels_to_tensor(&l)).unwrap(), l);
        assert!(tensor_to_normals(&Tensor::zeros([2, 2, 2], (Kind::Float, Device::Cpu))).is_err());
    }

    #[test]
    fn test_resize_keeps_constant_images() {
        let x = Tensor::full([1, 3, 36, 64], 0.25, (Kind::Float, Device::Cpu));
        for size in [
            ImageSize::new(32, 18),
            ImageSize::new(100, 50),
            ImageSize::new(64, 36),
        ] {
            let y = resize_bilinear(&x, size);
            assert_eq!(y.size(), [1, 3, size.height as i64, size.width as i64]);
            assert!((y - 0.25).abs().max().double_value(&[]) < 1e-6);
        }
    }

    /// The flip average resizes once and mirrors at the network's size
    /// (`NormalsPredictor::predict_at_scale`), which relies on resizing commuting with the
    /// mirror, down (antialiased) and up; and `mirror_sum` of a map and its exact mirror
    /// image (x negated) is twice the map.
    #[test]
    fn test_resize_commutes_with_the_mirror() {
        let x = Tensor::rand([2, 3, 37, 53], (Kind::Float, Device::Cpu));
        for size in [ImageSize::new(31, 22), ImageSize::new(80, 45)] {
            let a = resize_bilinear(&x.flip([3]), size);
            let b = resize_bilinear(&x, size).flip([3]);
            let diff = (&a - &b).abs().max().double_value(&[]);
            assert!(diff < 1e-5, "{size:?}: {diff}");
        }
        let normals = l2_normalize(&(Tensor::rand([1, 3, 5, 7], (Kind::Float, Device::Cpu)) - 0.5));
        let both = Tensor::cat(&[&normals, &hflip_normals(&normals)], 0);
        assert!(mirror_sum(&both).allclose(&(&normals * 2.0), 1e-5, 1e-6, false));
    }

    /// The raw depth's two channels by hand: validity, then the relief about the median
    /// of the valid readings (0.5, 0.7, 0.85, 0.9, 2.0: 0.85) in tenths of
    /// a metre, clamped to ±5; missing, NaN and negative readings are zeros in both.
    #[test]
    fn test_depth_channels_by_hand() {
        let depth = DepthMap::try_new(
            ImageSize::new(4, 2),
            vec![0.5, 0.7, 0.0, 0.9, f32::NAN, 2.0, -1.0, 0.85],
        )
        .unwrap();
        let t = depth_to_tensor(&depth);
        assert_eq!(t.size(), [1, 2, 2, 4]);
        let v: Vec<f32> = t.view([-1]).try_into().unwrap();
        let (validity, relief) = v.split_at(8);
        assert_eq!(validity, [1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]);
        let expected = [-3.5, -1.5, 0.0, 0.5, 0.0, 5.0, 0.0, 0.0];
        for (got, want) in relief.iter().zip(expected) {
            assert!((got - want).abs() < 1e-5, "{relief:?}");
        }
        // A frame without readings: zeros.
        let none = depth_to_tensor(&DepthMap::filled(ImageSize::new(3, 2), 0.0));
        assert_eq!(none.abs().sum(Kind::Float).double_value(&[]), 0.0);
    }

    /// A network reads what its configuration says: RGB alone, or RGB then the depth's
    /// channels; a depth map of another size is an error naming it.
    #[test]
    fn test_frame_to_tensor_follows_the_model() {
        let rgb = RgbImage::filled(ImageSize::new(4, 2), 51);
        let depth = DepthMap::filled(ImageSize::new(4, 2), 0.6);
        let mut model: ModelConfig =
            serde_json::from_str(r#"{"input_size": [64, 48], "deeplab": "tiny"}"#).unwrap();
        let x = frame_to_tensor(&model, &rgb, &depth).unwrap();
        assert!(x.equal(&rgb_to_tensor(&rgb)));
        model.depth_input = true;
        let x = frame_to_tensor(&model, &rgb, &depth).unwrap();
        assert_eq!(x.size(), [1, 5, 2, 4]);
        assert!(x.narrow(1, 0, 3).equal(&rgb_to_tensor(&rgb)));
        assert!(x.narrow(1, 3, 2).equal(&depth_to_tensor(&depth)));
        let small = DepthMap::filled(ImageSize::new(2, 1), 0.6);
        let err = frame_to_tensor(&model, &rgb, &small)
            .unwrap_err()
            .to_string();
        assert!(err.contains("raw depth") && err.contains("4x2"), "{err}");
    }

    #[test]
    fn test_bad_image_shapes_are_named() {
        let err = check_images(&Tensor::zeros([1, 4, 8, 8], (Kind::Float, Device::Cpu)), 3)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`image`") && err.contains("[1, 4, 8, 8]"),
            "{err}"
        );
        assert!(check_images(&Tensor::zeros([3, 8, 8], (Kind::Float, Device::Cpu)), 3).is_err());
        let bytes = Tensor::zeros([1, 3, 8, 8], (Kind::Uint8, Device::Cpu));
        assert!(check_images(&bytes, 3).is_err());
        // A network reading the raw depth wants its two channels too.
        let rgb = Tensor::zeros([1, 3, 8, 8], (Kind::Float, Device::Cpu));
        let err = check_images(&rgb, 5).unwrap_err().to_string();
        assert!(err.contains("[N, 5, H, W]"), "{err}");
        assert!(check_images(&Tensor::zeros([1, 5, 8, 8], (Kind::Float, Device::Cpu)), 5).is_ok());
    }

    /// Two copies of the same weights, one prepared for inference contiguous and one
    /// channels-last (`prepare_for_inference`): a DeepLabv3+ gives the same output and an
    /// AffordanceNet with the C2 mask merge the same affordances and masks on the same
    /// boxes (RoIAlign, the heads and the paste included).
    #[test]
    fn test_channels_last_inference_matches_contiguous() {
        let _no_grad = tch::no_grad_guard();
        let cpu = Device::Cpu;
        let image = Tensor::rand([1, 3, 96, 128], (Kind::Float, cpu));
        let (a, mut b) = (VarStore::new(cpu), VarStore::new(cpu));
        let mut seg_a = NormalsNet::new(a.root(), &DeepLabConfig::tiny()).unwrap();
        let mut seg_b = NormalsNet::new(b.root(), &DeepLabConfig::tiny()).unwrap();
        b.copy(&a).unwrap();
        seg_a.fold_batch_norms();
        prepare_for_inference(&b, || seg_b.fold_batch_norms());
        let ya = seg_a.forward_t(&image, false).unwrap();
        let yb = seg_b.forward_t(&to_channels_last(&image), false).unwrap();
        assert!(ya.allclose(&yb, 1e-4, 1e-5, false));

        // A randomly initialised head may paint no mask pixel at all, which would make the
        // mask comparison vacuous: draw fresh weights until one paints some.
        let compared_masks = (0..8).any(|_| detections_agree(&image));
        assert!(compared_masks, "no initialisation painted a mask pixel");
    }

    /// [`test_channels_last_inference_matches_contiguous`] for an AffordanceNet with fresh
    /// random weights: asserts both copies agree; true when their masks hold any pixel.
    fn detections_agree(image: &Tensor) -> bool {
        let cpu = Device::Cpu;
        let config = AffordanceNetConfig {
            mask_features: MaskFeatures::FpnC2,
            ..AffordanceNetConfig::tiny()
        };
        let (c, mut d) = (VarStore::new(cpu), VarStore::new(cpu));
        let mut det_c = AffordanceNet::new(c.root(), &config).unwrap();
        let mut det_d = AffordanceNet::new(d.root(), &config).unwrap();
        d.copy(&c).unwrap();
        det_c.fold_batch_norms();
        prepare_for_inference(&d, || det_d.fold_batch_norms());
        let boxes = [[10.0f32, 8.0, 70.0, 60.0], [50.0, 30.0, 120.0, 90.0]].map(|b| ScoredBox {
            box_xyxy: b,
            score: 1.0,
            class_id: 1,
        });
        let dets_c = det_c.detect_in_boxes(image, &boxes).unwrap();
        let dets_d = det_d
            .detect_in_boxes(&to_channels_last(image), &boxes)
            .unwrap();
        assert_eq!(dets_c.len(), 2);
        assert_eq!(dets_d.len(), 2);
        for (x, y) in dets_c.iter().zip(&dets_d) {
            let (sx, sy) = (&x.affordance_scores, &y.affordance_scores);
            for (p, q) in sx.as_ref().unwrap().iter().zip(sy.as_ref().unwrap()) {
                assert!((p - q).abs() < 1e-4, "{p} vs {q}");
            }
            // The argmax may flip only where two classes tie to float rounding.
            let differing = x
                .mask
                .as_slice()
                .iter()
                .zip(y.mask.as_slice())
                .filter(|(p, q)| p != q)
                .count();
            assert!(differing <= 2, "{differing} mask pixels differ");
        }
        dets_c
            .iter()
            .all(|x| x.mask.as_slice().iter().any(|&l| l != 0))
    }
}
