//! `cogmap bench`: the offline pipeline's speed and accuracy on a bag, today's fast path against the
//! baseline (full JPEG decode, view matching on the pipeline's thread), measured in the same run.
//!
//! Each run is a child process (`cogmap bench --one PATH …`), so that its CPU time and peak RSS are its
//! own; the variants alternate, repeat after repeat, so that machine load hits both alike.
use anyhow::{bail, Context};
use cogmap_eval as eval;
use cogmap_view::DecodeScale;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use super::run::{ParamArgs, CAMERA_TOPIC, ODOM_TOPIC, POSE_TOPIC};

/// Arguments of `cogmap bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The bag [default: bags/irat_synth.bag, simulated first if it does not exist].
    pub bag: Option<PathBuf>,
    /// Runs of each variant.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Write the measurements as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Internal: run one variant (`fast` or `baseline`) in this process and print its measurement as JSON.
    #[arg(long, hide = true)]
    pub one: Option<String>,
    #[command(flatten)]
    pub params: ParamArgs,
}

/// One run's measurement.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Measurement {
    variant: String,
    wall_s: f64,
    cpu_user_s: f64,
    cpu_system_s: f64,
    peak_rss_mb: f64,
    bag_s: f64,
    timings: cogmap_pipeline::Timings,
    templates: u64,
    experiences: u64,
    loop_closures: u64,
    ate_se2_m: Option<f64>,
    ate_sim2_m: Option<f64>,
    closure_precision: Option<f64>,
    grid_coherence_rad: Option<f64>,
    hd_coherence_rad: Option<f64>,
    /// FNV-1a of the experiences' poses and the links, to check that runs give identical maps.
    map_hash: String,
}

/// `(user, system)` CPU seconds of this process, from `/proc/self/stat` (clock ticks of 1/100 s).
fn cpu_seconds() -> anyhow::Result<(f64, f64)> {
    let stat = std::fs::read_to_string("/proc/self/stat").context("reading /proc/self/stat")?;
    let rest = stat.rsplit_once(')').map(|(_, r)| r).context("/proc/self/stat: no ')'")?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // after the name: state(0) … utime(11) stime(12)
    let tick = |i: usize| -> anyhow::Result<f64> {
        Ok(f.get(i).context("/proc/self/stat: short")?.parse::<f64>().context("/proc/self/stat: not a number")? / 100.0)
    };
    Ok((tick(11)?, tick(12)?))
}

/// Peak resident set size of this process, MB, from `/proc/self/status` (`VmHWM`).
fn peak_rss_mb() -> anyhow::Result<f64> {
    let status = std::fs::read_to_string("/proc/self/status").context("reading /proc/self/status")?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).context("/proc/self/status: no VmHWM")?;
    let kb: f64 = line.split_whitespace().nth(1).context("VmHWM: no value")?.parse().context("VmHWM")?;
    Ok(kb / 1024.0)
}

fn fnv(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

fn run_one(bag: &Path, variant: &str, params: &ParamArgs) -> anyhow::Result<Measurement> {
    let mut p = params.load()?;
    let fast = match variant {
        "fast" => true,
        "baseline" => false,
        other => bail!("unknown bench variant {other:?} (fast or baseline)"),
    };
    p.view.decode_scale = if fast { DecodeScale::Auto } else { DecodeScale::Full };
    let options = cogmap_offline::RunOptions {
        topics: cogmap_offline::BagTopics {
            camera: CAMERA_TOPIC.into(),
            odom: ODOM_TOPIC.into(),
            ground_truth: POSE_TOPIC.into(),
        },
        match_thread: fast,
        ..cogmap_offline::RunOptions::default()
    };
    let t0 = Instant::now();
    let run = cogmap_offline::run_bag(bag, p, &options, |_| {})?;
    if let Some(e) = &run.read_error {
        anyhow::bail!("{} is damaged: {e}", bag.display());
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let (cpu_user_s, cpu_system_s) = cpu_seconds()?;
    let result = run.result;
    let e = eval::evaluate(&result.record, &eval::EvalOptions::default());
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for x in &result.record.experiences {
        fnv(&mut hash, &x.id.to_le_bytes());
        for v in [x.pose.x, x.pose.y, x.pose.theta] {
            fnv(&mut hash, &v.to_le_bytes());
        }
    }
    for l in &result.record.links {
        fnv(&mut hash, format!("{l:?}").as_bytes());
    }
    let s = &result.summary;
    let coherence = e.coherence.map(|c| c.map.corrected);
    Ok(Measurement {
        variant: variant.to_owned(),
        wall_s,
        cpu_user_s,
        cpu_system_s,
        peak_rss_mb: peak_rss_mb()?,
        bag_s: s.bag_duration_s,
        timings: s.timings,
        templates: s.counts.templates,
        experiences: s.counts.experiences,
        loop_closures: s.counts.loop_closures,
        ate_se2_m: e.ate.map(|a| a.se2.stats.rmse),
        ate_sim2_m: e.ate.map(|a| a.sim2.stats.rmse),
        closure_precision: e.loop_closures.precision,
        grid_coherence_rad: coherence.map(|c| c.grid_rad),
        hd_coherence_rad: coherence.map(|c| c.hd_rad),
        map_hash: format!("{hash:016x}"),
    })
}

/// `min / median / max` of `v`.
fn spread(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    (s[0], s[s.len() / 2], s[s.len() - 1])
}

fn row(name: &str, unit: &str, fast: &[f64], base: &[f64]) -> String {
    let (f, b) = (spread(fast), spread(base));
    let ratio = f.1 / b.1;
    format!(
        "{name:<22} {:>8.2} {:>8.2} {:>8.2} {unit:<3} | {:>8.2} {:>8.2} {:>8.2} {unit:<3} | {ratio:>6.3}\n",
        f.0, f.1, f.2, b.0, b.1, b.2
    )
}

/// Runs `cogmap bench`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let bag = super::run::bag_or_default(args.bag.clone())?;
    if let Some(variant) = &args.one {
        let m = run_one(&bag, variant, &args.params)?;
        println!("{}", serde_json::to_string(&m)?);
        return Ok(());
    }
    if args.repeats == 0 {
        bail!("--repeats must be at least 1");
    }
    let all = measure(&bag, &args)?;
    print!("{}", table(&bag, args.repeats, &all)?);
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&all)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Every repeat of both variants, each in a process of its own (`cogmap bench --one`).
fn measure(bag: &std::path::Path, args: &Args) -> anyhow::Result<Vec<Measurement>> {
    let exe = std::env::current_exe().context("finding the cogmap executable")?;
    let mut all: Vec<Measurement> = Vec::new();
    for r in 0..args.repeats {
        for variant in ["fast", "baseline"] {
            let mut cmd = Command::new(&exe);
            cmd.arg("bench").arg(bag).arg("--one").arg(variant);
            if let Some(c) = &args.params.config {
                cmd.arg("--config").arg(c);
            }
            let out = cmd.output().with_context(|| format!("running {}", exe.display()))?;
            if !out.status.success() {
                bail!("bench run {variant} failed: {}", String::from_utf8_lossy(&out.stderr));
            }
            let line = String::from_utf8_lossy(&out.stdout);
            let m: Measurement = serde_json::from_str(line.trim()).context("reading a bench run's measurement")?;
            eprintln!(
                "repeat {}/{} {variant:<8}: {:.2} s wall, {:.2} CPU-s, {:.0} MB, map {}",
                r + 1,
                args.repeats,
                m.wall_s,
                m.cpu_user_s + m.cpu_system_s,
                m.peak_rss_mb,
                m.map_hash
            );
            all.push(m);
        }
    }
    Ok(all)
}

/// The table of `cogmap bench`: min / median / max of each figure for both variants, and their results.
fn table(bag: &std::path::Path, repeats: usize, all: &[Measurement]) -> anyhow::Result<String> {
    let pick = |v: &str, f: &dyn Fn(&Measurement) -> f64| -> Vec<f64> {
        all.iter().filter(|m| m.variant == v).map(f).collect()
    };
    let both = |name: &str, unit: &str, f: &dyn Fn(&Measurement) -> f64| {
        row(name, unit, &pick("fast", f), &pick("baseline", f))
    };
    let bag_s = all[0].bag_s;
    let mut out = format!(
        "cogmap bench: {} ({bag_s:.0} s of bag), {} repeats\n\
         fast = template-sized JPEG decode (view.decode_scale auto) + view matching on its own thread\n\
         baseline = full decode (decode_scale full), matching on the pipeline thread\n\n\
         {:<22} {:>8} {:>8} {:>8} {:<3} | {:>8} {:>8} {:>8} {:<3} | {:>6}\n",
        bag.display(),
        repeats,
        "",
        "min",
        "median",
        "max",
        "",
        "min",
        "median",
        "max",
        "",
        "f/b"
    );
    out += &both("wall", "s", &|m| m.wall_s);
    out += &both("real-time factor", "x", &|m| m.bag_s / m.wall_s);
    out += &both("CPU total", "s", &|m| m.cpu_user_s + m.cpu_system_s);
    out += &both("  of which system", "s", &|m| m.cpu_system_s);
    out += &both("peak RSS", "MB", &|m| m.peak_rss_mb);
    out += &both("decode+template (wkr)", "s", &|m| m.timings.decode_s);
    out += &both("view match", "s", &|m| m.timings.view_s);
    out += &both("attractor", "s", &|m| m.timings.attractor_s);
    out += &both("map", "s", &|m| m.timings.map_s);
    out += "\n(stage figures are seconds on the stage's thread; decode+template is summed over the workers)\n\n";
    for v in ["fast", "baseline"] {
        let m = all.iter().find(|m| m.variant == v).context("a measurement")?;
        let hashes: Vec<&str> = all.iter().filter(|x| x.variant == v).map(|x| x.map_hash.as_str()).collect();
        let same = hashes.iter().all(|h| *h == hashes[0]);
        let f = |x: Option<f64>| x.map_or("-".to_owned(), |x| format!("{x:.4}"));
        out += &format!(
            "{v:<8}: {} templates, {} experiences, {} loop closures, ATE SE(2) {} m / Sim(2) {} m, closure precision {}, \
             coherence grid {} / HD {} rad; map {} on {} runs\n",
            m.templates,
            m.experiences,
            m.loop_closures,
            f(m.ate_se2_m),
            f(m.ate_sim2_m),
            f(m.closure_precision),
            f(m.grid_coherence_rad),
            f(m.hd_coherence_rad),
            if same { "identical" } else { "DIFFERENT" },
            hashes.len()
        );
    }
    Ok(out)
}
