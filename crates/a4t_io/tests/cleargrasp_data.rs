//! The ClearGrasp reader against facts about the files in ../shared/data (its README.md
//! and issue #2): resolution, unit normals, invalid normals exactly where the ground
//! truth is missing (NaN in frame 080, 0 in frame 123), the synthetic layout.

use a4t_io::cleargrasp::{ClearGraspDataset, Layout};
use a4t_io::exr;
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data")).join(rel)
}

fn is_file_invalid_normal(n: [f32; 3]) -> bool {
    n == [-1.0, -1.0, -1.0]
}

#[test]
fn test_real_layout_ids_intrinsics_and_sizes() {
    let ds = ClearGraspDataset::open(&data("cleargrasp-real-d435")).unwrap();
    assert_eq!(ds.layout(), Layout::Real);
    assert_eq!(ds.ids(), ["000000080", "000000123"]);
    let s = ds.load("000000080").unwrap();
    // README: D435 at 1280x720, fx = fy = 921, cx = 642, cy = 359.
    let k = s.intrinsics.unwrap();
    assert_eq!(
        (k.width, k.height, k.fx, k.fy, k.cx, k.cy),
        (1280, 720, 921.0, 921.0, 642.0, 359.0)
    );
    let size = a4t_core::ImageSize::new(1280, 720);
    assert_eq!(s.rgb.size(), size);
    assert_eq!(s.gt_depth.size(), size);
    assert_eq!(s.raw_depth.as_ref().unwrap().size(), size);
    assert_eq!(s.normals.size(), size);
    assert_eq!(s.mask.size(), size);
    assert!(s.outlines.is_none());
    assert!(s.mask.as_slice().iter().any(|v| *v > 0));
}

/// Frame 080 marks missing ground truth with non-finite values, 123 with zeros: check
/// the raw files really do, then that the reader treats both the same way.
#[test]
fn test_missing_ground_truth_matches_invalid_normals_in_both_conventions() {
    let ds = ClearGraspDataset::open(&data("cleargrasp-real-d435")).unwrap();
    for (id, missing_is_nan) in [("000000080", true), ("000000123", false)] {
        let raw_gt = exr::read_depth(&data(&format!(
            "cleargrasp-real-d435/{id}-opaque-depth-img.exr"
        )))
        .unwrap();
        let raw_n =
            exr::read_rgb_f32(&data(&format!("cleargrasp-real-d435/{id}-normals.exr"))).unwrap();
        let g = raw_gt.as_slice();
        let n_nonfinite = g.iter().filter(|v| !v.is_finite()).count();
        let n_zero = g.iter().filter(|v| **v == 0.0).count();
        if missing_is_nan {
            assert!(
                n_nonfinite > 1000 && n_zero == 0,
                "{id}: {n_nonfinite} non-finite, {n_zero} zero"
            );
        } else {
            assert!(
                n_zero > 1000 && n_nonfinite == 0,
                "{id}: {n_nonfinite} non-finite, {n_zero} zero"
            );
        }
        let s = ds.load(id).unwrap();
        let mut invalid = 0;
        for y in 0..720 {
            for x in 0..1280 {
                let file_missing = !(g[y * 1280 + x].is_finite() && g[y * 1280 + x] > 0.0);
                let file_n = raw_n.at(y, x);
                // The fact about the files.
                assert_eq!(
                    is_file_invalid_normal(file_n),
                    file_missing,
                    "{id} file at ({y},{x}): {file_n:?}"
                );
                // The reader: depth 0 and normal (0,0,0) at exactly those pixels.
                let d = s.gt_depth.get(y, x);
                let n = s.normals.at(y, x);
                assert!(d.is_finite());
                assert_eq!(d == 0.0, file_missing, "{id} depth at ({y},{x})");
                if file_missing {
                    invalid += 1;
                    assert_eq!(n, [0.0; 3], "{id} normal at ({y},{x})");
                } else {
                    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                    assert!((len - 1.0).abs() < 1e-3, "{id} |n| = {len} at ({y},{x})");
                    // ClearGrasp (x right, y up, z to camera) -> OpenCV: (x, -y, -z).
                    assert_eq!(n, [file_n[0], -file_n[1], -file_n[2]]);
                    assert_eq!(d, g[y * 1280 + x]);
                }
            }
        }
        assert!(invalid > 1000, "{id}: {invalid}");
        let raw = s.raw_depth.unwrap();
        assert!(raw.as_slice().iter().all(|v| v.is_finite() && *v >= 0.0));
    }
}

#[test]
fn test_normals_face_the_camera() {
    // OpenCV frame: a surface seen by the camera has n · (pixel ray) < 0.
    let ds = ClearGraspDataset::open(&data("cleargrasp-real-d435")).unwrap();
    let s = ds.load("000000123").unwrap();
    let k = s.intrinsics.unwrap();
    let (mut facing, mut valid) = (0usize, 0usize);
    for y in 0..s.normals.height() {
        for x in 0..s.normals.width() {
            let n = s.normals.at(y, x);
            if n == [0.0; 3] {
                continue;
            }
            valid += 1;
            let r = k.ray(x as f64, y as f64);
            if (n[0] as f64) * r[0] + (n[1] as f64) * r[1] + (n[2] as f64) * r[2] < 0.0 {
                facing += 1;
            }
        }
    }
    assert!(
        facing as f64 > 0.99 * valid as f64,
        "{facing} of {valid} face the camera"
    );
}

#[test]
fn test_synthetic_layout() {
    let ds = ClearGraspDataset::open(&data("cleargrasp-synthetic")).unwrap();
    assert_eq!(ds.layout(), Layout::Synthetic);
    assert_eq!(ds.ids(), ["000000000"]);
    let s = ds.load("000000000").unwrap();
    let size = s.rgb.size();
    assert_eq!((size.width, size.height), (1920, 1080));
    assert_eq!(s.gt_depth.size(), size);
    assert_eq!(s.normals.size(), size);
    assert_eq!(s.mask.size(), size);
    assert!(s.raw_depth.is_none());
    let o = s.outlines.as_ref().unwrap();
    assert_eq!(o.size(), size);
    let mut hist = [0usize; 256];
    for v in o.as_slice() {
        hist[*v as usize] += 1;
    }
    assert!(
        hist[3..].iter().all(|c| *c == 0),
        "outline ids outside 0..=2"
    );
    assert!(hist[1] > 0 && hist[2] > 0, "{:?}", &hist[..3]);
    assert!(
        s.gt_depth
            .as_slice()
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
    );
    for px in s.normals.as_slice().chunks_exact(3) {
        let l = (px[0] * px[0] + px[1] * px[1] + px[2] * px[2]).sqrt();
        assert!(l == 0.0 || (l - 1.0).abs() < 1e-3, "|n| = {l}");
    }
    // json-files/000000000-masks.json: x FOV 1.2112585306167603 rad, y FOV 0.7428327202796936
    // rad at 1920x1080 -> fx = 960 / tan(0.6056...) = 1386.416 = fy = 540 / tan(0.3714...)
    // (square pixels: the two FOVs agree), and ClearGrasp's own evaluation camera, fx = 185
    // at 256x144 (eval_depth_completion/config), is 1387.5 at 1920: within 0.1 %.
    let k = s.intrinsics.unwrap();
    assert_eq!((k.width, k.height), (1920, 1080));
    assert!((k.fx - 1386.416).abs() < 0.01, "{}", k.fx);
    assert!((k.fy - 1386.416).abs() < 0.01, "{}", k.fy);
    assert!((k.fx / 1387.5 - 1.0).abs() < 1e-3);
    assert_eq!((k.cx, k.cy), (959.5, 539.5));
    eprintln!(
        "synthetic: {k:?}; outlines {:?}; valid depth {:.3}",
        &hist[..3],
        s.gt_depth.valid_fraction()
    );
}
