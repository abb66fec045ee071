//! # cogmap-eval
//!
//! Evaluation of a run against ground truth: ATE, loop-closure precision and the coherence of the stored HD
//! and grid phases (the measures are defined in `docs/ARCHITECTURE.md`, "Evaluation").
//!
//! Every metric reads a [`RunRecord`]; [`evaluate`] computes all of them at once into an
//! [`Evaluation`], which prints as text (`Display`) and serialises as JSON. [`Calibration::of`] turns an
//! evaluation into the robot's measured parameters (distance scale, the map's σ) as a parameter file.
#![deny(missing_docs)]

mod align;
mod ate;
mod calibration;
mod coherence;
pub mod gridness;
mod ground_truth;
mod links;
pub mod modules;
mod tum;

pub use align::{umeyama, Alignment, Similarity2};
pub use ate::{ate, AlignedAte, Ate, AteStats};
pub use calibration::Calibration;
pub use coherence::{circular_rms_about_mean, coherence, grid_offset, Coherence};
pub use gridness::{RateMap, RateMapOptions};
pub use ground_truth::GroundTruth;
pub use links::{
    errors_vs_truth, link_error, link_errors, revisit_components, revisit_correlation, LinkErrors, MeanSd,
    RevisitComponents, RevisitCorrelation, LINK_TOLERANCES_M,
};
pub use modules::{ClosureCheckReport, Decoding, GridnessReport, ModuleEvaluation};
pub use tum::to_tum;

use cogmap_core::{ActionKind, Pose2, Stamp};
use cogmap_pipeline::{Experience, PhaseSet, RunRecord};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;

/// Evaluation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalOptions {
    /// A CREATE_EDGE is right when ground truth puts the robot, at the action's stamp, within this
    /// distance of where the destination experience was created, metres (default: `0.10`).
    pub loop_closure_tolerance_m: f64,
    /// Longest interval between two ground-truth samples that interpolation bridges, seconds
    /// (default: `1.0`); experiences created inside a longer gap are left out of ATE.
    pub max_ground_truth_gap_s: f64,
    /// Firing-rate maps for the gridness score: bin size, smoothing, occupancy floor.
    pub rate_map: RateMapOptions,
    /// Gridness is scored for `n × n` cells per module, preferred phases `(2πi/n, 2πj/n)`
    /// (default: `4`).
    pub gridness_cells: usize,
    /// Width `σ` of a grid cell's tuning `exp(−d²/(2σ²))`, rad of phase (default: `0.8`, as the
    /// figures).
    pub cell_sigma_rad: f64,
    /// The modules' closure check flags a loop closure when a further module is farther than this from
    /// the matched experience's phase, metres (default: `0.1`).
    pub closure_check_threshold_m: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            loop_closure_tolerance_m: 0.10,
            max_ground_truth_gap_s: 1.0,
            rate_map: RateMapOptions::default(),
            gridness_cells: 4,
            cell_sigma_rad: 0.8,
            closure_check_threshold_m: 0.1,
        }
    }
}

/// What was counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EvalCounts {
    /// Experiences in the map.
    pub experiences: usize,
    /// Links in the map.
    pub links: usize,
    /// Links that close a loop.
    pub loop_closure_links: usize,
    /// CREATE_NODE actions.
    pub create_node: usize,
    /// CREATE_EDGE actions.
    pub create_edge: usize,
    /// Experiences with stored phases.
    pub with_phases: usize,
    /// Ground-truth samples.
    pub ground_truth_samples: usize,
    /// Experiences with a ground-truth pose at their creation stamp.
    pub matched_ground_truth: usize,
}

/// Loop-closure precision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopClosures {
    /// CREATE_EDGE actions.
    pub total: usize,
    /// Those with ground truth at both ends.
    pub evaluated: usize,
    /// Those whose two ends ground truth puts within the tolerance.
    pub correct: usize,
    /// `correct / evaluated` (`None` when nothing could be evaluated).
    pub precision: Option<f64>,
    /// The tolerance, metres.
    pub tolerance_m: f64,
    /// Place recognition at each of [`LINK_TOLERANCES_M`]: the fraction of the evaluated CREATE_EDGE
    /// actions where ground truth puts the robot within the tolerance of the matched experience,
    /// `(tolerance, fraction)`.
    #[serde(default)]
    pub within: [(f64, f64); 3],
    /// The errors of the loop-closure links against ground truth (what the map was told: the closure
    /// offset and the odometry since the link's start), with the fraction within each of
    /// [`LINK_TOLERANCES_M`]: the loop-closure precision of the map.
    #[serde(default)]
    pub links: LinkErrors,
    /// The same for the odometry links (`CREATE_NODE`): the scale a closure's error is weighed
    /// against.
    #[serde(default)]
    pub odometry_links: LinkErrors,
    /// The lag-one correlation of the loop-closure links' errors between consecutive closures of one
    /// revisit: the `ρ` that `expmap.closure_correlation_*` holds.
    #[serde(default)]
    pub revisit: RevisitCorrelation,
    /// The loop-closure links' errors split into a revisit's common part and each closure's own: the
    /// `σ_c` that `expmap.closure_revisit_sigma_*` holds.
    #[serde(default)]
    pub revisit_components: RevisitComponents,
    /// Loop-closure links the experience map's arrival test left rejected at the end (in the map, with no
    /// weight; `Link::rejected`).
    #[serde(default)]
    pub rejected_links: usize,
    /// The errors of the loop-closure links the map took (not rejected): the precision of what moved it.
    #[serde(default)]
    pub accepted_links: LinkErrors,
    /// The errors of the rejected ones.
    #[serde(default)]
    pub rejected_link_errors: LinkErrors,
}

/// Coherence of the creation-time and the corrected phases against one set of positions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoherencePair {
    /// Phases at creation ("locally anchored").
    pub created: Coherence,
    /// Phases after the latest correction ("global").
    pub corrected: Coherence,
}

impl CoherencePair {
    /// `created / corrected` for the grid and HD residuals: how many times smaller the correction
    /// made them.
    pub fn improvement(&self) -> (f64, f64) {
        (self.created.grid_rad / self.corrected.grid_rad, self.created.hd_rad / self.corrected.hd_rad)
    }
}

/// Coherence against the optimised map and against the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoherenceReport {
    /// Against the optimised experience-map poses ("map coherence").
    pub map: CoherencePair,
    /// Against ground truth at creation, rigidly aligned into the map frame ("world coherence").
    pub world: Option<CoherencePair>,
    /// Against ground truth at creation aligned by a similarity (the map's scale fitted): the world
    /// coherence of a code whose only error is the odometry's distance scale, which loop closures
    /// cannot observe (they say "the same place", never "this far").
    #[serde(default)]
    pub world_scaled: Option<CoherencePair>,
}

/// All metrics of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// What was counted.
    pub counts: EvalCounts,
    /// ATE of the optimised experience positions (`None` without ground truth).
    pub ate: Option<Ate>,
    /// ATE of the creation-time positions (the map before any optimisation touched them).
    pub ate_created: Option<Ate>,
    /// Loop-closure precision.
    pub loop_closures: LoopClosures,
    /// Phase coherence (`None` without phases or without the run's neural frame).
    pub coherence: Option<CoherenceReport>,
    /// Every grid module: coherence and gridness (empty without the run's neural frame).
    #[serde(default)]
    pub modules: Vec<ModuleEvaluation>,
    /// The position decoded from every module's corrected phases against ground truth.
    #[serde(default)]
    pub decoding: Option<Decoding>,
    /// The further modules' check of the loop closures (`None` for a one-module run).
    #[serde(default)]
    pub closure_check: Option<ClosureCheckReport>,
}

/// The experiences that ground truth covers, with ground truth at their creation stamps.
pub fn matched_ground_truth(record: &RunRecord, gt: &GroundTruth) -> Vec<(Experience, Pose2)> {
    record.experiences.iter().filter_map(|e| Some((*e, gt.at(e.stamp)?))).collect()
}

/// The optimised experience trajectory and ground truth at the same stamps (the experiences' creation
/// stamps, in stamp order), as TUM files `(estimate, ground truth)`: exactly the pairs [`evaluate`]
/// measures, so `evo_ape tum gt.tum est.tum --align` reproduces [`Evaluation::ate`].
pub fn tum_trajectories(record: &RunRecord, options: &EvalOptions) -> (String, String) {
    let gt = GroundTruth::new(&record.ground_truth, options.max_ground_truth_gap_s);
    let mut matched = matched_ground_truth(record, &gt);
    matched.sort_by_key(|(e, _)| e.stamp);
    let est: Vec<(Stamp, Pose2)> = matched.iter().map(|(e, _)| (e.stamp, e.pose)).collect();
    let truth: Vec<(Stamp, Pose2)> = matched.iter().map(|(e, g)| (e.stamp, *g)).collect();
    (to_tum(&est), to_tum(&truth))
}

/// Computes every metric of `record`.
pub fn evaluate(record: &RunRecord, options: &EvalOptions) -> Evaluation {
    let gt = GroundTruth::new(&record.ground_truth, options.max_ground_truth_gap_s);
    let matched = matched_ground_truth(record, &gt);
    let gt_xy: Vec<[f64; 2]> = matched.iter().map(|(_, g)| [g.x, g.y]).collect();
    let opt_xy: Vec<[f64; 2]> = matched.iter().map(|(e, _)| [e.pose.x, e.pose.y]).collect();
    let created_xy: Vec<[f64; 2]> = matched.iter().map(|(e, _)| [e.created.x, e.created.y]).collect();
    let ate_opt = ate(&opt_xy, &gt_xy);

    let counts = EvalCounts {
        experiences: record.experiences.len(),
        links: record.links.len(),
        loop_closure_links: record.loop_closure_links(),
        create_node: record.actions.iter().filter(|a| a.kind == ActionKind::CreateNode).count(),
        create_edge: record.create_edge_actions(),
        with_phases: record.phases.len(),
        ground_truth_samples: gt.len(),
        matched_ground_truth: matched.len(),
    };
    let link_truth_errors = errors_vs_truth(&record.links, &record.experiences, &gt);
    Evaluation {
        counts,
        ate: ate_opt,
        ate_created: ate(&created_xy, &gt_xy),
        loop_closures: LoopClosures {
            links: link_errors(&record.links, &link_truth_errors, |l| l.loop_closure),
            odometry_links: link_errors(&record.links, &link_truth_errors, |l| !l.loop_closure),
            revisit: revisit_correlation(&record.links, &link_truth_errors),
            revisit_components: revisit_components(&record.links, &link_truth_errors),
            rejected_links: record.links.iter().filter(|l| l.loop_closure && l.rejected).count(),
            accepted_links: link_errors(&record.links, &link_truth_errors, |l| l.loop_closure && !l.rejected),
            rejected_link_errors: link_errors(&record.links, &link_truth_errors, |l| l.loop_closure && l.rejected),
            ..loop_closures(record, &gt, options.loop_closure_tolerance_m)
        },
        coherence: coherence_report(record, &matched, ate_opt.map(|a| [a.se2.transform, a.sim2.transform])),
        modules: module_evaluations(record, options),
        decoding: ate_opt.and_then(|a| modules::decoding(record, &matched, &a.se2.transform.inverse())),
        closure_check: modules::closure_check_report(
            record,
            &gt,
            options.loop_closure_tolerance_m,
            options.closure_check_threshold_m,
        ),
    }
}

fn module_evaluations(record: &RunRecord, options: &EvalOptions) -> Vec<ModuleEvaluation> {
    record
        .module_frames()
        .into_iter()
        .enumerate()
        .map(|(k, frame)| ModuleEvaluation {
            frame,
            coherence: modules::module_coherence(record, k, &frame),
            gridness: (!record.phases.is_empty()).then(|| {
                modules::gridness_report(
                    record,
                    k,
                    &frame,
                    options.gridness_cells,
                    options.cell_sigma_rad,
                    &options.rate_map,
                )
            }),
        })
        .collect()
}

fn loop_closures(record: &RunRecord, gt: &GroundTruth, tolerance_m: f64) -> LoopClosures {
    let created: HashMap<u32, Stamp> = record.experiences.iter().map(|e| (e.id, e.stamp)).collect();
    let (mut total, mut distances) = (0, Vec::new());
    for a in record.actions.iter().filter(|a| a.kind == ActionKind::CreateEdge) {
        total += 1;
        let ends = created.get(&a.dest_id).and_then(|&t| Some((gt.at(a.stamp)?, gt.at(t)?)));
        if let Some((now, then)) = ends {
            distances.push((now.x - then.x).hypot(now.y - then.y));
        }
    }
    let evaluated = distances.len();
    let within_of = |tol: f64| distances.iter().filter(|&&d| d <= tol).count();
    let correct = within_of(tolerance_m);
    let precision = (evaluated > 0).then(|| correct as f64 / evaluated as f64);
    let within =
        LINK_TOLERANCES_M.map(|tol| (tol, if evaluated == 0 { 0.0 } else { within_of(tol) as f64 / evaluated as f64 }));
    LoopClosures {
        total,
        evaluated,
        correct,
        precision,
        tolerance_m,
        within,
        links: LinkErrors::default(),
        odometry_links: LinkErrors::default(),
        revisit: RevisitCorrelation::default(),
        revisit_components: RevisitComponents::default(),
        rejected_links: 0,
        accepted_links: LinkErrors::default(),
        rejected_link_errors: LinkErrors::default(),
    }
}

fn coherence_report(
    record: &RunRecord,
    matched: &[(Experience, Pose2)],
    alignments: Option<[Similarity2; 2]>,
) -> Option<CoherenceReport> {
    let frame = record.neural?;
    let phases: HashMap<u32, _> = record.phases.iter().map(|p| (p.id, p)).collect();
    let pair = |at: &[(u32, Pose2)]| -> Option<CoherencePair> {
        let (mut poses, mut rows) = (Vec::new(), Vec::new());
        for (id, p) in at {
            if let Some(ph) = phases.get(id) {
                poses.push(*p);
                rows.push(*ph);
            }
        }
        let of = |set| {
            let hd: Vec<f64> = rows.iter().map(|r| r.hd(set)).collect();
            let grid: Vec<[f64; 2]> = rows.iter().map(|r| r.grid(set)).collect();
            coherence(&hd, &grid, &poses, &frame)
        };
        Some(CoherencePair { created: of(PhaseSet::Created)?, corrected: of(PhaseSet::Corrected)? })
    };
    let map_poses: Vec<(u32, Pose2)> = record.experiences.iter().map(|e| (e.id, e.pose)).collect();
    let map = pair(&map_poses)?;
    let world = |t: Similarity2| {
        let into_map = t.inverse();
        let world_poses: Vec<(u32, Pose2)> = matched.iter().map(|(e, g)| (e.id, into_map.apply_pose(*g))).collect();
        pair(&world_poses)
    };
    Some(CoherenceReport {
        map,
        world: alignments.and_then(|[se2, _]| world(se2)),
        world_scaled: alignments.and_then(|[_, sim2]| world(sim2)),
    })
}

impl fmt::Display for Evaluation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.counts;
        writeln!(
            f,
            "experiences {}  links {} ({} loop closures)  actions: {} CREATE_NODE, {} CREATE_EDGE",
            c.experiences, c.links, c.loop_closure_links, c.create_node, c.create_edge
        )?;
        writeln!(
            f,
            "ground truth: {} samples, {} experiences matched",
            c.ground_truth_samples, c.matched_ground_truth
        )?;
        let ate_line = |f: &mut fmt::Formatter<'_>, name: &str, a: &Option<Ate>| match a {
            Some(a) => writeln!(
                f,
                "ATE {name}: SE(2) rmse {:.3} m (mean {:.3}, max {:.3}); Sim(2) rmse {:.3} m (scale {:.3})",
                a.se2.stats.rmse, a.se2.stats.mean, a.se2.stats.max, a.sim2.stats.rmse, a.sim2.transform.scale
            ),
            None => writeln!(f, "ATE {name}: no ground truth"),
        };
        ate_line(f, "optimised", &self.ate)?;
        ate_line(f, "at creation", &self.ate_created)?;
        fmt_loop_closures(f, &self.loop_closures)?;
        fmt_coherence(f, self.coherence.as_ref())?;
        self.fmt_modules(f)
    }
}

/// The loop-closure lines of [`Evaluation`]'s text.
fn fmt_loop_closures(f: &mut fmt::Formatter<'_>, l: &LoopClosures) -> fmt::Result {
    match l.precision {
        Some(p) => writeln!(
            f,
            "loop closures: {}/{} right within {:.2} m (precision {:.3}; {} without ground truth)",
            l.correct,
            l.evaluated,
            l.tolerance_m,
            p,
            l.total - l.evaluated
        )?,
        None => writeln!(f, "loop closures: {} (none with ground truth at both ends)", l.total)?,
    }
    let fractions =
        |w: &[(f64, f64)]| w.iter().map(|(t, p)| format!("{p:.3} at {t:.2} m")).collect::<Vec<_>>().join(", ");
    if l.evaluated > 0 {
        writeln!(f, "place recognition (robot within tolerance of the matched experience): {}", fractions(&l.within))?;
    }
    let checked: [(&str, &LinkErrors); 2] = if l.rejected_links > 0 {
        [("  of them taken", &l.accepted_links), ("  of them rejected on arrival", &l.rejected_link_errors)]
    } else {
        [("", &LinkErrors::default()), ("", &LinkErrors::default())]
    };
    let rows =
        [("loop-closure links", &l.links)].into_iter().chain(checked).chain([("odometry links", &l.odometry_links)]);
    for (name, e) in rows {
        if e.n > 0 {
            writeln!(
                f,
                "{name} vs ground truth (n={}): along {:+.4} ± {:.4} m, across {:+.4} ± {:.4} m, heading {:+.4} ± {:.4} rad; within {}",
                e.n,
                e.along_m.mean,
                e.along_m.sd,
                e.across_m.mean,
                e.across_m.sd,
                e.heading_rad.mean,
                e.heading_rad.sd,
                fractions(&e.within)
            )?;
        }
    }
    let r = &l.revisit;
    if r.pairs > 0 {
        writeln!(
            f,
            "loop-closure links, consecutive closures of one revisit (n={} pairs): lag-1 error correlation along {:.3}, \
             across {:.3}, heading {:.3}",
            r.pairs, r.along, r.across, r.heading
        )?;
    }
    let c = &l.revisit_components;
    if c.revisits >= 2 {
        writeln!(
            f,
            "loop-closure links, revisits' variance components ({} revisits of ≥ 2 closures, n={}): common σ_c along \
             {:.4} m, across {:.4} m, heading {:.4} rad; own σ_i {:.4} m, {:.4} m, {:.4} rad",
            c.revisits, c.closures, c.common[0], c.common[1], c.common[2], c.own[0], c.own[1], c.own[2]
        )?;
    }
    Ok(())
}

/// The coherence lines of [`Evaluation`]'s text.
fn fmt_coherence(f: &mut fmt::Formatter<'_>, coherence: Option<&CoherenceReport>) -> fmt::Result {
    match coherence {
        Some(r) => {
            let pair = |f: &mut fmt::Formatter<'_>, name: &str, p: &CoherencePair| {
                writeln!(
                    f,
                    "coherence vs {name} (n={}): grid {:.3} -> {:.3} rad, HD {:.3} -> {:.3} rad (created -> corrected)",
                    p.corrected.n, p.created.grid_rad, p.corrected.grid_rad, p.created.hd_rad, p.corrected.hd_rad
                )
            };
            pair(f, "map", &r.map)?;
            if let Some(w) = &r.world {
                pair(f, "world", w)?;
            }
            if let Some(w) = &r.world_scaled {
                pair(f, "world with the map's scale fitted (Sim(2))", w)?;
            }
        }
        None => writeln!(f, "coherence: no phases recorded")?,
    }
    Ok(())
}

impl Evaluation {
    /// The lines of every grid module, the decoded position and the modules' closure check.
    fn fmt_modules(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
        for (k, m) in self.modules.iter().enumerate() {
            let coh = m.coherence.map_or("-".into(), |c| {
                let mm = 1000.0 * c.corrected.grid_residual_m(m.frame.grid_spacing_m);
                format!("{:.3} -> {:.3} rad ({mm:.1} mm)", c.created.grid_rad, c.corrected.grid_rad)
            });
            let g = m.gridness.as_ref();
            let (gc, gg, gm) =
                g.map_or((None, None, None), |g| (g.median_created, g.median_corrected, g.median_coherent));
            writeln!(
                f,
                "module {k} ({:?}, {:.2} m, θ_rot {:.2}): grid coherence vs map {coh}; median gridness {} -> {} (created -> corrected; {} for phases that follow the map exactly)",
                m.frame.lattice,
                m.frame.grid_spacing_m,
                m.frame.theta_rot_rad,
                show(gc),
                show(gg),
                show(gm)
            )?;
        }
        if let Some(d) = &self.decoding {
            writeln!(
                f,
                "decoded position ({} modules, n={}): error vs ground truth rmse {:.3} m, median {:.3} m, {:.1}% a wrong \
                 period; vs map rmse {:.3} m (map vs ground truth {:.3} m)",
                d.modules,
                d.n,
                d.rmse_m,
                d.median_m,
                100.0 * d.wrong_period,
                d.vs_map_rmse_m,
                d.map_rmse_m
            )?;
        }
        if let Some(c) = &self.closure_check {
            writeln!(
                f,
                "module closure check (> {:.2} m): {} of {} closures flagged, {} wrong by ground truth, {} flagged and \
                 wrong: precision {}, recall {}",
                c.threshold_m,
                c.flagged,
                c.evaluated,
                c.wrong,
                c.flagged_wrong,
                show(c.precision),
                show(c.recall)
            )?;
        }
        Ok(())
    }
}
