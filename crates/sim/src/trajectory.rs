//! Where the robot is: routes over the road graph followed by pure pursuit, or a recorded path.
use crate::config::MotionParams;
use crate::geometry::{dist, P2};
use crate::odometry::{arc_twist, integrate_arc};
use crate::roads::RoadGraph;
use crate::SimError;
use cogmap_core::{angle, Pose2};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::path::Path;

/// Time step of the motion simulation, seconds (5 ms: ten steps per 20 Hz tick).
pub const MOTION_DT: f64 = 0.005;

/// The robot's true motion, sampled every [`MOTION_DT`] from `t = 0`; headings are unwrapped so that
/// interpolation and twists never see a ±π jump.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
}

impl Trajectory {
    fn from_samples(samples: &[Pose2]) -> Self {
        let mut theta = Vec::with_capacity(samples.len());
        for p in samples {
            let th = match theta.last() {
                Some(&prev) => prev + angle::signed_delta(prev, p.theta),
                None => p.theta,
            };
            theta.push(th);
        }
        Trajectory { x: samples.iter().map(|p| p.x).collect(), y: samples.iter().map(|p| p.y).collect(), theta }
    }

    /// Length of the motion, seconds.
    pub fn duration(&self) -> f64 {
        (self.x.len().saturating_sub(1)) as f64 * MOTION_DT
    }

    fn at(&self, t: f64) -> (Pose2, f64) {
        let n = self.x.len();
        let f = (t / MOTION_DT).clamp(0.0, (n - 1) as f64);
        let i = (f.floor() as usize).min(n.saturating_sub(2));
        let a = f - i as f64;
        let j = (i + 1).min(n - 1);
        let l = |v: &[f64]| v[i] + (v[j] - v[i]) * a;
        let th = l(&self.theta);
        (Pose2::new(l(&self.x), l(&self.y), angle::wrap_pi(th)), th)
    }

    /// The pose at `t` seconds (linear interpolation; clamped to the ends).
    pub fn pose_at(&self, t: f64) -> Pose2 {
        self.at(t).0
    }

    /// The constant twist `(v, ω)` that carries the pose at `t0` to the pose at `t1` along an arc
    /// (what ideal odometry reports for that interval).
    pub fn twist_between(&self, t0: f64, t1: f64) -> (f64, f64) {
        let (p0, th0) = self.at(t0);
        let (p1, th1) = self.at(t1);
        arc_twist(p0, p1, th1 - th0, t1 - t0)
    }

    /// Total distance driven, metres.
    pub fn length(&self) -> f64 {
        self.length_until(self.duration())
    }

    /// Distance driven in the first `t` seconds, metres.
    pub fn length_until(&self, t: f64) -> f64 {
        let n = ((t / MOTION_DT).floor() as usize + 1).min(self.x.len());
        (1..n).map(|k| (self.x[k] - self.x[k - 1]).hypot(self.y[k] - self.y[k - 1])).sum()
    }

    /// Drives `duration` seconds over `roads`: scripted first laps (outer ring counter-clockwise,
    /// a figure-eight through the central X, outer ring clockwise), then a walk that always takes
    /// the least-used directed road with a turn ≤ 120° (ties broken by `rng`), so every road is
    /// driven in both directions. Pure pursuit on the centre line plus an Ornstein–Uhlenbeck
    /// lateral offset; OU speed around `motion.speed`, `motion.turn_speed` before turns;
    /// `|ω| ≤ motion.max_yaw_rate_deg`.
    pub fn generate(roads: &RoadGraph, motion: &MotionParams, duration: f64, rng: &mut ChaCha8Rng) -> Self {
        let needed = duration * motion.speed_range[1] * 1.1 + 3.0;
        let path = resample(&route(roads, needed, rng), 0.01);
        follow(&path, motion, duration, rng)
    }
}

/// A node sequence over `roads` at least `length` metres long, as one polyline.
fn route(roads: &RoadGraph, length: f64, rng: &mut ChaCha8Rng) -> Vec<P2> {
    let script: &[usize] = &[7, 0, 1, 2, 3, 4, 5, 6, 7, 8, 3, 4, 5, 8, 1, 0, 7, 6, 5, 4, 3, 2, 1, 0, 7];
    let edge_between =
        |a: usize, b: usize| roads.edges.iter().position(|e| (e.a == a && e.b == b) || (e.a == b && e.b == a));
    let directed = |e: usize, from: usize| -> Vec<P2> {
        let l = &roads.edges[e].line;
        if roads.edges[e].a == from {
            l.clone()
        } else {
            l.iter().rev().copied().collect()
        }
    };
    let heading = |l: &[P2], at_end: bool| {
        let (p, q) = if at_end {
            (l[l.len().saturating_sub(3).min(l.len() - 2)], l[l.len() - 1])
        } else {
            (l[0], l[2.min(l.len() - 1)])
        };
        (q[1] - p[1]).atan2(q[0] - p[0])
    };
    let mut used = vec![[0u32; 2]; roads.edges.len()];
    let mut out: Vec<P2> = Vec::new();
    let push = |line: Vec<P2>, out: &mut Vec<P2>| {
        let skip = usize::from(!out.is_empty());
        out.extend(line.into_iter().skip(skip));
    };
    let mut last_edge = None;
    let mut node = script[0];
    let valid_script = script.windows(2).all(|w| edge_between(w[0], w[1]).is_some());
    if valid_script {
        for w in script.windows(2) {
            if let Some(e) = edge_between(w[0], w[1]) {
                used[e][usize::from(roads.edges[e].a != w[0])] += 1;
                push(directed(e, w[0]), &mut out);
                last_edge = Some(e);
                node = w[1];
            }
        }
    } else {
        node = roads.edges.first().map_or(0, |e| e.a);
    }
    let mut arrive = out.len().checked_sub(1).map(|_| heading(&out, true));
    while crate::geometry::polyline_length(&out) < length {
        let options: Vec<(usize, f64)> = (0..roads.edges.len())
            .filter(|&e| (roads.edges[e].a == node || roads.edges[e].b == node) && Some(e) != last_edge)
            .map(|e| {
                let turn = arrive.map_or(0.0, |h| angle::signed_delta(h, heading(&directed(e, node), false)).abs());
                (e, turn)
            })
            .collect();
        let gentle: Vec<usize> = options.iter().filter(|o| o.1 <= 120f64.to_radians()).map(|o| o.0).collect();
        let pool: Vec<usize> = if gentle.is_empty() { options.iter().map(|o| o.0).collect() } else { gentle };
        let Some(&first) = pool.first() else { break };
        let count = |e: usize| used[e][usize::from(roads.edges[e].a != node)];
        let least = pool.iter().map(|&e| count(e)).min().unwrap_or(0);
        let ties: Vec<usize> = pool.iter().copied().filter(|&e| count(e) == least).collect();
        let e = ties.get(rng.gen_range(0..ties.len().max(1))).copied().unwrap_or(first);
        used[e][usize::from(roads.edges[e].a != node)] += 1;
        let line = directed(e, node);
        arrive = Some(heading(&line, true));
        node = if roads.edges[e].a == node { roads.edges[e].b } else { roads.edges[e].a };
        push(line, &mut out);
        last_edge = Some(e);
    }
    out
}

/// Resamples a polyline at `step` metres of arc length.
pub(crate) fn resample(line: &[P2], step: f64) -> Vec<P2> {
    let mut out = vec![line[0]];
    let mut carry = 0.0;
    for w in line.windows(2) {
        let l = dist(w[0], w[1]);
        let mut s = step - carry;
        while s <= l {
            out.push(crate::geometry::lerp(w[0], w[1], s / l));
            s += step;
        }
        carry = l - (s - step);
    }
    out
}

/// Pure pursuit along `path` (resampled every 1 cm) for `duration` seconds.
fn follow(path: &[P2], m: &MotionParams, duration: f64, rng: &mut ChaCha8Rng) -> Trajectory {
    let n = path.len();
    let tangent: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (path[i.saturating_sub(1)], path[(i + 1).min(n - 1)]);
            (b[1] - a[1]).atan2(b[0] - a[0])
        })
        .collect();
    let dt = MOTION_DT;
    let steps = (duration / dt).ceil() as usize;
    let w_max = m.max_yaw_rate_deg.to_radians();
    let look = (m.lookahead_m / 0.01).round() as usize;
    let ahead = 15usize; // 15 cm: look for turns this far ahead
    let mut pose = Pose2::new(path[0][0], path[0][1], tangent[0]);
    let mut idx = 0usize;
    let (mut lat, mut v_ou, mut v) = (0.0f64, 0.0f64, m.speed);
    let mut out = Vec::with_capacity(steps + 1);
    out.push(pose);
    let gauss = |rng: &mut ChaCha8Rng| -> f64 { rng.sample(StandardNormal) };
    for _ in 0..steps {
        lat += -lat / m.lateral_tau_s * dt + m.lateral_sigma * (2.0 * dt / m.lateral_tau_s).sqrt() * gauss(rng);
        let tau_v = 2.0;
        v_ou += -v_ou / tau_v * dt + m.speed_sigma * (2.0 * dt / tau_v).sqrt() * gauss(rng);
        // Closest path index, searched forward only (the path may cross itself).
        let mut best = (f64::INFINITY, idx);
        for (i, q) in path.iter().enumerate().skip(idx).take(30) {
            let d = dist(*q, [pose.x, pose.y]);
            if d < best.0 {
                best = (d, i);
            }
        }
        idx = best.1;
        let turn = (idx..(idx + ahead).min(n))
            .map(|i| angle::signed_delta(tangent[idx], tangent[i]).abs())
            .fold(0.0, f64::max);
        let base = if turn > 20f64.to_radians() { m.turn_speed } else { m.speed };
        let target_v = (base + v_ou).clamp(m.speed_range[0], m.speed_range[1]);
        v += (target_v - v).clamp(-0.3 * dt, 0.3 * dt);
        let j = (idx + look).min(n - 1);
        let tn = tangent[j] + std::f64::consts::FRAC_PI_2;
        let target = [path[j][0] + lat * tn.cos(), path[j][1] + lat * tn.sin()];
        let (dx, dy) = (target[0] - pose.x, target[1] - pose.y);
        let ld = dx.hypot(dy).max(1e-3);
        let alpha = angle::signed_delta(pose.theta, dy.atan2(dx));
        let w = (v * 2.0 * alpha.sin() / ld).clamp(-w_max, w_max);
        pose = integrate_arc(pose, v, w, dt);
        out.push(pose);
    }
    Trajectory::from_samples(&out)
}

/// A recorded trajectory (CSV with columns `stamp`, `x`, `y`, `yaw`, e.g. the real iRat ground
/// truth `bag_t,stamp,x,y,yaw`), lightly smoothed (±4 samples) and resampled every [`MOTION_DT`];
/// also returns the smoothed path decimated to ≥ 2 cm steps, the centre line of its maze.
///
/// # Errors
/// [`SimError::TrajectoryIo`] if the file cannot be read, [`SimError::TrajectoryParse`] for a bad
/// header, number or time going backwards, [`SimError::TrajectoryUnusable`] if it is shorter than
/// 1 s or 0.3 m, larger than 20 m, or jumps faster than 1 m/s (it would leave its corridor).
pub fn load_trajectory(path: &Path, max_duration: f64) -> Result<(Trajectory, Vec<P2>), SimError> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::TrajectoryIo { path: path.into(), source })?;
    let unusable = |reason: String| SimError::TrajectoryUnusable { path: path.into(), reason };
    let mut raw = parse_samples(path, &text)?;
    let t0 = raw.first().map_or(0.0, |r| r.0);
    raw.retain(|r| r.0 - t0 <= max_duration);
    let span = raw.last().map_or(0.0, |r| r.0 - t0);
    let poses: Vec<Pose2> = raw.iter().map(|r| r.1).collect();
    let travel: f64 = poses.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum();
    if raw.len() < 10 || span < 1.0 || travel < 0.3 {
        return Err(unusable(format!(
            "too short: {} samples over {span:.2} s and {travel:.2} m (need ≥ 10 samples, 1 s and 0.3 m)",
            raw.len()
        )));
    }
    let (xs, ys) = (poses.iter().map(|p| p.x), poses.iter().map(|p| p.y));
    let ext = (xs.clone().fold(f64::MIN, f64::max) - xs.fold(f64::MAX, f64::min))
        .max(ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min));
    if ext > 20.0 {
        return Err(unusable(format!("spans {ext:.1} m; a rat-scale maze is at most 20 m across")));
    }
    let (out, sm) = smooth_and_resample(&raw, &poses, t0, span);
    let mut line: Vec<P2> = vec![[sm[0].x, sm[0].y]];
    for p in &sm {
        if dist(*line.last().unwrap_or(&[p.x, p.y]), [p.x, p.y]) >= 0.02 {
            line.push([p.x, p.y]);
        }
    }
    if let Some(last) = sm.last() {
        line.push([last.x, last.y]);
    }
    Ok((Trajectory::from_samples(&out), line))
}

/// The samples `(stamp, pose)` of the trajectory CSV `text` (read from `path`), checked: finite,
/// stamps increasing, no step faster than 1 m/s.
fn parse_samples(path: &Path, text: &str) -> Result<Vec<(f64, Pose2)>, SimError> {
    let perr = |line: usize, reason: String| SimError::TrajectoryParse { path: path.into(), line, reason };
    let unusable = |reason: String| SimError::TrajectoryUnusable { path: path.into(), reason };
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| unusable("the file is empty".into()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| {
        cols.iter().position(|c| *c == name).ok_or_else(|| perr(1, format!("no column {name:?} in header {header:?}")))
    };
    let (ct, cx, cy, cyaw) = (col("stamp")?, col("x")?, col("y")?, col("yaw")?);
    let mut raw: Vec<(f64, Pose2)> = Vec::new();
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let num = |c: usize, name: &str| -> Result<f64, SimError> {
            let s = f.get(c).ok_or_else(|| perr(i + 1, format!("missing column {name}")))?;
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| perr(i + 1, format!("{name} = {s:?} is not a finite number")))
        };
        let (t, x, y, yaw) = (num(ct, "stamp")?, num(cx, "x")?, num(cy, "y")?, num(cyaw, "yaw")?);
        if let Some(&(pt, pp)) = raw.last() {
            if t <= pt {
                return Err(perr(i + 1, format!("stamp {t} is not after the previous {pt}")));
            }
            let d = (x - pp.x).hypot(y - pp.y);
            if d > 0.05 && d / (t - pt) > 1.0 {
                return Err(unusable(format!(
                    "line {}: jumps {d:.3} m in {:.3} s (faster than 1 m/s); the robot would leave its corridor",
                    i + 1,
                    t - pt
                )));
            }
        }
        raw.push((t, Pose2::new(x, y, yaw)));
    }
    Ok(raw)
}

/// The poses smoothed (±4 samples, headings unwrapped first) and resampled every [`MOTION_DT`] over
/// `span` s from `t0`; returns the resampled and the smoothed poses.
fn smooth_and_resample(raw: &[(f64, Pose2)], poses: &[Pose2], t0: f64, span: f64) -> (Vec<Pose2>, Vec<Pose2>) {
    let traj = Trajectory::from_samples(poses);
    let k = 4usize;
    let n = poses.len();
    let smooth = |v: &[f64], i: usize| {
        let (a, b) = (i.saturating_sub(k), (i + k).min(n - 1));
        v[a..=b].iter().sum::<f64>() / (b - a + 1) as f64
    };
    let sm: Vec<Pose2> =
        (0..n).map(|i| Pose2::new(smooth(&traj.x, i), smooth(&traj.y, i), smooth(&traj.theta, i))).collect();
    // Resample on the motion clock.
    let steps = (span / MOTION_DT).floor() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let mut j = 0usize;
    for s in 0..=steps {
        let t = s as f64 * MOTION_DT;
        while j + 2 < n && raw[j + 1].0 - t0 < t {
            j += 1;
        }
        let (ta, tb) = (raw[j].0 - t0, raw[j + 1].0 - t0);
        let a = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        let (p, q) = (sm[j], sm[j + 1]);
        out.push(Pose2::new(p.x + (q.x - p.x) * a, p.y + (q.y - p.y) * a, p.theta + (q.theta - p.theta) * a));
    }
    (out, sm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn generated_motion_is_irat_like() {
        let roads = RoadGraph::irat_like();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let tr = Trajectory::generate(&roads, &MotionParams::default(), 240.0, &mut rng);
        let speed = tr.length() / tr.duration();
        assert!((0.085..0.11).contains(&speed), "mean speed {speed}");
        let mut max_w: f64 = 0.0;
        let mut t = 0.0;
        while t + 0.05 < tr.duration() {
            let (_, w) = tr.twist_between(t, t + 0.05);
            max_w = max_w.max(w.abs());
            t += 0.05;
        }
        assert!(max_w.to_degrees() <= 61.0, "max yaw rate {}°/s", max_w.to_degrees());
    }
}
