//! Assembly of the normal equations `AᵀA x = Aᵀb` of the depth2depth energy over a subset
//! of pixels (the others fixed at given values or absent), as a 5-point [`Stencil`].
//!
//! Two forms with the same bits: [`Stencil::scatter`], a row-major pass over pairs on the
//! calling thread (small and masked solves), and [`Stencil::gather`] for large images:
//! each unknown reads the coefficients of its four pairs and writes only its own row, so
//! rows are built in parallel without conflicts, the additions made in the scatter's order
//! (up pair, left pair, data term, right pair, down pair; checked by the tests).
//!
//! The gather computes each pair once, as the scatter does: every unknown first computes
//! the pairs with its right and down neighbours (in parallel), then reads those of its up
//! and left neighbours from them, or computes them where that neighbour is fixed (a fixed
//! pixel has no row). Measured on the drop-in: computing all four pairs per unknown cost
//! 6 ms per 640x360 frame more.

use super::problem::Problem;
use super::system::{NONE, Stencil};
use rayon::prelude::*;

/// Role marker: the pixel's depth is fixed at the value given to the assembly.
pub(crate) const FIXED: u32 = u32::MAX - 1;
/// Role marker: the pixel takes no part (no value; terms touching it are dropped).
pub(crate) const ABSENT: u32 = u32::MAX;

/// For each pixel, its unknown index, or [`FIXED`] / [`ABSENT`].
pub(crate) struct Roles {
    /// Per pixel.
    pub index: Vec<u32>,
    /// Unknown index → pixel.
    pub pixels: Vec<u32>,
}

impl Roles {
    /// Unknowns = pixels where `unknown(p)`; the rest fixed where `fixed(p)`, else absent.
    pub fn new(n: usize, unknown: impl Fn(usize) -> bool, fixed: impl Fn(usize) -> bool) -> Self {
        let mut index = vec![ABSENT; n];
        let mut pixels = Vec::new();
        for (p, slot) in index.iter_mut().enumerate() {
            if unknown(p) {
                *slot = pixels.len() as u32;
                pixels.push(p as u32);
            } else if fixed(p) {
                *slot = FIXED;
            }
        }
        Self { index, pixels }
    }
}

/// The 4-connected components of `inside` (a `w`-wide row-major mask), as independent
/// blocks: `index[p]` is p's index within its component (row-major), [`FIXED`] outside the
/// mask; `pixels[c]` lists component c's pixels in row-major order. Components are
/// numbered by their first pixel in row-major order.
pub(crate) struct Components {
    pub index: Vec<u32>,
    pub pixels: Vec<Vec<u32>>,
}

impl Components {
    /// Flood fill from each pixel not yet reached, in row-major order.
    pub fn of_mask(inside: &[bool], w: usize, h: usize) -> Self {
        let n = w * h;
        let mut label = vec![NONE; n];
        let mut count = 0u32;
        let mut stack = Vec::new();
        for start in 0..n {
            if !inside[start] || label[start] != NONE {
                continue;
            }
            label[start] = count;
            stack.push(start);
            while let Some(p) = stack.pop() {
                super::anchoring::for_neighbours(p, w, h, |q| {
                    if inside[q] && label[q] == NONE {
                        label[q] = count;
                        stack.push(q);
                    }
                });
            }
            count += 1;
        }
        let mut index = vec![FIXED; n];
        let mut pixels = vec![Vec::new(); count as usize];
        for (p, &c) in label.iter().enumerate() {
            if c != NONE {
                let list = &mut pixels[c as usize];
                index[p] = list.len() as u32;
                list.push(p as u32);
            }
        }
        Self { index, pixels }
    }
}

impl Problem {
    /// Coefficients `[h_pp, h_qq, h_pq]` of the pair of pixel p and its right neighbour
    /// ([`Problem::pair`]).
    #[inline]
    fn right_pair(&self, p: usize) -> [f64; 3] {
        let w = self.size.width;
        let (y, x) = (p / w, p % w);
        self.pair(p, p + 1, self.ray(y, x), self.ray(y, x + 1))
    }

    /// Coefficients of the pair of pixel p and its down neighbour.
    #[inline]
    fn down_pair(&self, p: usize) -> [f64; 3] {
        let w = self.size.width;
        let (y, x) = (p / w, p % w);
        self.pair(p, p + w, self.ray(y, x), self.ray(y + 1, x))
    }
}

/// Unknowns per parallel chunk of the assembly.
const ASSEMBLY_CHUNK: usize = super::problem::PAR_MIN;

impl Stencil {
    /// The assembly as a row-major scatter over pairs, on the calling thread: each pair
    /// computed once, its three coefficients added to both rows (the sequential form,
    /// for small images; [`Stencil::gather`] gives the same bits in parallel).
    pub fn scatter(problem: &Problem, roles: &Roles) -> Stencil {
        let (w, h) = (problem.size.width, problem.size.height);
        let mut s = Stencil::unlinked(w, roles.pixels.clone());
        let role = &roles.index;
        for y in 0..h {
            for x in 0..w {
                let p = y * w + x;
                let rp_role = role[p];
                if rp_role == ABSENT {
                    continue;
                }
                if rp_role < FIXED && problem.obs[p] > 0.0 {
                    let j = rp_role as usize;
                    s.diag[j] += problem.data_w2;
                    s.rhs_base[j] += problem.data_w2 * problem.obs[p];
                }
                let rp = problem.ray(y, x);
                for (q, qy, qx, is_right) in [(p + 1, y, x + 1, true), (p + w, y + 1, x, false)] {
                    if qx >= w || qy >= h {
                        continue;
                    }
                    let rq_role = role[q];
                    if rq_role == ABSENT || (rp_role >= FIXED && rq_role >= FIXED) {
                        continue;
                    }
                    let [hpp, hqq, hpq] = problem.pair(p, q, rp, problem.ray(qy, qx));
                    match (rp_role < FIXED, rq_role < FIXED) {
                        (true, true) => {
                            let (i, j) = (rp_role as usize, rq_role as usize);
                            s.diag[i] += hpp;
                            s.diag[j] += hqq;
                            if is_right {
                                (s.left[j], s.left_val[j]) = (i as u32, hpq);
                            } else {
                                (s.up[j], s.up_val[j]) = (i as u32, hpq);
                            }
                        }
                        (true, false) => {
                            s.diag[rp_role as usize] += hpp;
                            s.couplings.push((rp_role, q as u32, hpq));
                        }
                        (false, true) => {
                            s.diag[rq_role as usize] += hqq;
                            s.couplings.push((rq_role, p as u32, hpq));
                        }
                        (false, false) => {}
                    }
                }
            }
        }
        s
    }

    /// Assembles the unknowns `pixels` (row-major), where `index[q]` is the unknown index
    /// of pixel q, or [`FIXED`] / [`ABSENT`], for every pixel q of `pixels` and their
    /// 4-neighbours. Terms (DESIGN.md, "Global optimisation"): E_D on every observed
    /// unknown, and for each pair with at least one unknown end and no absent end its
    /// smoothness and tangent coefficients ([`Problem::pair`]); a fixed end moves its part
    /// to the right-hand side (a coupling).
    pub fn gather(problem: &Problem, index: &[u32], pixels: Vec<u32>) -> Self {
        let (w, h) = (problem.size.width, problem.size.height);
        // The pairs each unknown owns: with its right and with its down neighbour (zero
        // where there is none or it is absent).
        let own: Vec<[[f64; 3]; 2]> = pixels
            .par_iter()
            .with_min_len(ASSEMBLY_CHUNK)
            .map(|&p| {
                let p = p as usize;
                let (y, x) = (p / w, p % w);
                let right = if x + 1 < w && index[p + 1] != ABSENT {
                    problem.right_pair(p)
                } else {
                    [0.0; 3]
                };
                let down = if y + 1 < h && index[p + w] != ABSENT {
                    problem.down_pair(p)
                } else {
                    [0.0; 3]
                };
                [right, down]
            })
            .collect();
        let mut s = Self::unlinked(w, pixels);
        let Stencil {
            pixels,
            diag,
            up,
            up_val,
            left,
            left_val,
            rhs_base,
            couplings,
            ..
        } = &mut s;
        let chunk_couplings: Vec<Vec<(u32, u32, f64)>> = pixels
            .par_chunks(ASSEMBLY_CHUNK)
            .zip(diag.par_chunks_mut(ASSEMBLY_CHUNK))
            .zip(up.par_chunks_mut(ASSEMBLY_CHUNK))
            .zip(up_val.par_chunks_mut(ASSEMBLY_CHUNK))
            .zip(left.par_chunks_mut(ASSEMBLY_CHUNK))
            .zip(left_val.par_chunks_mut(ASSEMBLY_CHUNK))
            .zip(rhs_base.par_chunks_mut(ASSEMBLY_CHUNK))
            .enumerate()
            .map(
                |(c, ((((((pixels, diag), up), up_val), left), left_val), rhs))| {
                    let mut out = Vec::new();
                    for k in 0..pixels.len() {
                        let j = (c * ASSEMBLY_CHUNK + k) as u32;
                        let p = pixels[k] as usize;
                        let (y, x) = (p / w, p % w);
                        let mut d = 0.0;
                        // The pairs whose other end comes first in row-major order: p is their
                        // second end (h_qq), the link is stored on p's row.
                        if y > 0 && index[p - w] != ABSENT {
                            match index[p - w] {
                                FIXED => {
                                    let [_, hqq, hpq] = problem.down_pair(p - w);
                                    d += hqq;
                                    out.push((j, (p - w) as u32, hpq));
                                }
                                i => {
                                    let [_, hqq, hpq] = own[i as usize][1];
                                    d += hqq;
                                    (up[k], up_val[k]) = (i, hpq);
                                }
                            }
                        }
                        if x > 0 && index[p - 1] != ABSENT {
                            match index[p - 1] {
                                FIXED => {
                                    let [_, hqq, hpq] = problem.right_pair(p - 1);
                                    d += hqq;
                                    out.push((j, (p - 1) as u32, hpq));
                                }
                                i => {
                                    let [_, hqq, hpq] = own[i as usize][0];
                                    d += hqq;
                                    (left[k], left_val[k]) = (i, hpq);
                                }
                            }
                        }
                        // E_D: w_D (D_p − d_p).
                        if problem.obs[p] > 0.0 {
                            d += problem.data_w2;
                            rhs[k] = problem.data_w2 * problem.obs[p];
                        }
                        // The pairs whose other end comes later: p is their first end (h_pp);
                        // an unknown other end stores the link on its own row.
                        let [right, down] = own[j as usize];
                        if x + 1 < w && index[p + 1] != ABSENT {
                            let [hpp, _, hpq] = right;
                            d += hpp;
                            if index[p + 1] == FIXED {
                                out.push((j, (p + 1) as u32, hpq));
                            }
                        }
                        if y + 1 < h && index[p + w] != ABSENT {
                            let [hpp, _, hpq] = down;
                            d += hpp;
                            if index[p + w] == FIXED {
                                out.push((j, (p + w) as u32, hpq));
                            }
                        }
                        diag[k] = d;
                    }
                    out
                },
            )
            .collect();
        *couplings = chunk_couplings.concat();
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{CompletionInput, CompletionParams};
    use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, NormalMap};

    /// A 97x61 problem (more unknowns than one assembly chunk) with holes, pseudo-random
    /// normals (some facing away, some invalid) and boundary weights (some 0).
    fn random_problem(params: &CompletionParams) -> Problem {
        let (w, h) = (97, 61);
        let size = ImageSize::new(w, h);
        let mut rng = a4t_geom::rng::SplitMix64::new(11);
        let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let mut depth = Vec::new();
        let mut normals = Vec::new();
        let mut weight = Vec::new();
        for _ in 0..w * h {
            depth.push(if uniform() < 0.3 {
                0.0
            } else {
                0.5 + uniform() as f32
            });
            let n = [uniform() - 0.5, uniform() - 0.5, -uniform() + 0.1];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let invalid = uniform() < 0.05;
            normals.extend(n.map(|v| if invalid { 0.0 } else { (v / len) as f32 }));
            weight.push(if uniform() < 0.2 {
                0.0
            } else {
                uniform() as f32
            });
        }
        let k = Intrinsics::try_new(size, 80.0, 82.0, 47.3, 29.8).expect("valid intrinsics");
        let depth = DepthMap::try_new(size, depth).expect("size matches");
        let normals = NormalMap::try_new(size, normals).expect("size matches");
        let weight: Image<f32, 1> = Image::try_new(size, weight).expect("size matches");
        let input = CompletionInput {
            intrinsics: &k,
            observed_depth: &depth,
            normals: &normals,
            boundary_weight: Some(&weight),
            solve_mask: None,
        };
        Problem::new(&input, params).expect("valid problem")
    }

    fn assert_identical(got: &Stencil, want: &Stencil) {
        assert_eq!(got.pixels, want.pixels);
        assert_eq!(got.up, want.up);
        assert_eq!(got.left, want.left);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got.diag), bits(&want.diag), "diagonal");
        assert_eq!(bits(&got.up_val), bits(&want.up_val), "up links");
        assert_eq!(bits(&got.left_val), bits(&want.left_val), "left links");
        assert_eq!(
            bits(&got.rhs_base),
            bits(&want.rhs_base),
            "data right-hand side"
        );
        // The right-hand side from the couplings, summed per row in each list's order.
        let values: Vec<f64> = (0..97 * 61).map(|p| 0.3 + (p % 13) as f64 * 0.1).collect();
        assert_eq!(
            bits(&got.rhs(&values)),
            bits(&want.rhs(&values)),
            "right-hand side"
        );
        let mut a = got.couplings.clone();
        let mut b = want.couplings.clone();
        a.sort_by_key(|c| (c.0, c.1));
        b.sort_by_key(|c| (c.0, c.1));
        assert_eq!(a, b, "couplings");
    }

    #[test]
    fn test_gather_equals_the_scatter_bit_for_bit() {
        let problem = random_problem(&CompletionParams::default());
        let n = problem.size.area();
        let obs = &problem.obs;
        let cases = [
            // The decomposed solve's blocks, the full image, a mask with absent pixels.
            Roles::new(n, |p| obs[p] > 0.0, |_| true),
            Roles::new(n, |p| obs[p] <= 0.0, |_| true),
            Roles::new(n, |_| true, |_| false),
            Roles::new(n, |p| (p * 7) % 5 < 2, |p| obs[p] > 0.0),
        ];
        for roles in &cases {
            let gathered = Stencil::gather(&problem, &roles.index, roles.pixels.clone());
            assert_identical(&gathered, &Stencil::scatter(&problem, roles));
        }
    }

    #[test]
    fn test_components_are_the_4_connected_blocks() {
        // 6x4 mask:    # # . . # #
        //              . # . . . #
        //              . . . # . .
        //              # . . # # .
        let mask = "##..##.#...#...#..#..##.";
        let inside: Vec<bool> = mask.chars().map(|c| c == '#').collect();
        let c = Components::of_mask(&inside, 6, 4);
        let want: Vec<Vec<u32>> = vec![vec![0, 1, 7], vec![4, 5, 11], vec![15, 21, 22], vec![18]];
        assert_eq!(c.pixels, want);
        for (block, list) in c.pixels.iter().enumerate() {
            for (local, &p) in list.iter().enumerate() {
                assert_eq!(c.index[p as usize], local as u32, "block {block}");
            }
        }
        assert!((0..24).filter(|p| !inside[*p]).all(|p| c.index[p] == FIXED));
    }
}
