//! What a run leaves behind, in the plain form that evaluation, figures and the run directory share.
//!
//! A [`RunRecord`] is filled by the offline [`Pipeline`](crate::Pipeline), read back from a run
//! directory ([`RunRecord::read_dir`]), or assembled by `cogmap evaluate --bag` from a recorded ROS run.
use cogmap_attractor::Lattice;
pub use cogmap_attractor::{ClosureCheck, ModulePhases};
use cogmap_core::{ActionKind, Pose2, Stamp, TopologicalAction};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

pub use cogmap_expmap::{Experience, Link};

/// The attractor network's stored phases of one experience, radians in `[0, 2π)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseRecord {
    /// Experience id.
    pub id: u32,
    /// HD phase at creation (`θ'_n`, "locally anchored").
    pub hd_created: f64,
    /// Grid phase `(φx', φy')` at creation.
    pub grid_created: [f64; 2],
    /// HD phase after the latest correction (`θ_n`, "global").
    pub hd_corrected: f64,
    /// Grid phase `(φx, φy)` after the latest correction.
    pub grid_corrected: [f64; 2],
    /// The grid phases of the further modules (`attractor.grid_modules`), in their order; empty for a
    /// one-module run.
    #[serde(default)]
    pub modules: Vec<ModulePhases>,
}

/// Which of an experience's two phase sets a figure or metric reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseSet {
    /// The phases at creation, anchored to local cues ("local" in Fig. 2 of Zeng et al.).
    Created,
    /// The phases after the latest map correction ("global").
    Corrected,
}

impl PhaseRecord {
    /// The HD phase of `set`.
    pub fn hd(&self, set: PhaseSet) -> f64 {
        match set {
            PhaseSet::Created => self.hd_created,
            PhaseSet::Corrected => self.hd_corrected,
        }
    }
    /// The grid phase of `set`.
    pub fn grid(&self, set: PhaseSet) -> [f64; 2] {
        match set {
            PhaseSet::Created => self.grid_created,
            PhaseSet::Corrected => self.grid_corrected,
        }
    }
    /// The grid phase of module `module` (0 = the first, [`PhaseRecord::grid`]) in `set`; `None` past
    /// the last module.
    pub fn module_grid(&self, module: usize, set: PhaseSet) -> Option<[f64; 2]> {
        if module == 0 {
            return Some(self.grid(set));
        }
        let m = self.modules.get(module - 1)?;
        Some(match set {
            PhaseSet::Created => m.created,
            PhaseSet::Corrected => m.corrected,
        })
    }
}

/// A ground-truth pose (`/overhead/pose`) at a stamp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruthSample {
    /// Header stamp.
    pub stamp: Stamp,
    /// Pose in the overhead camera's world frame.
    pub pose: Pose2,
}

/// The map from experience-map position to grid phase that the run used: `v_scale·R(θ_rot)` in the
/// phase coordinates of the lattice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeuralFrame {
    /// Grid spacing `λ = 2π / v_scale`, metres.
    pub grid_spacing_m: f64,
    /// Rotation `θ_rot` from the experience-map frame to the neural frame, radians.
    pub theta_rot_rad: f64,
    /// The torus's lattice (square when a summary predates it).
    #[serde(default)]
    pub lattice: Lattice,
}

impl NeuralFrame {
    /// The frames of every grid module of the attractor's parameters (the first, then
    /// `grid_modules`).
    pub fn of_params(p: &cogmap_attractor::Params) -> Vec<NeuralFrame> {
        p.module_specs()
            .into_iter()
            .map(|m| NeuralFrame {
                grid_spacing_m: m.spacing_m,
                theta_rot_rad: m.theta_rot_rad,
                lattice: p.grid_lattice,
            })
            .collect()
    }

    /// `v_scale = 2π / λ`, radians of grid phase per metre.
    pub fn v_scale(&self) -> f64 {
        TAU / self.grid_spacing_m
    }
    /// The grid phase displacement of a map displacement `p` (not wrapped): `v_scale·R(θ_rot)·p` in
    /// the lattice's phase coordinates ([`Lattice::to_phase`]).
    pub fn phase_of(&self, x: f64, y: f64) -> [f64; 2] {
        let (s, c) = self.theta_rot_rad.sin_cos();
        let k = self.v_scale();
        self.lattice.to_phase([k * (c * x - s * y), k * (s * x + c * y)])
    }
    /// The map displacement of a metric phase displacement `m` (rad along the neural frame's axes,
    /// e.g. [`Lattice::metric_delta`]): `R(−θ_rot)·m/v_scale`, metres.
    pub fn map_of_metric(&self, m: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta_rot_rad.sin_cos();
        let k = self.v_scale();
        [(c * m[0] + s * m[1]) / k, (-s * m[0] + c * m[1]) / k]
    }
}

/// The map and the stored phases at one moment of a run (Fig. 6 of Zeng et al. draws one per quarter).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Snapshot {
    /// Bag time of the snapshot.
    pub stamp: Stamp,
    /// Fraction of the run's bag time elapsed, `(0, 1]`.
    pub fraction: f64,
    /// Experiences with their poses at that moment.
    pub experiences: Vec<Experience>,
    /// Stored phases at that moment.
    pub phases: Vec<PhaseRecord>,
}

/// Everything a run leaves for evaluation and figures.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunRecord {
    /// Experiences in id order.
    pub experiences: Vec<Experience>,
    /// Links in creation order.
    pub links: Vec<Link>,
    /// Stored phases in id order (empty when the run did not record them).
    pub phases: Vec<PhaseRecord>,
    /// Every action the attractor emitted, in order.
    pub actions: Vec<TopologicalAction>,
    /// Ground truth in stamp order (empty when the bag has none).
    pub ground_truth: Vec<GroundTruthSample>,
    /// The run's grid spacing and rotation (`None` when unknown, e.g. a bag from another system).
    pub neural: Option<NeuralFrame>,
    /// The frames of the further grid modules, in the order of [`PhaseRecord::modules`].
    pub grid_modules: Vec<NeuralFrame>,
    /// Every loop closure's grid-module check (how far each module was from the matched experience).
    pub closure_checks: Vec<ClosureCheck>,
}

impl RunRecord {
    /// The number of CREATE_EDGE actions (loop closures the attractor asked for; a map refuses one along a
    /// link it already has, so [`RunRecord::loop_closure_links`] can be fewer).
    pub fn create_edge_actions(&self) -> usize {
        self.actions.iter().filter(|a| a.kind == ActionKind::CreateEdge).count()
    }

    /// The number of loop-closure links in the map.
    pub fn loop_closure_links(&self) -> usize {
        self.links.iter().filter(|l| l.loop_closure).count()
    }

    /// Every grid module's frame: the first ([`RunRecord::neural`]) then the further ones; empty when
    /// the frame is unknown.
    pub fn module_frames(&self) -> Vec<NeuralFrame> {
        self.neural.iter().chain(&self.grid_modules).copied().collect()
    }
}
