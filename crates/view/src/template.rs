//! Building a view template from an image: OpenRatSLAM `LocalViewMatch::convert_view_to_view_template`
//!, steps 1–3).
use crate::{Channels, Image, Params, ViewError};

/// Borrowed 8-bit pixels, rows packed: one grey byte or three colour bytes per pixel. Colour order does not
/// matter here (the template sums the three channels), so a decoder's RGB output is used as it is.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pixels<'a> {
    /// The pixel bytes, `width · height · bytes_per_pixel`.
    pub data: &'a [u8],
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// 3 (colour, any channel order) or 1 (grey).
    pub colour: bool,
}

impl<'a> Pixels<'a> {
    /// The pixels of `image`.
    pub fn of(image: &'a Image) -> Self {
        Pixels {
            data: image.data(),
            width: image.width(),
            height: image.height(),
            colour: image.channels() == Channels::Bgr,
        }
    }

    fn row(&self, y: usize) -> &'a [u8] {
        let w = self.width as usize * if self.colour { 3 } else { 1 };
        &self.data[y * w..(y + 1) * w]
    }
}

/// The crop and block sizes for one full-size image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Geometry {
    /// Crop origin, full-size pixels.
    pub x_min: u32,
    /// Crop origin, full-size pixels.
    pub y_min: u32,
    /// Block width `bx = (x_max − x_min) / X` (integer division), full-size pixels.
    pub bx: u32,
    /// Block height `by = (y_max − y_min) / Y` (integer division), full-size pixels.
    pub by: u32,
    /// Template width `X`.
    pub x_size: usize,
    /// Template height `Y`.
    pub y_size: usize,
}

impl Geometry {
    /// Resolves the crop of `params` for a `width × height` image (`-1` maxima = the image size).
    ///
    /// # Errors
    /// [`ViewError::ImageSmallerThanCrop`] or [`ViewError::CropSmallerThanTemplate`].
    pub fn new(params: &Params, width: u32, height: u32) -> Result<Self, ViewError> {
        let resolve = |max: i32, size: u32| if max < 0 { size } else { max as u32 };
        let (x_min, y_min) = (params.image_crop_x_min.max(0) as u32, params.image_crop_y_min.max(0) as u32);
        let (x_max, y_max) = (resolve(params.image_crop_x_max, width), resolve(params.image_crop_y_max, height));
        if x_max > width || y_max > height || x_min >= x_max || y_min >= y_max {
            return Err(ViewError::ImageSmallerThanCrop { width, height, x_min, x_max, y_min, y_max });
        }
        let (bx, by) = ((x_max - x_min) / params.template_x_size, (y_max - y_min) / params.template_y_size);
        if bx == 0 || by == 0 {
            return Err(ViewError::CropSmallerThanTemplate {
                crop_width: x_max - x_min,
                crop_height: y_max - y_min,
                template_x_size: params.template_x_size,
                template_y_size: params.template_y_size,
            });
        }
        Ok(Geometry {
            x_min,
            y_min,
            bx,
            by,
            x_size: params.template_x_size as usize,
            y_size: params.template_y_size as usize,
        })
    }

    /// Pixels of one template.
    pub fn len(&self) -> usize {
        self.x_size * self.y_size
    }
}

/// For each block along one axis, the pixels of a `1/scale` image that overlap it and by how many full-size
/// pixels: block `i` covers full-size `[min + i·b, min + (i+1)·b)`, reduced pixel `k` covers
/// `[k·scale, (k+1)·scale)`, and the weight is the length of their overlap (an integer).
fn axis_weights(min: u32, block: u32, blocks: usize, scale: u32) -> Vec<Vec<(usize, u64)>> {
    (0..blocks as u32)
        .map(|i| {
            let (a, b) = (min + i * block, min + (i + 1) * block);
            (a / scale..=(b - 1) / scale)
                .map(|k| (k as usize, u64::from(b.min((k + 1) * scale) - a.max(k * scale))))
                .collect()
        })
        .collect()
}

/// Step 1, grey conversion and subsampling: template pixel `(i, j)` is
///
/// ```text
/// v = Σ_{x,y ∈ block(i,j)} (B + G + R) / (3 · 255 · bx · by)      (grey image: Σ grey / (255 · bx · by))
/// ```
///
/// over the `bx × by` block at `(x_min + i·bx, y_min + j·by)`, so `v ∈ [0, 1]`; remainder columns and rows of
/// the crop are dropped. For a `1/scale` decode each reduced pixel stands for the `scale × scale` full-size
/// pixels it was decoded from and is weighted by its overlap with the block (exact for `scale = 1`).
///
/// Unlike OpenRatSLAM, whose zeroing loop `for (unsigned int i; …)` leaves `i` uninitialised (so the previous
/// frame can leak in scaled by `1/(255·bx·by)`), every sum starts from zero.
pub(crate) fn grey_blocks(image: Pixels<'_>, scale: u32, g: &Geometry) -> Result<Vec<f64>, ViewError> {
    if scale == 0 {
        return Err(ViewError::InvalidScale { scale });
    }
    let xw = axis_weights(g.x_min, g.bx, g.x_size, scale);
    let yw = axis_weights(g.y_min, g.by, g.y_size, scale);
    let (k_lo, k_hi) = (xw[0][0].0, xw[g.x_size - 1].last().map_or(0, |w| w.0) + 1);
    let last_row = yw[g.y_size - 1].last().map_or(0, |w| w.0);
    let bpp = if image.colour { 3 } else { 1 };
    if k_hi > image.width as usize
        || last_row >= image.height as usize
        || image.data.len() < image.width as usize * image.height as usize * bpp
    {
        // only reachable when a reduced image does not match its stated full size
        return Err(ViewError::ImageSmallerThanCrop {
            width: image.width * scale,
            height: image.height * scale,
            x_min: g.x_min,
            x_max: g.x_min + g.bx * g.x_size as u32,
            y_min: g.y_min,
            y_max: g.y_min + g.by * g.y_size as u32,
        });
    }
    let norm = 3.0 * 255.0 * f64::from(g.bx) * f64::from(g.by);
    let mut column_sums = vec![0u64; k_hi - k_lo];
    let mut out = Vec::with_capacity(g.len());
    for rows in &yw {
        column_sums.fill(0);
        for &(y, wy) in rows {
            let row = image.row(y);
            if image.colour {
                for (sum, p) in column_sums.iter_mut().zip(row[3 * k_lo..3 * k_hi].chunks_exact(3)) {
                    *sum += wy * u64::from(u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2]));
                }
            } else {
                for (sum, &p) in column_sums.iter_mut().zip(&row[k_lo..k_hi]) {
                    *sum += wy * 3 * u64::from(p);
                }
            }
        }
        out.extend(xw.iter().map(|cols| {
            let s: u64 = cols.iter().map(|&(x, wx)| wx * column_sums[x - k_lo]).sum();
            s as f64 / norm
        }));
    }
    Ok(out)
}

/// Step 2, global normalisation (only if `vt_normalisation = n > 0`): `v ← clip(v · n / mean(v), 0, 1)`.
/// An all-black view (mean 0) is left as it is, where OpenRatSLAM would divide by zero.
pub(crate) fn normalise_global(v: &mut [f64], n: f64) {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    if n > 0.0 && mean > 0.0 {
        for x in v.iter_mut() {
            *x = (*x * n / mean).clamp(0.0, 1.0);
        }
    }
}

/// Step 3, patch normalisation (only if `vt_patch_normalise = k > 0`): with `μ`, `σ` the mean and
/// (population) standard deviation of the `(2k+1)²` window around each pixel, indices clamped to the
/// template's edges,
///
/// ```text
/// v ← clip(((v − μ)/σ + 3) / 6, 0, 1),   or v ← 0.5 if σ < vt_min_patch_normalisation_std
/// ```
///
/// (OpenRatSLAM computes every window on a copy of the input; so does this.) A flat window (`σ < 1e-12`)
/// also becomes `0.5`; in OpenRatSLAM with the default minimum 0 it is `0/0 = NaN`, which its
/// `max(0, min(1, NaN))` turns into 1.
pub(crate) fn normalise_patches(v: &mut [f64], x_size: usize, y_size: usize, k: usize, min_std: f64) {
    let src = v.to_vec();
    let total = ((2 * k + 1) * (2 * k + 1)) as f64;
    let window = |x: usize, y: usize| {
        let clamp = |c: isize, n: usize| c.clamp(0, n as isize - 1) as usize;
        let (x, y, k) = (x as isize, y as isize, k as isize);
        (y - k..=y + k).flat_map(move |py| (x - k..=x + k).map(move |px| (clamp(px, x_size), clamp(py, y_size))))
    };
    for y in 0..y_size {
        for x in 0..x_size {
            let mean = window(x, y).map(|(px, py)| src[px + py * x_size]).sum::<f64>() / total;
            let var = window(x, y).map(|(px, py)| (src[px + py * x_size] - mean).powi(2)).sum::<f64>() / total;
            let std = var.sqrt();
            v[x + y * x_size] = if std < min_std.max(1e-12) {
                0.5
            } else {
                (((src[x + y * x_size] - mean) / std + 3.0) / 6.0).clamp(0.0, 1.0)
            };
        }
    }
}

/// Steps 1–3 on one image: the template's values in `[0, 1]` (row-major, `X·Y`) and their mean.
pub(crate) fn build(
    image: Pixels<'_>,
    scale: u32,
    params: &Params,
    g: &Geometry,
) -> Result<(Vec<f64>, f64), ViewError> {
    let v = grey_blocks(image, scale, g)?;
    Ok(normalise(v, params, g))
}

/// Steps 2–3 on the grey block means `v` of step 1: the template's values and their mean.
pub(crate) fn normalise(mut v: Vec<f64>, params: &Params, g: &Geometry) -> (Vec<f64>, f64) {
    if params.vt_normalisation > 0.0 {
        normalise_global(&mut v, params.vt_normalisation);
    }
    if params.vt_patch_normalise > 0 {
        let k = params.vt_patch_normalise as usize;
        normalise_patches(&mut v, g.x_size, g.y_size, k, params.vt_min_patch_normalisation_std);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v, mean)
}

/// Fixed-point unit of stored templates: `q = round(v · ONE)`.
pub(crate) const ONE: f64 = 65535.0;

/// Quantises template values to 16-bit fixed point, `q = round(65535 · v)`, the form templates are stored and
/// compared in.
///
/// The rounding error is at most `0.5/65535 ≈ 7.6e-6` per pixel, so a match error moves by less than that
/// (8-bit `round(255 · v)` moved best errors on the real frames by up to 2e-4 and flipped a decision at
/// 0.02996 vs 0.03001; see `tests/real_frames.rs`).
pub(crate) fn quantise(v: &[f64]) -> Vec<u16> {
    v.iter().map(|&x| (x.clamp(0.0, 1.0) * ONE).round() as u16).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(x: u32, y: u32) -> Params {
        Params { template_x_size: x, template_y_size: y, image_crop_y_max: -1, ..Params::default() }
    }

    #[test]
    fn block_means_drop_remainders() {
        // 5×3 bgr image, template 2×1: bx = 2, by = 3, column 4 dropped
        let mut data = Vec::new();
        for y in 0..3u8 {
            for x in 0..5u8 {
                data.extend([10 * x + y, 10 * x + y, 10 * x + y + 3]);
            }
        }
        let img = Image::new(5, 3, Channels::Bgr, data).unwrap();
        let p = params(2, 1);
        let g = Geometry::new(&p, 5, 3).unwrap();
        assert_eq!((g.bx, g.by), (2, 3));
        let v = grey_blocks(Pixels::of(&img), 1, &g).unwrap();
        // block 0: x 0..2, grey = 10x + y + 1 → mean over x∈{0,1}, y∈{0,1,2} = 5 + 1 + 1 = 7
        assert!((v[0] - 7.0 / 255.0).abs() < 1e-12, "{}", v[0] * 255.0);
        // block 1: x 2..4 → 25 + 1 + 1 = 27
        assert!((v[1] - 27.0 / 255.0).abs() < 1e-12);
        let mono = Image::new(2, 2, Channels::Mono, vec![0, 255, 51, 102]).unwrap();
        let v = grey_blocks(Pixels::of(&mono), 1, &Geometry::new(&params(1, 1), 2, 2).unwrap()).unwrap();
        assert!((v[0] - 0.4).abs() < 1e-12);
    }

    #[test]
    fn reduced_image_weights_cover_each_block() {
        // block 7 px wide from 0 at scale 2: pixels 0,1,2 (2 each), 3 (1)
        let w = axis_weights(0, 7, 2, 2);
        assert_eq!(w[0], vec![(0, 2), (1, 2), (2, 2), (3, 1)]);
        assert_eq!(w[1], vec![(3, 1), (4, 2), (5, 2), (6, 2)]);
        // a uniform reduced image gives the same value as a uniform full image
        let p = params(2, 2);
        let g = Geometry::new(&p, 14, 14).unwrap();
        let full = Image::new(14, 14, Channels::Mono, vec![90; 196]).unwrap();
        let half = Image::new(7, 7, Channels::Mono, vec![90; 49]).unwrap();
        assert_eq!(grey_blocks(Pixels::of(&full), 1, &g).unwrap(), grey_blocks(Pixels::of(&half), 2, &g).unwrap());
    }

    #[test]
    fn global_normalisation_hand_case() {
        let mut v = vec![0.1, 0.2, 0.3, 0.6]; // mean 0.3
        normalise_global(&mut v, 0.45);
        let expected = [0.15, 0.3, 0.45, 0.9];
        for (a, b) in v.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{v:?}");
        }
        let mut v = vec![0.1, 0.9]; // mean 0.5, ×1.5 clips
        normalise_global(&mut v, 0.75);
        assert!((v[0] - 0.15).abs() < 1e-12 && v[1] == 1.0);
    }

    #[test]
    fn patch_normalisation_hand_case() {
        // 3×1 template [0, 0.3, 0.6], k = 1: windows with clamped edges
        //  x=0: {0, 0, 0.3, 0, 0, 0.3, 0, 0, 0.3} → μ = 0.1, σ = √(0.02) = 0.141421
        //  x=1: {0, 0.3, 0.6}×3 → μ = 0.3, σ = √0.06 = 0.244949 → v = (0/σ + 3)/6 = 0.5
        let mut v = vec![0.0, 0.3, 0.6];
        normalise_patches(&mut v, 3, 1, 1, 0.0);
        let e0 = ((0.0 - 0.1) / 0.02f64.sqrt() + 3.0) / 6.0; // 0.382149
        let e2 = ((0.6 - 0.5) / 0.02f64.sqrt() + 3.0) / 6.0; // 0.617851
        assert!((v[0] - e0).abs() < 1e-12 && (v[0] - 0.382149).abs() < 1e-6, "{v:?}");
        assert!((v[1] - 0.5).abs() < 1e-12);
        assert!((v[2] - e2).abs() < 1e-12);
        // flat patches (σ below the minimum) become 0.5
        let mut v = vec![0.2, 0.2, 0.9];
        normalise_patches(&mut v, 3, 1, 0, 0.01);
        assert_eq!(v, vec![0.5, 0.5, 0.5]); // k=0: σ = 0 everywhere
    }

    #[test]
    fn crop_errors_name_sizes() {
        let e = Geometry::new(&Params::default(), 416, 100).unwrap_err().to_string();
        assert!(e.contains("416×100") && e.contains("150"), "{e}");
        let e = Geometry::new(&params(60, 20), 50, 240).unwrap_err().to_string();
        assert!(e.contains("50×240") && e.contains("60×20"), "{e}");
    }
}
