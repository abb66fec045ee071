//! A literal `f64` transcription of OpenRatSLAM's `LocalViewMatch`, kept as the yardstick that the fast
//! [`LocalViewCells`](crate::LocalViewCells) is tested and benchmarked against. Not for production use.
use std::f64::consts::TAU;

use cogmap_core::angle::wrap_pi;

use crate::template::{normalise_global, normalise_patches, Geometry};
use crate::{Channels, Image, Params, ViewError, ViewMatch};

/// OpenRatSLAM's local view match in plain `f64`: one `Vec<f64>` per template, the pixel loops of
/// `convert_view_to_view_template` and `compare` as written there (with the buffer zeroed properly).
#[derive(Debug, Clone)]
pub struct ReferenceCells {
    params: Params,
    templates: Vec<(Vec<f64>, f64)>,
}

impl ReferenceCells {
    /// Reference cells with no templates.
    ///
    /// # Errors
    /// As [`LocalViewCells::new`](crate::LocalViewCells::new).
    pub fn new(params: Params) -> Result<Self, ViewError> {
        params.validate()?;
        Ok(ReferenceCells { params, templates: Vec::new() })
    }

    /// Template `id`'s values in `[0, 1]`.
    pub fn template(&self, id: u32) -> Option<&[f64]> {
        self.templates.get(id as usize).map(|(v, _)| &v[..])
    }

    /// Number of templates stored.
    pub fn template_count(&self) -> usize {
        self.templates.len()
    }

    /// `convert_view_to_view_template`: the view's values and their mean.
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`](crate::LocalViewCells::observe).
    pub fn view_template(&self, image: &Image) -> Result<(Vec<f64>, f64), ViewError> {
        let p = &self.params;
        let g = Geometry::new(p, image.width(), image.height())?;
        let (width, data) = (image.width() as usize, image.data());
        let mut v = vec![0.0; g.len()];
        let mut next = 0;
        for yb in 0..g.y_size {
            for xb in 0..g.x_size {
                let (x0, y0) = ((g.x_min + xb as u32 * g.bx) as usize, (g.y_min + yb as u32 * g.by) as usize);
                for x in x0..x0 + g.bx as usize {
                    for y in y0..y0 + g.by as usize {
                        let pos = x + y * width;
                        v[next] += match image.channels() {
                            Channels::Bgr => {
                                f64::from(data[3 * pos]) + f64::from(data[3 * pos + 1]) + f64::from(data[3 * pos + 2])
                            }
                            Channels::Mono => f64::from(data[pos]),
                        };
                    }
                }
                v[next] /= if image.channels() == Channels::Bgr { 255.0 * 3.0 } else { 255.0 };
                v[next] /= f64::from(g.bx * g.by);
                next += 1;
            }
        }
        if p.vt_normalisation > 0.0 {
            normalise_global(&mut v, p.vt_normalisation);
        }
        if p.vt_patch_normalise > 0 {
            let k = p.vt_patch_normalise as usize;
            normalise_patches(&mut v, g.x_size, g.y_size, k, p.vt_min_patch_normalisation_std);
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        Ok((v, mean))
    }

    /// `compare`: the best template id, error and relative_rad, `None` if nothing was compared.
    pub fn compare(&self, view: &[f64], mean: f64) -> Option<(u32, f64, f64)> {
        let p = &self.params;
        let (xs, ys) = (p.template_x_size as usize, p.template_y_size as usize);
        let step = p.vt_step_match as usize;
        let mut mindiff = f64::MAX;
        let (mut min_template, mut min_offset) = (None, 0);
        for (id, (t, t_mean)) in self.templates.iter().enumerate() {
            if (mean - t_mean).abs() > p.vt_match_threshold + 0.005 {
                continue;
            }
            let offsets: Vec<usize> = if p.vt_panoramic {
                (0..xs).step_by(step).collect()
            } else {
                (0..=2 * p.vt_shift_match as usize).step_by(step).collect()
            };
            for offset in offsets {
                let mut cdiff = 0.0;
                for r in 0..ys {
                    if p.vt_panoramic {
                        for c in 0..xs {
                            cdiff += (view[r * xs + c] - t[r * xs + (c + offset) % xs]).abs();
                        }
                    } else {
                        let s = p.vt_shift_match as usize;
                        for c in 0..xs - 2 * s {
                            cdiff += (view[r * xs + s + c] - t[r * xs + offset + c]).abs();
                        }
                    }
                    if cdiff > mindiff {
                        break;
                    }
                }
                if cdiff < mindiff {
                    mindiff = cdiff;
                    min_template = Some(id as u32);
                    min_offset = offset;
                }
            }
        }
        let id = min_template?;
        if p.vt_panoramic {
            Some((id, mindiff / (xs * ys) as f64, wrap_pi(min_offset as f64 / xs as f64 * TAU)))
        } else {
            let compared = xs * ys - 2 * p.vt_shift_match as usize * ys;
            Some((id, mindiff / compared as f64, 0.0))
        }
    }

    /// Stores the view of `image` as a new template without matching it; returns its id.
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`](crate::LocalViewCells::observe).
    pub fn add_template(&mut self, image: &Image) -> Result<u32, ViewError> {
        let view = self.view_template(image)?;
        self.templates.push(view);
        Ok(self.templates.len() as u32 - 1)
    }

    /// `on_image`: matches `image` or stores it as a new template.
    ///
    /// # Errors
    /// As [`LocalViewCells::observe`](crate::LocalViewCells::observe).
    pub fn observe(&mut self, image: &Image) -> Result<ViewMatch, ViewError> {
        let (view, mean) = self.view_template(image)?;
        let best = self.compare(&view, mean);
        let error = best.map_or(f64::INFINITY, |b| b.1);
        Ok(match best {
            Some((id, err, rad)) if err <= self.params.vt_match_threshold => {
                ViewMatch { id, relative_rad: rad, error, is_new: false }
            }
            _ => {
                self.templates.push((view, mean));
                ViewMatch { id: self.templates.len() as u32 - 1, relative_rad: 0.0, error, is_new: true }
            }
        })
    }
}
