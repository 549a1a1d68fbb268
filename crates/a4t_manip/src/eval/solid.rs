//! The generator's exact container, queried in its object frame (`a4t_io::dataset`:
//! origin at the centre of the bottom of the outer base, z up the axis; horizontal
//! cross-sections are rounded rectangles `|x| ≤ hx, |y| ≤ hy` with corner radius ρ, a
//! circle being `hx = hy = ρ = r`, interpolated linearly between the listed heights, as
//! `a4t_synth::shape` builds them).

use crate::ManipError;
use crate::transform::{inverse, rotate};
use a4t_core::Pose;
use a4t_core::pose::{normalize, sub};
use a4t_io::dataset::{ContainerShape, CrossSection, ObjectAnnotation};

/// One horizontal cross-section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Half extent along the object's x, m.
    pub half_x_m: f64,
    /// Half extent along the object's y, m.
    pub half_y_m: f64,
    /// Corner radius, m.
    pub corner_radius_m: f64,
}

impl Section {
    /// From the annotation's record.
    pub fn of(cs: &CrossSection) -> Self {
        Self {
            half_x_m: cs.half_x_m,
            half_y_m: cs.half_y_m,
            corner_radius_m: cs.corner_radius_m,
        }
    }

    /// Signed distance of `(x, y)` from the outline (negative inside), m: the exact
    /// distance to a rounded rectangle, the rectangle shrunk by ρ offset by ρ.
    pub fn signed_distance(&self, x: f64, y: f64) -> f64 {
        let rho = self.corner_radius_m;
        let qx = x.abs() - (self.half_x_m - rho);
        let qy = y.abs() - (self.half_y_m - rho);
        let outside = qx.max(0.0).hypot(qy.max(0.0));
        let inside = qx.max(qy).min(0.0);
        outside + inside - rho
    }

    /// Support function along the unit direction `(ux, uy)`: how far the section reaches
    /// from the axis along it, m. Its width along the direction is twice this.
    pub fn reach(&self, ux: f64, uy: f64) -> f64 {
        let rho = self.corner_radius_m;
        ux.abs() * (self.half_x_m - rho) + uy.abs() * (self.half_y_m - rho) + rho
    }

    /// Radius of the largest circle about the axis inside the section, m.
    pub fn inscribed_radius(&self) -> f64 {
        self.half_x_m.min(self.half_y_m)
    }

    /// Radius of the smallest circle about the axis holding the section, m.
    pub fn circumscribed_radius(&self) -> f64 {
        let rho = self.corner_radius_m;
        (self.half_x_m - rho).hypot(self.half_y_m - rho) + rho
    }

    /// The section of `sections` (sorted by height, linear in between) at height `z`,
    /// clamped to the listed heights; `None` for an empty list.
    pub fn at(sections: &[CrossSection], z: f64) -> Option<Self> {
        let i = sections.partition_point(|s| s.z_m <= z);
        match (
            i.checked_sub(1).and_then(|j| sections.get(j)),
            sections.get(i),
        ) {
            (Some(a), Some(b)) => Some(Section::lerp(a, b, z)),
            (Some(a), None) => Some(Section::of(a)),
            (None, Some(b)) => Some(Section::of(b)),
            (None, None) => None,
        }
    }

    /// The outline point in the unit direction `(ux, uy)` from the axis (the section is
    /// convex and holds the axis, so the ray meets the outline once): bisection to 0.1 µm.
    pub fn boundary_point(&self, ux: f64, uy: f64) -> [f64; 2] {
        let (mut lo, mut hi) = (0.0, self.circumscribed_radius() + 1e-3);
        while hi - lo > 1e-7 {
            let mid = 0.5 * (lo + hi);
            if self.signed_distance(mid * ux, mid * uy) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let r = 0.5 * (lo + hi);
        [r * ux, r * uy]
    }

    fn lerp(a: &CrossSection, b: &CrossSection, z: f64) -> Self {
        let span = b.z_m - a.z_m;
        let s = if span > 0.0 {
            ((z - a.z_m) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mix = |p: f64, q: f64| p + (q - p) * s;
        Self {
            half_x_m: mix(a.half_x_m, b.half_x_m),
            half_y_m: mix(a.half_y_m, b.half_y_m),
            corner_radius_m: mix(a.corner_radius_m, b.corner_radius_m),
        }
    }
}

/// A container of the scene with its exact geometry.
#[derive(Debug, Clone)]
pub struct TrueContainer {
    /// Its instance id.
    pub instance_id: u8,
    /// `camera_from_object`.
    pub camera_from_object: Pose,
    object_from_camera: Pose,
    /// Outer base bottom to rim top, m.
    pub height_m: f64,
    /// The opening (inner edge of the rim).
    pub opening: Section,
    /// The outer section at the bottom (z = 0).
    pub base: Section,
    /// Height below which the outer wall is labelled support, m.
    pub support_band_height_m: f64,
    /// The generator's exact shape (outer and inner surfaces), its sections sorted by
    /// height.
    pub shape: ContainerShape,
}

impl TrueContainer {
    /// From the scene annotation; fails on an invalid pose or a shape without sections.
    pub fn from_annotation(o: &ObjectAnnotation) -> Result<Self, ManipError> {
        let camera_from_object = Pose::from_record(&o.camera_from_object)?;
        let object_from_camera = inverse(&camera_from_object, "object")?;
        let mut shape = o.shape.clone();
        shape.outer.sort_by(|a, b| a.z_m.total_cmp(&b.z_m));
        shape.inner.sort_by(|a, b| a.z_m.total_cmp(&b.z_m));
        let base =
            shape
                .outer
                .first()
                .map(Section::of)
                .ok_or_else(|| ManipError::InvalidConfig {
                    key: "annotation.objects[].shape.outer",
                    value: "[]".into(),
                    reason: "a container needs at least one outer section",
                })?;
        Ok(Self {
            instance_id: o.instance_id,
            camera_from_object,
            object_from_camera,
            height_m: o.shape.height_m,
            opening: Section::of(&o.rim.opening),
            base,
            support_band_height_m: o.support_band_height_m,
            shape,
        })
    }

    /// A camera-frame point in the object frame.
    pub fn to_object(&self, p_in_camera: [f64; 3]) -> [f64; 3] {
        self.object_from_camera.transform_point(p_in_camera)
    }

    /// A camera-frame direction in the object frame.
    pub fn dir_to_object(&self, v_in_camera: [f64; 3]) -> [f64; 3] {
        rotate(&self.object_from_camera, v_in_camera)
    }

    /// The outer section at height `z` (clamped to the listed heights).
    pub fn outer_at(&self, z: f64) -> Section {
        Section::at(&self.shape.outer, z).unwrap_or(self.base)
    }

    /// Signed distance-like value of an object-frame point from the filled outer solid
    /// (negative inside): the larger of the section's horizontal distance at its height,
    /// the depth below the base and the height above the rim. Exact inside and next to
    /// the wall; an upper bound elsewhere.
    pub fn outer_distance(&self, p: [f64; 3]) -> f64 {
        let wall = self.outer_at(p[2]).signed_distance(p[0], p[1]);
        wall.max(-p[2]).max(p[2] - self.height_m)
    }

    /// Outward unit normal of the outer solid near the object-frame point `p` (the
    /// gradient of [`TrueContainer::outer_distance`], central differences over 10 µm):
    /// the wall's normal includes its slope.
    pub fn outer_normal(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        const H: f64 = 1e-5;
        let g: [f64; 3] = std::array::from_fn(|k| {
            let (mut a, mut b) = (p, p);
            a[k] += H;
            b[k] -= H;
            (self.outer_distance(a) - self.outer_distance(b)) / (2.0 * H)
        });
        normalize(g)
    }

    /// Where the straight approach to `t` along `dir` (object frame, unit), coming from
    /// `max_s` back, first enters the outer solid: `(s, q)` with `q = t − s·dir`, `s ≥ 0`
    /// the distance from the entry point to `t`. Sampled every 0.5 mm, refined by
    /// bisection to 1 µm. `None` when the path stays outside.
    pub fn entry(&self, t: [f64; 3], dir: [f64; 3], max_s: f64) -> Option<(f64, [f64; 3])> {
        const STEP: f64 = 5e-4;
        let at = |s: f64| -> [f64; 3] { std::array::from_fn(|k| t[k] - s * dir[k]) };
        let n = (max_s / STEP).ceil().max(1.0) as usize;
        let inside = |s: f64| self.outer_distance(at(s)) <= 0.0;
        let first = (0..=n)
            .rev()
            .map(|i| i as f64 * STEP)
            .find(|&s| inside(s))?;
        // Bisection between the last outside sample and the first inside one.
        let (mut lo, mut hi) = (first, (first + STEP).min(n as f64 * STEP));
        if hi <= lo {
            return Some((lo, at(lo)));
        }
        while hi - lo > 1e-6 {
            let mid = 0.5 * (lo + hi);
            if inside(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some((lo, at(lo)))
    }

    /// Steepest tilt from vertical of the outer wall between heights `lo` and `hi`, degrees,
    /// where a horizontal approach from the camera's side meets it: the angle of the
    /// outward normal ([`TrueContainer::outer_normal`], by which
    /// [`super::criteria::check_pick`] judges an approach) below or above the horizontal,
    /// at the middle of each piece between the listed section heights (the wall is linear
    /// in between). A level approach is off the normal by this tilt, and one tilted to
    /// match would come up through the table when the wall leans out towards the top, so a
    /// band steeper than the approach tolerance holds no grasp: a bowl's foot curves out at
    /// 40–60°.
    pub fn steepest_wall_tilt_deg(&self, lo: f64, hi: f64) -> f64 {
        let (ux, uy) = self.towards_camera_xy().unwrap_or((1.0, 0.0));
        self.band_heights(lo, hi)
            .windows(2)
            .filter(|w| w[1] - w[0] > 1e-6)
            .filter_map(|w| {
                let z = 0.5 * (w[0] + w[1]);
                let [x, y] = self.outer_at(z).boundary_point(ux, uy);
                self.outer_normal([x, y, z])
            })
            .map(|n| n[2].abs().min(1.0).asin().to_degrees())
            .fold(0.0, f64::max)
    }

    /// The unit horizontal direction from the axis towards the camera, object frame
    /// (`None` when the camera is on the axis).
    pub fn towards_camera_xy(&self) -> Option<(f64, f64)> {
        let c = self.camera_in_object();
        let len = c[0].hypot(c[1]);
        (len > 1e-9).then(|| (c[0] / len, c[1] / len))
    }

    /// `lo`, `hi` and the listed section heights between them, ascending: where the solid,
    /// linear in between, can change across a band.
    pub fn band_heights(&self, lo: f64, hi: f64) -> Vec<f64> {
        let mut heights: Vec<f64> = self
            .section_heights()
            .filter(|z| *z > lo && *z < hi)
            .chain([lo, hi])
            .collect();
        heights.sort_by(f64::total_cmp);
        heights
    }

    /// The heights at which the outer sections are listed (the solid is linear between).
    pub fn section_heights(&self) -> impl Iterator<Item = f64> + '_ {
        self.shape.outer.iter().map(|s| s.z_m)
    }

    /// The object-frame position of the base centre in the camera frame.
    pub fn base_centre_in_camera(&self) -> [f64; 3] {
        self.camera_from_object.translation_m
    }

    /// The camera origin in the object frame.
    pub fn camera_in_object(&self) -> [f64; 3] {
        self.to_object([0.0; 3])
    }
}

/// `a − b` for object-frame points, horizontal part only.
pub fn horizontal_offset(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    d[0].hypot(d[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_rounded_rectangle_distance_reach_and_radii() {
        let s = Section {
            half_x_m: 0.04,
            half_y_m: 0.02,
            corner_radius_m: 0.01,
        };
        assert!((s.signed_distance(0.05, 0.0) - 0.01).abs() < 1e-12);
        assert!((s.signed_distance(0.0, 0.0) + 0.02).abs() < 1e-12);
        // Corner: centre of the corner arc at (0.03, 0.01); a point 0.02 from it along 45°.
        let d = 0.02 / 2f64.sqrt();
        assert!((s.signed_distance(0.03 + d, 0.01 + d) - 0.01).abs() < 1e-12);
        assert!((s.reach(1.0, 0.0) - 0.04).abs() < 1e-12);
        assert!((s.reach(0.0, 1.0) - 0.02).abs() < 1e-12);
        assert_eq!(s.inscribed_radius(), 0.02);
        assert!((s.circumscribed_radius() - (0.03f64.hypot(0.01) + 0.01)).abs() < 1e-12);
        let c = Section {
            half_x_m: 0.03,
            half_y_m: 0.03,
            corner_radius_m: 0.03,
        };
        assert!((c.signed_distance(0.03, 0.04) - 0.02).abs() < 1e-12);
        assert!((c.reach(0.6, 0.8) - 0.03).abs() < 1e-12);
    }
}
