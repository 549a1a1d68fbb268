//! Exactness against depth2depth's own outputs (shared/data/depth2depth-reference): its
//! inputs run through the drop-in path unchanged (argv → files → PNG), and the output PNG
//! is compared with the program's.
//!
//! Tolerances (issue #3): RMSE ≤ 0.5 mm over all pixels and the same quantised value on
//! ≥ 99.9 % of the mask pixels. The quantisation step is 0.25 mm, so this is a check of the
//! equations (DESIGN.md lists errors of 38 mm to 0.79 m for each detail done wrong), not of
//! the solver's rounding. Accuracy against ground truth (mask ∧ valid gt) must be at least
//! depth2depth's; the metric function here is checked against the data README's table.

use a4t_core::{Image, ImageSize, Intrinsics};
use a4t_depth::solver::dropin::{self, Depth2DepthArgs};
use a4t_depth::solver::{
    CompletionInput, CompletionParams, SolveStrategy, SymbolicCache, complete_depth_cached,
    complete_depth_f64,
};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/depth2depth-reference"
    ))
}

struct Fixture {
    dir: PathBuf,
    w: usize,
    h: usize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

fn fixture(name: &str) -> Fixture {
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data_dir().join("meta.json")).expect("meta.json"),
    )
    .expect("meta.json parses");
    let m = &meta[name];
    let f = |k: &str| m[k].as_f64().expect(k);
    Fixture {
        dir: data_dir().join(name),
        w: f("W") as usize,
        h: f("H") as usize,
        fx: f("fx"),
        fy: f("fy"),
        cx: f("cx"),
        cy: f("cy"),
    }
}

/// Depth metrics on `eval` pixels, DESIGN.md "Metrics": RMSE (m), REL, MAE (m), δ1.05,
/// δ1.10, δ1.25 (%); a prediction of 0 counts as a failure (δ false, error = g).
fn depth_metrics(pred: &[f64], gt: &[f64], eval: &[bool]) -> [f64; 6] {
    let (mut se, mut rel, mut ae, mut d) = (0.0, 0.0, 0.0, [0usize; 3]);
    let mut n = 0usize;
    for i in 0..pred.len() {
        if !eval[i] {
            continue;
        }
        let (p, g) = (pred[i], gt[i]);
        n += 1;
        se += (p - g) * (p - g);
        rel += (p - g).abs() / g;
        ae += (p - g).abs();
        if p > 0.0 {
            let r = (p / g).max(g / p);
            for (k, t) in [1.05, 1.10, 1.25].iter().enumerate() {
                if r < *t {
                    d[k] += 1;
                }
            }
        }
    }
    let n = n as f64;
    [
        (se / n).sqrt(),
        rel / n,
        ae / n,
        100.0 * d[0] as f64 / n,
        100.0 * d[1] as f64 / n,
        100.0 * d[2] as f64 / n,
    ]
}

fn read_u16(p: &Path) -> Image<u16, 1> {
    a4t_io::png::read_u16(p).unwrap_or_else(|e| panic!("{e}"))
}

struct Compared {
    rmse_all_m: f64,
    mask_exact_frac: f64,
    ours_gt: [f64; 6],
    theirs_gt: [f64; 6],
    /// The drop-in's output PNG.
    output: Image<u16, 1>,
}

/// Runs the drop-in path on one fixture and compares with depth2depth's PNG.
fn run_fixture(name: &str, weighting: &str, strategy: SolveStrategy) -> Compared {
    let normals = fixture(name).dir.join("normals-cleargrasp-convention.npy");
    run_fixture_with_normals(name, weighting, strategy, &normals)
}

/// [`run_fixture`] with the normals from another file (the same array in another format).
fn run_fixture_with_normals(
    name: &str,
    weighting: &str,
    strategy: SolveStrategy,
    normals: &Path,
) -> Compared {
    let f = fixture(name);
    let tmp = tempfile::tempdir().expect("tempdir");
    let weight_png = if weighting == "w1000" {
        let p = tmp.path().join("w1000.png");
        a4t_io::png::write_u16(&p, &Image::filled(ImageSize::new(f.w, f.h), 1000u16)).unwrap();
        p
    } else {
        f.dir.join("weight-gtbound.png")
    };
    let out = tmp.path().join("out.png");
    let argv: Vec<String> = [
        f.dir.join("input-depth.png").display().to_string(),
        out.display().to_string(),
        "-xres".into(),
        f.w.to_string(),
        "-yres".into(),
        f.h.to_string(),
        "-fx".into(),
        f.fx.to_string(),
        "-fy".into(),
        f.fy.to_string(),
        "-cx".into(),
        f.cx.to_string(),
        "-cy".into(),
        f.cy.to_string(),
        "-inertia_weight".into(),
        "1000".into(),
        "-smoothness_weight".into(),
        "0.001".into(),
        "-tangent_weight".into(),
        "1".into(),
        "-input_normals".into(),
        normals.display().to_string(),
        "-input_tangent_weight".into(),
        weight_png.display().to_string(),
    ]
    .into();
    let args = Depth2DepthArgs::parse(&argv).expect("argv parses");
    dropin::run_depth2depth(&args, strategy).unwrap_or_else(|e| panic!("{name}: {e}"));

    let ours = read_u16(&out);
    let theirs = read_u16(&f.dir.join(format!("depth2depth-output-{weighting}.png")));
    let mask = a4t_io::png::read_labels(&f.dir.join("mask.png")).unwrap();
    let gt = a4t_io::npy::read_f32(&f.dir.join("gt-depth-m.npy")).unwrap();
    let n = f.w * f.h;
    assert_eq!(ours.as_slice().len(), n);
    let (mut se, mut exact, mut masked) = (0.0, 0usize, 0usize);
    for i in 0..n {
        let (a, b) = (ours.as_slice()[i] as f64, theirs.as_slice()[i] as f64);
        se += ((a - b) / 4000.0).powi(2);
        if mask.as_slice()[i] != 0 {
            masked += 1;
            exact += (a == b) as usize;
        }
    }
    let gt: Vec<f64> = gt.data.iter().map(|v| *v as f64).collect();
    let eval: Vec<bool> = (0..n)
        .map(|i| mask.as_slice()[i] != 0 && gt[i].is_finite() && gt[i] > 0.0)
        .collect();
    let dec = |img: &Image<u16, 1>| -> Vec<f64> {
        img.as_slice().iter().map(|v| *v as f64 / 4000.0).collect()
    };
    Compared {
        rmse_all_m: (se / n as f64).sqrt(),
        mask_exact_frac: exact as f64 / masked as f64,
        ours_gt: depth_metrics(&dec(&ours), &gt, &eval),
        theirs_gt: depth_metrics(&dec(&theirs), &gt, &eval),
        output: ours,
    }
}

/// The data README's depth2depth rows (RMSE m, REL, MAE m, δ1.05, δ1.10, δ1.25 %).
fn readme_row(name: &str, weighting: &str) -> Option<[f64; 6]> {
    Some(match (name, weighting) {
        ("000000080_256x144", "w1000") => [0.0392, 0.0646, 0.0330, 52.8, 77.7, 99.9],
        ("000000123_256x144", "w1000") => [0.0111, 0.0157, 0.0105, 100.0, 100.0, 100.0],
        ("000000080_640x360", "w1000") => [0.0140, 0.0256, 0.0128, 99.8, 99.9, 100.0],
        ("000000123_640x360", "w1000") => [0.0104, 0.0145, 0.0096, 100.0, 100.0, 100.0],
        ("000000080_640x360", "wgtbound") => [0.0337, 0.0296, 0.0148, 99.4, 99.4, 99.4],
        ("000000123_640x360", "wgtbound") => [0.0101, 0.0142, 0.0095, 100.0, 100.0, 100.0],
        _ => return None,
    })
}

fn check(name: &str, weighting: &str, strategy: SolveStrategy) {
    let c = run_fixture(name, weighting, strategy);
    eprintln!(
        "{name} {weighting}: rmse vs depth2depth {:.3e} m, mask exact {:.5}, gt rmse ours {:.5} theirs {:.5}",
        c.rmse_all_m, c.mask_exact_frac, c.ours_gt[0], c.theirs_gt[0]
    );
    assert!(
        c.rmse_all_m <= 0.5e-3,
        "{name} {weighting}: RMSE {}",
        c.rmse_all_m
    );
    assert!(
        c.mask_exact_frac >= 0.999,
        "{name} {weighting}: exact on {} of the mask",
        c.mask_exact_frac
    );
    // The metric function reproduces the README's table for depth2depth's own output.
    if let Some(row) = readme_row(name, weighting) {
        for (k, (got, want)) in c.theirs_gt.iter().zip(row).enumerate() {
            // RMSE, REL, MAE to the table's 4 decimals; δ (%) to its 1 decimal.
            let tol = if k < 3 { 6e-5 } else { 0.06 };
            assert!(
                (got - want).abs() <= tol,
                "{name} {weighting} metric {k}: {got} vs README {want}"
            );
        }
    }
    // At least as accurate as depth2depth on transparent pixels (RMSE, MAE; δ not lower).
    assert!(c.ours_gt[0] <= c.theirs_gt[0] + 1e-6, "{name}: RMSE vs gt");
    assert!(c.ours_gt[2] <= c.theirs_gt[2] + 1e-6, "{name}: MAE vs gt");
    assert!(c.ours_gt[3] >= c.theirs_gt[3] - 0.05, "{name}: δ1.05 vs gt");
}

#[test]
fn test_fixtures_256_match_depth2depth() {
    for name in ["000000080_256x144", "000000123_256x144"] {
        for weighting in ["w1000", "wgtbound"] {
            check(name, weighting, SolveStrategy::DECOMPOSED);
        }
    }
}

#[test]
fn test_fixtures_640_match_depth2depth() {
    for name in ["000000080_640x360", "000000123_640x360"] {
        for weighting in ["w1000", "wgtbound"] {
            check(name, weighting, SolveStrategy::DECOMPOSED);
        }
    }
}

#[test]
fn test_full_image_strategy_matches_depth2depth() {
    check("000000080_256x144", "wgtbound", SolveStrategy::FullImage);
    check("000000123_640x360", "wgtbound", SolveStrategy::FullImage);
}

/// The native API (OpenCV intrinsics with cy from the top, a4t normals) gives the same
/// depth as the drop-in conversion, and the decomposed solve the full-image one.
#[test]
fn test_native_api_and_strategies_agree() {
    let f = fixture("000000123_256x144");
    let size = ImageSize::new(f.w, f.h);
    let depth = a4t_io::png::read_depth_u16(&f.dir.join("input-depth.png"), 4000.0).unwrap();
    let n_cg =
        dropin::read_cleargrasp_normals(&f.dir.join("normals-cleargrasp-convention.npy")).unwrap();
    let weight = read_u16(&f.dir.join("weight-gtbound.png")).map(|v| [v[0] as f32 / 1000.0]);
    // OpenCV principal point: depth2depth's (cx, cy) from the bottom → H − 1 − cy.
    let k = Intrinsics::try_new(size, f.fx, f.fy, f.cx, f.h as f64 - 1.0 - f.cy).unwrap();
    let normals = a4t_core::normals::map_from_cleargrasp(&n_cg);
    let input = CompletionInput {
        intrinsics: &k,
        observed_depth: &depth,
        normals: &normals,
        boundary_weight: Some(&weight),
        solve_mask: None,
    };
    let (full, full_info) =
        complete_depth_f64(&input, &CompletionParams::CLEARGRASP_FULL_IMAGE).unwrap();
    let (dec, dec_info) = complete_depth_f64(&input, &CompletionParams::CLEARGRASP).unwrap();
    let max_diff = full
        .iter()
        .zip(&dec)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "full vs decomposed: max |Δ| = {max_diff:.2e} m, sweeps {}, factored {} of {}",
        dec_info.sweeps, dec_info.factored_unknowns, full_info.factored_unknowns
    );
    assert!(max_diff < 1e-6, "decomposed differs by {max_diff}");
    // Reusing the symbolic factorisations changes nothing but the time.
    let cache = SymbolicCache::new();
    for _ in 0..2 {
        let (cached, _) =
            complete_depth_cached(&input, &CompletionParams::CLEARGRASP, Some(&cache)).unwrap();
        assert_eq!(cached, dec);
    }
    assert!(dec_info.factored_unknowns < full_info.factored_unknowns);

    // Same result through the drop-in reader/writer conventions.
    let theirs = read_u16(&f.dir.join("depth2depth-output-wgtbound.png"));
    let q = dropin::quantize(&full, size, 4000.0);
    let mask = a4t_io::png::read_labels(&f.dir.join("mask.png")).unwrap();
    let (mut exact, mut m) = (0, 0);
    for i in 0..size.area() {
        if mask.as_slice()[i] != 0 {
            m += 1;
            exact += (q.as_slice()[i] == theirs.as_slice()[i]) as usize;
        }
    }
    assert!(exact as f64 >= 0.999 * m as f64, "{exact} of {m}");
}

/// ClearGrasp's own normals file (HDF5 written by h5py as `api/depth_completion_api.py`
/// writes it; `scripts/make_hdf5_fixtures.py`) gives exactly the output of the same array
/// as `.npy`, and so depth2depth's.
#[test]
fn test_cleargrasp_hdf5_normals_give_the_npy_output() {
    let name = "000000080_256x144";
    let h5 = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../a4t_io/tests/fixtures/hdf5/cleargrasp_normals_000000080_256x144.h5");
    let from_h5 = run_fixture_with_normals(name, "wgtbound", SolveStrategy::DECOMPOSED, &h5);
    let from_npy = run_fixture(name, "wgtbound", SolveStrategy::DECOMPOSED);
    assert_eq!(from_h5.output, from_npy.output);
    assert_eq!(from_h5.mask_exact_frac, from_npy.mask_exact_frac);
}
