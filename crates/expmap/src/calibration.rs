//! The odometry's yaw-rate bias, estimated from the optimised map.
//!
//! A constant error `b` in the measured yaw rate turns every link's heading change by `b·Δt`. Over a
//! loop of `N` links that is `N` times one link's error, not `√N` times as for independent noise, so no
//! single link information fits short and long loops alike. Loop closures make it observable: after an
//! optimisation (Eq. (8) of Zeng et al.) the closures have pulled the odometry links' heading changes
//! towards the truth, and the least-squares slope of their heading residuals over their durations is
//! the bias,
//! ```text
//! r_k = wrap(θ_to − θ_from − facing_k)       (Eq. (9)'s heading term, with the raw measurement)
//! b   = Σ r_k·Δt_k / Σ Δt_k²                 over the odometry (CREATE_NODE) links
//! ```
//! Every link is then used with its heading change `facing + b·Δt` and its direction of travel
//! `heading + b·Δt/2` (the arc turns by half its rotation on the way). The links themselves keep the
//! raw measurement; `b` is a function of the links and the poses, so a reloaded map finds the same.
use crate::map::{Experience, Link};
use cogmap_core::{angle, Pose2};

/// The smallest change of the estimate that re-makes every constraint, rad/s: 1e-4 rad/s turns a 100 s
/// loop by 0.01 rad, a fifth of a loop closure's heading σ; smaller changes wait, so that the solver's
/// warm start is not spent on them.
pub const BIAS_STEP: f64 = 1e-4;

/// The least-squares yaw-rate bias `b` (rad/s) of the odometry links at the poses of `experiences`;
/// `None` without an odometry link of positive duration.
pub fn yaw_rate_bias(links: &[Link], experiences: &[Experience]) -> Option<f64> {
    let (mut rt, mut tt) = (0.0, 0.0);
    for l in links.iter().filter(|l| !l.loop_closure && l.delta_time_s > 0.0) {
        let (Some(a), Some(b)) = (experiences.get(l.from as usize), experiences.get(l.to as usize)) else {
            continue;
        };
        let r = angle::wrap_pi(b.pose.theta - a.pose.theta - l.facing_rad);
        rt += r * l.delta_time_s;
        tt += l.delta_time_s * l.delta_time_s;
    }
    (tt > 0.0 && rt.is_finite()).then(|| rt / tt)
}

/// `link` as a pose-graph constraint with the yaw-rate bias `bias` (rad/s) taken out of it.
pub fn calibrated_delta(link: &Link, bias: f64) -> Pose2 {
    let turn = bias * link.delta_time_s;
    Link { heading_rad: link.heading_rad + 0.5 * turn, facing_rad: link.facing_rad + turn, ..*link }.delta()
}

#[cfg(test)]
mod tests {
    use super::*;

    use cogmap_core::Stamp;

    fn experience(theta: f64) -> Experience {
        let pose = Pose2::new(0.0, 0.0, theta);
        Experience { id: 0, pose, created: pose, stamp: Stamp(0) }
    }

    fn link(from: u32, facing_rad: f64, delta_time_s: f64, loop_closure: bool) -> Link {
        let information = [[0.0; 3]; 3];
        Link {
            from,
            to: from + 1,
            d: 0.1,
            heading_rad: 0.0,
            facing_rad,
            delta_time_s,
            loop_closure,
            information,
            rejected: false,
        }
    }

    #[test]
    fn the_bias_is_the_slope_of_the_heading_residuals_over_time() {
        // true heading changes 0.01·Δt more than measured; Δt 0.1 and 0.3 s
        let truth = [0.0, 0.2 + 0.001, 0.2 + 0.001 + 0.1 + 0.003];
        let exps: Vec<Experience> = truth.iter().map(|&t| experience(t)).collect();
        let links = [link(0, 0.2, 0.1, false), link(1, 0.1, 0.3, false)];
        let b = yaw_rate_bias(&links, &exps).unwrap();
        assert!((b - 0.01).abs() < 1e-12, "{b}");
        // loop closures do not count, links without duration give nothing
        let closure = Link { to: 0, ..link(2, 1.0, 5.0, true) };
        assert!((yaw_rate_bias(&[links[0], links[1], closure], &exps).unwrap() - 0.01).abs() < 1e-12);
        assert_eq!(yaw_rate_bias(&[link(0, 0.2, 0.0, false)], &exps), None);
    }

    #[test]
    fn a_calibrated_link_turns_by_the_bias_and_travels_along_the_mean_heading() {
        let l = Link { heading_rad: 0.1, facing_rad: 0.2, ..link(0, 0.2, 2.0, false) };
        let d = calibrated_delta(&l, 0.05);
        assert!((d.theta - 0.3).abs() < 1e-12);
        assert!((d.y.atan2(d.x) - 0.15).abs() < 1e-12);
        assert!((d.x.hypot(d.y) - 0.1).abs() < 1e-12);
        assert_eq!(calibrated_delta(&l, 0.0), l.delta());
    }
}
