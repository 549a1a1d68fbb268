//! Checkpoints as safetensors (<https://github.com/huggingface/safetensors>) with the model
//! configuration embedded as JSON in the header's metadata, so a checkpoint alone says which
//! network it belongs to. Tensor names are the var store's (torchvision names for
//! backbones), so torchvision weights converted to safetensors load through the same path
//! ([`LoadMode::AllowUnused`] skips their `fc.*` when the backbone has no classifier).
//!
//! Every mismatch is an error naming the tensor and the shape the network expects.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, View};
use serde::Serialize;
use serde::de::DeserializeOwned;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use crate::error::{NetsError, Result};

/// Metadata key of the embedded configuration (JSON).
pub const CONFIG_KEY: &str = "a4t.config";
/// Metadata key of the checkpoint format version.
pub const FORMAT_KEY: &str = "a4t.format";
/// The current format version.
pub const FORMAT_VERSION: &str = "a4t_nets.checkpoint.v1";

/// Metadata key of an averaged checkpoint ([`Checkpoint::average`]): the files it averages,
/// as a JSON array of paths.
pub const AVERAGED_FROM_KEY: &str = "a4t.averaged_from";

/// How strictly [`Checkpoint::load_into`] treats tensors the network does not have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadMode {
    /// Every tensor of the file must be used (own checkpoints).
    Strict,
    /// Tensors the network lacks are skipped and reported (e.g. torchvision's `fc.*`).
    AllowUnused,
    /// A warm start from another configuration of the network: tensors the network lacks
    /// are skipped, and variables the file lacks keep their initial values; both are
    /// reported. Shapes and element types must still match where names do.
    WarmStart,
    /// [`LoadMode::WarmStart`] from a network of another task or configuration: a tensor
    /// whose shape differs (an output layer or a head of another width) is not loaded
    /// either, and counts as missing.
    Transfer,
    /// [`LoadMode::WarmStart`] into a wider network of the same layout, whose new channels
    /// are appended after the old ones on every channel axis (a backbone of another
    /// width): a tensor of another shape must have the file's rank, at least its size on
    /// its first two axes (outputs, inputs) and the same size on the rest (kernels). It
    /// goes into the leading corner, and the weights from the new inputs into the old
    /// outputs are zeroed, so the old channels compute exactly the file's function and the
    /// new ones, from their initialisation, feed nothing old until trained: a
    /// function-preserving widening as Net2Net's (Chen, Goodfellow and Shlens, "Net2Net:
    /// Accelerating Learning via Knowledge Transfer", ICLR 2016, Section 2.1), with zero
    /// fan-out in place of its replicated units, so no symmetry needs breaking.
    Widen,
}

/// What a load did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadInfo {
    /// Variables filled.
    pub loaded: usize,
    /// Names in the file that the network does not have, sorted.
    pub unused: Vec<String>,
    /// Variables of the network that the file does not have, sorted (only
    /// [`LoadMode::WarmStart`] allows any).
    pub missing: Vec<String>,
    /// Of the loaded, those widened into a larger variable ([`LoadMode::Widen`]), sorted.
    pub widened: Vec<String>,
}

/// A checkpoint read into memory (CPU tensors).
#[derive(Debug)]
pub struct Checkpoint {
    path: String,
    tensors: BTreeMap<String, Tensor>,
    metadata: HashMap<String, String>,
}

/// A tensor's bytes in the layout safetensors writes.
struct OwnedView {
    dtype: Dtype,
    shape: Vec<usize>,
    data: Vec<u8>,
}

impl View for &OwnedView {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(&self.data)
    }
    fn data_len(&self) -> usize {
        self.data.len()
    }
}

fn owned_view(tensor: &Tensor) -> Result<OwnedView> {
    let t = tensor.detach().to_device(Device::Cpu).contiguous();
    let dtype = Dtype::try_from(t.kind())?;
    let shape = t.size().iter().map(|&d| d as usize).collect();
    let mut data = vec![0u8; t.numel() * t.kind().elt_size_in_bytes()];
    t.f_copy_data_u8(&mut data, t.numel())?;
    Ok(OwnedView { dtype, shape, data })
}

/// Writes every variable of `vs` to `path` (atomically: a temporary file, then a rename),
/// with `config` as JSON under [`CONFIG_KEY`] and `extra` metadata entries (e.g. the epoch).
pub fn save_checkpoint<C: Serialize>(
    vs: &VarStore,
    config: &C,
    extra: &[(&str, String)],
    path: impl AsRef<Path>,
) -> Result<()> {
    let path = path.as_ref();
    let shown = path.display().to_string();
    let format_err = |reason: String| NetsError::CheckpointFormat {
        path: shown.clone(),
        reason,
    };
    let config_json =
        serde_json::to_string(config).map_err(|e| format_err(format!("config: {e}")))?;
    let mut metadata: HashMap<String, String> = extra
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    metadata.insert(CONFIG_KEY.into(), config_json);
    metadata.insert(FORMAT_KEY.into(), FORMAT_VERSION.into());
    let variables: BTreeMap<String, Tensor> = vs.variables().into_iter().collect();
    write_safetensors(&variables, metadata, path)
}

/// Writes `tensors` with `metadata` to `path` atomically (a temporary file, then a rename).
fn write_safetensors(
    tensors: &BTreeMap<String, Tensor>,
    metadata: HashMap<String, String>,
    path: &Path,
) -> Result<()> {
    let shown = path.display().to_string();
    let views = tensors
        .iter()
        .map(|(name, t)| Ok((name.clone(), owned_view(t)?)))
        .collect::<Result<Vec<_>>>()?;
    let bytes =
        safetensors::tensor::serialize(views.iter().map(|(n, v)| (n.as_str(), v)), &Some(metadata))
            .map_err(|e| NetsError::CheckpointFormat {
                path: shown.clone(),
                reason: e.to_string(),
            })?;
    let tmp = path.with_extension("safetensors.tmp");
    std::fs::write(&tmp, bytes).map_err(|source| NetsError::Io {
        path: tmp.display().to_string(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| NetsError::Io {
        path: shown.clone(),
        source,
    })
}

impl Checkpoint {
    /// Reads a safetensors file (own checkpoints or converted torchvision weights).
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| NetsError::Io {
            path: shown.clone(),
            source,
        })?;
        let format_err = |reason: String| NetsError::CheckpointFormat {
            path: shown.clone(),
            reason,
        };
        let (_, header) = SafeTensors::read_metadata(&bytes)
            .map_err(|e| format_err(format!("not a safetensors file: {e:?}")))?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let file = SafeTensors::deserialize(&bytes).map_err(|e| format_err(format!("{e:?}")))?;
        let mut tensors = BTreeMap::new();
        for (name, view) in file.tensors() {
            let t =
                Tensor::try_from(view).map_err(|e| format_err(format!("tensor `{name}`: {e}")))?;
            tensors.insert(name, t);
        }
        Ok(Self {
            path: shown,
            tensors,
            metadata,
        })
    }

    /// The file this was read from.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Tensor names and shapes, sorted by name.
    pub fn shapes(&self) -> Vec<(String, Vec<i64>)> {
        self.tensors
            .iter()
            .map(|(k, t)| (k.clone(), t.size()))
            .collect()
    }

    /// Writes the same tensors and metadata to `path` with `entries` added (replacing
    /// entries of the same keys), atomically: how calibration stores what it chose.
    pub fn write_with_metadata(
        &self,
        entries: &[(&str, String)],
        path: impl AsRef<Path>,
    ) -> Result<()> {
        let mut metadata = self.metadata.clone();
        for (k, v) in entries {
            metadata.insert(k.to_string(), v.clone());
        }
        write_safetensors(&self.tensors, metadata, path.as_ref())
    }

    /// The element-wise mean of checkpoints of one network: stochastic weight averaging
    /// (Izmailov, Podoprikhin, Garipov, Vetrov and Wilson, "Averaging Weights Leads to Wider
    /// Optima and Better Generalization", UAI 2018: the running mean of the weights the
    /// optimiser visits at a constant rate, here over the checkpoints given, equally
    /// weighted). Floating-point tensors are averaged in f64 and keep their type, the batch
    /// norms' running statistics too (the paper recomputes them with a pass over the
    /// training data; checkpoints of one run at a small rate lie close enough that their
    /// mean stands in); integer tensors (`num_batches_tracked`) are the last checkpoint's.
    /// The metadata is the last checkpoint's, with [`AVERAGED_FROM_KEY`] naming the files.
    /// All checkpoints must hold the same tensor names, shapes and element types.
    pub fn average(checkpoints: &[Checkpoint]) -> Result<Checkpoint> {
        let Some(last) = checkpoints.last() else {
            return Err(NetsError::CheckpointFormat {
                path: "(none)".into(),
                reason: "nothing to average: no checkpoint given".into(),
            });
        };
        for c in checkpoints {
            if !c.tensors.keys().eq(last.tensors.keys()) {
                let only = c
                    .tensors
                    .keys()
                    .find(|k| !last.tensors.contains_key(*k))
                    .or_else(|| last.tensors.keys().find(|k| !c.tensors.contains_key(*k)));
                return Err(NetsError::CheckpointFormat {
                    path: c.path.clone(),
                    reason: format!(
                        "holds other tensors than {} (e.g. `{}`): not checkpoints of one network",
                        last.path,
                        only.map_or("?", String::as_str)
                    ),
                });
            }
            for (name, t) in &c.tensors {
                let l = &last.tensors[name];
                if t.size() != l.size() {
                    return Err(NetsError::TensorShape {
                        path: c.path.clone(),
                        name: name.clone(),
                        expected: l.size(),
                        actual: t.size(),
                    });
                }
                if t.kind() != l.kind() {
                    return Err(NetsError::TensorKind {
                        path: c.path.clone(),
                        name: name.clone(),
                        expected: format!("{:?}", l.kind()),
                        actual: format!("{:?}", t.kind()),
                    });
                }
            }
        }
        let n = checkpoints.len() as f64;
        let mut tensors = BTreeMap::new();
        for (name, l) in &last.tensors {
            let mean = if l.is_floating_point() {
                let sum = checkpoints
                    .iter()
                    .map(|c| c.tensors[name].to_kind(Kind::Double))
                    .reduce(|a, b| a + b)
                    .unwrap_or_else(|| l.to_kind(Kind::Double));
                (sum / n).to_kind(l.kind())
            } else {
                l.copy()
            };
            tensors.insert(name.clone(), mean);
        }
        let paths: Vec<&str> = checkpoints.iter().map(|c| c.path.as_str()).collect();
        let mut metadata = last.metadata.clone();
        metadata.insert(
            AVERAGED_FROM_KEY.into(),
            serde_json::to_string(&paths).unwrap_or_default(),
        );
        Ok(Checkpoint {
            path: format!("the mean of {} checkpoints", checkpoints.len()),
            tensors,
            metadata,
        })
    }

    /// A metadata entry.
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// The embedded configuration, or an error when it is absent or not a `C`.
    pub fn config<C: DeserializeOwned>(&self) -> Result<C> {
        let err = |reason: String| NetsError::CheckpointConfig {
            path: self.path.clone(),
            reason,
        };
        let json = self.metadata(CONFIG_KEY).ok_or_else(|| {
            err(format!(
                "no embedded configuration (metadata `{CONFIG_KEY}`)"
            ))
        })?;
        serde_json::from_str(json)
            .map_err(|e| err(format!("embedded configuration does not fit: {e}")))
    }

    /// Copies the file's tensors into the variables of `vs` (converted to each variable's
    /// device). Every variable must be present with its exact shape and element type, except
    /// in [`LoadMode::WarmStart`] and the modes built on it, where absent ones keep their
    /// values; [`LoadMode::Widen`] also fills wider variables from narrower tensors.
    pub fn load_into(&self, vs: &VarStore, mode: LoadMode) -> Result<LoadInfo> {
        let variables: BTreeMap<String, Tensor> = vs.variables().into_iter().collect();
        let mut missing = Vec::new();
        // Check everything first, so a mismatch leaves the network untouched.
        for (name, var) in &variables {
            let Some(src) = self.tensors.get(name) else {
                if matches!(
                    mode,
                    LoadMode::WarmStart | LoadMode::Transfer | LoadMode::Widen
                ) {
                    missing.push(name.clone());
                    continue;
                }
                return Err(NetsError::MissingTensor {
                    path: self.path.clone(),
                    name: name.clone(),
                    expected: var.size(),
                });
            };
            if src.size() != var.size() && mode == LoadMode::Transfer {
                missing.push(name.clone());
                continue;
            }
            let widens = mode == LoadMode::Widen && fits_widened(&src.size(), &var.size());
            if src.size() != var.size() && !widens {
                return Err(NetsError::TensorShape {
                    path: self.path.clone(),
                    name: name.clone(),
                    expected: var.size(),
                    actual: src.size(),
                });
            }
            if !same_kind_family(src.kind(), var.kind()) {
                return Err(NetsError::TensorKind {
                    path: self.path.clone(),
                    name: name.clone(),
                    expected: format!("{:?}", var.kind()),
                    actual: format!("{:?}", src.kind()),
                });
            }
            if !all_finite(src) {
                return Err(NetsError::NonFiniteTensor {
                    path: self.path.clone(),
                    name: name.clone(),
                });
            }
        }
        let unused: Vec<String> = self
            .tensors
            .keys()
            .filter(|k| !variables.contains_key(*k))
            .cloned()
            .collect();
        if mode == LoadMode::Strict && !unused.is_empty() {
            return Err(NetsError::UnexpectedTensors {
                path: self.path.clone(),
                count: unused.len(),
                first: unused[0].clone(),
            });
        }
        let mut widened = Vec::new();
        tch::no_grad(|| -> Result<()> {
            for (name, var) in &variables {
                let Some(src) = self.tensors.get(name) else {
                    continue;
                };
                if src.size() == var.size() {
                    var.shallow_clone().f_copy_(src)?;
                } else if mode == LoadMode::Widen {
                    widen_into(var, src)?;
                    widened.push(name.clone());
                }
            }
            Ok(())
        })?;
        Ok(LoadInfo {
            loaded: variables.len() - missing.len(),
            unused,
            missing,
            widened,
        })
    }
}

/// Whether a file's tensor of shape `file` widens into a variable of shape `var`
/// ([`LoadMode::Widen`]): the same rank, no smaller on the first two axes, equal beyond.
fn fits_widened(file: &[i64], var: &[i64]) -> bool {
    file.len() == var.len()
        && file.iter().zip(var).enumerate().all(
            |(axis, (&f, &v))| {
                if axis < 2 { f <= v } else { f == v }
            },
        )
}

/// Copies `src` into the leading corner of `var` and zeroes the weights from `var`'s new
/// inputs (axis 1 beyond `src`'s) into its old outputs (axis 0 within `src`'s)
/// ([`LoadMode::Widen`]); the rest of `var` keeps its initialisation.
fn widen_into(var: &Tensor, src: &Tensor) -> Result<()> {
    let (old, new) = (src.size(), var.size());
    let mut outputs = var.narrow(0, 0, old[0]);
    if old.len() < 2 {
        outputs.f_copy_(src)?;
        return Ok(());
    }
    outputs.narrow(1, 0, old[1]).f_copy_(src)?;
    if new[1] > old[1] {
        let _ = outputs.narrow(1, old[1], new[1] - old[1]).f_zero_()?;
    }
    Ok(())
}

/// Whether a tensor has no NaN or infinite element (integer tensors always).
pub(crate) fn all_finite(t: &Tensor) -> bool {
    let float = matches!(
        t.kind(),
        Kind::Half | Kind::BFloat16 | Kind::Float | Kind::Double
    );
    !float || t.numel() == 0 || t.isfinite().all().int64_value(&[]) != 0
}

/// Floating-point variables accept any floating-point tensor (f16/bf16/f64 weights convert);
/// integer buffers (`num_batches_tracked`) need integers.
fn same_kind_family(a: Kind, b: Kind) -> bool {
    let float = |k| matches!(k, Kind::Half | Kind::BFloat16 | Kind::Float | Kind::Double);
    a == b || (float(a) && float(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::{ResNet, ResNetConfig};
    use crate::seg::{DeepLabConfig, NormalsNet};

    fn tiny_resnet(seed: i64, config: &ResNetConfig) -> (VarStore, ResNet) {
        tch::manual_seed(seed);
        let vs = VarStore::new(Device::Cpu);
        let net = ResNet::new(vs.root(), config).unwrap();
        (vs, net)
    }

    #[test]
    fn test_round_trip_restores_outputs_and_config() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("normals.safetensors");
        tch::manual_seed(1);
        let vs = VarStore::new(Device::Cpu);
        let config = DeepLabConfig::tiny();
        let net = NormalsNet::new(vs.root(), &config).unwrap();
        let image = Tensor::rand([1, 3, 32, 32], (Kind::Float, Device::Cpu));
        let before = net.forward_t(&image, false).unwrap();
        save_checkpoint(&vs, &config, &[("epoch", "3".to_string())], &path).unwrap();

        let ckpt = Checkpoint::read(&path).unwrap();
        let restored: DeepLabConfig = ckpt.config().unwrap();
        assert_eq!(restored, config);
        assert_eq!(ckpt.metadata("epoch"), Some("3"));
        assert_eq!(ckpt.metadata(FORMAT_KEY), Some(FORMAT_VERSION));
        tch::manual_seed(2); // different initial weights
        let vs2 = VarStore::new(Device::Cpu);
        let net2 = NormalsNet::new(vs2.root(), &restored).unwrap();
        assert!(
            !net2
                .forward_t(&image, false)
                .unwrap()
                .allclose(&before, 1e-6, 1e-6, false)
        );
        let info = ckpt.load_into(&vs2, LoadMode::Strict).unwrap();
        assert_eq!(info.loaded, vs.variables().len());
        assert!(info.unused.is_empty());
        let after = net2.forward_t(&image, false).unwrap();
        assert!(after.allclose(&before, 0.0, 0.0, false));
        // The int64 buffers survive as int64.
        let nbt = ckpt
            .tensors
            .get("backbone.bn1.num_batches_tracked")
            .unwrap();
        assert_eq!(nbt.kind(), Kind::Int64);
    }

    #[test]
    fn test_average_is_the_mean_of_the_weights() {
        let dir = tempfile::tempdir().unwrap();
        let config = ResNetConfig::tiny();
        let (vs_a, _) = tiny_resnet(3, &config);
        let (vs_b, _) = tiny_resnet(4, &config);
        let (pa, pb) = (
            dir.path().join("a.safetensors"),
            dir.path().join("b.safetensors"),
        );
        save_checkpoint(&vs_a, &config, &[("epoch", "1".into())], &pa).unwrap();
        // The last checkpoint's integer buffers and metadata are kept: make them differ.
        tch::no_grad(|| {
            let mut nbt = vs_b.variables()["bn1.num_batches_tracked"].shallow_clone();
            let _ = nbt.fill_(7);
        });
        save_checkpoint(&vs_b, &config, &[("epoch", "2".into())], &pb).unwrap();
        let both = [
            Checkpoint::read(&pa).unwrap(),
            Checkpoint::read(&pb).unwrap(),
        ];
        let mean = Checkpoint::average(&both).unwrap();
        let (a, b) = (vs_a.variables(), vs_b.variables());
        assert_eq!(mean.tensors.len(), a.len());
        for (name, t) in &mean.tensors {
            if name.ends_with("num_batches_tracked") {
                assert!(t.equal(&b[name]), "{name}");
                continue;
            }
            // An independent computation in f32: (a + b) / 2 differs by rounding at most.
            let want = (&a[name] + &b[name]) / 2.0;
            assert!(t.allclose(&want, 1e-7, 1e-7, false), "{name}");
            assert_eq!(t.kind(), Kind::Float);
        }
        assert_eq!(mean.metadata("epoch"), Some("2"));
        let from: Vec<String> =
            serde_json::from_str(mean.metadata(AVERAGED_FROM_KEY).unwrap()).unwrap();
        assert_eq!(from, [pa.display().to_string(), pb.display().to_string()]);
        // It loads into the network like any checkpoint.
        let (vs_c, _) = tiny_resnet(5, &config);
        mean.load_into(&vs_c, LoadMode::Strict).unwrap();

        // Checkpoints of different networks are refused, naming the file.
        let pw = dir.path().join("w16.safetensors");
        let (vs_w, _) = tiny_resnet(3, &config.clone().with_width(16));
        save_checkpoint(&vs_w, &config, &[], &pw).unwrap();
        let wide = Checkpoint::read(&pw).unwrap();
        let err = Checkpoint::average(&[wide, Checkpoint::read(&pa).unwrap()]).unwrap_err();
        assert!(
            matches!(&err, NetsError::TensorShape { path, .. } if path.ends_with("w16.safetensors")),
            "{err}"
        );
        assert!(Checkpoint::average(&[]).is_err());
    }

    #[test]
    fn test_shape_mismatch_names_tensor_and_expected_shape() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w8.safetensors");
        let (vs8, _) = tiny_resnet(0, &ResNetConfig::tiny());
        save_checkpoint(&vs8, &ResNetConfig::tiny(), &[], &path).unwrap();
        let (vs16, _) = tiny_resnet(0, &ResNetConfig::tiny().with_width(16));
        let err = Checkpoint::read(&path)
            .unwrap()
            .load_into(&vs16, LoadMode::Strict)
            .unwrap_err();
        match &err {
            NetsError::TensorShape {
                name,
                expected,
                actual,
                ..
            } => {
                assert_eq!(name, "bn1.bias");
                assert_eq!(expected, &vec![16]);
                assert_eq!(actual, &vec![8]);
            }
            other => panic!("unexpected error {other}"),
        }
        assert!(
            err.to_string()
                .contains("`bn1.bias` has shape [8], expected [16]"),
            "{err}"
        );
    }

    #[test]
    fn test_missing_and_unused_tensors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("with_fc.safetensors");
        let with_fc = ResNetConfig::tiny().with_classifier(10);
        let (vs_fc, _) = tiny_resnet(0, &with_fc);
        save_checkpoint(&vs_fc, &with_fc, &[], &path).unwrap();
        let ckpt = Checkpoint::read(&path).unwrap();
        // A backbone without classifier: strict refuses, AllowUnused skips fc.* (torchvision case).
        let (vs, _) = tiny_resnet(0, &ResNetConfig::tiny());
        assert!(matches!(
            ckpt.load_into(&vs, LoadMode::Strict),
            Err(NetsError::UnexpectedTensors { count: 2, .. })
        ));
        let info = ckpt.load_into(&vs, LoadMode::AllowUnused).unwrap();
        assert_eq!(info.unused, ["fc.bias", "fc.weight"]);
        // The other way round, the classifier is missing from the file.
        let path2 = dir.path().join("no_fc.safetensors");
        save_checkpoint(&vs, &ResNetConfig::tiny(), &[], &path2).unwrap();
        let err = Checkpoint::read(&path2)
            .unwrap()
            .load_into(&vs_fc, LoadMode::AllowUnused)
            .unwrap_err();
        assert!(
            err.to_string()
                .contains("missing tensor `fc.bias` (expected shape [10])"),
            "{err}"
        );
    }

    #[test]
    fn test_warm_start_keeps_the_variables_the_file_lacks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no_fc.safetensors");
        let (vs, _) = tiny_resnet(0, &ResNetConfig::tiny());
        save_checkpoint(&vs, &ResNetConfig::tiny(), &[], &path).unwrap();
        let (vs_fc, _) = tiny_resnet(1, &ResNetConfig::tiny().with_classifier(10));
        let fc_before = vs_fc.variables()["fc.weight"].copy();
        let info = Checkpoint::read(&path)
            .unwrap()
            .load_into(&vs_fc, LoadMode::WarmStart)
            .unwrap();
        assert_eq!(info.missing, ["fc.bias", "fc.weight"]);
        assert!(info.unused.is_empty());
        assert_eq!(info.loaded, vs_fc.variables().len() - 2);
        let after = vs_fc.variables();
        assert!(after["fc.weight"].equal(&fc_before));
        assert!(after["conv1.weight"].equal(&vs.variables()["conv1.weight"]));
        // Names that match must still match in shape.
        let (vs16, _) = tiny_resnet(0, &ResNetConfig::tiny().with_width(16));
        assert!(matches!(
            Checkpoint::read(&path)
                .unwrap()
                .load_into(&vs16, LoadMode::WarmStart),
            Err(NetsError::TensorShape { .. })
        ));
    }

    #[test]
    fn test_widen_keeps_the_function_and_trains_the_new_channels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("narrow.safetensors");
        let narrow = DeepLabConfig::tiny(); // backbone width 8
        let wide = DeepLabConfig {
            backbone: narrow.backbone.clone().with_width(12),
            ..narrow.clone()
        };
        tch::manual_seed(3);
        let vs = VarStore::new(Device::Cpu);
        let net = NormalsNet::new(vs.root(), &narrow).unwrap();
        let image = Tensor::rand([2, 3, 48, 64], (Kind::Float, Device::Cpu));
        // Batch statistics into the running ones, so the eval-mode comparison uses them.
        for _ in 0..3 {
            let _ = tch::no_grad(|| net.forward_t(&image, true).unwrap());
        }
        // Saved before the train-mode pass, which moves the running statistics again.
        let eval_before = tch::no_grad(|| net.forward_t(&image, false).unwrap());
        save_checkpoint(&vs, &narrow, &[], &path).unwrap();
        let train_before = tch::no_grad(|| net.forward_t(&image, true).unwrap());
        let ckpt = Checkpoint::read(&path).unwrap();

        tch::manual_seed(4);
        let vs_wide = VarStore::new(Device::Cpu);
        let net_wide = NormalsNet::new(vs_wide.root(), &wide).unwrap();
        let info = ckpt.load_into(&vs_wide, LoadMode::Widen).unwrap();
        assert!(info.missing.is_empty() && info.unused.is_empty());
        // The backbone and the convolutions reading it (ASPP, the decoder's reduction) widen.
        assert!(info.widened.contains(&"backbone.conv1.weight".to_string()));
        assert!(info.widened.iter().all(|n| n.starts_with("backbone.")
            || n.starts_with("aspp.")
            || n.starts_with("decoder.reduce")));
        let vars = vs_wide.variables();
        // Widened: stem 8 -> 12 outputs; layer1's conv 8 -> 12 inputs, old outputs zeroed.
        assert_eq!(vars["backbone.conv1.weight"].size(), [12, 3, 7, 7]);
        let w = &vars["backbone.layer1.0.conv1.weight"];
        assert_eq!(w.size(), [12, 12, 3, 3]);
        let old = &ckpt.tensors["backbone.layer1.0.conv1.weight"];
        assert!(w.narrow(0, 0, 8).narrow(1, 0, 8).equal(old));
        let fan_out = w.narrow(0, 0, 8).narrow(1, 8, 4);
        assert_eq!(fan_out.abs().sum(Kind::Float).double_value(&[]), 0.0);
        assert!(w.narrow(0, 8, 4).abs().sum(Kind::Float).double_value(&[]) > 0.0);
        let (eval_after, train_after) = tch::no_grad(|| {
            (
                net_wide.forward_t(&image, false).unwrap(),
                net_wide.forward_t(&image, true).unwrap(),
            )
        });
        let max_diff = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
        let (eval_diff, train_diff) = (
            max_diff(&eval_after, &eval_before),
            max_diff(&train_after, &train_before),
        );
        let scale = eval_before.abs().max().double_value(&[]);
        // Batch norm over a batch of two divides by small deviations: rounding grows there.
        assert!(
            eval_diff < 1e-5 && train_diff < 1e-4,
            "{eval_diff} {train_diff} (outputs up to {scale})"
        );
        // The zeroed weights are not stuck: the loss has a gradient through them.
        let loss = net_wide
            .forward_t(&image, true)
            .unwrap()
            .square()
            .mean(Kind::Float);
        loss.backward();
        assert!(
            w.grad()
                .narrow(0, 0, 8)
                .narrow(1, 8, 4)
                .abs()
                .sum(Kind::Float)
                .double_value(&[])
                > 0.0
        );

        // Narrowing is no widening: the wide file does not fit the narrow network.
        let wide_path = dir.path().join("wide.safetensors");
        save_checkpoint(&vs_wide, &wide, &[], &wide_path).unwrap();
        let vs_narrow = VarStore::new(Device::Cpu);
        NormalsNet::new(vs_narrow.root(), &narrow).unwrap();
        assert!(matches!(
            Checkpoint::read(&wide_path)
                .unwrap()
                .load_into(&vs_narrow, LoadMode::Widen),
            Err(NetsError::TensorShape { .. })
        ));
        // Nor is a kernel of another size.
        assert!(!fits_widened(&[8, 8, 3, 3], &[12, 12, 5, 5]));
        assert!(fits_widened(&[8], &[12]) && !fits_widened(&[8], &[12, 1]));
    }

    #[test]
    fn test_corrupt_and_foreign_files() {
        let dir = tempfile::tempdir().unwrap();
        let junk = dir.path().join("junk.safetensors");
        std::fs::write(&junk, b"definitely not a checkpoint").unwrap();
        let err = Checkpoint::read(&junk).unwrap_err();
        assert!(matches!(err, NetsError::CheckpointFormat { .. }), "{err}");
        assert!(err.to_string().contains("junk.safetensors"));
        // Truncated valid file.
        let good = dir.path().join("good.safetensors");
        let (vs, _) = tiny_resnet(0, &ResNetConfig::tiny());
        save_checkpoint(&vs, &ResNetConfig::tiny(), &[], &good).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        std::fs::write(&junk, &bytes[..bytes.len() / 2]).unwrap();
        assert!(matches!(
            Checkpoint::read(&junk),
            Err(NetsError::CheckpointFormat { .. })
        ));
        // A missing file names the path.
        let err = Checkpoint::read(dir.path().join("nope.safetensors")).unwrap_err();
        assert!(
            matches!(err, NetsError::Io { .. }) && err.to_string().contains("nope.safetensors")
        );
        // The wrong configuration type is reported as such.
        let ckpt = Checkpoint::read(&good).unwrap();
        assert!(matches!(
            ckpt.config::<DeepLabConfig>(),
            Err(NetsError::CheckpointConfig { .. })
        ));
        // A file without config (converted torchvision weights) still loads its tensors.
        Tensor::write_safetensors(
            &[("x", Tensor::zeros([1], (Kind::Float, Device::Cpu)))],
            &junk,
        )
        .unwrap();
        let foreign = Checkpoint::read(&junk).unwrap();
        assert!(
            foreign
                .config::<ResNetConfig>()
                .unwrap_err()
                .to_string()
                .contains("no embedded configuration")
        );
        assert_eq!(foreign.shapes(), vec![("x".to_string(), vec![1])]);
    }
}
