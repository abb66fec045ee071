//! A plain decoded camera image.
use crate::DecodeError;

/// Pixel layout of an [`Image`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channels {
    /// Three bytes per pixel in the order blue, green, red (ROS `bgr8`).
    Bgr,
    /// One grey byte per pixel (ROS `mono8`).
    Mono,
}

impl Channels {
    /// Bytes per pixel.
    pub fn count(self) -> usize {
        match self {
            Channels::Bgr => 3,
            Channels::Mono => 1,
        }
    }
}

/// A decoded 8-bit image with tightly packed rows (`data.len() = width·height·channels`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    channels: Channels,
    data: Vec<u8>,
}

impl Image {
    /// An image from tightly packed rows.
    ///
    /// # Errors
    /// [`DecodeError::Size`] if `data.len() ≠ width·height·channels` or a side is 0.
    pub fn new(width: u32, height: u32, channels: Channels, data: Vec<u8>) -> Result<Self, DecodeError> {
        let expected = u64::from(width) * u64::from(height) * channels.count() as u64;
        if width == 0 || height == 0 || data.len() as u64 != expected {
            return Err(DecodeError::Size {
                encoding: format!("{channels:?}"),
                width,
                height,
                len: data.len(),
                reason: format!("expected {expected} bytes and non-zero sides"),
            });
        }
        Ok(Image { width, height, channels, data })
    }

    /// A `width × height` image of one colour `bgr`.
    pub(crate) fn filled(width: u32, height: u32, bgr: [u8; 3]) -> Self {
        let data = bgr.iter().copied().cycle().take(width as usize * height as usize * 3).collect();
        Image { width, height, channels: Channels::Bgr, data }
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Pixel layout.
    pub fn channels(&self) -> Channels {
        self.channels
    }
    /// The pixel bytes, row after row.
    pub fn data(&self) -> &[u8] {
        &self.data
    }
    /// Mutable pixel bytes, row after row.
    pub(crate) fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }
    /// The pixel bytes, by value.
    pub fn into_data(self) -> Vec<u8> {
        self.data
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn checks_length() {
        assert!(Image::new(2, 2, Channels::Bgr, vec![0; 12]).is_ok());
        let e = Image::new(2, 2, Channels::Bgr, vec![0; 11]).unwrap_err().to_string();
        assert!(e.contains("2×2") && e.contains("11"), "{e}");
        assert!(Image::new(0, 2, Channels::Mono, vec![]).is_err());
    }
}
