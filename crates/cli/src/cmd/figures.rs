//! `cogmap figures`: the paper's firing-rate figures and the evaluation, from one command (logic in
//! `cogmap_figures` and `cogmap_eval`).
use super::run::{bag_or_default, human_summary, run_bag, ParamArgs};
use anyhow::Context;
use cogmap_eval::{self as eval, EvalOptions, Evaluation};
use cogmap_figures::{write_grid_figures, write_paper_figures, PaperRuns, Tuning};
use cogmap_pipeline::RunResult;
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `cogmap figures`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The bag [default: bags/irat_synth.bag, simulated first if it does not exist].
    pub bag: Option<PathBuf>,
    /// Where the PNGs and evaluation.json go.
    #[arg(long, default_value = "docs/img")]
    pub out: PathBuf,
    /// Also write each run's directory (map.g2o, CSVs, summary.json) under `<out>/runs/`.
    #[arg(long)]
    pub keep_runs: bool,
    #[command(flatten)]
    pub params: ParamArgs,
}

/// `evaluation.json`: every run's metrics and the comparisons the paper's claims rest on.
#[derive(Debug, Serialize)]
struct FigureEvaluation {
    bag: PathBuf,
    runs: Vec<NamedEvaluation>,
    comparison: Comparison,
}

#[derive(Debug, Serialize)]
struct NamedEvaluation {
    name: &'static str,
    grid_spacing_m: f64,
    backend: cogmap_expmap::Backend,
    closed_loop: bool,
    real_time_factor: f64,
    evaluation: Evaluation,
}

#[derive(Debug, Serialize)]
struct Comparison {
    /// Map coherence: created / corrected residual (≥ 3 is the target).
    grid_coherence_improvement: Option<f64>,
    hd_coherence_improvement: Option<f64>,
    /// SE(2)-aligned ATE RMSE, metres.
    ate_huber_m: Option<f64>,
    ate_relaxation_m: Option<f64>,
    ate_no_loop_closure_m: Option<f64>,
    ate_at_creation_m: Option<f64>,
    /// Offline speed of the main run (bag seconds per wall second).
    real_time_factor: f64,
}

/// The runs of `cogmap figures`, by name: the closed loop (`base`), no loop closure, the relaxation back
/// end and the grid spacings of Fig. 5; and which run has each spacing.
type Variants = (Vec<(&'static str, cogmap_pipeline::SlamParams)>, Vec<(f64, &'static str)>);

fn variants(base: &cogmap_pipeline::SlamParams) -> Variants {
    let spacing = base.attractor.grid_spacing_m;
    let mut variants: Vec<(&'static str, cogmap_pipeline::SlamParams)> = vec![("closed_loop", base.clone())];
    let mut open = base.clone();
    open.attractor.closed_loop = false;
    variants.push(("no_loop_closure", open));
    let mut relax = base.clone();
    relax.expmap.backend = cogmap_expmap::Backend::Relaxation;
    variants.push(("relaxation", relax));
    let mut names_by_spacing = Vec::new();
    for (name, lambda) in [("spacing_0.5", 0.5), ("spacing_1.0", 1.0), ("spacing_1.5", 1.5)] {
        if (lambda - spacing).abs() < 1e-9 {
            names_by_spacing.push((lambda, "closed_loop"));
            continue;
        }
        let mut p = base.clone();
        p.attractor.grid_spacing_m = lambda;
        variants.push((name, p));
        names_by_spacing.push((lambda, name));
    }
    (variants, names_by_spacing)
}

/// Runs `cogmap figures`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let base = args.params.load()?;
    let bag = bag_or_default(args.bag)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let (variants, names_by_spacing) = variants(&base);
    let mut results: Vec<(&'static str, RunResult)> = Vec::new();
    let n = variants.len();
    for (i, (name, params)) in variants.into_iter().enumerate() {
        let run = run_bag(&bag, params, &format!("run {}/{n} ({name})", i + 1))?;
        super::run::verdict(&bag, &run, false)?;
        let r = run.result;
        eprintln!("== {name}\n{}", human_summary(&r));
        if args.keep_runs {
            let dir = args.out.join("runs").join(name);
            cogmap_offline::rundir::write(&r, &dir).with_context(|| format!("writing {}", dir.display()))?;
        }
        results.push((name, r));
    }
    let get = |n: &str| results.iter().find(|(k, _)| *k == n).map(|(_, r)| r);
    let main = get("closed_loop").context("the closed-loop run")?;
    let spacings: Vec<(f64, &cogmap_pipeline::RunRecord)> =
        names_by_spacing.iter().filter_map(|(l, n)| Some((*l, &get(n)?.record))).collect();
    let runs = PaperRuns {
        closed_loop: &main.record,
        open_loop: get("no_loop_closure").map(|r| &r.record),
        spacings: &spacings,
        quarters: &main.snapshots,
    };
    eprintln!("cogmap: drawing the figures into {}", args.out.display());
    let mut written = write_paper_figures(&args.out, &runs, &Tuning::default())?;
    let options = EvalOptions::default();
    written.extend(write_grid_figures(&args.out, &main.record, &options, &Tuning::default())?);
    let report = evaluate_runs(bag, &results, &options)?;
    let path = args.out.join("evaluation.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    for f in &written {
        println!("wrote {}", f.display());
    }
    println!("wrote {}", path.display());
    let c = &report.comparison;
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "coherence improvement (created/corrected): grid {}x, HD {}x; ATE SE(2): Huber {} m, relaxation {} m, \
         no loop closure {} m; {:.0}x real time",
        show(c.grid_coherence_improvement),
        show(c.hd_coherence_improvement),
        show(c.ate_huber_m),
        show(c.ate_relaxation_m),
        show(c.ate_no_loop_closure_m),
        c.real_time_factor
    );
    Ok(())
}

/// `evaluation.json`: every run evaluated, and the comparisons against the closed-loop run.
fn evaluate_runs(
    bag: PathBuf,
    results: &[(&'static str, RunResult)],
    options: &EvalOptions,
) -> anyhow::Result<FigureEvaluation> {
    let evals: Vec<NamedEvaluation> = results
        .iter()
        .map(|(name, r)| NamedEvaluation {
            name,
            grid_spacing_m: r.summary.params.attractor.grid_spacing_m,
            backend: r.summary.params.expmap.backend,
            closed_loop: r.summary.params.attractor.closed_loop,
            real_time_factor: r.summary.real_time_factor,
            evaluation: eval::evaluate(&r.record, options),
        })
        .collect();
    let main = results.iter().find(|(k, _)| *k == "closed_loop").map(|(_, r)| r).context("the closed-loop run")?;
    let of = |n: &str| evals.iter().find(|e| e.name == n).map(|e| &e.evaluation);
    let main_eval = of("closed_loop").context("the closed-loop evaluation")?;
    let rmse = |e: Option<&Evaluation>| e.and_then(|e| e.ate).map(|a| a.se2.stats.rmse);
    let improvement = main_eval.coherence.map(|c| c.map.improvement());
    let comparison = Comparison {
        grid_coherence_improvement: improvement.map(|i| i.0),
        hd_coherence_improvement: improvement.map(|i| i.1),
        ate_huber_m: rmse(Some(main_eval)),
        ate_relaxation_m: rmse(of("relaxation")),
        ate_no_loop_closure_m: rmse(of("no_loop_closure")),
        ate_at_creation_m: main_eval.ate_created.map(|a| a.se2.stats.rmse),
        real_time_factor: main.summary.real_time_factor,
    };
    Ok(FigureEvaluation { bag, runs: evals, comparison })
}
