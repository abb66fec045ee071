//! Node parameters from the parameter server into the crates' serde `Params`.
//!
//! A component's parameters are one section of `config/irat.yaml` (`view`, `odometry`, `attractor`, `expmap`),
//! loaded into the node's private namespace by `<rosparam>` in the launch file and read with
//! [`section`]: a missing section gives `Params::default()` (the iRat values), an unknown or
//! mistyped key is an error that names it. XML-RPC values pass through `serde_json::Value`, so an
//! integer written where a float is expected (`rate: 1`) is accepted, as YAML users expect.
use cogmap_pipeline::SlamParams;
use serde::de::DeserializeOwned;

/// A parameter that could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// The name is not a valid ROS graph name.
    #[error("parameter `{key}`: not a valid ROS name")]
    BadName {
        /// The parameter name as given.
        key: String,
    },
    /// The parameter server did not answer.
    #[error("parameter `{key}`: cannot reach the parameter server: {message}")]
    Server {
        /// The parameter name.
        key: String,
        /// rosrust's error.
        message: String,
    },
    /// The value does not deserialize into the expected type.
    #[error("parameter `{key}`: {message}")]
    Invalid {
        /// The parameter name.
        key: String,
        /// What serde said (names the field for a struct).
        message: String,
    },
}

/// A string that YAML 1.2 reads as a float but PyYAML (YAML 1.1, which `rosparam` uses) leaves a
/// string: an exponent without a dot, such as `1e-3` or `5E+2`.
fn yaml11_float(s: &str) -> Option<f64> {
    let t = s.trim();
    let has_exp = t.contains(['e', 'E']) && t.chars().all(|c| c.is_ascii_digit() || "+-.eE".contains(c));
    t.parse::<f64>().ok().filter(|v| has_exp && v.is_finite())
}

/// An XML-RPC value as JSON (base64 becomes an array of bytes, date-times strings). Strings such as
/// `1e-3`, which `rosparam` (PyYAML, YAML 1.1) loads as strings, become numbers.
pub fn xmlrpc_to_json(v: &xml_rpc::Value) -> serde_json::Value {
    use serde_json::Value as J;
    use xml_rpc::Value as X;
    match v {
        X::Int(i) => J::from(*i),
        X::Bool(b) => J::Bool(*b),
        X::String(s) => match yaml11_float(s).and_then(serde_json::Number::from_f64) {
            Some(n) => J::Number(n),
            None => J::String(s.clone()),
        },
        X::DateTime(s) => J::String(s.clone()),
        X::Double(d) => serde_json::Number::from_f64(*d).map_or(J::Null, J::Number),
        X::Base64(b) => J::Array(b.iter().map(|&x| J::from(x)).collect()),
        X::Array(a) => J::Array(a.iter().map(xmlrpc_to_json).collect()),
        X::Struct(m) => J::Object(m.iter().map(|(k, v)| (k.clone(), xmlrpc_to_json(v))).collect()),
    }
}

/// Deserializes the value of parameter `key`.
///
/// # Errors
/// [`ParamError::Invalid`] naming `key` and serde's message (which names a bad or unknown field).
pub fn from_xmlrpc<T: DeserializeOwned>(key: &str, v: &xml_rpc::Value) -> Result<T, ParamError> {
    serde_json::from_value(xmlrpc_to_json(v))
        .map_err(|e| ParamError::Invalid { key: key.into(), message: e.to_string() })
}

/// The raw value of parameter `key`, `None` if it is not set.
///
/// # Errors
/// [`ParamError::BadName`] or [`ParamError::Server`].
pub fn raw(key: &str) -> Result<Option<xml_rpc::Value>, ParamError> {
    let p = rosrust::param(key).ok_or_else(|| ParamError::BadName { key: key.into() })?;
    let server = |e: &dyn std::fmt::Display| ParamError::Server { key: key.into(), message: e.to_string() };
    if !p.exists().map_err(|e| server(&e))? {
        return Ok(None);
    }
    p.get_raw().map(Some).map_err(|e| server(&e))
}

/// Parameter `key` (e.g. `~rate`), or `default` when it is not set.
///
/// # Errors
/// A [`ParamError`] naming `key` when it is set but not a `T`, or the server fails.
pub fn get_or<T: DeserializeOwned>(key: &str, default: T) -> Result<T, ParamError> {
    match raw(key)? {
        None => Ok(default),
        Some(v) => from_xmlrpc(key, &v),
    }
}

/// A component's `Params` from the section `key` (e.g. `~view`); `T::default()` when it is not
/// set, and every key left out of the section keeps its default (the Params types are
/// `#[serde(default)]`).
///
/// # Errors
/// A [`ParamError`] naming `key` and the bad or unknown field.
pub fn section<T: DeserializeOwned + Default>(key: &str) -> Result<T, ParamError> {
    match raw(key)? {
        None => Ok(T::default()),
        Some(v) => from_xmlrpc(key, &v),
    }
}

/// The pipeline's parameters from the node's `~view`, `~odometry`, `~attractor` and `~expmap` sections
/// (the launch files load all of `config/irat.yaml` into every node), checked together as the offline
/// pipeline checks them, so every node sees the same, consistent values.
///
/// # Errors
/// A [`ParamError`] naming the section and field, [`ParamError::Invalid`] with the dotted key that
/// [`SlamParams::validate`] rejected, or naming a key of an earlier version and where it moved
/// ([`cogmap_pipeline::MOVED_KEYS`]).
pub fn slam_params() -> Result<SlamParams, ParamError> {
    let p = SlamParams {
        view: section("~view")?,
        odometry: section("~odometry")?,
        attractor: slam_section("attractor")?,
        expmap: slam_section("expmap")?,
    };
    p.validate().map_err(|(key, message)| ParamError::Invalid { key: format!("~{key}"), message })?;
    Ok(p)
}

/// The section `~<name>` of [`SlamParams`], refusing the keys that moved out of it with a message that
/// says where they went.
fn slam_section<T: DeserializeOwned + Default>(name: &str) -> Result<T, ParamError> {
    let key = format!("~{name}");
    match raw(&key)? {
        None => Ok(T::default()),
        Some(v) => section_from(name, &v),
    }
}

/// [`from_xmlrpc`] for the section `name` of [`SlamParams`]; a key that moved out of it is an error
/// naming it and where it went.
pub fn section_from<T: DeserializeOwned>(name: &str, v: &xml_rpc::Value) -> Result<T, ParamError> {
    if let xml_rpc::Value::Struct(m) = v {
        let mut keys: Vec<&String> = m.keys().collect();
        keys.sort();
        for k in keys {
            if let Some(message) = cogmap_pipeline::moved_key(&format!("{name}.{k}")) {
                return Err(ParamError::Invalid { key: format!("~{name}/{k}"), message });
            }
        }
    }
    from_xmlrpc(&format!("~{name}"), v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;
    use xml_rpc::Value as X;

    #[derive(Debug, PartialEq, serde::Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        threshold: f64,
        count: u32,
        name: String,
    }
    impl Default for P {
        fn default() -> Self {
            P { threshold: 0.03, count: 5, name: "x".into() }
        }
    }

    #[test]
    fn integers_become_floats_and_missing_keys_keep_defaults() {
        let v = X::Struct(HashMap::from([("threshold".to_string(), X::Int(2))]));
        assert_eq!(from_xmlrpc::<P>("~view", &v).unwrap(), P { threshold: 2.0, ..P::default() });
    }

    #[test]
    fn an_unknown_key_is_an_error_that_names_it() {
        let v = X::Struct(HashMap::from([("treshold".to_string(), X::Double(0.1))]));
        let e = from_xmlrpc::<P>("~view", &v).unwrap_err().to_string();
        assert!(e.contains("~view") && e.contains("treshold"), "{e}");
    }

    #[test]
    fn pyyaml_exponent_strings_are_numbers() {
        let v = X::Struct(HashMap::from([("threshold".to_string(), X::String("1e-3".into()))]));
        assert_eq!(from_xmlrpc::<P>("~view", &v).unwrap().threshold, 1e-3);
        let v = X::Struct(HashMap::from([("name".to_string(), X::String("huber_lm".into()))]));
        assert_eq!(from_xmlrpc::<P>("~view", &v).unwrap().name, "huber_lm");
        assert_eq!(yaml11_float("e"), None);
        assert_eq!(yaml11_float("2.5"), None, "plain floats are already doubles");
    }

    #[test]
    fn the_slam_sections_deserialize_from_their_defaults() {
        let p = SlamParams::default();
        let json = serde_json::to_value(&p.attractor).unwrap();
        let back: cogmap_attractor::Params = serde_json::from_value(json).unwrap();
        assert_eq!(back, p.attractor);
    }

    #[test]
    fn an_old_odometry_key_says_where_it_moved() {
        let v = X::Struct(HashMap::from([("max_speed_mps".to_string(), X::Double(1.0))]));
        let e = section_from::<cogmap_expmap::Params>("expmap", &v).unwrap_err().to_string();
        assert_eq!(
            e,
            "parameter `~expmap/max_speed_mps`: this key moved to `odometry.max_speed_mps`: one `odometry` section \
             that the attractor and the experience map both read"
        );
        let v = X::Struct(HashMap::from([("grid_spacing_m".to_string(), X::Double(1.0))]));
        assert_eq!(section_from::<cogmap_attractor::Params>("attractor", &v).unwrap().grid_spacing_m, 1.0);
    }

    #[test]
    fn a_mistyped_value_is_an_error() {
        let v = X::Struct(HashMap::from([("count".to_string(), X::String("five".into()))]));
        let e = from_xmlrpc::<P>("~attractor", &v).unwrap_err().to_string();
        assert!(e.contains("~attractor") && e.contains("five"), "{e}");
        assert!(from_xmlrpc::<f64>("~rate", &X::Bool(true)).is_err());
        assert_eq!(from_xmlrpc::<f64>("~rate", &X::Int(10)).unwrap(), 10.0);
    }
}
