//! Whitted-style ray tracing (Whitted, "An Improved Illumination Model for Shaded
//! Display", CACM 1980) of the transparent scene, and the per-pixel records the labels
//! and the sensor model are made from.
//!
//! At every glass or plastic interface the exact unpolarised Fresnel reflectance of a
//! dielectric (Hecht, *Optics*, §4.6) splits the path: the refracted ray (Snell's law)
//! continues the main path for up to `max_bounces` interfaces, the reflected ray is traced
//! as a full sub-path at the first `reflection_bounces` levels and shaded from the room
//! alone deeper down. Inside the material, light is attenuated by Beer–Lambert absorption.
//! Diffuse surfaces get Lambert shading from point lights with shadow rays (a container in
//! the way passes 72 % of the light) plus an ambient term; the ceiling and a window emit,
//! so the glass shows bright reflections. Total internal reflection continues the path.
//!
//! The first hit of each primary ray is the ground truth: the opaque twin has the same
//! geometry, so its depth, normal, instance and surface part are those of the first hit.

use crate::config::RenderConfig;
use crate::math::Ray;
use crate::scene::{Hit, Scene, Surface};
use crate::shape::Part;
use a4t_core::RgbImage;
use a4t_core::geometry::Vec3;
use rayon::prelude::*;

/// What one pixel saw.
#[derive(Debug, Clone, Copy, Default)]
pub struct PixelRecord {
    /// Ground-truth depth (z along the optical axis, metres); 0 when nothing was hit.
    pub depth: f32,
    /// Ground-truth normal in the camera frame (OpenCV), unit, facing the camera.
    pub normal: [f32; 3],
    /// 0 background, k = container k−1 of the scene.
    pub instance: u8,
    /// Surface part of the container hit first.
    pub part: Option<Part>,
    /// Height of the first hit in the container's frame (z), metres.
    pub local_z: f32,
    /// First hit is the table top.
    pub on_table: bool,
    /// Height of the first hit above the table plane, metres.
    pub height: f32,
    /// The first hit is a painted mark (diffuse, on a container).
    pub painted: bool,
    /// Cosine of the incidence angle at the first hit.
    pub cos_incidence: f32,
    /// Fresnel reflectance at the first hit (containers only).
    pub fresnel: f32,
    /// Depth (camera z) of the first diffuse surface along the refracted path; 0 if the
    /// path ended on an emitter or ran out of bounces.
    pub through_depth: f32,
    /// Depth (camera z) of the last point where the refracted path left a container (the
    /// back wall as seen through the object); 0 if none.
    pub back_depth: f32,
    /// Image distance (pixels) between where the refracted path lands and where the
    /// straight line would have landed: how much the glass distorts the background here.
    pub shift_px: f32,
    /// Luminance of the albedo of the first diffuse surface along the path.
    pub albedo_lum: f32,
}

/// Unpolarised Fresnel reflectance of a dielectric interface for incidence cosine
/// `cos_i > 0` and relative index `eta = n1 / n2` (Hecht, Optics, eqs. 4.42–4.43);
/// 1 under total internal reflection.
pub fn fresnel(cos_i: f64, eta: f64) -> f64 {
    let sin_t2 = eta * eta * (1.0 - cos_i * cos_i);
    if sin_t2 >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (eta * cos_t - cos_i) / (eta * cos_t + cos_i);
    0.5 * (rs * rs + rp * rp)
}

/// Refracted direction of unit `d` at a surface with unit normal `n` facing the incoming
/// ray (`d·n < 0`), relative index `eta = n1/n2` (Snell); `None` under total internal reflection.
pub fn refract(d: Vec3, n: Vec3, eta: f64) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let sin_t2 = eta * eta * (1.0 - cos_i * cos_i);
    if sin_t2 >= 1.0 {
        return None;
    }
    Some((d * eta + n * (eta * cos_i - (1.0 - sin_t2).sqrt())).norm())
}

fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - n * (2.0 * d.dot(n))
}

/// What the main (transmitted) path of a primary ray met.
#[derive(Debug, Clone, Copy, Default)]
struct PathInfo {
    fresnel0: f64,
    diffuse_point: Option<Vec3>,
    last_exit: Option<Vec3>,
    albedo_lum: f64,
}

struct Tracer<'a> {
    scene: &'a Scene,
    cfg: &'a RenderConfig,
}

const OFFSET: f64 = 1e-6;

impl Tracer<'_> {
    /// Lambert shading of a diffuse hit; `shadows` = cast shadow rays.
    fn shade_diffuse(&self, h: &Hit, albedo: Vec3, shadows: bool) -> Vec3 {
        let s = self.scene;
        let mut e = Vec3::splat(s.ambient);
        let p = h.p + h.n * OFFSET;
        for l in &s.lights {
            let to = l.pos - p;
            let d2 = to.dot(to);
            let cos = h.n.dot(to) / d2.sqrt();
            if cos <= 0.0 {
                continue;
            }
            let vis = if shadows { s.visibility(p, l) } else { 1.0 };
            e = e + l.intensity * (cos * vis / d2);
        }
        albedo.hadamard(e) + s.emission(h)
    }

    /// Radiance of the room seen along `ray` without containers (deep reflections).
    fn room_radiance(&self, ray: &Ray) -> Vec3 {
        match self.scene.intersect_static(ray) {
            Some(h) => {
                let a = self.scene.albedo(&h);
                self.shade_diffuse(&h, a, false)
            }
            None => self.scene.ceiling_emission,
        }
    }

    /// Radiance along `ray`; `first` is its already computed first hit, `level` the
    /// reflection depth, `info` collects the main path's facts for the sensor model.
    fn radiance(
        &self,
        mut ray: Ray,
        first: Option<Hit>,
        level: u32,
        mut info: Option<&mut PathInfo>,
    ) -> Vec3 {
        let s = self.scene;
        let mut col = Vec3::default();
        let mut thr = Vec3::splat(1.0);
        let mut hit = first.or_else(|| s.intersect(&ray));
        for bounce in 0..self.cfg.max_bounces {
            let Some(h) = hit else {
                col = col + thr.hadamard(s.ceiling_emission);
                break;
            };
            let Surface::Object(k) = h.surface else {
                let a = s.albedo(&h);
                col = col + thr.hadamard(self.shade_diffuse(&h, a, true));
                if let Some(i) = info.as_deref_mut() {
                    if h.surface != Surface::Ceiling && s.emission(&h).max_comp() == 0.0 {
                        i.diffuse_point = Some(h.p);
                    }
                    i.albedo_lum = luminance(a);
                }
                break;
            };
            if s.painted(&h) {
                let n = if h.n.dot(ray.d) < 0.0 { h.n } else { -h.n };
                let hh = Hit { n, ..h };
                let a = Vec3::new(0.8, 0.8, 0.78);
                col = col + thr.hadamard(self.shade_diffuse(&hh, a, true));
                if let Some(i) = info.as_deref_mut() {
                    i.diffuse_point = Some(h.p);
                    i.albedo_lum = luminance(a);
                }
                break;
            }
            let obj = &s.objects[k];
            let entering = ray.d.dot(h.ng) < 0.0;
            if !entering {
                if let Some(i) = info.as_deref_mut() {
                    i.last_exit = Some(h.p);
                }
                // Travelled h.t inside the material.
                let a = obj.absorption * h.t;
                thr = thr.hadamard(Vec3::new((-a.x).exp(), (-a.y).exp(), (-a.z).exp()));
            }
            let (eta, mut nf, ngf) = if entering {
                (1.0 / obj.spec.ior, h.n, h.ng)
            } else {
                (obj.spec.ior, -h.n, -h.ng)
            };
            if ray.d.dot(nf) >= 0.0 {
                nf = ngf;
            }
            let cos_i = (-ray.d.dot(nf)).clamp(0.0, 1.0);
            let f = fresnel(cos_i, eta);
            if let (0, Some(i)) = (bounce, info.as_deref_mut()) {
                i.fresnel0 = f;
            }
            let rdir = reflect(ray.d, nf);
            let rray = Ray {
                o: h.p + ngf * OFFSET,
                d: rdir,
            };
            // Glints: the lights mirrored in the glass (Phong lobe, exponent 400).
            for l in &s.lights {
                let to = (l.pos - h.p).norm();
                let c = rdir.dot(to);
                if c > 0.97 {
                    col = col + thr.hadamard(l.intensity) * (f * 30.0 * c.powi(400));
                }
            }
            match refract(ray.d, nf, eta) {
                Some(tdir) => {
                    if f > 0.004 {
                        let rc = if level < self.cfg.reflection_bounces {
                            self.radiance(rray, None, level + 1, None)
                        } else {
                            self.room_radiance(&rray)
                        };
                        col = col + thr.hadamard(rc) * f;
                    }
                    thr = thr * (1.0 - f);
                    ray = Ray {
                        o: h.p - ngf * OFFSET,
                        d: tdir,
                    };
                }
                None => ray = rray,
            }
            if thr.max_comp() < 0.01 {
                break;
            }
            hit = s.intersect(&ray);
            if bounce + 1 == self.cfg.max_bounces {
                col = col + thr.hadamard(self.room_radiance(&ray));
            }
        }
        col
    }
}

fn luminance(c: Vec3) -> f64 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
fn srgb(v: f64) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Renders the scene: the 8-bit colour image and one record per pixel (row-major).
pub fn render(scene: &Scene, cfg: &RenderConfig) -> (RgbImage, Vec<PixelRecord>) {
    let k = scene.intrinsics;
    let (w, h) = (k.width, k.height);
    let tracer = Tracer { scene, cfg };
    let rows: Vec<(Vec<u8>, Vec<PixelRecord>)> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut rgb = Vec::with_capacity(w * 3);
            let mut recs = Vec::with_capacity(w);
            for x in 0..w {
                let (c, r) = pixel(&tracer, x as f64, y as f64);
                let e = scene.exposure;
                // Exponential tone curve 1 − e^(−x): keeps highlights without clipping.
                for v in [c.x, c.y, c.z] {
                    rgb.push(srgb(1.0 - (-v * e).exp()));
                }
                recs.push(r);
            }
            (rgb, recs)
        })
        .collect();
    let mut data = Vec::with_capacity(w * h * 3);
    let mut recs = Vec::with_capacity(w * h);
    for (a, b) in rows {
        data.extend_from_slice(&a);
        recs.extend_from_slice(&b);
    }
    let img = RgbImage::try_new(k.size(), data).expect("w*h*3 bytes by construction");
    (img, recs)
}

fn pixel(tracer: &Tracer, x: f64, y: f64) -> (Vec3, PixelRecord) {
    let s = tracer.scene;
    let (ray, _) = s.camera_ray(x, y);
    let first = s.intersect(&ray);
    let mut rec = PixelRecord::default();
    let mut info = PathInfo::default();
    let col = tracer.radiance(ray, first, 0, Some(&mut info));
    let Some(h) = first else {
        return (col, rec);
    };
    let pc = s.cam_from_world.point(h.p);
    rec.depth = pc.z as f32;
    // Normal facing the camera: shading normal unless it disagrees with the view.
    let mut n = s.cam_from_world.vector(h.n);
    let ng = s.cam_from_world.vector(h.ng);
    let view = pc.norm();
    if ng.dot(view) > 0.0 {
        // Seen from the inside of a plane's back: cannot happen for a closed room, but
        // keep the convention regardless.
        n = -n;
    }
    if n.dot(view) >= -1e-6 {
        n = if ng.dot(view) < 0.0 { ng } else { -ng };
    }
    rec.normal = [n.x as f32, n.y as f32, n.z as f32];
    rec.cos_incidence = (-n.dot(view)).clamp(0.0, 1.0) as f32;
    rec.height = h.p.z as f32;
    rec.on_table = h.surface == Surface::Table;
    if let Surface::Object(k) = h.surface {
        rec.instance = k as u8 + 1;
        rec.part = h.part;
        rec.local_z = h.local.z as f32;
        rec.painted = s.painted(&h);
        rec.fresnel = info.fresnel0 as f32;
        if let Some(p) = info.last_exit {
            rec.back_depth = s.cam_from_world.point(p).z as f32;
        }
        if let Some(p) = info.diffuse_point {
            let q = s.cam_from_world.point(p);
            rec.through_depth = q.z as f32;
            // Where the straight line (no refraction) would have met the room.
            if let (Some(st), Some(a)) = (s.intersect_static(&ray), s.intrinsics.project(q.arr())) {
                let sc = s.cam_from_world.point(st.p);
                if let Some(b) = s.intrinsics.project(sc.arr()) {
                    rec.shift_px = ((a.0 - b.0).hypot(a.1 - b.1)) as f32;
                }
            }
        }
    } else if info.diffuse_point.is_some() {
        rec.through_depth = rec.depth;
    }
    rec.albedo_lum = info.albedo_lum as f32;
    (col, rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_fresnel_reference_values() {
        // Normal incidence air→glass: ((1 − 1.5)/(1 + 1.5))² = 0.04.
        assert!((fresnel(1.0, 1.0 / 1.5) - 0.04).abs() < 1e-12);
        // Brewster angle: rp = 0, F = rs²/2; at tan θ = 1.5, F = 0.0739 (Hecht, Fig. 4.25).
        let th = 1.5f64.atan();
        assert!((fresnel(th.cos(), 1.0 / 1.5) - 0.073_9).abs() < 2e-4);
        // Past the critical angle from inside glass: total reflection.
        assert_eq!(fresnel(0.5, 1.5), 1.0);
    }

    #[test]
    fn test_refraction_obeys_snell() {
        let th = 0.6f64;
        let d = Vec3::new(th.sin(), 0.0, -th.cos());
        let t = refract(d, Vec3::new(0.0, 0.0, 1.0), 1.0 / 1.5).unwrap();
        assert!((t.x - th.sin() / 1.5).abs() < 1e-12 && t.z < 0.0);
    }
}
