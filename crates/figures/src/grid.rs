//! Grid-module figures: every module's firing fields before and after correction (Figs. 2 and 5 of
//! Zeng et al. from one run), and the binned firing-rate maps with their autocorrelograms and
//! gridness (Sargolini et al. 2006).
use super::{rate_panel, render, Cell, FigureError, Layout, ModuleRef, Panel, Tuning};
use cogmap_eval::gridness::{autocorrelogram, gridness, RateMap};
use cogmap_eval::modules::cell_samples;
use cogmap_eval::EvalOptions;
use cogmap_pipeline::{PhaseSet, RunRecord};
use std::path::{Path, PathBuf};

const LETTERS: &str = "ABCDEFGHIJKLMNOPQRSTUVWX";

fn letter(i: usize) -> char {
    LETTERS.chars().nth(i).unwrap_or('?')
}

/// Writes `grid_modules.png` (every module's grid cell (0, 0), creation-time phases above, corrected
/// below) and `grid_autocorr.png` (per module: the binned rate map of cell (0, 0) before and after
/// correction and their autocorrelograms with the gridness score) into `dir`; returns the files
/// written (none without phases or the run's neural frame).
///
/// # Errors
/// The first [`FigureError`].
pub fn write_grid_figures(
    dir: &Path,
    run: &RunRecord,
    options: &EvalOptions,
    tuning: &Tuning,
) -> Result<Vec<PathBuf>, FigureError> {
    let frames = run.module_frames();
    if frames.is_empty() || run.phases.is_empty() {
        return Ok(Vec::new());
    }
    let mut written = Vec::new();
    let cell = Cell::Grid([0.0, 0.0]);
    let name = |k: usize| {
        let f = frames[k];
        format!("module {k}: {:.2} m {}", f.grid_spacing_m, lattice_name(f.lattice))
    };

    let mut fields = Vec::new();
    for set in [PhaseSet::Created, PhaseSet::Corrected] {
        for (k, f) in frames.iter().enumerate() {
            let module = ModuleRef { index: k, lattice: f.lattice };
            let when = if set == PhaseSet::Created { "local (at creation)" } else { "global (corrected)" };
            let title = format!("({}) {}, {when}", letter(fields.len()), name(k));
            fields.push(rate_panel(title, &run.experiences, &run.phases, Some(&run.links), &cell, set, module, tuning));
        }
    }
    let path = dir.join("grid_modules.png");
    let title = "Grid cell (0, 0) of every module of one run: locally anchored vs globally coherent";
    render(&path, title, &fields, &Layout { cols: frames.len(), panel_px: (480, 420) })?;
    written.push(path);

    let mut panels = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        for set in [PhaseSet::Created, PhaseSet::Corrected] {
            let when = if set == PhaseSet::Created { "created" } else { "corrected" };
            let samples = cell_samples(run, k, f.lattice, [0.0, 0.0], set, options.cell_sigma_rad);
            let Some(map) = RateMap::bin(&samples, &options.rate_map) else { continue };
            let peak = map.v.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
            let rates = map.points().into_iter().map(|(p, v)| (p, if peak > 0.0 { v / peak } else { 0.0 })).collect();
            let bin_m = Some(map.bin_m);
            let title = format!("({}) {}, rate map ({when})", letter(panels.len()), name(k));
            panels.push(Panel { title, rates, lines: Vec::new(), bin_m });
            let ac = autocorrelogram(&map, 20);
            let g = gridness(&ac, f.lattice);
            let reach = 1.6 * f.grid_spacing_m;
            let rates = ac
                .points()
                .into_iter()
                .filter(|(p, _)| p[0].hypot(p[1]) <= reach)
                .map(|(p, v)| (p, (v + 1.0) / 2.0))
                .collect();
            let score = g.map_or("-".to_string(), |g| format!("{:.2}", g.score));
            let title = format!("({}) autocorrelogram ({when}), gridness {score}", letter(panels.len()));
            panels.push(Panel { title, rates, lines: Vec::new(), bin_m });
        }
    }
    let path = dir.join("grid_autocorr.png");
    let title = "Grid cell (0, 0): binned rate maps and spatial autocorrelograms (colour (r + 1)/2), per module";
    render(&path, title, &panels, &Layout { cols: 4, panel_px: (420, 380) })?;
    written.push(path);
    Ok(written)
}

fn lattice_name(l: cogmap_attractor::Lattice) -> &'static str {
    match l {
        cogmap_attractor::Lattice::Square => "square",
        cogmap_attractor::Lattice::Hexagonal => "hexagonal",
    }
}
