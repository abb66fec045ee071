//! # cogmap-attractor
//!
//! The Bayesian attractor network of head-direction (HD) and grid cells of Zeng, Li and Si
//! (*Experience Dependent Formation of Global Coherent Representation of Environment by Grid Cells and
//! Head Direction Cells*, §2.1 and §2.3), with OpenRatSLAM's experience decisions on its phases. No ROS.
//!
//! - [`Network`]: an integrator [`Cell`] and a calibration [`Cell`] (Gaussians with mean `μ` and weight
//!   `w = 1/σ²`) on one ring, with global inhibition (Eq. (2)), mutual inhibition (Eq. (3)), path
//!   integration (Eq. (4)), energy injection (Eq. (5)) and the phase estimate (Eq. (6)). The HD network
//!   is one ring; the grid torus is two rings, one per axis.
//! - [`Attractor`]: HD ring + grid torus. [`Attractor::on_odometry`] integrates `ω` on the ring and `v`
//!   along the HD estimate on the torus (`Δφ = v_scale·R(θ_rot)·v·Δt·(cos(θ̂+θ_0), sin(θ̂+θ_0))`);
//!   [`Attractor::on_view_template`] injects familiar views and returns the [`TopologicalAction`](cogmap_core::TopologicalAction)
//!   (CREATE_NODE / CREATE_EDGE) for the experience map; [`Attractor::apply_correction`] rewrites every
//!   stored phase from a [`MapCorrection`](cogmap_core::MapCorrection) (Eqs. (10), (11)).
//! - [`Experience`]: id, view, stamp, and its creation-time ("locally anchored") and corrected
//!   ("globally coherent") [`Phases`].
//! - [`Params`]: every constant, `Default` = iRat.
//!
//! The order of the steps, and why the grid integrates in the experience map's heading, is written out
//! in the docs of [`Attractor::on_odometry`]. Three choices go beyond the paper's equations, each a [`Params`] switch with the
//! reason in its doc and a test in `tests/`:
//! [`Params::familiar_absorbs_calibration`] (without it Eqs. (2)–(3) pin the integrator at the weight
//! floor after two quick recalls, and the familiarity threshold stops rejecting anything),
//! [`Params::familiarity_joint`] (one familiarity decision for ring and torus) and
//! [`Params::recalibrate_on_closure`] (on a loop closure the network is set onto the matched
//! experience, as the experience map sets the robot; the stored phases are coherent only if network
//! and map move together). After a correction the network follows its current experience
//! ([`Params::recalibrate_on_correction`]).
//!
//! ```
//! use cogmap_attractor::{Attractor, Params};
//! use cogmap_core::{ActionKind, CorrectionEntry, MapCorrection, Odometry, OdometryParams, Pose2, Stamp, ViewTemplate};
//!
//! let mut a = Attractor::new(Params::default(), OdometryParams::default());
//! let t = |s: f64| Stamp::from_secs_f64(s);
//! // 1 s straight at 0.1 m/s, 20 Hz: the grid phase moves 0.1 m · 2π/0.5 m along the map heading 140°
//! for k in 0..=20 {
//!     a.on_odometry(&Odometry::new(t(k as f64 * 0.05), 0.1, 0.0));
//! }
//! let h = 140f64.to_radians();
//! let dphi = 0.1 * std::f64::consts::TAU / 0.5;
//! let phases = a.phases();
//! assert!((phases.grid[0] - (dphi * h.cos()).rem_euclid(std::f64::consts::TAU)).abs() < 1e-9);
//! assert!((phases.grid[1] - dphi * h.sin()).abs() < 1e-9);
//!
//! // the first view creates experience 0
//! let act = a.on_view_template(&ViewTemplate { stamp: t(1.0), id: 0, relative_rad: 0.0 }).unwrap();
//! assert_eq!((act.kind, act.dest_id), (ActionKind::CreateNode, 0));
//!
//! // the map moved experience 0 by 0.25 m (half a grid spacing): its grid phase moves by π
//! let entry = CorrectionEntry { id: 0, created: Pose2::new(0.0, 0.0, h), optimised: Pose2::new(0.25, 0.0, h) };
//! let report = a.apply_correction(&MapCorrection { stamp: t(1.0), entries: vec![entry] });
//! assert_eq!(report.applied, 1);
//! let e = a.experiences()[0];
//! let moved = e.created.delta_to(&e.corrected);
//! assert!((moved.grid[0].abs() - std::f64::consts::PI).abs() < 1e-9);
//! ```
#![deny(missing_docs)]

pub mod activity;
mod attractor;
mod correction;
mod experience;
mod lattice;
mod module;
mod network;
mod params;

pub use attractor::Attractor;
pub use correction::{phase_offset, CorrectionReport};
pub use experience::{Experience, Phases, TemplateLink};
pub use lattice::Lattice;
pub use module::{ClosureCheck, GridModule, ModulePhases, ModuleSpec};
pub use network::{Cell, Network};
pub use params::{Params, ParamsError};
