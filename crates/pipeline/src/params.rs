//! [`SlamParams`]: the parameters of the whole pipeline, one section per algorithm crate, as in
//! `config/irat.yaml`.
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Every parameter of cogmap's SLAM pipeline, nested like `config/irat.yaml`:
///
/// ```yaml
/// view:      { vt_match_threshold: 0.03, ... }   # cogmap_view::Params (local view cells)
/// odometry:  { max_speed_mps: 5.0, ... }         # cogmap_core::OdometryParams (read by attractor and map)
/// attractor: { grid_spacing_m: 0.5, ... }        # cogmap_attractor::Params (HD ring, grid torus)
/// expmap:    { backend: huber_lm, ... }          # cogmap_expmap::Params (experience map)
/// ```
///
/// A missing section or key takes its default (the iRat values); an unknown key is an error, and a key
/// of an earlier version that moved ([`MOVED_KEYS`]) is an error that says where it went.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SlamParams {
    /// Local view cells (default: [`cogmap_view::Params::default`]).
    pub view: cogmap_view::Params,
    /// How the attractor network and the experience map both read the odometry (default:
    /// [`cogmap_core::OdometryParams::default`]).
    pub odometry: cogmap_core::OdometryParams,
    /// Bayesian attractor network (default: [`cogmap_attractor::Params::default`]).
    pub attractor: cogmap_attractor::Params,
    /// Experience map (default: [`cogmap_expmap::Params::default`]).
    pub expmap: cogmap_expmap::Params,
}

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The YAML does not parse into [`SlamParams`] (an unknown key, a wrong type, bad syntax).
    #[error("{}: key `{key}`: {message}", path.display())]
    Parse {
        /// The file (`<string>` when parsed from text).
        path: PathBuf,
        /// Dotted path of the offending key, e.g. `attractor.grid_spacing`.
        key: String,
        /// serde's message, with line and column.
        message: String,
    },
    /// A value is out of range, or a key of an earlier version that moved (the reason says where).
    #[error("{}: key `{key}`: {reason}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted path of the key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// Keys of earlier versions that moved: `(old dotted key, new dotted key)`. The attractor and the
/// experience map each had their own copy of these, checked to agree; they now read the one `odometry`
/// section.
pub const MOVED_KEYS: [(&str, &str); 10] = [
    ("attractor.exp_initial_em_deg", "odometry.exp_initial_em_deg"),
    ("attractor.max_odometry_gap_s", "odometry.max_odometry_gap_s"),
    ("attractor.max_speed_mps", "odometry.max_speed_mps"),
    ("attractor.max_yaw_rate_rad_s", "odometry.max_yaw_rate_rad_s"),
    ("attractor.closure_keeps_odometry", "odometry.closure_keeps_odometry"),
    ("expmap.exp_initial_em_deg", "odometry.exp_initial_em_deg"),
    ("expmap.max_odometry_gap_s", "odometry.max_odometry_gap_s"),
    ("expmap.max_speed_mps", "odometry.max_speed_mps"),
    ("expmap.max_yaw_rate_rad_s", "odometry.max_yaw_rate_rad_s"),
    ("expmap.closure_keeps_odometry", "odometry.closure_keeps_odometry"),
];

/// Where the old dotted key `key` (e.g. `attractor.max_speed_mps`) moved, with the message to give:
/// `None` for a key that never moved.
pub fn moved_key(key: &str) -> Option<String> {
    MOVED_KEYS.iter().find(|(old, _)| *old == key).map(|(_, new)| {
        format!("this key moved to `{new}`: one `odometry` section that the attractor and the experience map both read")
    })
}

impl SlamParams {
    /// Reads and checks a YAML configuration file.
    ///
    /// # Errors
    /// [`ConfigError::Io`], [`ConfigError::Parse`] naming the key, or [`ConfigError::Invalid`] from
    /// [`SlamParams::validate`].
    pub fn from_yaml_file(path: &Path) -> Result<SlamParams, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::from_yaml_str(&text, path)
    }

    /// Parses and checks YAML text; `origin` names it in errors.
    ///
    /// # Errors
    /// As [`SlamParams::from_yaml_file`], without `Io`.
    pub fn from_yaml_str(text: &str, origin: &Path) -> Result<SlamParams, ConfigError> {
        let de = serde_yaml_ng::Deserializer::from_str(text);
        let params: SlamParams = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            match moved_key(&key) {
                Some(reason) => ConfigError::Invalid { path: origin.into(), key, reason },
                None => ConfigError::Parse { path: origin.into(), key, message: e.inner().to_string() },
            }
        })?;
        params.validate().map_err(|(key, reason)| ConfigError::Invalid { path: origin.into(), key, reason })?;
        Ok(params)
    }

    /// The parameters as commented YAML: every key with its value, each under its documentation (meaning,
    /// unit, default). `config/irat.yaml` is exactly `SlamParams::default().documented_yaml()` (a test holds
    /// it to that; `cogmap params` prints it).
    pub fn documented_yaml(&self) -> String {
        crate::config_doc::documented_yaml(self)
    }

    /// The parameters as YAML (every key, current values).
    pub fn to_yaml(&self) -> String {
        serde_yaml_ng::to_string(self).unwrap_or_default()
    }

    /// Checks every section's values.
    ///
    /// # Errors
    /// `(dotted key, reason)` of the first problem.
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.view.validate().map_err(|e| match e {
            cogmap_view::ViewError::InvalidParam { key, reason } => (format!("view.{key}"), reason),
            other => ("view".to_string(), other.to_string()),
        })?;
        self.odometry
            .validate()
            .map_err(|e| (format!("odometry.{}", e.key), format!("{} must be {}", e.value, e.bound)))?;
        self.attractor.validate().map_err(|e| match e {
            cogmap_attractor::ParamsError::OutOfRange { key, value, expected } => {
                (format!("attractor.{key}"), format!("{value} must be {expected}"))
            }
            other => ("attractor".to_string(), other.to_string()),
        })?;
        self.expmap.validate().map_err(|e| match e {
            cogmap_expmap::MapError::InvalidParam { key, value, bound } => {
                (format!("expmap.{key}"), format!("{value} must be {bound}"))
            }
            other => ("expmap".to_string(), other.to_string()),
        })?;
        let m = &self.expmap;
        for (key, v) in [
            ("expmap.exp_correction", m.exp_correction),
            ("expmap.weight_xy", m.weight_xy),
            ("expmap.weight_theta", m.weight_theta),
            ("expmap.closure_weight_xy", m.closure_weight_xy),
            ("expmap.closure_sigma_along_m", m.closure_sigma_along_m),
            ("expmap.closure_sigma_across_m", m.closure_sigma_across_m),
            ("expmap.closure_sigma_theta_rad", m.closure_sigma_theta_rad),
            ("expmap.link_sigma_xy_m", m.link_sigma_xy_m),
            ("expmap.link_sigma_theta_rad", m.link_sigma_theta_rad),
            ("expmap.max_solve_seconds", m.max_solve_seconds),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key.into(), format!("{v} must be finite and > 0")));
            }
        }
        if !m.closure_offset_along_m.is_finite() {
            return Err((
                "expmap.closure_offset_along_m".into(),
                format!("{} must be finite", m.closure_offset_along_m),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_key_fails_naming_it() {
        let e = SlamParams::from_yaml_str("attractor:\n  grid_spacing: 0.5\n", Path::new("x.yaml")).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(&e, ConfigError::Parse { key, .. } if key == "attractor.grid_spacing"), "{msg}");
        assert!(msg.contains("x.yaml") && msg.contains("attractor.grid_spacing"), "{msg}");
        let e = SlamParams::from_yaml_str("viewer: {}\n", Path::new("y.yaml")).unwrap_err();
        assert!(e.to_string().contains("viewer"), "{e}");
    }

    #[test]
    fn missing_keys_default_and_bad_values_name_the_key() {
        let p = SlamParams::from_yaml_str("attractor:\n  grid_spacing_m: 1.5\n", Path::new("x")).unwrap();
        assert_eq!(p.attractor.grid_spacing_m, 1.5);
        assert_eq!(p.view, cogmap_view::Params::default());
        let e = SlamParams::from_yaml_str("attractor:\n  grid_spacing_m: -1\n", Path::new("x")).unwrap_err();
        assert!(e.to_string().contains("attractor.grid_spacing_m"), "{e}");
        let e = SlamParams::from_yaml_str("odometry:\n  max_odometry_gap_s: 0\n", Path::new("x")).unwrap_err();
        assert_eq!(e.to_string(), "x: key `odometry.max_odometry_gap_s`: 0 must be finite and > 0");
        let e = SlamParams::from_yaml_str("view:\n  vt_step_match: 0\n", Path::new("x")).unwrap_err();
        assert!(e.to_string().contains("view.vt_step_match"), "{e}");
    }

    #[test]
    fn negative_huber_delta_and_time_budget_are_refused_naming_key_and_bound() {
        let e = SlamParams::from_yaml_str("expmap:\n  huber_delta: -0.05\n", Path::new("r.yaml")).unwrap_err();
        assert_eq!(e.to_string(), "r.yaml: key `expmap.huber_delta`: -0.05 must be finite and ≥ 0 (0 = off)");
        let e = SlamParams::from_yaml_str("expmap:\n  max_solve_seconds: -1\n", Path::new("r.yaml")).unwrap_err();
        assert_eq!(e.to_string(), "r.yaml: key `expmap.max_solve_seconds`: -1 must be finite and > 0");
        let one = "odometry:\n  max_speed_mps: 1.0\n";
        assert_eq!(SlamParams::from_yaml_str(one, Path::new("r.yaml")).unwrap().odometry.max_speed_mps, 1.0);
        let e = SlamParams::from_yaml_str("odometry:\n  max_speed_mps: 0\n", Path::new("r")).unwrap_err();
        assert!(e.to_string().contains("odometry.max_speed_mps"), "{e}");
        assert!(SlamParams::from_yaml_str("expmap:\n  huber_delta: 0\n", Path::new("r")).is_ok(), "0 = least squares");
    }

    /// A configuration of an earlier version, with the odometry keys in the attractor and expmap sections,
    /// fails naming the key and where it moved, never silently.
    #[test]
    fn an_old_odometry_key_fails_saying_where_it_moved() {
        for (old, new) in MOVED_KEYS {
            let (section, key) = old.split_once('.').unwrap();
            let value = if key == "closure_keeps_odometry" { "false" } else { "1.0" };
            let e = SlamParams::from_yaml_str(&format!("{section}:\n  {key}: {value}\n"), Path::new("old.yaml"))
                .unwrap_err()
                .to_string();
            assert_eq!(
                e,
                format!(
                    "old.yaml: key `{old}`: this key moved to `{new}`: one `odometry` section that the attractor \
                     and the experience map both read"
                )
            );
        }
        assert_eq!(moved_key("attractor.grid_spacing_m"), None);
    }

    #[test]
    fn yaml_round_trip() {
        let p = SlamParams::default();
        assert_eq!(SlamParams::from_yaml_str(&p.to_yaml(), Path::new("x")).unwrap(), p);
    }
}

#[cfg(test)]
mod config_files {
    use super::*;

    fn config_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config")
    }

    #[test]
    fn every_config_file_loads() {
        let mut n = 0;
        for entry in std::fs::read_dir(config_dir()).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "yaml") {
                SlamParams::from_yaml_file(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 1, "config/irat.yaml at least");
    }

    /// The calibrations in `config/calibration/` load on top of the defaults and set what they say.
    #[test]
    fn every_calibration_file_loads_over_the_defaults() {
        let dir = config_dir().join("calibration");
        let load = |name: &str| SlamParams::from_yaml_file(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        let ideal = load("ideal.yaml");
        assert_eq!((ideal.expmap.link_sigma_xy_m, ideal.expmap.closure_sigma_across_m), (0.000077, 0.0184));
        assert!(ideal.expmap.closure_revisit_offset);
        assert_eq!(ideal.view, cogmap_view::Params::default());
        let irat = load("irat-distance.yaml");
        assert_eq!(irat.odometry.distance_scale, 1.085);
        assert_eq!(irat.expmap, SlamParams::default().expmap);
        let hard = load("hard.yaml");
        assert_eq!((hard.odometry.distance_scale, hard.expmap.closure_sigma_theta_rad), (1.175, 0.0483));
        assert!(!hard.expmap.closure_revisit_offset);
        let n = std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().is_ok_and(|e| e.path().is_file())).count();
        assert_eq!(n, 3, "a new calibration file: check it here too");
    }

    /// One source for every default (issue #12): the file is the code's documented defaults, to the byte,
    /// so a changed default, key or doc comment fails here until `cogmap params > config/irat.yaml` is run.
    #[test]
    fn irat_yaml_is_generated_from_the_code() {
        let path = config_dir().join("irat.yaml");
        let text = std::fs::read_to_string(&path).unwrap();
        let generated = SlamParams::default().documented_yaml();
        if text != generated {
            let first = text.lines().zip(generated.lines()).position(|(a, b)| a != b);
            let line = first.unwrap_or(text.lines().count().min(generated.lines().count()));
            panic!(
                "config/irat.yaml differs from the code's defaults at line {}: file {:?}, code {:?}; regenerate it: \
                 cargo run --release -p cogmap -- params > config/irat.yaml",
                line + 1,
                text.lines().nth(line),
                generated.lines().nth(line)
            );
        }
    }
}
