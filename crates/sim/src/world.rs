//! [`World`]: the maze's walls, billboards, floor and painted backdrop, with a ray caster.
use crate::config::WorldParams;
use crate::geometry::{build_walls, cross, dist, dot, lerp, point_segment_distance, sub, Capsule, WallSegment, P2};
use crate::noise::{hash1, mix};
use crate::roads::RoadGraph;
use crate::textures::{self, Bitmap, WallTexture};
use rayon::prelude::*;

/// A flat landmark board standing on the floor just in front of a wall, facing the corridor.
#[derive(Debug, Clone)]
pub struct Billboard {
    /// Left end seen from the corridor, metres.
    pub a: P2,
    /// Right end, metres.
    pub b: P2,
    /// Height, metres.
    pub height: f64,
    pub(crate) texture: Bitmap,
}

/// Uniform grid over the arena listing the wall segments overlapping each cell.
#[derive(Debug, Clone)]
struct Grid {
    origin: P2,
    cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

/// A wall hit along a ray.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallHit {
    /// Distance along the (unit) ray, metres.
    pub t: f64,
    /// Index into the wall segments.
    pub wall: u32,
    /// Texture coordinate along the wall, metres.
    pub u: f64,
}

/// The synthetic arena. Built from centre lines ([`World::irat_maze`] or [`World::along_path`]);
/// everything in it is a pure function of the seed.
#[derive(Debug, Clone)]
pub struct World {
    params: WorldParams,
    centre_lines: Vec<Vec<P2>>,
    caps: Vec<Capsule>,
    pub(crate) walls: Vec<WallSegment>,
    run_base: Vec<u32>,
    piece_texture: Vec<u32>,
    pub(crate) textures: Vec<WallTexture>,
    pub(crate) billboards: Vec<Billboard>,
    /// Backdrop rectangle `[xmin, ymin, xmax, ymax]`, metres.
    pub(crate) backdrop_box: [f64; 4],
    pub(crate) backdrop: Bitmap,
    pub(crate) floor: Bitmap,
    grid: Grid,
    roads: Option<RoadGraph>,
}

impl World {
    /// The default road maze ([`RoadGraph::irat_like`]) with billboards near half of its junctions
    /// and two more along roads.
    pub fn irat_maze(params: &WorldParams, seed: u64) -> Self {
        let roads = RoadGraph::irat_like();
        let junctions: Vec<P2> = roads.junctions().iter().map(|&n| roads.nodes[n]).collect();
        let mut w = World::build(roads.centre_lines(), params, seed);
        let mut spots: Vec<(P2, f64, f64)> = Vec::new();
        for (k, j) in junctions.iter().enumerate() {
            if hash1(seed ^ 0xB0, k as i64) < 0.5 || k == 0 {
                spots.push((*j, 0.22, 0.40));
            }
        }
        // Two boards along roads, away from the junctions.
        for e in [0usize, 4] {
            let line = &w.centre_lines[e];
            spots.push((line[line.len() / 2], 0.0, 0.2));
        }
        w.place_billboards(&spots, seed);
        w.roads = Some(roads);
        w
    }

    /// A maze whose single corridor follows `path` (a polyline, e.g. a recorded trajectory), with a
    /// billboard about every 1.5 m.
    pub fn along_path(path: &[P2], params: &WorldParams, seed: u64) -> Self {
        let mut w = World::build(vec![path.to_vec()], params, seed);
        let mut spots = Vec::new();
        let mut acc = 0.0;
        for win in path.windows(2) {
            acc += dist(win[0], win[1]);
            if acc > 1.5 {
                acc = 0.0;
                spots.push((win[1], 0.0, 0.2));
            }
        }
        w.place_billboards(&spots, seed);
        w
    }

    fn build(centre_lines: Vec<Vec<P2>>, params: &WorldParams, seed: u64) -> Self {
        let h = params.corridor_width / 2.0;
        let (raw, caps) = build_walls(&centre_lines, h);
        // Split long walls to ≤ 5 cm so grid cells list few segments.
        let mut walls = Vec::new();
        for w in raw {
            let n = (dist(w.a, w.b) / 0.05).ceil().max(1.0) as usize;
            for k in 0..n {
                let (t0, t1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
                let u = |t: f64| w.u[0] + (w.u[1] - w.u[0]) * t;
                walls.push(WallSegment { a: lerp(w.a, w.b, t0), b: lerp(w.a, w.b, t1), u: [u(t0), u(t1)], ..w });
            }
        }
        // Texture pieces: run r, piece p = floor(u / piece_length) → slot run_base[r] + p.
        let runs = walls.iter().map(|w| w.run as usize + 1).max().unwrap_or(0);
        let mut pieces = vec![0u32; runs];
        for w in &walls {
            let p = (w.u[0].max(w.u[1]) / params.piece_length) as u32 + 1;
            pieces[w.run as usize] = pieces[w.run as usize].max(p);
        }
        let mut run_base = Vec::with_capacity(runs);
        let mut total = 0u32;
        for p in &pieces {
            run_base.push(total);
            total += p;
        }
        // Perceptual aliasing: a fraction of the slots copy the texture of another, distant slot.
        let piece_texture: Vec<u32> = (0..total)
            .map(|k| {
                let r = hash1(seed ^ 0xA11A5, i64::from(k));
                if r < params.alias_fraction as f32 && total > 8 {
                    let other = (hash1(seed ^ 0xA11A6, i64::from(k)) * total as f32) as u32 % total;
                    if other.abs_diff(k) > 2 {
                        return other;
                    }
                }
                k
            })
            .collect();
        // Baked in parallel: each texture is a pure function of its seed, the order is kept.
        let textures = (0..total)
            .into_par_iter()
            .map(|k| {
                textures::wall_texture(
                    mix(seed ^ 0x5A4D ^ (u64::from(k) << 20)),
                    params.piece_length,
                    params.wall_height,
                )
            })
            .collect();
        // Bounds and backdrop.
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in centre_lines.iter().flatten() {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        let m = h + params.backdrop_margin;
        let bb = [lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m];
        let perimeter = 2.0 * ((bb[2] - bb[0]) + (bb[3] - bb[1]));
        let (backdrop, floor) =
            rayon::join(|| textures::backdrop(seed, perimeter), || textures::floor(seed, bb[2] - bb[0], bb[3] - bb[1]));
        let grid = Grid::new(&walls, bb, 0.1);
        World {
            params: *params,
            centre_lines,
            caps,
            walls,
            run_base,
            piece_texture,
            textures,
            billboards: Vec::new(),
            backdrop_box: bb,
            backdrop,
            floor,
            grid,
            roads: None,
        }
    }

    /// Puts a billboard on a wall near each `(centre, r_min, r_max)` spot: the wall piece ≥ 2 cm long
    /// whose midpoint lies in the ring `r_min..r_max` around `centre`, picked by the seed.
    fn place_billboards(&mut self, spots: &[(P2, f64, f64)], seed: u64) {
        for (k, &(c, r0, r1)) in spots.iter().enumerate() {
            let cands: Vec<&WallSegment> = self
                .walls
                .iter()
                .filter(|w| {
                    let d = dist(lerp(w.a, w.b, 0.5), c);
                    dist(w.a, w.b) > 0.02 && d >= r0 && d <= r1 + self.params.corridor_width / 2.0
                })
                .collect();
            if cands.is_empty() {
                continue;
            }
            let pick = cands[(hash1(seed ^ 0xB1, k as i64) * cands.len() as f32) as usize % cands.len()];
            let width = 0.12 + 0.05 * f64::from(hash1(seed ^ 0xB2, k as i64));
            let height = self.params.billboard_height * (0.85 + 0.3 * f64::from(hash1(seed ^ 0xB3, k as i64)));
            let mid = lerp(pick.a, pick.b, 0.5);
            let n = pick.normal;
            let centre = [mid[0] + 0.012 * n[0], mid[1] + 0.012 * n[1]];
            // Tangent such that a → b runs left to right for a viewer facing the board (−n).
            let t = [n[1], -n[0]];
            let a = [centre[0] - t[0] * width / 2.0, centre[1] - t[1] * width / 2.0];
            let b = [centre[0] + t[0] * width / 2.0, centre[1] + t[1] * width / 2.0];
            let texture = textures::billboard(mix(seed ^ ((k as u64 + 1) << 12)), width, height);
            self.billboards.push(Billboard { a, b, height, texture });
        }
    }

    /// The maze parameters.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// The road graph, for the default maze (none for a maze built along a path).
    pub fn roads(&self) -> Option<&RoadGraph> {
        self.roads.as_ref()
    }

    /// The corridors' centre lines.
    pub fn centre_lines(&self) -> &[Vec<P2>] {
        &self.centre_lines
    }

    /// The wall segments.
    pub fn walls(&self) -> &[WallSegment] {
        &self.walls
    }

    /// The landmark billboards.
    pub fn billboards(&self) -> &[Billboard] {
        &self.billboards
    }

    /// Number of distinct wall textures and number of textured wall pieces (slots).
    pub fn texture_counts(&self) -> (usize, usize) {
        let mut used: Vec<u32> = self.piece_texture.clone();
        used.sort_unstable();
        used.dedup();
        (used.len(), self.piece_texture.len())
    }

    /// Bounds of the arena inside the backdrop, `[xmin, ymin, xmax, ymax]`, metres.
    pub fn bounds(&self) -> [f64; 4] {
        self.backdrop_box
    }

    /// Distance from `p` to the nearest centre line, metres (`≤ corridor_width/2` inside a corridor).
    pub fn distance_to_roads(&self, p: P2) -> f64 {
        self.caps.iter().map(|c| point_segment_distance(p, c.a, c.b)).fold(f64::INFINITY, f64::min)
    }

    /// The texture of wall segment `wall` at coordinate `u`, and `u` within its piece.
    pub(crate) fn wall_texture(&self, wall: u32, u: f64) -> (&WallTexture, f32) {
        let w = &self.walls[wall as usize];
        let piece = (u.max(0.0) / self.params.piece_length) as u32;
        let slot = self.run_base[w.run as usize] + piece;
        let tex = self.piece_texture.get(slot as usize).copied().unwrap_or(0) as usize;
        let local = u - f64::from(piece) * self.params.piece_length;
        (&self.textures[tex.min(self.textures.len() - 1)], local as f32)
    }

    /// The texture slot (piece) at wall `wall`, coordinate `u` (for tests of aliasing).
    pub fn texture_of(&self, wall: usize, u: f64) -> u32 {
        let w = &self.walls[wall];
        let slot = self.run_base[w.run as usize] + (u.max(0.0) / self.params.piece_length) as u32;
        self.piece_texture.get(slot as usize).copied().unwrap_or(0)
    }

    /// The nearest wall along the unit ray `o + t·d`, `t < t_max`.
    pub(crate) fn cast(&self, o: P2, d: P2, t_max: f64) -> Option<WallHit> {
        let g = &self.grid;
        let fx = (o[0] - g.origin[0]) / g.cell;
        let fy = (o[1] - g.origin[1]) / g.cell;
        let (mut ix, mut iy) = (fx.floor() as isize, fy.floor() as isize);
        let step_x: isize = if d[0] >= 0.0 { 1 } else { -1 };
        let step_y: isize = if d[1] >= 0.0 { 1 } else { -1 };
        let next = |f: f64, dd: f64| {
            if dd > 0.0 {
                (f.floor() + 1.0 - f) * g.cell / dd
            } else if dd < 0.0 {
                (f - f.floor()) * g.cell / -dd
            } else {
                f64::INFINITY
            }
        };
        let mut t_x = next(fx, d[0]);
        let mut t_y = next(fy, d[1]);
        let dt_x = if d[0] != 0.0 { g.cell / d[0].abs() } else { f64::INFINITY };
        let dt_y = if d[1] != 0.0 { g.cell / d[1].abs() } else { f64::INFINITY };
        let mut best: Option<WallHit> = None;
        loop {
            if ix < 0 || iy < 0 || ix as usize >= g.nx || iy as usize >= g.ny {
                return best;
            }
            let cell = iy as usize * g.nx + ix as usize;
            for &k in &g.items[g.start[cell] as usize..g.start[cell + 1] as usize] {
                let w = &self.walls[k as usize];
                let e = sub(w.b, w.a);
                let den = cross(d, e);
                if den.abs() < 1e-14 {
                    continue;
                }
                let ao = sub(w.a, o);
                let t = cross(ao, e) / den;
                let s = cross(ao, d) / den;
                if t > 1e-6 && (0.0..=1.0).contains(&s) && best.is_none_or(|b| t < b.t) {
                    best = Some(WallHit { t, wall: k, u: w.u[0] + (w.u[1] - w.u[0]) * s });
                }
            }
            let t_exit = t_x.min(t_y);
            if let Some(b) = best {
                if b.t <= t_exit {
                    return best;
                }
            }
            if t_exit > t_max {
                return best;
            }
            if t_x < t_y {
                t_x += dt_x;
                ix += step_x;
            } else {
                t_y += dt_y;
                iy += step_y;
            }
        }
    }

    /// Where the unit ray from inside the arena meets the backdrop: distance and panorama coordinate.
    pub(crate) fn backdrop_hit(&self, o: P2, d: P2) -> (f64, f64) {
        let [x0, y0, x1, y1] = self.backdrop_box;
        let tx = if d[0] > 0.0 {
            (x1 - o[0]) / d[0]
        } else if d[0] < 0.0 {
            (x0 - o[0]) / d[0]
        } else {
            f64::INFINITY
        };
        let ty = if d[1] > 0.0 {
            (y1 - o[1]) / d[1]
        } else if d[1] < 0.0 {
            (y0 - o[1]) / d[1]
        } else {
            f64::INFINITY
        };
        let t = tx.min(ty).max(0.0);
        let p = [o[0] + t * d[0], o[1] + t * d[1]];
        let (wx, wy) = (x1 - x0, y1 - y0);
        let s = if tx < ty {
            if d[0] > 0.0 {
                wx + (p[1] - y0)
            } else {
                2.0 * wx + wy + (y1 - p[1])
            }
        } else if d[1] > 0.0 {
            wx + wy + (x1 - p[0])
        } else {
            p[0] - x0
        };
        (t, s)
    }

    /// Billboard hits along the unit ray: `(t, index, u in metres from the board's left end)`.
    pub(crate) fn billboard_hits(&self, o: P2, d: P2, out: &mut Vec<(f64, usize, f64)>) {
        out.clear();
        for (k, b) in self.billboards.iter().enumerate() {
            let e = sub(b.b, b.a);
            let den = cross(d, e);
            if den.abs() < 1e-14 {
                continue;
            }
            let ao = sub(b.a, o);
            let t = cross(ao, e) / den;
            let s = cross(ao, d) / den;
            if t > 1e-6 && (0.0..=1.0).contains(&s) {
                out.push((t, k, s * dot(e, e).sqrt()));
            }
        }
    }
}

impl Grid {
    fn new(walls: &[WallSegment], bb: [f64; 4], cell: f64) -> Self {
        let origin = [bb[0] - cell, bb[1] - cell];
        let nx = ((bb[2] - origin[0]) / cell).ceil() as usize + 2;
        let ny = ((bb[3] - origin[1]) / cell).ceil() as usize + 2;
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        let idx = |v: f64, o: f64, n: usize| (((v - o) / cell).floor().max(0.0) as usize).min(n - 1);
        for (k, w) in walls.iter().enumerate() {
            let (i0, i1) = (idx(w.a[0].min(w.b[0]), origin[0], nx), idx(w.a[0].max(w.b[0]), origin[0], nx));
            let (j0, j1) = (idx(w.a[1].min(w.b[1]), origin[1], ny), idx(w.a[1].max(w.b[1]), origin[1], ny));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    lists[j * nx + i].push(k as u32);
                }
            }
        }
        let mut start = Vec::with_capacity(nx * ny + 1);
        let mut items = Vec::new();
        for l in &lists {
            start.push(items.len() as u32);
            items.extend_from_slice(l);
        }
        start.push(items.len() as u32);
        Grid { origin, cell, nx, ny, start, items }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn maze_is_enclosed_and_aliased() {
        let w = World::irat_maze(&WorldParams::default(), 3);
        let (distinct, slots) = w.texture_counts();
        let shared = 1.0 - distinct as f64 / slots as f64;
        assert!(slots > 40 && (0.04..0.2).contains(&shared), "{distinct}/{slots}");
        assert!(w.billboards().len() >= 4, "{}", w.billboards().len());
        // From the middle of a road, every direction hits a wall within the corridor scale or so.
        let o = [0.9, 0.26];
        for k in 0..360 {
            let a = (k as f64).to_radians();
            let hit = w.cast(o, [a.cos(), a.sin()], 10.0);
            assert!(hit.is_some(), "ray {k}° escapes");
        }
        let side = w.cast(o, [0.0, 1.0], 10.0).unwrap();
        assert!(side.t > 0.05 && side.t < 0.25, "{}", side.t);
    }
}
