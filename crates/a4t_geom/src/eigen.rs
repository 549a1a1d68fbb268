//! Eigen-decomposition of a symmetric 3x3 matrix by the cyclic Jacobi method.
//!
//! Golub & Van Loan, "Matrix Computations", 4th ed., §8.5.2–8.5.3 (the symmetric Schur
//! decomposition `sym.schur2` and the cyclic Jacobi sweep). Jacobi is slower than a
//! closed-form cubic solve but is accurate to a few ulps even for nearly repeated
//! eigenvalues, which is exactly the case of noisy, nearly planar points.

/// Eigenvalues in ascending order and the matching unit eigenvectors (`vectors[i]` belongs
/// to `values[i]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymmetricEigen3 {
    /// Eigenvalues, ascending.
    pub values: [f64; 3],
    /// Unit eigenvectors, `vectors[i]` for `values[i]`.
    pub vectors: [[f64; 3]; 3],
}

/// Eigen-decomposition of the symmetric matrix `a` (only its upper triangle is read).
/// Returns `None` if `a` has a non-finite entry.
pub fn symmetric_eigen3(a: [[f64; 3]; 3]) -> Option<SymmetricEigen3> {
    if a.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let mut m = a;
    for i in 0..3 {
        for j in 0..i {
            m[i][j] = m[j][i];
        }
    }
    // v accumulates the rotations: columns are eigenvectors.
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale: f64 = m.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    if scale > 0.0 {
        for _sweep in 0..64 {
            let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
            if off.sqrt() <= 1e-17 * scale {
                break;
            }
            for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
                if m[p][q] == 0.0 {
                    continue;
                }
                // sym.schur2: c, s zeroing m[p][q].
                let tau = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
                let t = if tau >= 0.0 {
                    1.0 / (tau + (1.0 + tau * tau).sqrt())
                } else {
                    -1.0 / (-tau + (1.0 + tau * tau).sqrt())
                };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                // m <- Jᵀ m J with J the rotation in the (p, q) plane.
                for k in 0..3 {
                    let mkp = m[k][p];
                    let mkq = m[k][q];
                    m[k][p] = c * mkp - s * mkq;
                    m[k][q] = s * mkp + c * mkq;
                }
                for k in 0..3 {
                    let mpk = m[p][k];
                    let mqk = m[q][k];
                    m[p][k] = c * mpk - s * mqk;
                    m[q][k] = s * mpk + c * mqk;
                }
                for row in v.iter_mut() {
                    let vp = row[p];
                    let vq = row[q];
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| m[i][i].total_cmp(&m[j][j]));
    let values = order.map(|i| m[i][i]);
    let vectors = order.map(|i| [v[0][i], v[1][i], v[2][i]]);
    Some(SymmetricEigen3 { values, vectors })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat_vec(a: &[[f64; 3]; 3], x: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|j| a[i][j] * x[j]).sum())
    }

    #[test]
    fn test_known_spectrum() {
        // [[2,1,0],[1,2,0],[0,0,5]] has eigenvalues 1, 3, 5 (by hand: 2 ± 1 and 5).
        let a = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
        let e = symmetric_eigen3(a).unwrap();
        for (got, want) in e.values.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 1e-14, "{:?}", e.values);
        }
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let v0 = e.vectors[0];
        assert!((v0[0].abs() - s).abs() < 1e-14 && (v0[0] + v0[1]).abs() < 1e-14);
    }

    #[test]
    fn test_residuals_of_a_dense_matrix() {
        let a = [[4.0, -2.0, 0.5], [-2.0, 3.0, 1.5], [0.5, 1.5, 1e-9]];
        let e = symmetric_eigen3(a).unwrap();
        let trace: f64 = e.values.iter().sum();
        assert!((trace - (7.0 + 1e-9)).abs() < 1e-12);
        for i in 0..3 {
            let av = mat_vec(&a, e.vectors[i]);
            for k in 0..3 {
                assert!((av[k] - e.values[i] * e.vectors[i][k]).abs() < 1e-12);
            }
            let n: f64 = e.vectors[i].iter().map(|x| x * x).sum();
            assert!((n - 1.0).abs() < 1e-14);
        }
        assert!(e.values[0] <= e.values[1] && e.values[1] <= e.values[2]);
    }

    #[test]
    fn test_non_finite_rejected() {
        let mut a = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        a[1][2] = f64::NAN;
        assert!(symmetric_eigen3(a).is_none());
    }
}
