//! `cogmap bag info BAG` and `cogmap bag check BAG`: thin front of `cogmap_bag`'s info and check.
use anyhow::{bail, Context};
use cogmap_bag::check::{check_path, CheckParams};
use cogmap_bag::BagReader;
use std::path::PathBuf;

/// `cogmap bag` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Summarise a bag like `rosbag info`: duration, start/end, size, compression, per-topic count, type, rate.
    /// Every chunk is read too: a damaged bag is reported and exits non-zero.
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
        /// Error when the header-stamp clocks of two topics differ by more than this many seconds.
        #[arg(long, default_value_t = 1.0)]
        max_clock_offset: f64,
    },
}

/// Runs a `cogmap bag` subcommand.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Info { bag } => {
            let reader = BagReader::open(&bag).with_context(|| format!("cannot read {}", bag.display()))?;
            let info = reader.info();
            print!("{info}");
            let (read, error) = reader.verify();
            match error {
                // The damage found at open is printed already (`damage:`); the verdict is the same.
                Some(e) => bail!("{}: damaged: {read} of {} messages readable; {e}", bag.display(), info.messages),
                None => {
                    println!("verified:     all {read} messages read");
                    Ok(())
                }
            }
        }
        Command::Check { bag, gap_factor, max_offset, max_clock_offset } => {
            let params = CheckParams {
                gap_factor,
                max_offset_s: max_offset,
                max_clock_offset_s: max_clock_offset,
                ..CheckParams::default()
            };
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
