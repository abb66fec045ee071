//! # cogmap-view: local view cells
//!
//! The second node of the architecture (Zeng et al., §2; OpenRatSLAM's `ratslam_lv`): every camera image is
//! turned into a small grey *view template* and compared with the templates learned so far; the answer is
//! the id of the matching template, or a new id if the view is unfamiliar. cogmap reuses OpenRatSLAM's
//! local view match exactly with the iRat settings as [`Params::default`].
//!
//! ## Principal types
//! - [`Params`]: OpenRatSLAM's `[ratslam]` `image_crop_*`, `template_*_size` and `vt_*` keys, same names.
//! - [`LocalViewCells`]: the stored templates and the matcher. [`LocalViewCells::observe`] takes a decoded
//!   [`Image`]; [`LocalViewCells::observe_compressed`] takes a `sensor_msgs/CompressedImage` payload and is the
//!   fast path. Both return a [`ViewMatch`] `{ id, relative_rad, error, is_new }`.
//!   [`LocalViewCells::side_by_side`] draws the view and its match for the viewer.
//! - [`ViewPreparer`] → [`PreparedView`] → [`LocalViewCells::observe_prepared`]: the same match split in two.
//!   Decoding and steps 1–3 need only the parameters, so a `ViewPreparer` (one per thread) can prepare views
//!   ahead on worker threads while the matcher takes them in order; the answers are exactly those of
//!   `observe_compressed` (`cogmap-io` does this for bags).
//! - [`input`]: [`decode_compressed`] (JPEG, PNG) and [`from_raw`] (raw `bgr8`, `rgb8`, `bgra8`, `rgba8`,
//!   `mono8`) into an [`Image`] (`Bgr` or `Mono` bytes).
//! - [`reference::ReferenceCells`]: a literal `f64` transcription of OpenRatSLAM, the yardstick for tests and
//!   benchmarks.
//!
//! ## The match, per image
//! 1. Grey block means `v = Σ(B+G+R) / (3·255·bx·by)` over a `template_x_size × template_y_size` grid of
//!    `bx × by` blocks (integer sizes, remainders dropped) inside the crop. iRat, 416×240: crop rows 0–149,
//!    `bx = 6`, `by = 7`, so 360×140 pixels are used.
//! 2. Optional global normalisation, 3. optional patch normalisation (both off for iRat).
//! 4. Compare with every stored template whose mean is within `vt_match_threshold + 0.005`: mean absolute
//!    difference of the central `X − 2·shift` columns over the shifts `−shift..=shift` (iRat: 52×20 pixels,
//!    9 shifts), or over all circular offsets if panoramic (then `relative_rad = o/X·2π`).
//! 5. Best error `≤ vt_match_threshold` (0.03): that template; otherwise a new template, ids 0, 1, 2, …
//!
//! ## Speed, and what it changes
//! Templates are stored contiguously as 16-bit fixed point, `q = round(65535·v)`, and compared as integer sums
//! of absolute differences (8-lane blocks the compiler vectorises). The answer is exactly OpenRatSLAM's
//! (smallest error, ties to the earlier template and offset); three exact shortcuts get there sooner: the
//! previous view's template is tried first, a lower bound on each candidate's sum (`Σ|Σa − Σb|` over rows,
//! then over 8-column segments) skips candidates that cannot win, and each sum stops once it exceeds the best
//! so far. The mean pre-filter uses the unquantised means, as OpenRatSLAM does.
//!
//! Measured in `tests/real_frames.rs` on the iRat frames: over 2400 pairs of perturbed real views the best
//! error differs from the `f64` computation by at most 7e-7 (mean 1.6e-7), and a 120-view sequence makes the
//! same decisions as [`reference::ReferenceCells`]. One byte per pixel (`round(255·v)`) was tried first:
//! it moved errors by up to 2e-4 and flipped a decision (0.02996 vs 0.03001), hence 16 bits.
//!
//! [`LocalViewCells::observe_compressed`] decodes 8-bit YCbCr and grey JPEG at full size with zune-jpeg
//! (single-threaded, SIMD inverse DCT), into a buffer reused from frame to frame; other JPEG variants (CMYK
//! is refused with an error) go to jpeg-decoder, and decoder panics become errors. Against jpeg-decoder's full
//! decode of the same JPEG, zune-jpeg moves template pixels by 0.00008 on average (max 0.0016) on the real
//! frames (`tests/real_frames.rs`). Until December 2026 the fast path was jpeg-decoder at 1/2 scale in the
//! DCT domain (mean 0.0010, max 0.012 from the full decode): its entropy decoding is as slow as a full
//! decode, and above 128 output columns it hands the inverse DCT to threads it spawns for every image, which
//! cost more than the decode (about 14 s of system time over the 17 311 frames of the synthetic bag). The
//! reduced decode stays available through [`input::decode_compressed_scaled`] (1/2: mean 0.0010, max 0.012;
//! 1/4: 0.0043, max 0.086; 1/8: 0.014, max 0.20).
//!
//! `cargo bench -p cogmap-view --bench match` times every step on the real frames against the `f64`
//! transcription. On the shared 2-core development machine (load ≈ 3.5; decode figures are the CPU of the
//! whole process, since jpeg-decoder uses other threads): zune-jpeg full size 0.64 ms per frame, jpeg-decoder
//! 1/2 scale 1.06 ms and full size 1.20 ms (libjpeg-turbo 2.1, measured outside the crate on the synthetic
//! bag's frames: 0.45 ms at 1/2, 0.32 ms when stopped after the crop's rows); template build 0.055 ms at full
//! size; compare with 1000 stored templates ≈ 0.09 ms, 6.5× faster than the `f64` transcription; the whole
//! frame from JPEG bytes ≈ 0.77 ms, most of it the JPEG entropy decoding.
//!
//! ## Deviations from OpenRatSLAM
//! - The zeroing loop `for (unsigned int i; …)` of `convert_view_to_view_template` leaves `i` uninitialised,
//!   so a previous frame can leak in (by about 1e-4); this crate zeroes every sum and does not reproduce it.
//! - OpenRatSLAM reads any encoding other than `bgr8` as single-channel bytes; this crate converts `rgb8`,
//!   `bgra8`, `rgba8` and rejects 16-bit and other encodings with an error (see [`input`]).
//! - A flat patch in patch normalisation becomes 0.5 (OpenRatSLAM: `0/0 = NaN`, clipped to 1); an all-black
//!   view under global normalisation stays black (OpenRatSLAM divides by zero).
//! - The crop maximum `-1` is resolved per image (OpenRatSLAM fixes it at the first image's size).
//!
//! ## Example
//! ```
//! use cogmap_view::{Channels, Image, LocalViewCells, Params};
//!
//! // A 416×240 grey test card: vertical bars whose brightness depends on the column.
//! let card = |offset: u32| {
//!     let data = (0..240u32).flat_map(|_| (0..416u32).map(move |x| (((x + offset) / 13) * 37 % 256) as u8));
//!     Image::new(416, 240, Channels::Mono, data.collect()).unwrap()
//! };
//! let mut cells = LocalViewCells::new(Params::default())?;
//! let first = cells.observe(&card(0))?;
//! assert_eq!((first.id, first.is_new), (0, true));
//! // The same card moved by one template column (6 px) is recognised at a shift.
//! let again = cells.observe(&card(6))?;
//! assert_eq!((again.id, again.is_new), (0, false));
//! assert!(again.error < 0.03);
//! // A uniformly brighter scene is new.
//! let bright = Image::new(416, 240, Channels::Mono, vec![230; 416 * 240])?;
//! assert_eq!(cells.observe(&bright)?.id, 1);
//! // The viewer image: view | match, 4× upscaled, bgr8.
//! let picture = cells.side_by_side(4).unwrap();
//! assert_eq!((picture.width(), picture.height()), (121 * 4, 80));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod cells;
mod error;
mod image;
pub mod input;
mod jpeg;
mod params;
mod prepare;
pub mod reference;
mod template;

pub use cells::{LocalViewCells, ViewMatch};
pub use error::ViewError;
pub use image::{Channels, Image};
pub use input::{
    check_compressed, check_size, decode_compressed, from_raw, DecodeError, ScaledImage, MAX_IMAGE_PIXELS,
    MAX_IMAGE_SIDE,
};
pub use params::{DecodeScale, Params, MAX_TEMPLATE_PIXELS};
pub use prepare::{PreparedView, ViewPreparer};
