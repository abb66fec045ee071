//! One module per subcommand: each has `Args` (clap) and `run(Args) -> anyhow::Result<()>`.
pub mod bag;
pub mod bench;
pub mod evaluate;
pub mod figures;
pub mod optimize;
pub mod params;
pub mod run;
pub mod simulate;
