//! Phase correction after a map optimisation (Zeng et al., §2.3, the paper's last two equations).
use crate::{GridModule, Phases};
use cogmap_core::angle::wrap_2pi;
use cogmap_core::CorrectionEntry;
use serde::{Deserialize, Serialize};

/// What [`crate::Attractor::apply_correction`] did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CorrectionReport {
    /// Experiences whose phases were rewritten.
    pub applied: usize,
    /// Entries whose id is not an experience of this attractor (ignored).
    pub unknown_ids: usize,
    /// Entries with a NaN or infinite pose (ignored).
    pub non_finite: usize,
    /// How far the network's current state was shifted (all zero when the current experience did
    /// not move or [`crate::Params::recalibrate_on_correction`] is off).
    pub network_shift: Phases,
}

/// The phase offset of one experience, from the HD and grid correction equations (Eqs. (10) and (11)
/// of Zeng et al.):
/// ```text
/// Δθ = mod(θ_opt − θ_org, 2π)
/// Δφ = mod(v_scale·R(θ_rot)·(p_opt − p_org), 2π)      (per axis)
/// ```
/// with `v_scale`, `θ_rot` and the lattice of `module` (on the hexagonal lattice `Δφ` is the phase
/// coordinates `B⁻¹·…` of the same displacement, [`crate::Lattice::to_phase`]).
/// so that `θ_n = θ'_n + Δθ` and `φ_n = φ'_n + Δφ`. The rotation acts on the pose change, which is what
/// path integration (`Δφ = v_scale·R(θ_rot)·Δp`) implies; the paper's print puts `R` on `φ'_n`, which
/// would rotate a phase that is not a vector. `None` if the entry has a non-finite value.
pub fn phase_offset(entry: &CorrectionEntry, module: &GridModule) -> Option<Phases> {
    let (org, opt) = (entry.created, entry.optimised);
    let dx = opt.x - org.x;
    let dy = opt.y - org.y;
    let dth = opt.theta - org.theta;
    let offset = Phases { hd: wrap_2pi(dth), grid: module.lattice.wrap(module.phase_of(dx, dy)) };
    let finite = dth.is_finite() && dx.is_finite() && dy.is_finite();
    finite.then_some(offset)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Lattice, ModuleSpec};
    use cogmap_core::Pose2;
    use std::f64::consts::{FRAC_PI_2, PI, TAU};

    fn entry(created: Pose2, optimised: Pose2) -> CorrectionEntry {
        CorrectionEntry { id: 0, created, optimised }
    }

    fn module(lattice: Lattice, theta_rot_rad: f64) -> GridModule {
        GridModule::new(lattice, ModuleSpec { spacing_m: 0.5, theta_rot_rad }, [0.0; 2], 100.0, 1e-3)
    }

    #[test]
    fn hand_computed_offsets() {
        // λ = 0.5 m ⇒ v_scale = 4π; a move of (0.1, −0.05) m, no rotation: (0.4π, −0.2π) ⇒ (0.4π, 1.8π)
        let e = entry(Pose2::new(1.0, 2.0, 3.0), Pose2::new(1.1, 1.95, 2.5));
        let o = phase_offset(&e, &module(Lattice::Square, 0.0)).unwrap();
        assert!((o.grid[0] - 0.4 * PI).abs() < 1e-9, "{o:?}");
        assert!((o.grid[1] - 1.8 * PI).abs() < 1e-9, "{o:?}");
        assert!((o.hd - (TAU - 0.5)).abs() < 1e-12);
        // θ_rot = 90°: the map's +x is the neural +y
        let o = phase_offset(&entry(Pose2::default(), Pose2::new(0.1, 0.0, 0.0)), &module(Lattice::Square, FRAC_PI_2))
            .unwrap();
        assert!(o.grid[0].abs() < 1e-9 || (TAU - o.grid[0]) < 1e-9, "{o:?}");
        assert!((o.grid[1] - 0.4 * PI).abs() < 1e-9);
        // across the wrap: −0.6 m = −1.2 spacings ⇒ −2.4π ≡ 1.6π
        let o =
            phase_offset(&entry(Pose2::default(), Pose2::new(-0.6, 0.0, 0.0)), &module(Lattice::Square, 0.0)).unwrap();
        assert!((o.grid[0] - 1.6 * PI).abs() < 1e-9, "{o:?}");
        // hexagonal: a move of λ·(½, √3/2) is one turn of φy, no offset; (0.1, 0) m moves φx by 0.4π only
        let hex = module(Lattice::Hexagonal, 0.0);
        let o = phase_offset(&entry(Pose2::default(), Pose2::new(0.25, 0.5 * 0.75f64.sqrt(), 0.0)), &hex).unwrap();
        assert!(Lattice::Hexagonal.distance(o.grid, [0.0, 0.0]) < 1e-9, "{o:?}");
        let o = phase_offset(&entry(Pose2::default(), Pose2::new(0.1, 0.0, 0.0)), &hex).unwrap();
        assert!((o.grid[0] - 0.4 * PI).abs() < 1e-9 && o.grid[1].abs() < 1e-9, "{o:?}");
        assert!(phase_offset(&entry(Pose2::default(), Pose2::new(f64::NAN, 0.0, 0.0)), &module(Lattice::Square, 0.0))
            .is_none());
    }
}
