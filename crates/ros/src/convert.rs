//! Conversions of algorithm-crate values (which `cogmap-msgs` cannot see) into messages: pure
//! functions, tested without a roscore. Core-type conversions live in [`cogmap_msgs::convert`].
use cogmap_attractor::Experience;
use cogmap_core::Stamp;
use cogmap_msgs::convert::header;
use cogmap_msgs::{cogmap, sensor_msgs};

/// A row-major 8-bit grey image as `sensor_msgs/Image` (`mono8`). `data.len()` must be
/// `width·height`; a shorter buffer is padded with black, a longer one cut.
pub fn mono8(stamp: Stamp, frame: &str, width: u32, height: u32, mut data: Vec<u8>) -> sensor_msgs::Image {
    data.resize(width as usize * height as usize, 0);
    sensor_msgs::Image {
        header: header(stamp, frame),
        height,
        width,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: width,
        data,
    }
}

/// A view-cell image (`bgr8` or `mono8`) as `sensor_msgs/Image`.
pub fn view_image(stamp: Stamp, image: cogmap_view::Image) -> sensor_msgs::Image {
    let (w, h) = (image.width(), image.height());
    let (encoding, bytes) = match image.channels() {
        cogmap_view::Channels::Mono => ("mono8", 1),
        _ => ("bgr8", 3),
    };
    sensor_msgs::Image {
        header: header(stamp, ""),
        height: h,
        width: w,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: w * bytes,
        data: image.into_data(),
    }
}

/// Scales each row of a `cols × rows` grey image up by `sx × sy` (nearest neighbour), for viewers.
pub fn upscale(data: &[u8], cols: usize, rows: usize, sx: usize, sy: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(cols * rows * sx * sy);
    for r in 0..rows {
        let row: Vec<u8> = data[r * cols..(r + 1) * cols].iter().flat_map(|&v| std::iter::repeat_n(v, sx)).collect();
        for _ in 0..sy {
            out.extend_from_slice(&row);
        }
    }
    out
}

/// The attractor's stored phases of every experience as `cogmap/ExperiencePhases`.
pub fn phases_msg(stamp: Stamp, experiences: &[Experience]) -> cogmap::ExperiencePhases {
    let col = |f: &dyn Fn(&Experience) -> f64| experiences.iter().map(f).collect::<Vec<f64>>();
    cogmap::ExperiencePhases {
        header: header(stamp, ""),
        id: experiences.iter().map(|e| e.id).collect(),
        hd_created: col(&|e| e.created.hd),
        grid_x_created: col(&|e| e.created.grid[0]),
        grid_y_created: col(&|e| e.created.grid[1]),
        hd_corrected: col(&|e| e.corrected.hd),
        grid_x_corrected: col(&|e| e.corrected.grid[0]),
        grid_y_corrected: col(&|e| e.corrected.grid[1]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_attractor::Phases;

    #[test]
    fn mono8_has_a_consistent_step_and_size() {
        let m = mono8(Stamp(5), "", 4, 2, vec![1, 2, 3]);
        assert_eq!((m.width, m.height, m.step, m.data.len()), (4, 2, 4, 8));
        assert_eq!(&m.data[..4], &[1, 2, 3, 0]);
        assert_eq!(m.encoding, "mono8");
    }

    #[test]
    fn upscale_repeats_pixels() {
        assert_eq!(upscale(&[1, 2, 3, 4], 2, 2, 2, 1), vec![1, 1, 2, 2, 3, 3, 4, 4]);
        assert_eq!(upscale(&[7, 8], 2, 1, 1, 3), vec![7, 8, 7, 8, 7, 8]);
    }

    #[test]
    fn phases_keep_both_sets_in_id_order() {
        let p = |a: f64| Phases { hd: a, grid: [a + 1.0, a + 2.0] };
        let e = |id: u32| Experience {
            id,
            template_id: id,
            stamp: Stamp(id as i64),
            created: p(id as f64 * 0.1),
            corrected: p(id as f64 * 0.2),
        };
        let m = phases_msg(Stamp(9), &[e(0), e(1)]);
        assert_eq!(m.id, vec![0, 1]);
        assert_eq!(m.hd_created, vec![0.0, 0.1]);
        assert_eq!(m.grid_y_corrected, vec![2.0, 2.2]);
    }
}
