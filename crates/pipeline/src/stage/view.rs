//! [`ViewStage`]: local view cells with image decoding, one template per image.
use cogmap_core::{Stamp, ViewTemplate};
use cogmap_view::{Image, LocalViewCells, Params, PreparedView, ViewError, ViewPreparer};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// What the view stage saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ViewCounts {
    /// Images handed in.
    pub images: u64,
    /// Images that gave no template (undecodable, or smaller than the crop); each is counted, none
    /// silently dropped.
    pub skipped: u64,
    /// Templates emitted (one per image that was not skipped).
    pub templates: u64,
    /// Of those, views that made a new template.
    pub new_templates: u64,
}

/// Wall-clock time the view stage spent, seconds.
///
/// With views prepared on worker threads ([`ViewStage::handle_prepared`]) `decode_s` is the sum of the
/// workers' preparation times (thread seconds that overlap the matching, not time on the matcher's thread);
/// with [`ViewStage::handle_compressed`] it is spent on the calling thread. `match_s` is always the matcher's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ViewTimings {
    /// Preparing views: decoding compressed images and building their templates (steps 1–3).
    pub decode_s: f64,
    /// Matching prepared views against the stored templates (steps 4–5).
    pub match_s: f64,
}

/// The local view cells and their image decoding: the local view node's handler and the offline
/// pipeline's. Every image yields one [`ViewTemplate`] stamped with the image's stamp, or an error that
/// is counted as skipped.
#[derive(Debug)]
pub struct ViewStage {
    cells: LocalViewCells,
    /// Decodes the images of [`ViewStage::handle_compressed`] (its buffer is reused).
    preparer: ViewPreparer,
    counts: ViewCounts,
    timings: ViewTimings,
    /// The first image's `(width, height)`: later images must have it ([`ViewError::SizeChanged`]).
    size: Option<(u32, u32)>,
}

impl ViewStage {
    /// A stage with no templates yet.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] naming the bad parameter.
    pub fn new(params: Params) -> Result<Self, ViewError> {
        let cells = LocalViewCells::new(params)?;
        Ok(ViewStage {
            preparer: cells.preparer(),
            cells,
            counts: ViewCounts::default(),
            timings: ViewTimings::default(),
            size: None,
        })
    }

    /// Decodes a `sensor_msgs/CompressedImage` payload (JPEG or PNG, full size) and matches it: the same as
    /// [`ViewStage::preparer`]'s [`ViewPreparer::compressed`] followed by [`ViewStage::handle_prepared`].
    ///
    /// # Errors
    /// [`ViewError::Decode`] for bad data, or a crop that does not fit the image; counted as skipped.
    pub fn handle_compressed(&mut self, stamp: Stamp, format: &str, data: &[u8]) -> Result<ViewTemplate, ViewError> {
        let prepared = self.preparer.compressed(format, data);
        self.handle_prepared(stamp, prepared)
    }

    /// A [`ViewPreparer`] for this stage's parameters: [`ViewPreparer::compressed`] on a worker thread and then
    /// [`ViewStage::handle_prepared`] here, in image order, gives exactly what [`ViewStage::handle_compressed`]
    /// gives.
    pub fn preparer(&self) -> ViewPreparer {
        self.cells.preparer()
    }

    /// Matches a view prepared by a [`ViewPreparer`] (or the error preparing it gave, which is counted as
    /// skipped like any other).
    ///
    /// # Errors
    /// The preparation's error, or [`ViewError::PreparedMismatch`] for a view of another template size.
    pub fn handle_prepared(
        &mut self,
        stamp: Stamp,
        prepared: Result<PreparedView, ViewError>,
    ) -> Result<ViewTemplate, ViewError> {
        self.counts.images += 1;
        let t0 = Instant::now();
        let result = prepared.and_then(|view| {
            self.timings.decode_s += view.decode_seconds() + view.build_seconds();
            self.check_size(view.image_size())?;
            self.cells.observe_prepared(&view)
        });
        self.timings.match_s += t0.elapsed().as_secs_f64();
        self.finish(stamp, result)
    }

    /// Matches a decoded image (raw `sensor_msgs/Image` converted with [`cogmap_view::from_raw`]).
    ///
    /// # Errors
    /// A crop that does not fit the image; counted as skipped.
    pub fn handle_image(&mut self, stamp: Stamp, image: &Image) -> Result<ViewTemplate, ViewError> {
        self.counts.images += 1;
        let t0 = Instant::now();
        let result = self.check_size((image.width(), image.height())).and_then(|()| self.cells.observe(image));
        self.timings.match_s += t0.elapsed().as_secs_f64();
        self.finish(stamp, result)
    }

    /// The first image fixes the run's image size; an image of another size is refused.
    fn check_size(&mut self, (width, height): (u32, u32)) -> Result<(), ViewError> {
        match self.size {
            None => {
                self.size = Some((width, height));
                Ok(())
            }
            Some((w, h)) if (w, h) == (width, height) => Ok(()),
            Some((expected_width, expected_height)) => {
                Err(ViewError::SizeChanged { width, height, expected_width, expected_height })
            }
        }
    }

    fn finish(
        &mut self,
        stamp: Stamp,
        result: Result<cogmap_view::ViewMatch, ViewError>,
    ) -> Result<ViewTemplate, ViewError> {
        match result {
            Ok(m) => {
                self.counts.templates += 1;
                self.counts.new_templates += u64::from(m.is_new);
                Ok(m.to_view_template(stamp))
            }
            Err(e) => {
                self.counts.skipped += 1;
                Err(e)
            }
        }
    }

    /// The local view cells (templates, the viewer's side-by-side image).
    pub fn cells(&self) -> &LocalViewCells {
        &self.cells
    }

    /// Stores a template of an earlier run of this node again (see
    /// [`LocalViewCells::restore_template`]) and returns its id.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] for pixels or a mean that do not fit the parameters.
    pub fn restore_template(&mut self, pixels: &[u16], mean: f64) -> Result<u32, ViewError> {
        self.cells.restore_template(pixels, mean)
    }

    /// What the stage saw.
    pub fn counts(&self) -> &ViewCounts {
        &self.counts
    }

    /// Time spent decoding and matching.
    pub fn timings(&self) -> &ViewTimings {
        &self.timings
    }
}
