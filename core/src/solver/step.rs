//! One step of the search, eq. (8).
//!
//! In durations `d = |Δt|` (signs fixed), with the constraint residual
//! `e(d)` (terminal error, then the equal-duration rows) and its Jacobian
//! `A` over the free intervals:
//!
//! ```text
//! paper:   p = −k_r A⁺ e − k_n (I − A⁺A) ∇w            (eq. 8)
//! Newton:  p = −A⁺ e + Z q,   (Zᵀ H Z) q = −Zᵀ (∇w + H (−A⁺ e))
//! ```
//!
//! `∇w` is the gradient of `tf` (ones on input 0's intervals), `Z` an
//! orthonormal basis of the null space of `A`, and `H` the Hessian of the
//! Lagrangian `tf + νᵀ e` at the least-squares multipliers
//! `ν = −(A⁺)ᵀ ∇w`, by forward differences of `Aᵀ ν` (one trajectory pass
//! per free interval). The reduced Hessian is made positive definite by
//! mirroring negative eigenvalues and flooring small ones, so the Newton
//! direction is a descent direction of the merit function even far from a
//! minimum.

use heapless::Vec;

use crate::linalg::{symmetric_eigen, Block, Column, RankTolerance, RowSvd};
use crate::schedule::Schedule;
use crate::trajectory::Evaluation;

/// The linearised problem over the free intervals.
#[derive(Clone, Debug)]
pub struct Linearization<const K: usize> {
    /// Global indices of the free intervals, in order.
    pub free: Vec<usize, K>,
    /// `A` restricted to the free columns.
    pub jacobian: Block<K>,
    /// Rows of `A`.
    pub rows: usize,
    /// The decomposition of the restricted `A`.
    pub svd: RowSvd<K>,
    /// `∇w` over the free intervals.
    pub cost_gradient: Column<K>,
    /// `−A⁺ e` over the free intervals (the minimum-norm correction).
    pub correction: Column<K>,
    /// `(I − A⁺A) ∇w` over the free intervals.
    pub projected_gradient: Column<K>,
    /// Least-squares multipliers `ν = −(A⁺)ᵀ ∇w`.
    pub multipliers: Column<K>,
}

impl<const K: usize> Linearization<K> {
    /// Builds the linearisation of `eval` over the intervals marked free.
    pub fn new<const N: usize>(
        eval: &Evaluation<N, K>,
        schedule: &Schedule<K>,
        free_mask: &[bool; K],
        rank_tol: RankTolerance,
    ) -> Self {
        let mut free: Vec<usize, K> = Vec::new();
        for (i, _) in schedule
            .arcs()
            .iter()
            .enumerate()
            .filter(|(i, _)| free_mask[*i])
        {
            let _ = free.push(i); // at most K intervals
        }
        let mut jacobian = Block::<K>::zeros();
        let mut cost_gradient = Column::<K>::zeros();
        for (c, &i) in free.iter().enumerate() {
            for r in 0..eval.rows {
                jacobian[(r, c)] = eval.jacobian[(r, i)];
            }
            cost_gradient[c] = if schedule.arcs()[i].input == 0 {
                1.0
            } else {
                0.0
            };
        }
        let svd = RowSvd::new(&jacobian, eval.rows, free.len(), rank_tol);
        let correction = -svd.solve(&eval.residual);
        let projected_gradient = svd.project_null(&cost_gradient);
        let multipliers = -svd.solve_transpose(&cost_gradient);
        Self {
            free,
            jacobian,
            rows: eval.rows,
            svd,
            cost_gradient,
            correction,
            projected_gradient,
            multipliers,
        }
    }

    /// Number of free intervals.
    pub fn len(&self) -> usize {
        self.free.len()
    }

    /// Whether no interval is free.
    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    /// The step of eq. (8) with fixed gains.
    pub fn paper_step(&self, k_r: f64, k_n: f64) -> Column<K> {
        self.correction * k_r - self.projected_gradient * k_n
    }

    /// `∇_d L = ∇w + Aᵀ ν` over the free intervals, for a Jacobian `a`
    /// (same rows and free columns as this linearisation).
    pub fn lagrangian_gradient(&self, a: &Block<K>) -> Column<K> {
        let mut g = self.cost_gradient;
        for c in 0..self.len() {
            for r in 0..self.rows {
                g[c] += a[(r, c)] * self.multipliers[r];
            }
        }
        g
    }

    /// The Newton (SQP) direction for the Lagrangian Hessian `hessian`
    /// (free × free, symmetric).
    pub fn newton_step(&self, hessian: &Block<K>) -> Column<K> {
        let n = self.len();
        let (z, nz) = self.svd.null_basis();
        if nz == 0 {
            return self.correction;
        }
        // Reduced Hessian Zᵀ H Z and reduced gradient Zᵀ (∇w + H p_r).
        let mut hz = Block::<K>::zeros();
        let mut gz = Column::<K>::zeros();
        let mut h_pr = Column::<K>::zeros();
        for r in 0..n {
            for c in 0..n {
                h_pr[r] += hessian[(r, c)] * self.correction[c];
            }
        }
        for a in 0..nz {
            for i in 0..n {
                gz[a] += z[(i, a)] * (self.cost_gradient[i] + h_pr[i]);
            }
            for b in 0..nz {
                let mut s = 0.0;
                for i in 0..n {
                    let mut hzb = 0.0;
                    for k in 0..n {
                        hzb += hessian[(i, k)] * z[(k, b)];
                    }
                    s += z[(i, a)] * hzb;
                }
                hz[(a, b)] = s;
            }
        }
        for a in 0..nz {
            for b in (a + 1)..nz {
                let m = 0.5 * (hz[(a, b)] + hz[(b, a)]);
                hz[(a, b)] = m;
                hz[(b, a)] = m;
            }
        }
        let (vals, vecs) = symmetric_eigen(&hz, nz);
        let largest = (0..nz).map(|k| vals[k].abs()).fold(0.0, f64::max);
        let floor = (1e-3 * largest).max(1e-9);
        // q = −V diag(1/|λ|) Vᵀ gz.
        let mut q = Column::<K>::zeros();
        for k in 0..nz {
            let lam = vals[k].abs().max(floor);
            let mut vg = 0.0;
            for a in 0..nz {
                vg += vecs[(a, k)] * gz[a];
            }
            for a in 0..nz {
                q[a] -= vecs[(a, k)] * vg / lam;
            }
        }
        let mut p = self.correction;
        for i in 0..n {
            for a in 0..nz {
                p[i] += z[(i, a)] * q[a];
            }
        }
        p
    }
}
