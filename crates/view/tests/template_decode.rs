//! The template-sized JPEG decode (`decode_scale: auto`) against the full decode (zune-jpeg, then block
//! means), on synthetic scenes and the ten real iRat frames (`shared/data/irat/frames`, JPEG-encoded here as
//! the bag's camera does), and its strictness on damaged data. `-- --nocapture` prints the figures.
use std::path::PathBuf;

use cogmap_view::{decode_compressed, Channels, DecodeScale, Image, LocalViewCells, Params, ViewError, ViewPreparer};

const NAMES: [&str; 10] = [
    "A_000033", "A_000034", "A_000035", "A_000036", "A_000037", "B_000000", "B_000001", "B_000002", "B_000003",
    "B_000004",
];

fn real_frames() -> Vec<Image> {
    // the repository beside shared/ (../../../shared), or a worktree one level further down
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = ["../../../shared/data/irat/frames", "../../../../shared/data/irat/frames"]
        .iter()
        .map(|d| root.join(d))
        .find(|d| d.exists())
        .expect("shared/data/irat/frames next to the repository");
    NAMES
        .iter()
        .map(|n| {
            let path = dir.join(format!("{n}.png"));
            let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            decode_compressed("png", &bytes).unwrap_or_else(|e| panic!("{n}.png: {e}"))
        })
        .collect()
}

/// A 416×240 scene like the synthetic bag's: sky gradient with a saturated sun, clouds, striped walls,
/// a billboard with hard edges, textured ground with deterministic noise. `k` moves and varies it.
fn scene(k: u32) -> Image {
    let (w, h) = (416u32, 240u32);
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    let mut seed = 0x9e37_79b9u32.wrapping_mul(k + 1);
    for y in 0..h {
        for x in 0..w {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            let noise = (seed % 23) as i32 - 11;
            let xs = (x + 7 * k) % w;
            let rgb: [i32; 3] = if y < 90 {
                let (dx, dy) = (xs as i32 - 300, y as i32 - 30);
                if dx * dx + dy * dy < 400 {
                    [255, 255, 255]
                } else if (xs / 37 + y / 11).is_multiple_of(5) {
                    [235, 240, 245]
                } else {
                    [90 + y as i32, 140 + y as i32 / 2, 250]
                }
            } else if y < 150 {
                if (60..120).contains(&xs) && (100..140).contains(&y) {
                    if (xs / 6 + y / 5).is_multiple_of(2) {
                        [250, 20, 20]
                    } else {
                        [10, 10, 200]
                    }
                } else {
                    let stripe = if (xs / 13).is_multiple_of(2) { 40 } else { 0 };
                    [180 + stripe + noise, 150 + stripe + noise, 100 + noise]
                }
            } else {
                let t = ((xs + y * 3) / 9 % 7) as i32 * 6;
                [120 + t + 2 * noise, 110 + t + 2 * noise, 90 + t + 2 * noise]
            };
            data.extend(rgb.iter().rev().map(|&c| c.clamp(0, 255) as u8)); // BGR
        }
    }
    Image::new(w, h, Channels::Bgr, data).expect("a 416×240 colour image")
}

fn jpeg(image: &Image, quality: u8) -> Vec<u8> {
    let rgb: Vec<u8> = match image.channels() {
        Channels::Bgr => image.data().chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect(),
        Channels::Mono => image.data().to_vec(),
    };
    let kind = match image.channels() {
        Channels::Bgr => image::ExtendedColorType::Rgb8,
        Channels::Mono => image::ExtendedColorType::L8,
    };
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
        .encode(&rgb, image.width(), image.height(), kind)
        .expect("JPEG encoding of a valid image");
    out
}

fn preparers() -> (ViewPreparer, ViewPreparer) {
    let auto = Params { decode_scale: DecodeScale::Auto, ..Params::default() };
    let full = Params { decode_scale: DecodeScale::Full, ..Params::default() };
    (ViewPreparer::new(auto).expect("valid params"), ViewPreparer::new(full).expect("valid params"))
}

/// Mean and largest |Δ| of template pixels (grey levels in [0, 1]) between the two decodes of each JPEG.
fn differences(jpegs: &[Vec<u8>]) -> (f64, f64) {
    let (mut auto, mut full) = preparers();
    let (mut sum, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for data in jpegs {
        let a = auto.compressed("jpeg", data).expect("a decodable JPEG");
        let f = full.compressed("jpeg", data).expect("a decodable JPEG");
        assert_eq!(a.pixels().len(), 1200);
        for (&p, &q) in a.pixels().iter().zip(f.pixels()) {
            let d = (f64::from(p) - f64::from(q)).abs() / 65535.0;
            sum += d;
            max = max.max(d);
            n += 1;
        }
        assert!((a.mean() - f.mean()).abs() < 2e-3, "means {} vs {}", a.mean(), f.mean());
    }
    (sum / n as f64, max)
}

#[test]
fn synthetic_scenes_match_the_full_decode() {
    for quality in [85u8, 60, 95] {
        let jpegs: Vec<Vec<u8>> = (0..6).map(|k| jpeg(&scene(k), quality)).collect();
        let (mean, max) = differences(&jpegs);
        println!("synthetic, quality {quality}: template |Δ| mean {mean:.2e}, max {max:.2e}");
        // the largest differences are next to the saturated sun, where a full decode clips ringing at 255
        assert!(mean < 1.5e-3 && max < 0.03, "quality {quality}: mean {mean}, max {max}");
    }
    // grey JPEG
    let grey = scene(3);
    let mono: Vec<u8> = grey
        .data()
        .chunks_exact(3)
        .map(|p| ((u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2])) / 3) as u8)
        .collect();
    let mono = Image::new(416, 240, Channels::Mono, mono).unwrap();
    let (mean, max) = differences(&[jpeg(&mono, 85)]);
    println!("synthetic grey: template |Δ| mean {mean:.2e}, max {max:.2e}");
    assert!(mean < 1.5e-3 && max < 0.02, "grey: mean {mean}, max {max}");
}

#[test]
fn real_irat_frames_match_the_full_decode() {
    let jpegs: Vec<Vec<u8>> = real_frames().iter().map(|f| jpeg(f, 85)).collect();
    let (mean, max) = differences(&jpegs);
    println!("real iRat frames: template |Δ| mean {mean:.2e}, max {max:.2e}");
    assert!(mean < 1.5e-3 && max < 0.02, "mean {mean}, max {max}");
}

/// The decisions of the two decodes along the real frames: same templates, errors within 2e-3.
#[test]
fn real_frames_give_the_same_decisions() {
    let frames = real_frames();
    let mut auto = LocalViewCells::new(Params { decode_scale: DecodeScale::Auto, ..Params::default() }).unwrap();
    let mut full = LocalViewCells::new(Params { decode_scale: DecodeScale::Full, ..Params::default() }).unwrap();
    for (i, f) in frames.iter().enumerate() {
        let data = jpeg(f, 85);
        let (a, b) = (auto.observe_compressed("jpeg", &data).unwrap(), full.observe_compressed("jpeg", &data).unwrap());
        assert_eq!((a.id, a.is_new), (b.id, b.is_new), "frame {i}: {a:?} vs {b:?}");
        if a.error.is_finite() {
            assert!((a.error - b.error).abs() < 2e-3, "frame {i}: {} vs {}", a.error, b.error);
        }
    }
}

fn decode_error(p: &mut ViewPreparer, data: &[u8]) -> String {
    match p.compressed("jpeg", data) {
        Err(ViewError::Decode(e)) => e.to_string(),
        other => panic!("expected a decode error, got {other:?}"),
    }
}

/// Where the entropy-coded data starts (after the SOS segment).
fn scan_start(data: &[u8]) -> usize {
    let sos = data.windows(2).position(|w| w == [0xFF, 0xDA]).expect("a scan header");
    sos + 2 + usize::from(u16::from_be_bytes([data[sos + 2], data[sos + 3]]))
}

#[test]
fn damaged_entropy_data_is_an_error() {
    let (mut auto, _) = preparers();
    let good = jpeg(&scene(1), 85);
    let start = scan_start(&good);
    assert!(auto.compressed("jpeg", &good).is_ok());
    // truncated inside the crop's MCU rows (the crop is the top 150 of 240 rows): refused before any decoder
    // (`check_compressed`: no end-of-image marker); with the marker put back, by the template-sized decode
    for frac in [0.05, 0.3, 0.5] {
        let cut = start + ((good.len() - start) as f64 * frac) as usize;
        let e = decode_error(&mut auto, &good[..cut]);
        assert!(e.contains("is truncated") && e.contains("end-of-image marker"), "cut at {cut}: {e}");
        let mut ended = good[..cut].to_vec();
        ended.extend([0xFF, 0xD9]);
        let e = decode_error(&mut auto, &ended);
        assert!(e.contains("corrupt") && e.contains("entropy data"), "cut at {cut}, FF D9 appended: {e}");
    }
    // an end-of-image marker in the middle of the crop's data
    let mut eoi = good[..start + (good.len() - start) / 4].to_vec();
    eoi.extend([0xFF, 0xD9]);
    assert!(decode_error(&mut auto, &eoi).contains("entropy data"));
    // garbage: all-one bits (a code of 16 ones is in no Huffman table)
    let mut ones = good.clone();
    for b in &mut ones[start + 100..start + 400] {
        *b = 0xFF;
    }
    for i in (start + 100..start + 400).step_by(2) {
        ones[i + 1] = 0x00; // stuffed FF 00: the data stays marker-free
    }
    let e = decode_error(&mut auto, &ones);
    assert!(e.contains("Huffman") || e.contains("coefficient"), "{e}");
    // random garbage over the crop's data: an error (or, rarely, a valid-looking stream), never a panic
    let mut errors = 0;
    for seed in 0..20u32 {
        let mut bad = good.clone();
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        for b in &mut bad[start + 50..start + 2000] {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            *b = s as u8;
        }
        errors += usize::from(auto.compressed("jpeg", &bad).is_err());
    }
    assert!(errors >= 15, "only {errors} of 20 garbage payloads were errors");
    // not a JPEG
    assert!(matches!(auto.compressed("jpeg", b"\xFF\xD8\xFFnot really"), Err(ViewError::Decode(_))));
    assert!(matches!(auto.compressed("jpeg", &[]), Err(ViewError::Decode(_))));
}

#[test]
fn data_after_the_crop_is_not_read() {
    // the auto decode stops after the crop's last MCU row (rows < 160 of 240): damage below it is not seen
    let (mut auto, mut full) = preparers();
    let good = jpeg(&scene(2), 85);
    let reference = auto.compressed("jpeg", &good).unwrap();
    let cut = good.len() - (good.len() - scan_start(&good)) / 8;
    let mut tail = good[..cut].to_vec();
    tail.extend([0xFF, 0xD9]);
    let cut_short = auto.compressed("jpeg", &tail).unwrap();
    assert_eq!((cut_short.pixels(), cut_short.mean()), (reference.pixels(), reference.mean()));
    assert!(full.compressed("jpeg", &good).is_ok());
}

#[test]
fn progressive_and_other_variants_fall_back_to_the_full_decoder() {
    // a baseline frame header relabelled progressive (SOF2): the auto path hands it to the full decoder,
    // which then reads the baseline scan as a progressive one and fails or decodes; either way the answer is
    // the full decoder's.
    let (mut auto, mut full) = preparers();
    let mut data = jpeg(&scene(4), 85);
    let sof = data.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
    data[sof + 1] = 0xC2;
    let (a, f) = (auto.compressed("jpeg", &data), full.compressed("jpeg", &data));
    assert_eq!(a.is_ok(), f.is_ok(), "{a:?} vs {f:?}");
    if let (Ok(a), Ok(f)) = (a, f) {
        assert_eq!(a.pixels(), f.pixels());
    }
    // PNG is never touched by the JPEG path
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&[128u8; 416 * 240], 416, 240, image::ExtendedColorType::L8)
        .unwrap();
    assert_eq!(auto.compressed("png", &png).unwrap().pixels(), full.compressed("png", &png).unwrap().pixels());
}

use image::ImageEncoder;

/// Per-frame preparation time, template decode against full decode, same run (`-- --ignored --nocapture`).
#[test]
#[ignore = "timing, not a check"]
fn prepare_timing() {
    let jpegs: Vec<Vec<u8>> = real_frames().iter().map(|f| jpeg(f, 85)).collect();
    let (mut auto, mut full) = preparers();
    for round in 0..3 {
        for (name, p) in [("auto", &mut auto), ("full", &mut full)] {
            let t0 = std::time::Instant::now();
            for _ in 0..50 {
                for d in &jpegs {
                    std::hint::black_box(p.compressed("jpeg", d).unwrap());
                }
            }
            println!("round {round} {name}: {:.3} ms per frame", t0.elapsed().as_secs_f64() * 1e3 / 500.0);
        }
    }
}
