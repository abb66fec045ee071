//! `cogmap evaluate`: ATE, loop-closure precision and phase coherence of a run directory or of a bag
//! recorded from a ROS run (logic in `cogmap_slam::eval`).
use anyhow::Context;
use cogmap_bag::BagReader;
use cogmap_core::{ActionKind, Pose2, Stamp};
use cogmap_msgs::{cogmap, convert, geometry_msgs};
use cogmap_slam::eval::{self, EvalOptions};
use cogmap_slam::{ExperienceRecord, GroundTruthSample, NeuralFrame, PhaseRecord, RunRecord, SlamParams};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Map topic of a cogmap ROS run.
pub const MAP_TOPIC: &str = "/irat_red/ExperienceMap/Map";
/// Correction topic (creation-time poses).
pub const CORRECTION_TOPIC: &str = "/irat_red/ExperienceMap/Correction";
/// cogmap's action topic.
pub const ACTION_TOPIC: &str = "/irat_red/Attractor/TopologicalAction";
/// OpenRatSLAM's action topic.
pub const RATSLAM_ACTION_TOPIC: &str = "/irat_red/PoseCell/TopologicalAction";
/// The attractor's stored phases.
pub const PHASES_TOPIC: &str = "/irat_red/Attractor/Phases";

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
}

/// Runs `cogmap evaluate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (record, out) = match (&args.dir, &args.bag) {
        (Some(dir), _) => (
            RunRecord::read_dir(dir).with_context(|| format!("reading the run directory {}", dir.display()))?,
            Some(args.out.clone().unwrap_or_else(|| dir.clone())),
        ),
        (None, Some(bag)) => {
            let cfg = args.config.clone().unwrap_or_else(|| PathBuf::from(super::run::DEFAULT_CONFIG));
            let params = if cfg.exists() || args.config.is_some() {
                SlamParams::from_yaml_file(&cfg)?
            } else {
                SlamParams::default()
            };
            let frame = NeuralFrame {
                grid_spacing_m: params.attractor.grid_spacing_m,
                theta_rot_rad: params.attractor.theta_rot_rad,
            };
            (record_from_bag(bag, frame)?, args.out.clone())
        }
        (None, None) => anyhow::bail!("give a run directory or --bag"),
    };
    let options = EvalOptions { loop_closure_tolerance_m: args.tolerance, ..EvalOptions::default() };
    let e = eval::evaluate(&record, &options);
    print!("{e}");
    if let Some(out) = out {
        std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let json = serde_json::to_string_pretty(&e)?;
        let (est, gt) = eval::tum_trajectories(&record, &options);
        for (name, text) in [("evaluation.json", json), ("est.tum", est), ("gt.tum", gt)] {
            cogmap_slam::write_atomic(&out.join(name), text.as_bytes())?;
        }
        println!(
            "wrote {}/{{evaluation.json, est.tum, gt.tum}} (check: evo_ape tum gt.tum est.tum --align)",
            out.display()
        );
    }
    Ok(())
}

/// The checks `RunRecord::read_dir` makes on a run directory, for a recorded map: finite poses, unique node
/// ids, every edge between two nodes of the map.
fn check_map(map: &cogmap::TopologicalMap) -> anyhow::Result<()> {
    let mut ids = std::collections::HashSet::new();
    for (k, n) in map.node.iter().enumerate() {
        let p = convert::pose_from_msg(&n.pose);
        if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
            anyhow::bail!("node[{k}] (id {}) has a non-finite pose ({}, {}, {})", n.id, p.x, p.y, p.theta);
        }
        if !ids.insert(n.id) {
            anyhow::bail!("node[{k}]: id {} appears twice", n.id);
        }
    }
    for (k, e) in map.edge.iter().enumerate() {
        for end in [e.source_id, e.destination_id] {
            if !ids.contains(&end) {
                anyhow::bail!(
                    "edge[{k}] {} -> {} names node {end}, which the map does not have",
                    e.source_id,
                    e.destination_id
                );
            }
        }
    }
    Ok(())
}

/// A [`RunRecord`] from a recorded ROS run: the last map, every action (creation stamps, loop
/// closures), the last phases and correction (creation-time poses), and the ground truth.
fn record_from_bag(bag: &Path, frame: NeuralFrame) -> anyhow::Result<RunRecord> {
    let reader = BagReader::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    let topics =
        [MAP_TOPIC, CORRECTION_TOPIC, ACTION_TOPIC, RATSLAM_ACTION_TOPIC, PHASES_TOPIC, super::run::POSE_TOPIC];
    let (mut map, mut correction, mut phases) = (None, None, None);
    let (mut actions, mut ground_truth) = (Vec::new(), Vec::new());
    for m in reader.messages(&topics) {
        let m = m.with_context(|| format!("reading {}", bag.display()))?;
        match &*m.topic {
            MAP_TOPIC => map = Some(m.decode::<cogmap::TopologicalMap>()?),
            CORRECTION_TOPIC => correction = Some(convert::correction(&m.decode::<cogmap::MapCorrection>()?)),
            PHASES_TOPIC => phases = Some(m.decode::<cogmap::ExperiencePhases>()?),
            ACTION_TOPIC | RATSLAM_ACTION_TOPIC => {
                let a = m.decode::<cogmap::TopologicalAction>()?;
                actions.push(convert::action(&a).with_context(|| format!("{} at {}", m.topic, m.time))?);
            }
            _ => {
                let p = m.decode::<geometry_msgs::PoseStamped>()?;
                ground_truth.push(GroundTruthSample {
                    stamp: convert::stamp_from_ros(p.header.stamp),
                    pose: convert::pose_from_msg(&p.pose),
                });
            }
        }
    }
    let map = map.with_context(|| format!("{} has no {MAP_TOPIC} message", bag.display()))?;
    check_map(&map).with_context(|| format!("{}: the last {MAP_TOPIC}", bag.display()))?;
    actions.sort_by_key(|a| a.stamp);
    let mut created_at: HashMap<u32, Stamp> = HashMap::new();
    for a in actions.iter().filter(|a| a.kind == ActionKind::CreateNode) {
        created_at.entry(a.dest_id).or_insert(a.stamp);
    }
    let created_pose: HashMap<u32, Pose2> =
        correction.iter().flat_map(|c| c.entries.iter().map(|e| (e.id, e.created))).collect();
    let mut experiences: Vec<ExperienceRecord> = map
        .node
        .iter()
        .filter_map(|n| {
            let pose = convert::pose_from_msg(&n.pose);
            let stamp = *created_at.get(&n.id)?;
            Some(ExperienceRecord { id: n.id, stamp, pose, created: created_pose.get(&n.id).copied().unwrap_or(pose) })
        })
        .collect();
    experiences.sort_by_key(|e| e.id);
    let closures: std::collections::HashSet<(u32, u32)> =
        actions.iter().filter(|a| a.kind == ActionKind::CreateEdge).map(|a| (a.src_id, a.dest_id)).collect();
    let links = map
        .edge
        .iter()
        .map(|e| cogmap_io::link_record(e, closures.contains(&(e.source_id, e.destination_id))))
        .collect();
    let phases = phases
        .map(|p| {
            (0..p.id.len())
                .filter_map(|i| {
                    Some(PhaseRecord {
                        id: p.id[i],
                        hd_created: *p.hd_created.get(i)?,
                        grid_created: [*p.grid_x_created.get(i)?, *p.grid_y_created.get(i)?],
                        hd_corrected: *p.hd_corrected.get(i)?,
                        grid_corrected: [*p.grid_x_corrected.get(i)?, *p.grid_y_corrected.get(i)?],
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    if experiences.len() < map.node.len() {
        eprintln!(
            "cogmap: {} of {} map nodes have no CREATE_NODE action in the bag (left out)",
            map.node.len() - experiences.len(),
            map.node.len()
        );
    }
    Ok(RunRecord { experiences, links, phases, actions, ground_truth, neural: Some(frame) })
}
