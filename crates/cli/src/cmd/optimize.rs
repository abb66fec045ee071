//! `cogmap optimize`: optimise a pose graph from a g2o file or the last `TopologicalMap` in a bag with
//! either experience-map back end, the loop-closure consistency checks and a robust kernel in whitened
//! (χ²) units, write it as g2o and/or CSV, print iterations, cost, termination, rejected loop closures
//! (by which check) and (with `--gt`) the ATE.
use anyhow::{bail, Context};
use cogmap_bag::BagReader;
use cogmap_expmap::consistency::{self, CheckParams};
use cogmap_expmap::{g2o, rejected_closures, relax, truth, Backend, Loss, Params, PoseGraph, Solver, SolverParams};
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
    #[arg(long, default_value = cogmap_msgs::topics::IRAT_MAP)]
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
    /// Write every loop closure's verdict here as CSV (`i,j,verdict,readmitted`; verdict `accepted`,
    /// `chi2`, `pairs`, `estimate` or `kernel`: the check that left it out, or the robust kernel that
    /// gave it no weight at the end). Rejected closures stay in the graph (`--out` writes them).
    #[arg(long)]
    pub closures: Option<PathBuf>,
    /// Robust kernel, in whitened units (the residual's `rᵀΩr`, χ² with 3 degrees of freedom):
    /// `none` (plain least squares), `huber` (Huber on every edge, `--robust-param` = δ in √χ²),
    /// `dcs` (Dynamic Covariance Scaling on the loop closures, `--robust-param` = Φ in χ²), `gnc`
    /// (the same DCS reached by graduated non-convexity from least squares), or
    /// `params` (the kernel of `--params`, the experience map's `huber_delta` and `dcs_phi`).
    /// Default `gnc`: on a clean graph it ends at the least-squares optimum, and it keeps the wrong
    /// closures of Bovisa and of the synthetic benchmark out (README, "The back end on the field's pose
    /// graphs"; docs/BENCHMARKS.md).
    #[arg(long, default_value = "gnc")]
    pub robust: Robust,
    /// The robust kernel's parameter in whitened units (default: huber 1.0, dcs 5.0).
    #[arg(long)]
    pub robust_param: Option<f64>,
    /// Consistency check of the loop closures before the robust solve: `chi2` (each closure against
    /// the odometry), `pcm` (that, and pairwise consistency: the largest set of mutually consistent
    /// closures) or `none`. A rejected closure stays in the graph and comes back when the solved
    /// estimate agrees with it (leave-one-out χ² against the estimate, which also rejects closures
    /// the tests let through); the solve after the checks is graduated. Default: `pcm` with
    /// `--robust gnc` or `dcs`, `none` otherwise.
    #[arg(long)]
    pub check: Option<Check>,
    /// χ² threshold (3 degrees of freedom) of `--check` (default 16.27, the 0.999 quantile).
    #[arg(long)]
    pub check_chi2: Option<f64>,
    /// Most LM iterations (default: `max_iterations` of `--params`, or 100 without it).
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// Ground-truth positions, CSV `id,x,y`: print the ATE (RMSE after SE(2) alignment) over their ids.
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Loop-closure labels, CSV with columns `i`, `j`, `label` (`correct` or not): print the precision
    /// and recall of the rejected closures.
    #[arg(long)]
    pub labels: Option<PathBuf>,
}

/// The robust kernel of `cogmap optimize`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Robust {
    /// Plain least squares.
    None,
    /// Huber on every edge, δ in √χ².
    Huber,
    /// Dynamic Covariance Scaling on loop closures, Φ in χ².
    Dcs,
    /// DCS reached by graduated non-convexity (from least squares down to Φ, in χ²).
    Gnc,
    /// The experience-map parameters' own kernel.
    Params,
}

/// The closure checks of `cogmap optimize`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Check {
    /// No check: the robust kernel alone.
    None,
    /// Each closure's χ² against the odometry.
    Chi2,
    /// That and pairwise consistency (PCM).
    Pcm,
}

/// The thresholds of `--check` and `--check-chi2`; `None` for `--check none`.
fn check_params(args: &Args) -> Option<CheckParams> {
    let chi2 = args.check_chi2.unwrap_or(consistency::CHI2_3_999);
    let default = if matches!(args.robust, Robust::Gnc | Robust::Dcs) { Check::Pcm } else { Check::None };
    match args.check.unwrap_or(default) {
        Check::None => None,
        Check::Chi2 => Some(CheckParams { chi2, pair_chi2: 0.0 }),
        Check::Pcm => Some(CheckParams { chi2, pair_chi2: chi2 }),
    }
}

/// Default Huber δ of `--robust huber`, √χ² (whitened residual norm).
const DEFAULT_HUBER_DELTA: f64 = 1.0;
/// Default Φ of `--robust dcs`, χ².
const DEFAULT_DCS_PHI: f64 = 5.0;

/// The solver settings of `--robust`, `--robust-param` and `--max-iterations` over `params`.
fn solver_params(args: &Args, params: &Params) -> SolverParams {
    let mut sp = params.solver();
    match args.robust {
        Robust::None => {
            sp.loss = Loss::Trivial;
            sp.dcs_phi = 0.0;
        }
        Robust::Huber => {
            sp.loss = Loss::Huber { delta: args.robust_param.unwrap_or(DEFAULT_HUBER_DELTA) };
            sp.dcs_phi = 0.0;
        }
        Robust::Dcs | Robust::Gnc => {
            sp.loss = Loss::Trivial;
            sp.dcs_phi = args.robust_param.unwrap_or(DEFAULT_DCS_PHI);
        }
        Robust::Params => {}
    }
    if args.params.is_none() {
        sp.max_iterations = 100;
        sp.initial_trust_region_radius = GRAPH_INITIAL_RADIUS;
        sp.chord_steps = false;
    }
    if let Some(n) = args.max_iterations {
        sp.max_iterations = n;
    }
    sp
}

/// Initial LM trust-region radius without `--params`: near Gauss–Newton, which the trust region
/// shrinks from when a step fails (M3500 from odometry: 6 iterations against 26 at the map's 1e4).
const GRAPH_INITIAL_RADIUS: f64 = 1e8;

fn open(path: &Path) -> anyhow::Result<BufReader<std::fs::File>> {
    Ok(BufReader::new(std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?))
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

fn create(path: &Path) -> anyhow::Result<BufWriter<std::fs::File>> {
    Ok(BufWriter::new(std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?))
}

/// Runs `cogmap optimize`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut params = read_params(&args)?;
    params.backend = args.backend;
    if let Some(v) = args.check_chi2 {
        if !(v.is_finite() && v > 0.0) {
            bail!("--check-chi2 {v} must be finite and > 0");
        }
    }
    if let Some(v) = args.robust_param {
        if !(v.is_finite() && v >= 0.0) {
            bail!("--robust-param {v} must be finite and ≥ 0");
        }
    }
    let mut graph = match (&args.g2o, &args.bag) {
        (Some(path), None) => g2o::read(open(path)?).with_context(|| format!("{}", path.display()))?,
        (None, Some(bag)) => read_bag(bag, &args.topic, &params)?,
        _ => bail!("give a g2o file or --bag BAG"),
    };
    let gt = match &args.gt {
        Some(p) => Some(truth::read_positions(open(p)?).with_context(|| format!("{}", p.display()))?),
        None => None,
    };
    let labels = match &args.labels {
        Some(p) => Some(truth::read_closure_labels(open(p)?).with_context(|| format!("{}", p.display()))?),
        None => None,
    };
    let sp = solver_params(&args, &params);
    let closures = graph.loop_closures().iter().filter(|&&c| c).count();
    println!(
        "{} poses, {} edges ({closures} loop closures), backend {:?}, robust {:?}",
        graph.poses.len(),
        graph.edges.len(),
        params.backend,
        args.robust
    );
    let (rejected, check) = match params.backend {
        Backend::HuberLm => {
            let (rejected, check) = solve_lm(&mut graph, &args, &sp, closures);
            (Some(rejected), check)
        }
        Backend::Relaxation => {
            let initial = graph.cost(sp.loss);
            let t = Instant::now();
            relax(&mut graph, params.exp_loops, params.exp_correction);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            println!("cost {initial:.6e} -> {:.6e} in {} passes, {ms:.2} ms", graph.cost(sp.loss), params.exp_loops);
            (None, None)
        }
    };
    if let Some(gt) = &gt {
        match truth::ate(&graph, gt) {
            Some((ate, n)) => println!("ATE {ate:.4} m over {n} poses with ground truth"),
            None => println!("ATE: no pose id of the graph is in the ground truth"),
        }
    }
    let rejected = rejected.unwrap_or_else(|| rejected_closures(&graph, &sp));
    if let Some(labels) = &labels {
        let s = truth::ClosureScore::new(&graph, &rejected, labels);
        println!(
            "rejected closures vs labels: {} labelled ({} wrong), precision {:.3}, recall {:.3}, F1 {:.3}",
            s.labelled,
            s.wrong,
            s.precision(),
            s.recall(),
            s.f1()
        );
    }
    write_outputs(&graph, &args)?;
    if let Some(path) = &args.closures {
        let mut w = create(path)?;
        write_closures(&graph, &rejected, check.as_ref(), &mut w)
            .and_then(|_| w.flush())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// `--closures`: one row per loop closure, the test that left it out (`check`) or the kernel that
/// rejected it at the end (`rejected`), and whether the estimate brought it back.
fn write_closures(
    graph: &PoseGraph,
    rejected: &[bool],
    check: Option<&consistency::ClosureCheck>,
    mut w: impl Write,
) -> std::io::Result<()> {
    writeln!(w, "i,j,verdict,readmitted")?;
    let closure = graph.loop_closures();
    for (k, e) in graph.edges.iter().enumerate().filter(|&(k, _)| closure[k]) {
        let at = |v: &[bool]| v.get(k).copied().unwrap_or(false);
        let readmitted = check.is_some_and(|c| at(&c.readmitted));
        let verdict = match check.filter(|c| c.excluded(k)) {
            Some(c) if at(&c.by_estimate) => "estimate",
            Some(c) if at(&c.by_chi2) => "chi2",
            Some(_) => "pairs",
            None if at(rejected) => "kernel",
            None => "accepted",
        };
        writeln!(w, "{},{},{verdict},{}", graph.id(e.from), graph.id(e.to), u8::from(readmitted))?;
    }
    Ok(())
}

/// `--params` (validated), or the defaults.
fn read_params(args: &Args) -> anyhow::Result<Params> {
    let Some(p) = &args.params else { return Ok(Params::default()) };
    let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
    let params = serde_json::from_str::<Params>(&text)
        .with_context(|| format!("{}: bad experience-map parameters", p.display()))?;
    params.validate().with_context(|| format!("{}", p.display()))?;
    Ok(params)
}

/// The Levenberg–Marquardt back end with `--check` and `--robust`, printing its progress (on 1000
/// poses or more) and result; returns which loop closures it rejected.
fn solve_lm(
    graph: &mut PoseGraph,
    args: &Args,
    sp: &SolverParams,
    closures: usize,
) -> (Vec<bool>, Option<consistency::ClosureCheck>) {
    let progress = graph.poses.len() >= 1000;
    let mut observer = |p: &cogmap_expmap::Progress| {
        if progress {
            println!(
                "  iteration {:3}: cost {:.6e} ({}), max|g| {:.2e}, radius {:.1e}, {:.1} ms",
                p.iteration,
                p.cost,
                if p.accepted { "accepted" } else { "rejected" },
                p.gradient_max_norm,
                p.radius,
                p.seconds * 1e3
            );
        }
    };
    let mut solver = Solver::new();
    let (r, check) = match (check_params(args), args.robust) {
        (Some(cp), _) => {
            let (r, check) = solver.solve_checked(graph, sp, &cp, &mut observer);
            (r, Some(check))
        }
        (None, Robust::Gnc) => (solver.solve_graduated(graph, sp, &mut observer), None),
        (None, _) => (solver.solve_observed(graph, sp, &mut observer), None),
    };
    println!(
        "cost {:.6e} -> {:.6e} in {} iterations ({} accepted), termination {:?}, {} of {closures} loop closures rejected, {:.2} ms (symbolic {:.2} ms, factor {:.2} ms)",
        r.initial_cost,
        r.final_cost,
        r.iterations,
        r.accepted,
        r.termination,
        r.rejected_closures,
        r.seconds * 1e3,
        r.symbolic_seconds * 1e3,
        r.factor_seconds * 1e3
    );
    if let Some(c) = &check {
        let [chi2, pairs, back, estimate] = c.counts();
        println!(
            "closure checks: {chi2} rejected by the χ² test against odometry, {pairs} by pairwise consistency, {back} of them brought back by the estimate, {estimate} more rejected by the estimate"
        );
    }
    let rejected = match &check {
        Some(c) => consistency::rejected(graph, sp, c),
        None => rejected_closures(graph, sp),
    };
    (rejected, check)
}

/// `--out` (g2o) and `--csv`.
fn write_outputs(graph: &PoseGraph, args: &Args) -> anyhow::Result<()> {
    if let Some(path) = &args.out {
        let mut w = create(path)?;
        g2o::write(graph, &mut w).and_then(|_| w.flush()).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.csv {
        let mut w = create(path)?;
        graph.write_csv(&mut w).and_then(|_| w.flush()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
