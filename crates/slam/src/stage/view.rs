//! [`ViewStage`]: local view cells with image decoding, one template per image.
use cogmap_core::{Stamp, ViewTemplate};
use cogmap_view::input::decode_compressed_scaled;
use cogmap_view::{Image, LocalViewCells, Params, ViewError};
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
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ViewTimings {
    /// Decoding compressed images.
    pub decode_s: f64,
    /// Building templates and matching them.
    pub match_s: f64,
}

/// The local view cells and their image decoding: the local view node's handler and the offline
/// pipeline's. Every image yields one [`ViewTemplate`] stamped with the image's stamp, or an error that
/// is counted as skipped.
#[derive(Debug)]
pub struct ViewStage {
    cells: LocalViewCells,
    counts: ViewCounts,
    timings: ViewTimings,
}

impl ViewStage {
    /// A stage with no templates yet.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] naming the bad parameter.
    pub fn new(params: Params) -> Result<Self, ViewError> {
        Ok(ViewStage {
            cells: LocalViewCells::new(params)?,
            counts: ViewCounts::default(),
            timings: ViewTimings::default(),
        })
    }

    /// Decodes a `sensor_msgs/CompressedImage` payload (JPEG at reduced scale, or PNG) and matches it.
    ///
    /// # Errors
    /// [`ViewError::Decode`] for bad data, or a crop that does not fit the image; counted as skipped.
    pub fn handle_compressed(&mut self, stamp: Stamp, format: &str, data: &[u8]) -> Result<ViewTemplate, ViewError> {
        self.counts.images += 1;
        let t0 = Instant::now();
        let decoded = decode_compressed_scaled(format, data, |w, h| self.cells.jpeg_scale(w, h));
        let t1 = Instant::now();
        self.timings.decode_s += (t1 - t0).as_secs_f64();
        let result = decoded.map_err(ViewError::from).and_then(|img| self.cells.observe_scaled(&img));
        self.timings.match_s += t1.elapsed().as_secs_f64();
        self.finish(stamp, result)
    }

    /// Matches a decoded image (raw `sensor_msgs/Image` converted with [`cogmap_view::from_raw`]).
    ///
    /// # Errors
    /// A crop that does not fit the image; counted as skipped.
    pub fn handle_image(&mut self, stamp: Stamp, image: &Image) -> Result<ViewTemplate, ViewError> {
        self.counts.images += 1;
        let t0 = Instant::now();
        let result = self.cells.observe(image);
        self.timings.match_s += t0.elapsed().as_secs_f64();
        self.finish(stamp, result)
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

    /// What the stage saw.
    pub fn counts(&self) -> &ViewCounts {
        &self.counts
    }

    /// Time spent decoding and matching.
    pub fn timings(&self) -> &ViewTimings {
        &self.timings
    }
}
