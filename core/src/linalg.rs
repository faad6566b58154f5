//! Small dense linear algebra on fixed-capacity storage with run-time
//! dimensions, without heap: the pseudo-inverse `A⁺` of eq. (8) that
//! survives rank deficiency, the null-space projector `I − A⁺A`, a null-space
//! basis, and a symmetric eigendecomposition.
//!
//! The singular value decomposition is one-sided (Hestenes) Jacobi on the
//! rows of `A`: plane rotations `Uᵀ A = W` until the rows of `W` are
//! mutually orthogonal; then `σ_k = ‖w_k‖`, `v_k = w_k / σ_k` and
//! `A = Σ_k σ_k u_k v_kᵀ`. It works on `A` itself (no `A Aᵀ`, so the
//! condition number is not squared) and for any shape.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Square `K × K` storage; only the leading block is in use.
pub type Block<const K: usize> = SMatrix<f64, K, K>;
/// Length-`K` storage; only the leading entries are in use.
pub type Column<const K: usize> = SVector<f64, K>;

/// The singular value decomposition of an `m × n` matrix held in the
/// leading block of a `K × K` one.
#[derive(Clone, Debug)]
pub struct RowSvd<const K: usize> {
    m: usize,
    n: usize,
    /// Left vectors `u_k` as columns (`m` of them, orthonormal).
    u: Block<K>,
    /// Right vectors `v_k` as columns (the first `rank` are orthonormal).
    v: Block<K>,
    sigma: Column<K>,
    rank: usize,
}

/// Relative threshold below which a singular value counts as zero.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankTolerance(pub f64);

impl Default for RankTolerance {
    fn default() -> Self {
        Self(1e-10)
    }
}

fn dot_rows<const K: usize>(w: &Block<K>, p: usize, q: usize, n: usize) -> f64 {
    let mut s = 0.0;
    for c in 0..n {
        s += w[(p, c)] * w[(q, c)];
    }
    s
}

impl<const K: usize> RowSvd<K> {
    /// Decomposes the leading `m × n` block of `a`.
    pub fn new(a: &Block<K>, m: usize, n: usize, tol: RankTolerance) -> Self {
        let mut w = Block::<K>::zeros();
        for r in 0..m {
            for c in 0..n {
                w[(r, c)] = a[(r, c)];
            }
        }
        let mut u = Block::<K>::identity();
        for sweep in 0..60 {
            let mut rotated = false;
            for p in 0..m {
                for q in (p + 1)..m {
                    let alpha = dot_rows(&w, p, p, n);
                    let beta = dot_rows(&w, q, q, n);
                    let gamma = dot_rows(&w, p, q, n);
                    if gamma == 0.0 || gamma.abs() <= 1e-15 * libm::sqrt(alpha * beta) {
                        continue;
                    }
                    rotated = true;
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + libm::sqrt(1.0 + zeta * zeta));
                    let c = 1.0 / libm::sqrt(1.0 + t * t);
                    let s = c * t;
                    for col in 0..n {
                        let (wp, wq) = (w[(p, col)], w[(q, col)]);
                        w[(p, col)] = c * wp - s * wq;
                        w[(q, col)] = s * wp + c * wq;
                    }
                    for row in 0..m {
                        let (up, uq) = (u[(row, p)], u[(row, q)]);
                        u[(row, p)] = c * up - s * uq;
                        u[(row, q)] = s * up + c * uq;
                    }
                }
            }
            if !rotated || sweep == 59 {
                break;
            }
        }
        let mut sigma = Column::<K>::zeros();
        let mut v = Block::<K>::zeros();
        let mut largest: f64 = 0.0;
        for k in 0..m {
            sigma[k] = libm::sqrt(dot_rows(&w, k, k, n));
            largest = largest.max(sigma[k]);
        }
        // Order by decreasing singular value so the retained ones come first.
        let mut order = [0usize; K];
        for (k, o) in order.iter_mut().enumerate().take(m) {
            *o = k;
        }
        order[..m].sort_unstable_by(|&i, &j| sigma[j].total_cmp(&sigma[i]));
        let (mut us, mut ss) = (Block::<K>::zeros(), Column::<K>::zeros());
        let mut rank = 0;
        for (dst, &src) in order[..m].iter().enumerate() {
            ss[dst] = sigma[src];
            for r in 0..m {
                us[(r, dst)] = u[(r, src)];
            }
            if sigma[src] > tol.0 * largest && sigma[src] > 0.0 {
                rank += 1;
                for c in 0..n {
                    v[(c, dst)] = w[(src, c)] / sigma[src];
                }
            }
        }
        Self {
            m,
            n,
            u: us,
            v,
            sigma: ss,
            rank,
        }
    }

    /// Numerical rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Singular values, largest first (`m` of them).
    pub fn singular_values(&self) -> &[f64] {
        &self.sigma.as_slice()[..self.m]
    }

    /// `A⁺ e`, the minimum-norm least-squares solution of `A x = e`.
    pub fn solve(&self, e: &Column<K>) -> Column<K> {
        let mut x = Column::<K>::zeros();
        for k in 0..self.rank {
            let mut ue = 0.0;
            for r in 0..self.m {
                ue += self.u[(r, k)] * e[r];
            }
            let scale = ue / self.sigma[k];
            for c in 0..self.n {
                x[c] += scale * self.v[(c, k)];
            }
        }
        x
    }

    /// `(A⁺)ᵀ c`: the least-squares `ν` of `Aᵀ ν = c`.
    pub fn solve_transpose(&self, c: &Column<K>) -> Column<K> {
        let mut y = Column::<K>::zeros();
        for k in 0..self.rank {
            let mut vc = 0.0;
            for i in 0..self.n {
                vc += self.v[(i, k)] * c[i];
            }
            let scale = vc / self.sigma[k];
            for r in 0..self.m {
                y[r] += scale * self.u[(r, k)];
            }
        }
        y
    }

    /// `(I − A⁺A) g`: `g` projected on the null space of `A`.
    pub fn project_null(&self, g: &Column<K>) -> Column<K> {
        let mut out = Column::<K>::zeros();
        for i in 0..self.n {
            out[i] = g[i];
        }
        for k in 0..self.rank {
            let mut vg = 0.0;
            for i in 0..self.n {
                vg += self.v[(i, k)] * g[i];
            }
            for i in 0..self.n {
                out[i] -= vg * self.v[(i, k)];
            }
        }
        out
    }

    /// An orthonormal basis of the null space of `A` as the leading columns
    /// of the returned block, and its dimension `n − rank`.
    pub fn null_basis(&self) -> (Block<K>, usize) {
        let mut basis = Block::<K>::zeros();
        let mut dim = 0;
        let target = self.n - self.rank;
        for e in 0..self.n {
            if dim == target {
                break;
            }
            let mut g = Column::<K>::zeros();
            g[e] = 1.0;
            // Two passes of Gram–Schmidt keep orthogonality to rounding.
            for _ in 0..2 {
                g = self.project_null(&g);
                for k in 0..dim {
                    let mut d = 0.0;
                    for i in 0..self.n {
                        d += basis[(i, k)] * g[i];
                    }
                    for i in 0..self.n {
                        g[i] -= d * basis[(i, k)];
                    }
                }
            }
            let norm = libm::sqrt((0..self.n).map(|i| g[i] * g[i]).sum::<f64>());
            if norm > 1e-8 {
                for i in 0..self.n {
                    basis[(i, dim)] = g[i] / norm;
                }
                dim += 1;
            }
        }
        (basis, dim)
    }
}

/// Eigenvalues and eigenvectors (as columns) of the leading `n × n` block of
/// a symmetric matrix, by cyclic Jacobi rotations.
pub fn symmetric_eigen<const K: usize>(a: &Block<K>, n: usize) -> (Column<K>, Block<K>) {
    let mut m = *a;
    let mut vecs = Block::<K>::identity();
    for _ in 0..100 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for p in 0..n {
            diag += m[(p, p)] * m[(p, p)];
            for q in (p + 1)..n {
                off += m[(p, q)] * m[(p, q)];
            }
        }
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = m[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (m[(q, q)] - m[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + libm::sqrt(theta * theta + 1.0));
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / libm::sqrt(t * t + 1.0);
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[(k, p)], m[(k, q)]);
                    m[(k, p)] = c * mkp - s * mkq;
                    m[(k, q)] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[(p, k)], m[(q, k)]);
                    m[(p, k)] = c * mpk - s * mqk;
                    m[(q, k)] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (vecs[(k, p)], vecs[(k, q)]);
                    vecs[(k, p)] = c * vkp - s * vkq;
                    vecs[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut vals = Column::<K>::zeros();
    for i in 0..n {
        vals[i] = m[(i, i)];
    }
    (vals, vecs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn block(rows: &[&[f64]]) -> Block<6> {
        let mut b = Block::<6>::zeros();
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                b[(r, c)] = *v;
            }
        }
        b
    }

    #[test]
    fn rank_deficient_pseudo_inverse() {
        // Row 2 = 2 × row 1: rank 1.
        let a = block(&[&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]]);
        let svd = RowSvd::new(&a, 2, 3, RankTolerance::default());
        assert_eq!(svd.rank(), 1);
        let mut e = Column::<6>::zeros();
        e[0] = 1.0;
        e[1] = 2.0;
        let x = svd.solve(&e);
        // Consistent system: A x = e, and x is in the row space (∝ [1,2,3]).
        let ax = a * x;
        assert!((ax[0] - 1.0).abs() < 1e-12 && (ax[1] - 2.0).abs() < 1e-12);
        assert!((x[1] - 2.0 * x[0]).abs() < 1e-12 && (x[2] - 3.0 * x[0]).abs() < 1e-12);
        let (z, dim) = svd.null_basis();
        assert_eq!(dim, 2);
        for k in 0..dim {
            let az = a * z.column(k);
            assert!(az.amax() < 1e-12);
        }
    }

    proptest! {
        #[test]
        fn pseudo_inverse_satisfies_penrose_conditions(
            vals in proptest::collection::vec(-3.0f64..3.0, 12)
        ) {
            let mut a = Block::<6>::zeros();
            for r in 0..3 { for c in 0..4 { a[(r, c)] = vals[r * 4 + c]; } }
            let svd = RowSvd::new(&a, 3, 4, RankTolerance(1e-12));
            // A A⁺ A = A, column by column of the identity.
            for c in 0..4 {
                let col = a.column(c).into_owned();
                let back = a * svd.solve(&col);
                prop_assert!((back - col).amax() < 1e-9);
            }
            let mut g = Column::<6>::zeros();
            for i in 0..4 { g[i] = 1.0 + i as f64; }
            prop_assert!((a * svd.project_null(&g)).amax() < 1e-9);
            let mut c = Column::<6>::zeros();
            for i in 0..4 { c[i] = vals[i]; }
            // Normal equations of the transposed least squares: A (Aᵀν − c) = 0.
            let nu = svd.solve_transpose(&c);
            let resid = a.transpose() * nu - c;
            prop_assert!((a * resid).amax() < 1e-8);
        }

        #[test]
        fn symmetric_eigen_reconstructs(vals in proptest::collection::vec(-3.0f64..3.0, 16)) {
            let mut a = Block::<6>::zeros();
            for r in 0..4 { for c in 0..4 { a[(r, c)] = vals[r * 4 + c] + vals[c * 4 + r]; } }
            let (l, v) = symmetric_eigen(&a, 4);
            for k in 0..4 {
                let vk = v.column(k).into_owned();
                prop_assert!((a * vk - vk * l[k]).amax() < 1e-9);
            }
        }
    }
}
