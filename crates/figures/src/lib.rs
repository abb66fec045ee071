//! # cogmap-figures
//!
//! Firing-rate maps and the paper's figures (Zeng et al., Figs. 2–6) plus the map against ground truth.
//!
//! A firing-rate map draws every experience at its (optimised) experience-map position, coloured
//! with the jet colormap by the rate a chosen HD or grid cell would fire with at the experience's
//! stored phase ([`Cell::rate`]). [`write_paper_figures`] makes the whole set from a few runs.
#![deny(missing_docs)]

mod grid;
mod plot;
mod rate;

pub use grid::write_grid_figures;
pub use plot::{figure_size, render, Layout, Panel, Polyline};
pub use rate::{grid_rate, hd_rate, jet, Cell, Tuning};

use cogmap_attractor::Lattice;
use cogmap_eval::{umeyama, Alignment, GroundTruth};
use cogmap_pipeline::{Experience, PhaseRecord};
use cogmap_pipeline::{PhaseSet, RunRecord, Snapshot};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FigureError {
    /// plotters failed to draw.
    #[error("drawing a figure: {0}")]
    Draw(String),
    /// The PNG could not be written.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

const LINK_GREY: [u8; 3] = [215, 215, 215];

/// Which grid module a panel reads: its index (0 = the first, [`PhaseRecord::module_grid`]) and
/// lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ModuleRef {
    /// Module index.
    pub index: usize,
    /// The module's lattice.
    pub lattice: Lattice,
}

impl ModuleRef {
    /// The first module of `run` (square when the run's frame is unknown).
    pub fn first(run: &RunRecord) -> ModuleRef {
        ModuleRef { index: 0, lattice: run.neural.map(|n| n.lattice).unwrap_or_default() }
    }
}

/// `cell`'s rate at every experience of `experiences` that has phases (of `module`), at the
/// experience's pose.
pub fn experience_rates(
    experiences: &[Experience],
    phases: &[PhaseRecord],
    cell: &Cell,
    set: PhaseSet,
    module: ModuleRef,
    tuning: &Tuning,
) -> Vec<([f64; 2], f64)> {
    let at: HashMap<u32, [f64; 2]> = experiences.iter().map(|e| (e.id, [e.pose.x, e.pose.y])).collect();
    phases
        .iter()
        .filter_map(|p| {
            let grid = p.module_grid(module.index, set)?;
            Some((*at.get(&p.id)?, cell.rate(p.hd(set), grid, module.lattice, tuning)))
        })
        .collect()
}

/// A firing-rate panel: `cell`'s rate at every experience of `experiences` that has phases, at the
/// experience's pose, with the map's links in light grey beneath.
#[allow(clippy::too_many_arguments)]
pub fn rate_panel(
    title: impl Into<String>,
    experiences: &[Experience],
    phases: &[PhaseRecord],
    links: Option<&[cogmap_pipeline::Link]>,
    cell: &Cell,
    set: PhaseSet,
    module: ModuleRef,
    tuning: &Tuning,
) -> Panel {
    let at: HashMap<u32, [f64; 2]> = experiences.iter().map(|e| (e.id, [e.pose.x, e.pose.y])).collect();
    let rates = experience_rates(experiences, phases, cell, set, module, tuning);
    let mut segments = Vec::new();
    for l in links.unwrap_or(&[]) {
        if let (Some(a), Some(b)) = (at.get(&l.from), at.get(&l.to)) {
            segments.extend([Some(*a), Some(*b), None]);
        }
    }
    Panel {
        title: title.into(),
        rates,
        lines: vec![Polyline { points: segments, rgb: LINK_GREY, label: None }],
        bin_m: None,
    }
}

fn record_panel(title: String, run: &RunRecord, cell: &Cell, set: PhaseSet, tuning: &Tuning) -> Panel {
    rate_panel(title, &run.experiences, &run.phases, Some(&run.links), cell, set, ModuleRef::first(run), tuning)
}

fn snapshot_panel(title: String, s: &Snapshot, cell: &Cell, module: ModuleRef, tuning: &Tuning) -> Panel {
    rate_panel(title, &s.experiences, &s.phases, None, cell, PhaseSet::Corrected, module, tuning)
}

/// Two panels of the map against ground truth: the creation-time poses (before any optimisation
/// moved them) and the optimised poses, each rigidly aligned onto ground truth (Umeyama SE(2) on the
/// experiences' creation stamps). `None` without ground truth.
pub fn map_vs_ground_truth_panels(run: &RunRecord, max_gap_s: f64) -> Option<[Panel; 2]> {
    let gt = GroundTruth::new(&run.ground_truth, max_gap_s);
    let matched = cogmap_eval::matched_ground_truth(run, &gt);
    let gt_xy: Vec<[f64; 2]> = matched.iter().map(|(_, g)| [g.x, g.y]).collect();
    let truth = Polyline {
        points: run.ground_truth.iter().map(|s| Some([s.pose.x, s.pose.y])).collect(),
        rgb: [150, 150, 150],
        label: Some("ground truth".into()),
    };
    let panel = |title: &str, pose: &dyn Fn(&Experience) -> [f64; 2]| -> Option<Panel> {
        let est: Vec<[f64; 2]> = matched.iter().map(|(e, _)| pose(e)).collect();
        let t = umeyama(&est, &gt_xy, Alignment::Se2)?;
        let at: HashMap<u32, [f64; 2]> = run.experiences.iter().map(|e| (e.id, t.apply(pose(e)))).collect();
        let (mut odo, mut closures) = (Vec::new(), Vec::new());
        for l in &run.links {
            if let (Some(a), Some(b)) = (at.get(&l.from), at.get(&l.to)) {
                let v = if l.loop_closure { &mut closures } else { &mut odo };
                v.extend([Some(*a), Some(*b), None]);
            }
        }
        Some(Panel {
            title: title.into(),
            rates: Vec::new(),
            lines: vec![
                truth.clone(),
                Polyline { points: odo, rgb: [20, 60, 200], label: Some("experience map".into()) },
                Polyline { points: closures, rgb: [220, 30, 30], label: Some("loop-closure links".into()) },
            ],
            bin_m: None,
        })
    };
    Some([
        panel("(A) before optimisation (poses at creation)", &|e| [e.created.x, e.created.y])?,
        panel("(B) after optimisation", &|e| [e.pose.x, e.pose.y])?,
    ])
}

/// The runs the paper's figures are drawn from.
#[derive(Debug, Clone, Copy)]
pub struct PaperRuns<'a> {
    /// The closed-loop run at the default grid spacing (Figs. 2, 3B/D, 4, 5A, the map vs ground truth).
    pub closed_loop: &'a RunRecord,
    /// A run without loop closures (`closed_loop: false`; Fig. 3A/C).
    pub open_loop: Option<&'a RunRecord>,
    /// Closed-loop runs for Fig. 5, `(grid spacing m, run)` (the default spacing's run included).
    pub spacings: &'a [(f64, &'a RunRecord)],
    /// Snapshots of the closed-loop run at each quarter (Fig. 6).
    pub quarters: &'a [Snapshot],
}

/// Writes the figure set into `dir` and returns the files written:
/// `fig2_local_vs_global.png`, `fig3_no_loop_vs_closed_loop.png`, `fig4_phases.png`,
/// `fig5_spacings.png`, `fig6_evolution.png`, `map_vs_ground_truth.png` (each one only when its runs
/// are there).
///
/// # Errors
/// The first [`FigureError`].
pub fn write_paper_figures(dir: &Path, runs: &PaperRuns<'_>, tuning: &Tuning) -> Result<Vec<PathBuf>, FigureError> {
    let mut written = Vec::new();
    let mut out = |name: &str, title: &str, panels: &[Panel], cols: usize| -> Result<(), FigureError> {
        let path = dir.join(name);
        render(&path, title, panels, &Layout { cols, panel_px: (480, 420) })?;
        written.push(path);
        Ok(())
    };
    let run = runs.closed_loop;
    let title = "Fig. 2: locally anchored vs globally coherent firing-rate maps";
    out("fig2_local_vs_global.png", title, &fig2(run, tuning), 2)?;
    if let Some(open) = runs.open_loop {
        let title = "Fig. 3: path integration without loop closure vs closed loop";
        out("fig3_no_loop_vs_closed_loop.png", title, &fig3(open, run, tuning), 2)?;
    }
    out("fig4_phases.png", "Fig. 4: global HD and grid patterns at different phases", &fig4(run, tuning), 2)?;
    if !runs.spacings.is_empty() {
        let fig5: Vec<Panel> = runs
            .spacings
            .iter()
            .zip(LETTERS)
            .map(|((lambda, r), l)| {
                let title = format!("{l} grid (0, 0), spacing {lambda:.1} m");
                record_panel(title, r, &Cell::Grid([0.0, 0.0]), PhaseSet::Corrected, tuning)
            })
            .collect();
        out("fig5_spacings.png", "Fig. 5: global grid patterns with different grid spacings", &fig5, fig5.len())?;
    }
    if !runs.quarters.is_empty() {
        let fig6: Vec<Panel> = runs
            .quarters
            .iter()
            .zip(LETTERS)
            .map(|(s, l)| {
                let title = format!("{l} grid (0, 0) after {:.0}% of the run", 100.0 * s.fraction);
                snapshot_panel(title, s, &Cell::Grid([0.0, 0.0]), ModuleRef::first(run), tuning)
            })
            .collect();
        out("fig6_evolution.png", "Fig. 6: evolution of the grid firing-rate map by quarter", &fig6, 2)?;
    }
    if let Some(panels) = map_vs_ground_truth_panels(run, 1.0) {
        out("map_vs_ground_truth.png", "Experience map vs ground truth (aligned SE(2))", &panels, 2)?;
    }
    Ok(written)
}

/// Panel letters, in order.
const LETTERS: [&str; 8] = ["(A)", "(B)", "(C)", "(D)", "(E)", "(F)", "(G)", "(H)"];

/// A panel of `cell` over `run`'s `set` of phases, titled `letter`, the cell and the set.
fn phase_panel(letter: &str, run: &RunRecord, cell: &Cell, set: PhaseSet, tuning: &Tuning) -> Panel {
    record_panel(format!("{letter} {} {}", cell.name(), set_name(set)), run, cell, set, tuning)
}

/// Fig. 2: HD cells at 0 and π and the grid cell (0, 0), locally anchored and global.
fn fig2(run: &RunRecord, tuning: &Tuning) -> Vec<Panel> {
    let (hd_0_pi, grid_00) = (Cell::Hd(vec![0.0, PI]), Cell::Grid([0.0, 0.0]));
    vec![
        phase_panel("(A)", run, &hd_0_pi, PhaseSet::Created, tuning),
        phase_panel("(B)", run, &hd_0_pi, PhaseSet::Corrected, tuning),
        phase_panel("(C)", run, &grid_00, PhaseSet::Created, tuning),
        phase_panel("(D)", run, &grid_00, PhaseSet::Corrected, tuning),
    ]
}

/// Fig. 3: HD cells at π/2 and 3π/2 and the grid cell (0, 0) without loop closure (`open`) and closed.
fn fig3(open: &RunRecord, run: &RunRecord, tuning: &Tuning) -> Vec<Panel> {
    let (hd, grid_00) = (Cell::Hd(vec![PI / 2.0, 1.5 * PI]), Cell::Grid([0.0, 0.0]));
    let q = |t: &str, r: &RunRecord, c: &Cell, what: &str| {
        record_panel(format!("{t} {} — {what}", c.name()), r, c, PhaseSet::Corrected, tuning)
    };
    vec![
        q("(A)", open, &hd, "no loop closure"),
        q("(B)", run, &hd, "closed loop"),
        q("(C)", open, &grid_00, "no loop closure"),
        q("(D)", run, &grid_00, "closed loop"),
    ]
}

/// Fig. 4: HD cells at 0, π/2, π, 3π/2 beside grid cells at four phases, all global.
fn fig4(run: &RunRecord, tuning: &Tuning) -> Vec<Panel> {
    let hd_prefs = [0.0, PI / 2.0, PI, 1.5 * PI];
    let grid_prefs = [[0.0, 0.0], [PI / 2.0, PI / 2.0], [1.5 * PI, PI], [2.0 * PI, 1.5 * PI]];
    let mut fig4 = Vec::new();
    for (i, (h, g)) in hd_prefs.iter().zip(grid_prefs).enumerate() {
        fig4.push(phase_panel(LETTERS[2 * i], run, &Cell::Hd(vec![*h]), PhaseSet::Corrected, tuning));
        fig4.push(phase_panel(LETTERS[2 * i + 1], run, &Cell::Grid(g), PhaseSet::Corrected, tuning));
    }
    fig4
}

fn set_name(s: PhaseSet) -> &'static str {
    match s {
        PhaseSet::Created => "— local (at creation)",
        PhaseSet::Corrected => "— global (corrected)",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_core::{Pose2, Stamp};

    #[test]
    fn a_figure_is_a_png_of_the_stated_size() {
        let dir = tempfile::tempdir().unwrap();
        let experiences: Vec<Experience> = (0..200)
            .map(|i| {
                let t = f64::from(i) * 0.05;
                let pose = Pose2::new(t.cos() * 2.0, t.sin() * 1.5, t);
                Experience { id: i, stamp: Stamp(i64::from(i)), pose, created: pose }
            })
            .collect();
        let frame = cogmap_pipeline::NeuralFrame { grid_spacing_m: 0.5, theta_rot_rad: 0.0, lattice: Lattice::Square };
        let phases: Vec<PhaseRecord> = experiences
            .iter()
            .map(|e| {
                let [a, b] = frame.phase_of(e.pose.x, e.pose.y);
                let g = [cogmap_core::angle::wrap_2pi(a), cogmap_core::angle::wrap_2pi(b)];
                PhaseRecord {
                    id: e.id,
                    hd_created: e.pose.theta,
                    grid_created: g,
                    hd_corrected: 0.0,
                    grid_corrected: g,
                    modules: Vec::new(),
                }
            })
            .collect();
        let panels: Vec<Panel> = [PhaseSet::Created, PhaseSet::Corrected, PhaseSet::Created]
            .iter()
            .map(|&s| {
                let m = ModuleRef::default();
                rate_panel("t", &experiences, &phases, None, &Cell::Grid([0.0, 0.0]), s, m, &Tuning::default())
            })
            .collect();
        let layout = Layout { cols: 2, panel_px: (300, 260) };
        let path = dir.path().join("f.png");
        render(&path, "test", &panels, &layout).unwrap();
        let img = image::open(&path).unwrap();
        let expected = figure_size(3, &layout, true);
        assert_eq!((img.width(), img.height()), expected);
        assert_eq!(expected, (2 * 300 + 110, 2 * 260 + 40));
        // The panels are drawn: some red peak and some dark-blue silent dots exist.
        let rgb = img.to_rgb8();
        let count = |c: [u8; 3]| rgb.pixels().filter(|p| p.0 == c).count();
        assert!(count(jet(1.0)) > 0 || count(jet(0.99)) > 0);
        assert!(count(jet(0.0)) > 20);
    }
}
