//! The rim step's observations (A4T step 3, depth-discontinuous case; DESIGN.md
//! "Multi-step reconstruction"): a plane fitted to the solved neighbour's rim points
//! (table-parallel when the table is known), met by the rays of the target's other
//! boundary pixels. Which boundary pixels: those away from the near rim, told apart by the
//! plane's slope (module doc of [`super`]).

use super::{MultistepParams, ObjectEvidence, StepState, neighbours};
use a4t_core::Intrinsics;
use a4t_core::pose::dot;
use a4t_geom::{Plane, fit_plane_ransac, fit_plane_with_normal_ransac};

/// What a rim step put into its observation.
#[derive(Debug, Default)]
pub(super) struct RimObservations {
    /// The fitted rim plane.
    pub plane: Option<Plane>,
    /// Rim points it was fitted to.
    pub rim_points: usize,
    /// Target boundary pixels that got a plane depth.
    pub plane_observations: usize,
    /// Why the step got no plane or no plane depth.
    pub note: Option<String>,
}

/// Fits the rim plane between the solved `source` and the `target` and writes its depths
/// into `obs` at the target's boundary pixels away from the rim (`occl`: occlusion labels,
/// used where the plane shows no slope).
pub(super) fn observe(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table_n: Option<[f64; 3]>,
    (target, source, occl): (&[bool], &[bool], &[bool]),
    state: &StepState,
    obs: &mut [f32],
) -> RimObservations {
    let (w, h) = (ev.mask.width(), ev.mask.height());
    let n = w * h;
    let mut out = RimObservations::default();
    match rim_plane(
        ev,
        params,
        table_n,
        target,
        source,
        &state.depth,
        &state.weak,
    ) {
        Ok((pl, count, median)) => {
            out.rim_points = count;
            let k = &ev.intrinsics;
            let ratio = params.max_plane_depth_ratio;
            let plane_z = |u: f64, v: f64| pl.intersect_pixel(k, u, v).map(|(z, _)| z);
            for p in 0..n {
                if !target[p] {
                    continue;
                }
                // The target's boundary pairs that are not across the
                // discontinuous edge from the solved source ("the rest of the
                // neighbour's boundary", DESIGN.md step 3).
                let (y, x) = ((p / w) as f64, (p % w) as f64);
                let (mut sum, mut cnt) = (0.0, 0usize);
                for q in neighbours(p, w, h) {
                    if target[q] {
                        continue;
                    }
                    let (qy, qx) = ((q / w) as f64, (q % w) as f64);
                    // Which side of the rim is this? Stepping out of the target
                    // towards where the rim plane comes nearer the camera crosses
                    // the near rim: the target's pixels there see deeper surfaces
                    // (the inside), not the rim. Elsewhere (the far rim, the sides)
                    // the target's surface meets the rim. When the plane is seen
                    // face-on (no depth slope), fall back to the labels: a pair
                    // with the solved source across an occlusion boundary.
                    let slope = plane_z(qx, qy).zip(plane_z(x, y)).map(|(zq, zp)| zq - zp);
                    let near_side = match slope {
                        Some(dz) if dz.abs() > 1e-5 => dz < -params.near_rim_slope_m,
                        _ => source[q] && (occl[p] || occl[q]),
                    };
                    if near_side
                        || (slope.is_some_and(|dz| dz.abs() <= params.near_rim_slope_m)
                            && source[q]
                            && (occl[p] || occl[q]))
                    {
                        continue;
                    }
                    let z = if params.subpixel_rim {
                        // The rim lies between p and q: meet the plane on the ray
                        // through their midpoint, then follow p's tangent plane
                        // back to p's ray.
                        pl.intersect_pixel(k, (x + qx) / 2.0, (y + qy) / 2.0)
                            .and_then(|(_, xe)| {
                                depth_on_tangent(
                                    k,
                                    x,
                                    y,
                                    xe,
                                    ev.normals.at(p / w, p % w),
                                    params.min_view_cos,
                                )
                            })
                    } else {
                        pl.intersect_pixel(k, x, y).map(|(z, _)| z)
                    };
                    if let Some(z) =
                        z.filter(|z| z.is_finite() && *z > median / ratio && *z < median * ratio)
                    {
                        sum += z;
                        cnt += 1;
                    }
                }
                if cnt > 0 {
                    obs[p] = (sum / cnt as f64) as f32;
                    out.plane_observations += 1;
                }
            }
            out.plane = Some(pl);
            if out.plane_observations == 0 {
                out.note = Some("rim plane gave no boundary observation".to_string());
            }
        }
        Err(why) => out.note = Some(format!("no rim plane ({why}); solved as fill")),
    }
    out
}

/// The rim plane of a discontinuous step, fitted to one rim point per 4-neighbour pair
/// (solved source pixel, target pixel); returns the plane, the point count and the
/// points' median depth.
fn rim_plane(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table_n: Option<[f64; 3]>,
    target: &[bool],
    source: &[bool],
    depth: &[f32],
    weak: &[bool],
) -> Result<(Plane, usize, f64), String> {
    let (w, h) = (ev.mask.width(), ev.mask.height());
    let k = &ev.intrinsics;
    let mut pts = Vec::new();
    let mut zs = Vec::new();
    // Well-anchored source pixels only, unless fewer than 3 rim points are left then.
    let strong_pairs = (0..w * h)
        .filter(|&s| source[s] && depth[s] > 0.0 && !weak[s])
        .map(|s| neighbours(s, w, h).filter(|&t| target[t]).count())
        .sum::<usize>();
    let skip_weak = strong_pairs >= 3;
    for s in 0..w * h {
        if !source[s] || depth[s] <= 0.0 || (skip_weak && weak[s]) {
            continue;
        }
        let (y, x) = ((s / w) as f64, (s % w) as f64);
        let xs = k.unproject(x, y, depth[s] as f64);
        for t in neighbours(s, w, h).filter(|&t| target[t]) {
            // The rim point on the edge between s and t: s's tangent plane met by the ray
            // through the midpoint (the pixel centre itself when that is ill-conditioned).
            let (ty, tx) = ((t / w) as f64, (t % w) as f64);
            let n_s = ev.normals.at(s / w, s % w);
            let pt = params
                .subpixel_rim
                .then(|| {
                    let (u, v) = ((x + tx) / 2.0, (y + ty) / 2.0);
                    tangent_point(k, u, v, xs, n_s, params.min_view_cos)
                })
                .flatten()
                .unwrap_or(xs);
            pts.push(pt);
            zs.push(pt[2]);
        }
    }
    if pts.len() < 3 {
        return Err(format!("{} rim point(s) with known depth", pts.len()));
    }
    zs.sort_by(f64::total_cmp);
    let median = zs[zs.len() / 2];
    let fitted = match table_n {
        Some(nrm) => fit_plane_with_normal_ransac(&pts, nrm, &params.ransac)
            .ok()
            .filter(|res| res.num_inliers() * 2 >= pts.len())
            .and_then(|res| res.model),
        None => None,
    };
    let plane = match fitted {
        Some(p) => p,
        None => {
            let p = fit_plane_ransac(&pts, &params.ransac)
                .map_err(|e| e.to_string())?
                .model
                .ok_or("RANSAC found no rim plane")?;
            // A container's rim is parallel to the table it stands on: a free fit far
            // from that is a degenerate sample (e.g. only the near arc of the rim).
            if let Some(t) = table_n.and_then(|n| Plane::try_new(n, 0.0).ok())
                && p.angle_to(&t) > params.max_rim_tilt_rad
            {
                return Err(format!(
                    "free rim plane tilted {:.0}° from the table",
                    p.angle_to(&t).to_degrees()
                ));
            }
            p
        }
    };
    Ok((plane, pts.len(), median))
}

/// Whether the (unit-z) ray `r` sees a surface of normal `n` at an angle whose cosine is
/// at least `min_cos`, i.e. not grazing.
fn well_viewed(r: [f64; 3], n: [f64; 3], min_cos: f64) -> Option<f64> {
    let rn = dot(r, n);
    let (lr, ln) = (dot(r, r).sqrt(), dot(n, n).sqrt());
    (ln > 0.5 && rn.abs() >= min_cos * lr * ln).then_some(rn)
}

/// The point where the ray through `(u, v)` meets the plane through `x0` with normal `n`
/// (a pixel's tangent plane); `None` if the normal is invalid or the view grazing.
fn tangent_point(
    k: &Intrinsics,
    u: f64,
    v: f64,
    x0: [f64; 3],
    n: [f32; 3],
    min_cos: f64,
) -> Option<[f64; 3]> {
    let n = n.map(|c| c as f64);
    let r = k.ray(u, v);
    let rn = well_viewed(r, n, min_cos)?;
    let t = dot(x0, n) / rn;
    (t.is_finite() && t > 0.0).then(|| r.map(|c| c * t))
}

/// Depth of pixel `(x, y)` on the plane through `x0` with normal `n` (its tangent plane).
fn depth_on_tangent(
    k: &Intrinsics,
    x: f64,
    y: f64,
    x0: [f64; 3],
    n: [f32; 3],
    min_cos: f64,
) -> Option<f64> {
    tangent_point(k, x, y, x0, n, min_cos).map(|p| p[2])
}
