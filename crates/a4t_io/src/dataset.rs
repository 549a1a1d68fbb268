//! a4t's own dataset format, written by `a4t synth` (crate `a4t_synth`) and read by
//! evaluation, training and the solver tests.
//!
//! # Layout (format version [`FORMAT_VERSION`])
//!
//! ```text
//! DIR/manifest.json                  Manifest: intrinsics, seed, resolved config,
//!                                    depth scale, 7:2:1 split, file names
//! DIR/scenes/000042/rgb.png          8-bit sRGB of the transparent scene
//! DIR/scenes/000042/depth_raw.png    uint16 raw sensor depth, metres × depth_scale, 0 = missing
//! DIR/scenes/000042/depth_gt.exr     float32 ground truth (opaque twin), z in metres, 0 = none
//! DIR/scenes/000042/normals.exr      float32 R,G,B = unit camera-frame normals, OpenCV
//!                                    frame (x right, y down, z forward), facing the camera
//!                                    (n·ray < 0); (0,0,0) where there is no surface
//! DIR/scenes/000042/instances.png    uint8: 0 background, k = object k (annotation.objects[k-1])
//! DIR/scenes/000042/affordance.png   uint8: 0 background, 1 contain, 2 wrap-grasp, 3 support
//! DIR/scenes/000042/boundary.png     uint8: 0 none, 1 occlusion boundary, 2 contact edge
//! DIR/scenes/000042/annotation.json  SceneAnnotation: exact geometry
//! DIR/scenes/000042/preview.png      RGB | raw | GT depth / affordance | normals | boundary
//! DIR/shards/0003-of-0016.json       only while a sharded run is not merged: ShardRecord
//! ```
//!
//! `manifest.json` is written last and removed first: a folder without it is incomplete
//! (being written, killed, or shards not yet merged), and [`Dataset::open`] refuses it.
//! Sharded generation (`a4t synth --shard K/N`) writes scene `i` when `i mod N = K` and a
//! [`ShardRecord`]; [`merge_shards`] checks that the N records agree and cover every scene,
//! then writes the manifest an unsharded run writes, byte for byte.
//!
//! Normals are stored in a4t's OpenCV convention, not ClearGrasp's (see
//! `a4t_core::normals` to convert). All annotation geometry is in metres; poses are
//! `frame_from_body` records ([`PoseRecord`]).

use crate::{IoError, atomic, exr, png};
use a4t_core::labels::{Affordance, ObjectKind};
use a4t_core::pose::PoseRecord;
use a4t_core::{DepthMap, Intrinsics, LabelMap, NormalMap, RgbImage};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Value of [`Manifest::format`].
pub const FORMAT_NAME: &str = "a4t-synth";
/// Version of this layout; readers refuse other versions.
pub const FORMAT_VERSION: u32 = 1;
/// Name of the manifest file in the dataset folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Folder holding one sub-folder per scene.
pub const SCENES_DIR: &str = "scenes";
/// Folder of the shard records of a sharded run not yet merged.
pub const SHARDS_DIR: &str = "shards";

/// File names inside a scene folder (fixed by the format, recorded in the manifest too).
pub mod files {
    /// 8-bit sRGB of the transparent scene.
    pub const RGB: &str = "rgb.png";
    /// uint16 raw sensor depth.
    pub const RAW_DEPTH: &str = "depth_raw.png";
    /// float32 ground-truth depth.
    pub const GT_DEPTH: &str = "depth_gt.exr";
    /// float32 camera-frame normals (OpenCV convention).
    pub const NORMALS: &str = "normals.exr";
    /// uint8 instance ids.
    pub const INSTANCES: &str = "instances.png";
    /// uint8 affordance ids.
    pub const AFFORDANCE: &str = "affordance.png";
    /// uint8 boundary ids.
    pub const BOUNDARY: &str = "boundary.png";
    /// Scene annotation JSON.
    pub const ANNOTATION: &str = "annotation.json";
    /// Preview panel PNG.
    pub const PREVIEW: &str = "preview.png";
}

/// Train / validation / test (7:2:1 by scene id, fixed in the manifest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// Training scenes (70 %).
    Train,
    /// Validation scenes (20 %).
    Val,
    /// Test scenes (10 %).
    Test,
}

/// Index of a scene in a dataset (folder `scenes/{:06}`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SceneId(pub u32);

impl SceneId {
    /// The scene's folder name: six digits, zero-padded.
    pub fn dir_name(self) -> String {
        format!("{:06}", self.0)
    }
}

impl std::fmt::Display for SceneId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:06}", self.0)
    }
}

/// The scene ids of each split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitIds {
    /// Training ids, ascending.
    pub train: Vec<SceneId>,
    /// Validation ids, ascending.
    pub val: Vec<SceneId>,
    /// Test ids, ascending.
    pub test: Vec<SceneId>,
}

/// `manifest.json`: everything needed to read and to reproduce the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// Layout version, [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Version of the program that wrote it (`a4t_synth` crate version).
    pub generator_version: String,
    /// Master seed; scene `i` is generated from `(seed, i)` alone.
    pub seed: u64,
    /// Number of scenes, ids `0..scene_count`.
    pub scene_count: u32,
    /// Camera intrinsics shared by every scene.
    pub intrinsics: Intrinsics,
    /// `depth_raw.png` value = metres × this (0 = no measurement).
    pub raw_depth_units_per_m: f64,
    /// The resolved generator configuration (every key, after CLI overrides).
    pub config: serde_json::Value,
    /// The 7:2:1 split.
    pub split: SplitIds,
}

impl Manifest {
    /// The ids of one split.
    pub fn ids(&self, split: Split) -> &[SceneId] {
        match split {
            Split::Train => &self.split.train,
            Split::Val => &self.split.val,
            Split::Test => &self.split.test,
        }
    }
}

/// A plane `{p : n·(p − point) = 0}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    /// A point on the plane, metres.
    pub point_m: [f64; 3],
    /// Unit normal.
    pub normal: [f64; 3],
}

impl Plane {
    /// Signed distance of `p` from the plane along the normal, metres.
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        (0..3)
            .map(|i| (p[i] - self.point_m[i]) * self.normal[i])
            .sum()
    }
}

/// Horizontal cross-section of a container at one height, in the object frame: a rounded
/// rectangle `|x| ≤ half_x, |y| ≤ half_y` with corners of radius `corner_radius`
/// (a circle of radius r is `half_x = half_y = corner_radius = r`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossSection {
    /// Height above the object origin (the bottom of the outer base), metres.
    pub z_m: f64,
    /// Half extent along the object's x axis, metres.
    pub half_x_m: f64,
    /// Half extent along the object's y axis, metres.
    pub half_y_m: f64,
    /// Corner radius, metres (≤ both half extents).
    pub corner_radius_m: f64,
}

/// Cross-section family of a container.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SectionShape {
    /// Circular sections.
    Round,
    /// Rounded-rectangle (or rounded-square) sections.
    RoundedRect,
}

/// Exact solid of one container, in its object frame: origin at the centre of the bottom
/// of the outer base (on the table), z along the axis towards the opening, x along the
/// sections' `half_x`. Between listed heights the sections interpolate linearly; the
/// meshes used for rendering sample them (see `mesh_segments`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerShape {
    /// Cross-section family.
    pub section: SectionShape,
    /// Total height (outer base bottom to rim top), metres.
    pub height_m: f64,
    /// Wall thickness, metres, measured along the wall's normal.
    pub wall_thickness_m: f64,
    /// Base thickness: the inner floor lies at `z = base_thickness_m`.
    pub base_thickness_m: f64,
    /// Outer surface, bottom (`z = 0`) to top (`z = height_m`).
    pub outer: Vec<CrossSection>,
    /// Inner surface, floor (`z = base_thickness_m`) to top (`z = height_m`).
    pub inner: Vec<CrossSection>,
    /// Segments per full turn used by the rendering mesh (facet error is below
    /// `r·(1 − cos(π/segments))`).
    pub mesh_segments: u32,
}

/// The rim: the flat annulus at the top of the wall, and the opening it bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RimAnnotation {
    /// Plane of the rim (point = centre of the opening), camera frame; normal points out
    /// of the opening (up the object's axis).
    pub plane_camera: Plane,
    /// The same plane in the table frame.
    pub plane_table: Plane,
    /// Outer edge of the rim (object frame section at `z = height_m`).
    pub outer: CrossSection,
    /// The opening (inner edge of the rim).
    pub opening: CrossSection,
}

/// One container of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectAnnotation {
    /// Its id in `instances.png` (1-based; `objects[k-1]` has id k).
    pub instance_id: u8,
    /// Container kind.
    pub kind: ObjectKind,
    /// Detector class id of the kind (1..=8, `ObjectKind::class_id`).
    pub class_id: u8,
    /// "glass" or "plastic".
    pub material: String,
    /// Index of refraction used for rendering.
    pub ior: f64,
    /// `camera_from_object` (frame "camera_opencv").
    pub camera_from_object: PoseRecord,
    /// `table_from_object` (frame "table").
    pub table_from_object: PoseRecord,
    /// The exact solid.
    pub shape: ContainerShape,
    /// Rim plane and opening.
    pub rim: RimAnnotation,
    /// Height (object frame z) below which the outer surface is labelled support.
    pub support_band_height_m: f64,
    /// Pixel box of the visible mask `[x_min, y_min, x_max, y_max]`, inclusive; `None` when
    /// the object is out of view.
    pub bbox_xyxy: Option<[u32; 4]>,
    /// Visible pixels in `instances.png`.
    pub pixel_count: u32,
    /// Affordance classes present in `affordance.png` for this object, in id order.
    pub affordances: Vec<Affordance>,
}

/// A point light of the rendering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightAnnotation {
    /// Position in the table frame, metres.
    pub position_table_m: [f64; 3],
    /// Linear RGB intensity.
    pub intensity: [f64; 3],
}

/// `annotation.json`: the exact scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneAnnotation {
    /// Layout version, [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The scene.
    pub scene_id: SceneId,
    /// Master seed of the dataset.
    pub seed: u64,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// `camera_from_table`: the table frame (origin on the table top, z up) in the camera.
    pub camera_from_table: PoseRecord,
    /// `table_from_camera`, the extrinsics the other way round.
    pub table_from_camera: PoseRecord,
    /// Camera elevation: angle of the optical axis below the horizontal, degrees.
    pub camera_elevation_deg: f64,
    /// Table top plane in the camera frame, normal pointing up (towards the camera side).
    pub table_plane_camera: Plane,
    /// Table top extent in the table frame: `|x| ≤ half_x`, `|y| ≤ half_y`, metres.
    pub table_half_extent_m: [f64; 2],
    /// Containers, `objects[k-1]` has instance id k.
    pub objects: Vec<ObjectAnnotation>,
    /// Lights.
    pub lights: Vec<LightAnnotation>,
    /// Parameters the sensor model drew for this scene (for analysis), by name.
    pub sensor: serde_json::Value,
}

/// One scene, loaded.
#[derive(Debug, Clone)]
pub struct SceneSample {
    /// Which scene.
    pub id: SceneId,
    /// Colour of the transparent scene.
    pub rgb: RgbImage,
    /// Raw sensor depth, metres, 0 = missing.
    pub raw_depth: DepthMap,
    /// Ground-truth depth (the opaque twin), metres, 0 = none.
    pub gt_depth: DepthMap,
    /// Camera-frame normals, OpenCV convention, (0,0,0) = none.
    pub normals: NormalMap,
    /// Instance ids.
    pub instances: LabelMap,
    /// Affordance ids.
    pub affordance: LabelMap,
    /// Boundary ids.
    pub boundary: LabelMap,
    /// The camera.
    pub intrinsics: Intrinsics,
    /// Exact geometry.
    pub annotation: SceneAnnotation,
}

/// An opened dataset folder.
#[derive(Debug, Clone)]
pub struct Dataset {
    root: PathBuf,
    manifest: Manifest,
}

impl Dataset {
    /// Opens `dir`: reads and checks `manifest.json` (format name and version, intrinsics,
    /// split ids within `0..scene_count`).
    pub fn open(dir: &Path) -> Result<Dataset, IoError> {
        let path = dir.join(MANIFEST_FILE);
        if !path.exists() && dir.join(SCENES_DIR).is_dir() {
            let why = if dir.join(SHARDS_DIR).is_dir() {
                format!(
                    "the dataset is incomplete: shards were written but not merged (run `a4t synth --out {} --merge-shards`)",
                    dir.display()
                )
            } else {
                "the dataset is incomplete (no manifest: its generation is running, was killed or failed); generate it again".to_string()
            };
            return Err(IoError::content(&path, why));
        }
        let manifest: Manifest = atomic::read_json(&path)?;
        if manifest.format != FORMAT_NAME {
            return Err(IoError::content(
                &path,
                format!("format is {:?}, expected {FORMAT_NAME:?}", manifest.format),
            ));
        }
        if manifest.format_version != FORMAT_VERSION {
            return Err(IoError::content(
                &path,
                format!(
                    "format_version {} is not supported (this reader reads {FORMAT_VERSION})",
                    manifest.format_version
                ),
            ));
        }
        manifest
            .intrinsics
            .validate()
            .map_err(|e| IoError::content(&path, e))?;
        if !(manifest.raw_depth_units_per_m.is_finite() && manifest.raw_depth_units_per_m > 0.0) {
            return Err(IoError::content(
                &path,
                format!(
                    "raw_depth_units_per_m = {} must be finite and > 0",
                    manifest.raw_depth_units_per_m
                ),
            ));
        }
        for split in [Split::Train, Split::Val, Split::Test] {
            if let Some(bad) = manifest
                .ids(split)
                .iter()
                .find(|id| id.0 >= manifest.scene_count)
            {
                return Err(IoError::content(
                    &path,
                    format!(
                        "split {split:?} lists scene {bad}, but scene_count is {}",
                        manifest.scene_count
                    ),
                ));
            }
        }
        Ok(Dataset {
            root: dir.to_path_buf(),
            manifest,
        })
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The dataset folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Number of scenes.
    pub fn len(&self) -> usize {
        self.manifest.scene_count as usize
    }

    /// Whether the dataset has no scenes.
    pub fn is_empty(&self) -> bool {
        self.manifest.scene_count == 0
    }

    /// The scene ids of `split`, ascending.
    pub fn ids(&self, split: Split) -> Vec<SceneId> {
        self.manifest.ids(split).to_vec()
    }

    /// All scene ids, ascending.
    pub fn all_ids(&self) -> Vec<SceneId> {
        (0..self.manifest.scene_count).map(SceneId).collect()
    }

    /// The folder of scene `id`.
    pub fn scene_dir(&self, id: SceneId) -> PathBuf {
        scene_dir(&self.root, id)
    }

    /// Reads every file of scene `id` and checks that all images have the manifest's size.
    pub fn load(&self, id: SceneId) -> Result<SceneSample, IoError> {
        let dir = self.scene_dir(id);
        let size = self.manifest.intrinsics.size();
        let check = |p: &Path, s: a4t_core::ImageSize| -> Result<(), IoError> {
            if s != size {
                return Err(IoError::content(
                    p,
                    format!("image is {s}, the manifest says {size}"),
                ));
            }
            Ok(())
        };
        let p = dir.join(files::RGB);
        let rgb = png::read_rgb(&p)?;
        check(&p, rgb.size())?;
        let p = dir.join(files::RAW_DEPTH);
        let raw_depth = png::read_depth_u16(&p, self.manifest.raw_depth_units_per_m)?;
        check(&p, raw_depth.size())?;
        let p = dir.join(files::GT_DEPTH);
        let gt_depth = exr::read_depth(&p)?.sanitized();
        check(&p, gt_depth.size())?;
        let p = dir.join(files::NORMALS);
        let normals = exr::read_rgb_f32(&p)?;
        check(&p, normals.size())?;
        let objects = |a: &SceneAnnotation| a.objects.len();
        let p = dir.join(files::ANNOTATION);
        let annotation: SceneAnnotation = atomic::read_json(&p)?;
        // The largest label each map may hold: its classes, or the annotated objects.
        let max_label = |name: &str| match name {
            files::AFFORDANCE => 3,
            files::BOUNDARY => 2,
            _ => objects(&annotation).min(255),
        };
        let mut labels = [files::INSTANCES, files::AFFORDANCE, files::BOUNDARY]
            .into_iter()
            .map(|name| {
                let p = dir.join(name);
                let l = png::read_labels(&p)?;
                check(&p, l.size())?;
                let max = max_label(name);
                if let Some(i) = l.as_slice().iter().position(|&v| v as usize > max) {
                    let w = l.width();
                    return Err(IoError::content(
                        &p,
                        format!(
                            "label {} at pixel (y={}, x={}); this map holds 0 to {max}",
                            l.as_slice()[i],
                            i / w,
                            i % w
                        ),
                    ));
                }
                Ok(l)
            })
            .collect::<Result<Vec<_>, IoError>>()?;
        let boundary = labels.pop().expect("three label maps");
        let affordance = labels.pop().expect("three label maps");
        let instances = labels.pop().expect("three label maps");
        if annotation.scene_id != id {
            return Err(IoError::content(
                &p,
                format!(
                    "annotation is for scene {}, expected {id}",
                    annotation.scene_id
                ),
            ));
        }
        Ok(SceneSample {
            id,
            rgb,
            raw_depth,
            gt_depth,
            normals,
            instances,
            affordance,
            boundary,
            intrinsics: self.manifest.intrinsics,
            annotation,
        })
    }
}

/// The folder of scene `id` under dataset `root`.
pub fn scene_dir(root: &Path, id: SceneId) -> PathBuf {
    root.join(SCENES_DIR).join(id.dir_name())
}

/// Writes every file of one scene (each atomically) into `scene_dir(root, sample.id)`,
/// with the raw depth quantised at `raw_depth_units_per_m`, and the preview if given.
pub fn write_scene(
    root: &Path,
    sample: &SceneSample,
    raw_depth_units_per_m: f64,
    preview: Option<&RgbImage>,
) -> Result<(), IoError> {
    let dir = scene_dir(root, sample.id);
    png::write_rgb(&dir.join(files::RGB), &sample.rgb)?;
    png::write_depth_u16(
        &dir.join(files::RAW_DEPTH),
        &sample.raw_depth,
        raw_depth_units_per_m,
    )?;
    exr::write_depth(&dir.join(files::GT_DEPTH), &sample.gt_depth)?;
    exr::write_rgb_f32(&dir.join(files::NORMALS), &sample.normals)?;
    png::write_labels(&dir.join(files::INSTANCES), &sample.instances)?;
    png::write_labels(&dir.join(files::AFFORDANCE), &sample.affordance)?;
    png::write_labels(&dir.join(files::BOUNDARY), &sample.boundary)?;
    atomic::write_json(&dir.join(files::ANNOTATION), &sample.annotation)?;
    if let Some(img) = preview {
        png::write_rgb(&dir.join(files::PREVIEW), img)?;
    }
    Ok(())
}

/// Writes `manifest.json` into `root` (atomically; write it last, after every scene).
pub fn write_manifest(root: &Path, manifest: &Manifest) -> Result<(), IoError> {
    atomic::write_json(&root.join(MANIFEST_FILE), manifest)
}

/// Removes `root/manifest.json` if present, before anything of a new run is written, so that
/// a killed run never leaves an old manifest describing new files.
pub fn remove_manifest(root: &Path) -> Result<(), IoError> {
    let path = root.join(MANIFEST_FILE);
    match std::fs::remove_file(&path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(IoError::io(path, e)),
    }
}

/// Removes what a killed writer left in scene `id`'s folder: temporary files
/// (`.<name>.tmp<pid>`, see [`atomic`]) that no later run would overwrite.
pub fn remove_stray_temporaries(root: &Path, id: SceneId) -> Result<(), IoError> {
    let dir = scene_dir(root, id);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(()); // not written yet
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_temp = name.starts_with('.')
            && name
                .rsplit_once(".tmp")
                .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()));
        if is_temp {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| IoError::io(path, e))?;
        }
    }
    Ok(())
}

/// Removes the scene folders of `root` whose id is `scene_count` or more (left by an
/// earlier, larger run into the same folder), so that a rerun leaves exactly its own scenes.
/// Only folders named as scene ids (six digits) are touched.
pub fn remove_scenes_beyond(root: &Path, scene_count: u32) -> Result<(), IoError> {
    let dir = root.join(SCENES_DIR);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let id = (name.len() == 6)
            .then(|| name.parse::<u32>().ok())
            .flatten();
        if id.is_some_and(|i| i >= scene_count) && entry.path().is_dir() {
            let path = entry.path();
            std::fs::remove_dir_all(&path).map_err(|e| IoError::io(path, e))?;
        }
    }
    Ok(())
}

/// One part of a run split over machines: scene `i` belongs to shard `i mod count`.
/// Strided rather than contiguous, so shards take equal time whatever the scene mix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

impl Shard {
    /// The whole run as one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` (0 ≤ K < N), as `--shard` takes it.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard {text:?}: expected K/N with 0 <= K < N, e.g. 3/16");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<u32>().map_err(|_| bad())?,
            n.trim().parse::<u32>().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether item `i` (a scene id, or a position in a list) belongs to this shard.
    pub fn contains(self, i: u32) -> bool {
        i % self.count == self.index
    }

    /// The items of `0..n` in this shard, ascending.
    pub fn ids(self, n: u32) -> impl Iterator<Item = u32> {
        (self.index..n).step_by(self.count as usize)
    }

    /// File name of this shard's record, e.g. `0003-of-0016.json`.
    pub fn file_name(self) -> String {
        format!("{:04}-of-{:04}.json", self.index, self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `shards/K-of-N.json`: what one shard of `a4t synth` wrote, and the manifest of the whole
/// run (identical in every shard of one run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardRecord {
    /// Which shard.
    pub shard: Shard,
    /// The scenes it wrote, ascending.
    pub scenes: Vec<SceneId>,
    /// The manifest of the whole dataset.
    pub manifest: Manifest,
}

/// Writes `root/shards/<shard>.json`.
pub fn write_shard_record(root: &Path, record: &ShardRecord) -> Result<(), IoError> {
    let dir = root.join(SHARDS_DIR);
    std::fs::create_dir_all(&dir).map_err(|e| IoError::io(&dir, e))?;
    atomic::write_json(&dir.join(record.shard.file_name()), record)
}

/// Merges the shards of `root` (all written into it, or copied there): checks that the
/// records are one run (same shard count, the same manifest), that they cover every scene
/// exactly once and that every scene folder holds all its files; then writes the manifest
/// and removes `shards/`. Returns the manifest.
pub fn merge_shards(root: &Path) -> Result<Manifest, IoError> {
    let dir = root.join(SHARDS_DIR);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| IoError::io(&dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    let Some(first) = paths.first() else {
        return Err(IoError::content(&dir, "no shard records to merge"));
    };
    let first: ShardRecord = atomic::read_json(first)?;
    let count = first.shard.count;
    let mut seen = vec![false; count as usize];
    let mut covered = vec![false; first.manifest.scene_count as usize];
    for path in &paths {
        let rec: ShardRecord = atomic::read_json(path)?;
        if rec.shard.count != count || rec.manifest != first.manifest {
            return Err(IoError::content(
                path,
                format!(
                    "shard {} is not of the same run as shard {} (shard count, seed, scene count or configuration differ)",
                    rec.shard, first.shard
                ),
            ));
        }
        if std::mem::replace(&mut seen[rec.shard.index as usize], true) {
            return Err(IoError::content(path, format!("shard {} twice", rec.shard)));
        }
        let expected: Vec<SceneId> = rec
            .shard
            .ids(rec.manifest.scene_count)
            .map(SceneId)
            .collect();
        if rec.scenes != expected {
            return Err(IoError::content(
                path,
                format!("shard {} lists other scenes than it owns", rec.shard),
            ));
        }
        for id in &rec.scenes {
            covered[id.0 as usize] = true;
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        return Err(IoError::content(
            &dir,
            format!("shard {missing}/{count} has not been written (or not copied here)"),
        ));
    }
    if let Some(i) = covered.iter().position(|c| !c) {
        return Err(IoError::content(
            &dir,
            format!("no shard wrote scene {i:06}"),
        ));
    }
    for i in 0..first.manifest.scene_count {
        let scene = scene_dir(root, SceneId(i));
        for name in [
            files::RGB,
            files::RAW_DEPTH,
            files::GT_DEPTH,
            files::NORMALS,
            files::INSTANCES,
            files::AFFORDANCE,
            files::BOUNDARY,
            files::ANNOTATION,
        ] {
            if !scene.join(name).is_file() {
                return Err(IoError::content(
                    scene.join(name),
                    "missing: the shard that owns this scene did not finish",
                ));
            }
        }
    }
    write_manifest(root, &first.manifest)?;
    std::fs::remove_dir_all(&dir).map_err(|e| IoError::io(&dir, e))?;
    Ok(first.manifest)
}

/// The 7:2:1 split of `0..n` used by the generator: ids are shuffled with a
/// permutation derived from `seed` only (a SplitMix64-keyed sort, so the split of a scene
/// does not depend on the thread that made it), then the first `round(0.7 n)` go to train,
/// the next `round(0.2 n)` to val, the rest to test. Each list is returned ascending.
pub fn split_7_2_1(n: u32, seed: u64) -> SplitIds {
    // SplitMix64 (Steele, Lea, Flood, "Fast splittable pseudorandom number generators",
    // OOPSLA 2014) as a keyed hash of (seed, id).
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    let mut ids: Vec<u32> = (0..n).collect();
    ids.sort_by_key(|&i| (mix(mix(seed ^ 0x5EED_5EED) ^ i as u64), i));
    let n_train = ((n as f64) * 0.7).round() as usize;
    let n_val = (((n as f64) * 0.2).round() as usize).min(n as usize - n_train);
    let pick = |r: std::ops::Range<usize>| {
        let mut v: Vec<SceneId> = ids[r].iter().map(|&i| SceneId(i)).collect();
        v.sort();
        v
    };
    SplitIds {
        train: pick(0..n_train),
        val: pick(n_train..n_train + n_val),
        test: pick(n_train + n_val..n as usize),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_split_is_7_2_1_and_a_partition() {
        let s = split_7_2_1(100, 7);
        assert_eq!((s.train.len(), s.val.len(), s.test.len()), (70, 20, 10));
        let mut all: Vec<u32> = s
            .train
            .iter()
            .chain(&s.val)
            .chain(&s.test)
            .map(|i| i.0)
            .collect();
        all.sort();
        assert_eq!(all, (0..100).collect::<Vec<_>>());
        assert_ne!(split_7_2_1(100, 8), s, "the split depends on the seed");
        let one = split_7_2_1(1, 0);
        assert_eq!((one.train.len(), one.val.len(), one.test.len()), (1, 0, 0));
    }

    #[test]
    fn test_open_rejects_wrong_version_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let m = Manifest {
            format: FORMAT_NAME.into(),
            format_version: FORMAT_VERSION + 1,
            generator_version: "x".into(),
            seed: 0,
            scene_count: 0,
            intrinsics: Intrinsics::d415_like(a4t_core::ImageSize::new(64, 36)),
            raw_depth_units_per_m: 4000.0,
            config: serde_json::Value::Null,
            split: split_7_2_1(0, 0),
        };
        write_manifest(dir.path(), &m).unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("manifest.json") && e.contains("format_version"),
            "{e}"
        );
        let e = Dataset::open(&dir.path().join("nope"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("manifest.json"), "{e}");
    }

    #[test]
    fn test_plane_signed_distance() {
        let p = Plane {
            point_m: [0.0, 0.0, 1.0],
            normal: [0.0, 0.0, -1.0],
        };
        assert!((p.signed_distance([5.0, 3.0, 0.75]) - 0.25).abs() < 1e-12);
    }
}
