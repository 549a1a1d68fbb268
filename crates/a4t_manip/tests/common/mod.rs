//! Hand-built scenes with known answers: open straight cylinders standing on a table,
//! ray cast exactly (depth, normals, instance and affordance labels by the generator's
//! rules: inside → contain, rim and outer wall above the support band → wrap-grasp,
//! outer wall below it → support), and their annotations in `a4t_io::dataset`'s form.
//! Independent of a4t_synth and of the crate under test.

#![allow(dead_code)]

use a4t_core::labels::{Affordance, ObjectKind};
use a4t_core::pose::{add, cross, dot, normalize, scale, sub};
use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, NormalMap, Pose};
use a4t_io::dataset::{
    ContainerShape, CrossSection, ObjectAnnotation, Plane as IoPlane, RimAnnotation,
    SceneAnnotation, SceneId, SectionShape,
};

/// One open cylinder, table frame (z up, table top at z = 0).
#[derive(Debug, Clone, Copy)]
pub struct Cylinder {
    /// Axis position on the table.
    pub centre: [f64; 2],
    /// Outer radius.
    pub radius: f64,
    /// Wall thickness.
    pub wall: f64,
    /// Height.
    pub height: f64,
    /// Base thickness (inner floor height).
    pub base: f64,
    /// Support band height.
    pub band: f64,
}

impl Cylinder {
    pub fn cup(centre: [f64; 2], radius: f64) -> Self {
        Self {
            centre,
            radius,
            wall: 0.003,
            height: 0.10,
            base: 0.006,
            band: 0.016,
        }
    }
    fn inner(&self) -> f64 {
        self.radius - self.wall
    }
}

/// A rendered scene.
pub struct Scene {
    pub intrinsics: Intrinsics,
    pub depth: DepthMap,
    pub normals: NormalMap,
    pub instances: LabelMap,
    pub affordance: LabelMap,
    /// `camera_from_table`.
    pub camera_from_table: Pose,
    pub cylinders: Vec<Cylinder>,
}

/// `camera_from_table` for a camera `distance` from `look_at`, `elevation_deg` above the
/// horizontal, on the table's −y side.
pub fn camera(look_at: [f64; 3], distance: f64, elevation_deg: f64) -> Pose {
    let e = elevation_deg.to_radians();
    let c = add(look_at, [0.0, -distance * e.cos(), distance * e.sin()]);
    let f = normalize(sub(look_at, c)).unwrap();
    let x = normalize(cross(f, [0.0, 0.0, 1.0])).unwrap();
    let y = cross(f, x);
    // table_from_camera: columns x, y, f; origin c.
    let r = [[x[0], y[0], f[0]], [x[1], y[1], f[1]], [x[2], y[2], f[2]]];
    let table_from_camera = Pose::try_new(r, c, "table").unwrap();
    invert(&table_from_camera, "camera_opencv")
}

pub fn invert(p: &Pose, frame: &str) -> Pose {
    let r = p.rotation;
    let rt: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| r[j][i]));
    let t: [f64; 3] =
        std::array::from_fn(|i| -(0..3).map(|k| rt[i][k] * p.translation_m[k]).sum::<f64>());
    Pose::try_new(rt, t, frame).unwrap()
}

fn rot(p: &Pose, v: [f64; 3]) -> [f64; 3] {
    let r = p.rotation;
    std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

/// Roots of |o_xy + t d_xy − c|² = r², ascending.
fn cylinder_roots(o: [f64; 3], d: [f64; 3], c: [f64; 2], r: f64) -> Option<(f64, f64)> {
    let (ox, oy) = (o[0] - c[0], o[1] - c[1]);
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (ox * d[0] + oy * d[1]);
    let cc = ox * ox + oy * oy - r * r;
    let disc = b * b - 4.0 * a * cc;
    if a < 1e-15 || disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / (2.0 * a), (-b + s) / (2.0 * a)))
}

/// A ray's hit: distance, point, outward normal, affordance id.
type Hit = (f64, [f64; 3], [f64; 3], u8);

/// First hit of the ray on one cylinder.
fn hit_cylinder(o: [f64; 3], d: [f64; 3], cy: &Cylinder) -> Option<Hit> {
    let at = |t: f64| add(o, scale(d, t));
    let radial = |p: [f64; 3]| normalize([p[0] - cy.centre[0], p[1] - cy.centre[1], 0.0]).unwrap();
    let rho = |p: [f64; 3]| (p[0] - cy.centre[0]).hypot(p[1] - cy.centre[1]);
    let mut best: Option<Hit> = None;
    let mut take = |t: f64, n: [f64; 3], a: u8| {
        if t > 1e-9 && best.is_none_or(|b| t < b.0) {
            best = Some((t, at(t), n, a));
        }
    };
    if let Some((t1, _)) = cylinder_roots(o, d, cy.centre, cy.radius) {
        let p = at(t1);
        if (0.0..=cy.height).contains(&p[2]) {
            let a = if p[2] <= cy.band { 3 } else { 2 };
            take(t1, radial(p), a);
        }
    }
    if d[2].abs() > 1e-12 {
        let t = (cy.height - o[2]) / d[2];
        let p = at(t);
        let r = rho(p);
        if r >= cy.inner() && r <= cy.radius {
            take(t, [0.0, 0.0, 1.0], 2);
        }
        if r < cy.inner() && t > 0.0 {
            // Through the opening: the far inner wall or the floor.
            if let Some((_, t2)) = cylinder_roots(o, d, cy.centre, cy.inner()) {
                let q = at(t2);
                if t2 > t && (cy.base..=cy.height).contains(&q[2]) {
                    take(t2, radial(q).map(|v| -v), 1);
                }
            }
            let tf = (cy.base - o[2]) / d[2];
            if tf > t && rho(at(tf)) < cy.inner() {
                take(tf, [0.0, 0.0, 1.0], 1);
            }
        }
    }
    best
}

/// Renders the cylinders on an infinite table.
pub fn render(cylinders: &[Cylinder], camera_from_table: &Pose, size: ImageSize) -> Scene {
    let k = Intrinsics::d415_like(size);
    let table_from_camera = invert(camera_from_table, "table");
    let o = table_from_camera.translation_m;
    let n = size.area();
    let (mut depth, mut normals) = (vec![0.0f32; n], vec![0.0f32; 3 * n]);
    let (mut inst, mut aff) = (vec![0u8; n], vec![0u8; n]);
    for v in 0..size.height {
        for u in 0..size.width {
            let ray_c = k.ray(u as f64, v as f64);
            let d = rot(&table_from_camera, ray_c);
            let mut best: Option<(Hit, u8)> = None;
            for (i, cy) in cylinders.iter().enumerate() {
                if let Some(hit) = hit_cylinder(o, d, cy)
                    && best.is_none_or(|b| hit.0 < b.0.0)
                {
                    best = Some((hit, i as u8 + 1));
                }
            }
            if best.is_none() && d[2] < 0.0 {
                let t = -o[2] / d[2];
                best = Some(((t, add(o, scale(d, t)), [0.0, 0.0, 1.0], 0), 0));
            }
            let Some(((t, _, nrm, a), id)) = best else {
                continue;
            };
            let i = v * size.width + u;
            // Depth = z in the camera frame = t (the ray has unit camera z).
            depth[i] = t as f32;
            let mut nc = rot(camera_from_table, nrm);
            if dot(nc, ray_c) > 0.0 {
                nc = nc.map(|x| -x);
            }
            for c in 0..3 {
                normals[3 * i + c] = nc[c] as f32;
            }
            inst[i] = id;
            aff[i] = a;
        }
    }
    Scene {
        intrinsics: k,
        depth: DepthMap::try_new(size, depth).unwrap(),
        normals: NormalMap::try_new(size, normals).unwrap(),
        instances: LabelMap::try_new(size, inst).unwrap(),
        affordance: LabelMap::try_new(size, aff).unwrap(),
        camera_from_table: camera_from_table.clone(),
        cylinders: cylinders.to_vec(),
    }
}

fn circle(z: f64, r: f64) -> CrossSection {
    CrossSection {
        z_m: z,
        half_x_m: r,
        half_y_m: r,
        corner_radius_m: r,
    }
}

/// The annotation of cylinder `i` (instance `i + 1`) seen from `camera_from_table`, with
/// the pixel count and affordances taken from the label maps when given.
pub fn annotation(
    cy: &Cylinder,
    id: u8,
    camera_from_table: &Pose,
    labels: Option<(&LabelMap, &LabelMap)>,
) -> ObjectAnnotation {
    let table_from_object = Pose::try_new(
        Pose::identity("t").rotation,
        [cy.centre[0], cy.centre[1], 0.0],
        "table",
    )
    .unwrap();
    let cam_obj = compose(camera_from_table, &table_from_object);
    let up_c = rot(camera_from_table, [0.0, 0.0, 1.0]);
    let rim_c = camera_from_table.transform_point([cy.centre[0], cy.centre[1], cy.height]);
    let (mut pixels, mut present) = (0u32, [false; 4]);
    if let Some((inst, aff)) = labels {
        for (&k, &a) in inst.as_slice().iter().zip(aff.as_slice()) {
            if k == id {
                pixels += 1;
                present[a as usize] = true;
            }
        }
    }
    let affordances = Affordance::FOREGROUND
        .into_iter()
        .filter(|a| labels.is_none() || present[a.id() as usize])
        .collect();
    ObjectAnnotation {
        instance_id: id,
        kind: ObjectKind::HighballCup,
        class_id: ObjectKind::HighballCup.class_id(),
        material: "glass".into(),
        ior: 1.5,
        camera_from_object: cam_obj.to_record(),
        table_from_object: table_from_object.to_record(),
        shape: ContainerShape {
            section: SectionShape::Round,
            height_m: cy.height,
            wall_thickness_m: cy.wall,
            base_thickness_m: cy.base,
            outer: vec![circle(0.0, cy.radius), circle(cy.height, cy.radius)],
            inner: vec![circle(cy.base, cy.inner()), circle(cy.height, cy.inner())],
            mesh_segments: 64,
        },
        rim: RimAnnotation {
            plane_camera: IoPlane {
                point_m: rim_c,
                normal: up_c,
            },
            plane_table: IoPlane {
                point_m: [cy.centre[0], cy.centre[1], cy.height],
                normal: [0.0, 0.0, 1.0],
            },
            outer: circle(cy.height, cy.radius),
            opening: circle(cy.height, cy.inner()),
        },
        support_band_height_m: cy.band,
        bbox_xyxy: Some([0, 0, 1, 1]),
        pixel_count: if labels.is_some() { pixels } else { 1 },
        affordances,
    }
}

/// The scene's annotation (objects from the label maps).
pub fn scene_annotation(scene: &Scene) -> SceneAnnotation {
    let up_c = rot(&scene.camera_from_table, [0.0, 0.0, 1.0]);
    SceneAnnotation {
        format_version: 1,
        scene_id: SceneId(0),
        seed: 0,
        intrinsics: scene.intrinsics,
        camera_from_table: scene.camera_from_table.to_record(),
        table_from_camera: invert(&scene.camera_from_table, "table").to_record(),
        camera_elevation_deg: 45.0,
        table_plane_camera: IoPlane {
            point_m: scene.camera_from_table.translation_m,
            normal: up_c,
        },
        table_half_extent_m: [1.0, 1.0],
        objects: scene
            .cylinders
            .iter()
            .enumerate()
            .map(|(i, c)| {
                annotation(
                    c,
                    i as u8 + 1,
                    &scene.camera_from_table,
                    Some((&scene.instances, &scene.affordance)),
                )
            })
            .collect(),
        lights: Vec::new(),
        sensor: serde_json::Value::Null,
    }
}

/// The table plane in the camera frame (a4t_geom form).
pub fn table_plane(camera_from_table: &Pose) -> a4t_geom::Plane {
    let up = rot(camera_from_table, [0.0, 0.0, 1.0]);
    a4t_geom::Plane::from_point_normal(camera_from_table.translation_m, up).unwrap()
}

pub fn compose(a: &Pose, b: &Pose) -> Pose {
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| a.rotation[i][k] * b.rotation[k][j]).sum())
    });
    Pose::try_new(r, a.transform_point(b.translation_m), &a.frame_id).unwrap()
}

/// Table-frame direction of a camera-frame one.
pub fn to_table(camera_from_table: &Pose, v: [f64; 3]) -> [f64; 3] {
    rot(&invert(camera_from_table, "table"), v)
}

/// Angle between two directions, degrees.
pub fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (a, b) = (normalize(a).unwrap(), normalize(b).unwrap());
    dot(a, b).clamp(-1.0, 1.0).acos().to_degrees()
}
