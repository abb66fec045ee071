//! The house rules of docs/ARCHITECTURE.md, checked on the real dependency graph: the algorithm crates know nothing
//! of ROS, bags or messages; the offline path (the command, the simulator, the bag crate, the runner) never
//! reaches the ROS client stack; every crate the layout promises exists.
//!
//! The graph is read without resolving anything, so no network and no package-cache lock is needed: the
//! workspace members' normal dependencies from `cargo metadata --no-deps --offline` (their manifests only),
//! and every other package's dependencies from `Cargo.lock`. The lock lists the union over all platforms
//! and enabled features, so a closure here can only be larger than the real one: "has no X" is safe to
//! assert. It is computed once for all tests of this file.
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;

type Graph = BTreeMap<String, BTreeSet<String>>;

fn workspace_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().and_then(Path::parent).expect("crates/cli is two below the root")
}

/// `Cargo.lock`: package name → names of its dependencies (versions dropped: a name is one node).
fn lock_graph() -> Graph {
    let path = workspace_root().join("Cargo.lock");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut g = Graph::new();
    let (mut name, mut in_deps) = (String::new(), false);
    for line in text.lines() {
        let line = line.trim();
        if line == "[[package]]" {
            in_deps = false;
        } else if let Some(n) = line.strip_prefix("name = ") {
            name = n.trim_matches('"').to_string();
            g.entry(name.clone()).or_default();
        } else if line == "dependencies = [" {
            in_deps = true;
        } else if in_deps && line == "]" {
            in_deps = false;
        } else if in_deps {
            let dep = line.trim_end_matches(',').trim_matches('"');
            let dep = dep.split_whitespace().next().unwrap_or(dep).to_string();
            g.entry(name.clone()).or_default().insert(dep);
        }
    }
    assert!(g.len() > 50, "{}: only {} packages parsed", path.display(), g.len());
    g
}

/// The dependency graph, normal dependencies only for the workspace members.
fn graph() -> &'static Graph {
    static GRAPH: OnceLock<Graph> = OnceLock::new();
    GRAPH.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let out = Command::new(cargo)
            .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
            .current_dir(workspace_root())
            .output()
            .expect("run cargo metadata");
        assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
        let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
        let mut g = lock_graph();
        for p in meta["packages"].as_array().expect("packages") {
            let name = p["name"].as_str().expect("name").to_string();
            let normal = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().expect("dependency name").to_string())
                .collect();
            g.insert(name, normal);
        }
        g
    })
}

fn closure(root: &str) -> BTreeSet<String> {
    let g = graph();
    assert!(g.contains_key(root), "{root} is missing from the workspace");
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

const ALGORITHM_CRATES: [&str; 7] = [
    "cogmap-core",
    "cogmap-view",
    "cogmap-attractor",
    "cogmap-expmap",
    "cogmap-pipeline",
    "cogmap-eval",
    "cogmap-figures",
];

/// Asserts that none of `crates` depends, directly or transitively, on any of `forbidden`.
fn assert_none_reached(crates: impl IntoIterator<Item = &'static str>, forbidden: &[&str]) {
    for krate in crates {
        let deps = closure(krate);
        for f in forbidden {
            assert!(!deps.contains(*f), "{krate} depends (transitively) on {f}");
        }
    }
}

#[test]
fn algorithm_crates_have_no_ros_below_them() {
    assert_none_reached(
        ALGORITHM_CRATES,
        &["rosrust", "rosbag", "cogmap-msgs", "cogmap-bag", "cogmap-offline", "cogmap-ros"],
    );
}

/// The offline path builds with nothing but Rust: no ROS client library (nor its HTTP/XML-RPC stack) below it.
#[test]
fn offline_path_has_no_ros_client_below_it() {
    assert_none_reached(
        ["cogmap", "cogmap-sim", "cogmap-bag", "cogmap-offline", "cogmap-msgs"].into_iter().chain(ALGORITHM_CRATES),
        &["rosrust", "rosrust_codegen", "ros_message", "xml-rpc", "hyper", "rouille", "cogmap-ros"],
    );
}

#[test]
fn the_bag_runner_is_shared_and_the_closure_sees_ros() {
    // Which crates exist, and what each depends on, is the architecture page's table, checked against
    // every Cargo.toml by `architecture_doc.rs`; here, on the resolved graph:
    let g = graph();
    // The one bag -> pipeline loop is shared: both the command and the nodes' offline reference use it.
    for user in ["cogmap", "cogmap-ros"] {
        assert!(g.get(user).is_some_and(|d| d.contains("cogmap-offline")), "{user} does not use cogmap-offline");
    }
    // The nodes reach ROS, and the closure sees through the lock file: the checks above are not vacuous.
    let ros = closure("cogmap-ros");
    for reached in ["rosrust", "xml-rpc", "hyper", "cogmap-msgs"] {
        assert!(ros.contains(reached), "cogmap-ros does not reach {reached}");
    }
}

/// No plotting below the command (issue #12): only `cogmap-figures` links plotters, and only the `cogmap`
/// command uses it; the nodes and every crate they use do not.
#[test]
fn no_plotting_below_the_command() {
    assert_none_reached(
        ["cogmap-ros", "cogmap-offline", "cogmap-pipeline", "cogmap-eval", "cogmap-sim", "cogmap-bag"],
        &["plotters", "cogmap-figures"],
    );
    assert!(closure("cogmap-figures").contains("plotters"), "the check sees plotters at all");
    assert!(closure("cogmap").contains("cogmap-figures"), "the command draws the figures");
}
