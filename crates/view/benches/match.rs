//! Per-frame cost of the local view cells on real iRat frames (416×240, re-encoded as JPEG q90 like the
//! bag's `CompressedImage`s): decode (template-sized, full, reduced scale), template build, and compare
//! against 100, 1000 and 5000 stored templates, against the literal f64 transcription of OpenRatSLAM as the
//! baseline, and the whole frame (JPEG bytes → match) on the template-sized path against the full decode.
//!
//! Run: `cargo bench -p cogmap-view --bench match`. Target (#16): whole per-frame cost at 1000 templates
//! ≤ 0.25 ms (decode + template + compare).
#![allow(clippy::unwrap_used)] // a benchmark on fixed inputs: any failure should stop it

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use cogmap_view::input::decode_compressed_scaled;
use cogmap_view::reference::ReferenceCells;
use cogmap_view::{decode_compressed, Channels, DecodeScale, Image, LocalViewCells, Params, ScaledImage};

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

/// `min / median / max` of the CPU µs of `runs` repetitions of [`time`], for a table cell.
fn spread<T>(runs: usize, seconds: f64, mut f: impl FnMut(usize) -> T) -> String {
    let mut v: Vec<f64> = (0..runs).map(|_| time(seconds, &mut f).1).collect();
    v.sort_by(f64::total_cmp);
    format!("{:6.1} / {:6.1} / {:6.1}", v[0], v[v.len() / 2], v[v.len() - 1])
}

/// The inputs every section uses.
struct Inputs {
    frames: Vec<Image>,
    jpegs: Vec<Vec<u8>>,
    params: Params,
    /// Perturbed real frames, for stores and queries.
    pool: Vec<Image>,
    queries: Vec<Image>,
    query_jpegs: Vec<Vec<u8>>,
}

/// Per-frame figures the later sections reuse: `(wall µs, CPU µs)`.
struct Costs {
    decode_ref: (f64, f64),
    build: (f64, f64),
    build_ref: (f64, f64),
}

fn main() {
    let frames = frames();
    let jpegs: Vec<Vec<u8>> = frames.iter().map(jpeg).collect();
    let n = jpegs.len();
    // stores of realistic templates: perturbed real frames (shifted ±30 px, ±10 rows, gain 0.8–1.2, noise)
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let pool: Vec<Image> = (0..600).map(|i| perturbed(&frames[i % n], &mut rng)).collect();
    let queries: Vec<Image> = (0..20).map(|i| perturbed(&frames[i % n], &mut rng)).collect();
    let query_jpegs = queries.iter().map(jpeg).collect();
    let input = Inputs { frames, jpegs, params: Params::default(), pool, queries, query_jpegs };
    let avg = input.jpegs.iter().map(Vec::len).sum::<usize>() / n;
    let q = &input.query_jpegs;
    let query_avg = q.iter().map(Vec::len).sum::<usize>() / q.len();
    println!("local view cells, iRat params, {n} real 416×240 frames as JPEG q90 ({avg} bytes avg)");
    // the queries carry pixel noise, so more (short) AC symbols: the whole-frame rows decode more per frame
    println!("{} perturbed queries (shifted, re-lit, pixel noise) as JPEG q90 ({query_avg} bytes avg)", q.len());
    println!("figures: wall / CPU µs per frame (CPU = this thread's user+system time)");
    let decode_ref = decode_section(&input);
    let (build, build_ref) = build_section(&input);
    let costs = Costs { decode_ref, build, build_ref };
    compare_section(&input, &costs);
    whole_frame_section(&input);
    worst_case_section(&input, &costs);
}

/// Decoders and the preparation (decode + template build) on each path; returns jpeg-decoder's full decode.
fn decode_section(input: &Inputs) -> (f64, f64) {
    let (jpegs, n) = (&input.jpegs, input.jpegs.len());
    println!("\n-- decode (CPU of the whole process: jpeg-decoder spawns threads per image) --");
    let t_full = time_process(1.0, |i| decode_compressed("jpeg", &jpegs[i % n]).unwrap());
    println!("fast: zune-jpeg full size  {}", cell(t_full));
    for scale in [2, 4, 8] {
        let t = time_process(1.0, |i| decode_compressed_scaled("jpeg", &jpegs[i % n], |_, _| scale).unwrap());
        println!("jpeg-decoder 1/{scale} scale     {}  (fast path {:.2}× faster by CPU)", cell(t), t.1 / t_full.1);
    }
    let t_ref = time_process(1.0, |i| jpeg_decoder::Decoder::new(&jpegs[i % n][..]).decode().unwrap());
    println!("jpeg-decoder full size     {}  (fast path {:.2}× faster by CPU)", cell(t_ref), t_ref.1 / t_full.1);
    for (name, decode_scale) in
        [("template-sized (auto)", DecodeScale::Auto), ("full decode (full)   ", DecodeScale::Full)]
    {
        let mut preparer = LocalViewCells::new(Params { decode_scale, ..input.params.clone() }).unwrap().preparer();
        let t = time_process(1.0, |i| preparer.compressed("jpeg", &jpegs[i % n]).unwrap());
        println!("prepare, {name}  {}", cell(t));
    }
    let (queries, q) = (&input.query_jpegs, input.query_jpegs.len());
    let mut preparer = LocalViewCells::new(input.params.clone()).unwrap().preparer();
    let t = time_process(1.0, |i| preparer.compressed("jpeg", &queries[i % q]).unwrap());
    println!("prepare, auto, the queries  {}  (the whole-frame rows' decode)", cell(t));
    let pngs: Vec<Vec<u8>> = input
        .frames
        .iter()
        .map(|f| {
            let rgb: Vec<u8> = f.data().chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
            let mut out = std::io::Cursor::new(Vec::new());
            image::RgbImage::from_raw(416, 240, rgb).unwrap().write_to(&mut out, image::ImageFormat::Png).unwrap();
            out.into_inner()
        })
        .collect();
    println!("PNG (full)                 {}", cell(time(1.0, |i| decode_compressed("png", &pngs[i % n]).unwrap())));
    t_ref
}

/// Template build from decoded images; returns `(fast, f64 reference)` on full-size images.
fn build_section(input: &Inputs) -> ((f64, f64), (f64, f64)) {
    let (frames, n) = (&input.frames, input.frames.len());
    println!("\n-- template build --");
    let cells = LocalViewCells::new(input.params.clone()).unwrap();
    let fulls: Vec<ScaledImage> = frames.iter().map(full).collect();
    let halves: Vec<ScaledImage> =
        input.jpegs.iter().map(|j| decode_compressed_scaled("jpeg", j, |_, _| 2).unwrap()).collect();
    let reference = ReferenceCells::new(input.params.clone()).unwrap();
    let t_build = time(1.0, |i| cells.view_values(&fulls[i % n]).unwrap());
    println!("fast, full-size image      {}", cell(t_build));
    println!("fast, 1/2 image            {}", cell(time(1.0, |i| cells.view_values(&halves[i % n]).unwrap())));
    let t_build_ref = time(1.0, |i| reference.view_template(&frames[i % n]).unwrap());
    println!("f64 reference, full size   {}", cell(t_build_ref));
    (t_build, t_build_ref)
}

/// `count` templates: the pool, then fresh perturbations (no duplicates, which would tie and defeat the early
/// exit), into fast cells and the f64 reference, with and without the mean pre-filter.
fn stores(input: &Inputs, count: usize) -> [(LocalViewCells, ReferenceCells); 2] {
    let off_params = Params { vt_match_threshold: 1.0, ..input.params.clone() };
    let mut out = [&input.params, &off_params]
        .map(|p| (LocalViewCells::new(p.clone()).unwrap(), ReferenceCells::new(p.clone()).unwrap()));
    let mut store_rng = Rng(0x2545_F491_4F6C_DD1D);
    let n = input.frames.len();
    for i in 0..count {
        let img =
            if i < input.pool.len() { input.pool[i].clone() } else { perturbed(&input.frames[i % n], &mut store_rng) };
        for (fast, slow) in &mut out {
            fast.add_template(&full(&img)).unwrap();
            slow.add_template(&img).unwrap();
        }
    }
    out
}

/// Compare only (template build subtracted) against stores of 100, 1000, 5000 templates.
fn compare_section(input: &Inputs, costs: &Costs) {
    let query_full: Vec<ScaledImage> = input.queries.iter().map(full).collect();
    let q = query_full.len();
    println!("\n-- compare only (template build subtracted); stores of perturbed real frames --");
    println!("templates |   fast compare    | f64 reference     | ratio (CPU) || prefilter off: fast | f64 reference     | ratio");
    let minus = |t: (f64, f64)| (t.0 - costs.build.0, t.1 - costs.build.1);
    for count in [100, 1000, 5000] {
        let [(fast, slow), (off, slow_off)] = stores(input, count);
        let t_fast = minus(time(1.0, |i| fast.recognise(&query_full[i % q]).unwrap()));
        let t_off = minus(time(1.0, |i| off.recognise(&query_full[i % q]).unwrap()));
        let views: Vec<(Vec<f64>, f64)> = input.queries.iter().map(|im| slow.view_template(im).unwrap()).collect();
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
        let naive = costs.decode_ref.1 + costs.build_ref.1 + t_slow.1;
        println!("          | naive f64 whole frame (jpeg-decoder full + f64 build + f64 compare): {naive:.1} µs CPU");
    }
}

/// Whole frame, JPEG bytes → ViewMatch as the node does it (prepare, then match without storing), on the
/// template-sized decode and on the full decode, 5 repeats each: CPU µs `min / median / max`.
fn whole_frame_section(input: &Inputs) {
    let q = input.query_jpegs.len();
    println!(
        "\n-- whole frame: JPEG bytes → ViewMatch (decode + template + compare), CPU µs min / median / max of 5 --"
    );
    for count in [100, 1000, 5000] {
        let [(cells, _), _] = stores(input, count);
        let mut row = format!("{count:5} templates:");
        for (name, decode_scale) in [("template-sized", DecodeScale::Auto), ("full decode", DecodeScale::Full)] {
            let mut preparer = LocalViewCells::new(Params { decode_scale, ..input.params.clone() }).unwrap().preparer();
            let t = spread(5, 0.5, |i| {
                let view = preparer.compressed("jpeg", &input.query_jpegs[i % q]).unwrap();
                cells.recognise_prepared(&view).unwrap()
            });
            row += &format!("  {name} {t}");
        }
        println!("{row}");
    }
}

/// Worst case: prefilter off and templates ordered from worst to best match, each repeated, so that the
/// best-so-far improves late and ties run every row (compare only).
fn worst_case_section(input: &Inputs, costs: &Costs) {
    println!("\n-- worst case: prefilter off, templates in decreasing error order, duplicates (compare only) --");
    let off_params = Params { vt_match_threshold: 1.0, ..input.params.clone() };
    let query = &full(&input.queries[0]);
    let probe = |img: &Image| {
        let mut one = LocalViewCells::new(off_params.clone()).unwrap();
        one.add_template(&full(img)).unwrap();
        one.recognise(query).unwrap().error
    };
    let mut ranked: Vec<(f64, &Image)> = input.pool.iter().map(|img| (probe(img), img)).collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    for count in [100, 1000, 5000] {
        let mut worst = LocalViewCells::new(off_params.clone()).unwrap();
        let mut slow = ReferenceCells::new(off_params.clone()).unwrap();
        for i in 0..count {
            let img = ranked[i * ranked.len() / count].1;
            worst.add_template(&full(img)).unwrap();
            slow.add_template(img).unwrap();
        }
        let (view, mean) = slow.view_template(&input.queries[0]).unwrap();
        let t = time(1.0, |_| worst.recognise(query).unwrap());
        let t = (t.0 - costs.build.0, t.1 - costs.build.1);
        let ts = time(1.0, |_| slow.compare(&view, mean));
        println!("{count:5} templates: fast {}   f64 {}   ratio {:.1}", cell(t), cell(ts), ts.1 / t.1.max(0.1));
    }
}
