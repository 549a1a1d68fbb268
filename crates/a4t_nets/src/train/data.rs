//! Dataset scenes as training tensors: every scene of a split is read once, resized to the
//! model's input size and kept in memory (at 320x180 about 1.5 MB a scene), then batched in
//! a seeded order with per-image augmentation.
//!
//! Resizing: the RGB image with antialiased bilinear filtering ([`resize_bilinear`], the
//! same function inference uses), the normals and label maps nearest-neighbour
//! (OpenCV's INTER_NEAREST_EXACT, as ClearGrasp resizes its normals and masks), so targets
//! keep exact label ids and unit normals.

use a4t_core::{ImageSize, LabelMap};
use a4t_io::dataset::{Dataset, SceneId, SceneSample};
use tch::{Device, Kind, Tensor};

use crate::infer::{labels_to_tensor, normals_to_tensor, resize_bilinear, rgb_to_tensor};
use crate::train::augment::{SampleAugment, hflip, hflip_normals};
use crate::train::error::{TrainError, TrainResult};

/// One scene at the model's input size, on the CPU.
#[derive(Debug)]
pub struct CachedSample {
    /// The scene.
    pub id: SceneId,
    /// RGB `[3, h, w]` float in [0, 1].
    pub image: Tensor,
    /// Camera-frame normals `[3, h, w]` (zeros where none), when the task needs them.
    pub normals: Option<Tensor>,
    /// Boundary ids `[h, w]` uint8.
    pub boundary: Tensor,
    /// Instance ids `[h, w]` uint8 (0 background, k = object k).
    pub instances: Tensor,
    /// Affordance ids `[h, w]` uint8.
    pub affordance: Tensor,
    /// `(instance id, detector class id)` of every object of the scene.
    pub class_ids: Vec<(u8, i64)>,
    /// Each object's box at this size, `[x0, y0, x1, y1)` pixels (where crops are drawn).
    pub objects: Vec<[usize; 4]>,
}

impl CachedSample {
    /// Converts a loaded scene; `with_normals` keeps the normal map.
    pub fn from_scene(scene: &SceneSample, size: ImageSize, with_normals: bool) -> Self {
        let image = resize_bilinear(&rgb_to_tensor(&scene.rgb), size).squeeze_dim(0);
        let labels = |l: &LabelMap| labels_to_tensor(&resize_nearest(l, size));
        let normals = with_normals.then(|| {
            let n = if scene.normals.size() == size {
                scene.normals.clone()
            } else {
                scene.normals.resize_nearest(size)
            };
            normals_to_tensor(&n)
        });
        let class_ids = scene
            .annotation
            .objects
            .iter()
            .map(|o| (o.instance_id, o.class_id as i64))
            .collect();
        let instances = resize_nearest(&scene.instances, size);
        CachedSample {
            id: scene.id,
            image,
            normals,
            boundary: labels(&scene.boundary),
            objects: object_boxes(&instances),
            instances: labels_to_tensor(&instances),
            affordance: labels(&scene.affordance),
            class_ids,
        }
    }
}

/// The box `[x0, y0, x1, y1)` of every instance id present, in id order.
fn object_boxes(instances: &LabelMap) -> Vec<[usize; 4]> {
    let w = instances.width();
    let mut boxes = [[usize::MAX, usize::MAX, 0, 0]; 256];
    for (p, &id) in instances.as_slice().iter().enumerate() {
        if id > 0 {
            let (x, y) = (p % w, p / w);
            let b = &mut boxes[id as usize];
            *b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
        }
    }
    boxes.into_iter().filter(|b| b[2] > 0).collect()
}

fn resize_nearest(l: &LabelMap, size: ImageSize) -> LabelMap {
    if l.size() == size {
        l.clone()
    } else {
        l.resize_nearest(size)
    }
}

/// A batch on the training device.
#[derive(Debug)]
pub struct Batch {
    /// Images `[B, 3, h, w]` in [0, 1].
    pub images: Tensor,
    /// Normals `[B, 3, h, w]`, when cached.
    pub normals: Option<Tensor>,
    /// Boundary ids `[B, h, w]` int64.
    pub boundary: Tensor,
    /// Instance ids `[B, h, w]` uint8.
    pub instances: Tensor,
    /// Affordance ids `[B, h, w]` uint8.
    pub affordance: Tensor,
    /// Object classes per image (see [`CachedSample::class_ids`]).
    pub class_ids: Vec<Vec<(u8, i64)>>,
    /// Which images were mirrored.
    pub flipped: Vec<bool>,
}

/// The scenes of one split at the model's input size.
#[derive(Debug)]
pub struct SampleCache {
    samples: Vec<CachedSample>,
    size: ImageSize,
}

impl SampleCache {
    /// Reads `ids` of `dataset` (calling `progress` after each) and converts them.
    pub fn load(
        dataset: &Dataset,
        ids: &[SceneId],
        size: ImageSize,
        with_normals: bool,
        progress: &dyn Fn(),
    ) -> TrainResult<Self> {
        if ids.is_empty() {
            return Err(TrainError::Data {
                path: dataset.root().to_path_buf(),
                reason: "the split has no scenes".into(),
            });
        }
        let mut samples = Vec::with_capacity(ids.len());
        for &id in ids {
            let scene = dataset.load(id)?;
            samples.push(CachedSample::from_scene(&scene, size, with_normals));
            progress();
        }
        Ok(Self { samples, size })
    }

    /// Converts scenes already in memory (tests).
    pub fn from_scenes(scenes: &[SceneSample], size: ImageSize, with_normals: bool) -> Self {
        Self {
            samples: scenes
                .iter()
                .map(|s| CachedSample::from_scene(s, size, with_normals))
                .collect(),
            size,
        }
    }

    /// Appends the scenes of `other` (read from `path`, named in the error), which must be
    /// at the same input size.
    pub fn append(&mut self, other: SampleCache, path: &std::path::Path) -> TrainResult<()> {
        if other.size != self.size {
            return Err(TrainError::Data {
                path: path.to_path_buf(),
                reason: format!(
                    "its scenes are cached at {}, the first dataset's at {}",
                    other.size, self.size
                ),
            });
        }
        self.samples.extend(other.samples);
        Ok(())
    }

    /// Number of scenes.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The input size the scenes were resized to.
    pub fn size(&self) -> ImageSize {
        self.size
    }

    /// The cached scenes.
    pub fn samples(&self) -> &[CachedSample] {
        &self.samples
    }

    /// Stacks the scenes `indices`, each augmented by its entry of `augment` (same length),
    /// onto `device`.
    pub fn batch(&self, indices: &[usize], augment: &[SampleAugment], device: Device) -> Batch {
        assert_eq!(indices.len(), augment.len(), "one augmentation per image");
        let mut images = Vec::with_capacity(indices.len());
        let mut normals = Vec::with_capacity(indices.len());
        let mut boundary = Vec::with_capacity(indices.len());
        let mut instances = Vec::with_capacity(indices.len());
        let mut affordance = Vec::with_capacity(indices.len());
        let mut class_ids = Vec::with_capacity(indices.len());
        for (&i, aug) in indices.iter().zip(augment) {
            let s = &self.samples[i];
            images.push(aug.apply_image(&s.image));
            let label = |t: &Tensor| {
                let t = aug.crop(t);
                if aug.flip { hflip(&t) } else { t }
            };
            if let Some(n) = &s.normals {
                let n = aug.crop(n);
                normals.push(if aug.flip { hflip_normals(&n) } else { n });
            }
            boundary.push(label(&s.boundary));
            instances.push(label(&s.instances));
            affordance.push(label(&s.affordance));
            class_ids.push(s.class_ids.clone());
        }
        let stack = |v: &[Tensor]| Tensor::stack(v, 0).to_device(device);
        Batch {
            images: stack(&images),
            normals: (normals.len() == indices.len() && !normals.is_empty())
                .then(|| stack(&normals)),
            boundary: stack(&boundary).to_kind(Kind::Int64),
            instances: stack(&instances),
            affordance: stack(&affordance),
            class_ids,
            flipped: augment.iter().map(|a| a.flip).collect(),
        }
    }

    /// Consecutive batches of at most `batch_size` scenes, unaugmented (validation).
    pub fn plain_batches(
        &self,
        batch_size: usize,
        device: Device,
    ) -> impl Iterator<Item = Batch> + '_ {
        let idx: Vec<usize> = (0..self.len()).collect();
        let chunks: Vec<Vec<usize>> = idx
            .chunks(batch_size.max(1))
            .map(<[usize]>::to_vec)
            .collect();
        chunks.into_iter().map(move |c| {
            let aug = vec![SampleAugment::IDENTITY; c.len()];
            self.batch(&c, &aug, device)
        })
    }
}
