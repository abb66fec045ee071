//! `cogmap optimize`: optimise a pose graph from a g2o file or the last `TopologicalMap` in a bag with
//! either experience-map back end, write it as g2o and/or CSV, print cost and time.
use anyhow::{bail, Context};
use cogmap_bag::BagReader;
use cogmap_expmap::{g2o, relax, Backend, Params, PoseGraph, Solver};
use cogmap_msgs::{cogmap::TopologicalMap, convert};
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cogmap optimize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A g2o file (VERTEX_SE2 / EDGE_SE2 / FIX). Give this or `--bag`.
    pub g2o: Option<PathBuf>,
    /// Read the last TopologicalMap message of this bag instead (cogmap or OpenRatSLAM).
    #[arg(long, conflicts_with = "g2o")]
    pub bag: Option<PathBuf>,
    /// Topic of the TopologicalMap in `--bag`.
    #[arg(long, default_value = "/irat_red/ExperienceMap/Map")]
    pub topic: String,
    /// Back end: huber_lm or relaxation.
    #[arg(long, default_value = "huber_lm")]
    pub backend: Backend,
    /// Experience-map parameters as JSON (Params fields; missing fields take the iRat defaults).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Write the optimised graph here as g2o.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the optimised poses here as CSV (id,x,y,theta).
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

fn read_bag(bag: &Path, topic: &str, params: &Params) -> anyhow::Result<PoseGraph> {
    let reader = BagReader::open(bag).with_context(|| format!("cannot read {}", bag.display()))?;
    let mut last = None;
    for m in reader.messages(&[topic]) {
        last = Some(m.with_context(|| format!("reading {} from {}", topic, bag.display()))?);
    }
    let Some(m) = last else { bail!("{}: no message on {topic}", bag.display()) };
    let map: TopologicalMap = m.decode().with_context(|| format!("{}: {topic}", bag.display()))?;
    let nodes = map.node.iter().map(|n| (n.id, convert::pose_from_msg(&n.pose)));
    let edges = map.edge.iter().map(|e| {
        let t = &e.transform;
        (
            e.source_id,
            e.destination_id,
            cogmap_core::Pose2::new(t.translation.x, t.translation.y, convert::yaw(&t.rotation)),
        )
    });
    PoseGraph::from_vertices_and_edges(nodes, edges, params.information())
        .with_context(|| format!("{}: TopologicalMap on {topic}", bag.display()))
}

/// The experience-map checks of `SlamParams::validate` (the one place that knows the ranges), with the
/// attractor keys that must agree with the map's taken from `params`.
fn check_params(params: &Params) -> anyhow::Result<()> {
    let attractor = cogmap_attractor::Params {
        exp_initial_em_deg: params.exp_initial_em_deg,
        max_odometry_gap_s: params.max_odometry_gap_s,
        max_speed_mps: params.max_speed_mps,
        max_yaw_rate_rad_s: params.max_yaw_rate_rad_s,
        ..cogmap_attractor::Params::default()
    };
    let all = cogmap_slam::SlamParams { expmap: params.clone(), attractor, ..cogmap_slam::SlamParams::default() };
    all.validate().map_err(|(key, reason)| anyhow::anyhow!("key `{key}`: {reason}"))
}

fn create(path: &Path) -> anyhow::Result<BufWriter<std::fs::File>> {
    Ok(BufWriter::new(std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?))
}

/// Runs `cogmap optimize`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut params = match &args.params {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            serde_json::from_str::<Params>(&text)
                .with_context(|| format!("{}: bad experience-map parameters", p.display()))?
        }
        None => Params::default(),
    };
    params.backend = args.backend;
    check_params(&params).with_context(|| {
        format!(
            "{}: bad experience-map parameters",
            args.params.as_deref().unwrap_or(Path::new("<defaults>")).display()
        )
    })?;
    let mut graph = match (&args.g2o, &args.bag) {
        (Some(path), None) => {
            let f = std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
            g2o::read(BufReader::new(f)).with_context(|| format!("{}", path.display()))?
        }
        (None, Some(bag)) => read_bag(bag, &args.topic, &params)?,
        _ => bail!("give a g2o file or --bag BAG"),
    };
    let loss = params.solver().loss;
    println!("{} poses, {} edges, backend {:?}", graph.poses.len(), graph.edges.len(), params.backend);
    match params.backend {
        Backend::HuberLm => {
            let r = Solver::new().solve(&mut graph, &params.solver());
            println!(
                "cost {:.6e} -> {:.6e} in {} iterations ({} accepted, {:?}), {:.2} ms (symbolic {:.2} ms, factor {:.2} ms)",
                r.initial_cost,
                r.final_cost,
                r.iterations,
                r.accepted,
                r.termination,
                r.seconds * 1e3,
                r.symbolic_seconds * 1e3,
                r.factor_seconds * 1e3
            );
        }
        Backend::Relaxation => {
            let initial = graph.cost(loss);
            let t = Instant::now();
            relax(&mut graph, params.exp_loops, params.exp_correction);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            println!("cost {initial:.6e} -> {:.6e} in {} passes, {ms:.2} ms", graph.cost(loss), params.exp_loops);
        }
    }
    if let Some(path) = &args.out {
        let mut w = create(path)?;
        g2o::write(&graph, &mut w).and_then(|_| w.flush()).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.csv {
        let mut w = create(path)?;
        graph.write_csv(&mut w).and_then(|_| w.flush()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
