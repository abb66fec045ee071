//! `cogmap run`: the SLAM pipeline offline on a bag (logic in `cogmap_pipeline::Pipeline`).
use crate::progress::Progress;
use anyhow::Context;
use cogmap_eval as eval;
use cogmap_figures::{write_grid_figures, write_paper_figures, PaperRuns, Tuning};
use cogmap_pipeline::{RunResult, SlamParams};
use std::path::{Path, PathBuf};

/// Camera topic read by the pipeline.
pub const CAMERA_TOPIC: &str = cogmap_msgs::topics::IRAT_CAMERA;
/// Odometry topic read by the pipeline.
pub const ODOM_TOPIC: &str = cogmap_msgs::topics::IRAT_ODOM;
/// Ground-truth topic (evaluation only).
pub const POSE_TOPIC: &str = cogmap_msgs::topics::OVERHEAD_POSE;
/// The bag `cogmap run` and `cogmap figures` make when none is given.
pub const DEFAULT_BAG: &str = "bags/irat_synth.bag";
/// The configuration read when `--config` is not given (built-in defaults if it does not exist).
pub const DEFAULT_CONFIG: &str = "config/irat.yaml";

/// Arguments of `cogmap run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The bag to run on [default: bags/irat_synth.bag, simulated first if it does not exist].
    pub bag: Option<PathBuf>,
    /// Output directory: map.g2o, experiences.csv, links.csv, actions.csv, phases.csv,
    /// ground_truth.csv, closure_checks.csv, summary.json, and the figures one run makes (Figs. 2, 4, 6,
    /// map vs ground truth, every grid module, rate-map autocorrelograms).
    #[arg(long, default_value = "runs/latest")]
    pub out: PathBuf,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
    /// Replace the files of an earlier run in `--out` (without it such a directory is refused).
    #[arg(long)]
    pub force: bool,
    /// Go on, with exit status 0, past a missing topic, a clock offset between topics or implausible stamps
    /// (still printed as warnings).
    #[arg(long)]
    pub lenient: bool,
    #[command(flatten)]
    pub params: ParamArgs,
}

/// The parameter flags `run` and `figures` share.
#[derive(Debug, Clone, clap::Args)]
pub struct ParamArgs {
    /// Parameter file [default: config/irat.yaml if it exists, else the built-in iRat defaults].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Map optimisation back end (overrides expmap.backend).
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Path integration only: no energy injection, no loop closure (attractor.closed_loop = false).
    #[arg(long)]
    pub no_closed_loop: bool,
    /// Grid spacing λ in metres (overrides attractor.grid_spacing_m).
    #[arg(long)]
    pub grid_spacing: Option<f64>,
}

/// `--backend` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendArg {
    /// Huber-robust sparse Levenberg–Marquardt (the paper's optimiser).
    Huber,
    /// OpenRatSLAM's graph relaxation.
    Relaxation,
}

impl ParamArgs {
    /// The parameters the flags describe.
    pub fn load(&self) -> anyhow::Result<SlamParams> {
        let mut p = match &self.config {
            Some(path) => SlamParams::from_yaml_file(path)?,
            None if Path::new(DEFAULT_CONFIG).exists() => SlamParams::from_yaml_file(Path::new(DEFAULT_CONFIG))?,
            None => SlamParams::default(),
        };
        if let Some(b) = self.backend {
            p.expmap.backend = match b {
                BackendArg::Huber => cogmap_expmap::Backend::HuberLm,
                BackendArg::Relaxation => cogmap_expmap::Backend::Relaxation,
            };
        }
        if self.no_closed_loop {
            p.attractor.closed_loop = false;
        }
        if let Some(g) = self.grid_spacing {
            p.attractor.grid_spacing_m = g;
        }
        p.validate().map_err(|(key, reason)| anyhow::anyhow!("parameter `{key}`: {reason}"))?;
        Ok(p)
    }
}

/// The bag to use: `bag`, or the default synthetic bag, simulated first when it does not exist.
pub fn bag_or_default(bag: Option<PathBuf>) -> anyhow::Result<PathBuf> {
    if let Some(b) = bag {
        return Ok(b);
    }
    let path = PathBuf::from(DEFAULT_BAG);
    if !path.exists() {
        eprintln!("cogmap: no bag given and {DEFAULT_BAG} does not exist: simulating it (16 min of iRat-like data)");
        let mut bar = Progress::new("simulating", "frames");
        let s = cogmap_sim::simulate(&cogmap_sim::SimConfig::default(), &path, |done, total| {
            bar.set(done as u64, total as u64);
        })
        .with_context(|| format!("simulating {DEFAULT_BAG}"))?;
        bar.finish();
        eprintln!("cogmap: wrote {} ({:.0} s, {} frames)", path.display(), s.duration_s, s.camera_frames);
    }
    Ok(path)
}

/// Runs the pipeline with `params` over the camera, odometry and ground-truth messages of `bag`,
/// in bag order (`cogmap_offline::run_bag`, views prepared ahead on worker threads). Messages that do not
/// decode are counted and reported, not fatal; damage in the bag ends reading there
/// ([`cogmap_offline::BagRun::loss`]).
///
/// # Errors
/// The bag cannot be opened; the parameters are invalid.
pub fn run_bag(bag: &Path, params: SlamParams, label: &str) -> anyhow::Result<cogmap_offline::BagRun> {
    let mut bar = Progress::new(label, "messages");
    let options = cogmap_offline::RunOptions {
        topics: cogmap_offline::BagTopics {
            camera: CAMERA_TOPIC.into(),
            odom: ODOM_TOPIC.into(),
            ground_truth: POSE_TOPIC.into(),
        },
        ..cogmap_offline::RunOptions::default()
    };
    let run = cogmap_offline::run_bag(bag, params, &options, |p| bar.set(p.done, p.total))?;
    bar.finish();
    if run.skipped > 0 {
        eprintln!(
            "cogmap: {} messages skipped; the first: {}",
            run.skipped,
            run.first_skipped.as_deref().unwrap_or_default()
        );
    }
    Ok(run)
}

/// What the stages refused, one line (also in `summary.json`): images without a template, odometry
/// rejected, actions and corrections rejected.
pub fn rejected_summary(run: &RunResult) -> String {
    let s = &run.summary;
    let (odo, act, cor) = (s.attractor.odometry, s.map.actions, s.attractor.corrections);
    format!(
        "rejected: {} of {} images, {} of {} odometry samples (attractor; map {} of {}), {} of {} actions, {} of {} corrections",
        s.counts.images_skipped,
        s.counts.images,
        odo.rejected,
        odo.received,
        s.map.odometry.rejected,
        s.map.odometry.received,
        act.rejected,
        act.received,
        cor.rejected,
        cor.received
    )
}

/// The verdict on a finished run's input: warnings for its problems on stderr; an error if the bag was
/// damaged (always) or had problems (unless `lenient`).
pub fn verdict(bag: &Path, run: &cogmap_offline::BagRun, lenient: bool) -> anyhow::Result<()> {
    for p in &run.problems {
        eprintln!("cogmap: warning: {p}");
    }
    let size = std::fs::metadata(bag).map_or(0, |m| m.len());
    if let Some(loss) = run.loss(size) {
        anyhow::bail!("{} is damaged: {loss}; the outputs hold every message read before the damage", bag.display());
    }
    if !run.problems.is_empty() && !lenient {
        anyhow::bail!(
            "{}: {} input problem(s), printed above; the outputs are written, but rerun with --lenient to accept them",
            bag.display(),
            run.problems.len()
        );
    }
    Ok(())
}

/// A few lines for humans: counts, speed, accuracy and coherence.
pub fn human_summary(run: &RunResult) -> String {
    let s = &run.summary;
    let c = &s.counts;
    let t = &s.timings;
    let mut out = format!(
        "{} images ({} skipped) -> {} view templates; {} experiences, {} links, {} loop closures, {} corrections\n\
         {:.1} s of bag in {:.2} s: {:.0}x real time (decode {:.2} s, view {:.2} s, attractor {:.2} s, map {:.2} s)\n",
        c.images,
        c.images_skipped,
        c.templates,
        c.experiences,
        c.links,
        c.loop_closures,
        c.corrections,
        s.bag_duration_s,
        t.total_s,
        s.real_time_factor,
        t.decode_s,
        t.view_s,
        t.attractor_s,
        t.map_s
    );
    let a = &s.closure_arrival;
    if a.tested > 0 {
        let rejected_now = run.record.links.iter().filter(|l| l.rejected).count();
        out.push_str(&format!(
            "loop closures tested on arrival: {}, rejected {} ({} came back later, {} rejected at the end); the test took {:.3} s ({} χ², {} links searched)\n",
            a.tested, a.rejected, a.readmitted, rejected_now, a.seconds, a.evaluations, a.visited
        ));
    }
    out.push_str(&eval::evaluate(&run.record, &eval::EvalOptions::default()).to_string());
    out
}

/// Runs `cogmap run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let params = args.params.load()?;
    let bag = bag_or_default(args.bag)?;
    cogmap_offline::rundir::prepare(&args.out, args.force)?;
    let run = run_bag(&bag, params, "running")?;
    let result = &run.result;
    cogmap_offline::rundir::write(result, &args.out)
        .with_context(|| format!("writing the run to {}", args.out.display()))?;
    println!("{}", human_summary(result));
    println!("{}", rejected_summary(result));
    if !args.no_figures {
        // Figs. 3 and 5 need runs with other parameters: `cogmap figures` makes the whole set.
        let runs =
            PaperRuns { closed_loop: &result.record, open_loop: None, spacings: &[], quarters: &result.snapshots };
        eprintln!("cogmap: drawing the figures of the run into {}", args.out.display());
        for f in write_paper_figures(&args.out, &runs, &Tuning::default())? {
            println!("wrote {}", f.display());
        }
        let options = eval::EvalOptions::default();
        for f in write_grid_figures(&args.out, &result.record, &options, &Tuning::default())? {
            println!("wrote {}", f.display());
        }
    }
    println!("wrote {}", args.out.display());
    verdict(&bag, &run, args.lenient)
}
