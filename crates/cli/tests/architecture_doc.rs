//! `docs/ARCHITECTURE.md`'s crate table says what every crate depends on; this test holds it to the
//! `Cargo.toml` files, so the page cannot drift from the code (issue #12). It reads the files directly:
//! no `cargo metadata`, no network, nothing shared with another test.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `crate name → (dir, direct cogmap dependencies)` from the table between the `crate-graph` markers.
fn documented() -> BTreeMap<String, (String, BTreeSet<String>)> {
    let text = std::fs::read_to_string(repo().join("docs/ARCHITECTURE.md")).expect("docs/ARCHITECTURE.md");
    let begin = text.find("<!-- crate-graph: begin -->").expect("crate-graph begin marker");
    let end = text.find("<!-- crate-graph: end -->").expect("crate-graph end marker");
    let tick = |s: &str| s.trim().trim_matches('`').to_string();
    text[begin..end]
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').collect();
            let deps = cells[3].split(',').map(tick).filter(|d| d.starts_with("cogmap")).collect();
            (tick(cells[1]), (tick(cells[2]), deps))
        })
        .collect()
}

/// The same from `crates/*/Cargo.toml`: the package name and the `cogmap*` keys of `[dependencies]`.
fn actual() -> BTreeMap<String, (String, BTreeSet<String>)> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(repo().join("crates")).expect("crates/") {
        let dir = entry.expect("dir entry").path();
        let Ok(toml) = std::fs::read_to_string(dir.join("Cargo.toml")) else { continue };
        let (mut name, mut deps, mut section) = (String::new(), BTreeSet::new(), String::new());
        for line in toml.lines().map(str::trim) {
            if line.starts_with('[') {
                section = line.to_string();
            } else if section == "[package]" && line.starts_with("name") {
                name = line.split('"').nth(1).unwrap_or_default().to_string();
            } else if section == "[dependencies]" && line.starts_with("cogmap") {
                let key = line.split(['.', ' ', '=']).next().unwrap_or_default();
                deps.insert(key.to_string());
            }
        }
        let dir_name = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        out.insert(name, (dir_name, deps));
    }
    out
}

#[test]
fn the_architecture_page_lists_every_crate_with_its_dependencies() {
    let (doc, real) = (documented(), actual());
    let doc_names: BTreeSet<_> = doc.keys().collect();
    let real_names: BTreeSet<_> = real.keys().collect();
    assert_eq!(doc_names, real_names, "crates in docs/ARCHITECTURE.md vs crates/*/Cargo.toml");
    for (name, (dir, deps)) in &real {
        let (doc_dir, doc_deps) = &doc[name];
        assert_eq!(doc_dir, dir, "{name}: directory");
        assert_eq!(
            doc_deps, deps,
            "{name}: direct cogmap dependencies (docs/ARCHITECTURE.md vs crates/{dir}/Cargo.toml)"
        );
    }
    assert!(real.len() >= 13, "the workspace has at least 13 crates, found {}", real.len());
}
