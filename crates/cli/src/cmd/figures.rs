//! `cogmap figures` (to be written).

/// Arguments of `cogmap figures`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `cogmap figures`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("cogmap figures is not built yet")
}
