//! `cogmap bag …` (to be written).

/// `cogmap bag` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {}

/// Runs a `cogmap bag` subcommand.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {}
}
