//! Raw depth of an active-stereo camera (RealSense D4xx-like), from the per-pixel records.
//!
//! Opaque surfaces: the D4xx RMS depth error `σ_z = z²·s/(f·B)` with subpixel error
//! `s = 0.08`, focal length f in pixels and baseline `B = 55 mm` [D4xx]; no depth where
//! the right imager cannot see the point (the stereo occlusion band left of every
//! foreground edge, `f·B·(1/z_near − 1/z_far)` pixels wide, Intel's D4xx documentation),
//! random dropouts next to depth jumps, at grazing incidence, out of range, and in dark
//! low-texture blobs (per-scene rate).
//!
//! Transparent surfaces give the projected pattern almost nothing to stick to, so the
//! matcher (i) finds the first diffuse surface along the refracted path — the background
//! seen *through* the object, too deep by the distance behind it, never too shallow; (ii)
//! finds the object's own surface where dust, prints or paint give texture (a per-scene,
//! per-object probability, and always on painted marks); (ii′) locks onto the
//! container's far wall, which faces the camera and the projector and so returns the
//! projected dots specularly (per-scene probability; the last exit point of the refracted
//! path); or (iii) finds nothing, more
//! likely where the glass reflects strongly (Fresnel reflectance at the first hit) and
//! where it distorts the background most (the two imagers see the refracted pattern
//! differently), with a per-scene base rate. The missing pixels come in blobs (smoothed
//! noise), and in the band within `edge_band_px` of an object's edge the missing
//! probability is `edge_missing_factor` of the interior one: there the matching window
//! still holds background texture. The calibration targets are the real D435 statistics
//! quoted in DESIGN.md ("Details worth knowing"); `a4t synth --stats` prints both.

use crate::config::SensorConfig;
use crate::labels::edge_band;
use crate::math::{SceneRng, normal_cdf};
use crate::render::PixelRecord;
use a4t_core::{DepthMap, Intrinsics};
use serde::Serialize;

/// The sensor parameters drawn for one scene (written into the annotation).
#[derive(Debug, Clone, Serialize)]
pub struct SensorDraw {
    /// Base missing probability on interior transparent pixels.
    pub transparent_missing: f64,
    /// Per-object probability of a surface return (index = instance id − 1).
    pub surface_return: Vec<f64>,
    /// Probability that a transparent pixel reads the container's back wall.
    pub back_wall_return: f64,
    /// Layer mixing of readings behind the front surface (0 = front, 1 = behind).
    pub layer_mix: f64,
    /// Dropout rate of opaque surfaces.
    pub opaque_missing: f64,
    /// Blob correlation length actually used, pixels.
    pub blob_px: f64,
}

/// D4xx RMS depth error at depth `z` (metres) [D4xx]: `z²·s/(f·B)`.
pub fn depth_rms(z: f64, subpixel: f64, f_px: f64, baseline_m: f64) -> f64 {
    z * z * subpixel / (f_px * baseline_m)
}

/// A uniform-on-(0,1) random field with spatial correlation of about `radius` pixels:
/// white Gaussian noise, two passes of a separable box blur, standardised, through Φ.
fn blob_field(w: usize, h: usize, radius: usize, rng: &mut SceneRng) -> Vec<f64> {
    let mut g: Vec<f64> = (0..w * h).map(|_| rng.normal()).collect();
    if radius > 0 {
        let mut tmp = vec![0.0; w * h];
        for _ in 0..2 {
            box_blur(&g, &mut tmp, w, h, radius, true);
            box_blur(&tmp, &mut g, w, h, radius, false);
        }
        let mean = g.iter().sum::<f64>() / g.len() as f64;
        let var = g.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / g.len() as f64;
        let sd = var.sqrt().max(1e-12);
        for v in &mut g {
            *v = (*v - mean) / sd;
        }
    }
    g.iter().map(|&v| normal_cdf(v)).collect()
}

fn box_blur(src: &[f64], dst: &mut [f64], w: usize, h: usize, r: usize, horizontal: bool) {
    let (n, lines, stride, step) = if horizontal {
        (w, h, w, 1)
    } else {
        (h, w, 1, w)
    };
    for l in 0..lines {
        let base = l * stride;
        let at = |i: usize| src[base + i * step];
        let mut acc = 0.0;
        let mut cnt = 0usize;
        for i in 0..=r.min(n - 1) {
            acc += at(i);
            cnt += 1;
        }
        for i in 0..n {
            dst[base + i * step] = acc / cnt as f64;
            if i + r + 1 < n {
                acc += at(i + r + 1);
                cnt += 1;
            }
            if i >= r {
                acc -= at(i - r);
                cnt -= 1;
            }
        }
    }
}

/// Simulates the raw depth of one scene.
pub fn simulate(
    recs: &[PixelRecord],
    k: &Intrinsics,
    n_objects: usize,
    cfg: &SensorConfig,
    rng: &mut SceneRng,
) -> (DepthMap, SensorDraw) {
    let (w, h) = (k.width, k.height);
    let f = k.fx;
    let draw = SensorDraw {
        transparent_missing: rng.in_range(cfg.transparent_missing),
        surface_return: {
            let q = rng.in_range(cfg.surface_return);
            (0..n_objects)
                .map(|_| (q * rng.range(0.5, 1.5)).min(1.0))
                .collect()
        },
        back_wall_return: rng.in_range(cfg.back_wall_return),
        layer_mix: rng.in_range(cfg.layer_mix),
        opaque_missing: rng.in_range(cfg.opaque_missing),
        blob_px: cfg.blob_px * w as f64 / 640.0,
    };
    let radius = draw.blob_px.round() as usize;
    let u_transparent = blob_field(w, h, radius, rng);
    let u_opaque = blob_field(w, h, radius * 2, rng);
    let ids: Vec<u8> = recs.iter().map(|r| r.instance).collect();
    let band = edge_band(&ids, k.size(), cfg.edge_band_px);
    let sigma = |z: f64| depth_rms(z, cfg.subpixel_rms, f, cfg.baseline_m);
    // A reading of depth `behind` through a front surface at `front` (see SensorConfig::layer_mix).
    let mixed = |front: f64, behind: f64| front + draw.layer_mix * (behind - front);

    let mut out = vec![0f32; w * h];
    // What the matcher effectively sees (for the occlusion band): the object's surface
    // where it returns, otherwise the background through it.
    let mut seen = vec![0f64; w * h];
    let transparent: Vec<bool> = recs.iter().map(|r| r.instance > 0 && !r.painted).collect();
    for i in 0..w * h {
        let r = &recs[i];
        let z = r.depth as f64;
        if z <= 0.0 {
            continue;
        }
        let value = if r.instance > 0 && !r.painted {
            let shift = (r.shift_px as f64 * 640.0 / w as f64 / 10.0).min(2.0);
            // In the edge band the matching window still holds background texture: the
            // reflections and distortion of the glass matter less there.
            let p = if band[i] {
                draw.transparent_missing * cfg.edge_missing_factor
            } else {
                draw.transparent_missing
                    * (0.7 + cfg.fresnel_gain * r.fresnel as f64 + cfg.distortion_gain * shift)
            };
            let q = draw.surface_return[r.instance as usize - 1];
            // A refracted path can end anywhere in the room, even beside the camera.
            let through = r.through_depth as f64;
            let through = if through >= cfg.min_range_m {
                through
            } else {
                0.0
            };
            seen[i] = if through > 0.0 { through } else { z };
            if u_transparent[i] < p.min(0.98) {
                None
            } else if band[i] {
                // The window straddles the edge and finds texture: the far wall close
                // behind (near a silhouette the wall is thin in depth), else the background.
                let back = r.back_depth as f64;
                let b = if back >= z {
                    back
                } else if through > 0.0 {
                    through
                } else {
                    z
                };
                let b = mixed(z, b);
                Some(b + sigma(b) * rng.normal())
            } else if rng.f64() < q {
                let s = (sigma(z).powi(2) + cfg.surface_noise_m.powi(2)).sqrt();
                Some(z + s * rng.normal())
            } else if r.back_depth as f64 >= z && rng.f64() < draw.back_wall_return {
                let b = mixed(z, r.back_depth as f64);
                Some(b + sigma(b) * rng.normal())
            } else if through > 0.0 {
                let b = mixed(z, through);
                Some(b + sigma(b) * rng.normal())
            } else {
                None
            }
        } else {
            seen[i] = z;
            let dark = (1.6 - 1.5 * r.albedo_lum as f64).clamp(0.2, 1.6);
            if (r.cos_incidence as f64) < cfg.grazing_cos_min
                || u_opaque[i] < draw.opaque_missing * dark
            {
                None
            } else {
                Some(z + sigma(z) * rng.normal())
            }
        };
        if let Some(v) = value.filter(|v| (cfg.min_range_m..=cfg.max_range_m).contains(v)) {
            out[i] = v as f32;
        }
    }
    // Dropouts next to depth jumps (> 2 cm): the farther pixel of the pair.
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            for j in [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)]
                .into_iter()
                .flatten()
            {
                let (a, b) = (seen[i], seen[j]);
                // Only between opaque pixels: on glass the matcher sees through anyway.
                let opaque = !transparent[i] && !transparent[j];
                if opaque && a > 0.0 && b > 0.0 && (a - b).abs() > 0.02 {
                    let far = if a > b { i } else { j };
                    if rng.f64() < cfg.edge_dropout_probability {
                        out[far] = 0.0;
                    }
                }
            }
        }
    }
    // Stereo occlusion: left imager at the origin, right imager at +B along x. A point at
    // column x with disparity d(x) = f·B/z appears at x − d(x) in the right image; it is
    // hidden if a pixel to its right lands at or left of that column.
    if cfg.use_stereo_shadow {
        for y in 0..h {
            let mut m = f64::INFINITY;
            for x in (0..w).rev() {
                let i = y * w + x;
                let z = seen[i];
                if z < cfg.min_range_m {
                    continue;
                }
                let xr = x as f64 - f * cfg.baseline_m / z;
                // Seen through glass, the background stays visible to the right imager.
                if m < xr - 0.5 && !transparent[i] {
                    out[i] = 0.0;
                }
                m = m.min(xr);
            }
        }
    }
    let depth = DepthMap::try_new(k.size(), out).expect("one value per pixel");
    (depth, draw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_depth_rms_matches_design_figure() {
        // DESIGN.md: 0.72 mm at 0.5 m for 640x360 with f ≈ 502 px.
        let s = depth_rms(0.5, 0.08, 502.0, 0.055);
        assert!((s - 0.000_724).abs() < 5e-6, "{s}");
    }

    #[test]
    fn test_blob_field_is_uniform() {
        let mut rng = SceneRng::new(1, 2);
        let u = blob_field(200, 100, 3, &mut rng);
        let below = u.iter().filter(|&&v| v < 0.3).count() as f64 / u.len() as f64;
        assert!((below - 0.3).abs() < 0.05, "{below}");
    }
}
