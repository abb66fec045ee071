//! `cogmap bag info BAG` and `cogmap bag check BAG`: thin front of `cogmap_bag`'s info and check.
use anyhow::{bail, Context};
use cogmap_bag::check::{check_path, CheckParams};
use cogmap_bag::BagReader;
use std::path::PathBuf;

/// `cogmap bag` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Summarise a bag like `rosbag info`: duration, start/end, size, compression, per-topic count, type, rate.
    Info {
        /// The bag file.
        bag: PathBuf,
    },
    /// Check a bag (like cartographer's rosbag_validate): per topic, header-stamp order, gaps longer than
    /// `--gap-factor` × the median period, rate, bag time vs header stamp. Exits non-zero on errors.
    Check {
        /// The bag file.
        bag: PathBuf,
        /// Report gaps longer than this multiple of a topic's median period.
        #[arg(long, default_value_t = 3.0)]
        gap_factor: f64,
        /// Warn when |bag time − header stamp| exceeds this many seconds.
        #[arg(long, default_value_t = 0.5)]
        max_offset: f64,
    },
}

/// Runs a `cogmap bag` subcommand.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Info { bag } => {
            let reader = BagReader::open(&bag).with_context(|| format!("cannot read {}", bag.display()))?;
            print!("{}", reader.info());
            Ok(())
        }
        Command::Check { bag, gap_factor, max_offset } => {
            let params = CheckParams { gap_factor, max_offset_s: max_offset, ..CheckParams::default() };
            let report = check_path(&bag, &params).with_context(|| format!("cannot check {}", bag.display()))?;
            println!("{report}");
            let errors = report.errors().len();
            if errors > 0 {
                bail!("{}: {errors} errors", bag.display());
            }
            Ok(())
        }
    }
}
