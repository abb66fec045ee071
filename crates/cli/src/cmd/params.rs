//! `cogmap params`: every parameter with its documentation, as the YAML that `config/irat.yaml` is.
use anyhow::Context;
use cogmap_pipeline::SlamParams;
use std::path::PathBuf;

/// Arguments of `cogmap params`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Show this configuration's values (checked) instead of the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Prints the documented parameters: `cogmap params > config/irat.yaml` regenerates the shipped file.
pub fn run(args: Args) -> anyhow::Result<()> {
    let params = match &args.config {
        Some(path) => SlamParams::from_yaml_file(path).with_context(|| format!("loading {}", path.display()))?,
        None => SlamParams::default(),
    };
    print!("{}", params.documented_yaml());
    Ok(())
}
