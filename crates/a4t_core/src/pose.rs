//! Rigid transforms (SE(3)) for gripper poses and object placements.
//!
//! Serialised with the 4x4 matrix and translation + quaternion (x, y, z, w), the frame id
//! and the units, plus a UR-style axis-angle rotation vector (DESIGN.md, "Conventions").

use crate::CoreError;
use crate::geometry::Vec3;
use serde::{Deserialize, Serialize};

/// `frame_from_body`: maps points of the body (gripper, object) into `frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Rotation matrix, row-major; columns are the body axes in the frame.
    pub rotation: [[f64; 3]; 3],
    /// Origin of the body in the frame, metres.
    pub translation_m: [f64; 3],
    /// Name of the frame (e.g. "camera_opencv").
    pub frame_id: String,
}

/// The JSON form of a [`Pose`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRecord {
    /// Frame the pose is expressed in.
    pub frame_id: String,
    /// Always "m".
    pub units: String,
    /// Row-major homogeneous matrix.
    pub matrix: [[f64; 4]; 4],
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Unit quaternion (x, y, z, w), w ≥ 0.
    pub quaternion_xyzw: [f64; 4],
    /// Rotation vector (axis · angle, radians), as UR controllers take it.
    pub axis_angle: [f64; 3],
}

impl Pose {
    /// A pose from its parts; fails unless `rotation` is orthonormal with determinant +1
    /// (within 1e-6) and everything is finite.
    pub fn try_new(
        rotation: [[f64; 3]; 3],
        translation_m: [f64; 3],
        frame_id: &str,
    ) -> Result<Self, CoreError> {
        let bad = |reason: String| Err(CoreError::InvalidPose { reason });
        if rotation
            .iter()
            .flatten()
            .chain(translation_m.iter())
            .any(|v| !v.is_finite())
        {
            return bad("non-finite entry".into());
        }
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| rotation[k][i] * rotation[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-6 {
                    return bad(format!(
                        "rotation is not orthonormal (RᵀR[{i}][{j}] = {dot})"
                    ));
                }
            }
        }
        if det3(&rotation) < 0.0 {
            return bad("rotation has determinant −1 (a reflection)".into());
        }
        Ok(Self {
            rotation,
            translation_m,
            frame_id: frame_id.to_string(),
        })
    }

    /// The pose whose body axes x, y, z are the given columns (re-orthonormalised:
    /// z kept, y made perpendicular to z, x = y × z).
    pub fn from_axes(
        z_axis: [f64; 3],
        y_hint: [f64; 3],
        translation_m: [f64; 3],
        frame_id: &str,
    ) -> Result<Self, CoreError> {
        let z = normalize(z_axis).ok_or_else(|| CoreError::InvalidPose {
            reason: "zero z axis".into(),
        })?;
        let y0 = sub(y_hint, scale(z, dot(y_hint, z)));
        let y = normalize(y0).ok_or_else(|| CoreError::InvalidPose {
            reason: "y hint parallel to z axis".into(),
        })?;
        let x = cross(y, z);
        let rotation = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
        Self::try_new(rotation, translation_m, frame_id)
    }

    /// The identity pose in `frame_id`.
    pub fn identity(frame_id: &str) -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [0.0; 3],
            frame_id: frame_id.to_string(),
        }
    }

    /// Body axis `i` (0 = x, 1 = y, 2 = z) expressed in the frame.
    pub fn axis(&self, i: usize) -> [f64; 3] {
        [
            self.rotation[0][i],
            self.rotation[1][i],
            self.rotation[2][i],
        ]
    }

    /// Maps a body point into the frame.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| {
            r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.translation_m[i]
        })
    }

    /// Homogeneous 4x4 matrix, row-major.
    pub fn matrix(&self) -> [[f64; 4]; 4] {
        let r = &self.rotation;
        let t = &self.translation_m;
        [
            [r[0][0], r[0][1], r[0][2], t[0]],
            [r[1][0], r[1][1], r[1][2], t[1]],
            [r[2][0], r[2][1], r[2][2], t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// Unit quaternion (x, y, z, w) with w ≥ 0 (Shepperd's method, numerically stable for
    /// every rotation; Shepperd, J. Guidance and Control 1978).
    pub fn quaternion_xyzw(&self) -> [f64; 4] {
        let m = &self.rotation;
        let tr = m[0][0] + m[1][1] + m[2][2];
        let q = if tr > 0.0 {
            let s = (tr + 1.0).sqrt() * 2.0;
            [
                (m[2][1] - m[1][2]) / s,
                (m[0][2] - m[2][0]) / s,
                (m[1][0] - m[0][1]) / s,
                0.25 * s,
            ]
        } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
            let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
            [
                0.25 * s,
                (m[0][1] + m[1][0]) / s,
                (m[0][2] + m[2][0]) / s,
                (m[2][1] - m[1][2]) / s,
            ]
        } else if m[1][1] > m[2][2] {
            let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
            [
                (m[0][1] + m[1][0]) / s,
                0.25 * s,
                (m[1][2] + m[2][1]) / s,
                (m[0][2] - m[2][0]) / s,
            ]
        } else {
            let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
            [
                (m[0][2] + m[2][0]) / s,
                (m[1][2] + m[2][1]) / s,
                0.25 * s,
                (m[1][0] - m[0][1]) / s,
            ]
        };
        let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
        let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
        q.map(|v| sign * v / n)
    }

    /// Rotation vector axis · angle (radians), from the quaternion.
    pub fn axis_angle(&self) -> [f64; 3] {
        let q = self.quaternion_xyzw();
        let s = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        if s < 1e-12 {
            return [0.0; 3];
        }
        let angle = 2.0 * s.atan2(q[3]);
        [q[0] / s * angle, q[1] / s * angle, q[2] / s * angle]
    }

    /// The serialisable record.
    pub fn to_record(&self) -> PoseRecord {
        PoseRecord {
            frame_id: self.frame_id.clone(),
            units: "m".into(),
            matrix: self.matrix(),
            translation: self.translation_m,
            quaternion_xyzw: self.quaternion_xyzw(),
            axis_angle: self.axis_angle(),
        }
    }

    /// Back from a record; the matrix is authoritative and is validated.
    pub fn from_record(rec: &PoseRecord) -> Result<Self, CoreError> {
        let m = &rec.matrix;
        let rotation = [
            [m[0][0], m[0][1], m[0][2]],
            [m[1][0], m[1][1], m[1][2]],
            [m[2][0], m[2][1], m[2][2]],
        ];
        Self::try_new(rotation, [m[0][3], m[1][3], m[2][3]], &rec.frame_id)
    }
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Dot product of two arrays ([`Vec3::dot`]). The `[f64; 3]` helpers below serve code that
/// keeps points in records and poses as plain arrays; they compute through [`Vec3`], so the
/// workspace has one implementation of each operation.
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    Vec3::from(a).dot(b.into())
}
/// Cross product `a × b` ([`Vec3::cross`]).
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    Vec3::from(a).cross(b.into()).into()
}
/// `a − b`.
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    (Vec3::from(a) - b.into()).into()
}
/// `a + b`.
#[inline]
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    (Vec3::from(a) + b.into()).into()
}
/// `s · a`.
#[inline]
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    (Vec3::from(a) * s).into()
}
/// Euclidean length ([`Vec3::len`]).
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    Vec3::from(a).len()
}
/// `a / |a|`, or `None` for a (near-)zero vector ([`Vec3::normalized`]).
#[inline]
pub fn normalize(a: [f64; 3]) -> Option<[f64; 3]> {
    Vec3::from(a).normalized().map(Into::into)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_quaternion_of_90deg_about_z() {
        let p = Pose::try_new(
            [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            [1.0, 2.0, 3.0],
            "cam",
        )
        .unwrap();
        let q = p.quaternion_xyzw();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (a, b) in q.iter().zip([0.0, 0.0, h, h]) {
            assert!((a - b).abs() < 1e-12, "{q:?}");
        }
        let aa = p.axis_angle();
        assert!((aa[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(p.transform_point([1.0, 0.0, 0.0]), [1.0, 3.0, 3.0]);
    }

    #[test]
    fn test_record_round_trip_and_reflection_rejected() {
        let p =
            Pose::from_axes([0.0, 0.0, 1.0], [0.0, 1.0, 0.2], [0.1, 0.2, 0.3], "camera").unwrap();
        let rec = p.to_record();
        let json = serde_json::to_string(&rec).unwrap();
        let back = Pose::from_record(&serde_json::from_str(&json).unwrap()).unwrap();
        assert_eq!(back, p);
        let e = Pose::try_new(
            [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0; 3],
            "c",
        )
        .unwrap_err();
        assert!(e.to_string().contains("reflection"));
    }
}
