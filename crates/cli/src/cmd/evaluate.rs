//! `cogmap evaluate`: ATE, loop-closure precision and phase coherence of a run directory or of a bag
//! recorded from a ROS run (logic in `cogmap-eval` and `cogmap_offline::recorded`).
use anyhow::Context;
use cogmap_bag::BagReader;
use cogmap_eval::{self as eval, EvalOptions};
use cogmap_msgs::{cogmap, convert, geometry_msgs};
use cogmap_offline::recorded::RecordedRun;
use cogmap_pipeline::{GroundTruthSample, NeuralFrame, RunRecord, SlamParams};
use std::path::{Path, PathBuf};

/// Map topic of a cogmap ROS run.
pub const MAP_TOPIC: &str = cogmap_msgs::topics::IRAT_MAP;
/// Correction topic (creation-time poses).
pub const CORRECTION_TOPIC: &str = cogmap_msgs::topics::IRAT_CORRECTION;
/// cogmap's action topic.
pub const ACTION_TOPIC: &str = cogmap_msgs::topics::IRAT_ACTION;
/// OpenRatSLAM's action topic.
pub const RATSLAM_ACTION_TOPIC: &str = cogmap_msgs::topics::RATSLAM_ACTION;
/// The attractor's stored phases.
pub const PHASES_TOPIC: &str = cogmap_msgs::topics::IRAT_PHASES;

/// Arguments of `cogmap evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run directory written by `cogmap run`.
    #[arg(required_unless_present = "bag", conflicts_with = "bag")]
    pub dir: Option<PathBuf>,
    /// A bag recorded from a ROS run (cogmap's or OpenRatSLAM's): the last TopologicalMap, the actions,
    /// the attractor's phases (optional) and /overhead/pose.
    #[arg(long)]
    pub bag: Option<PathBuf>,
    /// Parameter file giving the grid spacing and θ_rot of a bag's phases [default: config/irat.yaml].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where evaluation.json, est.tum and gt.tum go [default: the run directory; nothing for --bag].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A loop closure is right when ground truth puts its two ends this close, metres.
    #[arg(long, default_value_t = 0.10)]
    pub tolerance: f64,
    /// Bin size of the firing-rate maps the gridness score is computed on, metres.
    #[arg(long, default_value_t = 0.05)]
    pub rate_bin: f64,
    /// Gaussian smoothing σ of the firing-rate maps (rate and occupancy), bins.
    #[arg(long, default_value_t = 1.0)]
    pub rate_smooth: f64,
    /// Ground truth to evaluate against instead of the recorded /overhead/pose: the simulator's exact
    /// `<bag>.gt.csv` (`time,x,y,yaw`; the bag's overhead pose carries the real tracker's noise) or a
    /// `ground_truth.csv` (`stamp,x,y,theta`).
    #[arg(long)]
    pub truth: Option<PathBuf>,
}

/// Runs `cogmap evaluate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (record, out, distance_scale) = match (&args.dir, &args.bag) {
        (Some(dir), _) => {
            let (record, summary) = cogmap_offline::rundir::read_dir(dir)
                .with_context(|| format!("reading the run directory {}", dir.display()))?;
            // a run directory without summary.json: the default
            let distance_scale = summary.map_or(1.0, |s| s.params.odometry.distance_scale);
            anyhow::ensure!(
                distance_scale.is_finite() && distance_scale > 0.0,
                "{}: params.odometry.distance_scale is {distance_scale}, not a positive number",
                dir.join("summary.json").display()
            );
            (record, Some(args.out.clone().unwrap_or_else(|| dir.clone())), distance_scale)
        }
        (None, Some(bag)) => {
            let cfg = args.config.clone().unwrap_or_else(|| PathBuf::from(super::run::DEFAULT_CONFIG));
            let params = if cfg.exists() || args.config.is_some() {
                SlamParams::from_yaml_file(&cfg)?
            } else {
                SlamParams::default()
            };
            // The Phases message carries the first grid module only (README, "Grid cells beyond the paper").
            let frame = NeuralFrame::of_params(&params.attractor)[0];
            (record_from_bag(bag, frame)?, args.out.clone(), params.odometry.distance_scale)
        }
        (None, None) => anyhow::bail!("give a run directory or --bag"),
    };
    let mut record = record;
    if let Some(truth) = &args.truth {
        record.ground_truth = cogmap_offline::rundir::read_ground_truth(truth)
            .with_context(|| format!("reading the ground truth {}", truth.display()))?;
    }
    let mut options = EvalOptions { loop_closure_tolerance_m: args.tolerance, ..EvalOptions::default() };
    options.rate_map.bin_m = args.rate_bin;
    options.rate_map.smooth_bins = args.rate_smooth;
    anyhow::ensure!(args.rate_bin > 0.0 && args.rate_bin.is_finite(), "--rate-bin must be > 0 (got {})", args.rate_bin);
    let e = eval::evaluate(&record, &options);
    print!("{e}");
    let calibration = eval::Calibration::of(&e, distance_scale).to_yaml();
    println!("calibration measured against this ground truth (README, \"Calibrating the noise model\"):");
    print!(
        "{}",
        calibration
            .lines()
            .filter(|l| !l.trim_start().starts_with('#'))
            .map(|l| format!("  {l}\n"))
            .collect::<String>()
    );
    if let Some(out) = out {
        std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let json = serde_json::to_string_pretty(&e)?;
        let (est, gt) = eval::tum_trajectories(&record, &options);
        for (name, text) in
            [("evaluation.json", json), ("est.tum", est), ("gt.tum", gt), ("calibration.yaml", calibration)]
        {
            cogmap_offline::rundir::write_atomic(&out.join(name), text.as_bytes())?;
        }
        println!(
            "wrote {}/{{evaluation.json, est.tum, gt.tum, calibration.yaml}} (check: evo_ape tum gt.tum est.tum --align)",
            out.display()
        );
    }
    Ok(())
}

/// A [`RunRecord`] from a recorded ROS run: the last map, every action (creation stamps), the last phases and
/// correction (creation-time poses), and the ground truth; loop closures counted from the map
/// ([`cogmap_offline::recorded`]). Prints what the last map lacks.
fn record_from_bag(bag: &Path, frame: NeuralFrame) -> anyhow::Result<RunRecord> {
    let reader = BagReader::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    let topics =
        [MAP_TOPIC, CORRECTION_TOPIC, ACTION_TOPIC, RATSLAM_ACTION_TOPIC, PHASES_TOPIC, super::run::POSE_TOPIC];
    let mut rec = RecordedRun::default();
    rec.set_neural_frame(Some(frame));
    for m in reader.messages(&topics) {
        let m = m.with_context(|| format!("reading {}", bag.display()))?;
        let at = || format!("{} at {}", m.topic, m.time);
        match &*m.topic {
            MAP_TOPIC => rec.push_map_msg(&m.decode::<cogmap::TopologicalMap>().with_context(at)?),
            CORRECTION_TOPIC => {
                rec.push_correction(convert::correction(&m.decode::<cogmap::MapCorrection>().with_context(at)?))
            }
            PHASES_TOPIC => rec.set_phases_msg(&m.decode::<cogmap::ExperiencePhases>().with_context(at)?),
            ACTION_TOPIC | RATSLAM_ACTION_TOPIC => {
                rec.push_action_msg(&m.decode::<cogmap::TopologicalAction>().with_context(at)?)
            }
            _ => {
                let p = m.decode::<geometry_msgs::PoseStamped>().with_context(at)?;
                rec.push_ground_truth(GroundTruthSample {
                    stamp: convert::stamp_from_ros(p.header.stamp),
                    pose: convert::pose_from_msg(&p.pose),
                });
            }
        }
    }
    rec.check_last_map().map_err(|e| anyhow::anyhow!("{}: the last {MAP_TOPIC}: {e}", bag.display()))?;
    let (record, report) = rec.finish().with_context(|| format!("{} has no {MAP_TOPIC} message", bag.display()))?;
    println!("{}: {report}", bag.display());
    Ok(record)
}
