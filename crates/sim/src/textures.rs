//! Procedural textures, baked into bitmaps when the world is built: sand walls, the painted
//! backdrop (sky, clouds, palms, bushes), the dark road floor and the landmark billboards.
use crate::fastmath;
use crate::noise::{fbm2, hash1, hash2, mix, value1};

/// Linear RGB colour, components in `[0, 1]`.
pub(crate) type Rgb = [f32; 3];

fn mixc(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}
fn scale(a: Rgb, s: f32) -> Rgb {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// A texture baked on a regular grid of `texel` metres, sampled bilinearly.
#[derive(Debug, Clone)]
pub(crate) struct Bitmap {
    pub w: usize,
    pub h: usize,
    /// Texel size, metres.
    pub texel: f32,
    /// Wrap horizontally (the backdrop panorama) instead of clamping.
    pub wrap: bool,
    /// Column-major (`i·h + j`): the renderer walks image columns, i.e. along texel columns.
    data: Vec<[u8; 3]>,
}

impl Bitmap {
    fn from_fn(w: usize, h: usize, texel: f32, wrap: bool, f: impl Fn(f32, f32) -> Rgb) -> Self {
        let mut data = Vec::with_capacity(w * h);
        for i in 0..w {
            for j in 0..h {
                data.push(to8(f(i as f32 * texel, j as f32 * texel)));
            }
        }
        Bitmap { w, h, texel, wrap, data }
    }

    /// Column index `i` wrapped (panorama) or clamped to the bitmap.
    #[inline]
    fn col_index(&self, i: isize) -> usize {
        (if self.wrap { i.rem_euclid(self.w as isize) } else { i.clamp(0, self.w as isize - 1) }) as usize
    }

    /// Row index `j` clamped to the bitmap.
    #[inline]
    fn row_index(&self, j: isize) -> usize {
        j.clamp(0, self.h as isize - 1) as usize
    }

    /// The texel at resolved indices, as `[0, 1]` colour.
    #[inline(always)]
    fn texel(&self, i: usize, j: usize) -> Rgb {
        let p = self.data[i * self.h + j];
        [UNIT[p[0] as usize], UNIT[p[1] as usize], UNIT[p[2] as usize]]
    }

    fn put(&mut self, i: isize, j: isize, c: Rgb, alpha: f32) {
        let i = if self.wrap { i.rem_euclid(self.w as isize) } else { i };
        if i < 0 || j < 0 || i >= self.w as isize || j >= self.h as isize {
            return;
        }
        let k = i as usize * self.h + j as usize;
        let old = self.data[k];
        let o = [UNIT[old[0] as usize], UNIT[old[1] as usize], UNIT[old[2] as usize]];
        self.data[k] = to8(mixc(o, c, alpha));
    }

    /// The two texel columns and the weight of the second for coordinate `x` metres (bilinear in
    /// x, shared by every row of an image column), wrapped or clamped once.
    #[inline]
    pub fn column(&self, x: f32) -> Column {
        let (i, t) = fastmath::floor_frac(x / self.texel);
        Column { i0: self.col_index(i), i1: self.col_index(i + 1), t }
    }

    /// Bilinear sample at column `col` (from [`Bitmap::column`]) and `y` metres.
    #[inline(always)]
    pub fn sample_column(&self, col: &Column, y: f32) -> Rgb {
        let (j, ty) = fastmath::floor_frac(y / self.texel);
        let (j0, j1) = (self.row_index(j), self.row_index(j + 1));
        let a = mixc(self.texel(col.i0, j0), self.texel(col.i1, j0), col.t);
        let b = mixc(self.texel(col.i0, j1), self.texel(col.i1, j1), col.t);
        mixc(a, b, ty)
    }

    /// Bilinear sample at `(x, y)` metres.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> Rgb {
        self.sample_column(&self.column(x), y)
    }

    /// Paints a soft disc of radius `r` metres at `(x, y)`.
    fn disc(&mut self, x: f32, y: f32, r: f32, c: Rgb) {
        let rt = r / self.texel;
        let (ci, cj) = (x / self.texel, y / self.texel);
        let n = rt.ceil() as isize + 1;
        for dj in -n..=n {
            for di in -n..=n {
                let (i, j) = (ci.floor() as isize + di, cj.floor() as isize + dj);
                let d = ((i as f32 + 0.5 - ci).powi(2) + (j as f32 + 0.5 - cj).powi(2)).sqrt();
                let a = (rt + 0.5 - d).clamp(0.0, 1.0);
                if a > 0.0 {
                    self.put(i, j, c, a);
                }
            }
        }
    }
}

fn to8(c: Rgb) -> [u8; 3] {
    let q = |v: f32| fastmath::round(v.clamp(0.0, 1.0) * 255.0) as u8;
    [q(c[0]), q(c[1]), q(c[2])]
}

/// `k / 255` for every 8-bit level `k` (the texel decoding, one load instead of a division).
static UNIT: [f32; 256] = {
    let mut t = [0f32; 256];
    let mut k = 0;
    while k < 256 {
        t[k] = k as f32 / 255.0;
        k += 1;
    }
    t
};

/// The horizontal part of a bilinear lookup: the two texel columns (wrapped or clamped) and the
/// weight of the second.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Column {
    i0: usize,
    i1: usize,
    t: f32,
}

/// Texel of walls and billboards, metres (1.5 mm: ≈ 4 px at the closest wall, blurred by bilinear sampling).
const WALL_TEXEL: f32 = 0.0015;

/// One sand-wall texture: colour bitmap over `u ∈ [0, piece_length]`, `z ∈ [0, wall_height]`, plus
/// the height of its rough top edge per texel column.
#[derive(Debug, Clone)]
pub(crate) struct WallTexture {
    pub bitmap: Bitmap,
    pub top: Vec<f32>,
}

impl WallTexture {
    pub fn top_at(&self, u: f32) -> f32 {
        let i = ((u / self.bitmap.texel) as usize).min(self.top.len() - 1);
        self.top[i]
    }
}

/// A sand wall: tan with per-texture hue and brightness, large blotches, strata, a darker rocky top
/// band under a rough edge, dark cracks, a shadowed foot and fine grain. All parameters come from
/// `seed`, so two pieces with the same seed look identical (perceptual aliasing on purpose).
pub(crate) fn wall_texture(seed: u64, length: f64, height: f64) -> WallTexture {
    let r = |k: u64| hash1(seed, k as i64);
    let w = (length as f32 / WALL_TEXEL).ceil() as usize + 2;
    let h = (height as f32 / WALL_TEXEL).ceil() as usize + 2;
    let hh = height as f32;
    let bright = 0.72 + 0.34 * r(1);
    let base: Rgb = mixc([0.80, 0.62, 0.42], [0.78, 0.68, 0.50], r(2));
    let base = mixc(base, [0.62, 0.45, 0.33], 0.5 * r(3) * r(3));
    let blotch_scale = 0.02 + 0.07 * r(4);
    let blotch_amp = 0.25 + 0.35 * r(5);
    let strata_f = 40.0 + 120.0 * r(6);
    let strata_amp = 0.15 * r(7);
    let rock_band = 0.25 + 0.3 * r(8);
    let crack_density = 8.0 + 20.0 * r(9);
    let s2 = mix(seed);
    let top: Vec<f32> = (0..w)
        .map(|i| {
            let u = i as f32 * WALL_TEXEL;
            hh * (0.80 + 0.20 * fbm2(s2, u / 0.035, 0.5, 3))
        })
        .collect();
    let top_c = top.clone();
    let bitmap = Bitmap::from_fn(w, h, WALL_TEXEL, false, move |u, z| {
        let i = ((u / WALL_TEXEL) as usize).min(top_c.len() - 1);
        let zt = top_c[i];
        let blotch = fbm2(s2 ^ 1, u / blotch_scale, z / blotch_scale, 3) - 0.5;
        let strata = (z * strata_f + 3.0 * value1(s2 ^ 2, u / 0.05)).sin() * strata_amp;
        let grain = hash2(s2 ^ 3, (u / WALL_TEXEL) as i64, (z / WALL_TEXEL) as i64) - 0.5;
        let mut b = bright * (1.0 + blotch_amp * blotch + strata + 0.12 * grain);
        // Rocky top band: rougher, with darker crevices.
        let band = hh * rock_band;
        if z > zt - band {
            let rock = fbm2(s2 ^ 4, u / 0.006, z / 0.006, 3);
            b *= 0.80 + 0.45 * rock;
            if rock < 0.3 {
                b *= 0.6;
            }
        }
        // Dark vertical cracks at a per-texture density.
        let crack = value1(s2 ^ 5, u * crack_density);
        if crack > 0.88 && z < zt - 0.004 {
            b *= 0.55;
        }
        // Shadowed foot.
        if z < 0.008 {
            b *= 0.55 + 0.45 * z / 0.008;
        }
        scale(base, b)
    });
    WallTexture { bitmap, top }
}

/// Backdrop texel, metres.
const BACKDROP_TEXEL: f32 = 0.004;
/// Height of the painted part of the backdrop, metres; above it the sky keeps its top colour.
pub(crate) const BACKDROP_HEIGHT: f32 = 1.6;

/// The painted backdrop: a panorama `perimeter` metres long (wrapping), `BACKDROP_HEIGHT` tall.
/// Sky gradient with stormy patches, clouds whose density drifts along the wall, a bush band at the
/// bottom and unique palm silhouettes at random spacing; nothing repeats.
pub(crate) fn backdrop(seed: u64, perimeter: f64) -> Bitmap {
    let w = (perimeter as f32 / BACKDROP_TEXEL).ceil() as usize;
    let h = (BACKDROP_HEIGHT / BACKDROP_TEXEL).ceil() as usize + 1;
    let s = mix(seed ^ 0xBAC0);
    let per = perimeter as f32;
    let mut bm = Bitmap::from_fn(w, h, BACKDROP_TEXEL, true, |x, z| {
        // Periodic coordinate so the seam at x = 0 = perimeter is invisible.
        let ang = x / per * std::f32::consts::TAU;
        let rad = per / std::f32::consts::TAU;
        let (cx, cy) = (rad * ang.cos(), rad * ang.sin());
        let g = (z / 0.9).clamp(0.0, 1.0);
        let mut c = mixc([0.80, 0.90, 0.93], [0.30, 0.58, 0.80], g.powf(0.7));
        let storm = fbm2(s, cx / 0.5 + cy * 0.37, cy / 0.5 + z / 0.4, 3);
        c = mixc(c, [0.20, 0.42, 0.52], ((storm - 0.45) * 2.2).clamp(0.0, 0.75));
        let cloudiness = fbm2(s ^ 7, cx / 0.8, cy / 0.8, 2);
        let band = ((z - 0.12) / 0.1).clamp(0.0, 1.0) * ((1.1 - z) / 0.3).clamp(0.0, 1.0);
        let cl = fbm2(s ^ 9, cx / 0.16 + 31.0 + cy / 0.23, z / 0.07, 4);
        let thr = 0.70 - 0.25 * cloudiness;
        if cl > thr && band > 0.0 {
            let a = ((cl - thr) / 0.06).clamp(0.0, 1.0) * band;
            let shade = 0.82 + 0.18 * ((cl - thr) / 0.15).clamp(0.0, 1.0);
            c = mixc(c, scale([0.97, 0.97, 0.99], shade), a);
        }
        // Bushes and grass along the bottom.
        let bush_top = 0.04 + 0.16 * (fbm2(s ^ 11, cx / 0.15, cy / 0.15, 3) - 0.2).max(0.0);
        if z < bush_top {
            let leaf = fbm2(s ^ 13, cx / 0.01, (cy + z) / 0.01, 2);
            c = scale(mixc([0.16, 0.36, 0.14], [0.42, 0.55, 0.22], leaf), 0.65 + 0.5 * leaf);
        }
        c
    });
    // Palms at random spacing: each has its own height, lean, crown and colour.
    let mut x = 0.1f32;
    let mut k = 0i64;
    while x < per - 0.1 {
        let r = |j: i64| hash2(s ^ 17, k, j);
        let height = 0.18 + 0.40 * r(1);
        let lean = (r(2) - 0.5) * 0.12;
        let trunk_w = 0.004 + 0.005 * r(3);
        let base = 0.02 * r(4);
        let steps = (height / 0.002) as usize;
        let trunk_c = scale([0.35, 0.27, 0.20], 0.7 + 0.5 * r(5));
        for i in 0..=steps {
            let t = i as f32 / steps as f32;
            bm.disc(x + lean * t * t, base + height * t, trunk_w * (1.2 - 0.4 * t), trunk_c);
        }
        let (tx, tz) = (x + lean, base + height);
        let fronds = 6 + (r(6) * 5.0) as i64;
        let green = mixc([0.10, 0.38, 0.16], [0.30, 0.55, 0.18], r(7));
        for f in 0..fronds {
            let th = std::f32::consts::PI * (f as f32 + 0.5 * r(20 + f)) / fronds as f32;
            let len = (0.06 + 0.09 * r(8)) * (0.7 + 0.6 * r(40 + f));
            let droop = len * (0.4 + 0.6 * r(60 + f));
            for i in 0..=24 {
                let t = i as f32 / 24.0;
                let fx = tx + len * t * th.cos();
                let fz = tz + len * t * th.sin() * 0.6 - droop * t * t;
                let c = scale(green, 0.75 + 0.4 * value1(s ^ 19, (fx + fz) / 0.004));
                bm.disc(fx, fz, 0.009 * (1.0 - t) + 0.002, c);
            }
        }
        bm.disc(tx, tz - 0.003, 0.005, [0.25, 0.2, 0.1]);
        x += 0.08 + 0.45 * r(9) * r(9) + 0.12 * r(10);
        k += 1;
    }
    bm
}

/// Floor texel, metres.
const FLOOR_TEXEL: f32 = 0.005;

/// The dark road: blue-grey with slow brightness variation, fine grain and a few pale specks.
pub(crate) fn floor(seed: u64, width: f64, height: f64) -> Bitmap {
    let s = mix(seed ^ 0xF100);
    let w = (width as f32 / FLOOR_TEXEL).ceil() as usize + 2;
    let h = (height as f32 / FLOOR_TEXEL).ceil() as usize + 2;
    Bitmap::from_fn(w, h, FLOOR_TEXEL, false, |x, y| {
        let slow = fbm2(s, x / 0.25, y / 0.25, 3);
        let grain = hash2(s ^ 1, (x / FLOOR_TEXEL) as i64, (y / FLOOR_TEXEL) as i64);
        let mut c = scale([0.15, 0.16, 0.19], 0.75 + 0.5 * slow + 0.1 * (grain - 0.5));
        if grain > 0.9975 {
            c = [0.75, 0.75, 0.72];
        }
        c
    })
}

/// A landmark billboard: a unique high-contrast picture (facade with windows, target rings,
/// checkerboard or stripes with a disc) on a light board with a dark frame.
pub(crate) fn billboard(seed: u64, width: f64, height: f64) -> Bitmap {
    let s = mix(seed ^ 0xB111);
    let r = |k: i64| hash1(s, k);
    let w = (width as f32 / WALL_TEXEL).ceil() as usize + 1;
    let h = (height as f32 / WALL_TEXEL).ceil() as usize + 1;
    let (bw, bh) = (width as f32, height as f32);
    let hue: Rgb = [0.2 + 0.8 * r(1), 0.15 + 0.7 * r(2), 0.2 + 0.8 * r(3)];
    let kind = (r(4) * 4.0) as u32;
    let freq = 3.0 + 5.0 * r(5);
    Bitmap::from_fn(w, h, WALL_TEXEL, false, move |x, z| {
        let (u, v) = (x / bw, z / bh);
        if !(0.04..=0.96).contains(&u) || !(0.04..=0.96).contains(&v) {
            return [0.12, 0.12, 0.14];
        }
        let light: Rgb = [0.92, 0.90, 0.84];
        match kind {
            0 => {
                // Facade: rows of windows under a coloured roof band.
                if v > 0.8 {
                    return hue;
                }
                let (wi, wj) = ((u * freq * 1.5).fract(), (v * freq).fract());
                if wi > 0.3 && wi < 0.75 && wj > 0.25 && wj < 0.7 {
                    scale([0.25, 0.3, 0.35], 0.7 + 0.6 * hash2(s, (u * freq * 1.5) as i64, (v * freq) as i64))
                } else {
                    light
                }
            }
            1 => {
                let d = ((u - 0.5).powi(2) + (v - 0.5).powi(2)).sqrt();
                if ((d * freq * 2.0) as i64) % 2 == 0 {
                    hue
                } else {
                    light
                }
            }
            2 => {
                if (((u * freq) as i64) + ((v * freq) as i64)) % 2 == 0 {
                    scale(hue, 0.5)
                } else {
                    light
                }
            }
            _ => {
                let d = ((u - 0.35).powi(2) + (v - 0.6).powi(2)).sqrt();
                if d < 0.2 {
                    [0.1, 0.1, 0.1]
                } else if ((u + v) * freq).fract() < 0.5 {
                    hue
                } else {
                    light
                }
            }
        }
    })
}
