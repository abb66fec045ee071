//! Phases, experiences and the views' links to the network.
use cogmap_core::angle::{signed_delta, wrap_2pi};
use cogmap_core::Stamp;
use serde::{Deserialize, Serialize};

/// A point of the network's state space: HD phase on the ring and grid phase on the torus.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Phases {
    /// HD phase `θ`, rad in `[0, 2π)`.
    pub hd: f64,
    /// Grid phase `(φx, φy)`, rad, each in `[0, 2π)`.
    pub grid: [f64; 2],
}

impl Phases {
    /// `self + offset` on every axis, wrapped into `[0, 2π)`.
    pub fn shifted(&self, offset: &Phases) -> Phases {
        Phases {
            hd: wrap_2pi(self.hd + offset.hd),
            grid: [wrap_2pi(self.grid[0] + offset.grid[0]), wrap_2pi(self.grid[1] + offset.grid[1])],
        }
    }

    /// The wrapped difference `to − self` on every axis, each in `(−π, π]`.
    pub fn delta_to(&self, to: &Phases) -> Phases {
        Phases {
            hd: signed_delta(self.hd, to.hd),
            grid: [signed_delta(self.grid[0], to.grid[0]), signed_delta(self.grid[1], to.grid[1])],
        }
    }
}

/// An experience of the attractor: the network's phases and the view when it was created.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Experience {
    /// Experience id, 0, 1, 2, … in creation order (the experience map's ids).
    pub id: u32,
    /// The view template that was current at creation.
    pub template_id: u32,
    /// Stamp of the view template message that created it.
    pub stamp: Stamp,
    /// Phases at creation: the "locally anchored" phases `θ'_n`, `φ'_n` of Zeng et al. §2.3.
    pub created: Phases,
    /// Phases after the latest correction: the "globally coherent" phases `θ_n`, `φ_n` (equal to
    /// `created` before any correction).
    pub corrected: Phases,
}

/// What a view template (local view cell) is linked to in the network, OpenRatSLAM's
/// `PosecellVisualTemplate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TemplateLink {
    /// View template id.
    pub template_id: u32,
    /// The experience created when the view was first seen (its phases follow that experience's
    /// correction).
    pub experience_id: Option<u32>,
    /// Phases when the view was first seen.
    pub created: Phases,
    /// Phases it injects: `created` plus the correction of `experience_id`.
    pub corrected: Phases,
    /// OpenRatSLAM's `decay` of the view (see [`crate::Params::vt_active_decay`]).
    pub decay: f64,
    /// Every experience created while this view was current (OpenRatSLAM's `exps`).
    pub experiences: Vec<u32>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn serde_round_trip() {
        let e = Experience {
            id: 3,
            template_id: 7,
            stamp: Stamp(1_322_458_898_000_000_000),
            created: Phases { hd: 1.0, grid: [2.0, 3.0] },
            corrected: Phases { hd: 1.5, grid: [2.5, 0.5] },
        };
        let json = serde_json::to_string(&e).unwrap();
        assert!(json.contains("\"corrected\":{\"hd\":1.5,\"grid\":[2.5,0.5]}"), "{json}");
        assert_eq!(serde_json::from_str::<Experience>(&json).unwrap(), e);
    }

    #[test]
    fn shift_and_delta_wrap() {
        let a = Phases { hd: TAU - 0.1, grid: [0.1, 3.0] };
        let b = a.shifted(&Phases { hd: 0.3, grid: [-0.3, 0.5] });
        assert!((b.hd - 0.2).abs() < 1e-12);
        assert!((b.grid[0] - (TAU - 0.2)).abs() < 1e-12);
        assert!((b.grid[1] - 3.5).abs() < 1e-12);
        let d = a.delta_to(&b);
        assert!((d.hd - 0.3).abs() < 1e-12 && (d.grid[0] + 0.3).abs() < 1e-12 && (d.grid[1] - 0.5).abs() < 1e-12);
    }
}
