//! Steps 1–3 of the match apart from the stored templates: [`ViewPreparer`] turns an image into a
//! [`PreparedView`] using only the parameters, so frames can be prepared on other threads, ahead of the
//! matcher, which must see them in order.
use std::time::Instant;

use crate::input::{check_compressed, decode_compressed_scaled, decode_jpeg_fast, guarded, CompressedFormat};
use crate::jpeg::{self, Cells, Outcome};
use crate::template::{self, Geometry, Pixels};
use crate::{DecodeError, DecodeScale, Image, Params, ScaledImage, ViewError};

/// One view's template, built and quantised, ready for [`LocalViewCells::observe_prepared`]
/// (`Send`: it can be made on a worker thread).
///
/// [`LocalViewCells::observe_prepared`]: crate::LocalViewCells::observe_prepared
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedView {
    /// `X·Y` values `round(65535·v)`, row-major.
    pub(crate) view: Vec<u16>,
    /// `mean(v)` before quantisation (the pre-filter's value).
    pub(crate) mean: f64,
    /// Seconds spent decoding the compressed payload (0 for a decoded image).
    pub(crate) decode_s: f64,
    /// Seconds spent building the template.
    pub(crate) build_s: f64,
    /// `(width, height)` of the full-size image, pixels.
    pub(crate) size: (u32, u32),
}

impl PreparedView {
    /// The template's pixels, `round(65535·v)` row-major `X × Y`.
    pub fn pixels(&self) -> &[u16] {
        &self.view
    }

    /// Mean of the template values in `[0, 1]` (before quantisation).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Wall-clock seconds spent decoding the compressed payload (0 for an already decoded image), on the
    /// thread that prepared it.
    pub fn decode_seconds(&self) -> f64 {
        self.decode_s
    }

    /// Wall-clock seconds spent building the template from the pixels.
    pub fn build_seconds(&self) -> f64 {
        self.build_s
    }

    /// `(width, height)` of the full-size image the view was made from, pixels.
    pub fn image_size(&self) -> (u32, u32) {
        self.size
    }
}

/// Builds [`PreparedView`]s: image decoding and OpenRatSLAM steps 1–3 (grey block means, normalisations,
/// quantisation), which depend on the parameters only.
///
/// `Clone + Send`: give each worker thread its own (it keeps a decode buffer that is reused from frame to
/// frame). The result for a payload is the same whichever preparer makes it, so preparing ahead on several
/// threads and matching in order gives exactly the sequential answers.
#[derive(Debug)]
pub struct ViewPreparer {
    params: Params,
    /// The fast JPEG decoder's output buffer (about 300 KB for 416×240 colour), reused.
    pixels: Vec<u8>,
    /// The template-sized decode's weights for the last image size, reused.
    plan: Option<jpeg::Plan>,
}

impl Clone for ViewPreparer {
    /// The same parameters and a buffer of its own (not a copy of this one's pixels).
    fn clone(&self) -> Self {
        ViewPreparer { params: self.params.clone(), pixels: Vec::new(), plan: None }
    }
}

impl ViewPreparer {
    /// A preparer for `params`.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] if [`Params::validate`] fails.
    pub fn new(params: Params) -> Result<Self, ViewError> {
        params.validate()?;
        Ok(ViewPreparer { params, pixels: Vec::new(), plan: None })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Decodes a `sensor_msgs/CompressedImage` payload and builds its template: the fast path. Every payload
    /// first passes [`check_compressed`] (a JPEG must be complete and of a sane size), then, with
    /// [`DecodeScale::Auto`], a JPEG the template-sized decode takes goes that way; the
    /// rest, 8-bit YCbCr or grey, is decoded at full size by zune-jpeg (strict) into the reused buffer; every
    /// other JPEG by jpeg-decoder, PNG by the `image` crate (see [`crate::input`]). Corrupt data is an error on
    /// every path, never a reason to try a more lenient one.
    ///
    /// # Errors
    /// [`ViewError::Decode`] for empty, truncated, absurdly large, corrupt or unsupported data;
    /// [`ViewError::ImageSmallerThanCrop`] or
    /// [`ViewError::CropSmallerThanTemplate`] if the crop does not fit.
    pub fn compressed(&mut self, format: &str, data: &[u8]) -> Result<PreparedView, ViewError> {
        let t0 = Instant::now();
        let kind = check_compressed(format, data)?;
        if kind == CompressedFormat::Jpeg && self.params.decode_scale == DecodeScale::Auto {
            if let Some(prepared) = self.jpeg_sized(format, data, t0)? {
                return Ok(prepared);
            }
        }
        if kind == CompressedFormat::Jpeg {
            let buffer = &mut self.pixels;
            let fast = guarded(format, data, kind, || decode_jpeg_fast(format, data, buffer))?;
            if let Some((width, height, colour)) = fast {
                let decode_s = t0.elapsed().as_secs_f64();
                let pixels = Pixels { data: &self.pixels[..], width, height, colour };
                let mut prepared = build(&self.params, pixels, 1, width, height)?;
                prepared.decode_s = decode_s;
                return Ok(prepared);
            }
        }
        let decoded = decode_compressed_scaled(format, data, |_, _| 1)?;
        let decode_s = t0.elapsed().as_secs_f64();
        let mut prepared = self.scaled(&decoded)?;
        prepared.decode_s = decode_s;
        Ok(prepared)
    }

    /// The template-sized JPEG decode ([`DecodeScale::Auto`], see [`crate::jpeg`]): `None` for a JPEG it
    /// does not take, which the full decode then handles.
    fn jpeg_sized(&mut self, format: &str, data: &[u8], t0: Instant) -> Result<Option<PreparedView>, ViewError> {
        let (params, plan) = (&self.params, &mut self.plan);
        let mut geometry = None;
        let cells = |width, height| {
            let g = Geometry::new(params, width, height).map_err(|e| e.to_string())?;
            geometry = Some(g);
            Ok(Cells { x0: g.x_min, y0: g.y_min, bx: g.bx, by: g.by, nx: g.x_size, ny: g.y_size })
        };
        let outcome = guarded(format, data, CompressedFormat::Jpeg, || {
            jpeg::block_sums(data, cells, plan).map_err(|e| DecodeError::Jpeg {
                format: format.to_owned(),
                len: data.len(),
                message: e.0,
            })
        });
        let (width, height, sums) = match outcome {
            Ok(Outcome::Sums { width, height, sums }) => (width, height, sums),
            Ok(Outcome::Unsupported(_)) => return Ok(None),
            // the crop does not fit: the full path reports it with its own error
            Err(_) if geometry.is_none() => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        let decode_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let Some(g) = geometry else { return Ok(None) };
        let norm = 3.0 * 255.0 * f64::from(g.bx) * f64::from(g.by);
        let (values, mean) = template::normalise(sums.into_iter().map(|s| s / norm).collect(), params, &g);
        let view = template::quantise(&values);
        Ok(Some(PreparedView { view, mean, decode_s, build_s: t1.elapsed().as_secs_f64(), size: (width, height) }))
    }

    /// Builds the template of a full-size decoded image.
    ///
    /// # Errors
    /// [`ViewError::ImageSmallerThanCrop`], [`ViewError::CropSmallerThanTemplate`].
    pub fn image(&self, image: &Image) -> Result<PreparedView, ViewError> {
        build(&self.params, Pixels::of(image), 1, image.width(), image.height())
    }

    /// Builds the template of a possibly reduced-scale decode; the crop and blocks are those of the full-size
    /// image.
    ///
    /// # Errors
    /// As [`ViewPreparer::image`], and [`ViewError::InvalidScale`] for scale 0.
    pub fn scaled(&self, image: &ScaledImage) -> Result<PreparedView, ViewError> {
        build(&self.params, Pixels::of(&image.image), image.scale, image.full_width, image.full_height)
    }
}

/// Steps 1–3 and quantisation for pixels of a `full_width × full_height` image decoded at `1/scale`.
fn build(
    params: &Params,
    pixels: Pixels<'_>,
    scale: u32,
    full_width: u32,
    full_height: u32,
) -> Result<PreparedView, ViewError> {
    let t0 = Instant::now();
    let g = Geometry::new(params, full_width, full_height)?;
    let (values, mean) = template::build(pixels, scale, params, &g)?;
    let view = template::quantise(&values);
    Ok(PreparedView { view, mean, decode_s: 0.0, build_s: t0.elapsed().as_secs_f64(), size: (full_width, full_height) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Channels, LocalViewCells};

    fn send<T: Send>(_: &T) {}

    #[test]
    fn prepared_views_are_send_and_match_like_observe() {
        let p = Params {
            image_crop_y_max: -1,
            template_x_size: 12,
            template_y_size: 2,
            vt_shift_match: 2,
            ..Params::default()
        };
        let mut preparer = ViewPreparer::new(p.clone()).unwrap();
        let mut direct = LocalViewCells::new(p.clone()).unwrap();
        let mut split = LocalViewCells::new(p).unwrap();
        for level in [10u8, 200, 12, 90, 201] {
            let img = Image::new(12, 2, Channels::Mono, (0..24).map(|i| level.wrapping_add(i)).collect()).unwrap();
            let prepared = preparer.image(&img).unwrap();
            send(&prepared);
            assert_eq!(prepared.pixels().len(), 24);
            assert_eq!(split.observe_prepared(&prepared).unwrap(), direct.observe(&img).unwrap());
        }
        assert_eq!(split.template_count(), 3);
        // a view of other dimensions is refused, not matched
        let other = ViewPreparer::new(Params { template_x_size: 10, ..Params::default() }).unwrap();
        let wrong = other.image(&Image::new(416, 240, Channels::Mono, vec![0; 416 * 240]).unwrap()).unwrap();
        let e = split.observe_prepared(&wrong).unwrap_err().to_string();
        assert!(e.contains("200") && e.contains("24"), "{e}");
        assert!(matches!(preparer.compressed("jpeg", b"not a jpeg"), Err(ViewError::Decode(_))));
    }
}
