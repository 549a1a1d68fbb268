//! Dataset scenes as training tensors: every scene of a split is read once, resized to the
//! model's input size and kept in memory (at 320x180 about 1.5 MB a scene), then batched in
//! a seeded order with per-image augmentation.
//!
//! Resizing: the RGB image with antialiased bilinear filtering ([`resize_bilinear`], the
//! same function inference uses), the normals and label maps nearest-neighbour
//! (OpenCV's INTER_NEAREST_EXACT, as ClearGrasp resizes its normals and masks), so targets
//! keep exact label ids and unit normals. The raw depth of a network that reads it
//! ([`crate::model::ModelConfig::depth_input`]) is encoded at the frame's size
//! ([`depth_to_tensor`]) and resized with the RGB's filter, as inference resizes the two
//! together.

use a4t_core::{ImageSize, LabelMap};
use a4t_io::dataset::{Dataset, SceneId, SceneSample};
use tch::{Device, Kind, Tensor};

use crate::infer::{
    depth_to_tensor, labels_to_tensor, normals_to_tensor, resize_bilinear, rgb_to_tensor,
};
use crate::train::augment::{SampleAugment, hflip, hflip_normals};
use crate::train::error::{TrainError, TrainResult};

/// What a task reads of a scene beyond its RGB image and label maps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CachedParts {
    /// The normal map (the normals task).
    pub normals: bool,
    /// The raw depth's input channels (a network with `depth_input`).
    pub depth: bool,
}

/// One scene at the model's input size, on the CPU.
#[derive(Debug)]
pub struct CachedSample {
    /// The scene.
    pub id: SceneId,
    /// RGB `[3, h, w]` float in [0, 1].
    pub image: Tensor,
    /// Camera-frame normals `[3, h, w]` (zeros where none), when the task needs them.
    pub normals: Option<Tensor>,
    /// The raw depth's input channels `[2, h, w]` ([`depth_to_tensor`]), when the network
    /// reads them.
    pub depth: Option<Tensor>,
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
    /// Converts a loaded scene, keeping the `parts` asked for.
    pub fn from_scene(scene: &SceneSample, size: ImageSize, parts: CachedParts) -> Self {
        let image = resize_bilinear(&rgb_to_tensor(&scene.rgb), size).squeeze_dim(0);
        let labels = |l: &LabelMap| labels_to_tensor(&resize_nearest(l, size));
        let depth = parts
            .depth
            .then(|| resize_bilinear(&depth_to_tensor(&scene.raw_depth), size).squeeze_dim(0));
        let normals = parts.normals.then(|| {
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
            depth,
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
    /// Images `[B, C, h, w]`: RGB in [0, 1], then the raw depth's channels where cached.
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
        parts: CachedParts,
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
            samples.push(CachedSample::from_scene(&scene, size, parts));
            progress();
        }
        Ok(Self { samples, size })
    }

    /// Converts scenes already in memory (tests).
    pub fn from_scenes(scenes: &[SceneSample], size: ImageSize, parts: CachedParts) -> Self {
        Self {
            samples: scenes
                .iter()
                .map(|s| CachedSample::from_scene(s, size, parts))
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
            let label = |t: &Tensor| {
                let t = aug.crop(t);
                if aug.flip { hflip(&t) } else { t }
            };
            let object_ids = label(&s.instances);
            let image = aug.apply_image(&s.image);
            images.push(match &s.depth {
                // The depth moves with the pixels; the colour effects leave it alone.
                Some(d) => {
                    let moved = aug.apply_geometry(d);
                    // Not in place: without a crop or flip `moved` is the cached tensor.
                    let depth = if aug.drop_object_depth {
                        let background = object_ids.eq(0).to_kind(Kind::Float);
                        moved * background.unsqueeze(0)
                    } else {
                        moved
                    };
                    Tensor::cat(&[image, depth], 0)
                }
                None => image,
            });
            if let Some(n) = &s.normals {
                let n = aug.crop(n);
                normals.push(if aug.flip { hflip_normals(&n) } else { n });
            }
            boundary.push(label(&s.boundary));
            instances.push(object_ids);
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
