//! The local view cells' error type.
use crate::DecodeError;

/// Why an image could not be matched, or why parameters were refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewError {
    /// A parameter value is out of range.
    #[error("local view parameter `{key}`: {reason}")]
    InvalidParam {
        /// The OpenRatSLAM key, e.g. `vt_shift_match`.
        key: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The image does not contain the crop `x ∈ [x_min, x_max)`, `y ∈ [y_min, y_max)`.
    #[error("image {width}×{height} is smaller than the crop x {x_min}..{x_max}, y {y_min}..{y_max} (image_crop_* parameters)")]
    ImageSmallerThanCrop {
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
        /// Crop start column.
        x_min: u32,
        /// Crop end column (exclusive).
        x_max: u32,
        /// Crop start row.
        y_min: u32,
        /// Crop end row (exclusive).
        y_max: u32,
    },
    /// The crop has fewer pixels than the template has blocks in one direction.
    #[error("crop {crop_width}×{crop_height} is smaller than the template {template_x_size}×{template_y_size}")]
    CropSmallerThanTemplate {
        /// Crop width, pixels.
        crop_width: u32,
        /// Crop height, pixels.
        crop_height: u32,
        /// `template_x_size`.
        template_x_size: u32,
        /// `template_y_size`.
        template_y_size: u32,
    },
    /// A [`ScaledImage`](crate::ScaledImage) with `scale` 0.
    #[error("reduced-scale image has scale {scale}; it must be at least 1")]
    InvalidScale {
        /// The scale given.
        scale: u32,
    },
    /// A [`PreparedView`](crate::PreparedView) from a preparer with another template size.
    #[error(
        "prepared view has {found} pixels; these local view cells store {expected} (template_x_size·template_y_size)"
    )]
    PreparedMismatch {
        /// Pixels of the prepared view.
        found: usize,
        /// `template_x_size · template_y_size` of the cells.
        expected: usize,
    },
    /// An image of another size than the first image of the run: one camera sends one size, so this is a
    /// corrupt or foreign frame, and its template would not be comparable with the others.
    #[error(
        "image is {width}×{height}, but this run's camera sends {expected_width}×{expected_height} (its first image)"
    )]
    SizeChanged {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// The first image's width, pixels.
        expected_width: u32,
        /// The first image's height, pixels.
        expected_height: u32,
    },
    /// The compressed or raw image could not be decoded.
    #[error(transparent)]
    Decode(#[from] DecodeError),
}
