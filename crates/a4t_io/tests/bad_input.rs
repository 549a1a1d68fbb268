//! Bad input gives an error that names the file and says what is wrong with it.

use a4t_core::{DepthMap, ImageSize, LabelMap, NormalMap, RgbImage};
use a4t_io::cleargrasp::ClearGraspDataset;
use a4t_io::{exr, intrinsics, ply, png};
use std::path::Path;

const SIZE: ImageSize = ImageSize::new(8, 6);
const ID: &str = "000000001";

/// A tiny real-layout ClearGrasp folder (the RGB is PNG content under the .jpg name:
/// the reader goes by content, as ClearGrasp's PIL loader does).
fn make_real_folder(dir: &Path) {
    png::write_rgb(
        &dir.join(format!("{ID}-transparent-rgb-img.jpg")),
        &RgbImage::filled(SIZE, 90),
    )
    .unwrap();
    exr::write_depth(
        &dir.join(format!("{ID}-transparent-depth-img.exr")),
        &DepthMap::filled(SIZE, 0.6),
    )
    .unwrap();
    exr::write_depth(
        &dir.join(format!("{ID}-opaque-depth-img.exr")),
        &DepthMap::filled(SIZE, 0.55),
    )
    .unwrap();
    let n = NormalMap::filled(SIZE, 0.0).map(|_| [0.0, 0.0, 1.0]);
    exr::write_rgb_f32(&dir.join(format!("{ID}-normals.exr")), &n).unwrap();
    png::write_labels(
        &dir.join(format!("{ID}-mask.png")),
        &LabelMap::filled(SIZE, 255),
    )
    .unwrap();
    std::fs::write(
        dir.join("camera_intrinsics.yaml"),
        "xres: 8\nyres: 6\nfx: 6\nfy: 6\ncx: 3.5\ncy: 2.5\n",
    )
    .unwrap();
}

fn load_err(dir: &Path) -> String {
    let ds = ClearGraspDataset::open(dir).unwrap();
    ds.load(ID).unwrap_err().to_string()
}

fn assert_mentions(e: &str, parts: &[&str]) {
    for p in parts {
        assert!(e.contains(p), "error {e:?} should mention {p:?}");
    }
}

#[test]
fn test_fixture_folder_loads() {
    // The base case of every test below is valid, so each failure is due to its one change.
    let dir = tempfile::tempdir().unwrap();
    make_real_folder(dir.path());
    let s = ClearGraspDataset::open(dir.path())
        .unwrap()
        .load(ID)
        .unwrap();
    assert_eq!(s.normals.at(0, 0), [0.0, -0.0, -1.0]);
    assert_eq!(s.gt_depth.get(5, 7), 0.55);
}

#[test]
fn test_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    make_real_folder(dir.path());
    std::fs::remove_file(dir.path().join(format!("{ID}-normals.exr"))).unwrap();
    assert_mentions(
        &load_err(dir.path()),
        &[&format!("{ID}-normals.exr"), "No such file"],
    );
    let ds = ClearGraspDataset::open(dir.path()).unwrap();
    let e = ds.load("000000999").unwrap_err().to_string();
    assert_mentions(&e, &["000000999-transparent-rgb-img.jpg", "No such file"]);
}

#[test]
fn test_not_a_cleargrasp_folder() {
    let dir = tempfile::tempdir().unwrap();
    let e = ClearGraspDataset::open(dir.path()).unwrap_err().to_string();
    assert_mentions(
        &e,
        &[&dir.path().display().to_string(), "not a ClearGrasp folder"],
    );
}

#[test]
fn test_wrong_size_between_images_names_the_odd_file() {
    let dir = tempfile::tempdir().unwrap();
    make_real_folder(dir.path());
    png::write_labels(
        &dir.path().join(format!("{ID}-mask.png")),
        &LabelMap::filled(ImageSize::new(8, 5), 1),
    )
    .unwrap();
    assert_mentions(
        &load_err(dir.path()),
        &[&format!("{ID}-mask.png"), "size mismatch", "8x5", "8x6"],
    );

    make_real_folder(dir.path());
    exr::write_depth(
        &dir.path().join(format!("{ID}-opaque-depth-img.exr")),
        &DepthMap::filled(ImageSize::new(9, 6), 1.0),
    )
    .unwrap();
    assert_mentions(
        &load_err(dir.path()),
        &[
            &format!("{ID}-opaque-depth-img.exr"),
            "size mismatch",
            "9x6",
        ],
    );

    make_real_folder(dir.path());
    std::fs::write(
        dir.path().join("camera_intrinsics.yaml"),
        "xres: 16\nyres: 12\nfx: 6\nfy: 6\ncx: 3.5\ncy: 2.5\n",
    )
    .unwrap();
    assert_mentions(
        &load_err(dir.path()),
        &["camera_intrinsics.yaml", "16x12", "8x6"],
    );
}

#[test]
fn test_corrupt_png() {
    let dir = tempfile::tempdir().unwrap();
    make_real_folder(dir.path());
    let mask = dir.path().join(format!("{ID}-mask.png"));
    std::fs::write(&mask, b"\x89PNG\r\n\x1a\nthis is not a png body").unwrap();
    assert_mentions(
        &load_err(dir.path()),
        &[&format!("{ID}-mask.png"), "cannot decode"],
    );
    // Truncated: a valid PNG cut in half.
    png::write_labels(&mask, &LabelMap::from_fn(SIZE, |y, x| [(y * 8 + x) as u8])).unwrap();
    let bytes = std::fs::read(&mask).unwrap();
    std::fs::write(&mask, &bytes[..bytes.len() / 2]).unwrap();
    assert_mentions(
        &png::read_labels(&mask).unwrap_err().to_string(),
        &[&format!("{ID}-mask.png"), "cannot decode"],
    );
}

#[test]
fn test_corrupt_and_truncated_exr() {
    let dir = tempfile::tempdir().unwrap();
    make_real_folder(dir.path());
    let gt = dir.path().join(format!("{ID}-opaque-depth-img.exr"));
    std::fs::write(&gt, b"v/1\x01garbage garbage garbage").unwrap();
    assert_mentions(
        &load_err(dir.path()),
        &[
            &format!("{ID}-opaque-depth-img.exr"),
            "cannot decode",
            "OpenEXR",
        ],
    );
    // Truncated: a valid, larger file cut short, inside the pixel data.
    let p = dir.path().join("big.exr");
    let d = DepthMap::from_fn(ImageSize::new(64, 64), |y, x| [(y * 64 + x) as f32 * 1e-3]);
    exr::write_depth(&p, &d).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    for cut in [bytes.len() - 10, bytes.len() / 2, 40] {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        assert_mentions(
            &exr::read_depth(&p).unwrap_err().to_string(),
            &["big.exr", "cannot decode"],
        );
    }
}

#[test]
fn test_exr_without_the_expected_channels() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("depth-as-normals.exr");
    exr::write_depth(&p, &DepthMap::filled(SIZE, 1.0)).unwrap();
    assert_mentions(
        &exr::read_rgb_f32(&p).unwrap_err().to_string(),
        &["depth-as-normals.exr", "missing channel R", "[Y]"],
    );
}

#[test]
fn test_eight_bit_png_where_sixteen_bit_depth_is_expected() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("depth.png");
    png::write_labels(&p, &LabelMap::filled(SIZE, 7)).unwrap();
    assert_mentions(
        &png::read_depth_u16(&p, 1000.0).unwrap_err().to_string(),
        &["depth.png", "16-bit", "L8"],
    );
    // And the other way round: a 16-bit PNG given as labels.
    png::write_depth_u16(&p, &DepthMap::filled(SIZE, 1.0), 1000.0).unwrap();
    assert_mentions(
        &png::read_labels(&p).unwrap_err().to_string(),
        &["depth.png", "8-bit", "L16"],
    );
}

#[test]
fn test_non_finite_values_where_not_allowed() {
    let dir = tempfile::tempdir().unwrap();
    // Intrinsics: "nan" parses as a float, validation must refuse it.
    let p = dir.path().join("camera_intrinsics.yaml");
    std::fs::write(&p, "xres: 8\nyres: 6\nfx: nan\nfy: 6\ncx: 3.5\ncy: 2.5\n").unwrap();
    assert_mentions(
        &intrinsics::load_intrinsics(&p).unwrap_err().to_string(),
        &["camera_intrinsics.yaml", "fx", "finite"],
    );
    std::fs::write(&p, "xres: 8\nyres: 6\nfx: 6\nfy: 6\ncx: inf\ncy: 2.5\n").unwrap();
    assert_mentions(
        &intrinsics::load_intrinsics(&p).unwrap_err().to_string(),
        &["cx", "finite"],
    );
    // A point cloud with a NaN coordinate, in a file.
    let p = dir.path().join("nan.ply");
    std::fs::write(&p, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 1\n0 nan 1\n").unwrap();
    assert_mentions(
        &ply::read_ply(&p).unwrap_err().to_string(),
        &["nan.ply", "vertex 1", "non-finite"],
    );
    // Non-finite depth is allowed in ClearGrasp files but never escapes the reader.
    let dir2 = tempfile::tempdir().unwrap();
    make_real_folder(dir2.path());
    let d = DepthMap::from_fn(SIZE, |y, _| {
        [[f32::NAN, f32::INFINITY, -f32::INFINITY, -1.0, 0.0, 0.7][y]]
    });
    exr::write_depth(
        &dir2.path().join(format!("{ID}-transparent-depth-img.exr")),
        &d,
    )
    .unwrap();
    let s = ClearGraspDataset::open(dir2.path())
        .unwrap()
        .load(ID)
        .unwrap();
    let raw = s.raw_depth.unwrap();
    for y in 0..6 {
        assert_eq!(raw.get(y, 3), if y == 5 { 0.7 } else { 0.0 }, "row {y}");
    }
}

#[test]
fn test_outline_ids_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path();
    for sub in [
        "rgb-imgs",
        "depth-imgs-rectified",
        "camera-normals",
        "outlines",
        "segmentation-masks",
    ] {
        std::fs::create_dir(r.join(sub)).unwrap();
    }
    png::write_rgb(
        &r.join("rgb-imgs/000000000-rgb.jpg"),
        &RgbImage::filled(SIZE, 1),
    )
    .unwrap();
    exr::write_depth(
        &r.join("depth-imgs-rectified/000000000-depth-rectified.exr"),
        &DepthMap::filled(SIZE, 1.0),
    )
    .unwrap();
    exr::write_rgb_f32(
        &r.join("camera-normals/000000000-cameraNormals.exr"),
        &NormalMap::filled(SIZE, 0.0).map(|_| [0.0, 0.0, 1.0]),
    )
    .unwrap();
    png::write_labels(
        &r.join("segmentation-masks/000000000-segmentation-mask.png"),
        &LabelMap::filled(SIZE, 0),
    )
    .unwrap();
    let outlines = LabelMap::from_fn(SIZE, |y, x| [if (y, x) == (3, 4) { 7 } else { 1 }]);
    png::write_labels(
        &r.join("outlines/000000000-outlineSegmentation.png"),
        &outlines,
    )
    .unwrap();
    let ds = ClearGraspDataset::open(r).unwrap();
    let e = ds.load("000000000").unwrap_err().to_string();
    assert_mentions(&e, &["000000000-outlineSegmentation.png", "outline id 7"]);
    // With valid outlines it loads, and without json-files/ the intrinsics are unknown
    // unless given.
    png::write_labels(
        &r.join("outlines/000000000-outlineSegmentation.png"),
        &LabelMap::filled(SIZE, 2),
    )
    .unwrap();
    assert!(ds.load("000000000").unwrap().intrinsics.is_none());
    let k = a4t_core::Intrinsics::try_new(ImageSize::new(16, 12), 10.0, 10.0, 8.0, 6.0).unwrap();
    let s = ds.clone().with_intrinsics(k).load("000000000").unwrap();
    assert_eq!(s.intrinsics.unwrap().fx, 5.0);
}

/// A file of a few hundred bytes whose header claims 100000 x 100000 pixels: the decoder
/// would allocate 40 GB and abort the process (issue: every EXR reader did); it must be
/// refused from the header, naming the claim and the limit.
#[test]
fn test_exr_claiming_a_huge_data_window_is_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bomb.exr");
    exr::write_depth(&p, &DepthMap::filled(ImageSize::new(2, 2), 0.5)).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    // The dataWindow attribute: name, type "box2i", size 16, then xMin yMin xMax yMax.
    let key = b"dataWindow\0box2i\0";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("dataWindow attribute")
        + key.len()
        + 4;
    for (k, v) in [0i32, 0, 99_999, 99_999].iter().enumerate() {
        bytes[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
    assert!(bytes.len() < 1000, "{} bytes", bytes.len());
    std::fs::write(&p, &bytes).unwrap();
    for e in [
        exr::read_depth(&p).unwrap_err().to_string(),
        exr::read_rgb_f32(&p).unwrap_err().to_string(),
    ] {
        assert_mentions(&e, &["bomb.exr", "100000x100000", "8192x8192"]);
    }
}

/// Issue: outputs were renamed over the given path, so a symlink became a regular file and a
/// device given as output was replaced. The rule (`a4t_io::atomic`): write through
/// symlinks, refuse anything that is not a regular file.
#[cfg(unix)]
#[test]
fn test_outputs_write_through_symlinks_and_refuse_special_files() {
    use a4t_io::atomic::write_bytes;
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("real").join("target.json");
    std::fs::create_dir_all(target.parent().unwrap()).unwrap();
    std::fs::write(&target, b"old").unwrap();
    let link = dir.path().join("out.json");
    std::os::unix::fs::symlink("real/target.json", &link).unwrap();
    write_bytes(&link, b"new").unwrap();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read(&target).unwrap(), b"new");
    // A dangling link creates its target.
    let dangling = dir.path().join("dangling.json");
    std::os::unix::fs::symlink("made.json", &dangling).unwrap();
    write_bytes(&dangling, b"made").unwrap();
    assert_eq!(
        std::fs::read(dir.path().join("made.json")).unwrap(),
        b"made"
    );
    // A directory and a socket are refused and left alone.
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let sock = dir.path().join("sock");
    let _listener = std::os::unix::net::UnixListener::bind(&sock).unwrap();
    for p in [&sub, &sock] {
        let e = write_bytes(p, b"x").unwrap_err().to_string();
        assert_mentions(&e, &[&p.display().to_string(), "not a regular file"]);
    }
    assert!(sub.is_dir());
    assert!(!std::fs::symlink_metadata(&sock).unwrap().is_file());
    // Nothing temporary is left behind.
    let stray: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}
