//! Prints how long a4t_io's main readers and writers take (median of 5 runs), so that the
//! generator's budget (issue #2: 1 scene/s at 640x360, all outputs) can be checked:
//! `cargo run --release -p a4t_io --example io_timing`.

use a4t_core::{DepthMap, ImageSize, LabelMap, NormalMap, RgbImage};
use a4t_io::{cleargrasp::ClearGraspDataset, exr, png};
use std::path::PathBuf;
use std::time::Instant;

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..5)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[2]
}

fn main() -> Result<(), a4t_io::IoError> {
    let dir = std::env::temp_dir().join(format!("a4t-io-timing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| a4t_io::IoError::io(&dir, e))?;
    let size = ImageSize::new(640, 360);
    let d = DepthMap::from_fn(size, |y, x| [0.5 + 1e-3 * (x as f32) + 1e-4 * (y as f32)]);
    let n = NormalMap::from_fn(size, |y, x| {
        let a = (x + y) as f32 * 0.01;
        [0.6 * a.cos(), 0.6 * a.sin(), -0.8]
    });
    let rgb = RgbImage::from_fn(size, |y, x| [x as u8, y as u8, (x ^ y) as u8]);
    let labels = LabelMap::from_fn(size, |y, x| [((x / 40 + y / 40) % 4) as u8]);
    let p = |name: &str| dir.join(name);
    let mut rows = vec![
        (
            "write_depth (EXR f32 ZIP) 640x360",
            median_ms(|| exr::write_depth(&p("d.exr"), &d).unwrap_or(())),
        ),
        (
            "write_rgb_f32 (EXR normals) 640x360",
            median_ms(|| exr::write_rgb_f32(&p("n.exr"), &n).unwrap_or(())),
        ),
        (
            "read_rgb_f32 (EXR normals) 640x360",
            median_ms(|| drop(exr::read_rgb_f32(&p("n.exr")))),
        ),
        (
            "write_depth_u16 (PNG) 640x360",
            median_ms(|| png::write_depth_u16(&p("d.png"), &d, 4000.0).unwrap_or(())),
        ),
        (
            "write_rgb (PNG) 640x360",
            median_ms(|| png::write_rgb(&p("c.png"), &rgb).unwrap_or(())),
        ),
        (
            "write_labels (PNG) 640x360",
            median_ms(|| png::write_labels(&p("l.png"), &labels).unwrap_or(())),
        ),
    ];
    let real = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/cleargrasp-real-d435"
    ));
    if let Ok(ds) = ClearGraspDataset::open(&real) {
        rows.push((
            "ClearGrasp real frame load 1280x720",
            median_ms(|| drop(ds.load("000000080"))),
        ));
    }
    for (what, ms) in rows {
        println!("{what:<40} {ms:8.2} ms");
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
