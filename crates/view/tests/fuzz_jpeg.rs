//! Bounded fuzzing of the JPEG (and PNG) → template path: mutated images go through
//! [`ViewPreparer::compressed`] on both decode paths (`decode_scale: auto`, the template-sized decode, and
//! `full`) and [`decode_compressed`]; nothing panics, they agree on what they refuse, and what they accept
//! gives a template of the configured size. Every cut of a valid JPEG is refused on both paths (never a
//! half-grey image).
#![allow(clippy::unwrap_used)] // test code
#[path = "../../../tests/fuzz/mutate.rs"]
mod mutate;

use cogmap_view::{decode_compressed, DecodeError, DecodeScale, Params, ViewError, ViewPreparer};
use proptest::prelude::*;
use std::sync::OnceLock;

fn params() -> Params {
    Params { image_crop_y_max: -1, template_x_size: 16, template_y_size: 8, ..Params::default() }
}

/// A preparer of each decode path: the template-sized decode ([`DecodeScale::Auto`]) and the full one.
fn preparers() -> [ViewPreparer; 2] {
    [DecodeScale::Auto, DecodeScale::Full]
        .map(|decode_scale| ViewPreparer::new(Params { decode_scale, ..params() }).unwrap())
}

/// The corpus: a colour and a grey JPEG and a PNG of a 64×48 test card (made here with the `image`
/// crate's encoders: deterministic).
fn corpus() -> &'static [Vec<u8>] {
    static CORPUS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    CORPUS.get_or_init(|| {
        let (w, h) = (64u32, 48u32);
        let rgb: Vec<u8> =
            (0..w * h).flat_map(|i| [(i % w * 4) as u8, (i / w * 5) as u8, ((i * 7) % 251) as u8]).collect();
        let grey: Vec<u8> = rgb.chunks(3).map(|p| p[0] / 2 + p[1] / 2).collect();
        let mut colour = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut colour, 80)
            .encode(&rgb, w, h, image::ExtendedColorType::Rgb8)
            .unwrap();
        let mut mono = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut mono, 90)
            .encode(&grey, w, h, image::ExtendedColorType::L8)
            .unwrap();
        let mut png = std::io::Cursor::new(Vec::new());
        image::RgbImage::from_raw(w, h, rgb).unwrap().write_to(&mut png, image::ImageFormat::Png).unwrap();
        vec![colour, mono, png.into_inner()]
    })
}

fn exercise(bytes: &[u8]) {
    let full = decode_compressed("bgr8; jpeg compressed bgr8", bytes);
    if let Ok(image) = &full {
        assert!(image.width() > 0 && image.height() > 0);
    }
    for (mut preparer, path) in preparers().into_iter().zip(["auto", "full"]) {
        let fast = preparer.compressed("bgr8; jpeg compressed bgr8", bytes);
        if let Ok(view) = &fast {
            assert_eq!(view.pixels().len(), 16 * 8);
            assert!(full.is_ok(), "the {path} path accepted what the full decode refuses: {:?}", full.as_ref().err());
        }
        // what the full decode refuses for being corrupt, each path refuses too
        if let Err(e) = &full {
            assert!(fast.is_err(), "the {path} path accepted what the full decode refuses: {e}");
        }
    }
}

proptest! {
    #![proptest_config(mutate::config(mutate::CASES))]
    #[test]
    fn mutated_images_never_panic(seed in 0usize..3, edits in mutate::edits()) {
        exercise(&mutate::apply(&corpus()[seed], &edits));
    }

    #[test]
    fn every_cut_of_a_jpeg_is_refused(seed in 0usize..2, cut in any::<prop::sample::Index>()) {
        let jpeg = &corpus()[seed];
        let cut = &jpeg[..cut.index(jpeg.len() - 1)];
        for mut preparer in preparers() {
            prop_assert!(preparer.compressed("jpeg", cut).is_err());
        }
        prop_assert!(decode_compressed("jpeg", cut).is_err());
    }
}

#[test]
fn the_corpus_decodes_and_a_half_jpeg_is_named_truncated() {
    for mut preparer in preparers() {
        for c in corpus() {
            assert_eq!(preparer.compressed("", c).unwrap().image_size(), (64, 48));
        }
        let half = &corpus()[0][..corpus()[0].len() / 2];
        let e = preparer.compressed("jpeg", half).unwrap_err();
        assert!(matches!(e, ViewError::Decode(DecodeError::Truncated { .. })), "{e}");
        assert!(e.to_string().contains("truncated"), "{e}");
    }
}

/// Valid headers, garbage entropy data (the end-of-image marker kept): the template-sized decode and
/// zune-jpeg's strict mode refuse it.
#[test]
fn garbage_entropy_data_is_refused() {
    let jpeg = &corpus()[0];
    let sos = jpeg.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
    let start = sos + 2 + usize::from(u16::from_be_bytes([jpeg[sos + 2], jpeg[sos + 3]]));
    let mut refused = [0; 2];
    for seed in 0..50u64 {
        let mut g = jpeg.clone();
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        for b in &mut g[start..jpeg.len() - 2] {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            *b = x as u8;
        }
        for (n, mut preparer) in refused.iter_mut().zip(preparers()) {
            *n += usize::from(preparer.compressed("jpeg", &g).is_err());
        }
    }
    // measured: auto 49, full 48 of 50 (a random scan can decode without a strict-mode error)
    eprintln!("garbage entropy data refused: auto {} of 50, full {} of 50", refused[0], refused[1]);
    assert!(refused.iter().all(|&n| n >= 45), "{refused:?} of 50 garbage frames refused (auto, full)");
}

/// A header claiming more than the documented maximum is refused before decoding.
#[test]
fn absurd_sizes_are_refused_naming_the_limit() {
    let mut jpeg = corpus()[0].clone();
    let sof = jpeg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
    jpeg[sof + 5..sof + 9].copy_from_slice(&[0x0B, 0xB8, 0x0F, 0xA0]); // 3000 high, 4000 wide
    let e = decode_compressed("jpeg", &jpeg).unwrap_err().to_string();
    assert_eq!(e, "image (format \"jpeg\") is 4000×3000: more than 4194304 pixels (MAX_IMAGE_PIXELS)");
    jpeg[sof + 5..sof + 9].copy_from_slice(&[0x00, 0x10, 0xFF, 0xF0]); // 16 × 65520
    for mut preparer in preparers() {
        let e = preparer.compressed("jpeg", &jpeg).unwrap_err().to_string();
        assert!(e.contains("65520×16") && e.contains("MAX_IMAGE_SIDE"), "{e}");
    }
}
