//! `cogmap`: the command-line front of cogmap. Each subcommand lives in `cmd/<name>.rs`.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cmd;
mod progress;

/// cogmap: brain-inspired SLAM (Zeng, Li & Si) with HD and grid cells, offline and on ROS 1.
#[derive(Debug, Parser)]
#[command(name = "cogmap", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Render a synthetic iRat-like bag (camera, odometry, overhead ground truth).
    Simulate(cmd::simulate::Args),
    /// Run the SLAM pipeline offline on a bag (makes the default synthetic bag if none is given).
    Run(cmd::run::Args),
    /// Evaluate a run directory or a recorded bag: ATE, loop-closure precision, phase coherence.
    Evaluate(cmd::evaluate::Args),
    /// Make the paper's firing-rate figures for a bag (runs what it needs).
    Figures(cmd::figures::Args),
    /// Optimise a pose graph from a g2o file or the last TopologicalMap in a bag.
    Optimize(cmd::optimize::Args),
    /// Print every parameter with its documentation (the YAML of config/irat.yaml).
    Params(cmd::params::Args),
    /// Time the offline pipeline on a bag against the baseline path (full decode, no match thread).
    Bench(cmd::bench::Args),
    /// Inspect and check bags.
    #[command(subcommand)]
    Bag(cmd::bag::Command),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
        Command::Figures(a) => cmd::figures::run(a),
        Command::Optimize(a) => cmd::optimize::run(a),
        Command::Params(a) => cmd::params::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Bag(c) => cmd::bag::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cogmap: error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by `": "`, each cause printed once: many error types already put their
/// source into their own message (`"bag x: {source}"`), so a cause whose text the line so far already holds
/// is left out instead of being printed a second time.
fn error_chain(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    #[derive(Debug, thiserror::Error)]
    #[error("bag b.bag: {source}")]
    struct Outer {
        source: std::io::Error,
    }

    #[test]
    fn each_cause_is_printed_once() {
        let io = std::io::Error::other("disk on fire");
        let e = anyhow::Error::new(Outer { source: io }).context("running");
        assert_eq!(error_chain(&e), "running: bag b.bag: disk on fire");
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_chain(&e), "outer: inner");
    }
}
