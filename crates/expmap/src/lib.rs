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
//! with `ρ` = Huber (Ceres' convention), experience 0 fixed, solved by a sparse Levenberg–Marquardt over
//! faer's sparse Cholesky (AMD ordering, symbolic factorisation once per sparsity pattern).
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
//! - Huber does not save the map from several grossly wrong closures (the benchmark shows the optimum
//!   folding); switchable constraints or GNC would be the next step.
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
