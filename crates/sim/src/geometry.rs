//! Planar geometry: the walls of a corridor network as the boundary of a union of capsules.
//!
//! The free space of the maze is the set of points within `h = width/2` of some centre-line
//! segment (a union of capsules). Its boundary is made of the segments' offset lines, arcs around
//! turning vertices and circles around open ends and junction nodes, each clipped to the parts that
//! lie inside no capsule.

/// A point or vector in the plane, metres.
pub type P2 = [f64; 2];

pub(crate) fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}
pub(crate) fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
pub(crate) fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
pub(crate) fn dist(a: P2, b: P2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
pub(crate) fn lerp(a: P2, b: P2, t: f64) -> P2 {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
}

/// Length of a polyline, metres.
pub fn polyline_length(line: &[P2]) -> f64 {
    line.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// Distance from `p` to the segment `a–b`.
pub(crate) fn point_segment_distance(p: P2, a: P2, b: P2) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 { (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    dist(p, lerp(a, b, t))
}

/// A centre-line segment with its corridor half width.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Capsule {
    pub a: P2,
    pub b: P2,
    pub r: f64,
}

impl Capsule {
    fn bbox(&self) -> [f64; 4] {
        [
            self.a[0].min(self.b[0]) - self.r,
            self.a[1].min(self.b[1]) - self.r,
            self.a[0].max(self.b[0]) + self.r,
            self.a[1].max(self.b[1]) + self.r,
        ]
    }

    /// The open parameter interval of `p + t (q − p)` strictly inside the capsule, if any.
    fn interior(&self, p: P2, q: P2, eps: f64) -> Option<(f64, f64)> {
        let r = self.r - eps;
        let d = sub(q, p);
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut disc = |c: P2| {
            // |p + t d − c|² < r²
            let m = sub(p, c);
            let (qa, qb, qc) = (dot(d, d), 2.0 * dot(m, d), dot(m, m) - r * r);
            let det = qb * qb - 4.0 * qa * qc;
            if qa > 0.0 && det > 0.0 {
                let s = det.sqrt();
                lo = lo.min((-qb - s) / (2.0 * qa));
                hi = hi.max((-qb + s) / (2.0 * qa));
            }
        };
        disc(self.a);
        disc(self.b);
        // Rectangle: 0 < u < L and |v| < r in the segment's frame.
        let ab = sub(self.b, self.a);
        let len = dot(ab, ab).sqrt();
        if len > 0.0 {
            let (ex, ey) = ([ab[0] / len, ab[1] / len], [-ab[1] / len, ab[0] / len]);
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for (axis, min, max) in [(ex, 0.0, len), (ey, -r, r)] {
                let o = dot(sub(p, self.a), axis);
                let v = dot(d, axis);
                if v.abs() < 1e-15 {
                    if o <= min || o >= max {
                        t0 = 1.0;
                        t1 = 0.0;
                    }
                } else {
                    let (a, b) = ((min - o) / v, (max - o) / v);
                    t0 = t0.max(a.min(b));
                    t1 = t1.min(a.max(b));
                }
            }
            if t1 > t0 {
                lo = lo.min(t0);
                hi = hi.max(t1);
            }
        }
        let (lo, hi) = (lo.max(0.0), hi.min(1.0));
        (hi > lo).then_some((lo, hi))
    }
}

/// One straight piece of wall, facing into a corridor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSegment {
    /// Start, metres.
    pub a: P2,
    /// End, metres.
    pub b: P2,
    /// Texture coordinate (arc length along the wall run) at `a` and `b`, metres.
    pub u: [f64; 2],
    /// Which wall run the segment belongs to (texture pieces are numbered per run).
    pub run: u32,
    /// Unit normal pointing into the corridor.
    pub normal: P2,
}

/// A candidate boundary piece before clipping.
struct Candidate {
    a: P2,
    b: P2,
    u: [f64; 2],
    run: u32,
    normal: P2,
}

/// Angular step of arcs and circles, radians (15°).
const ARC_STEP: f64 = std::f64::consts::PI / 12.0;

fn arc(c: P2, r: f64, from: f64, sweep: f64, run: u32, u0: &mut f64, out: &mut Vec<Candidate>) {
    let n = (sweep.abs() / ARC_STEP).ceil().max(1.0) as usize;
    let step = sweep / n as f64;
    // Circumscribed polygon: chords touch the circle, so no chord dips inside the capsules.
    let rr = r / (step / 2.0).cos();
    for k in 0..n {
        let (t0, t1) = (from + step * k as f64, from + step * (k + 1) as f64);
        let a = [c[0] + rr * t0.cos(), c[1] + rr * t0.sin()];
        let b = [c[0] + rr * t1.cos(), c[1] + rr * t1.sin()];
        let mid = (t0 + t1) / 2.0;
        let len = dist(a, b);
        out.push(Candidate { a, b, u: [*u0, *u0 + len], run, normal: [-mid.cos(), -mid.sin()] });
        *u0 += len;
    }
}

/// The walls of the corridors along `lines` (each ≥ 2 points), `half_width` from the centre lines.
pub(crate) fn build_walls(lines: &[Vec<P2>], half_width: f64) -> (Vec<WallSegment>, Vec<Capsule>) {
    let caps = capsules(lines, half_width);
    let walls = clip(&candidates(lines, half_width), &caps);
    (walls, caps)
}

/// The corridors' floor: a capsule of radius `h` around every segment of `lines`.
fn capsules(lines: &[Vec<P2>], h: f64) -> Vec<Capsule> {
    let mut caps = Vec::new();
    for line in lines {
        for w in line.windows(2) {
            if dist(w[0], w[1]) > 1e-9 {
                caps.push(Capsule { a: w[0], b: w[1], r: h });
            }
        }
    }
    caps
}

/// Every wall a corridor could have: both sides of every line, `h` from it, with arcs round the
/// outer side of each turn, and a circle round every free end; numbered in runs (one per side and end).
fn candidates(lines: &[Vec<P2>], h: f64) -> Vec<Candidate> {
    let mut cand = Vec::new();
    let mut run = 0u32;
    let mut ends: Vec<P2> = Vec::new();
    for line in lines {
        let pts: Vec<P2> = line.iter().copied().fold(Vec::new(), |mut v, p| {
            if v.last().is_none_or(|&q: &P2| dist(p, q) > 1e-9) {
                v.push(p);
            }
            v
        });
        if pts.len() < 2 {
            continue;
        }
        for side in [1.0f64, -1.0] {
            let mut u = 0.0;
            for i in 0..pts.len() - 1 {
                let d = sub(pts[i + 1], pts[i]);
                let len = dot(d, d).sqrt();
                let n = [-d[1] / len * side, d[0] / len * side]; // offset direction
                let a = [pts[i][0] + h * n[0], pts[i][1] + h * n[1]];
                let b = [pts[i + 1][0] + h * n[0], pts[i + 1][1] + h * n[1]];
                cand.push(Candidate { a, b, u: [u, u + len], run, normal: [-n[0], -n[1]] });
                u += len;
                if i + 2 < pts.len() {
                    let d2 = sub(pts[i + 2], pts[i + 1]);
                    let turn = cross(d, d2).atan2(dot(d, d2));
                    // The outer side of a left turn is the right side (side = −1), and vice versa.
                    if turn * side < 0.0 {
                        let from = n[1].atan2(n[0]);
                        arc(pts[i + 1], h, from, turn, run, &mut u, &mut cand);
                    }
                }
            }
            run += 1;
        }
        for p in [pts[0], pts[pts.len() - 1]] {
            if ends.iter().all(|&q| dist(p, q) > 1e-6) {
                ends.push(p);
            }
        }
    }
    for p in ends {
        let mut u = 0.0;
        arc(p, h, 0.0, std::f64::consts::TAU, run, &mut u, &mut cand);
        run += 1;
    }
    cand
}

/// The parts of the candidate walls outside every capsule (inside one, a wall would stand in a corridor).
fn clip(cand: &[Candidate], caps: &[Capsule]) -> Vec<WallSegment> {
    // Clip every candidate against every capsule (bounding-box pruned).
    let boxes: Vec<[f64; 4]> = caps.iter().map(Capsule::bbox).collect();
    let mut walls = Vec::new();
    let mut cuts: Vec<(f64, f64)> = Vec::new();
    for c in cand {
        let (x0, y0, x1, y1) = (c.a[0].min(c.b[0]), c.a[1].min(c.b[1]), c.a[0].max(c.b[0]), c.a[1].max(c.b[1]));
        cuts.clear();
        for (cap, bb) in caps.iter().zip(&boxes) {
            if x1 < bb[0] || x0 > bb[2] || y1 < bb[1] || y0 > bb[3] {
                continue;
            }
            if let Some(iv) = cap.interior(c.a, c.b, 1e-6) {
                cuts.push(iv);
            }
        }
        cuts.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut t = 0.0;
        let mut keep = |t0: f64, t1: f64| {
            if (t1 - t0) * dist(c.a, c.b) > 1e-4 {
                let lerp_u = |s: f64| c.u[0] + (c.u[1] - c.u[0]) * s;
                walls.push(WallSegment {
                    a: lerp(c.a, c.b, t0),
                    b: lerp(c.a, c.b, t1),
                    u: [lerp_u(t0), lerp_u(t1)],
                    run: c.run,
                    normal: c.normal,
                });
            }
        };
        for &(lo, hi) in &cuts {
            if lo > t {
                keep(t, lo);
            }
            t = t.max(hi);
        }
        if t < 1.0 {
            keep(t, 1.0);
        }
    }
    walls
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn straight_corridor_has_two_walls_and_round_caps() {
        let (walls, _) = build_walls(&[vec![[0.0, 0.0], [1.0, 0.0]]], 0.125);
        let straight: Vec<_> = walls.iter().filter(|w| (w.a[1] - w.b[1]).abs() < 1e-12).collect();
        assert_eq!(straight.len(), 2);
        for w in &straight {
            assert!((w.a[1].abs() - 0.125).abs() < 1e-12 && (dist(w.a, w.b) - 1.0).abs() < 1e-9);
        }
        // Every wall point is ≥ h from the centre line (nothing inside the corridor).
        for w in &walls {
            let m = lerp(w.a, w.b, 0.5);
            assert!(point_segment_distance(m, [0.0, 0.0], [1.0, 0.0]) >= 0.125 - 1e-9);
        }
    }
    #[test]
    fn crossing_corridors_leave_an_opening() {
        let lines = vec![vec![[-1.0, 0.0], [1.0, 0.0]], vec![[0.0, -1.0], [0.0, 1.0]]];
        let (walls, _) = build_walls(&lines, 0.125);
        // No wall crosses the junction square |x|,|y| < 0.125.
        for w in &walls {
            for k in 0..=10 {
                let p = lerp(w.a, w.b, k as f64 / 10.0);
                assert!(!(p[0].abs() < 0.124 && p[1].abs() < 0.124), "{w:?}");
            }
        }
        // The horizontal corridor's walls stop at the vertical corridor: 4 wall pieces per corridor.
        let long = walls.iter().filter(|w| dist(w.a, w.b) > 0.8).count();
        assert_eq!(long, 8);
    }
}
