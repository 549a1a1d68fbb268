//! The scene model: a room with a textured table, containers standing on it, point lights
//! and a camera looking down at the containers; plus ray/scene intersection.
//!
//! World frame = table frame: origin at the centre of the table top, z up, metres. The
//! room is the inside of the box `|x| ≤ rx, |y| ≤ ry, z_floor ≤ z ≤ z_ceiling`; the table
//! top is the rectangle `|x| ≤ hx, |y| ≤ hy` at `z = 0`, seen from above.

use crate::config::{MaterialsConfig, SynthConfig};
use crate::distractor::{Distractor, place_distractors};
use crate::math::{Ray, SceneRng, fbm, hash01, value_noise};
use crate::mesh::{Mesh, container_mesh, ray_hits_box};
use crate::shape::{ContainerSpec, Part};
use a4t_core::geometry::{Iso3, Vec3};
use a4t_core::{ImageSize, Intrinsics};

/// A procedural albedo pattern (linear RGB).
#[derive(Debug, Clone)]
pub enum Texture {
    /// Wood: rings around a hidden axis, perturbed by noise.
    Wood {
        /// Light colour.
        a: Vec3,
        /// Dark colour.
        b: Vec3,
        /// Rings per metre.
        freq: f64,
        /// Noise key.
        key: u64,
    },
    /// Square tiles with grout lines and per-tile shade.
    Tiles {
        /// Tile colour.
        a: Vec3,
        /// Grout colour.
        grout: Vec3,
        /// Tile size, metres.
        size: f64,
        /// Noise key.
        key: u64,
    },
    /// Fractal noise between two colours (stone, fabric).
    Noise {
        /// First colour.
        a: Vec3,
        /// Second colour.
        b: Vec3,
        /// Features per metre.
        freq: f64,
        /// Noise key.
        key: u64,
    },
    /// Stripes (wallpaper, cloth).
    Stripes {
        /// First colour.
        a: Vec3,
        /// Second colour.
        b: Vec3,
        /// Stripes per metre.
        freq: f64,
    },
}

impl Texture {
    /// Albedo at surface coordinates `(s, t)` (metres).
    pub fn albedo(&self, s: f64, t: f64) -> Vec3 {
        match *self {
            Texture::Wood { a, b, freq, key } => {
                let n = fbm(key, s * 4.0, t * 12.0, 3);
                let r = ((t + 0.3 * n) * freq + 2.0 * n).fract();
                let w = (r * std::f64::consts::TAU).sin() * 0.5 + 0.5;
                let grain = value_noise(key ^ 1, s * 120.0, t * 4.0) * 0.12;
                a.lerp(b, (w * w).min(1.0)) * (0.92 + grain)
            }
            Texture::Tiles {
                a,
                grout,
                size,
                key,
            } => {
                let (u, v) = (s / size, t / size);
                let (fu, fv) = (u - u.floor(), v - v.floor());
                let g = 0.04;
                if fu < g || fv < g {
                    grout
                } else {
                    let h = hash01(key, u.floor() as i64, v.floor() as i64);
                    a * (0.8 + 0.35 * h) * (0.9 + 0.2 * fbm(key ^ 7, s * 60.0, t * 60.0, 2))
                }
            }
            Texture::Noise { a, b, freq, key } => {
                let n = fbm(key, s * freq, t * freq, 4);
                a.lerp(b, ((n - 0.3) * 2.5).clamp(0.0, 1.0))
            }
            Texture::Stripes { a, b, freq } => {
                if ((s + 0.2 * t) * freq).fract() < 0.5 {
                    a
                } else {
                    b
                }
            }
        }
    }

    /// A random texture of one of the four families, with colours near `base`; its
    /// ranges are `[materials]`'s.
    pub fn random(rng: &mut SceneRng, base: Vec3, allow_wood: bool, m: &MaterialsConfig) -> Self {
        let key = rng.u64();
        let jitter = |rng: &mut SceneRng, c: Vec3| {
            Vec3::new(
                c.x * rng.in_range(m.colour_jitter),
                c.y * rng.in_range(m.colour_jitter),
                c.z * rng.in_range(m.colour_jitter),
            )
            .min(Vec3::splat(m.max_albedo))
        };
        let a = jitter(rng, base);
        let dim = rng.in_range(m.second_colour_dim);
        let b = jitter(rng, base * dim);
        let pick = rng.int(if allow_wood { 0 } else { 1 }, 3);
        match pick {
            0 => Texture::Wood {
                a: Vec3::from_arr(m.wood_light) * rng.in_range(m.wood_light_scale),
                b: Vec3::from_arr(m.wood_dark) * rng.in_range(m.wood_dark_scale),
                freq: rng.in_range(m.wood_rings_per_m),
                key,
            },
            1 => Texture::Tiles {
                a,
                grout: Vec3::splat(rng.in_range(m.tile_grout_grey)),
                size: rng.in_range(m.tile_size_m),
                key,
            },
            2 => Texture::Noise {
                a,
                b,
                freq: rng.in_range(m.noise_features_per_m),
                key,
            },
            _ => Texture::Stripes {
                a,
                b,
                freq: rng.in_range(m.stripes_per_m),
            },
        }
    }
}

/// A container placed in the scene.
#[derive(Debug, Clone)]
pub struct Object {
    /// Its parameters.
    pub spec: ContainerSpec,
    /// Its surface.
    pub mesh: Mesh,
    /// `world_from_object`.
    pub world_from_obj: Iso3,
    /// `object_from_world`.
    pub obj_from_world: Iso3,
    /// Absorption coefficients inside the material, per metre (Beer–Lambert), linear RGB.
    pub absorption: Vec3,
    lo: Vec3,
    hi: Vec3,
}

/// A point light.
#[derive(Debug, Clone, Copy)]
pub struct Light {
    /// Position, world frame.
    pub pos: Vec3,
    /// Linear RGB intensity (irradiance at 1 m).
    pub intensity: Vec3,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The table top.
    Table,
    /// The floor.
    Floor,
    /// A wall of the room.
    Wall,
    /// The ceiling (emissive).
    Ceiling,
    /// Container `k` (0-based index into `Scene::objects`).
    Object(usize),
    /// Opaque distractor `k` (0-based index into `Scene::distractors`).
    Distractor(usize),
}

/// A ray hit.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    /// Ray parameter (distance, the ray's direction is unit).
    pub t: f64,
    /// Point, world frame.
    pub p: Vec3,
    /// Shading normal, world frame (outward of the solid for containers).
    pub n: Vec3,
    /// Geometric normal, world frame (same orientation as `n`).
    pub ng: Vec3,
    /// Surface.
    pub surface: Surface,
    /// Container part, for containers.
    pub part: Option<Part>,
    /// Point in the container's frame, for containers.
    pub local: Vec3,
}

/// A complete scene.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Containers; instance id = index + 1.
    pub objects: Vec<Object>,
    /// Opaque distractors on the table (background in the labels).
    pub distractors: Vec<Distractor>,
    /// Table top half extents (x, y), metres.
    pub table_half: [f64; 2],
    /// Table albedo.
    pub table_tex: Texture,
    /// Floor albedo.
    pub floor_tex: Texture,
    /// Wall albedo.
    pub wall_tex: Texture,
    /// Room half extents (x, y), metres.
    pub room_half: [f64; 2],
    /// Floor height (negative), metres.
    pub z_floor: f64,
    /// Ceiling height, metres.
    pub z_ceiling: f64,
    /// Ceiling radiance.
    pub ceiling_emission: Vec3,
    /// A bright window on the wall `x = +rx`: `(y_min, y_max, z_min, z_max)` and radiance.
    pub window: ([f64; 4], Vec3),
    /// Lights.
    pub lights: Vec<Light>,
    /// Ambient irradiance factor.
    pub ambient: f64,
    /// Exposure before tone mapping.
    pub exposure: f64,
    /// `world_from_camera` (OpenCV camera axes).
    pub world_from_cam: Iso3,
    /// `camera_from_world`.
    pub cam_from_world: Iso3,
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Angle of the optical axis below the horizontal, degrees.
    pub elevation_deg: f64,
}

const EPS: f64 = 1e-7;

/// The table, the room box and their textures, as [`sample_room`] draws them.
struct Room {
    table_half: [f64; 2],
    table_tex: Texture,
    floor_tex: Texture,
    wall_tex: Texture,
    room_half: [f64; 2],
    window: ([f64; 4], Vec3),
}

/// Stands `scene.objects` containers on the table, each at a spot drawn (up to 200 tries)
/// within `scene.placement_radius_m` that keeps `scene.min_gap_m` to those placed before;
/// a container without a spot is dropped. First, because the camera aims at them.
fn place_containers(cfg: &SynthConfig, rng: &mut SceneRng) -> Vec<Object> {
    let sc = &cfg.scene;
    let n_obj = rng.int(sc.objects[0], sc.objects[1]) as usize;
    let mut objects: Vec<Object> = Vec::new();
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    for _ in 0..n_obj {
        let kind = sc.kinds[rng.int(0, sc.kinds.len() as u32 - 1) as usize];
        let scale = rng.in_range(sc.size_scale);
        let spec = ContainerSpec::random(
            kind,
            rng,
            scale,
            cfg.render.glass_ior,
            cfg.render.plastic_ior,
            sc.plastic_fraction,
        );
        let r = spec.footprint_radius();
        let mut spot = None;
        for _ in 0..200 {
            let (a, d) = (rng.range(0.0, std::f64::consts::TAU), rng.f64().sqrt());
            let (x, y) = (
                sc.placement_radius_m * d * a.cos(),
                sc.placement_radius_m * d * a.sin(),
            );
            if placed.iter().all(|&(px, py, pr)| {
                ((x - px).powi(2) + (y - py).powi(2)).sqrt() >= r + pr + sc.min_gap_m
            }) {
                spot = Some((x, y));
                break;
            }
        }
        let Some((x, y)) = spot else { continue };
        placed.push((x, y, r));
        let yaw = rng.range(0.0, std::f64::consts::TAU);
        let (s, c) = yaw.sin_cos();
        let world_from_obj = Iso3 {
            r: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            t: Vec3::new(x, y, 0.0),
        };
        let mesh = container_mesh(&spec, cfg.render.mesh_segments);
        let (lo, hi) = mesh.bounds();
        let m = &cfg.materials;
        let absorption = if spec.glass {
            Vec3::from_arr(m.glass_absorption_per_m) * rng.in_range(m.absorption_scale)
        } else {
            Vec3::from_arr(m.plastic_absorption_per_m) * rng.in_range(m.absorption_scale)
        };
        objects.push(Object {
            spec,
            mesh,
            obj_from_world: world_from_obj.inverse(),
            world_from_obj,
            absorption,
            lo: lo - Vec3::splat(1e-6),
            hi: hi + Vec3::splat(1e-6),
        });
    }
    objects
}

/// Draws the table top, the textures of table, floor and walls (walls are never wood) and
/// the room's extent around the table, then the window on the wall `x = +rx`: the table
/// first, because the room is sized from it and the window placed along the room's wall.
fn sample_room(cfg: &SynthConfig, rng: &mut SceneRng) -> Room {
    let (sc, rm, m) = (&cfg.scene, &cfg.room, &cfg.materials);
    let table_half = [
        rng.in_range(sc.table_half_x_m),
        rng.in_range(sc.table_half_y_m),
    ];
    let channels = |rng: &mut SceneRng, c: [[f64; 2]; 3]| {
        Vec3::new(rng.in_range(c[0]), rng.in_range(c[1]), rng.in_range(c[2]))
    };
    let base = channels(rng, m.table_colour);
    let table_tex = Texture::random(rng, base, true, m);
    let base = Vec3::splat(rng.in_range(m.floor_grey));
    let floor_tex = Texture::random(rng, base, true, m);
    let base = channels(rng, m.wall_colour);
    let wall_tex = Texture::random(rng, base, false, m);
    let room_half = [
        table_half[0] + rng.in_range(rm.margin_x_m),
        table_half[1] + rng.in_range(rm.margin_y_m),
    ];
    let f = rm.window_y_start_fraction;
    let wy = rng.range(room_half[1] * f[0], room_half[1] * f[1]);
    let window = (
        [
            wy,
            wy + rng.in_range(rm.window_width_m),
            rng.in_range(rm.window_bottom_m),
            rng.in_range(rm.window_top_m),
        ],
        Vec3::from_arr(cfg.lights.window_tint) * rng.in_range(cfg.lights.window_radiance),
    );
    Room {
        table_half,
        table_tex,
        floor_tex,
        wall_tex,
        room_half,
        window,
    }
}

/// Draws `render.lights` point lights from `[lights]`. Each light's intensity is shared
/// by their count so that a scene with three lights is about as bright as one with one.
fn sample_lights(cfg: &SynthConfig, rng: &mut SceneRng) -> Vec<Light> {
    let l = &cfg.lights;
    let n_lights = rng.int(cfg.render.lights[0], cfg.render.lights[1]);
    (0..n_lights)
        .map(|_| {
            let warm = rng.in_range(l.warmth);
            Light {
                pos: Vec3::new(
                    rng.in_range(l.position_x_m),
                    rng.in_range(l.position_y_m),
                    rng.in_range(l.height_m),
                ),
                intensity: Vec3::new(1.0 + warm, 1.0, 1.0 - warm)
                    * (rng.in_range(l.intensity) / n_lights as f64 * l.intensity_gain),
            }
        })
        .collect()
}

/// Aims the camera at the containers' centre (`camera.look_at_height_fraction` of their
/// mean height up, jittered, never below the table) from the configured elevation,
/// distance and roll, at a uniform azimuth; returns `world_from_camera` (OpenCV camera
/// axes) and the elevation in radians. After the containers, because it looks at them.
fn place_camera(cfg: &SynthConfig, objects: &[Object], rng: &mut SceneRng) -> (Iso3, f64) {
    let cam = &cfg.camera;
    let (mut cx, mut cy, mut ch) = (0.0, 0.0, 0.0);
    for o in objects {
        cx += o.world_from_obj.t.x;
        cy += o.world_from_obj.t.y;
        ch += o.spec.height;
    }
    let n = objects.len().max(1) as f64;
    let j = cam.look_at_jitter_m;
    let f = cam.look_at_height_fraction;
    let look = Vec3::new(
        cx / n + rng.range(-j, j),
        cy / n + rng.range(-j, j),
        f * ch / n + rng.range(-j, j).max(-f * ch / n),
    );
    let el = rng.in_range(cam.elevation_deg).to_radians();
    let az = rng.range(0.0, std::f64::consts::TAU);
    let dist = rng.in_range(cam.distance_m);
    let fwd = Vec3::new(-el.cos() * az.cos(), -el.cos() * az.sin(), -el.sin());
    let eye = look - fwd * dist;
    let right0 = fwd.cross(Vec3::new(0.0, 0.0, 1.0)).norm();
    let down0 = fwd.cross(right0);
    let roll = rng.range(-cam.max_roll_deg, cam.max_roll_deg).to_radians();
    let (sr, cr) = roll.sin_cos();
    let right = right0 * cr + down0 * sr;
    let down = down0 * cr - right0 * sr;
    let world_from_cam = Iso3 {
        r: [
            [right.x, down.x, fwd.x],
            [right.y, down.y, fwd.y],
            [right.z, down.z, fwd.z],
        ],
        t: eye,
    };
    (world_from_cam, el)
}

/// Floor and ceiling heights `(z_floor, z_ceiling)`. They belong to the room but are drawn
/// after the camera: that is where the generator has always drawn them, and moving a draw
/// would change every scene of a seed.
fn sample_room_heights(cfg: &SynthConfig, rng: &mut SceneRng) -> (f64, f64) {
    let rm = &cfg.room;
    (
        -rng.in_range(rm.floor_depth_m),
        rng.in_range(rm.ceiling_height_m),
    )
}

/// Ceiling radiance, ambient factor and exposure `(ceiling_emission, ambient, exposure)`,
/// drawn last for the same reason as [`sample_room_heights`].
fn sample_light_levels(cfg: &SynthConfig, rng: &mut SceneRng) -> (Vec3, f64, f64) {
    let ceiling_emission = Vec3::splat(rng.in_range(cfg.lights.ceiling_radiance));
    let ambient = rng.in_range(cfg.lights.ambient);
    let exposure = rng.in_range(cfg.render.exposure);
    (ceiling_emission, ambient, exposure)
}

impl Scene {
    /// Draws a scene from `rng` following `cfg`, phase by phase. The phases run in the
    /// order in which they consume the scene's random stream; that order is part of the
    /// output (the same seed gives byte-identical files), so reordering a draw changes
    /// every scene.
    pub fn random(cfg: &SynthConfig, rng: &mut SceneRng) -> Scene {
        let objects = place_containers(cfg, rng);
        let room = sample_room(cfg, rng);
        let lights = sample_lights(cfg, rng);
        let (world_from_cam, el) = place_camera(cfg, &objects, rng);
        let (z_floor, z_ceiling) = sample_room_heights(cfg, rng);
        let (ceiling_emission, ambient, exposure) = sample_light_levels(cfg, rng);
        // Last, and only when configured: without distractors the stream is drawn as before.
        let distractors = if cfg.distractors.count[1] > 0 {
            let footprints: Vec<(f64, f64, f64)> = objects
                .iter()
                .map(|o| {
                    (
                        o.world_from_obj.t.x,
                        o.world_from_obj.t.y,
                        o.spec.footprint_radius(),
                    )
                })
                .collect();
            place_distractors(
                &cfg.distractors,
                &cfg.materials,
                &footprints,
                room.table_half,
                cfg.scene.min_gap_m,
                rng,
            )
        } else {
            Vec::new()
        };
        let intrinsics = Intrinsics::d415_like(ImageSize::new(cfg.image.width, cfg.image.height));
        Scene {
            objects,
            distractors,
            table_half: room.table_half,
            table_tex: room.table_tex,
            floor_tex: room.floor_tex,
            wall_tex: room.wall_tex,
            room_half: room.room_half,
            z_floor,
            z_ceiling,
            ceiling_emission,
            window: room.window,
            lights,
            ambient,
            exposure,
            cam_from_world: world_from_cam.inverse(),
            world_from_cam,
            intrinsics,
            elevation_deg: el.to_degrees(),
        }
    }

    /// The camera ray through pixel `(x, y)` (pixel centres at integer coordinates), world
    /// frame, and its unit-depth direction in the camera frame.
    pub fn camera_ray(&self, x: f64, y: f64) -> (Ray, Vec3) {
        let k = &self.intrinsics;
        let dc = Vec3::from_arr(k.ray(x, y));
        (
            Ray {
                o: self.world_from_cam.t,
                d: self.world_from_cam.vector(dc).norm(),
            },
            dc,
        )
    }

    /// Nearest hit of the room, the table and the containers.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut best = self.intersect_static(ray);
        let tmax = best.map_or(f64::INFINITY, |h| h.t);
        if let Some(h) = self.intersect_objects(ray, tmax) {
            best = Some(h);
        }
        best
    }

    /// Nearest container hit closer than `tmax`.
    pub fn intersect_objects(&self, ray: &Ray, mut tmax: f64) -> Option<Hit> {
        let mut best = None;
        for (k, o) in self.objects.iter().enumerate() {
            let lr = Ray {
                o: o.obj_from_world.point(ray.o),
                d: o.obj_from_world.vector(ray.d),
            };
            if !aabb_hit(o.lo, o.hi, &lr, tmax) {
                continue;
            }
            if let Some(h) = o.mesh.intersect(&lr, EPS, tmax) {
                tmax = h.t;
                let tri = &o.mesh.tris[h.tri];
                let mut n = tri.shading_normal(h.u, h.v);
                let ng = tri.geometric_normal();
                if n.dot(ng) <= 0.0 {
                    n = ng;
                }
                let local = lr.o + lr.d * h.t;
                best = Some(Hit {
                    t: h.t,
                    p: ray.o + ray.d * h.t,
                    n: o.world_from_obj.vector(n),
                    ng: o.world_from_obj.vector(ng),
                    surface: Surface::Object(k),
                    part: Some(tri.part),
                    local,
                });
            }
        }
        best
    }

    /// Hit of the room and the table only (no containers).
    pub fn intersect_static(&self, ray: &Ray) -> Option<Hit> {
        let (o, d) = (ray.o, ray.d);
        let mut best: Option<(f64, Surface, Vec3)> = None;
        let mut consider = |t: f64, s: Surface, n: Vec3| {
            if t > EPS && best.is_none_or(|b| t < b.0) {
                best = Some((t, s, n));
            }
        };
        // A ray leaving a container through its base starts a hair below z = 0 (the
        // origin offset): it still meets the table right there.
        if o.z > -1e-4 && d.z < 0.0 {
            let t = (-o.z / d.z).max(2.0 * EPS);
            let p = o + d * t;
            if p.x.abs() <= self.table_half[0] && p.y.abs() <= self.table_half[1] {
                consider(t, Surface::Table, Vec3::new(0.0, 0.0, 1.0));
            }
        }
        let [rx, ry] = self.room_half;
        if d.x > 0.0 {
            consider((rx - o.x) / d.x, Surface::Wall, Vec3::new(-1.0, 0.0, 0.0));
        } else if d.x < 0.0 {
            consider((-rx - o.x) / d.x, Surface::Wall, Vec3::new(1.0, 0.0, 0.0));
        }
        if d.y > 0.0 {
            consider((ry - o.y) / d.y, Surface::Wall, Vec3::new(0.0, -1.0, 0.0));
        } else if d.y < 0.0 {
            consider((-ry - o.y) / d.y, Surface::Wall, Vec3::new(0.0, 1.0, 0.0));
        }
        if d.z < 0.0 {
            consider(
                (self.z_floor - o.z) / d.z,
                Surface::Floor,
                Vec3::new(0.0, 0.0, 1.0),
            );
        } else if d.z > 0.0 {
            consider(
                (self.z_ceiling - o.z) / d.z,
                Surface::Ceiling,
                Vec3::new(0.0, 0.0, -1.0),
            );
        }
        // The distractors come last, so `local` stays the origin unless one is nearest.
        let mut local = Vec3::default();
        for (k, dist) in self.distractors.iter().enumerate() {
            let tmax = best.map_or(f64::INFINITY, |b| b.0);
            if let Some((t, n, l)) = dist.intersect(ray, EPS, tmax) {
                best = Some((t, Surface::Distractor(k), n));
                local = l;
            }
        }
        best.map(|(t, surface, n)| Hit {
            t,
            p: o + d * t,
            n,
            ng: n,
            surface,
            part: None,
            local,
        })
    }

    /// Albedo of a diffuse hit (table, floor, walls, painted marks).
    pub fn albedo(&self, h: &Hit) -> Vec3 {
        match h.surface {
            Surface::Table => self.table_tex.albedo(h.p.x, h.p.y),
            Surface::Floor => self.floor_tex.albedo(h.p.x, h.p.y),
            Surface::Wall => {
                let s = if h.n.x.abs() > 0.5 { h.p.y } else { h.p.x };
                self.wall_tex.albedo(s, h.p.z)
            }
            Surface::Ceiling => Vec3::splat(0.8),
            Surface::Object(_) => Vec3::splat(0.85),
            Surface::Distractor(k) => {
                let d = &self.distractors[k];
                d.albedo(h.local, d.obj_from_world.vector(h.n))
            }
        }
    }

    /// Emitted radiance (ceiling and window), zero elsewhere.
    pub fn emission(&self, h: &Hit) -> Vec3 {
        match h.surface {
            Surface::Ceiling => self.ceiling_emission,
            Surface::Wall if h.n.x < -0.5 => {
                let ([y0, y1, z0, z1], e) = self.window;
                if h.p.y >= y0 && h.p.y <= y1 && h.p.z >= z0 && h.p.z <= z1 {
                    e
                } else {
                    Vec3::default()
                }
            }
            _ => Vec3::default(),
        }
    }

    /// Whether `h` is a painted mark on a container (rendered and sensed as diffuse).
    pub fn painted(&self, h: &Hit) -> bool {
        match (h.surface, h.part) {
            (Surface::Object(k), Some(Part::OuterWall)) => self.objects[k].spec.painted(h.local),
            _ => false,
        }
    }

    /// Light transmitted from `p` to light `l`: 0 behind a distractor, else 1 unblocked and
    /// 0.72 per container crossed (clear glass passes most light; caustics and the thin
    /// paint marks are ignored).
    pub fn visibility(&self, p: Vec3, l: &Light) -> f64 {
        let to = l.pos - p;
        let dist = to.len();
        let ray = Ray {
            o: p,
            d: to * (1.0 / dist),
        };
        if self
            .distractors
            .iter()
            .any(|d| d.intersect(&ray, 1e-6, dist).is_some())
        {
            return 0.0;
        }
        let mut vis = 1.0;
        for o in &self.objects {
            let lr = Ray {
                o: o.obj_from_world.point(ray.o),
                d: o.obj_from_world.vector(ray.d),
            };
            if aabb_hit(o.lo, o.hi, &lr, dist) && o.mesh.occluded(&lr, 1e-6, dist) {
                vis *= 0.72;
            }
        }
        vis
    }
}

fn aabb_hit(lo: Vec3, hi: Vec3, r: &Ray, tmax: f64) -> bool {
    let inv = Vec3::new(1.0 / r.d.get(0), 1.0 / r.d.get(1), 1.0 / r.d.get(2));
    ray_hits_box(lo, hi, r, inv, 0.0, tmax)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(cfg: &SynthConfig) -> Scene {
        Scene::random(cfg, &mut SceneRng::new(7, 3))
    }

    /// Issue #16: `[lights]`, `[room]` and `[materials]` keys reach the scene, and a
    /// changed range changes only what it names (every range is still one draw).
    #[test]
    fn test_room_lights_and_materials_keys_change_the_scene() {
        let base = SynthConfig::default();
        let s0 = draw(&base);
        let cfg = SynthConfig::from_toml("[lights]\nintensity = [2.0, 2.0]\n", "t.toml").unwrap();
        let s = draw(&cfg);
        assert_eq!(s.lights.len(), s0.lights.len());
        let n = s.lights.len() as f64;
        for (l, l0) in s.lights.iter().zip(&s0.lights) {
            assert_eq!(l.pos, l0.pos);
            assert_ne!(l.intensity, l0.intensity);
            assert_eq!(l.intensity.y, 2.0 / n * base.lights.intensity_gain);
        }
        assert_eq!(s.world_from_cam.t, s0.world_from_cam.t);

        let mut cfg = base.clone();
        cfg.room.margin_x_m = [3.0, 3.0];
        cfg.room.ceiling_height_m = [2.5, 2.5];
        let s = draw(&cfg);
        assert_eq!(s.room_half[0], s0.table_half[0] + 3.0);
        assert_eq!(s.z_ceiling, 2.5);
        assert_eq!(s.z_floor, s0.z_floor);

        let mut cfg = base.clone();
        cfg.materials.absorption_scale = [1.0, 1.0];
        cfg.materials.glass_absorption_per_m = [0.1, 0.2, 0.3];
        let s = draw(&cfg);
        for o in &s.objects {
            let want = if o.spec.glass {
                [0.1, 0.2, 0.3]
            } else {
                base.materials.plastic_absorption_per_m
            };
            assert_eq!(o.absorption, Vec3::from_arr(want));
        }
        let mut cfg = base.clone();
        cfg.materials.floor_grey = [0.05, 0.05];
        let s = draw(&cfg);
        let p = (0.37, -0.21);
        assert_ne!(s.floor_tex.albedo(p.0, p.1), s0.floor_tex.albedo(p.0, p.1));
        assert_eq!(s.table_tex.albedo(p.0, p.1), s0.table_tex.albedo(p.0, p.1));
    }

    /// Issue #15: distractors are drawn last, so turning them on leaves the containers,
    /// room and camera as they were; they stand on the table clear of every container,
    /// are hit by rays (as background surfaces with their own albedo) and cast shadows.
    #[test]
    fn test_distractors_stand_clear_of_the_containers_and_leave_the_rest_alone() {
        let base = SynthConfig::default();
        let s0 = draw(&base);
        assert!(s0.distractors.is_empty());
        let cfg = SynthConfig::from_toml("[distractors]\ncount = [4, 4]\n", "t.toml").unwrap();
        let s = draw(&cfg);
        assert_eq!(s.objects.len(), s0.objects.len());
        assert_eq!(s.world_from_cam.t, s0.world_from_cam.t);
        assert_eq!(s.lights.len(), s0.lights.len());
        assert!(!s.distractors.is_empty() && s.distractors.len() <= 4);
        for d in &s.distractors {
            let (x, y) = (d.world_from_obj.t.x, d.world_from_obj.t.y);
            let r = d.shape.footprint_radius();
            assert!(x.abs() + r <= s.table_half[0] && y.abs() + r <= s.table_half[1]);
            for o in &s.objects {
                let gap = (x - o.world_from_obj.t.x).hypot(y - o.world_from_obj.t.y)
                    - r
                    - o.spec.footprint_radius();
                assert!(gap >= base.scene.min_gap_m - 1e-12, "gap {gap}");
            }
            // A ray straight down onto its footprint centre meets its top.
            let top = match d.shape {
                crate::distractor::DistractorShape::Box { height, .. }
                | crate::distractor::DistractorShape::Cylinder { height, .. } => height,
            };
            let ray = Ray {
                o: Vec3::new(x, y, 1.5),
                d: Vec3::new(0.0, 0.0, -1.0),
            };
            let h = s.intersect(&ray).unwrap();
            if matches!(h.surface, Surface::Distractor(_)) {
                assert!((h.p.z - top).abs() < 1e-9);
                assert_eq!(h.n, Vec3::new(0.0, 0.0, 1.0));
                let a = s.albedo(&h);
                assert!(a.max_comp() > 0.0 && a.max_comp() <= 1.0);
            }
            // A light low on its far side: the table just beside it lies in its shadow,
            // and not once the light is high above that point.
            let beside = Vec3::new(x + r + 0.01, y, 1e-4);
            let low = Light {
                pos: Vec3::new(x - 1.0, y, 0.004),
                intensity: Vec3::splat(1.0),
            };
            assert_eq!(s.visibility(beside, &low), 0.0);
            let high = Light {
                pos: Vec3::new(x + r + 0.01, y, 2.0),
                intensity: Vec3::splat(1.0),
            };
            let blocked_by_glass = s.objects.iter().any(|o| {
                (o.world_from_obj.t.x - beside.x).hypot(o.world_from_obj.t.y - beside.y)
                    < o.spec.footprint_radius() + 0.05
            });
            if !blocked_by_glass {
                assert_eq!(s.visibility(beside, &high), 1.0);
            }
        }
    }
}
