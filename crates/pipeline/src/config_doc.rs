//! The default configuration as commented YAML, generated from the parameter structs' own documentation
//! (through their JSON schema), so that `config/irat.yaml` has one source: the code.
use crate::SlamParams;
use serde_json::Value;

/// The first lines of the generated file.
const HEADER: &str = "\
# cogmap: every parameter of the SLAM pipeline with its default, the iRat 2011 Australia values.
#
# Generated from the code by `cogmap params` (do not edit by hand: a test fails when this file and the code
# differ; to run with other values, copy it and pass the copy with --config or rosparam load). Read by
# `cogmap run --config`, `cogmap figures` and the ROS nodes. One section per algorithm; a missing key takes
# its default, an unknown key is an error that names it.
";

/// Comment lines are wrapped at this many characters.
const WIDTH: usize = 118;

/// `params` as the commented YAML of [`SlamParams::documented_yaml`].
pub(crate) fn documented_yaml(params: &SlamParams) -> String {
    let schema = schemars::schema_for!(SlamParams);
    let root = schema.as_value();
    let values = serde_json::to_value(params).unwrap_or(Value::Null);
    let mut out = String::from(HEADER);
    for (section, prop) in properties(root, root) {
        out.push('\n');
        out.push_str(&format!("{section}:\n"));
        if let Some(d) = description(prop) {
            comment(&mut out, "  ", &strip_default(&d));
        }
        for (key, field) in properties(resolve(prop, root), root) {
            if let Some(d) = description(field) {
                comment(&mut out, "  ", &d);
            }
            out.push_str(&format!("  {key}: {}\n", scalar(&values[section.as_str()][key.as_str()])));
        }
    }
    out
}

/// The `properties` of an object schema, in declaration order.
fn properties<'a>(schema: &'a Value, root: &'a Value) -> Vec<(String, &'a Value)> {
    resolve(schema, root)
        .get("properties")
        .and_then(Value::as_object)
        .map(|m| m.iter().map(|(k, v)| (k.clone(), v)).collect())
        .unwrap_or_default()
}

/// Follows a `$ref` (directly or inside `allOf`) to its definition.
fn resolve<'a>(schema: &'a Value, root: &'a Value) -> &'a Value {
    let reference = schema
        .get("$ref")
        .or_else(|| schema.get("allOf").and_then(|a| a.get(0)).and_then(|s| s.get("$ref")))
        .and_then(Value::as_str);
    match reference.and_then(|r| r.strip_prefix("#/")) {
        Some(path) => path.split('/').fold(root, |v, part| &v[part]),
        None => schema,
    }
}

/// A schema's description with rustdoc markup removed: `` [`X`](path) `` and `` [`X`] `` become `X`,
/// backticks go, paragraphs stay apart.
fn description(schema: &Value) -> Option<String> {
    let raw = schema.get("description")?.as_str()?;
    // Reference-link definitions (`[`X`]: path`) are rustdoc's, not the reader's.
    let text: String =
        raw.lines().filter(|l| !(l.starts_with("[`") && l.contains("`]: "))).collect::<Vec<_>>().join("\n");
    let mut out = String::new();
    let mut rest = text.as_str();
    while let Some(start) = rest.find("[`") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let Some(end) = after.find("`]") else {
            out.push_str(&rest[start..]);
            rest = "";
            break;
        };
        out.push_str(unqualified(&after[..end]));
        rest = &after[end + 2..];
        if rest.starts_with('(') {
            rest = rest.find(')').map_or("", |close| &rest[close + 1..]);
        }
    }
    out.push_str(rest);
    Some(out.replace('`', ""))
}

/// A Rust path without its crate: `crate::Attractor::x` and `cogmap_core::X` read as `Attractor::x`, `X`.
fn unqualified(path: &str) -> &str {
    let path = path.strip_prefix("crate::").unwrap_or(path);
    match path.split_once("::") {
        Some((krate, rest)) if krate.starts_with("cogmap_") => rest,
        _ => path,
    }
}

/// A section's description without its "(default: …)" tail.
fn strip_default(text: &str) -> String {
    match text.find(" (default:") {
        Some(i) => format!("{}.", text[..i].trim_end_matches('.')),
        None => text.to_string(),
    }
}

/// Appends `text` as `# ` comment lines of at most [`WIDTH`] characters; paragraphs stay paragraphs.
fn comment(out: &mut String, indent: &str, text: &str) {
    for (k, paragraph) in text.split("\n\n").enumerate() {
        if k > 0 {
            out.push_str(&format!("{indent}#\n"));
        }
        let mut line = String::new();
        for word in paragraph.split_whitespace() {
            if !line.is_empty() && indent.len() + 2 + line.len() + 1 + word.len() > WIDTH {
                out.push_str(&format!("{indent}# {line}\n"));
                line.clear();
            }
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(word);
        }
        if !line.is_empty() {
            out.push_str(&format!("{indent}# {line}\n"));
        }
    }
}

/// A value as YAML: plain words bare, everything else in JSON's flow syntax (which YAML reads).
fn scalar(v: &Value) -> String {
    match v {
        Value::String(s) if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => s.clone(),
        Value::Number(n) if n.is_f64() => {
            let text = n.to_string();
            // YAML 1.1 readers want a dot in a float: 1e-6 -> 1.0e-6.
            if text.contains('e') && !text.contains('.') {
                text.replacen('e', ".0e", 1)
            } else {
                text
            }
        }
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptions_lose_rustdoc_markup() {
        let d = |s: &str| description(&serde_json::json!({ "description": s })).unwrap();
        assert_eq!(
            d("see [`Params::openratslam`](crate::Params::openratslam) and [`x`]."),
            "see Params::openratslam and x."
        );
        assert_eq!(d("`a` and `b`"), "a and b");
        assert_eq!(d("see [`crate::Network::accept`] and [`cogmap_core::Gap`]"), "see Network::accept and Gap");
        assert_eq!(d("a [`X`]\n[`X`]: cogmap_core::X"), "a X");
        assert_eq!(strip_default("Local view cells (default: [`x`])."), "Local view cells.");
    }

    #[test]
    fn comments_wrap_and_keep_paragraphs() {
        let mut out = String::new();
        let long = "word ".repeat(40);
        comment(&mut out, "  ", &format!("{long}\n\nsecond"));
        let lines: Vec<&str> = out.lines().collect();
        assert!(lines.iter().all(|l| l.len() <= WIDTH && l.starts_with("  #")), "{out}");
        assert_eq!(lines[lines.len() - 2..], ["  #", "  # second"]);
    }

    #[test]
    fn scalars() {
        assert_eq!(scalar(&serde_json::json!(1e-6)), "1.0e-6");
        assert_eq!(scalar(&serde_json::json!(0.03)), "0.03");
        assert_eq!(scalar(&serde_json::json!("huber_lm")), "huber_lm");
        assert_eq!(scalar(&serde_json::json!([0.5, 0.7])), "[0.5,0.7]");
        assert_eq!(scalar(&serde_json::json!(-1)), "-1");
    }

    #[test]
    fn the_generated_yaml_loads_back_to_the_defaults() {
        let text = documented_yaml(&SlamParams::default());
        let p = SlamParams::from_yaml_str(&text, std::path::Path::new("generated")).expect("generated YAML loads");
        assert_eq!(p, SlamParams::default());
        assert!(text.contains("\nview:\n") && text.contains("\nattractor:\n") && text.contains("\nexpmap:\n"));
        let keys = text.lines().filter(|l| l.starts_with("  ") && !l.trim_start().starts_with('#')).count();
        let commented = text
            .lines()
            .collect::<Vec<_>>()
            .windows(2)
            .filter(|w| {
                w[0].trim_start().starts_with('#') && w[1].starts_with("  ") && !w[1].trim_start().starts_with('#')
            })
            .count();
        assert_eq!(commented, keys, "every key has its documentation above it");
    }
}
