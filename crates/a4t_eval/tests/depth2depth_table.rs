//! External check of the depth metrics: reproduce the table of `shared/data/README.md`
//! (depth2depth's fixtures, evaluated on mask ∧ valid ground truth) to its printed
//! precision: RMSE/REL/MAE to 4 decimals, δ to 1 decimal (a printed "100" is 100.0).
//! The raw rows need [`MissingPrediction::Exclude`]; the output rows have no missing
//! pixels, and are checked with the default [`MissingPrediction::Failure`].

use a4t_core::{DepthMap, ImageSize, LabelMap};
use a4t_eval::depth::{DepthMetrics, MissingPrediction};
use std::path::{Path, PathBuf};

type TestResult = Result<(), Box<dyn std::error::Error>>;

fn case_dir(case: &str) -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/depth2depth-reference"
    ))
    .join(case)
}

fn npy_depth(path: &Path) -> Result<DepthMap, Box<dyn std::error::Error>> {
    let a = a4t_io::npy::read_f32(path)?;
    assert_eq!(a.shape.len(), 2, "{path:?}");
    Ok(DepthMap::try_new(
        ImageSize::new(a.shape[1], a.shape[0]),
        a.data,
    )?)
}

fn load(case: &str) -> Result<(DepthMap, DepthMap, LabelMap), Box<dyn std::error::Error>> {
    let d = case_dir(case);
    let gt = npy_depth(&d.join("gt-depth-m.npy"))?;
    let raw = npy_depth(&d.join("raw-depth-m.npy"))?;
    let mask = a4t_io::png::read_labels(&d.join("mask.png"))?;
    Ok((gt, raw, mask))
}

/// Asserts `m` prints as the README's row `[RMSE, REL, MAE, δ1.05, δ1.10, δ1.25]`.
fn assert_row(what: &str, m: &DepthMetrics, want: [f64; 6]) {
    let got = m.values();
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let half_ulp = if i < 3 { 0.5e-4 } else { 0.05 };
        assert!(
            (g - w).abs() <= half_ulp + 1e-12,
            "{what}: column {i} is {g}, README prints {w} (row {got:?})"
        );
    }
}

const RAW_ROWS: [(&str, [f64; 6]); 4] = [
    (
        "000000080_256x144",
        [0.0606, 0.1004, 0.0503, 29.4, 51.6, 97.7],
    ),
    (
        "000000123_256x144",
        [0.0218, 0.0241, 0.0161, 87.6, 98.4, 100.0],
    ),
    (
        "000000080_640x360",
        [0.0604, 0.0999, 0.0500, 30.1, 52.0, 97.7],
    ),
    (
        "000000123_640x360",
        [0.0217, 0.0241, 0.0161, 87.6, 98.7, 100.0],
    ),
];

const OUTPUT_ROWS: [(&str, &str, [f64; 6]); 6] = [
    (
        "000000080_256x144",
        "w1000",
        [0.0392, 0.0646, 0.0330, 52.8, 77.7, 99.9],
    ),
    (
        "000000123_256x144",
        "w1000",
        [0.0111, 0.0157, 0.0105, 100.0, 100.0, 100.0],
    ),
    (
        "000000080_640x360",
        "w1000",
        [0.0140, 0.0256, 0.0128, 99.8, 99.9, 100.0],
    ),
    (
        "000000123_640x360",
        "w1000",
        [0.0104, 0.0145, 0.0096, 100.0, 100.0, 100.0],
    ),
    (
        "000000080_640x360",
        "wgtbound",
        [0.0337, 0.0296, 0.0148, 99.4, 99.4, 99.4],
    ),
    (
        "000000123_640x360",
        "wgtbound",
        [0.0101, 0.0142, 0.0095, 100.0, 100.0, 100.0],
    ),
];

#[test]
fn test_raw_sensor_rows_match_readme() -> TestResult {
    for (case, want) in RAW_ROWS {
        let (gt, raw, mask) = load(case)?;
        let m =
            DepthMetrics::compute_with(&raw, &gt, &mask, |l| l != 0, MissingPrediction::Exclude)?
                .ok_or("no evaluated pixels")?;
        println!(
            "{case} raw (missing excluded): {:?}, {} px, {} missing",
            m.values(),
            m.num_pixels,
            m.num_missing
        );
        assert_row(case, &m, want);
        // Counting the holes as failures gives a very different (worse) row.
        let f = DepthMetrics::compute(&raw, &gt, &mask)?.ok_or("no evaluated pixels")?;
        assert_eq!(f.num_pixels, m.num_pixels + m.num_missing);
        assert!(f.num_missing > 0 && f.rmse_m > 2.0 * m.rmse_m, "{f:?}");
    }
    Ok(())
}

#[test]
fn test_depth2depth_output_rows_match_readme() -> TestResult {
    for (case, weight, want) in OUTPUT_ROWS {
        let (gt, _, mask) = load(case)?;
        let out = a4t_io::png::read_depth_u16(
            &case_dir(case).join(format!("depth2depth-output-{weight}.png")),
            4000.0,
        )?;
        let m = DepthMetrics::compute(&out, &gt, &mask)?.ok_or("no evaluated pixels")?;
        println!("{case} {weight}: {:?}, {} px", m.values(), m.num_pixels);
        assert_row(&format!("{case} {weight}"), &m, want);
    }
    Ok(())
}
