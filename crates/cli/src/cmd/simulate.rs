//! `cogmap simulate` (to be written).

/// Arguments of `cogmap simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `cogmap simulate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("cogmap simulate is not built yet")
}
