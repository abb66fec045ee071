//! # cogmap-expmap
//!
//! The experience map of Zeng, Li & Si (§2.2): a topological-metric graph whose nodes are experiences
//! `e_i = (x_i, y_i, θ_i)` and whose links `e_ij` are the odometry accumulated between experiences, built
//! exactly as OpenRatSLAM's `ExperienceMap` builds them, and corrected after every loop closure by
//!
//! ```text
//! min_e ½ Σ_ij ρ(‖f(e_i, e_j, e_ij)‖²_Ω)                                    (Eq. 14 of Zeng et al.)
//! f = [x_j − x_i − d·cos(θ_i + h),  y_j − y_i − d·sin(θ_i + h),  wrap(θ_j − θ_i − facing)]   (Eq. 15)
//! ```
//!
//! with `ρ` = Huber (Ceres' convention) on every link and, on loop closures only, a guard against gross
//! outliers (Dynamic Covariance Scaling on top of Huber, [`Params::dcs_phi`]); experience 0 fixed; solved
//! by a sparse Levenberg–Marquardt over faer's sparse Cholesky ([`Solver`]).
//!
//! Principal types:
//! - [`ExperienceMap`]: fed [`Odometry`](cogmap_core::Odometry) and
//!   [`TopologicalAction`](cogmap_core::TopologicalAction)s; answers every `CREATE_EDGE` with a
//!   [`MapCorrection`](cogmap_core::MapCorrection) for the attractor; [`save`](ExperienceMap::save) /
//!   [`load`](ExperienceMap::load) the whole state.
//! - [`Params`]: every setting, `Default` = iRat; [`Backend`] selects the Huber LM solver or
//!   OpenRatSLAM's relaxation (`exp_loops`, `exp_correction`), the baseline.
//! - [`PoseGraph`], [`solve`], [`Solver`], [`relax`]: the back ends on a standalone graph, and [`g2o`]
//!   to read and write one.
//!
//! ## Choices beyond OpenRatSLAM and the paper
//!
//! - The first `CREATE_NODE` resets the odometry accumulators. OpenRatSLAM's `current_exp_id` starts at 0,
//!   so its first `on_set_experience(0)` is a no-op and the odometry before experience 0 is counted again
//!   in experience 1.
//! - `Link::delta_time_s` is the time since the `from` experience became current. OpenRatSLAM never
//!   resets `accum_delta_time_s`, so its link durations are cumulative since start.
//! - The residual is the paper's world-frame form and `Ω` weighs it in the world frame. For the map's
//!   `Ω = diag(w_xy, w_xy, w_θ)` this is the same as Ceres' `pose_graph_2d` (from-frame residual); for an
//!   anisotropic `Ω` read from g2o it is not rotated into the world frame.
//! - `weight_theta = 10` by default: with equal weights a single wrong closure folds a loop even under
//!   Huber (test `huber_keeps_one_wrong_loop_closure_from_bending_a_large_loop`).
//! - Soft inconsistencies (ids out of lockstep, `src_id` not current) are applied as OpenRatSLAM does and
//!   reported through [`ExperienceMap::take_warnings`]; only actions that cannot be applied are errors.
//! - Huber alone does not save the map from several grossly wrong closures (its pull is bounded, not
//!   zero: in the benchmark the 0.2 % wrong closures fold the 3 000- and 10 000-experience optima to
//!   5.5× and 14× the RMSE without them). Loop closures (the links outside the spanning tree of the
//!   links in creation order, [`PoseGraph::loop_closures`]; odometry is never an outlier) therefore get
//!   Dynamic Covariance Scaling on top of Huber, `ψ(ρ(s))` with `ψ' = min(1, 2Φ/(Φ + ρ))²` ([`dcs`]):
//!   a redescending loss, identical to Huber for closures the map agrees with. Measured alternatives:
//!   DCS on the raw `s` (replacing Huber on closures) and smaller `Φ` reject more in the benchmark but
//!   leave loops open on the iRat run (the first closure after a long drift looks like an outlier at its
//!   warm start: ATE 0.28 → 0.56–0.63 m with `Φ` = 0.02–0.01); a Huber stage before the guarded stage
//!   (graduated) re-folds the warm online map and spends the iteration budget. Test
//!   `dcs_guard_keeps_several_gross_wrong_closures_from_bending_the_map`: two laps with three gross wrong
//!   closures, RMSE 9 mm with the guard (6.5 mm without the wrong closures), 126 mm with Huber alone.
//! - Solver ([`Solver`], kept by the map between optimisations): AMD on the graph of 3×3 blocks, kept
//!   while the graph grows (new poses eliminated last; AMD again after 10 % growth or 20 % more fill);
//!   chord steps that reuse the last numeric factorisation with the new gradient (IRLS converges
//!   linearly anyway; a failed chord step refactors); cost and gradient of a candidate in one pass; and
//!   a solve that stops before any factorisation when the graph is the last converged solution plus
//!   links that add at most `function_tolerance · cost` (experiences placed by their odometry, a
//!   `CREATE_EDGE` that duplicates a link). The IRLS Hessian is Ceres' choice; the exact Hessian of
//!   Huber's linear part (zero along the residual) was measured and converges worse.
//!
//! ## Figures
//!
//! `cargo bench -p cogmap-expmap --bench solve` (synthetic laps, 8 % closures, 0.2 % gross wrong ones;
//! machine shared, load ≈ 4 on 2 cores; "was" = before issue #6, measured unloaded):
//!
//! | experiences | cold (was) | warm +1 closure (was) | warm/cold (was) | RMSE, clean | Huber only | relaxation |
//! |---|---|---|---|---|---|---|
//! | 1 000 | 2.4 ms (6.7) | 1.0 ms (1.6) | 0.43 (0.24) | 0.049 m, 0.039 | 0.052 m | 0.23 m |
//! | 3 000 | 12.5 ms (33) | 8.2 ms (8.4) | 0.65 (0.25) | 0.125 m, 0.065 | 0.353 m | 0.40 m |
//! | 10 000 | 116 ms (326) | 15 ms (25) | 0.13 (0.08) | 0.291 m, 0.079 | 1.103 m | 0.67 m |
//!
//! The remaining 10 000-experience error is one wrong closure only 0.89 m-equivalent off (0.38 m,
//! 0.25 rad), which the map absorbs at a cost below any `Φ` that keeps the iRat loops closed.
//! `cargo bench -p cogmap-expmap --bench replay` replays a `cogmap run` directory's map stage (3 198
//! optimisations on up to 3 755 experiences, 866 of them after a new loop-closure link): 4.0 s (4.0 s
//! CPU) with the map's persistent solver, 0.28 of a fresh solver per solve; 2 322 solves stop at once. In `cogmap run`
//! on the 16-minute synthetic bag the map stage takes 7.4 s against 21.6–23.0 s before, on the same
//! loaded machine (the rest is building the corrections and sharing two cores with the other stages).
//!
//! ```
//! use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
//! use cogmap_expmap::{ExperienceMap, Params};
//!
//! // plain least squares (huber_delta = 0, no guard), the accumulator starting east
//! let mut map =
//!     ExperienceMap::new(Params { exp_initial_em_deg: 0.0, huber_delta: 0.0, dcs_phi: 0.0, ..Params::default() });
//! let act = |t: f64, kind, src_id, dest_id| TopologicalAction {
//!     stamp: Stamp::from_secs_f64(t), kind, src_id, dest_id, relative_rad: 0.0,
//! };
//! let mut t = 0.0;
//! map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.0, 0.0));
//! map.on_action(&act(t, ActionKind::CreateNode, 0, 0))?;
//! // twice: drive 1 m east (10 × 0.1 s at 1 m/s), then a new experience
//! for id in 1..=2 {
//!     for _ in 0..10 {
//!         t += 0.1;
//!         map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 1.0, 0.0));
//!     }
//!     map.on_action(&act(t, ActionKind::CreateNode, id - 1, id))?;
//! }
//! assert!((map.experiences()[2].pose.x - 2.0).abs() < 1e-9);
//! assert!((map.links()[1].d - 1.0).abs() < 1e-9);
//! // a loop closure claims experience 2 is where experience 0 is: the optimum splits the 2 m error
//! // over the three links, x₁ = 1/3, x₂ = 2/3
//! let correction = map.on_action(&act(t, ActionKind::CreateEdge, 2, 0))?.expect("CREATE_EDGE corrects");
//! assert_eq!(correction.entries.len(), 3);
//! assert!((map.experiences()[2].pose.x - 2.0 / 3.0).abs() < 1e-6);
//! assert!((correction.entries[1].optimised.x - 1.0 / 3.0).abs() < 1e-6);
//! assert!((correction.entries[1].created.x - 1.0).abs() < 1e-9, "created pose kept");
//! assert_eq!(map.current_experience(), Some(0));
//! # Ok::<(), cogmap_expmap::MapError>(())
//! ```
#![deny(missing_docs)]

mod error;
pub mod g2o;
mod graph;
mod map;
mod params;
mod solve;
mod store;

pub use error::{MapError, MapWarning};
pub use graph::{aligned_rmse, relax, Edge, PoseGraph};
pub use map::{Accumulator, Experience, ExperienceMap, Link};
pub use params::{dcs, Backend, Loss, Params, SolverParams};
pub use solve::{solve, SolveReport, Solver, Termination};
pub use store::{FORMAT, VERSION};
