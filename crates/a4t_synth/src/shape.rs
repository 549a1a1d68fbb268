//! Parametric containers: the eight kinds of the TRANS-AFF dataset [A4T, Sec. IV-A] as
//! solids with a real wall and base.
//!
//! Every container is described in its object frame (origin at the centre of the bottom of
//! the outer base, z up the axis) by horizontal cross-sections that are rounded rectangles
//! `|x| ≤ hx, |y| ≤ hy` with corner radius ρ (a circle is `hx = hy = ρ = r`). The outer
//! section varies with height as `bottom + (top − bottom)·g(z/H)` with `g(s) = s` (straight
//! or tapered walls) or `g(s) = 1 − (1 − s)²` (a bowl's curved wall, vertical at the rim).
//! The inner surface is the outer one offset inwards by `t_w·√(1 + slope²)` horizontally,
//! i.e. by `t_w` along the normal of the wall (exact for cones; for rounded rectangles the
//! offset of a rounded rectangle by δ is the rounded rectangle with half extents − δ and
//! corner radius ρ − δ, also exact while ρ > δ). The inner floor lies at `z = t_b`.
//!
//! The solid's surface has five parts ([`Part`]): outer wall, inner wall, rim (flat annulus
//! at `z = H`), outer base (`z = 0`, facing the table) and inner floor (`z = t_b`).

use crate::math::SceneRng;
use a4t_core::geometry::Vec3;
use a4t_core::labels::ObjectKind;
use a4t_io::dataset::{ContainerShape, CrossSection, SectionShape};

/// Which surface of a container a point lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// Outside of the wall.
    OuterWall,
    /// Inside of the wall (faces the cavity).
    InnerWall,
    /// The flat top of the wall.
    Rim,
    /// Underside of the base (on the table).
    OuterBase,
    /// Top of the base, inside the cavity.
    InnerFloor,
}

/// How the outer section changes with height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// `g(s) = s`.
    Linear,
    /// `g(s) = 1 − (1 − s)²`.
    Bowl,
}

impl Profile {
    fn g(self, s: f64) -> (f64, f64) {
        match self {
            Profile::Linear => (s, 1.0),
            Profile::Bowl => (1.0 - (1.0 - s) * (1.0 - s), 2.0 * (1.0 - s)),
        }
    }
}

/// A rounded-rectangle section (half extents and corner radius, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Half extent along x.
    pub hx: f64,
    /// Half extent along y.
    pub hy: f64,
    /// Corner radius.
    pub rho: f64,
}

/// The parameters of one container.
#[derive(Debug, Clone, PartialEq)]
pub struct ContainerSpec {
    /// Kind.
    pub kind: ObjectKind,
    /// Circular sections (else rounded rectangles).
    pub round: bool,
    /// Total height H, metres.
    pub height: f64,
    /// Wall thickness along the normal, metres.
    pub wall: f64,
    /// Base thickness, metres.
    pub base: f64,
    /// Outer section at `z = 0`.
    pub bottom: Section,
    /// Outer section at `z = H`.
    pub top: Section,
    /// Height law.
    pub profile: Profile,
    /// Index of refraction.
    pub ior: f64,
    /// Glass (true) or plastic.
    pub glass: bool,
    /// Painted graduation marks on the outer wall (measurement cups).
    pub graduated: bool,
}

/// Uniform in `[lo, hi]` scaled by `s`.
fn u(rng: &mut SceneRng, lo: f64, hi: f64, s: f64) -> f64 {
    rng.range(lo, hi) * s
}

impl ContainerSpec {
    /// Draws a container of `kind`; `scale` multiplies every length (config
    /// `scene.size_scale`), `glass_ior` / `plastic_ior` are the materials' indices. Sizes
    /// follow common real containers (metres; thickness ranges from retail glassware).
    pub fn random(
        kind: ObjectKind,
        rng: &mut SceneRng,
        scale: f64,
        glass_ior: f64,
        plastic_ior: f64,
        plastic_fraction: f64,
    ) -> Self {
        let s = scale;
        let circle = |r: f64| Section {
            hx: r,
            hy: r,
            rho: r,
        };
        let mut glass = rng.f64() >= plastic_fraction;
        let mut spec = match kind {
            ObjectKind::DisposableCup => {
                glass = false;
                let rb = u(rng, 0.024, 0.031, s);
                let rt = rb + u(rng, 0.008, 0.014, s);
                Self::new(kind, true, u(rng, 0.08, 0.115, s), 0.0012 * s, 0.0015 * s).with(
                    circle(rb),
                    circle(rt),
                    Profile::Linear,
                )
            }
            ObjectKind::HighballCup => {
                let r = u(rng, 0.029, 0.037, s);
                Self::new(
                    kind,
                    true,
                    u(rng, 0.12, 0.155, s),
                    u(rng, 0.0022, 0.003, s),
                    u(rng, 0.008, 0.016, s),
                )
                .with(circle(r), circle(r * rng.range(1.0, 1.06)), Profile::Linear)
            }
            ObjectKind::RectangularCup => {
                let hx = u(rng, 0.03, 0.042, s);
                let hy = hx * rng.range(0.55, 0.75);
                let rho = u(rng, 0.006, 0.011, s);
                let f = rng.range(1.04, 1.12);
                let b = Section { hx, hy, rho };
                let t = Section {
                    hx: hx * f,
                    hy: hy * f,
                    rho: rho * f,
                };
                Self::new(
                    kind,
                    false,
                    u(rng, 0.08, 0.115, s),
                    u(rng, 0.002, 0.003, s),
                    u(rng, 0.004, 0.008, s),
                )
                .with(b, t, Profile::Linear)
            }
            ObjectKind::SquareJar => {
                let h = u(rng, 0.03, 0.042, s);
                let rho = u(rng, 0.006, 0.012, s);
                let b = Section { hx: h, hy: h, rho };
                Self::new(
                    kind,
                    false,
                    u(rng, 0.075, 0.11, s),
                    u(rng, 0.003, 0.004, s),
                    u(rng, 0.006, 0.012, s),
                )
                .with(b, b, Profile::Linear)
            }
            ObjectKind::TumbleCup => {
                let r = u(rng, 0.033, 0.042, s);
                Self::new(
                    kind,
                    true,
                    u(rng, 0.07, 0.095, s),
                    u(rng, 0.0022, 0.003, s),
                    u(rng, 0.010, 0.018, s),
                )
                .with(
                    circle(r),
                    circle(r * rng.range(1.04, 1.12)),
                    Profile::Linear,
                )
            }
            ObjectKind::Bowl => {
                let rf = u(rng, 0.03, 0.04, s);
                let rt = rf + u(rng, 0.025, 0.04, s);
                Self::new(
                    kind,
                    true,
                    u(rng, 0.045, 0.065, s),
                    u(rng, 0.003, 0.004, s),
                    u(rng, 0.004, 0.007, s),
                )
                .with(circle(rf), circle(rt), Profile::Bowl)
            }
            ObjectKind::RoundJar => {
                let r = u(rng, 0.036, 0.048, s);
                Self::new(
                    kind,
                    true,
                    u(rng, 0.08, 0.115, s),
                    u(rng, 0.003, 0.004, s),
                    u(rng, 0.006, 0.010, s),
                )
                .with(circle(r), circle(r), Profile::Linear)
            }
            ObjectKind::MeasurementCup => {
                let rb = u(rng, 0.034, 0.04, s);
                Self::new(
                    kind,
                    true,
                    u(rng, 0.08, 0.105, s),
                    u(rng, 0.0025, 0.003, s),
                    u(rng, 0.004, 0.006, s),
                )
                .with(
                    circle(rb),
                    circle(rb * rng.range(1.05, 1.15)),
                    Profile::Linear,
                )
            }
        };
        spec.glass = glass;
        spec.ior = if glass { glass_ior } else { plastic_ior };
        spec.graduated = kind == ObjectKind::MeasurementCup;
        spec
    }

    fn new(kind: ObjectKind, round: bool, height: f64, wall: f64, base: f64) -> Self {
        let z = Section {
            hx: 0.0,
            hy: 0.0,
            rho: 0.0,
        };
        Self {
            kind,
            round,
            height,
            wall,
            base,
            bottom: z,
            top: z,
            profile: Profile::Linear,
            ior: 1.5,
            glass: true,
            graduated: false,
        }
    }

    fn with(mut self, bottom: Section, top: Section, profile: Profile) -> Self {
        self.bottom = bottom;
        self.top = top;
        self.profile = profile;
        self
    }

    /// Outer section at height `z` and its derivative d/dz.
    pub fn outer_at(&self, z: f64) -> (Section, Section) {
        let (g, dg) = self.profile.g((z / self.height).clamp(0.0, 1.0));
        let dg = dg / self.height;
        let (b, t) = (self.bottom, self.top);
        (
            Section {
                hx: b.hx + (t.hx - b.hx) * g,
                hy: b.hy + (t.hy - b.hy) * g,
                rho: b.rho + (t.rho - b.rho) * g,
            },
            Section {
                hx: (t.hx - b.hx) * dg,
                hy: (t.hy - b.hy) * dg,
                rho: (t.rho - b.rho) * dg,
            },
        )
    }

    /// Inner section at height `z` (offset of the outer one, see the module docs) and its
    /// derivative (from the outer one; the offset's own variation is neglected there).
    pub fn inner_at(&self, z: f64) -> (Section, Section) {
        let (o, d) = self.outer_at(z);
        let slope = d.hx.abs().max(d.hy.abs());
        let delta = self.wall * (1.0 + slope * slope).sqrt();
        let s = if self.round {
            let r = (o.hx - delta).max(0.001);
            Section {
                hx: r,
                hy: r,
                rho: r,
            }
        } else {
            Section {
                hx: (o.hx - delta).max(0.001),
                hy: (o.hy - delta).max(0.001),
                rho: (o.rho - delta).max(0.0005),
            }
        };
        (s, d)
    }

    /// Heights of the mesh rings of the outer (`inner = false`) or inner surface.
    pub fn ring_heights(&self, inner: bool) -> Vec<f64> {
        let z0 = if inner { self.base } else { 0.0 };
        let n = match self.profile {
            Profile::Linear => 1,
            Profile::Bowl => 10,
        };
        (0..=n)
            .map(|i| {
                // Denser near the bottom, where a bowl's wall curves most.
                let t = i as f64 / n as f64;
                let s = if n > 1 { t.powf(1.5) } else { t };
                z0 + (self.height - z0) * s
            })
            .collect()
    }

    /// Largest horizontal extent from the axis (for placement without overlap).
    pub fn footprint_radius(&self) -> f64 {
        [self.bottom, self.top, self.outer_at(self.height * 0.5).0]
            .iter()
            .map(|s| {
                let (a, b) = (s.hx - s.rho, s.hy - s.rho);
                (a * a + b * b).sqrt() + s.rho
            })
            .fold(0.0, f64::max)
    }

    /// Height below which the outer surface is labelled support:
    /// `t_b + fraction · H` (see the crate docs for the rule).
    pub fn support_band(&self, fraction: f64) -> f64 {
        (self.base + fraction * self.height).min(self.height)
    }

    /// Whether the outer-wall point `p` (object frame) carries a painted graduation mark:
    /// ticks every 1 cm between 25 % and 85 % of the height, on the +x side (±0.3 rad),
    /// 1.2 mm tall, every fifth one twice as wide.
    pub fn painted(&self, p: Vec3) -> bool {
        if !self.graduated {
            return false;
        }
        let lo = 0.25 * self.height;
        if p.z < lo || p.z > 0.85 * self.height {
            return false;
        }
        let k = ((p.z - lo) / 0.01).floor();
        let frac = p.z - lo - k * 0.01;
        if frac > 0.0012 {
            return false;
        }
        let ang = p.y.atan2(p.x).abs();
        let half = if (k as i64) % 5 == 0 { 0.3 } else { 0.15 };
        ang < half
    }

    /// The annotation record of this solid (the sections of the mesh rings).
    pub fn annotation(&self, segments: u32) -> ContainerShape {
        let cs = |z: f64, s: Section| CrossSection {
            z_m: z,
            half_x_m: s.hx,
            half_y_m: s.hy,
            corner_radius_m: s.rho,
        };
        ContainerShape {
            section: if self.round {
                SectionShape::Round
            } else {
                SectionShape::RoundedRect
            },
            height_m: self.height,
            wall_thickness_m: self.wall,
            base_thickness_m: self.base,
            outer: self
                .ring_heights(false)
                .into_iter()
                .map(|z| cs(z, self.outer_at(z).0))
                .collect(),
            inner: self
                .ring_heights(true)
                .into_iter()
                .map(|z| cs(z, self.inner_at(z).0))
                .collect(),
            mesh_segments: segments,
        }
    }
}

/// Points of a section's outline with their outward horizontal normals and the
/// derivative of the point with respect to z (for the wall's normal). `k` points per
/// quarter turn. Round sections give `4k` points; rounded rectangles `4(k+1)`, repeating
/// each corner's end angle so that the straight sides are flat quads.
pub fn outline(round: bool, s: Section, ds: Section, k: usize) -> Vec<(Vec3, Vec3, Vec3)> {
    let mut pts = Vec::with_capacity(4 * (k + 1));
    let signs = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];
    for (c, (sx, sy)) in signs.iter().enumerate() {
        let (cx, cy) = (sx * (s.hx - s.rho), sy * (s.hy - s.rho));
        let (dcx, dcy) = (sx * (ds.hx - ds.rho), sy * (ds.hy - ds.rho));
        let n = if round { k } else { k + 1 };
        for j in 0..n {
            let th = (c as f64 + j as f64 / k as f64) * std::f64::consts::FRAC_PI_2;
            let (sn, cs) = th.sin_cos();
            let p = Vec3::new(cx + s.rho * cs, cy + s.rho * sn, 0.0);
            let dp = Vec3::new(dcx + ds.rho * cs, dcy + ds.rho * sn, 1.0);
            pts.push((p, Vec3::new(cs, sn, 0.0), dp));
        }
    }
    pts
}
