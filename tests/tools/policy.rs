//! The one policy for the cargo tests that need a tool from outside Rust: ROS's `rosbag`, Python's `rosbag`
//! module, Debian's ROS message packages, evo from PyPI (docs/ARCHITECTURE.md, "Testing"). Every such test
//! includes this file with `#[path]` and asks [`available`] before it uses the tool.
//!
//! `tests/run` installs every tool first (`scripts/install-deps`), so there every test runs. Elsewhere a
//! test whose tool is missing **fails** with a message naming the tool, unless the environment variable of
//! the tool's kind is `1` — [`ROS_TOOLS`] (`COGMAP_SKIP_ROS_TOOLS=1`) for ROS's tools and packages, [`PYPI`]
//! (`COGMAP_SKIP_PYPI=1`) for PyPI packages — then it prints `SKIP:` naming the tool and the variable and
//! passes. No test passes silently because a tool is missing.
#![allow(dead_code)]

/// Set to `1` to skip the tests that need a ROS tool or package that is not installed.
pub const ROS_TOOLS: &str = "COGMAP_SKIP_ROS_TOOLS";
/// Set to `1` to skip the tests that need a PyPI package that cannot be installed.
pub const PYPI: &str = "COGMAP_SKIP_PYPI";

/// Whether `skip_var` asks to skip (it is `1`).
pub fn skip_requested(skip_var: &str) -> bool {
    std::env::var(skip_var).is_ok_and(|v| v == "1")
}

/// `true` when `tool` is `present`. When it is not: `false` after a `SKIP:` line if `skip_var` is `1`,
/// else the test fails here with a message naming the tool.
///
/// # Panics
/// When the tool is missing and `skip_var` is not `1`: the test fails.
pub fn available(tool: &str, skip_var: &str, present: bool) -> bool {
    if present {
        return true;
    }
    if skip_requested(skip_var) {
        eprintln!("SKIP: {tool} is missing and {skip_var}=1");
        return false;
    }
    panic!(
        "{tool} is missing: install it (tests/run does, with scripts/install-deps), or set {skip_var}=1 to skip \
         the tests that need it"
    );
}
