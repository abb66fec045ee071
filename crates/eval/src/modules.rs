//! Grid modules: per-module coherence and gridness, the position the modules' phases decode to, and
//! the modules' check of loop closures.
//!
//! - Gridness: for a set of cells per module (preferred phases on an `n × n` grid of the torus), the
//!   firing-rate map of each cell binned on the experience map ([`RateMap::bin`]) from the
//!   creation-time and the corrected phases, its autocorrelogram and its [`gridness`] for the
//!   module's lattice.
//! - Decoding (the residue-number idea): one module's phase pins the position only up to its lattice
//!   (every `λ`); several modules of different spacings pin one position within the explored area.
//!   [`decode`] takes the first module's candidates inside the area, keeps the one whose predicted
//!   phases of every module are nearest (lattice distances, in metres), and refines it by least
//!   squares. The phase the code gives the map origin, per module, is estimated from the map
//!   ([`grid_offset`]), as the coherence metric does.
//! - Closure check: a loop closure is flagged when a further module's phase at the moment of the
//!   closure is more than a threshold from the matched experience's stored phase
//!   ([`cogmap_attractor::ClosureCheck`]); flagged against ground truth's verdict gives precision
//!   and recall of the check.
use super::coherence::{coherence, grid_offset, Coherence};
use super::gridness::{autocorrelogram, gridness, median, RateMap, RateMapOptions};
use super::{CoherencePair, GroundTruth};
use cogmap_attractor::Lattice;
use cogmap_core::Pose2;
use cogmap_pipeline::{NeuralFrame, PhaseSet, RunRecord};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f64::consts::TAU;

/// Rate of a grid cell preferring phase `ab` at phase `phi`: `exp(−d²/(2σ²))`, `d` the lattice's
/// minimum-image distance ([`Lattice::distance`]), 1 at the preferred phase.
pub fn grid_rate(phi: [f64; 2], ab: [f64; 2], sigma: f64, lattice: Lattice) -> f64 {
    let d = lattice.distance(ab, phi);
    (-(d * d) / (2.0 * sigma * sigma)).exp()
}

/// One cell's gridness before and after correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CellGridness {
    /// Preferred phase `(a, b)`, rad.
    pub phase: [f64; 2],
    /// From the creation-time phases ("locally anchored").
    pub created: Option<f64>,
    /// From the corrected phases ("global").
    pub corrected: Option<f64>,
}

/// Gridness of one module's cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridnessReport {
    /// Which rotations score it (the module's lattice: 60° hexagonal, 90° square).
    pub lattice: Lattice,
    /// Every cell.
    pub cells: Vec<CellGridness>,
    /// Median over the cells, creation-time phases.
    pub median_created: Option<f64>,
    /// Median over the cells, corrected phases.
    pub median_corrected: Option<f64>,
    /// Median over the same cells with phases that follow the optimised map exactly
    /// (`v_scale·R(θ_rot)·p`, the lattice's phase coordinates): the score a perfectly coherent code
    /// reaches on this run's coverage of the map, the ceiling `median_corrected` is to be read against
    /// (a sparse road network scores well below a rat's open-field coverage even then).
    pub median_coherent: Option<f64>,
}

/// One grid module's evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModuleEvaluation {
    /// The module's frame (spacing, rotation, lattice).
    pub frame: NeuralFrame,
    /// Grid coherence against the optimised map, created and corrected (the HD part is the ring's,
    /// the same for every module).
    pub coherence: Option<CoherencePair>,
    /// Gridness of its cells.
    pub gridness: Option<GridnessReport>,
}

/// How far the position decoded from the modules' corrected phases is from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decoding {
    /// Modules used.
    pub modules: usize,
    /// Experiences decoded (those with ground truth).
    pub n: usize,
    /// RMS distance of the decoded position from ground truth (aligned into the map frame), metres.
    pub rmse_m: f64,
    /// Median of the same, metres.
    pub median_m: f64,
    /// Fraction decoded more than half the smallest spacing from ground truth (a wrong period).
    pub wrong_period: f64,
    /// RMS distance of the decoded position from the experience's map position, metres.
    pub vs_map_rmse_m: f64,
    /// RMS distance of the map positions themselves from ground truth (the same experiences), metres.
    pub map_rmse_m: f64,
}

/// The modules' check of the loop closures against ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClosureCheckReport {
    /// A closure is flagged when a further module is farther than this from the matched experience,
    /// metres.
    pub threshold_m: f64,
    /// Closures with a module check and ground truth at both ends.
    pub evaluated: usize,
    /// Of those, wrong by ground truth (ends farther apart than the loop-closure tolerance).
    pub wrong: usize,
    /// Of those, flagged by the check.
    pub flagged: usize,
    /// Flagged and wrong.
    pub flagged_wrong: usize,
    /// `flagged_wrong / flagged`.
    pub precision: Option<f64>,
    /// `flagged_wrong / wrong`.
    pub recall: Option<f64>,
}

/// The preferred phases of `n × n` cells spread over the torus, `(2πi/n, 2πj/n)`.
pub fn cell_phases(n: usize) -> Vec<[f64; 2]> {
    let step = TAU / n.max(1) as f64;
    (0..n * n).map(|k| [step * (k % n) as f64, step * (k / n) as f64]).collect()
}

/// `(map position, rate)` of a cell preferring `ab` at every experience with phases of `module`.
pub fn cell_samples(
    run: &RunRecord,
    module: usize,
    lattice: Lattice,
    ab: [f64; 2],
    set: PhaseSet,
    sigma: f64,
) -> Vec<([f64; 2], f64)> {
    let at: HashMap<u32, [f64; 2]> = run.experiences.iter().map(|e| (e.id, [e.pose.x, e.pose.y])).collect();
    run.phases
        .iter()
        .filter_map(|p| Some((*at.get(&p.id)?, grid_rate(p.module_grid(module, set)?, ab, sigma, lattice))))
        .collect()
}

/// The gridness of one cell's map (`None` when the map or the annulus cannot be made).
pub fn cell_gridness(samples: &[([f64; 2], f64)], lattice: Lattice, opt: &RateMapOptions) -> Option<f64> {
    let map = RateMap::bin(samples, opt)?;
    gridness(&autocorrelogram(&map, 20), lattice).map(|g| g.score)
}

/// Gridness of `n × n` cells of module `module`.
pub fn gridness_report(
    run: &RunRecord,
    module: usize,
    frame: &NeuralFrame,
    n: usize,
    sigma: f64,
    opt: &RateMapOptions,
) -> GridnessReport {
    let lattice = frame.lattice;
    let cells: Vec<CellGridness> = cell_phases(n)
        .into_iter()
        .map(|ab| {
            let g = |set| cell_gridness(&cell_samples(run, module, lattice, ab, set, sigma), lattice, opt);
            CellGridness { phase: ab, created: g(PhaseSet::Created), corrected: g(PhaseSet::Corrected) }
        })
        .collect();
    let coherent_phases = coherent_points(run, module, frame);
    let coherent: Vec<f64> = cell_phases(n)
        .into_iter()
        .filter_map(|ab| {
            let samples: Vec<([f64; 2], f64)> =
                coherent_phases.iter().map(|&(at, phi)| (at, grid_rate(phi, ab, sigma, lattice))).collect();
            cell_gridness(&samples, lattice, opt)
        })
        .collect();
    let med = |f: &dyn Fn(&CellGridness) -> Option<f64>| median(&cells.iter().filter_map(f).collect::<Vec<_>>());
    GridnessReport {
        lattice,
        median_created: med(&|c| c.created),
        median_corrected: med(&|c| c.corrected),
        median_coherent: median(&coherent),
        cells,
    }
}

/// `(map position, phase)` of every experience with phases of `module` ([`cell_samples`]' experiences, in
/// its order), the phase taken from the map position (`frame.phase_of(p)`): a perfectly coherent code on
/// the same coverage.
fn coherent_points(run: &RunRecord, module: usize, frame: &NeuralFrame) -> Vec<([f64; 2], [f64; 2])> {
    let at: HashMap<u32, [f64; 2]> = run.experiences.iter().map(|e| (e.id, [e.pose.x, e.pose.y])).collect();
    run.phases
        .iter()
        .filter(|p| p.module_grid(module, PhaseSet::Corrected).is_some())
        .filter_map(|p| {
            let q = *at.get(&p.id)?;
            Some((q, frame.lattice.wrap(frame.phase_of(q[0], q[1]))))
        })
        .collect()
}

/// Coherence of module `module`'s grid phases against the optimised map.
pub fn module_coherence(run: &RunRecord, module: usize, frame: &NeuralFrame) -> Option<CoherencePair> {
    let poses: HashMap<u32, Pose2> = run.experiences.iter().map(|e| (e.id, e.pose)).collect();
    let of = |set| -> Option<Coherence> {
        let (mut hd, mut grid, mut at) = (Vec::new(), Vec::new(), Vec::new());
        for p in &run.phases {
            if let (Some(g), Some(pose)) = (p.module_grid(module, set), poses.get(&p.id)) {
                hd.push(p.hd(set));
                grid.push(g);
                at.push(*pose);
            }
        }
        coherence(&hd, &grid, &at, frame)
    };
    Some(CoherencePair { created: of(PhaseSet::Created)?, corrected: of(PhaseSet::Corrected)? })
}

/// Decodes one position from the phases `phi[k]` of modules with frames `frames[k]` and offsets
/// `offsets[k]` (the phase each gives the map origin), within the box `lo..hi` (metres) widened by
/// half the first module's spacing. The first module's lattice gives the candidates, all modules
/// choose among them, and five least-squares steps refine the choice. `None` for no module.
pub fn decode(
    phi: &[[f64; 2]],
    frames: &[NeuralFrame],
    offsets: &[[f64; 2]],
    lo: [f64; 2],
    hi: [f64; 2],
) -> Option<[f64; 2]> {
    let n = phi.len().min(frames.len()).min(offsets.len());
    if n == 0 {
        return None;
    }
    let base = frames[0];
    let lat = base.lattice;
    let p0 = base.map_of_metric(lat.metric_delta(offsets[0], phi[0]));
    let a1 = base.map_of_metric(lat.to_metric([TAU, 0.0]));
    let a2 = base.map_of_metric(lat.to_metric([0.0, TAU]));
    let margin = 0.5 * base.grid_spacing_m;
    let inside = |p: [f64; 2]| (0..2).all(|k| p[k] >= lo[k] - margin && p[k] <= hi[k] + margin);
    let residual = |p: [f64; 2]| -> ([f64; 2], f64) {
        let (mut step, mut cost) = ([0.0, 0.0], 0.0);
        for k in 0..n {
            let f = frames[k];
            let q = f.phase_of(p[0], p[1]);
            let pred = [q[0] + offsets[k][0], q[1] + offsets[k][1]];
            let d = f.map_of_metric(f.lattice.metric_delta(pred, phi[k]));
            step[0] += d[0] / n as f64;
            step[1] += d[1] / n as f64;
            cost += d[0] * d[0] + d[1] * d[1];
        }
        (step, cost)
    };
    let extent = (hi[0] - lo[0]).hypot(hi[1] - lo[1]) + 2.0 * margin;
    let reach = (2.0 * extent / base.grid_spacing_m).ceil() as i64 + 2;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let mut best: Option<([f64; 2], f64)> = None;
    for i in -reach..=reach {
        for j in -reach..=reach {
            let p = [p0[0] + i as f64 * a1[0] + j as f64 * a2[0], p0[1] + i as f64 * a1[1] + j as f64 * a2[1]];
            if (p[0] - centre[0]).hypot(p[1] - centre[1]) > extent || !inside(p) {
                continue;
            }
            let cost = residual(p).1;
            if best.is_none_or(|(_, c)| cost < c) {
                best = Some((p, cost));
            }
        }
    }
    let (mut p, _) = best?;
    for _ in 0..5 {
        let (step, _) = residual(p);
        p = [p[0] + step[0], p[1] + step[1]];
    }
    Some(p)
}

/// Decodes every experience with phases of every module and ground truth; `None` without the
/// frames, phases or an alignment. `into_map` maps ground truth into the map frame.
pub fn decoding(
    run: &RunRecord,
    matched: &[(cogmap_pipeline::Experience, Pose2)],
    into_map: &super::Similarity2,
) -> Option<Decoding> {
    let frames = run.module_frames();
    let phases: HashMap<u32, &cogmap_pipeline::PhaseRecord> = run.phases.iter().map(|p| (p.id, p)).collect();
    let grids = |id: u32| -> Option<Vec<[f64; 2]>> {
        let p = phases.get(&id)?;
        (0..frames.len()).map(|k| p.module_grid(k, PhaseSet::Corrected)).collect()
    };
    // offsets from the whole map, per module
    let mut offsets = Vec::with_capacity(frames.len());
    for (k, f) in frames.iter().enumerate() {
        let (mut g, mut at) = (Vec::new(), Vec::new());
        for e in &run.experiences {
            if let Some(ph) = phases.get(&e.id).and_then(|p| p.module_grid(k, PhaseSet::Corrected)) {
                g.push(ph);
                at.push([e.pose.x, e.pose.y]);
            }
        }
        offsets.push(grid_offset(&g, &at, f)?);
    }
    let xs = run.experiences.iter().map(|e| e.pose.x);
    let ys = run.experiences.iter().map(|e| e.pose.y);
    let lo = [xs.clone().fold(f64::INFINITY, f64::min), ys.clone().fold(f64::INFINITY, f64::min)];
    let hi = [xs.fold(f64::NEG_INFINITY, f64::max), ys.fold(f64::NEG_INFINITY, f64::max)];
    let smallest = frames.iter().map(|f| f.grid_spacing_m).fold(f64::INFINITY, f64::min);
    let (mut err, mut vs_map, mut map_err) = (Vec::new(), Vec::new(), Vec::new());
    for (e, g) in matched {
        let Some(phi) = grids(e.id) else { continue };
        let Some(p) = decode(&phi, &frames, &offsets, lo, hi) else { continue };
        let truth = into_map.apply([g.x, g.y]);
        err.push((p[0] - truth[0]).hypot(p[1] - truth[1]));
        vs_map.push((p[0] - e.pose.x).hypot(p[1] - e.pose.y));
        map_err.push((e.pose.x - truth[0]).hypot(e.pose.y - truth[1]));
    }
    if err.is_empty() {
        return None;
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    Some(Decoding {
        modules: frames.len(),
        n: err.len(),
        rmse_m: rms(&err),
        median_m: median(&err).unwrap_or(f64::NAN),
        wrong_period: err.iter().filter(|&&d| d > 0.5 * smallest).count() as f64 / err.len() as f64,
        vs_map_rmse_m: rms(&vs_map),
        map_rmse_m: rms(&map_err),
    })
}

/// The modules' closure check against ground truth (`None` when no closure has a further module).
pub fn closure_check_report(
    run: &RunRecord,
    gt: &GroundTruth,
    tolerance_m: f64,
    threshold_m: f64,
) -> Option<ClosureCheckReport> {
    let created: HashMap<u32, cogmap_core::Stamp> = run.experiences.iter().map(|e| (e.id, e.stamp)).collect();
    let (mut evaluated, mut wrong, mut flagged, mut flagged_wrong) = (0, 0, 0, 0);
    for c in run.closure_checks.iter().filter(|c| c.disagreement_m.len() > 1) {
        let ends = created.get(&c.dest_id).and_then(|&t| Some((gt.at(c.stamp)?, gt.at(t)?)));
        let Some((now, then)) = ends else { continue };
        evaluated += 1;
        let is_wrong = (now.x - then.x).hypot(now.y - then.y) > tolerance_m;
        let is_flagged = c.disagreement_m[1..].iter().any(|&d| d > threshold_m);
        wrong += usize::from(is_wrong);
        flagged += usize::from(is_flagged);
        flagged_wrong += usize::from(is_wrong && is_flagged);
    }
    if evaluated == 0 {
        return None;
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    Some(ClosureCheckReport {
        threshold_m,
        evaluated,
        wrong,
        flagged,
        flagged_wrong,
        precision: ratio(flagged_wrong, flagged),
        recall: ratio(flagged_wrong, wrong),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_pipeline::PhaseRecord;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn frame(spacing: f64, theta: f64, lattice: Lattice) -> NeuralFrame {
        NeuralFrame { grid_spacing_m: spacing, theta_rot_rad: theta, lattice }
    }

    #[test]
    fn three_modules_pin_the_position_one_does_not() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for lattice in [Lattice::Hexagonal, Lattice::Square] {
            let frames = [frame(0.5, 0.0, lattice), frame(0.7, 0.3, lattice), frame(1.0, 0.6, lattice)];
            let offsets = [[1.0, 2.0], [0.5, 4.0], [3.0, 0.2]];
            let (lo, hi) = ([-1.5, -1.2], [1.5, 1.2]);
            let (mut worst, mut single_wrong) = (0.0f64, 0);
            for _ in 0..300 {
                let p = [rng.gen_range(lo[0]..hi[0]), rng.gen_range(lo[1]..hi[1])];
                // phases with 0.15 rad of noise per axis
                let phi: Vec<[f64; 2]> = frames
                    .iter()
                    .zip(offsets)
                    .map(|(f, c)| {
                        let q = f.phase_of(p[0], p[1]);
                        let noise = [rng.gen_range(-0.15..0.15), rng.gen_range(-0.15..0.15)];
                        lattice.wrap([q[0] + c[0] + noise[0], q[1] + c[1] + noise[1]])
                    })
                    .collect();
                let d = decode(&phi, &frames, &offsets, lo, hi).unwrap();
                worst = worst.max((d[0] - p[0]).hypot(d[1] - p[1]));
                let one = decode(&phi[..1], &frames[..1], &offsets[..1], lo, hi).unwrap();
                single_wrong += usize::from((one[0] - p[0]).hypot(one[1] - p[1]) > 0.2);
            }
            // 0.15 rad is 1.2 cm on the 0.5 m module, 2.4 cm on the 1.0 m one (per axis, before the 60°
            // basis stretches it): three modules decode within 4 cm everywhere, never a period off
            assert!(worst < 0.04, "{lattice:?}: worst {worst}");
            // one module alone is right only about once per period inside the 3 × 2.4 m area
            assert!(single_wrong > 200, "{lattice:?}: {single_wrong}");
        }
        assert!(decode(&[], &[], &[], [0.0; 2], [1.0; 2]).is_none());
    }

    #[test]
    fn the_coverage_ceiling_is_the_score_of_a_code_that_follows_the_map() {
        // an open field (a 1.6 m square every 2 cm) and a road around it: corrected phases follow
        // the map exactly, created phases are scrambled
        let f = frame(0.5, 0.0, Lattice::Hexagonal);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let field: Vec<[f64; 2]> = (0..80 * 80).map(|k| [0.02 * (k % 80) as f64, 0.02 * (k / 80) as f64]).collect();
        // a road: the perimeter of a 1.6 × 1.2 m rectangle, a point every 4 mm
        let road: Vec<[f64; 2]> = (0..1400)
            .map(|k| {
                let d = 0.004 * k as f64;
                match d {
                    d if d < 1.6 => [d, 0.0],
                    d if d < 2.8 => [1.6, d - 1.6],
                    d if d < 4.4 => [4.4 - d, 1.2],
                    d => [0.0, 5.6 - d],
                }
            })
            .collect();
        let opt = RateMapOptions::default();
        let mut ceilings = Vec::new();
        for positions in [field, road] {
            let mut run = RunRecord { neural: Some(f), ..RunRecord::default() };
            for (id, p) in positions.iter().enumerate() {
                let pose = Pose2::new(p[0], p[1], 0.0);
                let id = id as u32;
                let stamp = cogmap_core::Stamp::default();
                run.experiences.push(cogmap_pipeline::Experience { id, pose, created: pose, stamp });
                let grid_created = [rng.gen_range(0.0..TAU), rng.gen_range(0.0..TAU)];
                let grid_corrected = f.lattice.wrap(f.phase_of(p[0], p[1]));
                let hd = 0.0;
                let modules = Vec::new();
                run.phases.push(PhaseRecord {
                    id,
                    hd_created: hd,
                    grid_created,
                    hd_corrected: hd,
                    grid_corrected,
                    modules,
                });
            }
            let g = gridness_report(&run, 0, &f, 3, 1.0, &opt);
            assert_eq!(g.median_coherent, g.median_corrected, "the corrected phases are the coherent ones");
            ceilings.push(g.median_coherent.unwrap_or(f64::NAN));
            assert!(g.median_created.is_none_or(|c| c < 0.3), "{g:?}");
        }
        assert!(ceilings[0] > 1.0, "an open field lets a coherent code score a hexagon: {ceilings:?}");
        assert!(ceilings[1] < 0.5, "a road around a field does not: {ceilings:?}");
    }

    #[test]
    fn cell_phases_cover_the_torus() {
        let c = cell_phases(4);
        assert_eq!(c.len(), 16);
        assert_eq!(c[5], [TAU / 4.0, TAU / 4.0]);
    }
}
