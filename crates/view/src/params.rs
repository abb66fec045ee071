//! The local view cells' parameters: OpenRatSLAM's `[ratslam]` keys of the same names.
use serde::{Deserialize, Serialize};

use crate::ViewError;

/// The most pixels a template may have (`template_x_size · template_y_size`): every sum of a template's
/// values (`round(65535·v)` each) and every sum of absolute differences of two templates then stays below
/// 2³¹, which the matcher's integer lower bounds rely on. 32 768 is a 256 × 128 template; OpenRatSLAM's are
/// a few thousand pixels at most.
pub const MAX_TEMPLATE_PIXELS: u32 = 32_768;

/// Parameters of the local view match, named exactly as OpenRatSLAM's config keys.
///
/// `Default` is the iRat configuration (`config_irataus.txt.in`) plus the code defaults it leaves in force
///, with one cogmap key, [`Params::vt_keep_match`], on;
/// [`Params::openratslam`] turns it off for OpenRatSLAM's behaviour exactly. Crop bounds are in pixels of the full-resolution image; the crop is
/// `x ∈ [image_crop_x_min, image_crop_x_max)`, `y ∈ [image_crop_y_min, image_crop_y_max)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// First image column of the crop, pixels (default: `0`).
    pub image_crop_x_min: i32,
    /// One past the last image column of the crop, pixels; `-1` means the image width (default: `-1`).
    pub image_crop_x_max: i32,
    /// First image row of the crop, pixels (default: `0`).
    pub image_crop_y_min: i32,
    /// One past the last image row of the crop, pixels; `-1` means the image height (default: `150`).
    pub image_crop_y_max: i32,
    /// Template width `X`, template pixels (blocks); `X·Y` at most 32 768 (default: `60`).
    pub template_x_size: u32,
    /// Template height `Y`, template pixels (blocks); `X·Y` at most 32 768 (default: `20`).
    pub template_y_size: u32,
    /// Largest horizontal shift tried when matching, template pixels; non-panoramic only (default: `4`).
    pub vt_shift_match: u32,
    /// Step between the shifts (offsets) tried, template pixels (default: `1`).
    pub vt_step_match: u32,
    /// Largest mean absolute difference (grey levels in `[0, 1]`) at which a view still matches a stored
    /// template; above it a new template is made (default: `0.03`).
    pub vt_match_threshold: f64,
    /// Global normalisation target mean: if `> 0`, every template pixel becomes
    /// `clip(v·vt_normalisation/mean(v), 0, 1)`; `0` is off (default: `0`).
    pub vt_normalisation: f64,
    /// Patch normalisation half-width `k`, template pixels: if `> 0`, each pixel is normalised by the mean and
    /// standard deviation of its `(2k+1)²` neighbourhood; `0` is off (default: `0`).
    pub vt_patch_normalise: u32,
    /// Smallest patch standard deviation (grey levels in `[0, 1]`) that is normalised; flatter patches become
    /// `0.5` (default: `0`).
    pub vt_min_patch_normalisation_std: f64,
    /// Panoramic images: match over all circular offsets and report the offset as `relative_rad`
    /// (default: `false`).
    pub vt_panoramic: bool,
    /// Hysteresis (cogmap; not an OpenRatSLAM key): while the previous view's template still matches the
    /// new view (error `≤ vt_match_threshold`) it stays the answer, and only a view that no longer matches it
    /// is compared with every template. OpenRatSLAM (`false`) always answers with the best template.
    ///
    /// Why: a template is learned where the previous one stopped matching, but on a revisit the best template
    /// changes halfway between the two places where they were learned, before the robot reaches the second.
    /// Every switch then puts the robot on an experience it has not reached yet, and the experience map,
    /// which resets the robot onto that experience, shrinks. Keeping the match until it fails moves the switch
    /// back to where the template was learned. On the 16-minute synthetic iRat bag (3 267 templates either
    /// way) the map's ATE drops from 0.278 to 0.190 m with Huber LM and from 0.273 to 0.180 m with
    /// OpenRatSLAM's relaxation, and the number of CREATE_EDGE actions from 3 215 to 1 918. It also skips the
    /// full search for most frames (default: `true`).
    pub vt_keep_match: bool,
    /// How JPEG images are decoded (cogmap; not an OpenRatSLAM key). `auto`: sized to the template — the
    /// crop's block sums are computed straight from the DCT coefficients (no inverse DCT, no colour
    /// conversion) and entropy decoding stops after the crop's last MCU row; progressive, arithmetic and
    /// other variants it does not take fall back to the full decode. `full`: decode every pixel, then take
    /// block means (OpenRatSLAM). The two differ by the decoders' rounding, clipping and chroma interpolation
    /// (template pixels move by about 1e-3 on average; `tests/template_decode.rs`) (default: `auto`).
    pub decode_scale: DecodeScale,
}

/// [`Params::decode_scale`]: how much of a JPEG image is decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DecodeScale {
    /// Only what the template needs: block sums from the DCT coefficients, up to the crop's last MCU row.
    Auto,
    /// Every pixel, as OpenRatSLAM (zune-jpeg; jpeg-decoder for what it refuses).
    Full,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            image_crop_x_min: 0,
            image_crop_x_max: -1,
            image_crop_y_min: 0,
            image_crop_y_max: 150,
            template_x_size: 60,
            template_y_size: 20,
            vt_shift_match: 4,
            vt_step_match: 1,
            vt_match_threshold: 0.03,
            vt_normalisation: 0.0,
            vt_patch_normalise: 0,
            vt_min_patch_normalisation_std: 0.0,
            vt_panoramic: false,
            vt_keep_match: true,
            decode_scale: DecodeScale::Auto,
        }
    }
}

impl Params {
    /// OpenRatSLAM's iRat configuration exactly: [`Params::default`] with [`Params::vt_keep_match`] off and
    /// the full decode ([`DecodeScale::Full`]).
    pub fn openratslam() -> Params {
        Params { vt_keep_match: false, decode_scale: DecodeScale::Full, ..Params::default() }
    }

    /// Checks the values that would make matching meaningless or index out of range.
    ///
    /// # Errors
    /// [`ViewError::InvalidParam`] naming the first offending key.
    pub fn validate(&self) -> Result<(), ViewError> {
        let bad = |key: &'static str, reason: String| Err(ViewError::InvalidParam { key, reason });
        if self.image_crop_x_min < 0 {
            return bad("image_crop_x_min", format!("{} is negative", self.image_crop_x_min));
        }
        if self.image_crop_y_min < 0 {
            return bad("image_crop_y_min", format!("{} is negative", self.image_crop_y_min));
        }
        for (key, max, min) in [
            ("image_crop_x_max", self.image_crop_x_max, self.image_crop_x_min),
            ("image_crop_y_max", self.image_crop_y_max, self.image_crop_y_min),
        ] {
            if max != -1 && max <= min {
                return bad(key, format!("{max} is neither -1 nor greater than the crop minimum {min}"));
            }
        }
        if self.template_x_size == 0 {
            return bad("template_x_size", "must be at least 1".into());
        }
        if self.template_y_size == 0 {
            return bad("template_y_size", "must be at least 1".into());
        }
        let pixels = u64::from(self.template_x_size) * u64::from(self.template_y_size);
        if pixels > MAX_TEMPLATE_PIXELS as u64 {
            return bad(
                "template_x_size",
                format!(
                    "a {}×{} template has {pixels} pixels, more than the {MAX_TEMPLATE_PIXELS} the matcher takes",
                    self.template_x_size, self.template_y_size
                ),
            );
        }
        if self.vt_step_match == 0 {
            return bad("vt_step_match", "must be at least 1".into());
        }
        if !self.vt_panoramic && 2 * u64::from(self.vt_shift_match) >= u64::from(self.template_x_size) {
            return bad(
                "vt_shift_match",
                format!(
                    "2·{} leaves no columns of a {}-wide template to compare",
                    self.vt_shift_match, self.template_x_size
                ),
            );
        }
        if !(self.vt_match_threshold.is_finite() && self.vt_match_threshold >= 0.0) {
            return bad("vt_match_threshold", format!("{} is not a finite value ≥ 0", self.vt_match_threshold));
        }
        if !(self.vt_normalisation.is_finite() && self.vt_normalisation >= 0.0) {
            return bad("vt_normalisation", format!("{} is not a finite value ≥ 0", self.vt_normalisation));
        }
        if !(self.vt_min_patch_normalisation_std.is_finite() && self.vt_min_patch_normalisation_std >= 0.0) {
            return bad(
                "vt_min_patch_normalisation_std",
                format!("{} is not a finite value ≥ 0", self.vt_min_patch_normalisation_std),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_irat_and_unknown_keys_fail() {
        let p: Params = serde_json::from_str(r#"{"vt_match_threshold": 0.05}"#).unwrap();
        assert_eq!(p.vt_match_threshold, 0.05);
        assert_eq!(p.image_crop_y_max, 150);
        assert_eq!((p.template_x_size, p.template_y_size, p.vt_shift_match), (60, 20, 4));
        let err = serde_json::from_str::<Params>(r#"{"vt_treshold": 0.05}"#).unwrap_err();
        assert!(err.to_string().contains("vt_treshold"), "{err}");
        assert!(Params::default().validate().is_ok());
    }

    #[test]
    fn validation_names_the_key() {
        let p = Params { vt_shift_match: 30, ..Params::default() };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("vt_shift_match"), "{e}");
        let p = Params { image_crop_y_max: 0, ..Params::default() };
        assert!(p.validate().unwrap_err().to_string().contains("image_crop_y_max"));
        // panoramic ignores the shift
        assert!(Params { vt_shift_match: 30, vt_panoramic: true, ..Params::default() }.validate().is_ok());
        // the matcher's integer bounds take templates up to MAX_TEMPLATE_PIXELS
        assert!(Params { template_x_size: 256, template_y_size: 128, ..Params::default() }.validate().is_ok());
        let p = Params { template_x_size: 256, template_y_size: 129, ..Params::default() };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("template_x_size") && e.contains("33024 pixels"), "{e}");
    }
}
