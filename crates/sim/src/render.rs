//! The column ray caster: one ray per image column, a pinhole projection of walls, billboards,
//! floor and backdrop, then the sensor (gain, pixel noise).
use crate::config::CameraParams;
use crate::geometry::P2;
use crate::textures::{Rgb, BACKDROP_HEIGHT};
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

/// Renders the view from `pose` (x, y on the floor; θ the heading) without sensor noise.
pub fn render(world: &World, pose: Pose2, camera: &Camera) -> RgbImage {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let f = camera.focal();
    let (cx, cy) = (f64::from(camera.width) / 2.0, f64::from(camera.height) / 2.0);
    let hc = camera.height_m;
    let wall_h = world.params().wall_height;
    let o = [pose.x, pose.y];
    let mut buf = vec![[0f32; 3]; w * h];
    let mut boards = Vec::new();
    for c in 0..w {
        let dxn = (cx - (c as f64 + 0.5)) / f;
        let ang = pose.theta + dxn.atan();
        let d = [ang.cos(), ang.sin()];
        let cosd = 1.0 / (1.0 + dxn * dxn).sqrt();
        let (tb, s) = world.backdrop_hit(o, d);
        let depth_b = tb * cosd;
        let hit = world.cast(o, d, tb);
        // Wall span of this column.
        let (mut y_top, mut y_bot, mut wall_t) = (cy + f * hc / depth_b, cy + f * hc / depth_b, tb);
        let mut wall = None;
        if let Some(hw) = hit {
            let depth = hw.t * cosd;
            let (tex, ul) = world.wall_texture(hw.wall, hw.u);
            let zt = f64::from(tex.top_at(ul)).min(wall_h);
            y_top = cy - f * (zt - hc) / depth;
            y_bot = cy + f * hc / depth;
            wall_t = hw.t;
            let n = world.walls[hw.wall as usize].normal;
            let shade = (0.80 + 0.22 * (n[0] * LIGHT[0] + n[1] * LIGHT[1])) as f32;
            let fog = (1.0 - (-hw.t / 5.0).exp()) as f32;
            wall = Some((tex, tex.bitmap.column(ul), depth, shade, fog));
        }
        world.billboard_hits(o, d, &mut boards);
        boards.sort_by(|a, b| b.0.total_cmp(&a.0));
        let bd_fog = (1.0 - (-tb / 8.0).exp()) as f32;
        let bd_col = world.backdrop.column(s as f32);
        for r in 0..h {
            let rr = r as f64 + 0.5;
            let mut col = if rr < y_top {
                let z = (hc + (cy - rr) * depth_b / f).min(f64::from(BACKDROP_HEIGHT) - 0.01);
                mixc(world.backdrop.sample_column(bd_col, z as f32), HAZE, 0.4 * bd_fog)
            } else if rr < y_bot {
                match wall {
                    Some((tex, col, depth, shade, fog)) => {
                        let z = (hc + (cy - rr) * depth / f).max(0.0);
                        let t = tex.bitmap.sample_column(col, z as f32);
                        mixc([t[0] * shade, t[1] * shade, t[2] * shade], HAZE, 0.5 * fog)
                    }
                    None => [0.0; 3],
                }
            } else {
                let df = f * hc / (rr - cy);
                let t = df / cosd;
                let p = [o[0] + t * d[0], o[1] + t * d[1]];
                let bb = world.backdrop_box;
                let mut c = world.floor.sample((p[0] - bb[0]) as f32, (p[1] - bb[1]) as f32);
                // Glossy road: the far floor picks up a bluish sheen, and the wall base reflects.
                let gloss = ((df - 0.08) / 1.6).clamp(0.0, 0.45) as f32;
                c = mixc(c, [0.36, 0.40, 0.48], gloss);
                if let Some((tex, col, depth, shade, _)) = wall {
                    let mirror = 2.0 * y_bot - rr;
                    if mirror > y_top {
                        let z = (hc + (cy - mirror) * depth / f).max(0.0);
                        let t = tex.bitmap.sample_column(col, z as f32);
                        let k = 0.28 * (1.0 - ((rr - y_bot) / (y_bot - y_top + 1.0)) as f32).max(0.0);
                        c = mixc(c, [t[0] * shade, t[1] * shade, t[2] * shade], k);
                    }
                }
                c
            };
            for &(bt, k, bu) in &boards {
                let b = &world.billboards[k];
                let depth = bt * cosd;
                let top = cy - f * (b.height - hc) / depth;
                let bot = cy + f * hc / depth;
                if rr >= top && rr < bot && (bt < wall_t || rr < y_top) {
                    let z = hc + (cy - rr) * depth / f;
                    let t = b.texture.sample(bu as f32, z as f32);
                    col = mixc(t, HAZE, 0.4 * (1.0 - (-bt / 5.0).exp()) as f32);
                }
            }
            buf[r * w + c] = col;
        }
    }
    let mut img = RgbImage::new(camera.width, camera.height);
    for (px, c) in img.pixels_mut().zip(&buf) {
        *px = image::Rgb([to8(c[0]), to8(c[1]), to8(c[2])]);
    }
    img
}

fn to8(v: f32) -> u8 {
    (v * 255.0).round().clamp(0.0, 255.0) as u8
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

/// Applies gain and Gaussian pixel noise (per channel) to `img`.
pub fn apply_sensor(img: &mut RgbImage, s: &SensorDraw) {
    let table = noise_table();
    let mut k = s.offset as usize % NOISE_TABLE;
    for v in img.iter_mut() {
        let x = f32::from(*v) * s.gain + s.sigma * table[k];
        *v = x.round().clamp(0.0, 255.0) as u8;
        k += 1;
        if k == NOISE_TABLE {
            k = 0;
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
