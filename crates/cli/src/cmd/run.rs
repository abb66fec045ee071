//! `cogmap run` (to be written).

/// Arguments of `cogmap run`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `cogmap run`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("cogmap run is not built yet")
}
