//! The physics check of the pour and stack proposals (feature `physics`): the paper's
//! success definitions (A4T, Jiang et al., RA-L 2022, Sec. V-C: pour = "the content falls
//! into the container", stack = the held cup ends stacked in the target) acted out in
//! rapier3d against the generator's exact containers, the closest a test gets to the UR5
//! trials without a robot.
//!
//! Everything happens in the target container's object frame (z up its axis, the base
//! bottom at z = 0 on the table). A container is a compound of convex pieces built from
//! its exact outer and inner surfaces ([`container_shape`]): rapier collides convex
//! pieces robustly, both as a static target and as a dynamic held cup (a triangle mesh
//! would do for the static one only). Fixed time step, no randomness, one thread: the
//! same proposal gives the same result on every run.
//!
//! - Pour: `candies` balls enter one after another at the pour point with a small
//!   downward speed (a stream), spread over a few millimetres; after they settle, the
//!   attempt succeeds when at least `pour_success_fraction` of them rest inside the
//!   container (between its inner floor and its rim, inside its inner wall).
//! - Stack: the held cup, in its true pose moved rigidly with the gripper from the grasp
//!   to the release pose ([`super::criteria::check_stack`]'s model), is let go; the
//!   attempt succeeds when it settles with its base below the target's rim, its axis
//!   within `stack_max_tilt_deg` of the target's and its base centre within the pair's
//!   clearance (plus `stack_axis_slack_m`) of the target's axis.

use super::solid::{Section, TrueContainer};
use crate::ManipError;
use crate::transform::inverse;
use a4t_core::Pose;
use a4t_core::pose::{add, sub};
use a4t_io::dataset::{ContainerShape, CrossSection, SectionShape};
use rapier3d::prelude::{
    ColliderBuilder, PhysicsWorld, Pose as RPose, RigidBodyBuilder, RigidBodyHandle, Rotation,
    SharedShape, Vector,
};
use serde::Serialize;

/// Knobs of the physics check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsConfig {
    /// Angular segments of a container's compound (chord error r·(1 − cos(π/segments)):
    /// 0.3 mm at r = 4 cm with 24).
    pub segments: usize,
    /// Simulation step, s.
    pub dt_s: f64,
    /// rapier's `length_unit`, the size of a typical dynamic object, m: its contact
    /// tolerances scale with it (with the default 1 m a narrower cup released into a wider
    /// one wedges 2 cm below the rim; with 5 cm it falls to the floor).
    pub length_unit_m: f64,
    /// Candies poured per attempt.
    pub candies: usize,
    /// Candy radius, m (a small sweet or a lentil-sized grain, several per rim width).
    pub candy_radius_m: f64,
    /// One candy enters every this many steps …
    pub spawn_every_steps: usize,
    /// … at this downward speed, m/s (a stream leaving the held container's lip).
    pub spawn_speed_m_s: f64,
    /// The stream's radius at the pour point, m.
    pub stream_radius_m: f64,
    /// Time to settle after the last candy (pour) or after the release (stack), s.
    pub settle_s: f64,
    /// A pour succeeds when at least this fraction of the candies rests inside.
    pub pour_success_fraction: f64,
    /// A stacked cup may lean this much off the target's axis, degrees.
    pub stack_max_tilt_deg: f64,
    /// Tolerance added to the pair's clearance for the held base's axis offset, m.
    pub stack_axis_slack_m: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            segments: 24,
            dt_s: 1.0 / 240.0,
            length_unit_m: 0.05,
            candies: 30,
            candy_radius_m: 0.004,
            spawn_every_steps: 5,
            spawn_speed_m_s: 0.5,
            stream_radius_m: 0.003,
            settle_s: 1.0,
            pour_success_fraction: 0.8,
            stack_max_tilt_deg: 10.0,
            stack_axis_slack_m: 0.002,
        }
    }
}

/// What a simulated pour did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PourSimulation {
    /// Candies poured.
    pub candies: usize,
    /// Of which rest inside the container.
    pub inside: usize,
    /// Whether the fraction inside reaches the threshold.
    pub success: bool,
}

/// What a simulated stack did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StackSimulation {
    /// Where the held base came to rest: height above the target's rim top, m (negative =
    /// inside).
    pub base_above_rim_m: f64,
    /// Horizontal distance of the held base centre from the target's axis, m.
    pub axis_offset_m: f64,
    /// Angle between the held cup's axis and the target's, degrees.
    pub tilt_deg: f64,
    /// Whether it is nested: below the rim, upright, on the axis.
    pub success: bool,
}

/// The outline of a section at height `z` as `segments` points, counter-clockwise from
/// the object's x axis.
fn ring(section: &Section, z: f64, segments: usize) -> Vec<Vector> {
    (0..segments)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / segments as f64;
            let [x, y] = section.boundary_point(a.cos(), a.sin());
            Vector::new(x as f32, y as f32, z as f32)
        })
        .collect()
}

fn sorted(sections: &[CrossSection]) -> Vec<CrossSection> {
    let mut v = sections.to_vec();
    v.sort_by(|a, b| a.z_m.total_cmp(&b.z_m));
    v
}

/// The smallest box with axes `u` (unit) and `w` (made orthogonal to `u`) holding
/// `points`: its pose (centre, rotation) and half extents.
fn enclosing_box(points: &[Vector], u: Vector, w: Vector) -> Option<(RPose, Vector)> {
    let u = u.try_normalize()?;
    let w = (w - u * u.dot(w)).try_normalize()?;
    let n = u.cross(w);
    let (mut lo, mut hi) = (
        Vector::splat(f32::INFINITY),
        Vector::splat(f32::NEG_INFINITY),
    );
    for &p in points {
        let q = Vector::new(p.dot(u), p.dot(w), p.dot(n));
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let mid = (lo + hi) * 0.5;
    let centre = u * mid.x + w * mid.y + n * mid.z;
    let rotation = Rotation::from_mat3(&rapier3d::glamx::Mat3::from_cols(u, w, n));
    Some((
        RPose {
            rotation,
            translation: centre,
            ..RPose::IDENTITY
        },
        (hi - lo) * 0.5,
    ))
}

/// The container as a compound of boxes in its object frame: the base slab (a cylinder
/// for round sections, the sections' bounding box otherwise, from z = 0 to the inner
/// floor) and, for every height band between consecutive listed heights and every angular
/// segment, the box around the wall piece between the outer and the inner surface (its
/// chord faces: the curved wall is off by the sagitta, 0.3 mm at r = 4 cm with 24
/// segments). Boxes, not convex hulls: parry 0.31 lets a ball pass through a thin convex
/// hull (measured: a 4 mm ball at 0.5 m/s crosses a 3 mm hull wall and stops at a box).
pub fn container_shape(shape: &ContainerShape, segments: usize) -> Result<SharedShape, ManipError> {
    let bad = |reason: &'static str| ManipError::InvalidConfig {
        key: "annotation.objects[].shape",
        value: format!(
            "{} outer, {} inner sections",
            shape.outer.len(),
            shape.inner.len()
        ),
        reason,
    };
    let (outer, inner) = (sorted(&shape.outer), sorted(&shape.inner));
    let floor = shape.base_thickness_m;
    let top = shape.height_m;
    if outer.is_empty() || inner.is_empty() || !(floor > 0.0 && floor < top) || segments < 3 {
        return Err(bad(
            "a container needs outer and inner sections and a floor below its rim",
        ));
    }
    let outer_at = |z| Section::at(&outer, z).ok_or(bad("no outer section"));
    let inner_at = |z| Section::at(&inner, z).ok_or(bad("no inner section"));
    let mut pieces: Vec<(RPose, SharedShape)> = Vec::new();
    let base = outer_at(0.0)?;
    let half_floor = (floor / 2.0) as f32;
    let at_half_floor = RPose::from_translation(Vector::new(0.0, 0.0, half_floor));
    let slab = if shape.section == SectionShape::Round {
        // parry's cylinders stand on their y axis: turn it onto z.
        let upright = RPose {
            rotation: Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
            ..at_half_floor
        };
        let r = base.half_x_m.max(base.half_y_m) as f32;
        (upright, SharedShape::cylinder(half_floor, r))
    } else {
        let (hx, hy) = (base.half_x_m as f32, base.half_y_m as f32);
        (at_half_floor, SharedShape::cuboid(hx, hy, half_floor))
    };
    pieces.push(slab);
    let mut levels: Vec<f64> = outer
        .iter()
        .chain(&inner)
        .map(|s| s.z_m)
        .filter(|&z| z > floor && z < top)
        .chain([floor, top])
        .collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    for band in levels.windows(2) {
        let (za, zb) = (band[0], band[1]);
        let rings = [
            ring(&outer_at(za)?, za, segments),
            ring(&outer_at(zb)?, zb, segments),
            ring(&inner_at(za)?, za, segments),
            ring(&inner_at(zb)?, zb, segments),
        ];
        for i in 0..segments {
            let j = (i + 1) % segments;
            let points: Vec<Vector> = rings.iter().flat_map(|r| [r[i], r[j]]).collect();
            // The box's axes: along the chord of the wall's mid-surface, and up it.
            let [out_a, out_b, in_a, in_b] = &rings;
            let mid = |o: &[Vector], n: &[Vector], k: usize| (o[k] + n[k]) * 0.5;
            let (a_i, a_j) = (mid(out_a, in_a, i), mid(out_a, in_a, j));
            let (b_i, b_j) = (mid(out_b, in_b, i), mid(out_b, in_b, j));
            let u = a_j - a_i;
            let w = (b_i + b_j) * 0.5 - (a_i + a_j) * 0.5;
            let (pose, half) =
                enclosing_box(&points, u, w).ok_or(bad("a degenerate wall piece"))?;
            pieces.push((pose, SharedShape::cuboid(half.x, half.y, half.z)));
        }
    }
    Ok(SharedShape::compound(pieces))
}

/// Whether an object-frame point lies inside the container's cavity (between the inner
/// floor and the rim, inside the inner wall).
fn in_cavity(solid: &TrueContainer, p: [f64; 3]) -> bool {
    if p[2] < solid.shape.base_thickness_m || p[2] > solid.height_m {
        return false;
    }
    Section::at(&solid.shape.inner, p[2]).is_some_and(|s| s.signed_distance(p[0], p[1]) < 0.0)
}

fn world_with_target(
    target: &TrueContainer,
    cfg: &PhysicsConfig,
) -> Result<PhysicsWorld, ManipError> {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = cfg.dt_s as f32;
    // The table: a thick slab whose top is the plane z = 0.
    world.insert(
        RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)),
        ColliderBuilder::cuboid(1.0, 1.0, 0.05),
    );
    world.integration_parameters.length_unit = cfg.length_unit_m as f32;
    world.insert(
        RigidBodyBuilder::fixed(),
        ColliderBuilder::new(container_shape(&target.shape, cfg.segments)?),
    );
    Ok(world)
}

fn steps(seconds: f64, cfg: &PhysicsConfig) -> usize {
    (seconds / cfg.dt_s).ceil() as usize
}

/// Pours candies from `pour` (camera frame; only its position matters: the stream falls
/// from there) over `target`.
pub fn simulate_pour(
    pour: &Pose,
    target: &TrueContainer,
    cfg: &PhysicsConfig,
) -> Result<PourSimulation, ManipError> {
    let mut world = world_with_target(target, cfg)?;
    let t = target.to_object(pour.translation_m);
    let r = cfg.candy_radius_m;
    let mut candies: Vec<RigidBodyHandle> = Vec::with_capacity(cfg.candies);
    // Golden-angle spiral (Vogel 1979): evenly spread offsets within the stream radius.
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let total = cfg.candies * cfg.spawn_every_steps + steps(cfg.settle_s, cfg);
    for step in 0..total {
        if step % cfg.spawn_every_steps == 0 && candies.len() < cfg.candies {
            let k = candies.len() as f64;
            let rho = cfg.stream_radius_m * ((k + 0.5) / cfg.candies as f64).sqrt();
            let (x, y) = (
                t[0] + rho * (k * golden).cos(),
                t[1] + rho * (k * golden).sin(),
            );
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(x as f32, y as f32, t[2] as f32))
                .linvel(Vector::new(0.0, 0.0, -cfg.spawn_speed_m_s as f32))
                .ccd_enabled(true);
            let (h, _) = world.insert(body, ColliderBuilder::ball(r as f32).density(1000.0));
            candies.push(h);
        }
        world.step();
    }
    let inside = candies
        .iter()
        .filter(|&&h| {
            let p = world.bodies[h].translation();
            in_cavity(target, [p.x as f64, p.y as f64, p.z as f64])
        })
        .count();
    Ok(PourSimulation {
        candies: candies.len(),
        inside,
        success: inside as f64 >= cfg.pour_success_fraction * candies.len() as f64,
    })
}

/// Releases `held`, grasped at `grasp` and carried rigidly to `release` (camera frame,
/// same orientation), over `target`.
pub fn simulate_stack(
    grasp: &Pose,
    release: &Pose,
    held: &TrueContainer,
    target: &TrueContainer,
    cfg: &PhysicsConfig,
) -> Result<StackSimulation, ManipError> {
    let mut world = world_with_target(target, cfg)?;
    // target_from_held = target_from_camera · camera_from_held, moved with the gripper.
    let target_from_camera = inverse(&target.camera_from_object, "target")?;
    let moved = sub(release.translation_m, grasp.translation_m);
    let origin = target.to_object(add(held.base_centre_in_camera(), moved));
    let (a, b) = (
        target_from_camera.rotation,
        held.camera_from_object.rotation,
    );
    let rotation: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()));
    let pose =
        Pose::try_new(rotation, origin, "target").map_err(|e| ManipError::InvalidConfig {
            key: "stack pose",
            value: e.to_string(),
            reason: "the held cup's pose in the target's frame is not a rotation",
        })?;
    let [qx, qy, qz, qw] = pose.quaternion_xyzw();
    let start = RPose {
        rotation: Rotation::from_xyzw(qx as f32, qy as f32, qz as f32, qw as f32).normalize(),
        translation: Vector::new(origin[0] as f32, origin[1] as f32, origin[2] as f32),
        ..RPose::IDENTITY
    };
    let (h, _) = world.insert(
        RigidBodyBuilder::dynamic().pose(start).ccd_enabled(true),
        ColliderBuilder::new(container_shape(&held.shape, cfg.segments)?).density(1000.0),
    );
    for _ in 0..steps(cfg.settle_s, cfg) {
        world.step();
    }
    let body = &world.bodies[h];
    let p = body.translation();
    let axis = *body.rotation() * Vector::Z;
    let tilt_deg = (axis.z as f64).clamp(-1.0, 1.0).acos().to_degrees();
    let base = [p.x as f64, p.y as f64, p.z as f64];
    let axis_offset_m = base[0].hypot(base[1]);
    let base_above_rim_m = base[2] - target.height_m;
    let clearance = target.opening.inscribed_radius() - held.base.circumscribed_radius();
    let success = base_above_rim_m < 0.0
        && tilt_deg <= cfg.stack_max_tilt_deg
        && axis_offset_m <= clearance.max(0.0) + cfg.stack_axis_slack_m;
    Ok(StackSimulation {
        base_above_rim_m,
        axis_offset_m,
        tilt_deg,
        success,
    })
}
