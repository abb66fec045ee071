//! The column ray caster: one ray per image column, a pinhole projection of walls, billboards,
//! floor and backdrop, then the sensor (gain, pixel noise).
use crate::config::CameraParams;
use crate::fastmath::{self, unit_to_u8};
use crate::geometry::P2;
use crate::textures::{Bitmap, Column, Rgb, BACKDROP_HEIGHT};
use crate::world::World;
use cogmap_core::Pose2;
use image::RgbImage;
use std::sync::OnceLock;

/// Pinhole camera looking along the robot's heading, optical axis parallel to the floor.
///
/// ```text
/// f = (W/2) / tan(hfov/2),  c_x = W/2,  c_y = H/2
/// column c → ray angle  θ + atan((c_x − c − ½) / f)
/// a point at depth d and height z → row  c_y − f·(z − h_cam)/d
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, radians.
    pub hfov: f64,
    /// Height of the optical centre above the floor, metres.
    pub height_m: f64,
}

impl From<&CameraParams> for Camera {
    fn from(p: &CameraParams) -> Self {
        Camera { width: p.width, height: p.height, hfov: p.hfov_deg.to_radians(), height_m: p.height_m }
    }
}

impl Default for Camera {
    fn default() -> Self {
        Camera::from(&CameraParams::default())
    }
}

impl Camera {
    /// Focal length, pixels.
    pub fn focal(&self) -> f64 {
        f64::from(self.width) / 2.0 / (self.hfov / 2.0).tan()
    }
}

/// Light direction for the wall shading (unit, in the floor plane).
const LIGHT: P2 = [0.53, 0.85];
/// Colour the far scene fades to.
const HAZE: Rgb = [0.52, 0.58, 0.64];

fn mixc(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

/// What one image column sees: its ray, the backdrop behind it, the wall span and the billboards
/// in front, everything that is the same for all rows of the column.
struct ColumnView<'w> {
    /// Unit ray direction in the floor plane.
    d: P2,
    /// `cos` of the angle between the ray and the optical axis (depth = distance · cosd).
    cosd: f64,
    /// Backdrop depth, its bilinear column and its haze weight.
    depth_b: f64,
    bd_col: Column,
    bd_haze: f32,
    /// Rows `[y_top, y_bot)` show the wall (empty without a wall hit).
    y_top: f64,
    y_bot: f64,
    wall: Option<WallView<'w>>,
    /// Billboards hit, farthest first (a nearer one paints over a farther one).
    boards: Vec<BoardView<'w>>,
}

/// The wall piece a column hits.
#[derive(Clone, Copy)]
struct WallView<'w> {
    bitmap: &'w Bitmap,
    col: Column,
    depth: f64,
    shade: f32,
    fog: f32,
}

/// A billboard a column hits: its row span and texture column.
struct BoardView<'w> {
    bitmap: &'w Bitmap,
    col: Column,
    depth: f64,
    top: f64,
    bot: f64,
    /// Nearer than the wall of the column (else it shows only above the wall).
    in_front: bool,
    haze: f32,
}

/// The camera constants every pixel uses.
#[derive(Clone, Copy)]
struct Optics {
    f: f64,
    cx: f64,
    cy: f64,
    hc: f64,
}

/// Casts the ray of column `c` and collects what it sees (the wall, the backdrop, billboards).
fn column_view<'w>(
    world: &'w World,
    o: P2,
    theta: f64,
    c: usize,
    op: Optics,
    hits: &mut Vec<(f64, usize, f64)>,
) -> ColumnView<'w> {
    let Optics { f, cx, cy, hc } = op;
    let dxn = (cx - (c as f64 + 0.5)) / f;
    let ang = theta + dxn.atan();
    let d = [ang.cos(), ang.sin()];
    let cosd = 1.0 / (1.0 + dxn * dxn).sqrt();
    let (tb, s) = world.backdrop_hit(o, d);
    let depth_b = tb * cosd;
    let (mut y_top, mut y_bot, mut wall_t) = (cy + f * hc / depth_b, cy + f * hc / depth_b, tb);
    let mut wall = None;
    if let Some(hw) = world.cast(o, d, tb) {
        let depth = hw.t * cosd;
        let (tex, ul) = world.wall_texture(hw.wall, hw.u);
        let zt = f64::from(tex.top_at(ul)).min(world.params().wall_height);
        y_top = cy - f * (zt - hc) / depth;
        y_bot = cy + f * hc / depth;
        wall_t = hw.t;
        let n = world.walls[hw.wall as usize].normal;
        let shade = (0.80 + 0.22 * (n[0] * LIGHT[0] + n[1] * LIGHT[1])) as f32;
        let fog = (1.0 - (-hw.t / 5.0).exp()) as f32;
        wall = Some(WallView { bitmap: &tex.bitmap, col: tex.bitmap.column(ul), depth, shade, fog });
    }
    world.billboard_hits(o, d, hits);
    hits.sort_by(|a, b| b.0.total_cmp(&a.0));
    let boards = hits
        .iter()
        .map(|&(bt, k, bu)| {
            let b = &world.billboards[k];
            let depth = bt * cosd;
            BoardView {
                bitmap: &b.texture,
                col: b.texture.column(bu as f32),
                depth,
                top: cy - f * (b.height - hc) / depth,
                bot: cy + f * hc / depth,
                in_front: bt < wall_t,
                haze: 0.4 * (1.0 - (-bt / 5.0).exp()) as f32,
            }
        })
        .collect();
    let bd_haze = 0.4 * (1.0 - (-tb / 8.0).exp()) as f32;
    ColumnView { d, cosd, depth_b, bd_col: world.backdrop.column(s as f32), bd_haze, y_top, y_bot, wall, boards }
}

/// The colour of the wall texel at image row `rr` (a row centre, possibly mirrored below the wall).
#[inline]
fn wall_texel(w: &WallView, op: Optics, rr: f64) -> Rgb {
    let z = (op.hc + (op.cy - rr) * w.depth / op.f).max(0.0);
    let t = w.bitmap.sample_column(&w.col, z as f32);
    [t[0] * w.shade, t[1] * w.shade, t[2] * w.shade]
}

/// The colour of row `rr` of column `v`: the nearest billboard covering it, else backdrop, wall or
/// floor. `floor_row` is `(f·h_cam / (rr − c_y), gloss)` of the row.
#[inline]
fn pixel(world: &World, o: P2, v: &ColumnView, op: Optics, rr: f64, floor_row: (f64, f32)) -> Rgb {
    let Optics { f, cy, hc, .. } = op;
    if let Some(b) = v.boards.iter().rev().find(|b| rr >= b.top && rr < b.bot && (b.in_front || rr < v.y_top)) {
        let z = hc + (cy - rr) * b.depth / f;
        return mixc(b.bitmap.sample_column(&b.col, z as f32), HAZE, b.haze);
    }
    if rr < v.y_top {
        let z = (hc + (cy - rr) * v.depth_b / f).min(f64::from(BACKDROP_HEIGHT) - 0.01);
        return mixc(world.backdrop.sample_column(&v.bd_col, z as f32), HAZE, v.bd_haze);
    }
    if rr < v.y_bot {
        return match &v.wall {
            Some(w) => mixc(wall_texel(w, op, rr), HAZE, 0.5 * w.fog),
            None => [0.0; 3],
        };
    }
    let (df, gloss) = floor_row;
    let t = df / v.cosd;
    let p = [o[0] + t * v.d[0], o[1] + t * v.d[1]];
    let bb = world.backdrop_box;
    // Glossy road: the far floor picks up a bluish sheen, and the wall base reflects.
    let mut c = mixc(world.floor.sample((p[0] - bb[0]) as f32, (p[1] - bb[1]) as f32), [0.36, 0.40, 0.48], gloss);
    if let Some(w) = &v.wall {
        let mirror = 2.0 * v.y_bot - rr;
        if mirror > v.y_top {
            let k = 0.28 * (1.0 - ((rr - v.y_bot) / (v.y_bot - v.y_top + 1.0)) as f32).max(0.0);
            c = mixc(c, wall_texel(w, op, mirror), k);
        }
    }
    c
}

/// Renders the view from `pose` (x, y on the floor; θ the heading) without sensor noise.
pub fn render(world: &World, pose: Pose2, camera: &Camera) -> RgbImage {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let f = camera.focal();
    let op = Optics { f, cx: f64::from(camera.width) / 2.0, cy: f64::from(camera.height) / 2.0, hc: camera.height_m };
    let o = [pose.x, pose.y];
    // The floor distance and gloss of each row (used below the horizon only).
    let floor_rows: Vec<(f64, f32)> = (0..h)
        .map(|r| {
            let df = f * op.hc / (r as f64 + 0.5 - op.cy);
            (df, ((df - 0.08) / 1.6).clamp(0.0, 0.45) as f32)
        })
        .collect();
    let mut buf = vec![0f32; w * h * 3];
    let mut hits = Vec::new();
    for c in 0..w {
        let v = column_view(world, o, pose.theta, c, op, &mut hits);
        for (r, &floor_row) in floor_rows.iter().enumerate() {
            let k = (r * w + c) * 3;
            buf[k..k + 3].copy_from_slice(&pixel(world, o, &v, op, r as f64 + 0.5, floor_row));
        }
    }
    let mut img = RgbImage::new(camera.width, camera.height);
    for (px, &v) in img.iter_mut().zip(&buf) {
        *px = unit_to_u8(v);
    }
    img
}

/// Size of the shared table of standard-normal samples used for pixel noise (a prime).
const NOISE_TABLE: usize = 1_048_573;

fn noise_table() -> &'static [f32] {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..NOISE_TABLE)
            .map(|k| {
                // Box–Muller on two hashed uniforms: deterministic without an RNG.
                let u1 = (crate::noise::mix(k as u64 * 2 + 1) >> 11) as f64 / (1u64 << 53) as f64;
                let u2 = (crate::noise::mix(k as u64 * 2 + 2) >> 11) as f64 / (1u64 << 53) as f64;
                ((-2.0 * (u1.max(1e-300)).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
            })
            .collect()
    })
}

/// The sensor of one frame: its gain and where its pixel noise starts in the shared noise table.
/// Drawn in advance, in frame order, from the run's RNG, so that frames can render in parallel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorDraw {
    /// Multiplicative gain, ≈ 1 ± 5 %.
    pub gain: f32,
    /// Pixel noise σ, 8-bit levels.
    pub sigma: f32,
    /// Offset into the noise table.
    pub offset: u32,
}

/// Applies gain and Gaussian pixel noise (per channel) to `img`:
/// `v ← clamp(round(v·gain + σ·n_k), 0, 255)`, `n_k` the noise table from `offset` on (wrapping).
pub fn apply_sensor(img: &mut RgbImage, s: &SensorDraw) {
    let table = noise_table();
    let mut k = s.offset as usize % NOISE_TABLE;
    let mut rest: &mut [u8] = img;
    // Contiguous runs of the table, so that the per-value loop has no wrap test and vectorises.
    while !rest.is_empty() {
        let n = rest.len().min(NOISE_TABLE - k);
        let (run, tail) = rest.split_at_mut(n);
        sensor_run(run, &table[k..k + n], s);
        rest = tail;
        k = (k + n) % NOISE_TABLE;
    }
}

/// [`apply_sensor`] over one run of values and noise samples.
fn sensor_run(values: &mut [u8], noise: &[f32], s: &SensorDraw) {
    let (gain, sigma) = (s.gain, s.sigma);
    // |v·gain + σ·n| < 2^23 for every v ≤ 255 and |n| ≤ 9 (the table's bound): then the integer
    // rounding below is exactly `f32::round` (half away from zero) and needs no range test.
    if gain.is_finite() && sigma.is_finite() && 255.0 * gain.abs() + 9.0 * sigma.abs() < 8.0e6 {
        for (v, &n) in values.iter_mut().zip(noise) {
            let x = f32::from(*v) * gain + sigma * n;
            let i = x as i32;
            let d = x - i as f32;
            let r = i + i32::from(d >= 0.5) - i32::from(d <= -0.5);
            *v = r.clamp(0, 255) as u8;
        }
    } else {
        for (v, &n) in values.iter_mut().zip(noise) {
            *v = fastmath::round(f32::from(*v) * gain + sigma * n).clamp(0.0, 255.0) as u8;
        }
    }
}

/// A top view of the arena for `/overhead/camera/image/compressed`: corridors dark, walls and the
/// outside sand-coloured, the robot a red disc with a heading tick. `background` comes from
/// [`overhead_background`].
pub fn render_overhead(world: &World, background: &RgbImage, pose: Pose2) -> RgbImage {
    let mut img = background.clone();
    let (scale, ox, oy) = overhead_transform(world, img.width(), img.height());
    let (px, py) = (ox + pose.x * scale, oy - pose.y * scale);
    let r = 0.04 * scale;
    let (w, h) = (img.width() as i64, img.height() as i64);
    for j in (py - r - 1.0) as i64..=(py + r + 1.0) as i64 {
        for i in (px - r - 1.0) as i64..=(px + r + 1.0) as i64 {
            if i >= 0 && j >= 0 && i < w && j < h && ((i as f64 - px).powi(2) + (j as f64 - py).powi(2)) <= r * r {
                img.put_pixel(i as u32, j as u32, image::Rgb([220, 30, 30]));
            }
        }
    }
    for k in 0..(2.0 * r) as i64 {
        let (i, j) = ((px + k as f64 * pose.theta.cos()) as i64, (py - k as f64 * pose.theta.sin()) as i64);
        if i >= 0 && j >= 0 && i < w && j < h {
            img.put_pixel(i as u32, j as u32, image::Rgb([255, 255, 255]));
        }
    }
    img
}

fn overhead_transform(world: &World, w: u32, h: u32) -> (f64, f64, f64) {
    let [x0, y0, x1, y1] = world.bounds();
    let scale = (f64::from(w) / (x1 - x0)).min(f64::from(h) / (y1 - y0));
    let ox = (f64::from(w) - (x1 - x0) * scale) / 2.0 - x0 * scale;
    let oy = f64::from(h) - (f64::from(h) - (y1 - y0) * scale) / 2.0 + y0 * scale;
    (scale, ox, oy)
}

/// The static part of the top view (`width × height`), computed once per world.
pub fn overhead_background(world: &World, width: u32, height: u32) -> RgbImage {
    let (scale, ox, oy) = overhead_transform(world, width, height);
    let half = world.params().corridor_width / 2.0;
    RgbImage::from_fn(width, height, |i, j| {
        let p = [(f64::from(i) + 0.5 - ox) / scale, (oy - f64::from(j) - 0.5) / scale];
        let d = world.distance_to_roads(p);
        if d < half {
            image::Rgb([40, 42, 48])
        } else if d < half + 0.01 {
            image::Rgb([150, 120, 85])
        } else {
            image::Rgb([200, 170, 120])
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sensor as first written: one `f32::round` per value, the table index wrapping.
    fn reference_sensor(img: &mut RgbImage, s: &SensorDraw) {
        let table = noise_table();
        let mut k = s.offset as usize % NOISE_TABLE;
        for v in img.iter_mut() {
            *v = (f32::from(*v) * s.gain + s.sigma * table[k]).round().clamp(0.0, 255.0) as u8;
            k = (k + 1) % NOISE_TABLE;
        }
    }

    #[test]
    fn sensor_matches_the_per_value_reference_and_the_noise_bound_holds() {
        let max = noise_table().iter().fold(0f32, |m, &n| m.max(n.abs()));
        assert!(max > 4.0 && max <= 9.0, "{max}");
        let img = RgbImage::from_fn(416, 240, |i, j| image::Rgb([(i % 256) as u8, (j * 7 % 256) as u8, 255]));
        // Offsets that wrap around the table end; σ from the default to one that overflows 0..255;
        // a gain and σ so large that the exact fallback path runs.
        for (offset, gain, sigma) in
            [(7, 1.0, 3.0), (NOISE_TABLE as u32 - 1000, 1.04, 3.0), (u32::MAX, 0.95, 80.0), (3, 1e5, 1e6)]
        {
            let s = SensorDraw { gain, sigma, offset };
            let (mut a, mut b) = (img.clone(), img.clone());
            apply_sensor(&mut a, &s);
            reference_sensor(&mut b, &s);
            assert!(a == b, "offset {offset} gain {gain} sigma {sigma}");
            assert!(a != img);
        }
    }
}
