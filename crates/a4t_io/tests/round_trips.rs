//! Every format written by a4t reads back to what was written: exactly, except 16-bit
//! depth PNGs, whose error is at most half a unit (0.5 / scale metres) inside the range.

use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, NormalMap, PointCloud, Pose, RgbImage};
use a4t_io::{exr, intrinsics, npy, ply, png, pose};

/// A small deterministic generator (Knuth's MMIX LCG) so the tests need no RNG crate.
struct Lcg(u64);
impl Lcg {
    fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

const SIZE: ImageSize = ImageSize::new(53, 31);

#[test]
fn test_depth_png_quantisation_error_is_at_most_half_a_unit() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Lcg(7);
    for scale in [1000.0, 4000.0, 5000.0] {
        let max_m = 65535.0 / scale;
        let d = DepthMap::from_fn(SIZE, |y, x| {
            [match (y + x) % 13 {
                0 => 0.0,
                1 => f32::NAN,
                _ => (0.05 + rng.next_f64() * (max_m - 0.1)) as f32,
            }]
        });
        let p = dir.path().join(format!("d{scale}.png"));
        png::write_depth_u16(&p, &d, scale).unwrap();
        let back = png::read_depth_u16(&p, scale).unwrap();
        assert_eq!(back.size(), SIZE);
        let mut worst = 0.0f64;
        for (a, b) in d.as_slice().iter().zip(back.as_slice()) {
            if a.is_finite() && *a > 0.0 {
                worst = worst.max((*a as f64 - *b as f64).abs());
            } else {
                assert_eq!(*b, 0.0, "missing depth must read back as 0");
            }
        }
        // Half a unit, plus f32 rounding of values up to 65.5 m.
        assert!(
            worst <= 0.5 / scale + 4e-6 * max_m,
            "scale {scale}: {worst}"
        );
        assert!(
            worst > 0.1 / scale,
            "scale {scale}: suspiciously exact ({worst})"
        );
    }
}

#[test]
fn test_depth_png_clips_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("clip.png");
    let d = DepthMap::try_new(ImageSize::new(3, 1), vec![20.0, -1.0, 1.0]).unwrap();
    png::write_depth_u16(&p, &d, 4000.0).unwrap();
    assert_eq!(png::read_u16(&p).unwrap().as_slice(), &[65535, 0, 4000]);
}

#[test]
fn test_label_and_rgb_png_exact() {
    let dir = tempfile::tempdir().unwrap();
    let labels = LabelMap::from_fn(SIZE, |y, x| [((y * 7 + x * 3) % 256) as u8]);
    let rgb = RgbImage::from_fn(SIZE, |y, x| {
        [(y * 8) as u8, (x * 4) as u8, ((x ^ y) * 5) as u8]
    });
    png::write_labels(&dir.path().join("l.png"), &labels).unwrap();
    png::write_rgb(&dir.path().join("c.png"), &rgb).unwrap();
    assert_eq!(png::read_labels(&dir.path().join("l.png")).unwrap(), labels);
    assert_eq!(png::read_rgb(&dir.path().join("c.png")).unwrap(), rgb);
}

#[test]
fn test_exr_depth_and_normals_exact_and_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Lcg(11);
    let d = DepthMap::from_fn(SIZE, |_, _| [(rng.next_f64() * 3.0) as f32]);
    let n = NormalMap::from_fn(SIZE, |_, _| {
        let (a, b) = (rng.next_f64() * std::f64::consts::TAU, rng.next_f64() * 1.5);
        [
            (a.cos() * b.sin()) as f32,
            (a.sin() * b.sin()) as f32,
            -(b.cos() as f32),
        ]
    });
    let (pd, pn) = (dir.path().join("d.exr"), dir.path().join("n.exr"));
    exr::write_depth(&pd, &d).unwrap();
    exr::write_rgb_f32(&pn, &n).unwrap();
    assert_eq!(exr::read_depth(&pd).unwrap(), d);
    assert_eq!(exr::read_rgb_f32(&pn).unwrap(), n);
    // Same input, same bytes.
    let bytes = std::fs::read(&pn).unwrap();
    exr::write_rgb_f32(&pn, &n).unwrap();
    assert_eq!(std::fs::read(&pn).unwrap(), bytes);
    // Through ClearGrasp's convention and back (what a ClearGrasp-format export does).
    let cg = a4t_core::normals::map_to_cleargrasp(&n);
    exr::write_rgb_f32(&pn, &cg).unwrap();
    let back = a4t_core::normals::map_from_cleargrasp(&exr::read_rgb_f32(&pn).unwrap());
    assert_eq!(back, n);
}

#[test]
fn test_npy_exact() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Lcg(3);
    let a = npy::NpyArray {
        shape: vec![SIZE.height, SIZE.width, 3],
        data: (0..SIZE.area() * 3)
            .map(|_| (rng.next_f64() - 0.5) as f32)
            .collect(),
    };
    let p = dir.path().join("a.npy");
    npy::write_f32(&p, &a).unwrap();
    assert_eq!(npy::read_f32(&p).unwrap(), a);
}

#[test]
fn test_ply_exact_from_depth() {
    let dir = tempfile::tempdir().unwrap();
    let k = Intrinsics::d415_like(SIZE);
    let d = DepthMap::from_fn(SIZE, |y, x| {
        [if (x + y) % 5 == 0 {
            0.0
        } else {
            0.5 + 0.01 * x as f32
        }]
    });
    let rgb = RgbImage::from_fn(SIZE, |y, x| [y as u8, x as u8, 9]);
    let n = NormalMap::filled(SIZE, 0.0).map(|_| [0.0, 0.6, -0.8]);
    let cloud = PointCloud::from_depth(&d, &k, Some(&rgb), Some(&n));
    assert!(cloud.len() > 1000);
    let p = dir.path().join("c.ply");
    ply::write_ply(&p, &cloud).unwrap();
    assert_eq!(ply::read_ply(&p).unwrap(), cloud);
}

#[test]
fn test_intrinsics_and_poses_exact() {
    let dir = tempfile::tempdir().unwrap();
    let k = Intrinsics::try_new(
        ImageSize::new(640, 360),
        461.123456789,
        460.987654321,
        319.75,
        181.3,
    )
    .unwrap();
    let p = dir.path().join("k.json");
    intrinsics::save_intrinsics(&p, &k).unwrap();
    assert_eq!(intrinsics::load_intrinsics(&p).unwrap(), k);
    let q = dir.path().join("k-open3d.json");
    intrinsics::write_open3d_json(&q, &k).unwrap();
    assert_eq!(intrinsics::load_intrinsics(&q).unwrap(), k);

    let mut rng = Lcg(5);
    let poses: Vec<pose::NamedPose> = (0..20)
        .map(|i| {
            let v = |r: &mut Lcg| [r.next_f64() - 0.5, r.next_f64() - 0.5, r.next_f64() - 0.5];
            let (z, yh, t) = (v(&mut rng), v(&mut rng), v(&mut rng));
            pose::NamedPose {
                name: format!("grasp-{i}"),
                pose: Pose::from_axes(z, yh, t, "camera_opencv").unwrap(),
            }
        })
        .collect();
    let p = dir.path().join("poses.json");
    pose::write_poses(&p, &poses).unwrap();
    assert_eq!(pose::read_poses(&p).unwrap(), poses);
}
