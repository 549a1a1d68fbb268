//! The two rigid-transform operations the proposals need beyond `a4t_core::Pose`:
//! the inverse and the composition `a_from_c = a_from_b ∘ b_from_c`.

use a4t_core::{CoreError, Pose};

/// `b_from_a` from `a_from_b`: `(Rᵀ, −Rᵀ t)`, in frame `frame_id`.
pub fn inverse(a_from_b: &Pose, frame_id: &str) -> Result<Pose, CoreError> {
    let r = &a_from_b.rotation;
    let t = &a_from_b.translation_m;
    let rt: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| r[j][i]));
    let tt: [f64; 3] = std::array::from_fn(|i| -(0..3).map(|k| rt[i][k] * t[k]).sum::<f64>());
    Pose::try_new(rt, tt, frame_id)
}

/// `a_from_c = a_from_b ∘ b_from_c`, in `a_from_b`'s frame.
pub fn compose(a_from_b: &Pose, b_from_c: &Pose) -> Result<Pose, CoreError> {
    let (ra, rb) = (&a_from_b.rotation, &b_from_c.rotation);
    let r: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| ra[i][k] * rb[k][j]).sum()));
    let t = a_from_b.transform_point(b_from_c.translation_m);
    Pose::try_new(r, t, &a_from_b.frame_id)
}

/// A direction (no translation) of frame b expressed in frame a.
pub fn rotate(a_from_b: &Pose, v: [f64; 3]) -> [f64; 3] {
    let r = &a_from_b.rotation;
    std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_inverse_and_compose_give_identity() {
        let p =
            Pose::from_axes([0.3, -0.2, 0.9], [0.0, -1.0, 0.1], [0.1, -0.05, 0.6], "cam").unwrap();
        let inv = inverse(&p, "obj").unwrap();
        let id = compose(&p, &inv).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((id.rotation[i][j] - want).abs() < 1e-12);
            }
            assert!(id.translation_m[i].abs() < 1e-12);
        }
        let q = [0.02, 0.03, -0.01];
        let back = inv.transform_point(p.transform_point(q));
        for k in 0..3 {
            assert!((back[k] - q[k]).abs() < 1e-12);
        }
        let v = rotate(&p, [0.0, 0.0, 1.0]);
        assert_eq!(v, p.axis(2));
    }
}
