//! The house rule of DESIGN.md §1, checked on the real dependency graph: the algorithm crates know nothing
//! of ROS, bags or messages, and every crate the layout promises exists.
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

fn metadata() -> Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--offline"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run cargo metadata");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON")
}

/// Package name → names of its normal (non-dev, non-build) dependencies, resolved.
fn graph(meta: &Value) -> BTreeMap<String, BTreeSet<String>> {
    let names: BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| (p["id"].as_str().expect("id"), p["name"].as_str().expect("name")))
        .collect();
    let mut g = BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().expect("resolve.nodes") {
        let name = names[node["id"].as_str().expect("id")].to_string();
        let deps = node["deps"]
            .as_array()
            .expect("deps")
            .iter()
            .filter(|d| d["dep_kinds"].as_array().is_some_and(|k| k.iter().any(|k| k["kind"].is_null())))
            .map(|d| names[d["pkg"].as_str().expect("pkg")].to_string())
            .collect();
        g.insert(name, deps);
    }
    g
}

fn closure(g: &BTreeMap<String, BTreeSet<String>>, root: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![root.to_string()];
    while let Some(n) = stack.pop() {
        for d in g.get(&n).into_iter().flatten() {
            if seen.insert(d.clone()) {
                stack.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn algorithm_crates_have_no_ros_below_them() {
    let g = graph(&metadata());
    for core in ["cogmap-core", "cogmap-view", "cogmap-attractor", "cogmap-expmap", "cogmap-slam"] {
        assert!(g.contains_key(core), "{core} is missing from the workspace");
        let deps = closure(&g, core);
        for forbidden in ["rosrust", "rosbag", "cogmap-msgs", "cogmap-bag", "cogmap-io", "cogmap-ros"] {
            assert!(!deps.contains(forbidden), "{core} depends (transitively) on {forbidden}");
        }
    }
}

#[test]
fn layout_has_every_crate_of_the_design() {
    let g = graph(&metadata());
    for c in [
        "cogmap-bag",
        "cogmap-msgs",
        "cogmap-sim",
        "cogmap-view",
        "cogmap-attractor",
        "cogmap-expmap",
        "cogmap-slam",
        "cogmap-io",
        "cogmap-ros",
        "cogmap",
    ] {
        assert!(g.contains_key(c), "crate {c} missing");
    }
    // The one bag -> pipeline loop is shared: both the command and the nodes' offline reference use it.
    for user in ["cogmap", "cogmap-ros"] {
        assert!(g.get(user).is_some_and(|d| d.contains("cogmap-io")), "{user} does not use cogmap-io");
    }
    // The nodes reach ROS; the check above is not vacuous.
    assert!(closure(&g, "cogmap-msgs").contains("rosrust"));
}
