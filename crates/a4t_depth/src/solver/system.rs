//! The normal equations `AᵀA x = Aᵀb` over a subset of pixels as a 5-point [`Stencil`]
//! (assembled by [`super::assembly`]), their sparse Cholesky factorisation (faer, AMD
//! ordering) and a Jacobi-preconditioned conjugate-gradient solve for well-conditioned
//! blocks.

use crate::DepthError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// No neighbour.
pub(crate) const NONE: u32 = u32::MAX;

/// The normal equations of the unknowns as a 5-point stencil (upper part: up and left links).
pub(crate) struct Stencil {
    /// Image width (to name pixels in errors).
    pub width: usize,
    /// Unknown → pixel.
    pub pixels: Vec<u32>,
    /// Diagonal.
    pub diag: Vec<f64>,
    /// Unknown index of the up neighbour, or NONE.
    pub up: Vec<u32>,
    /// Coefficient of the up link.
    pub up_val: Vec<f64>,
    /// Unknown index of the left neighbour, or NONE.
    pub left: Vec<u32>,
    /// Coefficient of the left link.
    pub left_val: Vec<f64>,
    /// Right-hand side from the data term.
    pub rhs_base: Vec<f64>,
    /// `(unknown, fixed pixel, h)`: the right-hand side gets `−h · value[pixel]`.
    pub couplings: Vec<(u32, u32, f64)>,
}

impl Stencil {
    /// The unknowns `pixels` of an image `width` wide, with no term yet: zero diagonal and
    /// right-hand side, no links, no couplings.
    pub fn unlinked(width: usize, pixels: Vec<u32>) -> Self {
        let m = pixels.len();
        Self {
            width,
            pixels,
            diag: vec![0.0; m],
            up: vec![NONE; m],
            up_val: vec![0.0; m],
            left: vec![NONE; m],
            left_val: vec![0.0; m],
            rhs_base: vec![0.0; m],
            couplings: Vec::new(),
        }
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.pixels.len()
    }

    /// Stored entries of the upper triangle.
    pub fn nonzeros(&self) -> usize {
        self.len()
            + self.up.iter().filter(|i| **i != NONE).count()
            + self.left.iter().filter(|i| **i != NONE).count()
    }

    /// The right-hand side with the fixed pixels at `values` (full-image slice).
    pub fn rhs(&self, values: &[f64]) -> Vec<f64> {
        let mut b = Vec::new();
        self.rhs_into(values, &mut b);
        b
    }

    /// [`Stencil::rhs`] into `b` (its allocation reused).
    pub fn rhs_into(&self, values: &[f64], b: &mut Vec<f64>) {
        b.clear();
        b.extend_from_slice(&self.rhs_base);
        for &(j, p, h) in &self.couplings {
            b[j as usize] -= h * values[p as usize];
        }
    }

    /// The first unknown (as pixel) whose diagonal is zero: no term determines it.
    pub fn zero_diagonal(&self) -> Option<usize> {
        self.diag
            .iter()
            .position(|d| *d <= 0.0)
            .map(|j| self.pixels[j] as usize)
    }
}

/// A [`Stencil`] prepared for conjugate gradients, stored for the least memory traffic:
/// the CG is bound by memory bandwidth (one iteration streams every coefficient), so
/// each link is stored once. Unknowns are numbered in row-major pixel order, so the left
/// and right neighbours of unknown j are j − 1 and j + 1 (coefficients `left_val[j]` and
/// `left_val[j + 1]`, 0 where there is no link); the up neighbour is `up[j]` and the down
/// neighbour `down[j]`, whose coefficient is that neighbour's own `up_val`.
pub(crate) struct CgOperator<'a> {
    diag: &'a [f64],
    left_val: &'a [f64],
    up: &'a [u32],
    up_val: &'a [f64],
    down: Vec<u32>,
}

/// Rows per parallel chunk (partial sums are added in chunk order: deterministic).
const CG_CHUNK: usize = 8192;

impl<'a> CgOperator<'a> {
    /// The operator of `stencil` (its coefficients borrowed, not copied).
    pub fn new(stencil: &'a Stencil) -> Self {
        let m = stencil.len();
        let mut down = vec![NONE; m];
        for (j, &i) in stencil.up.iter().enumerate() {
            if i != NONE {
                down[i as usize] = j as u32;
            }
        }
        debug_assert!((1..m).all(|j| stencil.left[j] == NONE || stencil.left[j] as usize == j - 1));
        Self {
            diag: &stencil.diag,
            left_val: &stencil.left_val,
            up: &stencil.up,
            up_val: &stencil.up_val,
            down,
        }
    }

    fn len(&self) -> usize {
        self.diag.len()
    }

    /// `y = H x` over rows `base..base + y.len()`; returns `Σ x_j y_j` over them.
    fn matvec_rows(&self, x: &[f64], base: usize, y: &mut [f64]) -> f64 {
        let m = self.len();
        let mut dot = 0.0;
        for (k, yj) in y.iter_mut().enumerate() {
            let j = base + k;
            let mut acc = self.diag[j] * x[j];
            if j > 0 {
                acc += self.left_val[j] * x[j - 1];
            }
            if j + 1 < m {
                acc += self.left_val[j + 1] * x[j + 1];
            }
            let i = self.up[j];
            if i != NONE {
                acc += self.up_val[j] * x[i as usize];
            }
            let i = self.down[j];
            if i != NONE {
                acc += self.up_val[i as usize] * x[i as usize];
            }
            *yj = acc;
            dot += x[j] * acc;
        }
        dot
    }

    /// `y = H x` (gather form, parallel over rows); returns `xᵀ H x`.
    fn matvec(&self, x: &[f64], y: &mut [f64]) -> f64 {
        use rayon::prelude::*;
        let parts: Vec<f64> = y
            .par_chunks_mut(CG_CHUNK)
            .enumerate()
            .map(|(c, ys)| self.matvec_rows(x, c * CG_CHUNK, ys))
            .collect();
        parts.iter().sum()
    }

    /// Jacobi-preconditioned conjugate gradients (Hestenes & Stiefel 1952; Saad, "Iterative
    /// Methods for Sparse Linear Systems", Alg. 9.1) from `x` (warm start), until
    /// `‖b − Hx‖∞ ≤ residual_tol` or `max_iter`. Returns the iterations used.
    /// Meant for blocks where every unknown carries the data weight: then
    /// `H = w_D² I + K` with K ⪰ 0 coupling only neighbours, so a residual r causes a
    /// local error of about `r / w_D²` (the caller sets the tolerance from that), and the
    /// condition number is small (≈ 1 + 8(t·fx)²|r|²/w_D², about 10 at 1280x720).
    /// Each iteration makes three passes over the vectors (the matrix product with `pᵀHp`;
    /// the updates of x and r with `rᵀD⁻¹r` and `‖r‖∞`; the new direction), the
    /// preconditioner `D⁻¹` applied by division rather than read from memory.
    /// `work` holds the iteration's vectors, kept between calls.
    pub fn cg(
        &self,
        b: &[f64],
        x: &mut [f64],
        residual_tol: f64,
        max_iter: usize,
        work: &mut CgWork,
    ) -> usize {
        use rayon::prelude::*;
        let m = self.len();
        let d = self.diag;
        let CgWork { r, p, ap } = work;
        for v in [&mut *r, &mut *p, &mut *ap] {
            v.resize(m, 0.0);
        }
        self.matvec(x, r);
        // r = b − Hx, p = D⁻¹r, with rᵀD⁻¹r and ‖r‖∞, in one parallel pass.
        let parts: Vec<(f64, f64)> = r
            .par_chunks_mut(CG_CHUNK)
            .zip(p.par_chunks_mut(CG_CHUNK))
            .zip(b.par_chunks(CG_CHUNK).zip(d.par_chunks(CG_CHUNK)))
            .map(|((rs, ps), (bs, ds))| {
                let (mut rz, mut rmax) = (0.0f64, 0.0f64);
                for (((ri, pi), bi), di) in rs.iter_mut().zip(ps.iter_mut()).zip(bs).zip(ds) {
                    *ri = bi - *ri;
                    *pi = *ri / di;
                    rz += *ri * *pi;
                    rmax = rmax.max(ri.abs());
                }
                (rz, rmax)
            })
            .collect();
        let mut rz: f64 = parts.iter().map(|t| t.0).sum();
        let mut rmax = parts.iter().fold(0.0f64, |a, t| a.max(t.1));
        for it in 0..max_iter {
            if rmax <= residual_tol {
                return it;
            }
            let pap = self.matvec(p, ap);
            if pap.is_nan() || pap <= 0.0 {
                return it;
            }
            let alpha = rz / pap;
            let parts: Vec<(f64, f64)> = x
                .par_chunks_mut(CG_CHUNK)
                .zip(r.par_chunks_mut(CG_CHUNK))
                .zip(p.par_chunks(CG_CHUNK).zip(ap.par_chunks(CG_CHUNK)))
                .zip(d.par_chunks(CG_CHUNK))
                .map(|(((xs, rs), (ps, aps)), ds)| {
                    let (mut rz, mut rmax) = (0.0f64, 0.0f64);
                    for ((((xi, ri), pi), api), di) in
                        xs.iter_mut().zip(rs.iter_mut()).zip(ps).zip(aps).zip(ds)
                    {
                        *xi += alpha * pi;
                        *ri -= alpha * api;
                        rz += *ri * *ri / di;
                        rmax = rmax.max(ri.abs());
                    }
                    (rz, rmax)
                })
                .collect();
            let rz_new: f64 = parts.iter().map(|t| t.0).sum();
            rmax = parts.iter().fold(0.0f64, |a, t| a.max(t.1));
            let beta = rz_new / rz;
            rz = rz_new;
            p.par_chunks_mut(CG_CHUNK)
                .zip(r.par_chunks(CG_CHUNK).zip(d.par_chunks(CG_CHUNK)))
                .for_each(|(ps, (rs, ds))| {
                    for ((pi, ri), di) in ps.iter_mut().zip(rs).zip(ds) {
                        *pi = ri / di + beta * *pi;
                    }
                });
        }
        max_iter
    }
}

/// The vectors of [`CgOperator::cg`]'s iteration, reused across calls.
#[derive(Default)]
pub(crate) struct CgWork {
    r: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
}

/// Symbolic factorisations kept per sparsity pattern (the set of unknown pixels and the
/// image width determine it), so that a repeated solve with the same holes skips the AMD
/// ordering and the symbolic analysis (faer's symbolic/numeric split). Holds the last
/// [`SymbolicCache::CAPACITY`] patterns; safe to share between threads.
#[derive(Default)]
pub struct SymbolicCache {
    entries: std::sync::Mutex<Vec<CacheEntry>>,
}

struct CacheEntry {
    width: usize,
    pixels: Vec<u32>,
    symbolic: std::sync::Arc<SymbolicCholesky<u32>>,
}

impl SymbolicCache {
    /// Patterns kept.
    pub const CAPACITY: usize = 16;

    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    fn get(&self, width: usize, pixels: &[u32]) -> Option<std::sync::Arc<SymbolicCholesky<u32>>> {
        let entries = self.entries.lock().ok()?;
        entries
            .iter()
            .find(|e| e.width == width && e.pixels == pixels)
            .map(|e| e.symbolic.clone())
    }

    fn put(&self, width: usize, pixels: &[u32], symbolic: std::sync::Arc<SymbolicCholesky<u32>>) {
        if let Ok(mut entries) = self.entries.lock() {
            if entries.len() >= Self::CAPACITY {
                entries.remove(0);
            }
            entries.push(CacheEntry {
                width,
                pixels: pixels.to_vec(),
                symbolic,
            });
        }
    }
}

/// A numeric sparse Cholesky factorisation of a [`Stencil`].
pub(crate) struct Factor {
    symbolic: std::sync::Arc<SymbolicCholesky<u32>>,
    values: Vec<f64>,
    pixels: Vec<u32>,
    /// Time of the symbolic analysis (AMD ordering, elimination tree, supernodes), s.
    pub symbolic_s: f64,
    /// Time of the numeric factorisation, s.
    pub numeric_s: f64,
}

impl Factor {
    /// Orders with AMD (never the natural order: 100× slower on images, DESIGN.md) and
    /// factors `H = LLᵀ` in f64.
    pub fn new(
        stencil: &Stencil,
        par: Par,
        cache: Option<&SymbolicCache>,
    ) -> Result<Self, DepthError> {
        if let Some(p) = stencil.zero_diagonal() {
            let w = stencil.width;
            return Err(DepthError::Singular {
                y: p / w,
                x: p % w,
                reason: "zero diagonal".into(),
            });
        }
        let m = stencil.len();
        // Upper-triangular CSC: column j holds rows up[j] < left[j] < j (row-major order).
        let mut col_ptr = Vec::with_capacity(m + 1);
        let mut row_idx = Vec::with_capacity(stencil.nonzeros());
        let mut vals = Vec::with_capacity(stencil.nonzeros());
        col_ptr.push(0u32);
        for j in 0..m {
            if stencil.up[j] != NONE {
                row_idx.push(stencil.up[j]);
                vals.push(stencil.up_val[j]);
            }
            if stencil.left[j] != NONE {
                row_idx.push(stencil.left[j]);
                vals.push(stencil.left_val[j]);
            }
            row_idx.push(j as u32);
            vals.push(stencil.diag[j]);
            col_ptr.push(row_idx.len() as u32);
        }
        let t0 = std::time::Instant::now();
        let sym = SymbolicSparseColMatRef::new_checked(m, m, &col_ptr, None, &row_idx);
        // AMD (measured: a geometric nested dissection gave 1.2–2.8× more fill here).
        let cached = cache.and_then(|c| c.get(stencil.width, &stencil.pixels));
        let symbolic = match cached {
            Some(s) => s,
            None => {
                let s = std::sync::Arc::new(
                    factorize_symbolic_cholesky(
                        sym,
                        Side::Upper,
                        SymmetricOrdering::Amd,
                        Default::default(),
                    )
                    .map_err(|e| DepthError::Factorization {
                        reason: format!("symbolic analysis: {e:?}"),
                    })?,
                );
                if let Some(c) = cache {
                    c.put(stencil.width, &stencil.pixels, s.clone());
                }
                s
            }
        };
        let symbolic_s = t0.elapsed().as_secs_f64();
        let t1 = std::time::Instant::now();
        let mut values = Vec::new();
        values
            .try_reserve_exact(symbolic.len_val())
            .map_err(|_| DepthError::Factorization {
                reason: format!("out of memory for {} factor values", symbolic.len_val()),
            })?;
        values.resize(symbolic.len_val(), 0.0f64);
        let mat = SparseColMatRef::new(sym, &vals);
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        )
        .map_err(|_| DepthError::Factorization {
            reason: "out of memory for the factorisation workspace".into(),
        })?;
        let res = symbolic.factorize_numeric_llt::<f64>(
            &mut values,
            mat,
            Side::Upper,
            LltRegularization::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        if let Err(e) = res {
            let reason = format!("{e:?}");
            let faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } = e;
            let index = Some(index);
            return match index {
                Some(k) => {
                    // The pivot index is in the permuted order.
                    let j = match symbolic.perm() {
                        Some(perm) => perm.arrays().0[k.min(m - 1)] as usize,
                        None => k.min(m - 1),
                    };
                    let p = stencil.pixels[j] as usize;
                    let w = stencil.width;
                    Err(DepthError::Singular {
                        y: p / w,
                        x: p % w,
                        reason: format!("non-positive pivot: {reason}"),
                    })
                }
                None => Err(DepthError::Factorization { reason }),
            };
        }
        let numeric_s = t1.elapsed().as_secs_f64();
        Ok(Self {
            symbolic,
            values,
            pixels: stencil.pixels.clone(),
            symbolic_s,
            numeric_s,
        })
    }

    /// Stored values of the factor L.
    pub fn factor_nonzeros(&self) -> usize {
        self.values.len()
    }

    /// Solves `H x = b` in place.
    pub fn solve_in_place(&self, b: &mut [f64], par: Par) {
        let m = b.len();
        debug_assert_eq!(m, self.pixels.len());
        let llt = LltRef::new(&self.symbolic, &self.values);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        let rhs = MatMut::from_column_major_slice_mut(b, m, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, par, MemStack::new(&mut mem));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w`x`h` grid with every 7th pixel absent, pseudo-random negative links and a
    /// diagonal that dominates them (so the matrix is symmetric positive definite), and a
    /// pseudo-random right-hand side.
    fn grid_stencil(w: usize, h: usize) -> Stencil {
        use crate::solver::assembly::{FIXED, Roles};
        let roles = Roles::new(w * h, |p| p % 7 != 3, |_| false);
        let mut s = Stencil::unlinked(w, roles.pixels.clone());
        let mut rng = a4t_geom::rng::SplitMix64::new(7);
        let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        for (j, &p) in roles.pixels.iter().enumerate() {
            let p = p as usize;
            s.diag[j] += 0.5 + uniform();
            s.rhs_base[j] = uniform() - 0.5;
            let (y, x) = (p / w, p % w);
            let neighbours = [(x > 0).then(|| p - 1), (y > 0).then(|| p - w)];
            for (k, q) in neighbours.into_iter().enumerate() {
                let Some(q) = q.filter(|q| roles.index[*q] < FIXED) else {
                    continue;
                };
                let i = roles.index[q] as usize;
                let v = -uniform();
                s.diag[i] -= v;
                s.diag[j] -= v;
                if k == 0 {
                    (s.left[j], s.left_val[j]) = (i as u32, v);
                } else {
                    (s.up[j], s.up_val[j]) = (i as u32, v);
                }
            }
        }
        s
    }

    /// `H x` from the stencil's link lists in scatter form: independent of the operator's
    /// gather by neighbour position.
    fn reference_product(s: &Stencil, x: &[f64]) -> Vec<f64> {
        let mut y: Vec<f64> = s.diag.iter().zip(x).map(|(d, v)| d * v).collect();
        for j in 0..s.len() {
            for (i, v) in [(s.up[j], s.up_val[j]), (s.left[j], s.left_val[j])] {
                if i != NONE {
                    y[j] += v * x[i as usize];
                    y[i as usize] += v * x[j];
                }
            }
        }
        y
    }

    #[test]
    fn test_cg_operator_product_matches_the_link_lists() {
        // More unknowns than one parallel chunk, so that chunk edges are crossed.
        let s = grid_stencil(120, 90);
        assert!(s.len() > CG_CHUNK);
        let x: Vec<f64> = (0..s.len())
            .map(|j| ((j * 37) % 101) as f64 - 50.0)
            .collect();
        let want = reference_product(&s, &x);
        let op = CgOperator::new(&s);
        let mut got = vec![0.0; s.len()];
        let dot = op.matvec(&x, &mut got);
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
        }
        let want_dot: f64 = x.iter().zip(&want).map(|(a, b)| a * b).sum();
        assert!((dot - want_dot).abs() <= 1e-10 * want_dot.abs());
    }

    #[test]
    fn test_cg_solution_matches_the_cholesky_solution() {
        let s = grid_stencil(120, 90);
        let b = s.rhs(&[]);
        let mut direct = b.clone();
        Factor::new(&s, Par::Seq, None)
            .expect("diagonally dominant: positive definite")
            .solve_in_place(&mut direct, Par::Seq);
        let mut x = vec![0.0; s.len()];
        let iterations = CgOperator::new(&s).cg(&b, &mut x, 1e-12, 1000, &mut CgWork::default());
        assert!(
            iterations > 0 && iterations < 1000,
            "{iterations} iterations"
        );
        let max_diff = x
            .iter()
            .zip(&direct)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(max_diff < 1e-10, "CG and Cholesky differ by {max_diff}");
    }
}
