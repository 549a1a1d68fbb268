//! Opaque distractors: boxes and upright cylinders standing on the table around the
//! containers, each with its own procedural texture. Real tables hold more than glass
//! (ClearGrasp's real frames: cases, notebooks, wallets); a network that has only ever
//! seen glass on a bare table learns that whatever stands on it is glass (issue #15).
//! They are diffuse like the table, label as background (instance 0), and cast shadows.
//!
//! Object frame: origin at the centre of the footprint on the table top, z up.

use crate::config::{DistractorsConfig, MaterialsConfig};
use crate::math::{Ray, SceneRng};
use crate::scene::Texture;
use a4t_core::geometry::{Iso3, Vec3};

/// A distractor's solid, in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DistractorShape {
    /// `|x| ≤ half[0]`, `|y| ≤ half[1]`, `0 ≤ z ≤ height`.
    Box {
        /// Half extents along x and y, metres.
        half: [f64; 2],
        /// Height, metres.
        height: f64,
    },
    /// `x² + y² ≤ radius²`, `0 ≤ z ≤ height`.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Height, metres.
        height: f64,
    },
}

impl DistractorShape {
    /// Radius of the footprint's circumscribed circle, metres.
    pub fn footprint_radius(&self) -> f64 {
        match *self {
            DistractorShape::Box { half, .. } => half[0].hypot(half[1]),
            DistractorShape::Cylinder { radius, .. } => radius,
        }
    }

    /// Nearest entry of the local ray into the solid with `t ∈ (eps, tmax)`, and the
    /// outward normal there (the slab method for the box, Kay & Kajiya, SIGGRAPH 1986;
    /// the quadratic for the cylinder's side and the planes of its caps).
    pub fn intersect(&self, r: &Ray, eps: f64, tmax: f64) -> Option<(f64, Vec3)> {
        match *self {
            DistractorShape::Box { half, height } => {
                let lo = [-half[0], -half[1], 0.0];
                let hi = [half[0], half[1], height];
                let (o, d) = (r.o.arr(), r.d.arr());
                let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
                let mut axis = 0usize;
                let mut sign = -1.0;
                for k in 0..3 {
                    if d[k].abs() < 1e-15 {
                        if o[k] < lo[k] || o[k] > hi[k] {
                            return None;
                        }
                        continue;
                    }
                    let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
                    let (near, far, s) = if a < b { (a, b, -1.0) } else { (b, a, 1.0) };
                    if near > t0 {
                        t0 = near;
                        axis = k;
                        sign = s;
                    }
                    t1 = t1.min(far);
                }
                if t0 > t1 || t0 <= eps || t0 >= tmax {
                    return None;
                }
                let mut n = [0.0; 3];
                n[axis] = sign;
                Some((t0, Vec3::from_arr(n)))
            }
            DistractorShape::Cylinder { radius, height } => {
                let mut best: Option<(f64, Vec3)> = None;
                let mut consider = |t: f64, n: Vec3| {
                    if t > eps && t < tmax && best.is_none_or(|b| t < b.0) {
                        best = Some((t, n));
                    }
                };
                let (o, d) = (r.o, r.d);
                let a = d.x * d.x + d.y * d.y;
                if a > 1e-15 {
                    let b = o.x * d.x + o.y * d.y;
                    let c = o.x * o.x + o.y * o.y - radius * radius;
                    let disc = b * b - a * c;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let z = o.z + t * d.z;
                        if (0.0..=height).contains(&z) {
                            let p = o + d * t;
                            consider(t, Vec3::new(p.x / radius, p.y / radius, 0.0));
                        }
                    }
                }
                if d.z.abs() > 1e-15 {
                    for (z, nz) in [(height, 1.0), (0.0, -1.0)] {
                        let t = (z - o.z) / d.z;
                        let p = o + d * t;
                        if p.x * p.x + p.y * p.y <= radius * radius && (o.z - z) * nz > 0.0 {
                            consider(t, Vec3::new(0.0, 0.0, nz));
                        }
                    }
                }
                best
            }
        }
    }
}

/// A distractor placed in the scene.
#[derive(Debug, Clone)]
pub struct Distractor {
    /// Its solid.
    pub shape: DistractorShape,
    /// `world_from_object`.
    pub world_from_obj: Iso3,
    /// `object_from_world`.
    pub obj_from_world: Iso3,
    /// Its albedo pattern.
    pub tex: Texture,
}

impl Distractor {
    /// Nearest hit of a world ray with `t ∈ (eps, tmax)`: the distance, the world normal and
    /// the local point.
    pub fn intersect(&self, ray: &Ray, eps: f64, tmax: f64) -> Option<(f64, Vec3, Vec3)> {
        let lr = Ray {
            o: self.obj_from_world.point(ray.o),
            d: self.obj_from_world.vector(ray.d),
        };
        let (t, n) = self.shape.intersect(&lr, eps, tmax)?;
        Some((t, self.world_from_obj.vector(n), lr.o + lr.d * t))
    }

    /// Albedo at a local point on the face whose outward local normal is `n`: the texture
    /// laid on the face's own two axes (around the side for a cylinder).
    pub fn albedo(&self, local: Vec3, n: Vec3) -> Vec3 {
        let (s, t) = if n.z.abs() > 0.5 {
            (local.x, local.y)
        } else {
            match self.shape {
                DistractorShape::Box { .. } if n.x.abs() > 0.5 => (local.y, local.z),
                DistractorShape::Box { .. } => (local.x, local.z),
                DistractorShape::Cylinder { radius, .. } => {
                    (radius * local.y.atan2(local.x), local.z)
                }
            }
        };
        self.tex.albedo(s, t)
    }
}

/// Stands `cfg.count` distractors on the table, each at a spot drawn (up to 100 tries)
/// at a distance within `cfg.placement_radius_m` of the table's origin, inside the table
/// top, clear of the containers' footprints (`footprints`: centre x, y and radius) and of
/// the distractors placed before by `min_gap_m`; one without a spot is dropped.
pub fn place_distractors(
    cfg: &DistractorsConfig,
    materials: &MaterialsConfig,
    footprints: &[(f64, f64, f64)],
    table_half: [f64; 2],
    min_gap_m: f64,
    rng: &mut SceneRng,
) -> Vec<Distractor> {
    let n = rng.int(cfg.count[0], cfg.count[1]) as usize;
    let mut placed: Vec<(f64, f64, f64)> = footprints.to_vec();
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let height = rng.in_range(cfg.height_m);
        let shape = if rng.f64() < cfg.box_fraction {
            DistractorShape::Box {
                half: [rng.in_range(cfg.box_half_m), rng.in_range(cfg.box_half_m)],
                height,
            }
        } else {
            DistractorShape::Cylinder {
                radius: rng.in_range(cfg.cylinder_radius_m),
                height,
            }
        };
        let base = Vec3::new(
            rng.in_range(cfg.colour[0]),
            rng.in_range(cfg.colour[1]),
            rng.in_range(cfg.colour[2]),
        );
        let tex = Texture::random(rng, base, true, materials);
        let r = shape.footprint_radius();
        let mut spot = None;
        for _ in 0..100 {
            let a = rng.range(0.0, std::f64::consts::TAU);
            let d = rng.in_range(cfg.placement_radius_m);
            let (x, y) = (d * a.cos(), d * a.sin());
            let on_table = x.abs() + r <= table_half[0] && y.abs() + r <= table_half[1];
            if on_table
                && placed
                    .iter()
                    .all(|&(px, py, pr)| (x - px).hypot(y - py) >= r + pr + min_gap_m)
            {
                spot = Some((x, y));
                break;
            }
        }
        let yaw = rng.range(0.0, std::f64::consts::TAU);
        let Some((x, y)) = spot else { continue };
        placed.push((x, y, r));
        let (s, c) = yaw.sin_cos();
        let world_from_obj = Iso3 {
            r: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            t: Vec3::new(x, y, 0.0),
        };
        out.push(Distractor {
            shape,
            obj_from_world: world_from_obj.inverse(),
            world_from_obj,
            tex,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f64; 3], d: [f64; 3]) -> Ray {
        Ray {
            o: Vec3::from_arr(o),
            d: Vec3::from_arr(d).norm(),
        }
    }

    #[test]
    fn test_box_and_cylinder_hits_by_hand() {
        let b = DistractorShape::Box {
            half: [0.05, 0.02],
            height: 0.1,
        };
        // From −x at mid-height: enters the x = −0.05 face, 0.45 m away.
        let (t, n) = b
            .intersect(&ray([-0.5, 0.0, 0.05], [1.0, 0.0, 0.0]), 1e-9, 10.0)
            .unwrap();
        assert!((t - 0.45).abs() < 1e-12 && n.arr() == [-1.0, 0.0, 0.0]);
        // From above: the top at z = 0.1.
        let (t, n) = b
            .intersect(&ray([0.01, 0.0, 1.0], [0.0, 0.0, -1.0]), 1e-9, 10.0)
            .unwrap();
        assert!((t - 0.9).abs() < 1e-12 && n.arr() == [0.0, 0.0, 1.0]);
        // Passing beside it, or stopped short by tmax.
        assert!(
            b.intersect(&ray([-0.5, 0.03, 0.05], [1.0, 0.0, 0.0]), 1e-9, 10.0)
                .is_none()
        );
        assert!(
            b.intersect(&ray([-0.5, 0.0, 0.05], [1.0, 0.0, 0.0]), 1e-9, 0.4)
                .is_none()
        );
        let c = DistractorShape::Cylinder {
            radius: 0.03,
            height: 0.08,
        };
        // From −y, level: the side at y = −0.03, normal −y.
        let (t, n) = c
            .intersect(&ray([0.0, -1.0, 0.04], [0.0, 1.0, 0.0]), 1e-9, 10.0)
            .unwrap();
        assert!((t - 0.97).abs() < 1e-12);
        assert!((n.y + 1.0).abs() < 1e-12 && n.x.abs() < 1e-12);
        // Down at 45° onto the top cap: enters at z = 0.08 inside the radius.
        let (t, n) = c
            .intersect(&ray([-0.1, 0.0, 0.18], [1.0, 0.0, -1.0]), 1e-9, 10.0)
            .unwrap();
        assert!((t - 0.1 * 2f64.sqrt()).abs() < 1e-12 && n.z == 1.0, "{t}");
        // Above the top, going level: misses.
        assert!(
            c.intersect(&ray([-1.0, 0.0, 0.09], [1.0, 0.0, 0.0]), 1e-9, 10.0)
                .is_none()
        );
    }
}
