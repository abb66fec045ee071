//! Turning ROS image payloads into an [`Image`]: `sensor_msgs/CompressedImage` (JPEG, PNG) and raw
//! `sensor_msgs/Image`.
//!
//! What OpenRatSLAM does: `main_lv.cpp` receives images through `image_transport` (the iRat launch file
//! selects `compressed`), which decodes them into the encoding named in the format string. It then treats
//! `encoding == "bgr8"` as colour and **any other encoding as single-channel**, reading `width·height` bytes;
//! an `rgb8` image is therefore read as a wrong-sized grey image, and a `mono16` one as garbage. cogmap
//! instead converts `rgb8`, `bgra8`, `rgba8` (and OpenCV's `8UC3`/`8UC1`) properly, takes `mono8` as grey,
//! and rejects every other encoding (16-bit, float, Bayer, YUV) with [`DecodeError::UnsupportedEncoding`].
//! Since the template uses `(B+G+R)/3`, channel order only matters for the viewer image.
use crate::{Channels, Image};
use zune_core::bytestream::ZCursor;

/// Why an image payload could not be decoded. Messages name the format or encoding and the sizes.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The payload is empty.
    #[error("compressed image (format {format:?}) has no data")]
    Empty {
        /// The message's format string.
        format: String,
    },
    /// Neither the magic bytes nor the format string say JPEG or PNG.
    #[error("compressed image format {format:?} is neither JPEG nor PNG (first bytes {magic:02x?}, {len} bytes)")]
    UnknownFormat {
        /// The message's format string.
        format: String,
        /// Up to the first 8 bytes of the payload.
        magic: Vec<u8>,
        /// Payload length, bytes.
        len: usize,
    },
    /// The JPEG decoder failed (corrupt or truncated data).
    #[error("JPEG image (format {format:?}, {len} bytes) is corrupt: {message}")]
    Jpeg {
        /// The message's format string.
        format: String,
        /// Payload length, bytes.
        len: usize,
        /// The decoder's message.
        message: String,
    },
    /// The PNG decoder failed (corrupt or truncated data).
    #[error("PNG image (format {format:?}, {len} bytes) is corrupt: {message}")]
    Png {
        /// The message's format string.
        format: String,
        /// Payload length, bytes.
        len: usize,
        /// The decoder's message.
        message: String,
    },
    /// The compressed image decodes to a pixel format the view cells do not take (16-bit, CMYK).
    #[error("compressed image (format {format:?}, {width}×{height}) has pixel format {pixel_format}; only 8-bit grey or colour is supported")]
    UnsupportedPixelFormat {
        /// The message's format string.
        format: String,
        /// The decoder's name for the pixel format.
        pixel_format: String,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// A JPEG whose data does not end with the end-of-image marker `FF D9`: cut short (a half-sent or
    /// truncated frame). Decoders fill the missing part with grey, which would make a wrong template.
    #[error(
        "JPEG image (format {format:?}, {len} bytes) is truncated: it does not end with the end-of-image marker FF D9"
    )]
    Truncated {
        /// The message's format string.
        format: String,
        /// Payload length, bytes.
        len: usize,
    },
    /// The image is larger than [`MAX_IMAGE_SIDE`] or [`MAX_IMAGE_PIXELS`] (from its header, before
    /// decoding), or has a side of 0.
    #[error("image (format {format:?}) is {width}×{height}: {reason}")]
    AbsurdSize {
        /// The message's format string or encoding.
        format: String,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// Which limit it breaks.
        reason: String,
    },
    /// A raw image encoding other than `bgr8`, `rgb8`, `bgra8`, `rgba8`, `mono8`, `8UC1`, `8UC3`.
    #[error("raw image encoding {encoding:?} is not supported (use bgr8, rgb8, bgra8, rgba8 or mono8)")]
    UnsupportedEncoding {
        /// The message's encoding string.
        encoding: String,
    },
    /// Width, height, step and data length do not fit together.
    #[error("{encoding} image {width}×{height} with {len} bytes: {reason}")]
    Size {
        /// The encoding (or pixel layout).
        encoding: String,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// Data length, bytes.
        len: usize,
        /// What does not fit.
        reason: String,
    },
}

/// The two compressed formats that `compressed_image_transport` produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompressedFormat {
    /// JPEG (`"jpeg"`, `"bgr8; jpeg compressed bgr8"`, …).
    Jpeg,
    /// PNG (`"png"`, `"rgb8; png compressed rgb8"`, …).
    Png,
}

const JPEG_MAGIC: &[u8] = &[0xFF, 0xD8, 0xFF];
const PNG_MAGIC: &[u8] = &[0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

/// Which decoder a `CompressedImage` needs.
///
/// The magic bytes decide when they are a JPEG (`FF D8 FF`) or PNG signature, since the data cannot be
/// mislabelled; otherwise the format string decides (`"jpeg"`/`"jpg"` or `"png"` anywhere in it, case
/// insensitive), so a truncated payload still gets the decoder's own error.
///
/// # Errors
/// [`DecodeError::Empty`] or [`DecodeError::UnknownFormat`].
pub fn compressed_format(format: &str, data: &[u8]) -> Result<CompressedFormat, DecodeError> {
    if data.is_empty() {
        return Err(DecodeError::Empty { format: format.to_owned() });
    }
    if data.starts_with(JPEG_MAGIC) {
        return Ok(CompressedFormat::Jpeg);
    }
    if data.starts_with(PNG_MAGIC) {
        return Ok(CompressedFormat::Png);
    }
    let f = format.to_ascii_lowercase();
    if f.contains("jpeg") || f.contains("jpg") {
        Ok(CompressedFormat::Jpeg)
    } else if f.contains("png") {
        Ok(CompressedFormat::Png)
    } else {
        Err(DecodeError::UnknownFormat {
            format: format.to_owned(),
            magic: data[..data.len().min(8)].to_vec(),
            len: data.len(),
        })
    }
}

/// Largest image side accepted, pixels (`4096`): a header claiming more is refused before decoding (the
/// iRat camera sends 416×240; a corrupt header could ask for gigabytes).
pub const MAX_IMAGE_SIDE: u32 = 4096;
/// Largest image accepted, pixels (`4 194 304`, e.g. 2048×2048).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 22;

/// The size limits every decoded image passes: sides `1..=`[`MAX_IMAGE_SIDE`], at most
/// [`MAX_IMAGE_PIXELS`] pixels.
///
/// # Errors
/// [`DecodeError::AbsurdSize`] naming the limit.
pub fn check_size(format: &str, width: u32, height: u32) -> Result<(), DecodeError> {
    let reason = if width == 0 || height == 0 {
        "a side is 0".to_string()
    } else if width.max(height) > MAX_IMAGE_SIDE {
        format!("a side is larger than {MAX_IMAGE_SIDE} pixels (MAX_IMAGE_SIDE)")
    } else if u64::from(width) * u64::from(height) > MAX_IMAGE_PIXELS {
        format!("more than {MAX_IMAGE_PIXELS} pixels (MAX_IMAGE_PIXELS)")
    } else {
        return Ok(());
    };
    Err(DecodeError::AbsurdSize { format: format.to_owned(), width, height, reason })
}

/// `(width, height)` from a JPEG's frame header (SOF0–SOF15), walking the marker segments; `None` if the
/// segments end or break before one.
fn jpeg_frame_size(data: &[u8]) -> Option<(u32, u32)> {
    let mut pos = 2;
    loop {
        if *data.get(pos)? != 0xFF {
            return None;
        }
        while *data.get(pos + 1)? == 0xFF {
            pos += 1; // fill bytes
        }
        let marker = *data.get(pos + 1)?;
        if marker == 0x01 || (0xD0..=0xD7).contains(&marker) {
            pos += 2; // no length
            continue;
        }
        let len = usize::from(u16::from_be_bytes([*data.get(pos + 2)?, *data.get(pos + 3)?]));
        let is_sof = (0xC0..=0xCF).contains(&marker) && !matches!(marker, 0xC4 | 0xC8 | 0xCC);
        if is_sof {
            let h = u16::from_be_bytes([*data.get(pos + 5)?, *data.get(pos + 6)?]);
            let w = u16::from_be_bytes([*data.get(pos + 7)?, *data.get(pos + 8)?]);
            return Some((u32::from(w), u32::from(h)));
        }
        if marker == 0xDA || marker == 0xD9 || len < 2 {
            return None; // scan data (or the end) before any frame header
        }
        pos += 2 + len;
    }
}

/// The one check every compressed payload passes before any decoder sees it (the full-size, fast and
/// reduced-scale paths all call it): which format it is ([`compressed_format`]), and for JPEG that the
/// data is complete — it ends with the end-of-image marker `FF D9` (trailing zero padding allowed) — and
/// that the frame header's size is within [`check_size`]'s limits. The decoders then run in strict mode,
/// so corrupt entropy data is an error too, never a half-grey image.
///
/// # Errors
/// [`DecodeError::Empty`], [`DecodeError::UnknownFormat`], [`DecodeError::Truncated`],
/// [`DecodeError::AbsurdSize`], or [`DecodeError::Jpeg`] for a JPEG without a frame header.
pub fn check_compressed(format: &str, data: &[u8]) -> Result<CompressedFormat, DecodeError> {
    let kind = compressed_format(format, data)?;
    if kind == CompressedFormat::Jpeg && data.starts_with(JPEG_MAGIC) {
        let end = data.len() - data.iter().rev().take_while(|&&b| b == 0).count();
        if !data[..end].ends_with(&[0xFF, 0xD9]) {
            return Err(DecodeError::Truncated { format: format.to_owned(), len: data.len() });
        }
        let (w, h) = jpeg_frame_size(data).ok_or_else(|| DecodeError::Jpeg {
            format: format.to_owned(),
            len: data.len(),
            message: "no frame header (SOF) before the scan data".into(),
        })?;
        check_size(format, w, h)?;
    }
    Ok(kind)
}

/// A decoded image that may be a reduced-scale version of the sent one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScaledImage {
    /// The decoded pixels, `⌈full_width/scale⌉ × ⌈full_height/scale⌉`.
    pub image: Image,
    /// Reduction factor: 1, 2, 4 or 8. Pixel `(i, j)` stands for full-size pixels `[i·scale, (i+1)·scale)`
    /// × `[j·scale, (j+1)·scale)`.
    pub scale: u32,
    /// Width of the full-size image, pixels.
    pub full_width: u32,
    /// Height of the full-size image, pixels.
    pub full_height: u32,
}

/// Decodes a `sensor_msgs/CompressedImage` payload (JPEG or PNG) at full size.
///
/// Colour becomes [`Channels::Bgr`], grey [`Channels::Mono`] (alpha is dropped).
///
/// # Errors
/// Empty, unknown or corrupt data, or a 16-bit/CMYK pixel format; never panics on bad data.
pub fn decode_compressed(format: &str, data: &[u8]) -> Result<Image, DecodeError> {
    decode_compressed_scaled(format, data, |_, _| 1).map(|s| s.image)
}

/// Decodes a `CompressedImage` payload, JPEG at a reduced scale chosen by `choose_scale(full_width,
/// full_height)` (rounded down to 1, 2, 4 or 8).
///
/// At scale 1 JPEG goes through the fast decoder (zune-jpeg, 8-bit YCbCr or grey), and through
/// jpeg-decoder only for what that refuses. A reduced JPEG decode (jpeg-decoder's `Decoder::scale`) keeps
/// only the low-frequency `8/scale × 8/scale` DCT coefficients of each block, which approximates the
/// `scale × scale` box mean of the full decode; since the entropy decoding dominates and zune-jpeg does it
/// about twice as fast, the full zune-jpeg decode is the faster one for 416×240 frames (see the crate docs).
/// PNG is always decoded at full size (`scale = 1`).
///
/// # Errors
/// As [`decode_compressed`].
pub fn decode_compressed_scaled(
    format: &str,
    data: &[u8],
    choose_scale: impl FnOnce(u32, u32) -> u32,
) -> Result<ScaledImage, DecodeError> {
    let kind = check_compressed(format, data)?;
    guarded(format, data, kind, || match kind {
        CompressedFormat::Jpeg => match jpeg_fast_header(data) {
            Some((w, h, _)) => {
                let scale = choose_scale(w, h);
                let mut pixels = Vec::new();
                let fast = if scale <= 1 { decode_jpeg_fast(format, data, &mut pixels)? } else { None };
                match fast {
                    Some((width, height, colour)) => {
                        let image = if colour {
                            Image::new(width, height, Channels::Bgr, rgb_to_bgr(&pixels, 3))?
                        } else {
                            Image::new(width, height, Channels::Mono, pixels)?
                        };
                        Ok(ScaledImage { image, scale: 1, full_width: width, full_height: height })
                    }
                    _ => decode_jpeg(format, data, |_, _| scale),
                }
            }
            None => decode_jpeg(format, data, choose_scale),
        },
        CompressedFormat::Png => {
            let image = decode_png(format, data)?;
            Ok(ScaledImage { full_width: image.width(), full_height: image.height(), image, scale: 1 })
        }
    })
}

/// Runs a decoder under `catch_unwind`: a decoder bug on hostile data must not take the node down, so a
/// panic becomes a corrupt-data error naming the format and length.
pub(crate) fn guarded<T>(
    format: &str,
    data: &[u8],
    kind: CompressedFormat,
    decode: impl FnOnce() -> Result<T, DecodeError>,
) -> Result<T, DecodeError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode)).unwrap_or_else(|_| {
        let (format, len, message) = (format.to_owned(), data.len(), "the decoder panicked".to_owned());
        Err(match kind {
            CompressedFormat::Jpeg => DecodeError::Jpeg { format, len, message },
            CompressedFormat::Png => DecodeError::Png { format, len, message },
        })
    })
}

/// zune-jpeg in strict mode: a premature end, a bad Huffman code or a marker inside the entropy data is an
/// error (by default zune-jpeg logs it and fills the rest of the image with grey).
fn zune_options(colour: bool) -> zune_core::options::DecoderOptions {
    use zune_core::colorspace::ColorSpace;
    zune_core::options::DecoderOptions::default().set_strict_mode(true).jpeg_set_out_colorspace(if colour {
        ColorSpace::RGB
    } else {
        ColorSpace::Luma
    })
}

/// zune-jpeg's decoder over a payload in memory.
type ZuneDecoder<'a> = zune_jpeg::JpegDecoder<ZCursor<&'a [u8]>>;

/// A zune-jpeg decoder for `data` with its headers read, and `(width, height, colour)`, if the JPEG is one
/// that [`decode_jpeg_fast`] takes: 8-bit YCbCr or RGB (`colour`), or grey. `None` for anything else (CMYK,
/// YCCK, headers zune-jpeg refuses).
fn jpeg_fast_decoder(data: &[u8]) -> Option<(ZuneDecoder<'_>, u32, u32, bool)> {
    use zune_core::colorspace::ColorSpace;
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(data), zune_options(true));
    decoder.decode_headers().ok()?;
    let colour = match decoder.input_colorspace()? {
        ColorSpace::YCbCr | ColorSpace::RGB => true,
        ColorSpace::Luma => false,
        _ => return None,
    };
    if !colour {
        decoder.set_options(zune_options(false));
    }
    let (w, h) = decoder.dimensions()?;
    Some((decoder, u32::try_from(w).ok()?, u32::try_from(h).ok()?, colour))
}

/// `(width, height, colour)` of a JPEG that [`decode_jpeg_fast`] takes (see [`jpeg_fast_decoder`]).
fn jpeg_fast_header(data: &[u8]) -> Option<(u32, u32, bool)> {
    jpeg_fast_decoder(data).map(|(_, w, h, colour)| (w, h, colour))
}

/// The fast JPEG decode: zune-jpeg (SIMD inverse DCT and colour conversion, single-threaded), full size, into
/// `out` (resized, so one buffer serves every frame). Returns `(width, height, colour)`: colour pixels are
/// **RGB** bytes (the template sums the channels, so no reordering is needed), grey ones one byte.
///
/// `Ok(None)` when zune-jpeg refuses the headers or the colour space is not 8-bit YCbCr, RGB or grey; the
/// caller then uses jpeg-decoder, whose verdict (and error message) stands. Corrupt entropy data that
/// zune-jpeg's strict mode finds is an error, not a reason to try the more lenient jpeg-decoder. Call it
/// under [`guarded`], after [`check_compressed`].
pub(crate) fn decode_jpeg_fast(
    format: &str,
    data: &[u8],
    out: &mut Vec<u8>,
) -> Result<Option<(u32, u32, bool)>, DecodeError> {
    let Some((mut decoder, w, h, colour)) = jpeg_fast_decoder(data) else { return Ok(None) };
    check_size(format, w, h)?;
    let Some(len) = decoder.output_buffer_size() else { return Ok(None) };
    if len != w as usize * h as usize * if colour { 3 } else { 1 } {
        return Ok(None);
    }
    out.resize(len, 0);
    decoder.decode_into(out).map_err(|e| DecodeError::Jpeg {
        format: format.to_owned(),
        len: data.len(),
        message: e.to_string(),
    })?;
    Ok(Some((w, h, colour)))
}

/// The jpeg-decoder path: every baseline and progressive variant, and the reduced-scale decode.
fn decode_jpeg(
    format: &str,
    data: &[u8],
    choose_scale: impl FnOnce(u32, u32) -> u32,
) -> Result<ScaledImage, DecodeError> {
    let jpeg_err = |e: jpeg_decoder::Error| DecodeError::Jpeg {
        format: format.to_owned(),
        len: data.len(),
        message: e.to_string(),
    };
    let mut decoder = jpeg_decoder::Decoder::new(data);
    decoder.read_info().map_err(jpeg_err)?;
    let info = decoder
        .info()
        .ok_or_else(|| jpeg_err(jpeg_decoder::Error::Format("no frame header after read_info".into())))?;
    let (full_width, full_height) = (u32::from(info.width), u32::from(info.height));
    check_size(format, full_width, full_height)?;
    let channels = match info.pixel_format {
        jpeg_decoder::PixelFormat::RGB24 => Channels::Bgr,
        jpeg_decoder::PixelFormat::L8 => Channels::Mono,
        other => {
            return Err(DecodeError::UnsupportedPixelFormat {
                format: format.to_owned(),
                pixel_format: format!("{other:?}"),
                width: full_width,
                height: full_height,
            })
        }
    };
    let scale = match choose_scale(full_width, full_height) {
        s if s >= 8 => 8,
        s if s >= 4 => 4,
        s if s >= 2 => 2,
        _ => 1,
    };
    let (w, h) = if scale == 1 {
        (full_width, full_height)
    } else {
        let (w, h) =
            decoder.scale(full_width.div_ceil(scale) as u16, full_height.div_ceil(scale) as u16).map_err(jpeg_err)?;
        (u32::from(w), u32::from(h))
    };
    if w != full_width.div_ceil(scale) || h != full_height.div_ceil(scale) {
        return Err(DecodeError::Size {
            encoding: format!("JPEG ({format:?}) at 1/{scale}"),
            width: w,
            height: h,
            len: data.len(),
            reason: format!("expected ⌈{full_width}/{scale}⌉×⌈{full_height}/{scale}⌉"),
        });
    }
    let mut pixels = decoder.decode().map_err(jpeg_err)?;
    if channels == Channels::Bgr {
        for p in pixels.chunks_exact_mut(3) {
            p.swap(0, 2);
        }
    }
    let image = Image::new(w, h, channels, pixels)?;
    Ok(ScaledImage { image, scale, full_width, full_height })
}

fn decode_png(format: &str, data: &[u8]) -> Result<Image, DecodeError> {
    use image::DynamicImage as D;
    let dynamic = image::load_from_memory_with_format(data, image::ImageFormat::Png).map_err(|e| DecodeError::Png {
        format: format.to_owned(),
        len: data.len(),
        message: e.to_string(),
    })?;
    let (width, height) = (dynamic.width(), dynamic.height());
    check_size(format, width, height)?;
    match dynamic {
        D::ImageLuma8(g) => Image::new(width, height, Channels::Mono, g.into_raw()),
        D::ImageLumaA8(g) => {
            Image::new(width, height, Channels::Mono, g.into_raw().chunks_exact(2).map(|p| p[0]).collect())
        }
        D::ImageRgb8(rgb) => Image::new(width, height, Channels::Bgr, rgb_to_bgr(&rgb.into_raw(), 3)),
        D::ImageRgba8(rgba) => Image::new(width, height, Channels::Bgr, rgb_to_bgr(&rgba.into_raw(), 4)),
        other => Err(DecodeError::UnsupportedPixelFormat {
            format: format.to_owned(),
            pixel_format: format!("{:?}", other.color()),
            width,
            height,
        }),
    }
}

/// `[r, g, b(, a)]` pixels → `[b, g, r]`.
fn rgb_to_bgr(src: &[u8], bytes_per_pixel: usize) -> Vec<u8> {
    src.chunks_exact(bytes_per_pixel).flat_map(|p| [p[2], p[1], p[0]]).collect()
}

/// A raw `sensor_msgs/Image` as an [`Image`], rows repacked without the `step` padding.
///
/// Supported encodings: `bgr8`, `rgb8`, `bgra8`, `rgba8` (→ [`Channels::Bgr`], alpha dropped), `mono8`
/// (→ [`Channels::Mono`]), and OpenCV's `8UC3` (taken as BGR) and `8UC1`. See the module doc for how this
/// differs from OpenRatSLAM.
///
/// # Errors
/// [`DecodeError::UnsupportedEncoding`] for any other encoding (e.g. `mono16`), [`DecodeError::Size`] when
/// `step < width·bytes_per_pixel`, a side is 0, or `data` is shorter than `step·(height−1) +
/// width·bytes_per_pixel`.
pub fn from_raw(encoding: &str, width: u32, height: u32, step: u32, data: &[u8]) -> Result<Image, DecodeError> {
    // (bytes per pixel, channels, byte offsets of b, g, r within a pixel)
    let (bpp, channels, bgr) = match encoding {
        "bgr8" | "8UC3" => (3, Channels::Bgr, [0, 1, 2]),
        "rgb8" => (3, Channels::Bgr, [2, 1, 0]),
        "bgra8" => (4, Channels::Bgr, [0, 1, 2]),
        "rgba8" => (4, Channels::Bgr, [2, 1, 0]),
        "mono8" | "8UC1" => (1, Channels::Mono, [0, 0, 0]),
        _ => return Err(DecodeError::UnsupportedEncoding { encoding: encoding.to_owned() }),
    };
    let size_err =
        |reason: String| DecodeError::Size { encoding: encoding.to_owned(), width, height, len: data.len(), reason };
    if width == 0 || height == 0 {
        return Err(size_err("a side is 0".into()));
    }
    check_size(encoding, width, height)?;
    let row = u64::from(width) * bpp as u64;
    if u64::from(step) < row {
        return Err(size_err(format!("step {step} is less than width·{bpp} = {row}")));
    }
    let needed = u64::from(step) * u64::from(height - 1) + row;
    if (data.len() as u64) < needed {
        return Err(size_err(format!("step {step} needs at least {needed} bytes")));
    }
    let (row, step) = (row as usize, step as usize);
    let mut out = Vec::with_capacity(width as usize * height as usize * channels.count());
    for y in 0..height as usize {
        let src = &data[y * step..y * step + row];
        match channels {
            Channels::Mono => out.extend_from_slice(src),
            Channels::Bgr if bgr == [0, 1, 2] && bpp == 3 => out.extend_from_slice(src),
            Channels::Bgr => out.extend(src.chunks_exact(bpp).flat_map(|p| [p[bgr[0]], p[bgr[1]], p[bgr[2]]])),
        }
    }
    Image::new(width, height, channels, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_bytes(rgb: &[u8], w: u32, h: u32) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        image::RgbImage::from_raw(w, h, rgb.to_vec()).unwrap().write_to(&mut out, image::ImageFormat::Png).unwrap();
        out.into_inner()
    }

    #[test]
    fn raw_encodings_become_bgr_or_mono() {
        // 2×1 rgb8 with a padded step of 8
        let img = from_raw("rgb8", 2, 1, 8, &[10, 20, 30, 40, 50, 60, 0, 0]).unwrap();
        assert_eq!((img.channels(), img.data()), (Channels::Bgr, &[30, 20, 10, 60, 50, 40][..]));
        let img = from_raw("bgra8", 1, 2, 4, &[1, 2, 3, 255, 4, 5, 6, 255]).unwrap();
        assert_eq!(img.data(), &[1, 2, 3, 4, 5, 6]);
        let img = from_raw("mono8", 3, 2, 4, &[1, 2, 3, 9, 4, 5, 6]).unwrap();
        assert_eq!((img.channels(), img.data()), (Channels::Mono, &[1, 2, 3, 4, 5, 6][..]));
        let e = from_raw("mono16", 2, 2, 4, &[0; 8]).unwrap_err().to_string();
        assert!(e.contains("mono16"), "{e}");
        let e = from_raw("bgr8", 4, 2, 12, &[0; 20]).unwrap_err().to_string();
        assert!(e.contains("4×2") && e.contains("24") && e.contains("20"), "{e}");
        let e = from_raw("bgr8", 4, 2, 10, &[0; 24]).unwrap_err().to_string();
        assert!(e.contains("step 10"), "{e}");
    }

    #[test]
    fn png_round_trip_and_sniffing() {
        let rgb = [255, 0, 0, 0, 255, 0, 0, 0, 255, 7, 8, 9];
        let png = png_bytes(&rgb, 2, 2);
        for format in ["png", "rgb8; png compressed rgb8", "", "jpeg"] {
            let img = decode_compressed(format, &png).unwrap();
            assert_eq!((img.width(), img.height(), img.channels()), (2, 2, Channels::Bgr));
            assert_eq!(img.data(), &[0, 0, 255, 0, 255, 0, 255, 0, 0, 9, 8, 7]);
        }
    }

    #[test]
    fn grey_jpeg_is_mono_and_16_bit_png_is_rejected() {
        let grey: Vec<u8> = (0..64u8).map(|i| i * 4).collect();
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode(&grey, 8, 8, image::ExtendedColorType::L8)
            .unwrap();
        let img = decode_compressed("mono8; jpeg compressed mono8", &jpeg).unwrap();
        assert_eq!((img.width(), img.height(), img.channels()), (8, 8, Channels::Mono));
        assert!(img.data().iter().zip(&grey).all(|(&a, &b)| a.abs_diff(b) <= 8), "{:?}", img.data());
        let mut png = std::io::Cursor::new(Vec::new());
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 3, vec![1000u16; 6])
            .unwrap()
            .write_to(&mut png, image::ImageFormat::Png)
            .unwrap();
        let e = decode_compressed("16UC1; compressedDepth png", png.get_ref()).unwrap_err();
        assert!(matches!(e, DecodeError::UnsupportedPixelFormat { width: 2, height: 3, .. }), "{e}");
        assert!(e.to_string().contains("L16"), "{e}");
    }

    #[test]
    fn corrupt_data_is_an_error_not_a_panic() {
        assert!(matches!(decode_compressed("jpeg", &[]), Err(DecodeError::Empty { .. })));
        let e = decode_compressed("bgr8; jpeg compressed bgr8", &[0xFF, 0xD8, 0xFF, 0xE0, 0, 1]).unwrap_err();
        assert!(matches!(e, DecodeError::Truncated { len: 6, .. }), "{e}");
        // complete framing but no frame header
        let e = decode_compressed("jpeg", &[0xFF, 0xD8, 0xFF, 0xDA, 0, 2, 0xFF, 0xD9]).unwrap_err();
        assert!(matches!(e, DecodeError::Jpeg { len: 8, .. }) && e.to_string().contains("no frame header"), "{e}");
        let e = decode_compressed("tiff", &[1, 2, 3]).unwrap_err().to_string();
        assert!(e.contains("tiff") && e.contains("3 bytes"), "{e}");
        let png = png_bytes(&[1; 12], 2, 2);
        let e = decode_compressed("png", &png[..png.len() / 2]).unwrap_err();
        assert!(matches!(e, DecodeError::Png { .. }), "{e}");
        // garbage after a JPEG magic, of several lengths
        for n in [3, 10, 100, 1000] {
            let data: Vec<u8> = JPEG_MAGIC.iter().copied().chain((0..n).map(|i| (i * 37 % 251) as u8)).collect();
            assert!(decode_compressed("jpeg", &data).is_err());
        }
    }
}
