//! Activity images of the networks for viewers (pure functions of the state).
//!
//! A bump with weight `w` has peak density `√(w/2π)` (Eq. (1) of Zeng et al. with `σ = 1/√w`); each
//! image scales the stronger bump's peak to 255, so the relative strength of integrator and
//! calibration cell stays visible.
use crate::{Cell, Network};
use std::f64::consts::TAU;

fn grey(x: f64) -> u8 {
    (255.0 * x).round().clamp(0.0, 255.0) as u8
}

/// `2×n` grey values: row 0 the integrator, row 1 the calibration cell, cell `k` at phase `2πk/n`.
pub fn ring_image(net: &Network, n: usize) -> Vec<u8> {
    let peak = net.integrator.w.sqrt().max(net.calibration.w.sqrt());
    let mut out = Vec::with_capacity(2 * n);
    for cell in [&net.integrator, &net.calibration] {
        let amp = cell.w.sqrt() / peak;
        out.extend((0..n).map(|k| grey(amp * cell.firing(TAU * k as f64 / n as f64))));
    }
    out
}

/// `n×n` grey values, row-major: row `j` is `φy = 2πj/n`, column `i` is `φx = 2πi/n`; each value is
/// the larger of the integrator's and the calibration cell's 2-D bump (Eq. (7) of Zeng et al.).
pub fn torus_image(grid: &[Network; 2], n: usize) -> Vec<u8> {
    let cells: [[&Cell; 2]; 2] =
        [[&grid[0].integrator, &grid[1].integrator], [&grid[0].calibration, &grid[1].calibration]];
    let amp = cells.map(|[x, y]| (x.w * y.w).sqrt().sqrt());
    let peak = amp[0].max(amp[1]);
    let mut out = Vec::with_capacity(n * n);
    for j in 0..n {
        let py = TAU * j as f64 / n as f64;
        for i in 0..n {
            let px = TAU * i as f64 / n as f64;
            let v = (0..2).map(|c| amp[c] / peak * cells[c][0].firing(px) * cells[c][1].firing(py)).fold(0.0, f64::max);
            out.push(grey(v));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bumps_peak_at_their_means() {
        let net = Network { integrator: Cell { mu: 1.0, w: 64.0 }, calibration: Cell { mu: 4.0, w: 16.0 } };
        let img = ring_image(&net, 36);
        assert_eq!(img.len(), 72);
        let argmax = |row: &[u8]| row.iter().enumerate().max_by_key(|(_, v)| **v).map(|(i, _)| i);
        assert_eq!(argmax(&img[..36]), Some(6)); // 1.0 rad / (2π/36) = 5.7
        assert_eq!(argmax(&img[36..]), Some(23)); // 4.0 rad → 22.9
        assert!(img[..36].iter().max() > img[36..].iter().max());
        let grid = [net, Network { integrator: Cell { mu: 0.0, w: 64.0 }, calibration: Cell { mu: 3.0, w: 16.0 } }];
        let t = torus_image(&grid, 20);
        assert_eq!(t.len(), 400);
        // integrator bump at (1.0, 0.0) ⇒ column 3 (0.94 rad), row 0: exp(−64·0.058²/2) = 0.90
        assert_eq!(t[3], 229);
        assert_eq!(t.iter().max(), Some(&229));
        assert!(ring_image(&net, 0).is_empty() && torus_image(&grid, 0).is_empty());
    }
}
