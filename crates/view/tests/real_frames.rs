//! The local view cells on real iRat camera frames (`shared/data/irat/frames`: sequences A_000033..37 and
//! B_000000..04, 416×240 PNG). Run with `-- --nocapture` to see the figures.
use std::path::PathBuf;

use cogmap_view::input::decode_compressed_scaled;
use cogmap_view::reference::ReferenceCells;
use cogmap_view::{decode_compressed, Channels, Image, LocalViewCells, Params, ScaledImage};

const NAMES: [&str; 10] = [
    "A_000033", "A_000034", "A_000035", "A_000036", "A_000037", "B_000000", "B_000001", "B_000002", "B_000003",
    "B_000004",
];

fn frames_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/irat/frames")
}

/// The ten frames as (name, PNG bytes); panics (fails the test) if the shared data is missing.
fn frames() -> Vec<(&'static str, Vec<u8>)> {
    let dir = frames_dir();
    NAMES
        .iter()
        .map(|name| {
            let path = dir.join(format!("{name}.png"));
            let bytes = std::fs::read(&path).unwrap_or_else(|e| {
                panic!(
                    "real iRat frame {} is missing ({e}); these tests need ../shared/data/irat/frames",
                    path.display()
                )
            });
            (*name, bytes)
        })
        .collect()
}

fn decoded() -> Vec<(&'static str, Image)> {
    frames()
        .into_iter()
        .map(|(n, b)| (n, decode_compressed("png", &b).unwrap_or_else(|e| panic!("{n}.png: {e}"))))
        .collect()
}

fn jpeg(image: &Image, quality: u8) -> Vec<u8> {
    assert_eq!(image.channels(), Channels::Bgr);
    let rgb: Vec<u8> = image.data().chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
        .encode(&rgb, image.width(), image.height(), image::ExtendedColorType::Rgb8)
        .expect("JPEG encoding of a valid image");
    out
}

/// `image` moved left by `dx` columns (the right edge repeated) and scaled in brightness by `gain`.
fn perturbed(image: &Image, dx: u32, gain: f64) -> Image {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let mut data = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let sx = (x + dx as usize).min(w - 1);
            let p = &image.data()[3 * (y * w + sx)..3 * (y * w + sx) + 3];
            data.extend(p.iter().map(|&c| (f64::from(c) * gain).round().min(255.0) as u8));
        }
    }
    Image::new(image.width(), image.height(), Channels::Bgr, data).expect("same size as the input")
}

#[test]
fn frames_are_416_by_240_colour() {
    for (name, img) in decoded() {
        assert_eq!((img.width(), img.height(), img.channels()), (416, 240, Channels::Bgr), "{name}");
    }
}

#[test]
fn irat_sequences_never_share_a_template() {
    let mut cells = LocalViewCells::new(Params::openratslam()).unwrap();
    let mut reference = ReferenceCells::new(Params::openratslam()).unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (name, img) in decoded() {
        let m = cells.observe(&img).unwrap();
        let r = reference.observe(&img).unwrap();
        println!(
            "{name}: template {} new={} error {:.4} (f64 reference: {} {:.4})",
            m.id, m.is_new, m.error, r.id, r.error
        );
        assert_eq!((m.id, m.is_new), (r.id, r.is_new), "{name}: fast and f64 reference disagree");
        if m.error.is_finite() {
            assert!((m.error - r.error).abs() < 1e-5, "{name}: {} vs {}", m.error, r.error);
        }
        if name.starts_with('A') {
            a.push(m.id)
        } else {
            b.push(m.id)
        }
    }
    assert!(a.iter().all(|id| !b.contains(id)), "A {a:?} and B {b:?} share a template");
    // each sequence is five consecutive frames of one place: it must be recognised, not all-new
    assert!(a.iter().filter(|&&id| id == a[0]).count() >= 2, "A {a:?}");
    assert!(b.iter().filter(|&&id| id == b[0]).count() >= 2, "B {b:?}");
}

/// The 16-bit fixed-point templates against the f64 computation: pairwise best errors over all shifts and the
/// decisions along a 120-view sequence of perturbed real frames.
#[test]
fn quantised_matching_keeps_the_f64_decisions() {
    let frames = decoded();
    let mut views = Vec::new();
    for (_, img) in &frames {
        for dx in [0, 2, 5, 9, 18, 40] {
            for gain in [1.0, 1.06] {
                views.push(perturbed(img, dx, gain));
            }
        }
    }
    // pairwise best errors: threshold 1 so that every view matches template 0 and reports its best error
    let all = Params { vt_match_threshold: 1.0, ..Params::openratslam() };
    let (mut max_d, mut sum_d, mut n) = (0.0f64, 0.0, 0);
    for anchor in views.iter().step_by(3) {
        let mut fast = LocalViewCells::new(all.clone()).unwrap();
        let mut slow = ReferenceCells::new(all.clone()).unwrap();
        fast.observe(anchor).unwrap();
        slow.observe(anchor).unwrap();
        for v in views.iter().step_by(2) {
            let (f, s) = (fast.observe(v).unwrap(), slow.observe(v).unwrap());
            let d = (f.error - s.error).abs();
            max_d = max_d.max(d);
            sum_d += d;
            n += 1;
        }
    }
    println!("u16 vs f64 best error over {n} pairs: max |Δ| {max_d:.2e}, mean |Δ| {:.2e}", sum_d / n as f64);
    assert!(max_d < 1e-5, "max {max_d}");
    // decisions with the iRat threshold along the sequence
    let mut fast = LocalViewCells::new(Params::openratslam()).unwrap();
    let mut slow = ReferenceCells::new(Params::openratslam()).unwrap();
    let mut near = 0;
    for (i, v) in views.iter().enumerate() {
        let (f, s) = (fast.observe(v).unwrap(), slow.observe(v).unwrap());
        assert_eq!((f.id, f.is_new), (s.id, s.is_new), "view {i}: u16 {f:?} vs f64 {s:?}");
        near += usize::from((s.error - 0.03).abs() < 0.001);
    }
    println!(
        "{} views → {} templates, {near} errors within 0.001 of the threshold",
        views.len(),
        fast.template_count()
    );
}

/// A reduced-scale JPEG decode against the full decode of the same JPEG.
#[test]
fn reduced_scale_jpeg_template_matches_full_decode() {
    let cells = LocalViewCells::new(Params::default()).unwrap();
    let frames = decoded();
    for quality in [75, 95] {
        for scale in [2, 4, 8] {
            let (mut max_d, mut sum_d, mut n) = (0.0f64, 0.0, 0);
            for (_, img) in &frames {
                let data = jpeg(img, quality);
                let full: ScaledImage = decode_compressed_scaled("jpeg", &data, |_, _| 1).unwrap();
                let reduced = decode_compressed_scaled("jpeg", &data, |_, _| scale).unwrap();
                assert_eq!(
                    (reduced.scale, reduced.image.width(), reduced.image.height()),
                    (scale, 416 / scale, 240 / scale)
                );
                let (a, _) = cells.view_values(&full).unwrap();
                let (b, _) = cells.view_values(&reduced).unwrap();
                for (x, y) in a.iter().zip(&b) {
                    max_d = max_d.max((x - y).abs());
                    sum_d += (x - y).abs();
                    n += 1;
                }
            }
            let mean_d = sum_d / n as f64;
            println!("JPEG q{quality} 1/{scale} vs full decode: template max |Δ| {max_d:.5}, mean |Δ| {mean_d:.6}");
            if scale == cells.jpeg_scale(416, 240) {
                // the mean |Δ| is what enters a match error; it must be small against the 0.03 threshold
                assert!(mean_d < 0.002 && max_d < 0.02, "q{quality} 1/{scale}: max {max_d}, mean {mean_d}");
            }
        }
    }
    // the fast path gives the same decisions as full-size decoding
    let mut fast = LocalViewCells::new(Params::default()).unwrap();
    let mut full = LocalViewCells::new(Params::default()).unwrap();
    for (name, img) in &frames {
        let data = jpeg(img, 90);
        let f = fast.observe_compressed("bgr8; jpeg compressed bgr8", &data).unwrap();
        let g = full.observe(&decode_compressed("jpeg", &data).unwrap()).unwrap();
        println!(
            "{name} as JPEG q90: reduced decode → {} ({:.4}), full decode → {} ({:.4})",
            f.id, f.error, g.id, g.error
        );
        assert_eq!((f.id, f.is_new), (g.id, g.is_new), "{name}");
    }
}

/// Real JPEG and PNG payloads with bytes overwritten or cut: an error or an image, never a panic.
#[test]
fn mutated_payloads_never_panic() {
    let images = decoded();
    let payloads = [("jpeg", jpeg(&images[0].1, 90)), ("png", frames().swap_remove(5).1)];
    let mut cells = LocalViewCells::new(Params::default()).unwrap();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut ok, mut err) = (0, 0);
    for (format, data) in &payloads {
        for _ in 0..150 {
            let mut bad = data.clone();
            for _ in 0..1 + next() % 8 {
                let i = (next() as usize) % bad.len();
                bad[i] = next() as u8;
            }
            if next() % 3 == 0 {
                bad.truncate((next() as usize) % bad.len());
            }
            match cells.observe_compressed(format, &bad) {
                Ok(_) => ok += 1,
                Err(_) => err += 1,
            }
        }
    }
    println!("mutated payloads: {ok} decoded, {err} rejected");
    assert!(err > 0 && ok + err == 300);
}

/// The fast path's JPEG decoder (zune-jpeg, full size) against jpeg-decoder's full-size decode of the same
/// JPEG, and the decisions of a sequence matched through each.
#[test]
fn fast_jpeg_decode_matches_jpeg_decoder_full_decode() {
    let cells = LocalViewCells::new(Params::default()).unwrap();
    let frames = decoded();
    for quality in [75, 90, 95] {
        let (mut max_d, mut sum_d, mut n) = (0.0f64, 0.0, 0);
        for (name, img) in &frames {
            let data = jpeg(img, quality);
            let fast = decode_compressed_scaled("jpeg", &data, |_, _| 1).unwrap();
            let mut reference = jpeg_decoder::Decoder::new(&data[..]);
            let rgb = reference.decode().unwrap_or_else(|e| panic!("{name}: {e}"));
            let bgr: Vec<u8> = rgb.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
            let slow = Image::new(416, 240, Channels::Bgr, bgr).unwrap();
            let slow = ScaledImage { image: slow, scale: 1, full_width: 416, full_height: 240 };
            let (a, _) = cells.view_values(&fast).unwrap();
            let (b, _) = cells.view_values(&slow).unwrap();
            for (x, y) in a.iter().zip(&b) {
                max_d = max_d.max((x - y).abs());
                sum_d += (x - y).abs();
                n += 1;
            }
        }
        let mean_d = sum_d / n as f64;
        println!(
            "JPEG q{quality}: zune-jpeg vs jpeg-decoder full decode: template max |Δ| {max_d:.5}, mean |Δ| {mean_d:.6}"
        );
        assert!(mean_d < 0.001 && max_d < 0.01, "q{quality}: max {max_d}, mean {mean_d}");
    }
}
