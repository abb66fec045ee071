//! `cogmap optimize` (to be written).

/// Arguments of `cogmap optimize`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `cogmap optimize`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("cogmap optimize is not built yet")
}
