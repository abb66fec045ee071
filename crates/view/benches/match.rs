//! Per-frame cost of the local view cells on real iRat frames (416×240, re-encoded as JPEG q90 like the
//! bag's `CompressedImage`s): decode (full vs reduced scale), template build, and compare against 100, 1000
//! and 5000 stored templates, against the literal f64 transcription of OpenRatSLAM as the baseline.
//!
//! Run: `cargo bench -p cogmap-view --bench match`. Target: whole per-frame cost at 1000 templates < 0.5 ms.
#![allow(clippy::unwrap_used)] // a benchmark on fixed inputs: any failure should stop it

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use cogmap_view::input::decode_compressed_scaled;
use cogmap_view::reference::ReferenceCells;
use cogmap_view::{decode_compressed, Channels, Image, LocalViewCells, Params, ScaledImage};

fn frames() -> Vec<Image> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/irat/frames");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e} (the bench needs ../shared/data/irat/frames)", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    names.sort();
    names.iter().map(|p| decode_compressed("png", &std::fs::read(p).unwrap()).unwrap()).collect()
}

fn jpeg(image: &Image) -> Vec<u8> {
    let rgb: Vec<u8> = image.data().chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
        .encode(&rgb, image.width(), image.height(), image::ExtendedColorType::Rgb8)
        .unwrap();
    out
}

/// A small deterministic generator (xorshift), so that runs are comparable.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() % 1_000_000) as f64 / 1e6
    }
}

/// A real frame moved by (dx, dy), with brightness gain and pixel noise: a plausible other view of the
/// same environment.
fn perturbed(image: &Image, rng: &mut Rng) -> Image {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let (dx, dy) = ((rng.next() % 61) as i64 - 30, (rng.next() % 21) as i64 - 10);
    let gain = rng.uniform(0.8, 1.2);
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = ((x + dx).clamp(0, w - 1), (y + dy).clamp(0, h - 1));
            let i = 3 * (sy * w + sx) as usize;
            let noise = (rng.next() % 9) as f64 - 4.0;
            data.extend(image.data()[i..i + 3].iter().map(|&c| (f64::from(c) * gain + noise).clamp(0.0, 255.0) as u8));
        }
    }
    Image::new(image.width(), image.height(), Channels::Bgr, data).unwrap()
}

fn full(image: &Image) -> ScaledImage {
    ScaledImage { image: image.clone(), scale: 1, full_width: image.width(), full_height: image.height() }
}

/// This thread's CPU time (user + system), seconds, from `/proc/thread-self/stat` (100 Hz ticks); 0 if
/// unavailable.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit_once(')').map_or("", |r| r.1).split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// The whole process's CPU time (user + system, every thread), seconds, from `/proc/self/stat`; 0 if
/// unavailable. jpeg-decoder hands its inverse DCT to threads it spawns per image, which the thread's own
/// clock does not see.
fn process_cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit_once(')').map_or("", |r| r.1).split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Per-call `(wall µs, process CPU µs)` of `f` over at least `seconds`, as [`time`] but counting every thread.
fn time_process<T>(seconds: f64, mut f: impl FnMut(usize) -> T) -> (f64, f64) {
    black_box(f(0));
    let (start, cpu0) = (Instant::now(), process_cpu_seconds());
    let mut i = 0;
    while i < 3 || start.elapsed().as_secs_f64() < seconds {
        black_box(f(i));
        i += 1;
    }
    let wall = start.elapsed().as_secs_f64() * 1e6 / i as f64;
    (wall, (process_cpu_seconds() - cpu0) * 1e6 / i as f64)
}

/// Per-call time of `f`, repeated for at least `seconds` of wall time after one warm-up call:
/// `(wall µs, CPU µs)`. The machine is shared, so CPU time is the steadier figure.
fn time<T>(seconds: f64, mut f: impl FnMut(usize) -> T) -> (f64, f64) {
    black_box(f(0));
    let (start, cpu0) = (Instant::now(), cpu_seconds());
    let mut i = 0;
    while i < 3 || start.elapsed().as_secs_f64() < seconds {
        black_box(f(i));
        i += 1;
    }
    let wall = start.elapsed().as_secs_f64() * 1e6 / i as f64;
    (wall, (cpu_seconds() - cpu0) * 1e6 / i as f64)
}

/// `wall / CPU µs` for a table cell.
fn cell(t: (f64, f64)) -> String {
    format!("{:7.1} / {:7.1}", t.0, t.1)
}

fn main() {
    let frames = frames();
    let jpegs: Vec<Vec<u8>> = frames.iter().map(jpeg).collect();
    let n = jpegs.len();
    let params = Params::default();
    let cells = LocalViewCells::new(params.clone()).unwrap();
    let avg = jpegs.iter().map(Vec::len).sum::<usize>() / n;
    println!("local view cells, iRat params, {n} real 416×240 frames as JPEG q90 ({avg} bytes avg)");
    println!("figures: wall / CPU µs per frame (CPU = this thread's user+system time)");

    println!("\n-- decode (CPU of the whole process: jpeg-decoder spawns threads per image) --");
    let t_full = time_process(1.0, |i| decode_compressed("jpeg", &jpegs[i % n]).unwrap());
    println!("fast: zune-jpeg full size  {}", cell(t_full));
    for scale in [2, 4, 8] {
        let t = time_process(1.0, |i| decode_compressed_scaled("jpeg", &jpegs[i % n], |_, _| scale).unwrap());
        println!("jpeg-decoder 1/{scale} scale     {}  (fast path {:.2}× faster by CPU)", cell(t), t.1 / t_full.1);
    }
    let t_ref = time_process(1.0, |i| jpeg_decoder::Decoder::new(&jpegs[i % n][..]).decode().unwrap());
    println!("jpeg-decoder full size     {}  (fast path {:.2}× faster by CPU)", cell(t_ref), t_ref.1 / t_full.1);
    let mut preparer = cells.preparer();
    let t_prep = time_process(1.0, |i| preparer.compressed("jpeg", &jpegs[i % n]).unwrap());
    println!("prepare (decode + build)   {}", cell(t_prep));
    let pngs: Vec<Vec<u8>> = frames
        .iter()
        .map(|f| {
            let rgb: Vec<u8> = f.data().chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
            let mut out = std::io::Cursor::new(Vec::new());
            image::RgbImage::from_raw(416, 240, rgb).unwrap().write_to(&mut out, image::ImageFormat::Png).unwrap();
            out.into_inner()
        })
        .collect();
    println!("PNG (full)                 {}", cell(time(1.0, |i| decode_compressed("png", &pngs[i % n]).unwrap())));

    println!("\n-- template build --");
    let fulls: Vec<ScaledImage> = frames.iter().map(full).collect();
    let halves: Vec<ScaledImage> =
        jpegs.iter().map(|j| decode_compressed_scaled("jpeg", j, |_, _| 2).unwrap()).collect();
    let reference = ReferenceCells::new(params.clone()).unwrap();
    let t_build = time(1.0, |i| cells.view_values(&fulls[i % n]).unwrap());
    println!("fast, full-size image      {}", cell(t_build));
    println!("fast, 1/2 image            {}", cell(time(1.0, |i| cells.view_values(&halves[i % n]).unwrap())));
    let t_build_ref = time(1.0, |i| reference.view_template(&frames[i % n]).unwrap());
    println!("f64 reference, full size   {}", cell(t_build_ref));

    // stores of realistic templates: perturbed real frames (shifted ±30 px, ±10 rows, gain 0.8–1.2, noise)
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let pool: Vec<Image> = (0..600).map(|i| perturbed(&frames[i % n], &mut rng)).collect();
    let queries: Vec<Image> = (0..20).map(|i| perturbed(&frames[i % n], &mut rng)).collect();
    let query_full: Vec<ScaledImage> = queries.iter().map(full).collect();
    let query_jpeg: Vec<Vec<u8>> = queries.iter().map(jpeg).collect();
    let q = queries.len();
    let off_params = Params { vt_match_threshold: 1.0, ..params.clone() };

    println!("\n-- compare only (template build subtracted); stores of perturbed real frames --");
    println!("templates |   fast compare    | f64 reference     | ratio (CPU) || prefilter off: fast | f64 reference     | ratio");
    let mut whole_rows = Vec::new();
    for count in [100, 1000, 5000] {
        let mut fast = LocalViewCells::new(params.clone()).unwrap();
        let mut off = LocalViewCells::new(off_params.clone()).unwrap();
        let mut slow = ReferenceCells::new(params.clone()).unwrap();
        let mut slow_off = ReferenceCells::new(off_params.clone()).unwrap();
        // every template a fresh perturbation (no duplicates, which would tie and defeat the early exit)
        let mut store_rng = Rng(0x2545_F491_4F6C_DD1D);
        for i in 0..count {
            let img = if i < pool.len() { pool[i].clone() } else { perturbed(&frames[i % n], &mut store_rng) };
            fast.add_template(&full(&img)).unwrap();
            off.add_template(&full(&img)).unwrap();
            slow.add_template(&img).unwrap();
            slow_off.add_template(&img).unwrap();
        }
        let minus = |t: (f64, f64)| (t.0 - t_build.0, t.1 - t_build.1);
        let t_fast = minus(time(1.0, |i| fast.recognise(&query_full[i % q]).unwrap()));
        let t_off = minus(time(1.0, |i| off.recognise(&query_full[i % q]).unwrap()));
        let views: Vec<(Vec<f64>, f64)> = queries.iter().map(|im| slow.view_template(im).unwrap()).collect();
        let t_slow = time(1.0, |i| slow.compare(&views[i % q].0, views[i % q].1));
        let t_slow_off = time(1.0, |i| slow_off.compare(&views[i % q].0, views[i % q].1));
        println!(
            "{count:9} | {} | {} | {:11.1} || {} | {} | {:5.1}",
            cell(t_fast),
            cell(t_slow),
            t_slow.1 / t_fast.1.max(0.1),
            cell(t_off),
            cell(t_slow_off),
            t_slow_off.1 / t_off.1.max(0.1)
        );
        // whole frame: JPEG payload → ViewMatch, as the node does it (observe_compressed without storing)
        let whole = time_process(1.0, |i| {
            let img = decode_compressed("jpeg", &query_jpeg[i % q]).unwrap();
            fast.recognise(&full(&img)).unwrap()
        });
        let naive = (t_ref.0 + t_build_ref.0 + t_slow.0, t_ref.1 + t_build_ref.1 + t_slow.1);
        whole_rows.push((count, whole, naive));
    }

    println!("\n-- whole frame: JPEG bytes → ViewMatch (fast full-size decode, build, compare) --");
    for (count, whole, naive) in whole_rows {
        println!(
            "{count:5} templates: fast {}   naive f64 (jpeg-decoder full + f64 build + f64 compare) {}   ratio {:.1}",
            cell(whole),
            cell(naive),
            naive.1 / whole.1
        );
    }

    // worst case: prefilter off and templates ordered from worst to best match, each repeated, so that the
    // best-so-far improves late and ties run every row
    println!("\n-- worst case: prefilter off, templates in decreasing error order, duplicates (compare only) --");
    let query = &query_full[0];
    let probe = |img: &Image| {
        let mut one = LocalViewCells::new(off_params.clone()).unwrap();
        one.add_template(&full(img)).unwrap();
        one.recognise(query).unwrap().error
    };
    let mut ranked: Vec<(f64, &Image)> = pool.iter().map(|img| (probe(img), img)).collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    for count in [100, 1000, 5000] {
        let mut worst = LocalViewCells::new(off_params.clone()).unwrap();
        let mut slow = ReferenceCells::new(off_params.clone()).unwrap();
        for i in 0..count {
            let img = ranked[i * ranked.len() / count].1;
            worst.add_template(&full(img)).unwrap();
            slow.add_template(img).unwrap();
        }
        let (view, mean) = slow.view_template(&queries[0]).unwrap();
        let t = time(1.0, |_| worst.recognise(query).unwrap());
        let t = (t.0 - t_build.0, t.1 - t_build.1);
        let ts = time(1.0, |_| slow.compare(&view, mean));
        println!("{count:5} templates: fast {}   f64 {}   ratio {:.1}", cell(t), cell(ts), ts.1 / t.1.max(0.1));
    }
}
