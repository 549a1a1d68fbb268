//! One scene from `(config, seed, index)`, and whole datasets in parallel.

use crate::SynthError;
use crate::config::SynthConfig;
use crate::labels::make_labels;
use crate::math::{SceneRng, mix64};
use crate::preview::preview;
use crate::render::render;
use crate::scene::Scene;
use crate::sensor::simulate;
use a4t_core::geometry::{Iso3, Vec3};
use a4t_core::labels::Affordance;
use a4t_core::{ImageSize, RgbImage};
use a4t_io::dataset::{
    self, FORMAT_NAME, FORMAT_VERSION, LightAnnotation, Manifest, ObjectAnnotation, Plane,
    RimAnnotation, SceneAnnotation, SceneId, SceneSample, Shard, ShardRecord,
};
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// Wall-clock seconds spent in each stage of one scene (for `a4t bench synth`).
#[derive(Debug, Clone, Copy, Default)]
pub struct StageTimes {
    /// Scene sampling and meshing.
    pub scene_s: f64,
    /// Ray tracing.
    pub render_s: f64,
    /// Labels and sensor model.
    pub labels_sensor_s: f64,
    /// Preview panel.
    pub preview_s: f64,
    /// Writing files (filled in by [`generate_dataset`]).
    pub write_s: f64,
}

/// One generated scene.
#[derive(Debug, Clone)]
pub struct GeneratedScene {
    /// Images, labels and annotation, as the dataset reader returns them.
    pub sample: SceneSample,
    /// The preview panel, if configured.
    pub preview: Option<RgbImage>,
    /// Time per stage.
    pub times: StageTimes,
}

fn pose_record(r: &Iso3, frame: &str) -> a4t_core::pose::PoseRecord {
    r.to_pose(frame).to_record()
}

/// Generates scene `index` of a dataset with master `seed`. The scene depends only on
/// `(cfg, seed, index)`: geometry and sensor noise draw from separate ChaCha8 streams.
pub fn generate_scene(cfg: &SynthConfig, seed: u64, index: u32) -> GeneratedScene {
    let mut times = StageTimes::default();
    let t0 = Instant::now();
    let mut rng = SceneRng::new(mix64(seed), index as u64);
    let scene = Scene::random(cfg, &mut rng);
    times.scene_s = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let (rgb, recs) = render(&scene, &cfg.render);
    times.render_s = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let k = scene.intrinsics;
    let bands: Vec<f64> = scene
        .objects
        .iter()
        .map(|o| o.spec.support_band(cfg.labels.support_band_fraction))
        .collect();
    let labels = make_labels(k.size(), &recs, &bands, &cfg.labels);
    let mut srng = SceneRng::new(mix64(seed ^ 0x5E45_0A5E_45A1_u64), index as u64);
    let (raw_depth, draw) = simulate(&recs, &k, scene.objects.len(), &cfg.sensor, &mut srng);
    times.labels_sensor_s = t0.elapsed().as_secs_f64();

    let annotation = annotate(
        &scene,
        cfg,
        seed,
        index,
        &labels.instances,
        &labels.affordance,
        &bands,
        &draw,
    );
    let t0 = Instant::now();
    let preview = cfg.output.write_preview.then(|| {
        preview(
            &rgb,
            &raw_depth,
            &labels.gt_depth,
            &labels.affordance,
            &labels.normals,
            &labels.boundary,
        )
    });
    times.preview_s = t0.elapsed().as_secs_f64();
    GeneratedScene {
        sample: SceneSample {
            id: SceneId(index),
            rgb,
            raw_depth,
            gt_depth: labels.gt_depth,
            normals: labels.normals,
            instances: labels.instances,
            affordance: labels.affordance,
            boundary: labels.boundary,
            intrinsics: k,
            annotation,
        },
        preview,
        times,
    }
}

#[allow(clippy::too_many_arguments)]
fn annotate(
    scene: &Scene,
    cfg: &SynthConfig,
    seed: u64,
    index: u32,
    instances: &a4t_core::LabelMap,
    affordance: &a4t_core::LabelMap,
    bands: &[f64],
    draw: &crate::sensor::SensorDraw,
) -> SceneAnnotation {
    let size: ImageSize = instances.size();
    let n = scene.objects.len();
    let mut bbox: Vec<Option<[u32; 4]>> = vec![None; n];
    let mut count = vec![0u32; n];
    let mut present = vec![[false; 4]; n];
    for y in 0..size.height {
        for x in 0..size.width {
            let id = instances.get(y, x) as usize;
            if id == 0 || id > n {
                continue;
            }
            let k = id - 1;
            count[k] += 1;
            present[k][(affordance.get(y, x) as usize).min(3)] = true;
            let (x, y) = (x as u32, y as u32);
            bbox[k] = Some(match bbox[k] {
                None => [x, y, x, y],
                Some([a, b, c, d]) => [a.min(x), b.min(y), c.max(x), d.max(y)],
            });
        }
    }
    let cam = &scene.cam_from_world;
    let plane_cam = |p: Vec3, n: Vec3| Plane {
        point_m: cam.point(p).arr(),
        normal: cam.vector(n).arr(),
    };
    let up = Vec3::new(0.0, 0.0, 1.0);
    let objects = scene
        .objects
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let s = &o.spec;
            let shape = s.annotation(cfg.render.mesh_segments);
            let rim_centre = o.world_from_obj.point(Vec3::new(0.0, 0.0, s.height));
            let axis = o.world_from_obj.vector(up);
            let rim = RimAnnotation {
                plane_camera: plane_cam(rim_centre, axis),
                plane_table: Plane {
                    point_m: rim_centre.arr(),
                    normal: axis.arr(),
                },
                outer: *shape.outer.last().expect("at least two rings"),
                opening: *shape.inner.last().expect("at least two rings"),
            };
            ObjectAnnotation {
                instance_id: k as u8 + 1,
                kind: s.kind,
                class_id: s.kind.class_id(),
                material: if s.glass { "glass" } else { "plastic" }.into(),
                ior: s.ior,
                camera_from_object: pose_record(&cam.compose(&o.world_from_obj), "camera_opencv"),
                table_from_object: pose_record(&o.world_from_obj, "table"),
                shape,
                rim,
                support_band_height_m: bands[k],
                bbox_xyxy: bbox[k],
                pixel_count: count[k],
                affordances: Affordance::FOREGROUND
                    .into_iter()
                    .filter(|a| present[k][a.id() as usize])
                    .collect(),
            }
        })
        .collect();
    SceneAnnotation {
        format_version: FORMAT_VERSION,
        scene_id: SceneId(index),
        seed,
        intrinsics: scene.intrinsics,
        camera_from_table: pose_record(cam, "camera_opencv"),
        table_from_camera: pose_record(&scene.world_from_cam, "table"),
        camera_elevation_deg: scene.elevation_deg,
        table_plane_camera: plane_cam(Vec3::default(), up),
        table_half_extent_m: scene.table_half,
        objects,
        lights: scene
            .lights
            .iter()
            .map(|l| LightAnnotation {
                position_table_m: l.pos.arr(),
                intensity: l.intensity.arr(),
            })
            .collect(),
        sensor: serde_json::to_value(draw).unwrap_or(serde_json::Value::Null),
    }
}

/// Summary of a dataset run.
#[derive(Debug, Clone)]
pub struct DatasetInfo {
    /// The manifest written.
    pub manifest: Manifest,
    /// Per-scene stage times, in the order of the scene ids generated.
    pub times: Vec<StageTimes>,
}

/// Generates `scenes` scenes into `out` (in parallel; each file written atomically, the
/// manifest removed first and written last), calling `progress` after each scene.
/// Byte-identical for equal inputs.
pub fn generate_dataset(
    out: &Path,
    cfg: &SynthConfig,
    seed: u64,
    scenes: u32,
    progress: &(dyn Fn() + Sync),
) -> Result<DatasetInfo, SynthError> {
    generate_shard(out, cfg, seed, scenes, Shard::ALL, progress)
}

/// [`generate_dataset`] for one shard of the run: the scenes `i` with `i mod N = K`, and
/// instead of the manifest a shard record (`shards/K-of-N.json`) that
/// [`a4t_io::dataset::merge_shards`] turns into the manifest once every shard is done. The
/// scenes and the merged manifest are byte-identical to those of one unsharded run.
pub fn generate_shard(
    out: &Path,
    cfg: &SynthConfig,
    seed: u64,
    scenes: u32,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<DatasetInfo, SynthError> {
    if scenes == 0 {
        return Err(SynthError::InvalidArgument {
            name: "scenes".into(),
            reason: "must be at least 1".into(),
        });
    }
    cfg.validate("configuration")?;
    // A rerun starts clean: no manifest until it is done, no scene of a larger earlier run.
    dataset::remove_manifest(out)?;
    dataset::remove_scenes_beyond(out, scenes)?;
    let ids: Vec<u32> = shard.ids(scenes).collect();
    let times = ids
        .par_iter()
        .map(|&i| {
            dataset::remove_stray_temporaries(out, SceneId(i))?;
            let g = generate_scene(cfg, seed, i);
            let t0 = Instant::now();
            dataset::write_scene(
                out,
                &g.sample,
                cfg.output.raw_depth_units_per_m,
                g.preview.as_ref(),
            )?;
            progress();
            Ok(StageTimes {
                write_s: t0.elapsed().as_secs_f64(),
                ..g.times
            })
        })
        .collect::<Result<Vec<_>, SynthError>>()?;
    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        format_version: FORMAT_VERSION,
        generator_version: env!("CARGO_PKG_VERSION").into(),
        seed,
        scene_count: scenes,
        intrinsics: a4t_core::Intrinsics::d415_like(ImageSize::new(
            cfg.image.width,
            cfg.image.height,
        )),
        raw_depth_units_per_m: cfg.output.raw_depth_units_per_m,
        config: serde_json::to_value(cfg).unwrap_or(serde_json::Value::Null),
        split: dataset::split_7_2_1(scenes, seed),
    };
    if shard == Shard::ALL {
        dataset::write_manifest(out, &manifest)?;
    } else {
        dataset::write_shard_record(
            out,
            &ShardRecord {
                shard,
                scenes: ids.iter().map(|&i| SceneId(i)).collect(),
                manifest: manifest.clone(),
            },
        )?;
    }
    Ok(DatasetInfo { manifest, times })
}
