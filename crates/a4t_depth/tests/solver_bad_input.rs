//! The solver on small synthetic scenes with a known answer, and on bad input (issue #3,
//! section 7): each gets a clear error or the documented fallback; outputs are never NaN.

use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, LabelMap, NormalMap};
use a4t_depth::DepthError;
use a4t_depth::solver::dropin::Depth2DepthArgs;
use a4t_depth::solver::{
    CompletionInput, CompletionParams, PoorlyAnchoredPolicy, SolveStrategy, complete_depth,
};

const W: usize = 40;
const H: usize = 30;

fn size() -> ImageSize {
    ImageSize::new(W, H)
}

fn camera() -> Intrinsics {
    Intrinsics::try_new(size(), 50.0, 50.0, 19.5, 14.5).unwrap()
}

/// A tilted plane through (0, 0, 1) with unit normal `n` (OpenCV frame, facing the
/// camera): the analytic depth of every pixel, D = (n·P0) / (n·r).
fn plane() -> ([f32; 3], DepthMap) {
    let n = {
        let v = [0.2f64, -0.3, -1.0];
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let k = camera();
    let depth = DepthMap::from_fn(size(), |y, x| {
        let r = k.ray(x as f64, y as f64);
        [(n[2] / (n[0] * r[0] + n[1] * r[1] + n[2] * r[2])) as f32]
    });
    ([n[0] as f32, n[1] as f32, n[2] as f32], depth)
}

fn hole(y0: usize, y1: usize, x0: usize, x1: usize) -> LabelMap {
    LabelMap::from_fn(size(), |y, x| {
        [((y0..y1).contains(&y) && (x0..x1).contains(&x)) as u8]
    })
}

fn with_hole(depth: &DepthMap, mask: &LabelMap) -> DepthMap {
    DepthMap::from_fn(size(), |y, x| {
        [if mask.get(y, x) != 0 {
            0.0
        } else {
            depth.get(y, x)
        }]
    })
}

fn input<'a>(
    k: &'a Intrinsics,
    d: &'a DepthMap,
    n: &'a NormalMap,
    mask: Option<&'a LabelMap>,
) -> CompletionInput<'a> {
    CompletionInput {
        intrinsics: k,
        observed_depth: d,
        normals: n,
        boundary_weight: None,
        solve_mask: mask,
    }
}

fn max_err(a: &DepthMap, b: &DepthMap, mask: &LabelMap) -> f64 {
    let mut e = 0.0f64;
    for y in 0..H {
        for x in 0..W {
            if mask.get(y, x) != 0 {
                e = e.max((a.get(y, x) as f64 - b.get(y, x) as f64).abs());
            }
        }
    }
    e
}

#[test]
fn test_plane_hole_is_recovered_by_every_mode() {
    let (n, truth) = plane();
    let normals = NormalMap::filled(size(), 0.0).map(|_| n);
    let mask = hole(8, 22, 10, 30);
    let obs = with_hole(&truth, &mask);
    let k = camera();
    for (what, params, m) in [
        ("full image", CompletionParams::CLEARGRASP_FULL_IMAGE, None),
        ("decomposed", CompletionParams::CLEARGRASP, None),
        ("masked", CompletionParams::CLEARGRASP, Some(&mask)),
    ] {
        let (out, info) = complete_depth(&input(&k, &obs, &normals, m), &params).unwrap();
        let e = max_err(&out, &truth, &mask);
        assert!(e < 2e-4, "{what}: max error {e} m in the hole");
        assert!(out.as_slice().iter().all(|v| v.is_finite()));
        assert_eq!(info.anchoring.poorly_anchored_pixels, 0, "{what}");
    }
    // Without normals the hole is a smoothness membrane: finite but not the plane.
    let zero = NormalMap::filled(size(), 0.0);
    let (out, info) =
        complete_depth(&input(&k, &obs, &zero, None), &CompletionParams::default()).unwrap();
    assert!(out.as_slice().iter().all(|v| v.is_finite() && *v > 0.0));
    assert_eq!(info.tangent_pixels, 0);
}

/// A window cut out of a larger camera image (the multi-step reconstruction solves on
/// crops around each object): its principal point lies far outside it, which a whole
/// camera's intrinsics must not, and the solve recovers the plane all the same.
#[test]
fn test_a_crop_whose_principal_point_lies_outside_it_is_solved() {
    let (n, _) = plane();
    let k = Intrinsics {
        cx: 19.5 - 60.0,
        cy: 14.5 + 50.0,
        ..camera()
    };
    assert!(k.validate().is_err(), "a whole camera's check refuses it");
    assert!(k.validate_window().is_ok());
    let nd = [n[0] as f64, n[1] as f64, n[2] as f64];
    let truth = DepthMap::from_fn(size(), |y, x| {
        let r = k.ray(x as f64, y as f64);
        [(nd[2] / (nd[0] * r[0] + nd[1] * r[1] + nd[2] * r[2])) as f32]
    });
    let normals = NormalMap::filled(size(), 0.0).map(|_| n);
    let mask = hole(8, 22, 10, 30);
    let obs = with_hole(&truth, &mask);
    let (out, _) = complete_depth(
        &input(&k, &obs, &normals, Some(&mask)),
        &CompletionParams::CLEARGRASP,
    )
    .unwrap();
    let e = max_err(&out, &truth, &mask);
    assert!(e < 2e-4, "max error {e} m in the hole");
}

#[test]
fn test_masked_mode_keeps_outside_pixels() {
    let (n, truth) = plane();
    let normals = NormalMap::filled(size(), 0.0).map(|_| n);
    let mask = hole(5, 10, 5, 10);
    // Noise outside: pinned there exactly; inside solved.
    let noisy = DepthMap::from_fn(size(), |y, x| {
        [truth.get(y, x) + if (x + y) % 2 == 0 { 1e-3 } else { -1e-3 }]
    });
    let obs = with_hole(&noisy, &mask);
    let k = camera();
    let (out, info) = complete_depth(
        &input(&k, &obs, &normals, Some(&mask)),
        &CompletionParams::default(),
    )
    .unwrap();
    assert_eq!(info.unknowns, 25);
    for y in 0..H {
        for x in 0..W {
            if mask.get(y, x) == 0 {
                assert_eq!(out.get(y, x), obs.get(y, x));
            }
        }
    }
    assert!(max_err(&out, &truth, &mask) < 3e-3);
}

#[test]
fn test_mismatched_sizes_are_named() {
    let (_, truth) = plane();
    let k = camera();
    let small = NormalMap::filled(ImageSize::new(W - 1, H), 0.0);
    let e = complete_depth(
        &input(&k, &truth, &small, None),
        &CompletionParams::default(),
    )
    .unwrap_err();
    assert!(
        matches!(&e, DepthError::SizeMismatch(m) if m.what == "normals" && m.actual.width == W - 1),
        "{e}"
    );
    let normals = NormalMap::filled(size(), 0.0);
    let bad_mask = LabelMap::filled(ImageSize::new(W, H + 1), 1);
    let e = complete_depth(
        &input(&k, &truth, &normals, Some(&bad_mask)),
        &CompletionParams::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            &e,
            DepthError::SizeMismatch(m) if m.what == "solve_mask"
        ),
        "{e}"
    );
    let bw = Image::<f32, 1>::filled(ImageSize::new(1, 1), 1.0);
    let mut inp = input(&k, &truth, &normals, None);
    inp.boundary_weight = Some(&bw);
    let e = complete_depth(&inp, &CompletionParams::default()).unwrap_err();
    assert!(
        matches!(
            &e,
            DepthError::SizeMismatch(m) if m.what == "boundary_weight"
        ),
        "{e}"
    );
    let k2 = Intrinsics::try_new(ImageSize::new(64, 48), 50.0, 50.0, 32.0, 24.0).unwrap();
    let e = complete_depth(
        &input(&k2, &truth, &normals, None),
        &CompletionParams::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            &e,
            DepthError::SizeMismatch(m) if m.what == "intrinsics"
        ),
        "{e}"
    );
    assert!(e.to_string().contains("64x48"), "{e}");
}

#[test]
fn test_all_missing_depth_is_an_error() {
    let k = camera();
    let d = DepthMap::filled(size(), 0.0);
    let n = NormalMap::filled(size(), 0.0).map(|_| [0.0, 0.0, -1.0]);
    let e = complete_depth(&input(&k, &d, &n, None), &CompletionParams::default()).unwrap_err();
    assert!(
        matches!(e, DepthError::NoObservations { unknowns, .. } if unknowns == W * H),
        "{e}"
    );
    // Masked: nothing observed inside nor outside.
    let m = hole(0, 5, 0, 5);
    let e = complete_depth(&input(&k, &d, &n, Some(&m)), &CompletionParams::default()).unwrap_err();
    assert!(matches!(e, DepthError::NoObservations { .. }), "{e}");
}

#[test]
fn test_nan_and_inf_inputs_fall_back_and_output_is_finite() {
    let (n, truth) = plane();
    let mut d = truth.clone();
    d.set(3, 3, f32::NAN);
    d.set(4, 4, f32::INFINITY);
    d.set(5, 5, -1.0);
    let mut normals = NormalMap::filled(size(), 0.0).map(|_| n);
    normals.put(10, 10, [f32::NAN, 0.0, -1.0]);
    normals.put(11, 11, [0.0, f32::INFINITY, -1.0]);
    let k = camera();
    for params in [
        CompletionParams::CLEARGRASP,
        CompletionParams::CLEARGRASP_FULL_IMAGE,
    ] {
        let (out, info) = complete_depth(&input(&k, &d, &normals, None), &params).unwrap();
        assert_eq!(info.ignored_depth_pixels, 3);
        assert_eq!(info.non_finite_normals, 2);
        assert!(out.as_slice().iter().all(|v| v.is_finite() && *v >= 0.0));
        // The three ignored pixels are filled from their neighbours (the plane).
        for p in [3, 4, 5] {
            assert!((out.get(p, p) - truth.get(p, p)).abs() < 1e-3);
        }
    }
    // A NaN boundary weight has no fallback: it is an error naming the pixel.
    let mut bw = Image::<f32, 1>::filled(size(), 1.0);
    bw.set(7, 9, f32::NAN);
    let mut inp = input(&k, &d, &normals, None);
    inp.boundary_weight = Some(&bw);
    let e = complete_depth(&inp, &CompletionParams::default()).unwrap_err();
    assert!(
        matches!(e, DepthError::InvalidPixel { y: 7, x: 9, .. }),
        "{e}"
    );
    bw.set(7, 9, -0.5);
    let mut inp = input(&k, &d, &normals, None);
    inp.boundary_weight = Some(&bw);
    assert!(matches!(
        complete_depth(&inp, &CompletionParams::default()),
        Err(DepthError::InvalidPixel { .. })
    ));
}

#[test]
fn test_zero_intrinsics_and_bad_params_are_errors() {
    let (_, truth) = plane();
    let n = NormalMap::filled(size(), 0.0);
    let k = Intrinsics {
        fx: 0.0,
        ..camera()
    };
    let e = complete_depth(&input(&k, &truth, &n, None), &CompletionParams::default()).unwrap_err();
    assert!(matches!(e, DepthError::InvalidIntrinsics { .. }), "{e}");
    assert!(e.to_string().contains("fx"), "{e}");
    let k = camera();
    for (params, name) in [
        (
            CompletionParams {
                data_weight: 0.0,
                ..Default::default()
            },
            "data_weight",
        ),
        (
            CompletionParams {
                smoothness_weight: f64::NAN,
                ..Default::default()
            },
            "smoothness_weight",
        ),
        (
            CompletionParams {
                tangent_weight: -1.0,
                ..Default::default()
            },
            "tangent_weight",
        ),
    ] {
        let e = complete_depth(&input(&k, &truth, &n, None), &params).unwrap_err();
        assert!(
            matches!(e, DepthError::InvalidParams { name: got, .. } if got == name),
            "{e}"
        );
    }
}

#[test]
fn test_empty_mask_returns_the_observation() {
    let (n, truth) = plane();
    let normals = NormalMap::filled(size(), 0.0).map(|_| n);
    let mut d = truth.clone();
    d.set(0, 0, 0.0);
    d.set(1, 1, f32::NAN);
    let k = camera();
    let empty = LabelMap::filled(size(), 0);
    let (out, info) = complete_depth(
        &input(&k, &d, &normals, Some(&empty)),
        &CompletionParams::default(),
    )
    .unwrap();
    assert_eq!(info.unknowns, 0);
    assert_eq!(out.get(0, 0), 0.0);
    assert_eq!(
        out.get(1, 1),
        0.0,
        "NaN input comes back as 0 (no depth), never NaN"
    );
    assert_eq!(out.get(5, 5), truth.get(5, 5));
}

#[test]
fn test_undetermined_pixel_is_a_singular_error() {
    // No smoothness, no normals: a masked pixel without observation has no term at all.
    let (_, truth) = plane();
    let n = NormalMap::filled(size(), 0.0);
    let mask = hole(12, 13, 17, 18);
    let obs = with_hole(&truth, &mask);
    let k = camera();
    let params = CompletionParams {
        smoothness_weight: 0.0,
        ..Default::default()
    };
    let e = complete_depth(&input(&k, &obs, &n, Some(&mask)), &params).unwrap_err();
    // With nothing anchoring it, this is reported before any factorisation.
    assert!(
        matches!(
            e,
            DepthError::NoObservations { .. } | DepthError::Singular { y: 12, x: 17, .. }
        ),
        "{e}"
    );
    // Two unknown pixels side by side, one observed neighbour ring: the pair itself has no
    // term, so the factorisation reports it by pixel.
    let mask = hole(12, 13, 17, 19);
    let mut obs2 = with_hole(&truth, &mask);
    obs2.set(12, 17, truth.get(12, 17));
    let e = complete_depth(&input(&k, &obs2, &n, Some(&mask)), &params).unwrap_err();
    assert!(
        matches!(e, DepthError::Singular { y: 12, x: 18, .. }),
        "{e}"
    );
}

/// An island of valid normals inside a 2 px rim of invalid normals, no observation in
/// either: only the smoothness term reaches the island, whose scale then drifts
/// (DESIGN.md). It must be reported, and handled by the policy.
#[test]
fn test_poorly_anchored_island_is_reported() {
    let (n, truth) = plane();
    let island = hole(12, 18, 16, 24);
    let rim = hole(10, 20, 14, 26);
    let normals = NormalMap::from_fn(size(), |y, x| {
        if island.get(y, x) != 0 || rim.get(y, x) == 0 {
            n
        } else {
            [0.0; 3]
        }
    });
    let obs = with_hole(&truth, &rim);
    let k = camera();
    let (out, info) = complete_depth(
        &input(&k, &obs, &normals, None),
        &CompletionParams::default(),
    )
    .unwrap();
    let a = &info.anchoring;
    assert_eq!(a.regions.len(), 1, "{a:?}");
    // The 6x8 island plus the 28 rim pixels its own tangent rows hold.
    assert_eq!(a.regions[0].pixels, 48 + 28);
    assert_eq!(a.regions[0].bbox_yx, [11, 15, 18, 24]);
    assert!(out.as_slice().iter().all(|v| v.is_finite()));
    // The rim (no strong links) is a smoothness membrane, not reported.
    let fail = CompletionParams {
        poorly_anchored: PoorlyAnchoredPolicy::Fail,
        ..Default::default()
    };
    let e = complete_depth(&input(&k, &obs, &normals, None), &fail).unwrap_err();
    assert!(
        matches!(
            e,
            DepthError::PoorlyAnchored {
                regions: 1,
                pixels: 76,
                ..
            }
        ),
        "{e}"
    );
    let zero = CompletionParams {
        poorly_anchored: PoorlyAnchoredPolicy::SetZero,
        strategy: SolveStrategy::FullImage,
        ..Default::default()
    };
    let (out, _) = complete_depth(&input(&k, &obs, &normals, None), &zero).unwrap();
    assert_eq!(out.get(14, 20), 0.0);
    assert!(out.get(11, 15) > 0.0);
}

#[test]
fn test_depth2depth_argv_parses_cleargrasp_call_and_rejects_others() {
    let argv = [
        "in.png",
        "out.png",
        "-xres",
        "256",
        "-yres",
        "144",
        "-fx",
        "185",
        "-fy",
        "185",
        "-cx",
        "128",
        "-cy",
        "72",
        "-inertia_weight",
        "1000",
        "-smoothness_weight",
        "0.001",
        "-tangent_weight",
        "1",
        "-input_normals",
        "n.npy",
        "-input_tangent_weight",
        "w.png",
    ];
    let a = Depth2DepthArgs::parse(&argv).unwrap();
    assert_eq!((a.xres, a.yres, a.fx, a.cy), (256, 144, 185.0, 72.0));
    assert_eq!(a.inertia_weight, 1000.0);
    assert_eq!(
        a.input_normals.as_deref(),
        Some(std::path::Path::new("n.npy"))
    );
    assert_eq!(a.output_depth, std::path::PathBuf::from("out.png"));
    for bad in [
        &["in.png"][..],
        &["in.png", "out.png", "-fx"][..],
        &["in.png", "out.png", "-fx", "abc"][..],
        &["in.png", "out.png", "-input_duv", "d.h5"][..],
        &["in.png", "out.png", "-normal_weight", "1"][..],
    ] {
        let e = Depth2DepthArgs::parse(bad).unwrap_err();
        assert!(matches!(e, DepthError::Arguments { .. }), "{bad:?}: {e}");
    }
    // A missing HDF5 file names itself; an unknown extension lists the formats read.
    let e = a4t_depth::solver::dropin::read_cleargrasp_normals(std::path::Path::new("n.h5"))
        .unwrap_err();
    assert!(e.to_string().contains("n.h5"), "{e}");
    let e = a4t_depth::solver::dropin::read_cleargrasp_normals(std::path::Path::new("n.tif"))
        .unwrap_err();
    assert!(e.to_string().contains(".h5, .npy or .exr"), "{e}");
}

/// ClearGrasp writes its normals as (3, H, W) (its h5 layout); .npy of either layout reads
/// to the same map.
#[test]
fn test_normals_npy_layouts_agree() {
    let (w, h) = (5usize, 3usize);
    let hwc: Vec<f32> = (0..w * h * 3).map(|i| i as f32 * 0.25 - 3.0).collect();
    let chw: Vec<f32> = (0..3)
        .flat_map(|c| (0..w * h).map(move |p| (c, p)))
        .map(|(c, p)| hwc[3 * p + c])
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("hwc.npy"), dir.path().join("chw.npy"));
    let write = |p: &std::path::Path, shape: Vec<usize>, data: Vec<f32>| {
        a4t_io::npy::write_f32(p, &a4t_io::npy::NpyArray { shape, data }).unwrap()
    };
    write(&a, vec![h, w, 3], hwc.clone());
    write(&b, vec![3, h, w], chw);
    let na = a4t_depth::solver::dropin::read_cleargrasp_normals(&a).unwrap();
    let nb = a4t_depth::solver::dropin::read_cleargrasp_normals(&b).unwrap();
    assert_eq!(na.as_slice(), hwc.as_slice());
    assert_eq!(na, nb);
    write(&a, vec![h + 1, w, 2], vec![0.0; (h + 1) * w * 2]);
    let e = a4t_depth::solver::dropin::read_cleargrasp_normals(&a).unwrap_err();
    assert!(e.to_string().contains("shape"), "{e}");
}

/// Issue: `-xres 100000 -yres 100000` took GBs and aborted; 20000² with small normals
/// resampled the depth (2.35 GB) before the size mismatch was found. Now the output size is
/// capped and the other inputs are checked before the depth is resampled.
#[test]
fn test_depth2depth_huge_resolution_is_refused_before_allocating() {
    use a4t_depth::solver::dropin::run_depth2depth;
    let dir = tempfile::tempdir().unwrap();
    let (input, output, normals) = (
        dir.path().join("in.png"),
        dir.path().join("out.png"),
        dir.path().join("n.npy"),
    );
    a4t_io::png::write_u16(&input, &Image::<u16, 1>::filled(ImageSize::new(8, 6), 2000)).unwrap();
    let arr = a4t_io::npy::NpyArray {
        shape: vec![3, 6, 8],
        data: vec![0.0; 3 * 6 * 8],
    };
    a4t_io::npy::write_f32(&normals, &arr).unwrap();
    let run = |xres: &str, yres: &str, with_normals: bool| {
        let mut argv = vec![
            input.to_str().unwrap().to_string(),
            output.to_str().unwrap().to_string(),
        ];
        for (k, v) in [
            ("-xres", xres),
            ("-yres", yres),
            ("-fx", "6000"),
            ("-fy", "6000"),
            ("-inertia_weight", "1000"),
        ] {
            argv.extend([k.to_string(), v.to_string()]);
        }
        if with_normals {
            argv.extend([
                "-input_normals".into(),
                normals.to_str().unwrap().to_string(),
            ]);
        }
        let args = Depth2DepthArgs::parse(&argv).unwrap();
        let t = std::time::Instant::now();
        let e = run_depth2depth(&args, a4t_depth::solver::SolveStrategy::DECOMPOSED)
            .unwrap_err()
            .to_string();
        (e, t.elapsed().as_secs_f64())
    };
    let (e, s) = run("100000", "100000", false);
    assert!(
        e.contains("-xres 100000 -yres 100000") && e.contains("8192x8192"),
        "{e}"
    );
    assert!(s < 1.0, "{s} s");
    let (e, s) = run("8000", "8000", true);
    assert!(e.contains("normals are") && e.contains("8000x8000"), "{e}");
    assert!(s < 1.0, "{s} s");
    assert!(!output.exists());
}

/// Issue #13 items 4 and 8: normals of length 1e10 took > 20 s and 1e30 m depths were used;
/// now non-unit normals are rescaled (same depth as unit ones, counted), readings beyond
/// 1000 m are ignored (counted), and weights out of [1e-6, 1e6] are refused by name.
#[test]
fn test_extreme_normals_depths_and_weights_are_tamed_or_refused() {
    let (n, truth) = plane();
    let unit = NormalMap::filled(size(), 0.0).map(|_| n);
    let huge = unit.map(|p| [p[0] * 1e10, p[1] * 1e10, p[2] * 1e10]);
    let mask = hole(8, 22, 10, 30);
    let obs = with_hole(&truth, &mask);
    let k = camera();
    let params = CompletionParams::CLEARGRASP;
    let (a, ia) = complete_depth(&input(&k, &obs, &unit, None), &params).unwrap();
    let t0 = std::time::Instant::now();
    let (b, ib) = complete_depth(&input(&k, &obs, &huge, None), &params).unwrap();
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    assert!(
        max_err(&a, &b, &mask) < 1e-5,
        "rescaled normals give the unit result"
    );
    assert_eq!((ia.rescaled_normals, ib.rescaled_normals), (0, W * H));

    // A reading of 1e30 m is no observation: the hole is solved as without it.
    let mut garbage = obs.clone();
    garbage.as_mut_slice()[3] = 1e30;
    let (c, ic) = complete_depth(&input(&k, &garbage, &unit, None), &params).unwrap();
    assert_eq!(ic.ignored_depth_pixels, 1);
    assert!(
        c.as_slice().iter().all(|v| *v < 10.0),
        "no 1e30 m in the output"
    );

    for (name, p) in [
        (
            "tangent_weight",
            CompletionParams {
                tangent_weight: 1e10,
                ..params
            },
        ),
        (
            "data_weight",
            CompletionParams {
                data_weight: 1e-300,
                ..params
            },
        ),
        (
            "smoothness_weight",
            CompletionParams {
                smoothness_weight: 1e9,
                ..params
            },
        ),
    ] {
        let e = complete_depth(&input(&k, &obs, &unit, None), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains("1e6"), "{e}");
    }
}

/// Issue #13 items 7 and 8: `-fx 1e300` gave "singular system … not determined by any term"
/// and `-fx 1e-300` was accepted; `-fx 0` said "invalid intrinsics: invalid intrinsics".
#[test]
fn test_implausible_focal_lengths_name_the_camera_flags() {
    for fx in ["1e300", "1e-300", "0"] {
        let argv = [
            "in.png",
            "out.png",
            "-fx",
            fx,
            "-fy",
            "185",
            "-inertia_weight",
            "1000",
        ];
        let args = Depth2DepthArgs::parse(&argv).unwrap();
        let e = a4t_depth::solver::dropin::intrinsics_from_depth2depth(
            ImageSize::new(256, 144),
            args.fx,
            args.fy,
            128.0,
            72.0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("-fx"), "{fx}: {e}");
        assert_eq!(e.matches("intrinsics").count(), 0, "{fx}: {e}");
        assert!(e.len() < 200, "{fx}: {e}");
    }
}
