//! The robot's own parameters, measured by an evaluation against ground truth: the odometry's distance
//! scale and the σ of the map's noise model (README, "Calibrating the noise model and the distance to the
//! robot"), as a parameter file to load over the defaults.
use crate::{Evaluation, LinkErrors, RevisitComponents};

/// What an [`Evaluation`] measured of the robot, in the units of the parameters it sets; a value the
/// evaluation could not measure is `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Calibration {
    /// `odometry.distance_scale`: the value the run used times the Sim(2) scale of its optimised map
    /// against ground truth (`None` outside the parameter's `[0.5, 2]`).
    pub distance_scale: Option<f64>,
    /// `expmap.link_sigma_xy_m`: the RMS of the odometry links' along- and across-track σ.
    pub link_sigma_xy_m: Option<f64>,
    /// `expmap.link_sigma_theta_rad`: the odometry links' heading σ.
    pub link_sigma_theta_rad: Option<f64>,
    /// `expmap.closure_sigma_{along_m, across_m, theta_rad}`: the loop-closure links' σ.
    pub closure_sigma: Option<[f64; 3]>,
    /// `expmap.closure_revisit_sigma_{along_m, across_m, theta_rad}`: the revisits' common σ_c, each held
    /// below the closures' σ on its axis (the most the parameter may be).
    pub closure_revisit_sigma: Option<[f64; 3]>,
}

/// The largest fraction of a closure's σ a revisit's σ_c is written as.
const REVISIT_SHARE_MAX: f64 = 0.99;

impl Calibration {
    /// The calibration `e` measured; `distance_scale` is the `odometry.distance_scale` the run used.
    pub fn of(e: &Evaluation, distance_scale: f64) -> Calibration {
        let l = &e.loop_closures;
        let sim2_scale = e.ate.as_ref().map(|a| a.sim2.transform.scale);
        Calibration::from_parts(sim2_scale, distance_scale, &l.odometry_links, &l.links, &l.revisit_components)
    }

    /// From the map's Sim(2) scale against ground truth, the run's distance scale, the odometry and the
    /// loop-closure links' errors, and the revisits' variance components.
    fn from_parts(
        sim2_scale: Option<f64>,
        distance_scale: f64,
        odometry: &LinkErrors,
        closures: &LinkErrors,
        revisits: &RevisitComponents,
    ) -> Calibration {
        let positive = |v: f64| Some(v).filter(|v| v.is_finite() && *v > 0.0);
        let odometry = Some(odometry).filter(|o| o.n >= 2);
        let closure_sigma = Some(closures)
            .filter(|c| c.n >= 2)
            .map(|c| [c.along_m.sd, c.across_m.sd, c.heading_rad.sd])
            .filter(|s| s.iter().all(|v| positive(*v).is_some()));
        let closure_revisit_sigma = closure_sigma
            .filter(|_| revisits.revisits >= 2)
            .map(|sigma| std::array::from_fn(|axis| revisits.common[axis].clamp(0.0, REVISIT_SHARE_MAX * sigma[axis])));
        Calibration {
            distance_scale: sim2_scale.map(|s| distance_scale * s).filter(|s| (0.5..=2.0).contains(s)),
            link_sigma_xy_m: odometry.and_then(|o| positive(o.along_m.sd.hypot(o.across_m.sd) / 2f64.sqrt())),
            link_sigma_theta_rad: odometry.and_then(|o| positive(o.heading_rad.sd)),
            closure_sigma,
            closure_revisit_sigma,
        }
    }

    /// A parameter file setting every measured value (sections `odometry` and `expmap`), with comments
    /// saying what each comes from; empty sections are left out.
    pub fn to_yaml(&self) -> String {
        let mut lines = vec![
            "# Measured by cogmap evaluate against ground truth: load it over the defaults".to_string(),
            "# (cogmap run BAG --config FILE, or roslaunch ... calibration:=FILE).".to_string(),
        ];
        if let Some(s) = self.distance_scale {
            lines.push("odometry:".into());
            lines.push("  # the run's distance scale times its map's Sim(2) scale".into());
            lines.push(format!("  distance_scale: {s:.4}"));
        }
        let mut expmap = Vec::new();
        if let Some(s) = self.link_sigma_xy_m {
            expmap.push("  # odometry links: RMS of the along- and across-track σ".to_string());
            expmap.push(format!("  link_sigma_xy_m: {}", sig(s)));
        }
        if let Some(s) = self.link_sigma_theta_rad {
            expmap.push(format!("  link_sigma_theta_rad: {}", sig(s)));
        }
        if let Some([a, c, t]) = self.closure_sigma {
            expmap.push("  # loop-closure links' σ".into());
            expmap.push(format!("  closure_sigma_along_m: {}", sig(a)));
            expmap.push(format!("  closure_sigma_across_m: {}", sig(c)));
            expmap.push(format!("  closure_sigma_theta_rad: {}", sig(t)));
        }
        if let Some([a, c, t]) = self.closure_revisit_sigma {
            expmap.push("  # the revisits' common σ_c, used with closure_revisit_offset: true".into());
            expmap.push(format!("  closure_revisit_sigma_along_m: {}", sig(a)));
            expmap.push(format!("  closure_revisit_sigma_across_m: {}", sig(c)));
            expmap.push(format!("  closure_revisit_sigma_theta_rad: {}", sig(t)));
        }
        if !expmap.is_empty() {
            lines.push("expmap:".into());
            lines.extend(expmap);
        }
        lines.iter().map(|l| format!("{l}\n")).collect()
    }
}

/// `v` to three significant digits, without an exponent (`0.0000770`); `0` as `0`.
fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MeanSd;

    fn errors(n: usize, sd: [f64; 3]) -> LinkErrors {
        let axis = |sd| MeanSd { mean: 0.0, sd };
        LinkErrors { n, along_m: axis(sd[0]), across_m: axis(sd[1]), heading_rad: axis(sd[2]), ..LinkErrors::default() }
    }

    #[test]
    fn what_an_evaluation_measured_becomes_the_parameters() {
        let odometry = errors(1500, [0.0029, 0.0010, 0.008]);
        let closures = errors(140, [0.0153, 0.0184, 0.039]);
        let revisits =
            RevisitComponents { revisits: 21, closures: 138, common: [0.0071, 0.0189, 0.0158], own: [0.0; 3] };
        let c = Calibration::from_parts(Some(1.086), 1.0, &odometry, &closures, &revisits);
        assert_eq!(c.distance_scale, Some(1.086));
        // RMS of 2.9 and 1.0 mm
        assert!((c.link_sigma_xy_m.unwrap() - 0.002169).abs() < 1e-6, "{c:?}");
        assert_eq!(c.link_sigma_theta_rad, Some(0.008));
        assert_eq!(c.closure_sigma, Some([0.0153, 0.0184, 0.039]));
        // σ_c across measured above the closures' σ is held at 0.99 of it
        let [along, across, theta] = c.closure_revisit_sigma.unwrap();
        assert_eq!((along, theta), (0.0071, 0.0158));
        assert!((across - 0.99 * 0.0184).abs() < 1e-12);
        let yaml = c.to_yaml();
        assert!(yaml.contains("distance_scale: 1.0860\n") && yaml.contains("closure_revisit_sigma_across_m: 0.0182\n"));
        // a run already calibrated: the scales multiply; one out of the parameter's range is left out
        let again = Calibration::from_parts(Some(1.001), 1.085, &odometry, &closures, &revisits);
        assert!((again.distance_scale.unwrap() - 1.086085).abs() < 1e-9);
        assert_eq!(Calibration::from_parts(Some(2.5), 1.0, &odometry, &closures, &revisits).distance_scale, None);
        // nothing measured: no keys
        let none = Calibration::from_parts(None, 1.0, &errors(1, [0.0; 3]), &errors(0, [0.0; 3]), &revisits);
        assert_eq!(none, Calibration::default());
        assert!(!none.to_yaml().contains("odometry:") && !none.to_yaml().contains("expmap:"));
    }

    #[test]
    fn three_significant_digits_without_an_exponent() {
        assert_eq!(sig(0.000077123), "0.0000771");
        assert_eq!(sig(0.0184), "0.0184");
        assert_eq!(sig(0.99 * 0.0184), "0.0182");
        assert_eq!(sig(1.0856), "1.09");
        assert_eq!(sig(0.0), "0");
    }
}
