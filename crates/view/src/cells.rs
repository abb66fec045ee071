//! The local view cells: stored templates and the match of each new view against them
//! (OpenRatSLAM `LocalViewMatch::on_image` and `compare`, steps 4–5).
use std::f64::consts::TAU;

use cogmap_core::{angle::wrap_pi, Stamp, ViewTemplate};

use crate::input::ScaledImage;
use crate::prepare::{PreparedView, ViewPreparer};
use crate::template::{self, Geometry, Pixels, ONE};
use crate::{Image, Params, ViewError};

/// The answer for one image: OpenRatSLAM's `{current_id, relative_rad}` plus the match error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewMatch {
    /// Template id: the matched template, or the new one (ids are 0, 1, 2, … in order of creation).
    pub id: u32,
    /// Rotation of the view relative to the matched template, radians in `(−π, π]`; always 0 unless
    /// `vt_panoramic`, and 0 for a new template.
    pub relative_rad: f64,
    /// The best mean absolute difference found over all stored templates and shifts, grey levels in `[0, 1]`;
    /// `f64::INFINITY` when no template was compared (none stored, or all skipped by the mean pre-filter).
    pub error: f64,
    /// Whether this view made a new template (`error > vt_match_threshold`).
    pub is_new: bool,
}

impl ViewMatch {
    /// The `ViewTemplate` message contents for an image stamped `stamp`.
    pub fn to_view_template(&self, stamp: Stamp) -> ViewTemplate {
        ViewTemplate { stamp, id: self.id, relative_rad: self.relative_rad }
    }
}

/// Mean-difference margin of the pre-filter (OpenRatSLAM's `epsilon`).
const PREFILTER_EPSILON: f64 = 0.005;

/// Local view cells: every view template learned so far, and the matcher.
///
/// Templates are stored contiguously, one `u16` per template pixel (`round(65535·v)`, see the
/// [`crate`] docs for why that keeps OpenRatSLAM's decisions), and compared by integer sums of absolute
/// differences with exact shortcuts (previous match first, lower bounds, OpenRatSLAM's early exit).
#[derive(Debug, Clone)]
pub struct LocalViewCells {
    params: Params,
    /// `X·Y` values `round(65535·v)` per template, template after template.
    templates: Vec<u16>,
    /// `mean(v)` of each template, in `[0, 1]` (from the unquantised values, as in OpenRatSLAM).
    means: Vec<f64>,
    /// Non-panoramic only: for each template, offset and row, the sums of the template over the
    /// [`Segments`] of the compared columns (the lower bound's template side).
    segment_sums: Vec<u32>,
    /// Non-panoramic only: for each template and row, the smallest and the largest of its compared-row sums
    /// over the offsets (the first, offset-free lower bound).
    row_ranges: Vec<u32>,
    segments: Segments,
    /// The latest view's template (empty before the first image).
    current: Vec<u16>,
    last: Option<ViewMatch>,
    /// Decodes and builds the templates of [`LocalViewCells::observe_compressed`] (its buffer is reused).
    preparer: ViewPreparer,
}

impl LocalViewCells {
    /// Local view cells with no templates.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] if [`Params::validate`] fails.
    pub fn new(params: Params) -> Result<Self, ViewError> {
        let preparer = ViewPreparer::new(params.clone())?;
        let segments = Segments::new(&params);
        Ok(LocalViewCells {
            preparer,
            params,
            templates: Vec::new(),
            means: Vec::new(),
            segment_sums: Vec::new(),
            row_ranges: Vec::new(),
            segments,
            current: Vec::new(),
            last: None,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    fn template_len(&self) -> usize {
        self.params.template_x_size as usize * self.params.template_y_size as usize
    }

    /// Number of templates stored (the next new template gets this id).
    pub fn template_count(&self) -> usize {
        self.means.len()
    }

    /// Template `id`'s pixels, `round(65535·v)` row-major `X × Y`.
    pub fn template(&self, id: u32) -> Option<&[u16]> {
        let n = self.template_len();
        self.templates.get(id as usize * n..(id as usize + 1) * n)
    }

    /// The latest view's template pixels, `round(65535·v)` (`None` before the first image).
    pub fn current_view(&self) -> Option<&[u16]> {
        (!self.current.is_empty()).then_some(&self.current[..])
    }

    /// The answer for the latest image (`None` before the first image).
    pub fn last_match(&self) -> Option<ViewMatch> {
        self.last
    }

    /// Matches a full-size image (OpenRatSLAM `on_image`): builds its template, compares it with every stored
    /// template and either names the best one or stores it as a new template.
    ///
    /// # Errors
    /// [`ViewError::ImageSmallerThanCrop`], [`ViewError::CropSmallerThanTemplate`]; the state is unchanged.
    pub fn observe(&mut self, image: &Image) -> Result<ViewMatch, ViewError> {
        let view = self.preparer.image(image)?;
        self.observe_prepared(&view)
    }

    /// Matches a possibly reduced-scale decode (see [`crate::input::decode_compressed_scaled`]); the crop and
    /// blocks are those of the full-size image.
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`].
    pub fn observe_scaled(&mut self, image: &ScaledImage) -> Result<ViewMatch, ViewError> {
        let view = self.preparer.scaled(image)?;
        self.observe_prepared(&view)
    }

    /// Decodes a `sensor_msgs/CompressedImage` payload and matches it: the fast path, equal to
    /// [`ViewPreparer::compressed`] followed by [`LocalViewCells::observe_prepared`]. JPEG is decoded at full
    /// size by zune-jpeg (jpeg-decoder for the variants it refuses), PNG by the `image` crate.
    ///
    /// # Errors
    /// [`ViewError::Decode`] for empty, corrupt or unsupported data; otherwise as [`LocalViewCells::observe`].
    pub fn observe_compressed(&mut self, format: &str, data: &[u8]) -> Result<ViewMatch, ViewError> {
        let view = self.preparer.compressed(format, data)?;
        self.observe_prepared(&view)
    }

    /// Matches a view prepared (possibly on another thread) by a [`ViewPreparer`] with the same template size:
    /// steps 4–5 of the match. The answer for a view depends only on the view and the templates stored so far,
    /// so preparing ahead and observing in order gives exactly the answers of [`LocalViewCells::observe`].
    ///
    /// # Errors
    /// [`ViewError::PreparedMismatch`] if the view has another number of pixels than `X·Y`; the state is
    /// unchanged.
    pub fn observe_prepared(&mut self, view: &PreparedView) -> Result<ViewMatch, ViewError> {
        let m = self.recognise_prepared(view)?;
        if m.is_new {
            self.store(&view.view, view.mean);
        }
        self.current.clone_from(&view.view);
        self.last = Some(m);
        Ok(m)
    }

    /// A [`ViewPreparer`] for these cells' parameters, for preparing views on other threads.
    pub fn preparer(&self) -> ViewPreparer {
        self.preparer.clone()
    }

    /// The JPEG decode scale for a `width × height` image: the largest of 1, 2, 4, 8 that is at most half the
    /// smaller block side `min(bx, by)`, so that every block still spans at least 2×2 reduced pixels
    /// (iRat, 416×240: `bx = 6`, `by = 7` → 2). 1 if the crop does not fit (the match then reports the error).
    pub fn jpeg_scale(&self, width: u32, height: u32) -> u32 {
        match Geometry::new(&self.params, width, height) {
            Ok(g) => [8, 4, 2].into_iter().find(|&s| 2 * s <= g.bx.min(g.by)).unwrap_or(1),
            Err(_) => 1,
        }
    }

    /// Steps 1–3 without matching: the template values in `[0, 1]` (row-major `X × Y`, before quantisation)
    /// and their mean, for a full-size or reduced-scale image.
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`].
    pub fn view_values(&self, image: &ScaledImage) -> Result<(Vec<f64>, f64), ViewError> {
        let g = Geometry::new(&self.params, image.full_width, image.full_height)?;
        template::build(Pixels::of(&image.image), image.scale, &self.params, &g)
    }

    /// The answer [`LocalViewCells::observe_scaled`] would give, without storing anything (the template
    /// count, the latest view and [`LocalViewCells::last_match`] are unchanged).
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`].
    pub fn recognise(&self, image: &ScaledImage) -> Result<ViewMatch, ViewError> {
        self.recognise_prepared(&self.preparer.scaled(image)?)
    }

    /// The answer [`LocalViewCells::observe_prepared`] would give, without storing anything (as
    /// [`LocalViewCells::recognise`]).
    ///
    /// # Errors
    /// As [`LocalViewCells::observe_prepared`].
    pub fn recognise_prepared(&self, view: &PreparedView) -> Result<ViewMatch, ViewError> {
        if view.view.len() != self.template_len() {
            return Err(ViewError::PreparedMismatch { found: view.view.len(), expected: self.template_len() });
        }
        Ok(self.answer(self.compare(&view.view, view.mean)))
    }

    /// Stores the view of `image` as a new template without matching it, and returns its id; for restoring
    /// templates of an earlier run, or for building test and benchmark stores. [`LocalViewCells::last_match`]
    /// is unchanged.
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`].
    pub fn add_template(&mut self, image: &ScaledImage) -> Result<u32, ViewError> {
        let v = self.preparer.scaled(image)?;
        Ok(self.store(&v.view, v.mean))
    }

    /// `mean(v)` of template `id`, in `[0, 1]`: with [`LocalViewCells::template`] what
    /// [`LocalViewCells::restore_template`] needs to store the template again.
    pub fn template_mean(&self, id: u32) -> Option<f64> {
        self.means.get(id as usize).copied()
    }

    /// Stores a template saved from [`LocalViewCells::template`] and
    /// [`LocalViewCells::template_mean`] (a restarted node's templates) and returns its id.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] if `pixels` is not `template_x_size × template_y_size` long or
    /// `mean` is not in `[0, 1]`; nothing is stored.
    pub fn restore_template(&mut self, pixels: &[u16], mean: f64) -> Result<u32, ViewError> {
        if pixels.len() != self.template_len() || !(0.0..=1.0).contains(&mean) {
            return Err(ViewError::InvalidParam {
                key: "template",
                reason: format!(
                    "{} pixels with mean {mean}, expected {} pixels with a mean in [0, 1]",
                    pixels.len(),
                    self.template_len()
                ),
            });
        }
        Ok(self.store(pixels, mean))
    }

    fn store(&mut self, view: &[u16], mean: f64) -> u32 {
        if !self.params.vt_panoramic {
            let x = self.params.template_x_size as usize;
            let start = self.segment_sums.len();
            for &o in &self.segments.offsets {
                self.segments.sums(view, x, o, &mut self.segment_sums);
            }
            self.segments.ranges(&self.segment_sums[start..], &mut self.row_ranges);
        }
        self.templates.extend_from_slice(view);
        self.means.push(mean);
        self.means.len() as u32 - 1
    }

    /// Step 5: the best template if its error ≤ `vt_match_threshold`, else the id a new template gets (`n`).
    fn answer(&self, best: Option<Best>) -> ViewMatch {
        let error = best.map_or(f64::INFINITY, |b| b.error);
        match best {
            Some(b) if b.error <= self.params.vt_match_threshold => {
                ViewMatch { id: b.index as u32, relative_rad: b.relative_rad, error, is_new: false }
            }
            _ => ViewMatch { id: self.means.len() as u32, relative_rad: 0.0, error, is_new: true },
        }
    }

    /// Step 4: the best (template, offset) for `view`, as OpenRatSLAM `compare`.
    ///
    /// Templates with `|mean(view) − mean(T)| > vt_match_threshold + 0.005` are skipped. With `s` =
    /// `vt_shift_match`, non-panoramic:
    ///
    /// ```text
    /// cdiff(T, o) = Σ_r Σ_{c=0}^{X−2s−1} |view[r][s+c] − T[r][o+c]|,   o = 0, step, …, ≤ 2s
    /// error = min cdiff / (65535 · (X − 2s) · Y)                         relative_rad = 0
    /// ```
    ///
    /// i.e. the central `X − 2s` columns of the view against `T` shifted by `o − s ∈ [−s, s]`. Panoramic:
    ///
    /// ```text
    /// cdiff(T, o) = Σ_r Σ_{c=0}^{X−1} |view[r][c] − T[r][(c+o) mod X]|,   o = 0, step, …, < X
    /// error = min cdiff / (65535 · X · Y)                                relative_rad = wrap_pi(o/X · 2π)
    /// ```
    ///
    /// The answer is OpenRatSLAM's: the smallest `cdiff`, ties going to the earlier template and offset, so
    /// the order in which the templates are tried does not change it. Four exact shortcuts find it faster,
    /// none of which can drop the winner:
    /// - the template that matched the previous view is tried first, so the best-so-far is small early;
    /// - (non-panoramic) a candidate is skipped when a lower bound of its `cdiff` already exceeds the best so
    ///   far: first `Σ_r dist(Σ_c view, [min_o Σ_c T, max_o Σ_c T])` over whole rows for all offsets at once
    ///   (one contiguous read per template), then per offset `Σ_r |Σ_c view − Σ_c T|` over whole rows, then
    ///   the same over column segments of about 8 (`|Σ a − Σ b| ≤ Σ |a − b|`, the "successive elimination"
    ///   of block matching);
    /// - (non-panoramic) after the previous match, the templates are tried best first, in increasing order
    ///   of that first bound: the likeliest winners come early, so the best so far falls fast, and once the
    ///   next template's bound exceeds it no later one can win;
    /// - the sum over rows stops as soon as it exceeds the best so far (OpenRatSLAM's early exit).
    ///
    /// With [`Params::vt_keep_match`], the previous view's template is compared alone first, and if it still
    /// matches (error `≤ vt_match_threshold`) it is the answer without a search.
    fn compare(&self, view: &[u16], mean: f64) -> Option<Best> {
        let seed = self.last.map(|m| m.id as usize).filter(|&i| i < self.means.len());
        if let (true, Some(seed)) = (self.params.vt_keep_match, seed) {
            let kept = self.search(view, mean, seed, false);
            if kept.is_some_and(|b| b.error <= self.params.vt_match_threshold) {
                return kept;
            }
        }
        self.search(view, mean, seed.unwrap_or(0), true)
    }

    /// The best (template, offset) among `first` and, if `all`, every other stored template.
    fn search(&self, view: &[u16], mean: f64, first: usize, all: bool) -> Option<Best> {
        let p = &self.params;
        let (x, y) = (p.template_x_size as usize, p.template_y_size as usize);
        let n = x * y;
        let prefilter = p.vt_match_threshold + PREFILTER_EPSILON;
        let count = self.means.len();
        let seed = Some(first).filter(|&i| i < count);
        let order = seed.into_iter().chain((0..count).filter(move |&i| all && Some(i) != seed));
        let mut best = Search { sad: u64::MAX, at: None };
        if p.vt_panoramic {
            for index in order.filter(|&i| (mean - self.means[i]).abs() <= prefilter) {
                let t = &self.templates[index * n..(index + 1) * n];
                for o in (0..x).step_by(p.vt_step_match as usize) {
                    let mut cdiff = 0u64;
                    for (vr, tr) in view.chunks_exact(x).zip(t.chunks_exact(x)) {
                        cdiff += u64::from(sad(&vr[..x - o], &tr[o..]) + sad(&vr[x - o..], &tr[..o]));
                        if cdiff > best.sad {
                            break;
                        }
                    }
                    best.offer(cdiff, index, o);
                }
            }
            let (index, o) = best.at?;
            let error = best.sad as f64 / (ONE * n as f64);
            Some(Best { index, relative_rad: wrap_pi(o as f64 / x as f64 * TAU), error })
        } else {
            let s = p.vt_shift_match as usize;
            let w = x - 2 * s;
            let seg = &self.segments;
            let mut view_sums = Vec::with_capacity(seg.per_offset);
            seg.sums(view, x, s, &mut view_sums);
            // every candidate's first bound, then best first (see `compare`); the previous match goes before.
            // Sorted as `bound · 2³² + index` (the bound is below 2³¹, see `bound`; ids are `u32`): one `u64`
            // a candidate sorts faster than a pair.
            let first_bound = |i: usize| range_bound(&view_sums[..y], &self.row_ranges[i * 2 * y..(i + 1) * 2 * y]);
            let passes = |i: usize| (mean - self.means[i]).abs() <= prefilter;
            let mut rest: Vec<u64> = (0..count)
                .filter(|&i| all && Some(i) != seed && passes(i))
                .map(|i| first_bound(i) << 32 | i as u64)
                .collect();
            rest.sort_unstable();
            let rest = rest.into_iter().map(|key| (key >> 32, (key & 0xFFFF_FFFF) as usize));
            let seed = seed.filter(|&i| passes(i)).map(|i| (first_bound(i), i));
            for (lower, index) in seed.into_iter().chain(rest) {
                if lower > best.sad {
                    // not the seed (nothing is found before it); the rest, in increasing order, are past it too
                    break;
                }
                let t = &self.templates[index * n..(index + 1) * n];
                let bounds = &self.segment_sums[index * seg.per_template..(index + 1) * seg.per_template];
                for (&o, tb) in seg.offsets.iter().zip(bounds.chunks_exact(seg.per_offset)) {
                    let (rows, segments) = tb.split_at(y);
                    if bound(&view_sums[..y], rows) > best.sad || bound(&view_sums[y..], segments) > best.sad {
                        continue;
                    }
                    let mut cdiff = 0u64;
                    for (vr, tr) in view.chunks_exact(x).zip(t.chunks_exact(x)) {
                        cdiff += u64::from(sad(&vr[s..s + w], &tr[o..o + w]));
                        if cdiff > best.sad {
                            break;
                        }
                    }
                    best.offer(cdiff, index, o);
                }
            }
            let (index, _) = best.at?;
            let error = best.sad as f64 / (ONE * (w * y) as f64);
            Some(Best { index, relative_rad: 0.0, error })
        }
    }

    /// A `bgr8` picture for the viewer (`LocalView/TemplateImage`): the latest view's template on the left and
    /// the template it matched (itself, if new) on the right, each template pixel drawn as a `scale × scale`
    /// grey square, separated by a `scale`-wide red column: `(2X + 1)·scale × Y·scale` pixels. `None` before
    /// the first image; `scale` 0 is taken as 1.
    pub fn side_by_side(&self, scale: u32) -> Option<Image> {
        let last = self.last?;
        let matched = self.template(last.id)?;
        let (x, y, s) = (self.params.template_x_size, self.params.template_y_size, scale.max(1));
        let mut img = Image::filled((2 * x + 1) * s, y * s, [0, 0, 255]);
        let width = ((2 * x + 1) * s) as usize;
        let (x, s) = (x as usize, s as usize);
        let data = img.data_mut();
        for (panel, t) in [(0, &self.current[..]), (x + 1, matched)] {
            for (i, &q) in t.iter().enumerate() {
                let (tx, ty) = (i % x, i / x);
                for row in ty * s..(ty + 1) * s {
                    let start = 3 * (row * width + (panel + tx) * s);
                    data[start..start + 3 * s].fill(((u32::from(q) + 128) / 257) as u8);
                }
            }
        }
        Some(img)
    }
}

/// The best `(template, offset)` so far and its `cdiff`.
#[derive(Debug, Clone, Copy)]
struct Search {
    sad: u64,
    at: Option<(usize, usize)>,
}

impl Search {
    /// Keeps `(index, o)` if its `cdiff` is smaller, or equal and earlier (OpenRatSLAM's order), so that the
    /// visiting order does not change the answer.
    fn offer(&mut self, cdiff: u64, index: usize, o: usize) {
        if cdiff < self.sad || (cdiff == self.sad && self.at.is_some_and(|at| (index, o) < at)) {
            (self.sad, self.at) = (cdiff, Some((index, o)));
        }
    }
}

/// Column segments of the compared window for the lower bound of [`LocalViewCells::compare`]
/// (non-panoramic): `k = max(1, ⌊(X − 2s)/8⌋)` segments of about 8 columns.
#[derive(Debug, Clone)]
struct Segments {
    /// Segment boundaries within the compared window, `0 = a_0 < … < a_k = X − 2s`.
    bounds: Vec<usize>,
    /// The offsets `o` tried: `0, step, …, ≤ 2s`.
    offsets: Vec<usize>,
    /// `Y + Y · k` sums per offset: the whole compared row, then the segments row by row.
    per_offset: usize,
    /// `per_offset · offsets` sums per template.
    per_template: usize,
}

impl Segments {
    fn new(p: &Params) -> Self {
        let (x, y, s) = (p.template_x_size as usize, p.template_y_size as usize, p.vt_shift_match as usize);
        let w = x.saturating_sub(2 * s).max(1);
        let k = (w / 8).max(1);
        let offsets: Vec<usize> = (0..=2 * s).step_by(p.vt_step_match.max(1) as usize).collect();
        let per_offset = y + y * k;
        Segments {
            bounds: (0..=k).map(|j| j * w / k).collect(),
            per_template: per_offset * offsets.len(),
            offsets,
            per_offset,
        }
    }

    /// Appends, for one template's [`Segments::sums`] over all offsets (`per_template` values), the smallest
    /// and the largest whole-row sum of each row over the offsets: `lo_0, hi_0, lo_1, hi_1, …`.
    fn ranges(&self, template_sums: &[u32], out: &mut Vec<u32>) {
        let y = self.per_offset / self.bounds.len();
        for r in 0..y {
            let row = template_sums.chunks_exact(self.per_offset).map(|o| o[r]);
            out.push(row.clone().min().unwrap_or(0));
            out.push(row.max().unwrap_or(0));
        }
    }

    /// Appends, for the compared window starting at column `start` of `t` (`x` wide), the sum of each row,
    /// then the sums over the segments of every row.
    fn sums(&self, t: &[u16], x: usize, start: usize, out: &mut Vec<u32>) {
        let window =
            |row: &[u16], a: usize, b: usize| row[start + a..start + b].iter().map(|&v| u32::from(v)).sum::<u32>();
        let w = self.bounds[self.bounds.len() - 1];
        out.extend(t.chunks_exact(x).map(|row| window(row, 0, w)));
        for row in t.chunks_exact(x) {
            out.extend(self.bounds.windows(2).map(|ab| window(row, ab[0], ab[1])));
        }
    }
}

/// The winner of [`LocalViewCells::compare`].
#[derive(Debug, Clone, Copy)]
struct Best {
    index: usize,
    relative_rad: f64,
    error: f64,
}

/// Sum of absolute differences of two equally long rows, in 8-lane blocks that the compiler vectorises (a row
/// of 65535s fits `u32` up to 65537 columns).
#[inline]
fn sad(a: &[u16], b: &[u16]) -> u32 {
    let mut lanes = [0u32; 8];
    let (mut ca, mut cb) = (a.chunks_exact(8), b.chunks_exact(8));
    for (x, y) in (&mut ca).zip(&mut cb) {
        for i in 0..8 {
            lanes[i] += u32::from(x[i].abs_diff(y[i]));
        }
    }
    let tail: u32 = ca.remainder().iter().zip(cb.remainder()).map(|(&p, &q)| u32::from(p.abs_diff(q))).sum();
    lanes.iter().sum::<u32>() + tail
}

/// `Σ_r dist(a_r, [lo_r, hi_r])` for the view's row sums `a` and a template's [`Segments::ranges`]: a lower
/// bound of the rows bound `Σ_r |a_r − b_r|` of every offset (each `b_r` lies in its range), so of every
/// offset's `cdiff`.
#[inline]
fn range_bound(a: &[u32], ranges: &[u32]) -> u64 {
    // exact in i32 for the reason given at [`bound`]
    let total: i32 = a
        .iter()
        .zip(ranges.chunks_exact(2))
        .map(|(&v, lh)| (lh[0] as i32 - v as i32).max(0) + (v as i32 - lh[1] as i32).max(0))
        .sum();
    total as u64
}

/// `Σ |a − b|` of two equally long bound vectors. Every sum of a template's values, and so every term and
/// the total, is at most `MAX_TEMPLATE_PIXELS · 65535 < 2³¹` ([`crate::MAX_TEMPLATE_PIXELS`]), so the differences
/// and their sum are exact in `i32` arithmetic, which vectorises without widening (on the iRat templates
/// the whole compare takes a third less time than with `u64`).
#[inline]
fn bound(a: &[u32], b: &[u32]) -> u64 {
    let total: i32 = a.iter().zip(b).map(|(&p, &q)| (p as i32 - q as i32).abs()).sum();
    total as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Channels;
    use std::f64::consts::PI;

    /// A grey image whose template (with `bx = by = 1`) is exactly `f(c, r)`.
    fn image(x: u32, y: u32, f: impl Fn(u32, u32) -> u8) -> Image {
        let data = (0..y).flat_map(|r| (0..x).map(move |c| (c, r))).map(|(c, r)| f(c, r)).collect();
        Image::new(x, y, Channels::Mono, data).unwrap()
    }

    fn small(shift: u32, panoramic: bool) -> Params {
        Params {
            image_crop_y_max: -1,
            template_x_size: 12,
            template_y_size: 2,
            vt_shift_match: shift,
            vt_panoramic: panoramic,
            ..Params::openratslam()
        }
    }

    /// A 12-column ramp pattern with a bright stripe at column `at`.
    fn stripe(at: u32) -> impl Fn(u32, u32) -> u8 {
        move |c, r| if c == at { 200 } else { (10 * ((c + 12 - at) % 12) + r) as u8 }
    }

    #[test]
    fn shifted_image_matches_the_template_with_hand_computed_error() {
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        let first = lv.observe(&image(12, 2, |c, r| (20 * c + r) as u8)).unwrap();
        assert_eq!((first.id, first.is_new, first.error), (0, true, f64::INFINITY));
        // view = template rotated right by one column, plus 2 grey levels everywhere: the central 8 columns
        // view[r][2+c] = T[r][1+c] + 2, so the best offset is o = 1 (shift −1) with error 2/255 = 0.00784
        let m = lv.observe(&image(12, 2, |c, r| (20 * ((c + 11) % 12) + r + 2) as u8)).unwrap();
        assert_eq!((m.id, m.is_new, m.relative_rad), (0, false, 0.0));
        assert!((m.error - 2.0 / 255.0).abs() < 1e-12, "{}", m.error);
        // shifted the other way by two: o = 4, error 0
        let m = lv.observe(&image(12, 2, |c, r| (20 * ((c + 2) % 12) + r) as u8)).unwrap();
        assert_eq!((m.id, m.is_new, m.error), (0, false, 0.0));
        assert_eq!(lv.template_count(), 1);
    }

    #[test]
    fn views_past_the_threshold_make_new_templates_with_consecutive_ids() {
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        let ids: Vec<(u32, bool)> = [0u8, 60, 120, 60, 8, 180]
            .iter()
            .map(|&level| lv.observe(&image(12, 2, |_, _| level)).unwrap())
            .map(|m| (m.id, m.is_new))
            .collect();
        // 8 vs 0: error 8/255 = 0.0314 > 0.03, so new; 60 again matches template 1
        assert_eq!(ids, vec![(0, true), (1, true), (2, true), (1, false), (3, true), (4, true)]);
        // 4 levels above 0 and below 8: 4/255 = 0.0157 to both, the earlier template (0) wins the tie
        let m = lv.observe(&image(12, 2, |_, _| 4)).unwrap();
        assert_eq!((m.id, m.is_new), (0, false));
        assert!((m.error - 4.0 / 255.0).abs() < 1e-12);
        // 7 levels below 60: 7/255 = 0.0275 ≤ 0.03
        let m = lv.observe(&image(12, 2, |_, _| 53)).unwrap();
        assert_eq!((m.id, m.is_new), (1, false));
        assert!((m.error - 7.0 / 255.0).abs() < 1e-12);
    }

    #[test]
    fn integer_bounds_are_exact_up_to_the_largest_template() {
        // the largest sums a template can give: every pixel of a MAX_TEMPLATE_PIXELS template at 65535, in
        // one row or spread over rows, against zeros
        let full = crate::MAX_TEMPLATE_PIXELS * 65535;
        assert_eq!(bound(&[full], &[0]), u64::from(full));
        assert_eq!(bound(&[0, full / 2], &[full / 2, 0]), u64::from(full / 2) * 2);
        assert_eq!(range_bound(&[full], &[0, 0]), u64::from(full));
        assert_eq!(range_bound(&[0], &[full, full]), u64::from(full));
        assert_eq!(range_bound(&[5, 7], &[0, 10, 0, 3]), 4);
    }

    #[test]
    fn mean_prefilter_skips_templates() {
        // T shifted by two columns of a ramp: error 0 at o = 4, but |Δmean| = 20/255 = 0.078 > 0.035
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        lv.observe(&image(12, 2, |c, _| 20 + 10 * c as u8)).unwrap();
        let m = lv.observe(&image(12, 2, |c, _| 40 + 10 * c as u8)).unwrap();
        assert_eq!((m.id, m.is_new, m.error), (1, true, f64::INFINITY));
        // without the ramp's mean change (rotated instead of shifted) the same shift matches
        let m = lv.observe(&image(12, 2, |c, _| 20 + 10 * ((c + 2) % 12) as u8)).unwrap();
        assert_eq!((m.id, m.is_new, m.error), (0, false, 0.0));
    }

    #[test]
    fn panoramic_relative_rad_is_the_circular_offset() {
        let mut lv = LocalViewCells::new(small(0, true)).unwrap();
        lv.observe(&image(12, 2, stripe(0))).unwrap();
        // view[c] = T[(c + o) mod 12] with the stripe at c = 12 − o; o = 3 → 3/12·2π = π/2
        let m = lv.observe(&image(12, 2, stripe(9))).unwrap();
        assert_eq!((m.id, m.is_new, m.error), (0, false, 0.0));
        assert!((m.relative_rad - PI / 2.0).abs() < 1e-12, "{}", m.relative_rad);
        // o = 9 → 3π/2, wrapped to −π/2; o = 6 → π exactly (kept, (−π, π])
        let m = lv.observe(&image(12, 2, stripe(3))).unwrap();
        assert!((m.relative_rad + PI / 2.0).abs() < 1e-12, "{}", m.relative_rad);
        let m = lv.observe(&image(12, 2, stripe(6))).unwrap();
        assert!((m.relative_rad - PI).abs() < 1e-12, "{}", m.relative_rad);
        // with vt_step_match = 2 odd offsets are not tried: o = 3 is missed and the view is new
        let mut lv = LocalViewCells::new(Params { vt_step_match: 2, ..small(0, true) }).unwrap();
        lv.observe(&image(12, 2, stripe(0))).unwrap();
        assert!(lv.observe(&image(12, 2, stripe(9))).unwrap().is_new);
        assert!(!lv.observe(&image(12, 2, stripe(8))).unwrap().is_new);
    }

    #[test]
    fn errors_leave_state_unchanged() {
        let mut lv = LocalViewCells::new(Params::default()).unwrap();
        let e = lv.observe(&image(416, 100, |_, _| 0)).unwrap_err().to_string();
        assert!(e.contains("416×100") && e.contains("0..150"), "{e}");
        assert_eq!((lv.template_count(), lv.last_match()), (0, None));
        assert!(lv.side_by_side(4).is_none());
        assert!(matches!(lv.observe_compressed("jpeg", b"not a jpeg"), Err(ViewError::Decode(_))));
        let zero = ScaledImage { image: image(12, 2, |_, _| 0), scale: 0, full_width: 416, full_height: 240 };
        assert!(matches!(lv.observe_scaled(&zero), Err(ViewError::InvalidScale { scale: 0 })));
        // a reduced image smaller than its stated full size needs: an error, not an index panic
        let short = ScaledImage { image: image(100, 60, |_, _| 0), scale: 2, full_width: 416, full_height: 240 };
        assert!(matches!(lv.observe_scaled(&short), Err(ViewError::ImageSmallerThanCrop { .. })));
        assert!(LocalViewCells::new(Params { vt_step_match: 0, ..Params::default() }).is_err());
    }

    #[test]
    fn side_by_side_draws_view_and_match() {
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        lv.observe(&image(12, 2, |c, _| 10 * c as u8)).unwrap();
        lv.observe(&image(12, 2, |c, _| 10 * c as u8 + 3)).unwrap();
        let img = lv.side_by_side(4).unwrap();
        assert_eq!((img.width(), img.height(), img.channels()), (100, 8, Channels::Bgr));
        let px = |x: usize, y: usize| &img.data()[3 * (y * 100 + x)..3 * (y * 100 + x) + 3];
        assert_eq!(px(4 * 5 + 1, 3), &[53, 53, 53]); // current view, column 5
        assert_eq!(px(48, 0), &[0, 0, 255]); // separator
        assert_eq!(px(52 + 4 * 5, 7), &[50, 50, 50]); // template 0, column 5
    }

    #[test]
    fn recognise_and_add_template_do_not_disturb_matching() {
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        let flat = |level: u8| ScaledImage {
            image: image(12, 2, move |_, _| level),
            scale: 1,
            full_width: 12,
            full_height: 2,
        };
        assert_eq!(lv.add_template(&flat(100)).unwrap(), 0);
        assert_eq!(lv.last_match(), None);
        let m = lv.recognise(&flat(30)).unwrap();
        assert_eq!((m.id, m.is_new, lv.template_count()), (1, true, 1));
        let m = lv.recognise(&flat(103)).unwrap();
        assert_eq!((m.id, m.is_new), (0, false));
        assert!((m.error - 3.0 / 255.0).abs() < 1e-12);
        assert_eq!(lv.observe_scaled(&flat(30)).unwrap().id, 1);
    }

    #[test]
    fn ties_go_to_the_earlier_template_even_when_the_previous_match_is_tried_first() {
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        for level in [100, 110] {
            lv.add_template(&ScaledImage {
                image: image(12, 2, move |_, _| level),
                scale: 1,
                full_width: 12,
                full_height: 2,
            })
            .unwrap();
        }
        assert_eq!(lv.observe(&image(12, 2, |_, _| 112)).unwrap().id, 1); // seeds template 1 next time
        let m = lv.observe(&image(12, 2, |_, _| 105)).unwrap(); // 5/255 from both
        assert_eq!((m.id, m.is_new), (0, false));
        assert!((m.error - 5.0 / 255.0).abs() < 1e-12);
    }

    #[test]
    fn ties_go_to_the_earlier_template_when_a_later_one_is_tried_first_for_its_bound() {
        // template 0 flat at 110, template 1 alternating 100 / 110: against a view flat at 105 both differ
        // by 5 at every pixel and offset, but only template 1's row sums equal the view's (first bound 0),
        // so the best-first order tries it first; the tie still goes to template 0
        let mut lv = LocalViewCells::new(small(2, false)).unwrap();
        let scaled =
            |f: fn(u32, u32) -> u8| ScaledImage { image: image(12, 2, f), scale: 1, full_width: 12, full_height: 2 };
        lv.add_template(&scaled(|_, _| 110)).unwrap();
        lv.add_template(&scaled(|c, _| if c % 2 == 0 { 100 } else { 110 })).unwrap();
        let m = lv.recognise(&scaled(|_, _| 105)).unwrap();
        assert_eq!((m.id, m.is_new), (0, false));
        assert!((m.error - 5.0 / 255.0).abs() < 1e-12, "{}", m.error);
    }

    #[test]
    fn keep_match_holds_the_previous_template_until_it_stops_matching() {
        let flat = |level: u8| image(12, 2, move |_, _| level);
        let run = |keep: bool| {
            let mut lv = LocalViewCells::new(Params { vt_keep_match: keep, ..small(2, false) }).unwrap();
            for level in [100, 106] {
                let s = ScaledImage { image: flat(level), scale: 1, full_width: 12, full_height: 2 };
                lv.add_template(&s).unwrap();
            }
            [100, 104, 110].map(|level| {
                let m = lv.observe(&flat(level)).unwrap();
                (m.id, (m.error * 255.0).round() as u32)
            })
        };
        // OpenRatSLAM: 104 is nearer 106 (2/255) than 100 (4/255), so it switches early.
        assert_eq!(run(false), [(0, 0), (1, 2), (1, 4)]);
        // Kept: 104 still matches template 0 (4/255 ≤ 0.03); 110 does not (10/255 > 0.03), then the search.
        assert_eq!(run(true), [(0, 0), (0, 4), (1, 4)]);
        assert!(10.0 / 255.0 > Params::default().vt_match_threshold && Params::default().vt_keep_match);
    }

    #[test]
    fn irat_jpeg_scale() {
        let lv = LocalViewCells::new(Params::default()).unwrap();
        assert_eq!(lv.jpeg_scale(416, 240), 2);
        assert_eq!(lv.jpeg_scale(100, 100), 1); // crop does not fit
        let full = LocalViewCells::new(Params { image_crop_y_max: -1, ..Params::default() }).unwrap();
        assert_eq!(full.jpeg_scale(1920, 1080), 8); // 32×54 blocks
        assert_eq!(full.jpeg_scale(832, 480), 4); // 13×24 blocks
    }
}
