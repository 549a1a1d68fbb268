//! Statistics of raw sensor depth on transparent objects, computed the same way for the
//! generator's scenes and for real frames, so that the two can be put side by side
//! (DESIGN.md, "Details worth knowing", lists the real D435 figures).

use crate::labels::edge_band;
use crate::{SynthConfig, SynthError, generate_scene};
use a4t_core::{DepthMap, ImageSize};
use a4t_io::IoError;
use std::path::{Path, PathBuf};

/// Per-image raw-depth statistics. "Transparent pixels" = object mask ∧ valid ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SensorStats {
    /// Number of transparent pixels.
    pub transparent_px: usize,
    /// Fraction of transparent pixels without depth.
    pub missing: f64,
    /// Fraction reading more than 1 cm too deep (the background through the object).
    pub too_deep: f64,
    /// Fraction within 1 cm of the truth.
    pub within_1cm: f64,
    /// Fraction reading more than 1 cm too shallow.
    pub too_shallow: f64,
    /// Median error (raw − truth) of the too-deep pixels, metres.
    pub median_too_deep_m: f64,
    /// Missing fraction in the band within 4 px of the object edges.
    pub edge_missing: f64,
    /// Missing fraction in the interior (outside that band).
    pub interior_missing: f64,
    /// Fraction of non-transparent pixels with valid truth but no raw depth.
    pub opaque_missing: f64,
}

/// Band width used for [`SensorStats::edge_missing`] (DESIGN.md: a 4-px band).
pub const EDGE_BAND_PX: u32 = 4;

/// Computes [`SensorStats`]; `mask[i]` is true on transparent-object pixels.
pub fn sensor_stats(raw: &DepthMap, gt: &DepthMap, mask: &[bool]) -> SensorStats {
    let size: ImageSize = gt.size();
    let ids: Vec<u8> = mask.iter().map(|&m| m as u8).collect();
    let band = edge_band(&ids, size, EDGE_BAND_PX);
    let (r, g) = (raw.as_slice(), gt.as_slice());
    let valid = |v: f32| v.is_finite() && v > 0.0;
    let mut s = SensorStats::default();
    let (mut n_edge, mut m_edge, mut n_int, mut m_int) = (0usize, 0usize, 0usize, 0usize);
    let (mut n_op, mut m_op) = (0usize, 0usize);
    let (mut miss, mut deep, mut near, mut shallow) = (0usize, 0usize, 0usize, 0usize);
    let mut deep_err = Vec::new();
    for i in 0..g.len() {
        if !valid(g[i]) {
            continue;
        }
        if !mask[i] {
            n_op += 1;
            m_op += (!valid(r[i])) as usize;
            continue;
        }
        s.transparent_px += 1;
        let missing = !valid(r[i]);
        if band[i] {
            n_edge += 1;
            m_edge += missing as usize;
        } else {
            n_int += 1;
            m_int += missing as usize;
        }
        if missing {
            miss += 1;
            continue;
        }
        let e = (r[i] - g[i]) as f64;
        if e > 0.01 {
            deep += 1;
            deep_err.push(e);
        } else if e < -0.01 {
            shallow += 1;
        } else {
            near += 1;
        }
    }
    let frac = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let n = s.transparent_px;
    s.missing = frac(miss, n);
    s.too_deep = frac(deep, n);
    s.within_1cm = frac(near, n);
    s.too_shallow = frac(shallow, n);
    s.edge_missing = frac(m_edge, n_edge);
    s.interior_missing = frac(m_int, n_int);
    s.opaque_missing = frac(m_op, n_op);
    if !deep_err.is_empty() {
        deep_err.sort_by(f64::total_cmp);
        s.median_too_deep_m = deep_err[deep_err.len() / 2];
    }
    s
}

/// Raw-depth statistics of one real frame folder of `depth2depth-reference`
/// (`raw-depth-m.npy`, `gt-depth-m.npy`, `mask.png`).
pub fn real_frame_stats(dir: &Path) -> Result<SensorStats, SynthError> {
    let read = |name: &str| -> Result<DepthMap, SynthError> {
        let p = dir.join(name);
        let a = a4t_io::npy::read_f32(&p)?;
        let [h, w] = a.shape[..] else {
            return Err(
                IoError::content(&p, format!("expected a 2-D array, got {:?}", a.shape)).into(),
            );
        };
        DepthMap::try_new(ImageSize::new(w, h), a.data).map_err(|e| IoError::content(&p, e).into())
    };
    let raw = read("raw-depth-m.npy")?;
    let gt = read("gt-depth-m.npy")?;
    let p = dir.join("mask.png");
    let mask = a4t_io::png::read_labels(&p)?;
    if mask.size() != gt.size() || raw.size() != gt.size() {
        return Err(IoError::content(&p, "mask and depth sizes differ").into());
    }
    let m: Vec<bool> = mask.as_slice().iter().map(|&v| v > 0).collect();
    Ok(sensor_stats(&raw, &gt.sanitized(), &m))
}

/// Generates `n` scenes in memory and formats their statistics as a table, next to the
/// real figures quoted in DESIGN.md and, if `real` is a `depth2depth-reference` folder,
/// those of its frames computed by the same code.
pub fn report(
    cfg: &SynthConfig,
    seed: u64,
    n: u32,
    real: Option<&Path>,
    progress: &(dyn Fn() + Sync),
) -> Result<String, SynthError> {
    use rayon::prelude::*;
    use std::fmt::Write;
    let synth: Vec<SensorStats> = (0..n)
        .into_par_iter()
        .map(|i| {
            let g = generate_scene(cfg, seed, i);
            let mask: Vec<bool> = g
                .sample
                .instances
                .as_slice()
                .iter()
                .map(|&v| v > 0)
                .collect();
            progress();
            sensor_stats(&g.sample.raw_depth, &g.sample.gt_depth, &mask)
        })
        .filter(|s| s.transparent_px > 0)
        .collect();
    let mut real_rows: Vec<(String, SensorStats)> = Vec::new();
    if let Some(dir) = real {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| IoError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("raw-depth-m.npy").exists())
            .collect();
        entries.sort();
        for p in entries {
            let name = p
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            real_rows.push((name, real_frame_stats(&p)?));
        }
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Raw depth on transparent pixels (mask ∧ valid GT), per image: min–max (mean).\n\
         Synthetic: {} scenes at {}x{}, seed {seed}. D435 (DESIGN): the ranges DESIGN.md \
         quotes for four real frames; then two of them computed here.",
        synth.len(),
        cfg.image.width,
        cfg.image.height
    );
    type Field = (&'static str, fn(&SensorStats) -> f64, &'static str);
    let fields: [Field; 9] = [
        ("missing %", |s| 100.0 * s.missing, "22–75"),
        ("too deep > 1 cm %", |s| 100.0 * s.too_deep, "16–47"),
        ("within 1 cm %", |s| 100.0 * s.within_1cm, "5–36"),
        ("too shallow > 1 cm %", |s| 100.0 * s.too_shallow, "≈ 0"),
        (
            "median too-deep error cm",
            |s| 100.0 * s.median_too_deep_m,
            "2.3–5.6",
        ),
        ("edge-band (4 px) missing %", |s| 100.0 * s.edge_missing, ""),
        ("interior missing %", |s| 100.0 * s.interior_missing, ""),
        ("edge / interior missing", edge_interior_ratio, "≈ 0.5"),
        ("opaque missing %", |s| 100.0 * s.opaque_missing, "2–27"),
    ];
    let _ = write!(
        out,
        "{:<28} {:>22} {:>14}",
        "statistic", "synthetic", "D435 (DESIGN)"
    );
    for (name, _) in &real_rows {
        let _ = write!(out, " {name:>18}");
    }
    let _ = writeln!(out);
    for (name, f, quoted) in fields {
        let v: Vec<f64> = synth.iter().map(f).filter(|x| x.is_finite()).collect();
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let cell = if v.is_empty() {
            "—".to_string()
        } else if v.len() < synth.len() {
            format!("{lo:.1}–{hi:.1} ({mean:.1}; {} scenes)", v.len())
        } else {
            format!("{lo:.1}–{hi:.1} ({mean:.1})")
        };
        let _ = write!(out, "{name:<28} {cell:>22} {quoted:>14}");
        for (_, s) in &real_rows {
            let x = f(s);
            if x.is_finite() {
                let _ = write!(out, " {x:>18.2}");
            } else {
                let _ = write!(out, " {:>18}", "—");
            }
        }
        let _ = writeln!(out);
    }
    Ok(out)
}

/// Edge-band over interior missing rate; undefined (NaN, left out of the summary) where
/// nothing inside an object is missing: dividing by a clamp printed ratios of 3e8 (issue #13).
fn edge_interior_ratio(s: &SensorStats) -> f64 {
    if s.interior_missing > 0.0 {
        s.edge_missing / s.interior_missing
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_edge_interior_ratio_is_undefined_without_interior_misses() {
        let mut s = SensorStats {
            edge_missing: 0.3,
            interior_missing: 0.0,
            ..Default::default()
        };
        assert!(edge_interior_ratio(&s).is_nan());
        s.interior_missing = 0.6;
        assert!((edge_interior_ratio(&s) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn test_counts_on_a_tiny_image() {
        let size = ImageSize::new(4, 1);
        let gt = DepthMap::try_new(size, vec![1.0, 1.0, 1.0, 1.0]).unwrap();
        let raw = DepthMap::try_new(size, vec![0.0, 1.05, 1.002, 0.0]).unwrap();
        let s = sensor_stats(&raw, &gt, &[true, true, true, false]);
        assert_eq!(s.transparent_px, 3);
        assert!((s.missing - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.too_deep - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.within_1cm - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.median_too_deep_m - 0.05).abs() < 1e-6);
        assert_eq!(s.opaque_missing, 1.0);
    }
}
