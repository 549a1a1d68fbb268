//! Generator invariants (issue #2, section 4) on small images, checked against the
//! written annotation with code that shares nothing with the renderer.

use a4t_core::labels::{Affordance, Boundary};
use a4t_core::pose::PoseRecord;
use a4t_io::dataset::{CrossSection, Dataset, ObjectAnnotation, SceneAnnotation, SceneId, Split};
use a4t_synth::stats::sensor_stats;
use a4t_synth::{SynthConfig, generate_dataset, generate_scene, generate_shard};
use std::path::Path;

fn small_config(w: usize, h: usize) -> SynthConfig {
    let mut cfg = SynthConfig::default();
    cfg.image.width = w;
    cfg.image.height = h;
    cfg
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[test]
fn test_labels_lie_inside_the_masks() {
    let cfg = small_config(160, 90);
    for i in 0..6 {
        let g = generate_scene(&cfg, 11, i);
        let s = &g.sample;
        let n = s.annotation.objects.len() as u8;
        assert!(n >= 1);
        for (j, (&inst, &aff)) in s
            .instances
            .as_slice()
            .iter()
            .zip(s.affordance.as_slice())
            .enumerate()
        {
            assert!(inst <= n, "scene {i} pixel {j}: instance {inst} of {n}");
            assert_eq!(
                inst > 0,
                aff > 0,
                "scene {i} pixel {j}: affordance {aff}, instance {inst}"
            );
            assert!(aff <= 3);
        }
        for o in &s.annotation.objects {
            let mut count = 0;
            for y in 0..90 {
                for x in 0..160 {
                    if s.instances.get(y, x) == o.instance_id {
                        count += 1;
                        let [x0, y0, x1, y1] = o.bbox_xyxy.expect("visible object has a box");
                        assert!((x0..=x1).contains(&(x as u32)) && (y0..=y1).contains(&(y as u32)));
                        let a = Affordance::from_id(s.affordance.get(y, x)).unwrap();
                        assert!(o.affordances.contains(&a), "{a:?} not listed for object");
                    }
                }
            }
            assert_eq!(count, o.pixel_count);
        }
    }
}

#[test]
fn test_normals_are_unit_and_face_the_camera() {
    let cfg = small_config(160, 90);
    for i in 0..4 {
        let s = generate_scene(&cfg, 5, i).sample;
        let k = s.intrinsics;
        let mut checked = 0;
        for y in 0..90 {
            for x in 0..160 {
                if s.gt_depth.get(y, x) <= 0.0 {
                    continue;
                }
                let n = s.normals.at(y, x).map(|v| v as f64);
                let len = dot(n, n).sqrt();
                assert!((len - 1.0).abs() < 1e-4, "({y},{x}): |n| = {len}");
                let r = k.ray(x as f64, y as f64);
                assert!(dot(n, r) < 0.0, "({y},{x}): n·ray = {} ≥ 0", dot(n, r));
                checked += 1;
            }
        }
        assert_eq!(
            checked,
            160 * 90,
            "every pixel sees a surface inside the room"
        );
    }
}

// ---- An independent ray caster built from the annotation alone ----------------------

/// Rigid transform from a pose record (row-major 4x4).
fn apply(m: &[[f64; 4]; 4], p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3])
}

fn invert(rec: &PoseRecord) -> [[f64; 4]; 4] {
    let m = &rec.matrix;
    let mut out = [[0.0; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = m[j][i];
        }
        out[i][3] = -(0..3).map(|j| m[j][i] * m[j][3]).sum::<f64>();
    }
    out[3][3] = 1.0;
    out
}

/// Section at height z by linear interpolation of the listed ones.
fn section_at(list: &[CrossSection], z: f64) -> Option<(f64, f64, f64)> {
    let first = list.first()?;
    let last = list.last()?;
    if z < first.z_m || z > last.z_m {
        return None;
    }
    for w in list.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if z >= a.z_m && z <= b.z_m {
            let t = if b.z_m > a.z_m {
                (z - a.z_m) / (b.z_m - a.z_m)
            } else {
                0.0
            };
            let l = |p: f64, q: f64| p + (q - p) * t;
            return Some((
                l(a.half_x_m, b.half_x_m),
                l(a.half_y_m, b.half_y_m),
                l(a.corner_radius_m, b.corner_radius_m),
            ));
        }
    }
    None
}

/// Whether (x, y) lies inside the rounded rectangle (hx, hy, ρ).
fn in_rounded_rect(x: f64, y: f64, (hx, hy, rho): (f64, f64, f64)) -> bool {
    let qx = (x.abs() - (hx - rho)).max(0.0);
    let qy = (y.abs() - (hy - rho)).max(0.0);
    x.abs() <= hx && y.abs() <= hy && qx * qx + qy * qy <= rho * rho
}

/// Whether object-frame point p is inside the glass (outer solid minus the cavity).
fn in_solid(o: &ObjectAnnotation, p: [f64; 3]) -> bool {
    let s = &o.shape;
    if p[2] < 0.0 || p[2] > s.height_m {
        return false;
    }
    let Some(outer) = section_at(&s.outer, p[2]) else {
        return false;
    };
    if !in_rounded_rect(p[0], p[1], outer) {
        return false;
    }
    match section_at(&s.inner, p[2]) {
        Some(inner) => !in_rounded_rect(p[0], p[1], inner),
        None => true, // below the inner floor: the base
    }
}

/// First entry of the camera ray `dir` (camera frame, from the origin) into any
/// container: march in 0.2 mm steps, then bisect. Returns (distance along dir, id).
fn cast_objects(ann: &SceneAnnotation, dir: [f64; 3]) -> Option<(f64, u8)> {
    let mut best: Option<(f64, u8)> = None;
    for o in &ann.objects {
        let obj_from_cam = invert(&o.camera_from_object);
        let c = o.camera_from_object.translation;
        let reach = o.shape.height_m
            + o.shape
                .outer
                .iter()
                .map(|s| s.half_x_m.hypot(s.half_y_m))
                .fold(0.0, f64::max);
        // Parameter range where the ray passes within `reach` of the object origin.
        let tc = dot(c, dir);
        let d2 = dot(c, c) - tc * tc;
        if d2 > reach * reach {
            continue;
        }
        let half = (reach * reach - d2).sqrt();
        let (t0, t1) = ((tc - half).max(0.0), tc + half);
        let at = |t: f64| apply(&obj_from_cam, dir.map(|v| v * t));
        let step = 2e-4;
        let mut t = t0;
        while t < t1 && best.is_none_or(|b| t < b.0) {
            if in_solid(o, at(t)) {
                let (mut lo, mut hi) = (t - step, t);
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    if in_solid(o, at(mid)) {
                        hi = mid
                    } else {
                        lo = mid
                    }
                }
                best = Some((hi, o.instance_id));
                break;
            }
            t += step;
        }
    }
    best
}

#[test]
fn test_gt_depth_equals_independent_raycast_of_the_opaque_twin() {
    let cfg = small_config(160, 90);
    let (mut agree, mut total, mut obj_px, mut obj_agree) = (0usize, 0usize, 0usize, 0usize);
    for i in 0..3 {
        let s = generate_scene(&cfg, 21, i).sample;
        let ann = &s.annotation;
        let k = ann.intrinsics;
        let table = ann.table_plane_camera;
        let table_from_cam = &ann.table_from_camera.matrix;
        for y in (0..90).step_by(2) {
            for x in (0..160).step_by(2) {
                let r = k.ray(x as f64, y as f64);
                // Table top: analytic plane, within its extent.
                let denom = dot(table.normal, r);
                let mut want: Option<(f64, u8)> = None;
                if denom.abs() > 1e-12 {
                    let t = dot(table.normal, table.point_m) / denom;
                    let p = apply(table_from_cam, r.map(|v| v * t));
                    let [hx, hy] = ann.table_half_extent_m;
                    if t > 0.0 && p[0].abs() <= hx && p[1].abs() <= hy {
                        want = Some((t, 0));
                    }
                }
                if let Some(h) = cast_objects(ann, r).filter(|h| want.is_none_or(|w| h.0 < w.0)) {
                    want = Some(h);
                }
                let Some((t, id)) = want else { continue };
                // r has unit z, so the ray parameter is the depth.
                total += 1;
                obj_px += (id > 0) as usize;
                let got = s.gt_depth.get(y, x) as f64;
                if (got - t).abs() < 1e-3 && s.instances.get(y, x) == id {
                    agree += 1;
                    obj_agree += (id > 0) as usize;
                }
            }
        }
    }
    assert!(obj_px > 100, "too few container pixels sampled: {obj_px}");
    let frac = agree as f64 / total as f64;
    eprintln!(
        "independent ray cast: {agree}/{total} sampled pixels agree ({obj_px} on containers)"
    );
    // Disagreement allowed only at facet-thin silhouettes (inscribed 64-gon vs circle).
    assert!(frac > 0.99, "{agree}/{total} pixels agree within 1 mm");
    let obj_frac = obj_agree as f64 / obj_px as f64;
    assert!(
        obj_frac > 0.98,
        "{obj_agree}/{obj_px} container pixels agree within 1 mm"
    );
}

#[test]
fn test_contact_edges_touch_the_table_plane() {
    let cfg = small_config(320, 180);
    let mut n_contact = 0;
    for i in 0..4 {
        let s = generate_scene(&cfg, 3, i).sample;
        let k = s.intrinsics;
        let plane = s.annotation.table_plane_camera;
        for y in 0..180 {
            for x in 0..320 {
                if s.boundary.get(y, x) != Boundary::Contact as u8 {
                    continue;
                }
                n_contact += 1;
                let p = k.unproject(x as f64, y as f64, s.gt_depth.get(y, x) as f64);
                let d = dot(
                    plane.normal,
                    [
                        p[0] - plane.point_m[0],
                        p[1] - plane.point_m[1],
                        p[2] - plane.point_m[2],
                    ],
                );
                assert!(
                    d.abs() <= cfg.labels.contact_tolerance_m + 1e-4,
                    "scene {i} ({y},{x}): contact pixel {d} m from the table"
                );
            }
        }
    }
    assert!(
        n_contact > 20,
        "only {n_contact} contact pixels in 4 scenes"
    );
}

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn test_same_seed_gives_byte_identical_files() {
    let cfg = small_config(96, 54);
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    generate_dataset(a.path(), &cfg, 42, 5, &|| {}).unwrap();
    generate_dataset(b.path(), &cfg, 42, 5, &|| {}).unwrap();
    generate_dataset(c.path(), &cfg, 43, 5, &|| {}).unwrap();
    let (fa, fb, fc) = (files_of(a.path()), files_of(b.path()), files_of(c.path()));
    assert_eq!(fa.len(), 1 + 5 * 9, "manifest + 9 files per scene");
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(x.0, y.0);
        assert!(
            x.1 == y.1,
            "{} differs between two runs with the same seed",
            x.0
        );
    }
    let rgb = |f: &[(String, Vec<u8>)]| {
        f.iter()
            .find(|x| x.0.ends_with("000000/rgb.png"))
            .unwrap()
            .1
            .clone()
    };
    assert_ne!(rgb(&fa), rgb(&fc), "another seed gives another scene");
}

/// Issue #14: 4 shards, generated in any order into one folder and merged, are
/// byte-identical to one run; until merged, or with a shard missing or from another run,
/// the folder is refused by name.
#[test]
fn test_four_shards_merged_equal_one_run() {
    use a4t_io::dataset::{Dataset, Shard, merge_shards};
    let cfg = small_config(96, 54);
    let (one, sharded) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    generate_dataset(one.path(), &cfg, 42, 7, &|| {}).unwrap();
    for k in [2, 0, 3] {
        generate_shard(
            sharded.path(),
            &cfg,
            42,
            7,
            Shard { index: k, count: 4 },
            &|| {},
        )
        .unwrap();
    }
    let e = Dataset::open(sharded.path()).unwrap_err().to_string();
    assert!(e.contains("not merged"), "{e}");
    let e = merge_shards(sharded.path()).unwrap_err().to_string();
    assert!(e.contains("shard 1/4 has not been written"), "{e}");
    // A shard of another run (another seed) is not merged with these.
    let other = tempfile::tempdir().unwrap();
    generate_shard(
        other.path(),
        &cfg,
        43,
        7,
        Shard { index: 1, count: 4 },
        &|| {},
    )
    .unwrap();
    let stray = other.path().join("shards/0001-of-0004.json");
    std::fs::copy(&stray, sharded.path().join("shards/0001-of-0004.json")).unwrap();
    let e = merge_shards(sharded.path()).unwrap_err().to_string();
    assert!(e.contains("not of the same run"), "{e}");
    generate_shard(
        sharded.path(),
        &cfg,
        42,
        7,
        Shard { index: 1, count: 4 },
        &|| {},
    )
    .unwrap();
    let manifest = merge_shards(sharded.path()).unwrap();
    assert_eq!(manifest.scene_count, 7);
    assert_eq!(files_of(one.path()), files_of(sharded.path()));
    assert_eq!(
        Shard::parse("3/16"),
        Ok(Shard {
            index: 3,
            count: 16
        })
    );
    for bad in ["4/4", "1", "a/2", "0/0"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
}

/// Issue #13 item 6: a run into an existing dataset removes its manifest before writing, so
/// a run killed half-way leaves a folder that readers refuse, not an old manifest over new
/// scenes.
#[test]
fn test_a_rerun_removes_the_old_manifest_first() {
    use a4t_io::dataset::Dataset;
    let cfg = small_config(96, 54);
    let dir = tempfile::tempdir().unwrap();
    generate_dataset(dir.path(), &cfg, 1, 3, &|| {}).unwrap();
    assert!(Dataset::open(dir.path()).is_ok());
    // A rerun killed while it writes scenes has done this as its first write.
    a4t_io::dataset::remove_manifest(dir.path()).unwrap();
    let e = Dataset::open(dir.path()).unwrap_err().to_string();
    assert!(e.contains("incomplete"), "{e}");
    // A smaller rerun leaves only its own scenes (scene 2 of the first run goes).
    generate_dataset(dir.path(), &cfg, 1, 2, &|| {}).unwrap();
    assert!(!dir.path().join("scenes/000002").exists());
    assert!(dir.path().join("scenes/000001").exists());
    // A killed writer's temporary file in a scene folder is removed by the next run.
    let stray = dir.path().join("scenes/000001/.rgb.png.tmp4242");
    std::fs::write(&stray, b"half a png").unwrap();
    generate_dataset(dir.path(), &cfg, 1, 3, &|| {}).unwrap();
    assert!(!stray.exists());
    // generate_shard removes it itself: a shard run leaves no manifest behind.
    generate_dataset(dir.path(), &cfg, 1, 3, &|| {}).unwrap();
    generate_shard(
        dir.path(),
        &cfg,
        2,
        3,
        a4t_io::dataset::Shard { index: 0, count: 2 },
        &|| {},
    )
    .unwrap();
    assert!(!dir.path().join("manifest.json").exists());
}

#[test]
fn test_dataset_reader_returns_what_was_generated() {
    let cfg = small_config(96, 54);
    let dir = tempfile::tempdir().unwrap();
    generate_dataset(dir.path(), &cfg, 7, 10, &|| {}).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    assert_eq!(ds.len(), 10);
    let (tr, va, te) = (
        ds.ids(Split::Train),
        ds.ids(Split::Val),
        ds.ids(Split::Test),
    );
    assert_eq!((tr.len(), va.len(), te.len()), (7, 2, 1));
    let m = ds.manifest();
    assert_eq!(m.seed, 7);
    assert_eq!(m.config, serde_json::to_value(&cfg).unwrap());
    let s = ds.load(SceneId(3)).unwrap();
    let g = generate_scene(&cfg, 7, 3).sample;
    assert_eq!(s.rgb, g.rgb);
    assert_eq!(s.instances, g.instances);
    assert_eq!(s.affordance, g.affordance);
    assert_eq!(s.boundary, g.boundary);
    assert_eq!(s.gt_depth, g.gt_depth);
    assert_eq!(s.normals, g.normals);
    for (a, b) in s.raw_depth.as_slice().iter().zip(g.raw_depth.as_slice()) {
        assert!((a - b).abs() <= 0.5 / 4000.0 + 1e-6, "raw depth {a} vs {b}");
    }
    assert_eq!(s.annotation.objects.len(), g.annotation.objects.len());
    assert_eq!(s.annotation.scene_id, SceneId(3));
    // A corrupt file is reported by name.
    let p = ds.scene_dir(SceneId(3)).join("boundary.png");
    std::fs::write(&p, b"not a png").unwrap();
    let e = ds.load(SceneId(3)).unwrap_err().to_string();
    assert!(e.contains("boundary.png"), "{e}");
}

#[test]
fn test_bad_configuration_is_reported_with_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("exp.toml");
    std::fs::write(&p, "version = 1\n[sensor]\nbaseline = 0.05\n").unwrap();
    let e = SynthConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("exp.toml") && e.contains("baseline"), "{e}");
    std::fs::write(&p, "[image]\nwidth = 0\n").unwrap();
    let e = SynthConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("exp.toml") && e.contains("image.width"), "{e}");
    std::fs::write(&p, "version = 2\n").unwrap();
    let e = SynthConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("version"), "{e}");
    std::fs::write(&p, "[scene]\nkinds = [\"teapot\"]\n").unwrap();
    let e = SynthConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("exp.toml") && e.contains("teapot"), "{e}");
    let e = SynthConfig::load(&dir.path().join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.toml"), "{e}");
    let e = generate_dataset(dir.path(), &SynthConfig::default(), 0, 0, &|| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("scenes"), "{e}");
}

#[test]
fn test_shipped_config_holds_the_defaults() {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/synth.toml");
    assert_eq!(
        SynthConfig::load(Path::new(p)).unwrap(),
        SynthConfig::default()
    );
    // Every key is written out (none is left to its default), so the file documents all.
    let written: toml::Value = toml::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    assert_eq!(
        written,
        toml::Value::try_from(SynthConfig::default()).unwrap()
    );
}

/// Issue #16: a `[lights]` key read from a file changes the rendered image and nothing of
/// the geometry (the ranges are drawn in the same order whatever their values).
#[test]
fn test_a_lights_key_changes_the_image_not_the_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bright.toml");
    std::fs::write(
        &p,
        "[image]\nwidth = 96\nheight = 54\n[lights]\nintensity = [3.0, 3.5]\n",
    )
    .unwrap();
    let bright = SynthConfig::load(&p).unwrap();
    assert_eq!(bright.lights.intensity, [3.0, 3.5]);
    let a = generate_scene(&small_config(96, 54), 5, 1).sample;
    let b = generate_scene(&bright, 5, 1).sample;
    assert_ne!(a.rgb.as_slice(), b.rgb.as_slice());
    assert_eq!(a.gt_depth.as_slice(), b.gt_depth.as_slice());
    assert_eq!(a.instances.as_slice(), b.instances.as_slice());
    assert_eq!(
        a.annotation.camera_from_table,
        b.annotation.camera_from_table
    );
    for (la, lb) in a.annotation.lights.iter().zip(&b.annotation.lights) {
        assert_eq!(la.position_table_m, lb.position_table_m);
        assert_ne!(la.intensity, lb.intensity);
    }
}

#[test]
fn test_a_config_based_on_the_shipped_one_changes_only_its_own_keys() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/synth.toml");
    let dir = tempfile::tempdir().unwrap();
    let own = dir.path().join("small.toml");
    let base = shipped.canonicalize().unwrap();
    std::fs::write(
        &own,
        format!(
            "base = {:?}\n[image]\nwidth = 320\nheight = 180\n",
            base.display()
        ),
    )
    .unwrap();
    let mut expected = SynthConfig::default();
    (expected.image.width, expected.image.height) = (320, 180);
    assert_eq!(SynthConfig::load(&own).unwrap(), expected);
}

#[test]
fn test_sensor_statistics_are_in_the_real_d435_ranges() {
    // DESIGN.md: 22–75 % missing, most of the rest too deep, ≈ 0 % too shallow; the
    // generator's per-scene spread should cover that, and its mean should sit inside.
    let cfg = small_config(320, 180);
    let stats: Vec<_> = (0..8)
        .map(|i| {
            let s = generate_scene(&cfg, 9, i).sample;
            let mask: Vec<bool> = s.instances.as_slice().iter().map(|&v| v > 0).collect();
            sensor_stats(&s.raw_depth, &s.gt_depth, &mask)
        })
        .collect();
    let mean = |f: &dyn Fn(&a4t_synth::stats::SensorStats) -> f64| {
        stats.iter().map(f).sum::<f64>() / stats.len() as f64
    };
    let missing = mean(&|s| s.missing);
    let deep = mean(&|s| s.too_deep);
    let shallow = mean(&|s| s.too_shallow);
    assert!((0.22..=0.75).contains(&missing), "mean missing {missing}");
    assert!((0.16..=0.6).contains(&deep), "mean too deep {deep}");
    assert!(shallow < 0.03, "mean too shallow {shallow}");
    let ratio = mean(&|s| s.edge_missing / s.interior_missing.max(1e-9));
    assert!(
        (0.3..=0.8).contains(&ratio),
        "edge/interior missing {ratio}"
    );
}

/// Issue #13 item 8: a label map holding a class that does not exist (affordance 200) was
/// read without a word; now the reader names the file, the label and the pixel.
#[test]
fn test_labels_out_of_range_are_refused_by_the_reader() {
    use a4t_io::dataset::{Dataset, SceneId};
    let cfg = small_config(96, 54);
    let dir = tempfile::tempdir().unwrap();
    generate_dataset(dir.path(), &cfg, 3, 1, &|| {}).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let scene = ds.load(SceneId(0)).unwrap();
    let path = ds.scene_dir(SceneId(0)).join("affordance.png");
    let mut bad = scene.affordance.clone();
    bad.as_mut_slice()[96 * 2 + 5] = 200;
    a4t_io::png::write_labels(&path, &bad).unwrap();
    let e = ds.load(SceneId(0)).unwrap_err().to_string();
    assert!(
        e.contains("affordance.png") && e.contains("label 200") && e.contains("(y=2, x=5)"),
        "{e}"
    );
}

/// Issue #13: seeded mutants of the shipped generator config (bit flips, huge numbers,
/// truncations) load or fail with an error naming the file; none panics.
#[test]
fn test_mutated_synth_configs_give_errors_not_panics() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/synth.toml");
    let original = std::fs::read(&shipped).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synth.toml");
    let mut state = 0xA4A4_5EED_0000_0003u64;
    let mut next = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_F491_4F6C_DD1D) as usize
    };
    let mut refused = 0;
    for m in 0..300 {
        let mut b = original.clone();
        match m % 4 {
            3 => b.truncate(next() % b.len()),
            2 => {
                let at = next() % b.len();
                for x in b.iter_mut().skip(at).take(1 + next() % 6) {
                    *x = b'9';
                }
            }
            _ => {
                let at = next() % b.len();
                b[at] ^= 1 << (next() % 8);
            }
        }
        std::fs::write(&path, &b).unwrap();
        match std::panic::catch_unwind(|| SynthConfig::load(&path)) {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => {
                refused += 1;
                assert!(e.to_string().contains("synth.toml"), "mutant {m}: {e}");
            }
            Err(_) => panic!("mutant {m} of configs/synth.toml panicked"),
        }
    }
    assert!(refused > 0);
}
