//! The linearisation of the objective: the robust kernel, the gradient and the normal equations.
use super::pattern::Pattern;
use crate::graph::{Edge, PoseGraph};
use crate::params::{dcs, Loss, SolverParams};
use cogmap_core::Pose2;

/// The per-edge loss of the solver: the paper's `ρ` on every link, and on loop closures the DCS guard
/// `ψ(ρ)` on top ([`dcs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Kernel {
    pub(super) loss: Loss,
    pub(super) phi: f64,
}

impl Kernel {
    pub(super) fn new(params: &SolverParams) -> Kernel {
        Kernel { loss: params.loss, phi: params.dcs_phi }
    }

    /// `(loss term, IRLS weight)` of an edge with squared weighted residual `s`.
    pub(super) fn eval(self, s: f64, closure: bool) -> (f64, f64) {
        let (rho, w) = self.loss.eval(s);
        if closure {
            let (psi, dpsi) = dcs(self.phi, rho);
            (psi, dpsi * w)
        } else {
            (rho, w)
        }
    }

    /// The objective `½ Σ ρ_k(‖f_k‖²_Ω)` over `edges` at `poses`.
    pub(super) fn cost(self, poses: &[Pose2], edges: &[Edge], closure: &[bool]) -> f64 {
        0.5 * edges
            .iter()
            .zip(closure)
            .map(|(e, &lc)| self.eval(e.squared_norm(&e.residual_at(poses)), lc).0 + e.prior_term(poses))
            .sum::<f64>()
    }
}

pub(super) type M3 = [[f64; 3]; 3];

pub(super) fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

pub(super) fn transpose(a: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[j][i];
        }
    }
    r
}

pub(super) use crate::consistency::mat_vec;

/// `aᵀ v`.
fn mat_t_vec(a: &M3, v: &[f64; 3]) -> [f64; 3] {
    let col = |c: usize| a[0][c] * v[0] + a[1][c] * v[1] + a[2][c] * v[2];
    [col(0), col(1), col(2)]
}

/// Solves the dense column-major `m × m` system `a x = b` in place (`b` becomes `x`) by Gaussian
/// elimination with partial pivoting; `false` when `a` is singular to working precision.
pub(super) fn solve_dense(a: &mut [f64], b: &mut [f64], m: usize) -> bool {
    solve_dense_columns(a, b, m, 1)
}

/// [`solve_dense`] for `cols` right-hand sides at once (`b` column-major `m × cols`).
pub(super) fn solve_dense_columns(a: &mut [f64], b: &mut [f64], m: usize, cols: usize) -> bool {
    for c in 0..m {
        let Some(p) = (c..m).max_by(|&i, &j| a[c * m + i].abs().total_cmp(&a[c * m + j].abs())) else {
            return false;
        };
        let pivot = a[c * m + p];
        if pivot.is_nan() || pivot.abs() <= 1e-300 {
            return false;
        }
        if p != c {
            for col in c..m {
                a.swap(col * m + c, col * m + p);
            }
            for k in 0..cols {
                b.swap(k * m + c, k * m + p);
            }
        }
        for r in c + 1..m {
            let f = a[c * m + r] / pivot;
            if f != 0.0 {
                for col in c + 1..m {
                    a[col * m + r] -= f * a[col * m + c];
                }
                for k in 0..cols {
                    b[k * m + r] -= f * b[k * m + c];
                }
            }
        }
    }
    for k in 0..cols {
        let b = &mut b[k * m..(k + 1) * m];
        for c in (0..m).rev() {
            let x = b[c] / a[c * m + c];
            b[c] = x;
            for r in 0..c {
                b[r] -= a[c * m + r] * x;
            }
        }
    }
    b[..m * cols].iter().all(|v| v.is_finite())
}

/// `g_v += Jᵀ·gf` for variable block `v` (nothing for the fixed pose).
pub(super) fn add_gradient(g: &mut [f64], v: usize, j: &M3, gf: &[f64; 3]) {
    if v != usize::MAX {
        let gv = mat_t_vec(j, gf);
        for a in 0..3 {
            g[3 * v + a] += gv[a];
        }
    }
}

/// `g_v += diag(prior)·o`: the gradient of an offset prior `½ Σ prior_a·o_a²` ([`Offset`](crate::graph::Offset)).
fn add_prior_gradient(g: &mut [f64], v: usize, prior: &[f64; 3], o: &Pose2) {
    if v != usize::MAX {
        for (a, x) in [o.x, o.y, o.theta].into_iter().enumerate() {
            g[3 * v + a] += prior[a] * x;
        }
    }
}

/// The cost and gradient `g` at `poses`, without `H`; `var` is each pose's variable block
/// (`usize::MAX` for the fixed one), [`Pattern::var`] or that extended by appended poses.
pub(super) fn gradient(
    var: &[usize],
    poses: &[Pose2],
    edges: &[Edge],
    closure: &[bool],
    kernel: Kernel,
    g: &mut [f64],
) -> f64 {
    g.iter_mut().for_each(|v| *v = 0.0);
    add_gradient_of(var, poses, edges, closure, kernel, g)
}

/// Adds the gradient of `edges` at `poses` to `g` ([`gradient`] without clearing it); returns their cost.
pub(super) fn add_gradient_of(
    var: &[usize],
    poses: &[Pose2],
    edges: &[Edge],
    closure: &[bool],
    kernel: Kernel,
    g: &mut [f64],
) -> f64 {
    let mut cost = 0.0;
    for (e, &lc) in edges.iter().zip(closure) {
        let (f, (ji, jj), jo) = e.linearize_at(poses);
        let (rho, w) = kernel.eval(e.squared_norm(&f), lc);
        cost += 0.5 * (rho + e.prior_term(poses));
        let of = mat_vec(&e.information, &f);
        let gf = [w * of[0], w * of[1], w * of[2]];
        add_gradient(g, var[e.from], &ji, &gf);
        if e.from != e.to {
            add_gradient(g, var[e.to], &jj, &gf);
        }
        if let (Some(o), Some(jo)) = (e.offset, jo) {
            add_gradient(g, var[o.vertex], &jo, &gf);
            add_prior_gradient(g, var[o.vertex], &o.prior, &poses[o.vertex]);
        }
    }
    cost
}

/// Fills the upper triangle of `H`, `g` and the LM scaling `diag = clamp(diag H, 1e-6, 1e32)` at
/// `graph.poses`; returns the cost.
pub(super) fn linearize(
    pat: &Pattern,
    graph: &PoseGraph,
    kernel: Kernel,
    h: &mut [f64],
    g: &mut [f64],
    diag: &mut [f64],
) -> f64 {
    h.iter_mut().for_each(|v| *v = 0.0);
    g.iter_mut().for_each(|v| *v = 0.0);
    let mut cost = 0.0;
    let poses = &graph.poses;
    for (((e, &(sii, sjj, sij)), &lc), offset_slots) in
        graph.edges.iter().zip(&pat.slots).zip(&pat.closure).zip(&pat.offset_slots)
    {
        let (f, (ji, jj), jo) = e.linearize_at(poses);
        let (rho, w) = kernel.eval(e.squared_norm(&f), lc);
        cost += 0.5 * (rho + e.prior_term(poses));
        // IRLS (Ceres' choice for ρ'' < 0): gradient ρ'·JᵀΩf, Hessian ρ'·JᵀΩJ
        let om = e.information.map(|row| row.map(|v| v * w));
        let gf = mat_vec(&om, &f);
        let jit_om = mul(&transpose(&ji), &om);
        pat.add_block(h, sii, &mul(&jit_om, &ji));
        add_gradient(g, pat.var[e.from], &ji, &gf);
        if e.from != e.to {
            pat.add_block(h, sjj, &mul(&mul(&transpose(&jj), &om), &jj));
            pat.add_block(h, sij, &mul(&jit_om, &jj));
            add_gradient(g, pat.var[e.to], &jj, &gf);
        }
        // through a revisit's offset: the blocks of o with itself (plus its prior) and with both ends
        if let (Some(o), Some(jo), Some([soo, sio, sjo])) = (e.offset, jo, offset_slots) {
            let jot_om = mul(&transpose(&jo), &om);
            let mut hoo = mul(&jot_om, &jo);
            for (a, p) in o.prior.iter().enumerate() {
                hoo[a][a] += p;
            }
            pat.add_block(h, *soo, &hoo);
            pat.add_block(h, *sio, &mul(&jit_om, &jo));
            pat.add_block(h, *sjo, &mul(&mul(&transpose(&jj), &om), &jo));
            add_gradient(g, pat.var[o.vertex], &jo, &gf);
            add_prior_gradient(g, pat.var[o.vertex], &o.prior, &poses[o.vertex]);
        }
    }
    for (k, d) in diag.iter_mut().enumerate() {
        *d = h[pat.col_ptr[k + 1] - 1].clamp(1e-6, 1e32);
    }
    cost
}
