//! `cogmap evaluate` (to be written).

/// Arguments of `cogmap evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `cogmap evaluate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("cogmap evaluate is not built yet")
}
