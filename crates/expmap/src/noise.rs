//! Link information from the map's own residuals: variance-component estimation (Helmert; Förstner's
//! iterative form).
//!
//! The weights of Eq. (8) of Zeng et al. are information matrices `Ω`; a constant `Ω` fits the bag it was
//! measured on. Here the links fall into groups `g` — odometry along its displacement, across it, heading;
//! loop-closure position, heading — and each group's information is the prior one (the parameters'
//! constants, [`Params::information`], [`Params::closure_information`]) divided by a variance factor
//! `f_g`. After an optimisation the residuals of the optimised map estimate each factor:
//! ```text
//! σ̂_g² = Σ_{i∈g} w_i e_i² / r_g,    r_g = Σ_{i∈g} w_i (1 − h_ii),    H = A (AᵀA)⁻¹ Aᵀ
//! ```
//! with `e = S r` the residual of Eq. (9) whitened by the current information (`SᵀS = Ω`, one row per
//! axis), `A` the whitened Jacobian, `w` the robust kernel's IRLS weight at the optimum (Huber, DCS: an
//! outlying closure counts for as little as it pulls) and `r_g` the group's redundancy (the hat matrix
//! `H`'s diagonal; Σ_g r_g = rows − unknowns). `E[Σ e²] = σ_g²·r_g` for any weights, so `σ̂_g²` is unbiased
//! and the iteration `f_g ← f_g·σ̂_g²` converges to the groups' true variances. The trace of `H` over a
//! group comes from Hutchinson's estimator with [`PROBES`] fixed Rademacher vectors (`E[zᵀ_g (Hz)_g] =
//! tr H_gg`), one solve of the normal equations each with a single factorisation; its standard error is
//! `√(2 Σ h(1 − h)/P)`, a few percent of `r_g` for `r_g ≳ 100`.
//!
//! A weak prior keeps the estimate bounded where the data say little: `ν₀` pseudo-observations at the
//! constants' variance (`f = 1`),
//! ```text
//! f_g ← (f_g·Σ w e² + ν₀) / (r_g + ν₀)
//! ```
//! so a group with little redundancy stays near its constant, and [`FACTOR_RANGE`] bounds the factor
//! where the map's arithmetic ends.
use crate::consistency::mat_vec;
use crate::graph::PoseGraph;
use crate::params::{dcs, Loss, Params};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};

/// Number of link groups.
pub const GROUPS: usize = 5;

/// The groups, in the order of [`NoiseModel::factors`].
pub const GROUP_NAMES: [&str; GROUPS] =
    ["odometry_along", "odometry_across", "odometry_heading", "closure_position", "closure_heading"];

/// Hutchinson probes per estimate: the standard error of a group's redundancy `r` is `√(2r/P)` at most,
/// 5 % of `r = 100` with 8 probes; each costs one triangular solve, a fraction of the factorisation.
pub const PROBES: usize = 8;

/// Range of a variance factor: σ between a thousandth and a thousand times the parameters' constant
/// (for the iRat link σ of 2 mm and 8 mrad: 2 µm, below which the odometry's own rounding is the
/// noise, to 2 m, where a link says nothing). It keeps the information finite and the normal equations
/// within double precision (condition below `1e12` from the weights).
pub const FACTOR_RANGE: (f64, f64) = (1e-6, 1e6);

/// Loop closures before the first estimate: with 20 closures the closure groups have ≈ 40 and 20
/// redundant rows, twice the prior's weight at the default `ν₀ = 10`.
pub const MIN_CLOSURES: usize = 20;

/// Growth of the loop closures between estimates: each estimate re-weights every link, which costs the
/// next solve its kept factorisation, so estimates come at closures 20, 22, 24, … growing by 10 %
/// (≈ 45 estimates over the 1 500 closures of the 16-minute iRat bag) while each has 10 % more data.
pub const GROWTH: f64 = 0.1;

/// Whether to estimate again with `now` loop closures in the map, the last estimate made at `last`.
pub fn due(last: usize, now: usize) -> bool {
    now >= MIN_CLOSURES && (last == 0 || now as f64 >= last as f64 * (1.0 + GROWTH))
}

/// The groups of an edge's three rows (along, across, heading in its axis frame).
pub fn row_groups(closure: bool) -> [usize; 3] {
    if closure {
        [3, 3, 4]
    } else {
        [0, 1, 2]
    }
}

/// The variance factors of the link groups and the schedule of their estimates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// `f_g` per group ([`GROUP_NAMES`]): the group's variance over its prior variance; its information is
    /// the prior's divided by `f_g`.
    pub factors: [f64; GROUPS],
    /// Loop closures in the map at the last estimate (0: none yet).
    pub closures: usize,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel { factors: [1.0; GROUPS], closures: 0 }
    }
}

/// What one estimate measured per group.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Components {
    /// `Σ w e²`, the weighted squared whitened residuals at the current information.
    pub quadratic: [f64; GROUPS],
    /// `r_g = Σ w (1 − h)`.
    pub redundancy: [f64; GROUPS],
    /// `Σ w` (rows counted by their robust weight).
    pub rows: [f64; GROUPS],
}

impl NoiseModel {
    /// One step of the iteration with `ν₀ = prior_dof`: `f_g ← (f_g·Σ w e²/s_g + ν₀)/(r_g + ν₀)`, clamped
    /// to [`FACTOR_RANGE`], with `s_g = reference[g]` the variance of a whitened residual of the group at
    /// the constants ([`reference_variances`]). Returns the largest relative change of a factor.
    pub fn update(&mut self, c: &Components, reference: &[f64; GROUPS], prior_dof: f64) -> f64 {
        let mut change = 0.0f64;
        for (g, f) in self.factors.iter_mut().enumerate() {
            let r = c.redundancy[g].max(0.0);
            let q = *f * c.quadratic[g] / reference[g];
            let new = ((q + prior_dof) / (r + prior_dof)).clamp(FACTOR_RANGE.0, FACTOR_RANGE.1);
            if new.is_finite() {
                change = change.max((new / *f - 1.0).abs());
                *f = new;
            }
        }
        change
    }

    /// `prior` (an edge's information in the frame of its `from` pose) with the factors of its groups
    /// applied in the axis frame at `axis` radians (the link's displacement direction): each row and
    /// column of the rotated matrix scaled by `1/√f`.
    pub fn scale(&self, prior: &[[f64; 3]; 3], axis: f64, closure: bool) -> [[f64; 3]; 3] {
        if self.factors == [1.0; GROUPS] {
            return *prior;
        }
        let groups = row_groups(closure);
        let s = groups.map(|g| self.factors[g].sqrt().recip());
        let local = rotate(prior, -axis);
        let mut scaled = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                scaled[a][b] = local[a][b] * s[a] * s[b];
            }
        }
        rotate(&scaled, axis)
    }
}

/// The variance of a whitened residual of each group at the constants, `s_g`: the information's unit
/// is `weight_xy` per `link_sigma_xy_m²` (a closure's is scaled by the same ratio,
/// [`Params::closure_information`]), so a position row has `weight_xy·link_sigma_xy_m²` and a heading row
/// `weight_theta·link_sigma_theta_rad²`.
pub fn reference_variances(p: &Params) -> [f64; GROUPS] {
    let xy = p.weight_xy * p.link_sigma_xy_m * p.link_sigma_xy_m;
    let theta = p.weight_theta * p.link_sigma_theta_rad * p.link_sigma_theta_rad;
    [xy, xy, theta, xy, theta]
}

/// `R Ω Rᵀ`, `R` the rotation by `theta` of the `(x, y)` rows.
fn rotate(o: &[[f64; 3]; 3], theta: f64) -> [[f64; 3]; 3] {
    crate::map::rotate_information(o, theta)
}

/// Upper Cholesky factor `S` (`SᵀS = m`) of a symmetric positive semi-definite 3×3 matrix; a row whose
/// pivot is not positive is zero (that axis carries no information).
fn whitening(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut s = [[0.0; 3]; 3];
    for i in 0..3 {
        let d = m[i][i] - (0..i).map(|k| s[k][i] * s[k][i]).sum::<f64>();
        if d <= 0.0 || !d.is_finite() {
            continue;
        }
        s[i][i] = d.sqrt();
        for j in i + 1..3 {
            s[i][j] = (m[i][j] - (0..i).map(|k| s[k][i] * s[k][j]).sum::<f64>()) / s[i][i];
        }
    }
    s
}

/// A fixed pseudo-random ±1 sequence (SplitMix64): the probes are the same in every run.
struct Rademacher(u64);

impl Rademacher {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        if (z ^ (z >> 31)) & 1 == 0 {
            1.0
        } else {
            -1.0
        }
    }
}

/// One whitened edge: its rows `A = √w·S·Rᵀ·J` on the variable blocks of `from` and `to`.
struct Rows {
    vars: [usize; 2],
    jac: [[[f64; 3]; 3]; 2],
    groups: [usize; 3],
    weight: f64,
}

/// The variance components of `graph` at its poses: per group the weighted squared whitened residuals,
/// the redundancy (Hutchinson with `probes` vectors) and the weighted row count. `axes[k]` is edge `k`'s
/// axis frame (its displacement direction), `closure[k]` whether it is a loop closure (its groups, and the
/// DCS guard `phi` on top of `loss`). `None` when the normal equations cannot be factored.
pub fn components(
    graph: &PoseGraph,
    axes: &[f64],
    closure: &[bool],
    (loss, phi): (Loss, f64),
    probes: usize,
) -> Option<Components> {
    let mut var = vec![usize::MAX; graph.poses.len()];
    let mut nv = 0;
    for (k, v) in var.iter_mut().enumerate() {
        if k != graph.fixed {
            *v = nv;
            nv += 1;
        }
    }
    let n = 3 * nv;
    if n == 0 {
        return None;
    }
    let mut out = Components::default();
    let mut rows = Vec::with_capacity(graph.edges.len());
    for (k, e) in graph.edges.iter().enumerate() {
        let (r, (ji, jj)) = e.linearize(&graph.poses[e.from], &graph.poses[e.to]);
        let (rho, mut w) = loss.eval(e.squared_norm(&r));
        if closure[k] {
            w *= dcs(phi, rho).1;
        }
        let s = whitening(&rotate(&e.information, -axes[k]));
        // S·Rᵀ: the whitening in the axis frame applied to from-frame rows
        let (sn, cs) = axes[k].sin_cos();
        let rt = [[cs, sn, 0.0], [-sn, cs, 0.0], [0.0, 0.0, 1.0]];
        let srt = mul(&s, &rt);
        let white = mat_vec(&srt, &r);
        let groups = row_groups(closure[k]);
        for a in 0..3 {
            if srt[a].iter().any(|&v| v != 0.0) {
                out.quadratic[groups[a]] += w * white[a] * white[a];
                out.rows[groups[a]] += w;
            }
        }
        let sw = w.sqrt();
        let scale = |m: [[f64; 3]; 3]| m.map(|row| row.map(|v| v * sw));
        rows.push(Rows {
            vars: [var[e.from], var[e.to]],
            jac: [scale(mul(&srt, &ji)), scale(mul(&srt, &jj))],
            groups,
            weight: w,
        });
    }
    let mut x = normal_solve(&rows, n, probes)?;
    // Σ_{i∈g} w_i h_ii ≈ mean over probes of Σ_{i∈g} w_i z_i (A x)_i, the probes replayed in order
    let mut rng = Rademacher(PROBE_SEED);
    let mut trace = [0.0; GROUPS];
    for p in 0..probes {
        let xp = &mut x[p * n..(p + 1) * n];
        for row in &rows {
            let y = apply(row, xp);
            for a in 0..3 {
                let z = rng.next();
                trace[row.groups[a]] += row.weight * z * y[a];
            }
        }
    }
    for ((r, rows), t) in out.redundancy.iter_mut().zip(&out.rows).zip(&trace) {
        *r = rows - t / probes as f64;
    }
    Some(out)
}

const PROBE_SEED: u64 = 0x636f_676d_6170;

/// `A x` for one edge's rows.
fn apply(row: &Rows, x: &[f64]) -> [f64; 3] {
    let mut y = [0.0; 3];
    for (b, &v) in row.vars.iter().enumerate() {
        if v == usize::MAX {
            continue;
        }
        for (a, ya) in y.iter_mut().enumerate() {
            *ya += (0..3).map(|c| row.jac[b][a][c] * x[3 * v + c]).sum::<f64>();
        }
    }
    y
}

/// Factors `N = AᵀA` and solves `N x_p = Aᵀ z_p` for the probes `z_p` (column-major `n × probes`).
fn normal_solve(rows: &[Rows], n: usize, probes: usize) -> Option<Vec<f64>> {
    let mut triplets = Vec::with_capacity(rows.len() * 27);
    let mut rhs = vec![0.0; n * probes];
    for row in rows {
        for (bi, &vi) in row.vars.iter().enumerate() {
            for (bj, &vj) in row.vars.iter().enumerate() {
                if vi == usize::MAX || vj == usize::MAX || vi > vj {
                    continue;
                }
                let (ja, jb) = (&row.jac[bi], &row.jac[bj]);
                // (a, b): an entry of the 3×3 block JₐᵀJ_b, a column of each Jacobian
                #[allow(clippy::needless_range_loop)]
                for a in 0..3 {
                    for b in 0..3 {
                        let (ra, cb) = (3 * vi + a, 3 * vj + b);
                        if ra <= cb {
                            let val = (0..3).map(|k| ja[k][a] * jb[k][b]).sum::<f64>();
                            triplets.push(Triplet::new(ra, cb, val));
                        }
                    }
                }
            }
        }
    }
    for k in 0..n {
        triplets.push(Triplet::new(k, k, 0.0));
    }
    let mut rng = Rademacher(PROBE_SEED);
    for p in 0..probes {
        let col = &mut rhs[p * n..(p + 1) * n];
        for row in rows {
            let z = [rng.next(), rng.next(), rng.next()];
            for (b, &v) in row.vars.iter().enumerate() {
                if v == usize::MAX {
                    continue;
                }
                for c in 0..3 {
                    col[3 * v + c] += (0..3).map(|a| row.jac[b][a][c] * z[a]).sum::<f64>();
                }
            }
        }
    }
    let mat = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).ok()?;
    let symbolic =
        factorize_symbolic_cholesky(mat.symbolic(), Side::Upper, SymmetricOrdering::Amd, Default::default()).ok()?;
    let req = StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(probes, Par::Seq),
    ]);
    let mut mem = MemBuffer::try_new(req).ok()?;
    let mut l_values = vec![0.0; symbolic.len_val()];
    let llt = symbolic
        .factorize_numeric_llt(
            &mut l_values,
            mat.as_ref(),
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .ok()?;
    llt.solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(&mut rhs, n, probes),
        Par::Seq,
        MemStack::new(&mut mem),
    );
    rhs.iter().all(|v| v.is_finite()).then_some(rhs)
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}
