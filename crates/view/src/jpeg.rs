//! Template block sums straight from a JPEG's DCT coefficients: the decode sized to the template.
//!
//! Step 1 of the match (grey block means, see [`crate::template`]) needs only the sum of `B + G + R` over each
//! `bx × by` block of the crop. Decoding is linear up to the final clipping to `[0, 255]`: a pixel of an 8×8
//! block is `f(x, y) = Σ_{u,v} F(u, v)·c_u(x)·c_v(y)` with `c_u(x) = C(u)/2·cos((2x + 1)uπ/16)`, `C(0) = 1/√2`,
//! `C(u>0) = 1` (the JPEG inverse DCT), so the sum of `f` over any rectangle is
//! `Σ_{u,v} F(u, v)·a_u·b_v` with `a_u = Σ_x c_u(x)` over the rectangle's columns and `b_v` over its rows. And
//! `R + G + B = 3Y + (1.772 − 0.344136)·Cb + (1.402 − 0.714136)·Cr` (JFIF), so the block sums follow from the
//! dequantised coefficients of the three components without an inverse DCT, chroma upsampling or colour
//! conversion: this is the DCT-domain reduction taken to its limit, exact for any block geometry (a `1/s`
//! scaled decode is exact only when every block is whole `s × s` pixels; the iRat `6 × 7` blocks are not,
//! even at 1/2). What it does not reproduce: the clipping of each pixel to `[0, 255]` (ringing next to
//! saturated areas), integer rounding inside a decoder, and its chroma interpolation (here each chroma sample
//! covers its own `2 × 2` pixels, a box upsampling). `tests/template_decode.rs` measures the difference from
//! zune-jpeg's full decode.
//!
//! Entropy decoding is strict baseline (and extended 8-bit) Huffman, one interleaved scan, 1 or 3 components,
//! restart intervals; it stops after the last MCU row that holds crop rows (the rest of the image is never
//! read). Everything else — progressive, arithmetic, lossless, 12-bit, several scans, Adobe RGB/CMYK — is
//! [`Outcome::Unsupported`], for the full decoder to take. Corrupt data (a bad marker segment, a code not in its
//! Huffman table, a coefficient run past 63, entropy data that ends or hits a marker before the crop's last
//! MCU, a wrong restart marker) is an error, never silently padded.
//!
//! Speed: a short Huffman code and the magnitude bits after it are one table lookup ([`Huffman::fast`]), the
//! entropy data is unstuffed once ahead of decoding and split at its restart markers ([`Entropy`]), so that
//! the bit buffer is refilled with one unaligned load and no marker check, blocks outside the crop are only
//! entropy-decoded, and each coefficient of a block inside is multiply-added into independent per-cell sums,
//! several crop columns at a time ([`accumulate`]), in the same floating-point order as the plain
//! `Σ_k F_k·a_u·b_v`, so that the sums are bit for bit those of the straightforward loop. A block that
//! overlaps one group of columns and at most four crop rows (nearly all of them) keeps those sums in
//! registers and adds each coefficient as it is decoded ([`RowSums`]), so that the arithmetic runs beside the
//! entropy decoding's chain of dependent loads instead of after it.
use std::f64::consts::PI;

/// Why a JPEG could not be decoded (its message names what is wrong and where).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct JpegError(pub String);

type Result<T> = std::result::Result<T, JpegError>;

fn bad<T>(message: impl Into<String>) -> Result<T> {
    Err(JpegError(message.into()))
}

/// What [`block_sums`] found.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Outcome {
    /// Per crop block, `Σ (R + G + B)` over its pixels (row-major, `cells_x · cells_y`), for an image of
    /// `width × height`.
    Sums { width: u32, height: u32, sums: Vec<f64> },
    /// A valid-looking JPEG that this decoder does not take (the reason); use the full decoder.
    Unsupported(&'static str),
}

/// The crop blocks in full-size pixels: block `(i, j)` covers `x ∈ [x0 + i·bx, x0 + (i+1)·bx)`,
/// `y ∈ [y0 + j·by, y0 + (j+1)·by)`, `i < nx`, `j < ny`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Cells {
    pub x0: u32,
    pub y0: u32,
    pub bx: u32,
    pub by: u32,
    pub nx: usize,
    pub ny: usize,
}

/// Natural (row-major) index of the `k`-th coefficient in zigzag order.
const ZIGZAG: [u8; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20, 13, 6, 7, 14, 21,
    28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59, 52, 45, 38, 31, 39, 46, 53, 60, 61, 54,
    47, 55, 62, 63,
];

/// Bits looked up at once when decoding a Huffman code (and, if they fit, the magnitude bits after it).
const FAST_BITS: u32 = 10;

/// One Huffman table (JPEG Annex C): a `FAST_BITS` lookup for short codes, canonical limits for the rest.
#[derive(Debug, Clone)]
struct Huffman {
    /// For every `FAST_BITS` prefix that starts with a code of ≤ `FAST_BITS` bits, packed: bits 0–5 the code's
    /// length plus its magnitude bits if they fit in the prefix too (else 0), 6–10 the code's length, 11–18
    /// the symbol, 19–31 the signed value `EXTEND`ed from the magnitude bits (if they fit). 0: a longer code.
    /// The bits to consume come first, so that the shift of the bit buffer takes the entry as it is (a shift
    /// counts modulo 64): one operation fewer on the decoder's chain of dependent operations.
    fast: Box<[u32; 1 << FAST_BITS]>,
    /// Largest code of each length (index 1..=16), -1 if none.
    max_code: [i32; 18],
    /// `index of the first symbol of length l − first code of length l`.
    offset: [i32; 17],
    symbols: Vec<u8>,
    /// A DC table (the symbol is the magnitude's bit count) rather than AC (the count is the symbol's low
    /// nibble).
    dc: bool,
}

impl Huffman {
    fn new(counts: &[u8; 16], symbols: &[u8], dc: bool) -> Result<Self> {
        let mut fast = Box::new([0u32; 1 << FAST_BITS]);
        let (mut max_code, mut offset) = ([-1i32; 18], [0i32; 17]);
        let (mut code, mut k) = (0u32, 0usize);
        for len in 1..=16u32 {
            let n = u32::from(counts[len as usize - 1]);
            offset[len as usize] = k as i32 - code as i32;
            for _ in 0..n {
                if code >= 1 << len {
                    return bad(format!("Huffman table has more codes of {len} bits than fit"));
                }
                if len <= FAST_BITS {
                    fast_entries(&mut fast[..], code, len, symbols[k], dc);
                }
                code += 1;
                k += 1;
            }
            if n > 0 {
                max_code[len as usize] = code as i32 - 1;
            }
            code <<= 1;
        }
        max_code[17] = i32::MAX; // sentinel: no code is longer than 16 bits
        Ok(Huffman { fast, max_code, offset, symbols: symbols.to_vec(), dc })
    }

    /// The magnitude's bit count of `symbol`.
    #[inline]
    fn size(&self, symbol: u8) -> u32 {
        if self.dc {
            u32::from(symbol)
        } else {
            u32::from(symbol & 15)
        }
    }
}

/// Fills the [`Huffman::fast`] entries of the `len`-bit `code` for `symbol`: one per `FAST_BITS` prefix,
/// with the magnitude decoded where its bits fit in the prefix (and it is valid: ≤ 11 bits DC, ≤ 10 AC).
fn fast_entries(fast: &mut [u32], code: u32, len: u32, symbol: u8, dc: bool) {
    let size = if dc { u32::from(symbol) } else { u32::from(symbol & 15) };
    let shift = FAST_BITS - len;
    for p in (code << shift)..((code + 1) << shift) {
        let mut e = (len << 6) | (u32::from(symbol) << 11);
        if size <= shift {
            let bits = (p >> (shift - size)) & ((1 << size) - 1);
            e |= len + size;
            e |= (extend(bits, size) as u32) << 19;
        }
        fast[p as usize] = e;
    }
}

/// The entropy-coded data of a scan, read ahead once: byte stuffing (`FF 00`) removed, fill bytes dropped,
/// and split at the restart markers into intervals, each followed by eight zero bytes, so that the bit
/// reader ([`Bits`]) refills with one unaligned load and never meets a marker.
struct Entropy {
    /// The unstuffed intervals one after another, each followed by [`PAD`] zero bytes.
    data: Vec<u8>,
    /// The intervals in order.
    intervals: Vec<Interval>,
}

/// Zero bytes after every interval in [`Entropy::data`].
const PAD: usize = 8;

/// One restart interval of [`Entropy`].
#[derive(Debug, Clone, Copy)]
struct Interval {
    /// Its bytes in [`Entropy::data`]: `start..end`.
    start: usize,
    end: usize,
    /// Where it began in the JPEG (for messages).
    origin: usize,
    /// The restart marker after it (`n` of `RSTn`), or `None` when another marker or the end of the data
    /// ends it.
    rst: Option<u8>,
    /// Where that marker is in the JPEG.
    marker_at: usize,
}

impl Entropy {
    /// Reads the scan data of `jpeg` from `pos` up to the first marker that is not a restart marker (or the
    /// end of the data).
    fn read(jpeg: &[u8], mut pos: usize) -> Entropy {
        let mut data = Vec::with_capacity(jpeg.len().saturating_sub(pos) + 4 * PAD);
        let mut intervals = Vec::new();
        let (mut start, mut origin) = (0, pos);
        loop {
            let rest = jpeg.get(pos..).unwrap_or_default();
            let Some(i) = memchr::memchr(0xFF, rest) else {
                data.extend_from_slice(rest);
                let end = data.len();
                intervals.push(Interval { start, end, origin, rst: None, marker_at: jpeg.len() });
                break;
            };
            data.extend_from_slice(&rest[..i]);
            pos += i;
            if jpeg.get(pos + 1) == Some(&0x00) {
                data.push(0xFF);
                pos += 2;
                continue;
            }
            // fill bytes, then the marker
            while jpeg.get(pos + 1) == Some(&0xFF) {
                pos += 1;
            }
            let end = data.len();
            let rst = match jpeg.get(pos + 1) {
                Some(&m @ 0xD0..=0xD7) => Some(m - 0xD0),
                _ => None,
            };
            intervals.push(Interval { start, end, origin, rst, marker_at: pos });
            data.extend_from_slice(&[0; PAD]);
            if rst.is_none() {
                break;
            }
            pos += 2;
            (start, origin) = (data.len(), pos);
        }
        data.extend_from_slice(&[0; PAD]);
        Entropy { data, intervals }
    }
}

/// The bit reader over one interval of [`Entropy`] at a time. Bits past the interval read as zeros but are
/// counted ([`Bits::overrun`]), so that using them is detected as truncation.
#[derive(Debug, Clone, Copy)]
struct Bits {
    /// The next bits, from the top; the bits below the `n` counted ones are the data that follows (or zero).
    buf: u64,
    /// Bits in `buf` counted as read.
    n: u32,
    /// The next byte of [`Entropy::data`] to load.
    pos: usize,
    /// Zero bits made up past the interval's padding (see [`Bits::refill`]).
    extra: usize,
    /// The interval being read (index into [`Entropy::intervals`]).
    interval: usize,
    /// Its end in [`Entropy::data`].
    end: usize,
}

impl Bits {
    /// At the start of interval `interval`.
    fn at(entropy: &Entropy, interval: usize) -> Bits {
        let (pos, end) = entropy.intervals.get(interval).map_or((0, 0), |i| (i.start, i.end));
        Bits { buf: 0, n: 0, pos, extra: 0, interval, end }
    }

    /// Tops `buf` up to at least 56 bits with one big-endian load of the eight bytes at `pos` (the data is
    /// contiguous, so the bits loaded below the `n` counted are the right ones too, and loading them again
    /// changes nothing); past the interval's padding, with zeros.
    #[inline(always)]
    fn refill(&mut self, data: &[u8]) {
        let k = (63 - self.n) / 8;
        if let Some(chunk) = data.get(self.pos..self.pos + 8).filter(|_| self.pos <= self.end) {
            let mut word = [0u8; 8];
            word.copy_from_slice(chunk);
            self.buf |= u64::from_be_bytes(word) >> self.n;
            self.pos += k as usize;
        } else {
            self.extra += 8 * k as usize;
        }
        self.n += 8 * k;
    }

    #[inline(always)]
    fn consume(&mut self, k: u32) {
        self.buf <<= k;
        self.n -= k;
    }

    /// Bits read so far, counted from the interval's start in [`Entropy::data`].
    #[inline(always)]
    fn read(&self) -> usize {
        8 * self.pos + self.extra - self.n as usize
    }

    /// Some bit past the interval's data was read.
    #[inline(always)]
    fn overrun(&self) -> bool {
        self.read() > 8 * self.end
    }

    /// Roughly where in the JPEG the reader is (for messages).
    fn jpeg_pos(&self, entropy: &Entropy) -> usize {
        entropy.intervals.get(self.interval).map_or(0, |i| i.origin + (self.read() / 8).saturating_sub(i.start))
    }

    /// The next Huffman symbol of `h` and the value `EXTEND`ed from its magnitude bits (0 and the bits left
    /// unread if the magnitude is longer than `max_size`, which the caller reports).
    #[inline(always)]
    fn symbol_value(&mut self, entropy: &Entropy, h: &Huffman, max_size: u32) -> Result<(u8, i32)> {
        if self.n < 32 {
            self.refill(&entropy.data);
        }
        let e = h.fast[(self.buf >> (64 - FAST_BITS)) as usize];
        let total = e & 63;
        if total != 0 {
            self.consume(total);
            return Ok(((e >> 11) as u8, (e as i32) >> 19));
        }
        let symbol = if e != 0 {
            self.consume((e >> 6) & 31);
            (e >> 11) as u8
        } else {
            let (symbol, len) = long_code(h, self.buf, self.jpeg_pos(entropy))?;
            self.consume(len);
            symbol
        };
        let size = h.size(symbol);
        if size == 0 || size > max_size {
            return Ok((symbol, 0));
        }
        // ≥ 32 bits were there and the code took ≤ 16, so the ≤ 11 magnitude bits are too
        let v = (self.buf >> (64 - size)) as u32;
        self.consume(size);
        Ok((symbol, extend(v, size)))
    }

    /// A restart: the interval's last byte is done (fewer than 8 real bits may remain: its padding), and
    /// marker `RSTn` must follow it; the reader moves to the next interval.
    #[inline(never)]
    fn restart(&mut self, entropy: &Entropy, n: u8) -> Result<()> {
        let Some(interval) = entropy.intervals.get(self.interval) else {
            return bad(format!("entropy data: expected restart marker RST{n}"));
        };
        if !self.overrun() && 8 * self.end - self.read() >= 8 {
            return bad(format!("entropy data: extra data before restart marker RST{n}"));
        }
        if interval.rst != Some(n) {
            return bad(format!("entropy data: expected restart marker RST{n} at byte {}", interval.marker_at));
        }
        *self = Bits::at(entropy, self.interval + 1);
        Ok(())
    }
}

/// A code longer than `FAST_BITS` at the top of `buf` (which holds ≥ 16 bits): `(symbol, code length)`;
/// `pos` is for the error message.
#[cold]
#[inline(never)]
fn long_code(h: &Huffman, buf: u64, pos: usize) -> Result<(u8, u32)> {
    let mut len = FAST_BITS + 1;
    let mut code = (buf >> (64 - len)) as i32;
    while code > h.max_code[len as usize] {
        len += 1;
        if len > 16 {
            return bad(format!("entropy data: a code matches no Huffman table entry (byte {pos})"));
        }
        code = (buf >> (64 - len)) as i32;
    }
    let k = code + h.offset[len as usize];
    match h.symbols.get(k as usize) {
        Some(&s) => Ok((s, len)),
        None => bad("entropy data: Huffman code past the table's symbols"),
    }
}

/// Where [`decode_block`] puts a block's coefficients as it decodes them: the DC (absolute, after
/// prediction) first, then the nonzero AC coefficients in zigzag order.
trait Coefficients {
    /// The coefficient at zigzag index `k` (0: the DC) with quantised value `value`.
    fn put(&mut self, k: usize, value: i32);
}

/// One block's coefficients as decoded: `(zigzag index, quantised value)`, for [`accumulate`].
struct Block {
    coefs: [(u8, i32); 64],
    len: usize,
}

impl Coefficients for Block {
    #[inline(always)]
    fn put(&mut self, k: usize, value: i32) {
        if k == 0 {
            // the DC comes first: a new block
            self.len = 0;
        }
        // at most 64 coefficients: the DC and one per zigzag index 1..=63 (decode_block checks k ≤ 63)
        if let Some(c) = self.coefs.get_mut(self.len) {
            *c = (k as u8, value);
            self.len += 1;
        }
    }
}

/// A block outside the crop: entropy-decoded for its bits and the DC prediction only.
struct Discard;

impl Coefficients for Discard {
    #[inline(always)]
    fn put(&mut self, _: usize, _: i32) {}
}

/// Entropy-decodes one block (JPEG F.2.2) into `out`: the DC difference updates `pred`.
#[inline(always)]
fn decode_block(
    bits: &mut Bits,
    entropy: &Entropy,
    (dc, ac): (&Huffman, &Huffman),
    pred: &mut i32,
    out: &mut impl Coefficients,
) -> Result<()> {
    let (t, diff) = bits.symbol_value(entropy, dc, 11)?;
    if t > 11 {
        return bad(format!("entropy data: DC difference of {t} bits"));
    }
    *pred += diff;
    out.put(0, *pred);
    let mut k = 1usize;
    while k < 64 {
        let (rs, value) = bits.symbol_value(entropy, ac, 10)?;
        let (r, s) = (usize::from(rs >> 4), rs & 15);
        if s == 0 {
            if r == 15 {
                k += 16;
                if k > 64 {
                    return bad("entropy data: zero run past coefficient 63");
                }
                continue;
            }
            break;
        }
        k += r;
        if k > 63 || s > 10 {
            return bad(format!("entropy data: coefficient {k} of {s} bits"));
        }
        out.put(k, value);
        k += 1;
    }
    if bits.overrun() {
        let at = entropy.intervals.get(bits.interval).map_or(0, |i| i.marker_at);
        return bad(format!("entropy data ends (or meets a marker) at byte {at} before the crop's last MCU row"));
    }
    Ok(())
}

/// A frame component.
#[derive(Debug, Clone)]
struct Component {
    id: u8,
    h: u32,
    v: u32,
    quant: usize,
    dc: usize,
    ac: usize,
}

/// For one component along one axis: per block index, the crop blocks it overlaps and the weights `a_u`.
type AxisWeights = Vec<Vec<(usize, [f64; 8])>>;

/// Weights for component blocks of 8 samples, each sample covering `ratio` full-size pixels, against the
/// crop blocks `[min + i·block, min + (i+1)·block)`, `i < cells`.
fn axis_weights(blocks: usize, ratio: u32, min: u32, block: u32, cells: usize) -> AxisWeights {
    let basis = |u: usize, x: usize| {
        let c = if u == 0 { std::f64::consts::FRAC_1_SQRT_2 } else { 1.0 };
        c / 2.0 * ((2 * x + 1) as f64 * u as f64 * PI / 16.0).cos()
    };
    (0..blocks)
        .map(|b| {
            let mut out = Vec::new();
            let (start, end) = ((8 * b) as u32 * ratio, (8 * b + 8) as u32 * ratio);
            let first = start.saturating_sub(min) / block;
            let last = (end.saturating_sub(min) / block + 1).min(cells as u32);
            for cell in first as usize..last as usize {
                let (lo, hi) = (min + cell as u32 * block, min + (cell as u32 + 1) * block);
                let mut w = [0.0; 8];
                let mut any = false;
                for x in 0..8 {
                    let (a, e) = ((8 * b + x) as u32 * ratio, (8 * b + x + 1) as u32 * ratio);
                    let overlap = hi.min(e).saturating_sub(lo.max(a));
                    if overlap > 0 {
                        any = true;
                        for (u, wu) in w.iter_mut().enumerate() {
                            *wu += f64::from(overlap) * basis(u, x);
                        }
                    }
                }
                if any {
                    out.push((cell, w));
                }
            }
            out
        })
        .collect()
}

/// Crop columns handled together in [`accumulate`].
const LANES: usize = 4;

/// Up to [`LANES`] consecutive crop columns `cell, cell + 1, …` that one block column overlaps, with their
/// weights transposed, `w[u][lane] = a_u` of column `cell + lane` (0 past `len`).
#[derive(Debug, Clone)]
struct Columns {
    cell: usize,
    len: usize,
    w: [[f64; LANES]; 8],
}

/// The x weights of one block column in groups of [`LANES`] columns.
fn column_groups(cells: &[(usize, [f64; 8])]) -> Vec<Columns> {
    cells
        .chunks(LANES)
        .map(|group| {
            let mut w = [[0.0; LANES]; 8];
            for (lane, (_, a)) in group.iter().enumerate() {
                for (u, wu) in w.iter_mut().enumerate() {
                    wu[lane] = a[u];
                }
            }
            Columns { cell: group[0].0, len: group.len(), w }
        })
        .collect()
}

/// Adds one block's share to the component's cell sums: for each cell `(cx, cy)` the block overlaps,
/// `Σ_k (F_k·a_u(cx))·b_v(cy)` over its coefficients in decoding order, [`LANES`] columns at a time in
/// independent sums (no dependency chain from one product to the next within a lane group).
fn accumulate(
    block: &Block,
    quant: &[f64; 64],
    xs: &[Columns],
    ys: &[(usize, [f64; 8])],
    nx: usize,
    acc: &mut [[f64; LANES]],
    sums: &mut [f64],
) {
    if block.len == 1 {
        // the DC alone (most chroma blocks): each cell's sum is its one product, added directly
        let f = f64::from(block.coefs[0].1) * quant[0];
        for &(cy, b) in ys {
            for cols in xs {
                let start = cy * nx + cols.cell;
                for (s, w) in sums[start..start + cols.len].iter_mut().zip(cols.w[0]) {
                    *s += f * w * b[0];
                }
            }
        }
        return;
    }
    accumulate_groups(block, quant, xs, ys, nx, acc, sums);
}

/// [`accumulate`] for any number of column groups and crop rows, the partial sums in `acc`.
fn accumulate_groups(
    block: &Block,
    quant: &[f64; 64],
    xs: &[Columns],
    ys: &[(usize, [f64; 8])],
    nx: usize,
    acc: &mut [[f64; LANES]],
    sums: &mut [f64],
) {
    let acc = &mut acc[..xs.len() * ys.len()];
    acc.fill([0.0; LANES]);
    for &(k, value) in &block.coefs[..block.len] {
        let f = f64::from(value) * quant[usize::from(k)];
        let nat = usize::from(ZIGZAG[usize::from(k)]);
        let (u, v) = (nat & 7, (nat >> 3) & 7);
        let mut pairs = acc.iter_mut();
        for (_, b) in ys {
            let bv = b[v];
            for (cols, a) in xs.iter().zip(&mut pairs) {
                for (a, w) in a.iter_mut().zip(cols.w[u]) {
                    *a += f * w * bv;
                }
            }
        }
    }
    let mut pairs = acc.iter();
    for &(cy, _) in ys {
        for (cols, a) in xs.iter().zip(&mut pairs) {
            let start = cy * nx + cols.cell;
            for (s, a) in sums[start..start + cols.len].iter_mut().zip(a) {
                *s += a;
            }
        }
    }
}

/// The sums of a block that overlaps one column group and `NY` crop rows (nearly every block of the iRat
/// crop), multiply-added as [`decode_block`] decodes each coefficient: the products and their order of
/// [`accumulate_groups`], with the `NY` partial sums in registers, so that the arithmetic runs beside the
/// entropy decoding instead of after it, and no coefficient waits for the store of the one before.
struct RowSums<'a, const NY: usize> {
    acc: [[f64; LANES]; NY],
    quant: &'a [f64; 64],
    cols: &'a Columns,
    ys: [&'a (usize, [f64; 8]); NY],
}

impl<'a, const NY: usize> RowSums<'a, NY> {
    #[inline(always)]
    fn new(quant: &'a [f64; 64], cols: &'a Columns, ys: [&'a (usize, [f64; 8]); NY]) -> Self {
        RowSums { acc: [[0.0; LANES]; NY], quant, cols, ys }
    }

    /// Adds the block's partial sums to the component's cell sums (`nx` cells a row).
    #[inline(always)]
    fn finish(&self, nx: usize, sums: &mut [f64]) {
        for (a, &&(cy, _)) in self.acc.iter().zip(&self.ys) {
            let start = cy * nx + self.cols.cell;
            for (s, a) in sums[start..start + self.cols.len].iter_mut().zip(a) {
                *s += a;
            }
        }
    }
}

impl<const NY: usize> Coefficients for RowSums<'_, NY> {
    #[inline(always)]
    fn put(&mut self, k: usize, value: i32) {
        let f = f64::from(value) * self.quant[k & 63];
        let nat = usize::from(ZIGZAG[k & 63]);
        let (u, v) = (nat & 7, (nat >> 3) & 7);
        let w = self.cols.w[u];
        for (a, (_, b)) in self.acc.iter_mut().zip(self.ys) {
            let bv = b[v];
            for (a, w) in a.iter_mut().zip(w) {
                *a += f * w * bv;
            }
        }
    }
}

/// Decodes one block into a [`RowSums`] and adds it to `sums`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn decode_rows<const NY: usize>(
    bits: &mut Bits,
    entropy: &Entropy,
    c: &ScanComponent<'_>,
    pred: &mut i32,
    cols: &Columns,
    ys: [&(usize, [f64; 8]); NY],
    nx: usize,
    sums: &mut [f64],
) -> Result<()> {
    let mut rows = RowSums::new(&c.quant, cols, ys);
    decode_block(bits, entropy, (c.dc, c.ac), pred, &mut rows)?;
    rows.finish(nx, sums);
    Ok(())
}

fn u16_at(data: &[u8], pos: usize) -> Result<u16> {
    match data.get(pos..pos + 2) {
        Some(b) => Ok(u16::from_be_bytes([b[0], b[1]])),
        None => bad(format!("JPEG ends inside a marker segment (byte {pos})")),
    }
}

/// The tables and frame header read before the scan.
#[derive(Default)]
struct Headers {
    quant: [Option<[f64; 64]>; 4],
    dc: [Option<Huffman>; 4],
    ac: [Option<Huffman>; 4],
    frame: Option<(u32, u32, Vec<Component>)>,
    restart_interval: u32,
    adobe_transform: Option<u8>,
}

/// `Σ (R + G + B)` over each block of `cells(width, height)` for the JPEG `data` (see the module docs).
///
/// `cells` gets the image size from the frame header and returns the crop blocks, or an error message if
/// the crop does not fit.
pub(crate) fn block_sums(
    data: &[u8],
    cells: impl FnOnce(u32, u32) -> std::result::Result<Cells, String>,
    cache: &mut Option<Plan>,
) -> Result<Outcome> {
    if !data.starts_with(&[0xFF, 0xD8]) {
        return bad("no JPEG start-of-image marker");
    }
    let mut pos = 2;
    let mut headers = Headers::default();
    loop {
        let (code, seg, next) = next_segment(data, pos)?;
        pos = next;
        let outcome = match code {
            0xC0 | 0xC1 => frame_header(seg, &mut headers)?,
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => {
                Some(Outcome::Unsupported("progressive, lossless or arithmetic-coded JPEG"))
            }
            0xC4 => huffman_tables(seg, &mut headers)?,
            0xDB => quantisation_tables(seg, &mut headers)?,
            0xDD => {
                if seg.len() != 2 {
                    return bad("restart interval segment is not 2 bytes");
                }
                headers.restart_interval = u32::from(u16::from_be_bytes([seg[0], seg[1]]));
                None
            }
            0xEE if seg.len() >= 12 && seg.starts_with(b"Adobe") => {
                headers.adobe_transform = Some(seg[11]);
                None
            }
            0xDA => return start_of_scan(data, pos, seg, headers, cells, cache),
            _ => None, // APPn, COM and the rest: skipped
        };
        if let Some(outcome) = outcome {
            return Ok(outcome);
        }
    }
}

/// The marker segment at `pos` (`FF`, fill `FF`s, its code, length): `(code, body, position after it)`.
fn next_segment(data: &[u8], mut pos: usize) -> Result<(u8, &[u8], usize)> {
    if data.get(pos) != Some(&0xFF) {
        return bad(format!("expected a marker at byte {pos}"));
    }
    while data.get(pos) == Some(&0xFF) {
        pos += 1;
    }
    let Some(&code) = data.get(pos) else { return bad("JPEG ends before its first scan") };
    pos += 1;
    if matches!(code, 0xD0..=0xD9 | 0x01) {
        return bad(format!("unexpected marker FF{code:02X} before the first scan"));
    }
    let len = usize::from(u16_at(data, pos)?);
    if len < 2 || pos + len > data.len() {
        return bad(format!("marker FF{code:02X} segment of length {len} does not fit the data"));
    }
    Ok((code, &data[pos + 2..pos + len], pos + len))
}

/// A baseline or extended frame header (`SOF0`, `SOF1`); `Some` if this decoder does not take the frame.
fn frame_header(seg: &[u8], headers: &mut Headers) -> Result<Option<Outcome>> {
    if headers.frame.is_some() {
        return bad("two frame headers");
    }
    if seg.len() < 6 {
        return bad("short frame header");
    }
    if seg[0] != 8 {
        return Ok(Some(Outcome::Unsupported("sample precision other than 8 bits")));
    }
    let height = u32::from(u16::from_be_bytes([seg[1], seg[2]]));
    let width = u32::from(u16::from_be_bytes([seg[3], seg[4]]));
    let n = usize::from(seg[5]);
    if seg.len() != 6 + 3 * n {
        return bad(format!("frame header of {n} components has length {}", seg.len()));
    }
    if height == 0 {
        return Ok(Some(Outcome::Unsupported("height given by a DNL marker")));
    }
    if width == 0 {
        return bad("frame width 0");
    }
    if n != 1 && n != 3 {
        return Ok(Some(Outcome::Unsupported("neither 1 nor 3 components")));
    }
    let mut comps = Vec::with_capacity(n);
    for c in seg[6..].chunks_exact(3) {
        let (h, v, q) = (u32::from(c[1] >> 4), u32::from(c[1] & 15), usize::from(c[2]));
        if !(1..=4).contains(&h) || !(1..=4).contains(&v) || q > 3 {
            return bad(format!("component {} has sampling {h}×{v}, table {q}", c[0]));
        }
        comps.push(Component { id: c[0], h, v, quant: q, dc: 0, ac: 0 });
    }
    headers.frame = Some((width, height, comps));
    Ok(None)
}

/// A `DHT` segment (one or more tables).
fn huffman_tables(mut s: &[u8], headers: &mut Headers) -> Result<Option<Outcome>> {
    while !s.is_empty() {
        if s.len() < 17 {
            return bad("short Huffman table segment");
        }
        let (class, id) = (s[0] >> 4, usize::from(s[0] & 15));
        if class > 1 || id > 3 {
            return bad(format!("Huffman table class {class} id {id}"));
        }
        let counts: [u8; 16] = s[1..17].try_into().map_err(|_| JpegError("Huffman counts".into()))?;
        let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
        if total > 256 || s.len() < 17 + total {
            return bad(format!("Huffman table with {total} symbols does not fit its segment"));
        }
        let table = Huffman::new(&counts, &s[17..17 + total], class == 0)?;
        if class == 0 {
            headers.dc[id] = Some(table);
        } else {
            headers.ac[id] = Some(table);
        }
        s = &s[17 + total..];
    }
    Ok(None)
}

/// A `DQT` segment (one or more tables, kept in zigzag order).
fn quantisation_tables(mut s: &[u8], headers: &mut Headers) -> Result<Option<Outcome>> {
    while !s.is_empty() {
        let (precision, id) = (s[0] >> 4, usize::from(s[0] & 15));
        let size = if precision == 0 { 64 } else { 128 };
        if precision > 1 || id > 3 || s.len() < 1 + size {
            return bad(format!("quantisation table precision {precision} id {id} does not fit"));
        }
        let mut q = [0.0; 64];
        for (k, v) in q.iter_mut().enumerate() {
            *v = if precision == 0 {
                f64::from(s[1 + k])
            } else {
                f64::from(u16::from_be_bytes([s[1 + 2 * k], s[2 + 2 * k]]))
            };
        }
        headers.quant[id] = Some(q);
        s = &s[1 + size..];
    }
    Ok(None)
}

/// The scan header (`SOS`) at the end of the headers: checks it against the frame and decodes the scan.
fn start_of_scan(
    data: &[u8],
    pos: usize,
    seg: &[u8],
    mut headers: Headers,
    cells: impl FnOnce(u32, u32) -> std::result::Result<Cells, String>,
    cache: &mut Option<Plan>,
) -> Result<Outcome> {
    let Some((width, height, mut comps)) = headers.frame.take() else {
        return bad("scan before the frame header");
    };
    if comps.len() == 3 && headers.adobe_transform == Some(0) {
        return Ok(Outcome::Unsupported("Adobe RGB (untransformed) colour"));
    }
    let n = usize::from(*seg.first().unwrap_or(&0));
    if seg.len() != 4 + 2 * n || n == 0 {
        return bad("scan header length");
    }
    if n != comps.len() {
        return Ok(Outcome::Unsupported("several scans (non-interleaved)"));
    }
    for (k, c) in seg[1..1 + 2 * n].chunks_exact(2).enumerate() {
        let comp = &mut comps[k];
        if comp.id != c[0] {
            return bad(format!("scan component {} is not frame component {}", c[0], comp.id));
        }
        (comp.dc, comp.ac) = (usize::from(c[1] >> 4), usize::from(c[1] & 15));
        if comp.dc > 3 || comp.ac > 3 {
            return bad("scan Huffman table id above 3");
        }
    }
    let tail = &seg[1 + 2 * n..];
    if tail != [0, 63, 0] {
        return bad(format!("baseline scan with spectral selection / approximation {tail:?}"));
    }
    let cells = cells(width, height).map_err(JpegError)?;
    let frame = Frame { width, height, comps: &comps, restart_interval: headers.restart_interval };
    scan(data, pos, &frame, &headers, cells, cache)
}

/// The frame header's facts a scan needs.
struct Frame<'a> {
    width: u32,
    height: u32,
    comps: &'a [Component],
    restart_interval: u32,
}

impl Frame<'_> {
    /// A single-component scan is not interleaved: its MCU is one block.
    fn single(&self) -> bool {
        self.comps.len() == 1
    }

    fn max_sampling(&self) -> (u32, u32) {
        let hmax = self.comps.iter().map(|c| c.h).max().unwrap_or(1);
        let vmax = self.comps.iter().map(|c| c.v).max().unwrap_or(1);
        (hmax, vmax)
    }

    /// `(MCU columns, MCU rows)`.
    fn mcus(&self) -> (usize, usize) {
        let (hmax, vmax) = self.max_sampling();
        let (mcu_w, mcu_h) = if self.single() { (8, 8) } else { (8 * hmax, 8 * vmax) };
        (self.width.div_ceil(mcu_w) as usize, self.height.div_ceil(mcu_h) as usize)
    }

    /// Blocks of component `c` in one MCU, `(across, down)`.
    fn blocks_per_mcu(&self, c: &Component) -> (usize, usize) {
        if self.single() {
            (1, 1)
        } else {
            (c.h as usize, c.v as usize)
        }
    }
}

/// Image size, sampling factors and crop: what a [`Plan`] is for.
type PlanKey = (u32, u32, Vec<(u32, u32)>, Cells);

/// The per-axis weights of every component for one image size, sampling and crop: computed once and kept
/// by the caller for the next frame of the same kind.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    key: PlanKey,
    /// Per component: per block column its column groups, per block row its crop rows and weights `b_v`.
    axes: Vec<(Vec<Vec<Columns>>, AxisWeights)>,
}

impl Plan {
    /// The plan for `frame` and `cells`, from `cache` if it holds it.
    fn get<'c>(frame: &Frame<'_>, cells: Cells, cache: &'c mut Option<Plan>) -> &'c Plan {
        let key = (frame.width, frame.height, frame.comps.iter().map(|c| (c.h, c.v)).collect::<Vec<_>>(), cells);
        if cache.as_ref().is_some_and(|p| p.key != key) {
            *cache = None;
        }
        cache.get_or_insert_with(|| Plan::new(frame, cells, key))
    }

    fn new(frame: &Frame<'_>, cells: Cells, key: PlanKey) -> Plan {
        let (hmax, vmax) = frame.max_sampling();
        let (mcus_x, mcus_y) = frame.mcus();
        let axes = frame
            .comps
            .iter()
            .map(|c| {
                let (bh, bv) = frame.blocks_per_mcu(c);
                let ratio = |max: u32, f: u32| if max.is_multiple_of(f) { max / f } else { 1 };
                let xs = axis_weights(mcus_x * bh, ratio(hmax, c.h), cells.x0, cells.bx, cells.nx);
                (
                    xs.iter().map(|w| column_groups(w)).collect(),
                    axis_weights(mcus_y * bv, ratio(vmax, c.v), cells.y0, cells.by, cells.ny),
                )
            })
            .collect();
        Plan { key, axes }
    }
}

/// One component's share of the scan: its tables, blocks per MCU and weights.
struct ScanComponent<'a> {
    quant: [f64; 64],
    dc: &'a Huffman,
    ac: &'a Huffman,
    bh: usize,
    bv: usize,
    xs: &'a [Vec<Columns>],
    ys: &'a AxisWeights,
}

/// The scan's components with their tables; `Err(reason)` inside for a sampling this decoder does not take.
fn scan_components<'a>(
    frame: &Frame<'_>,
    headers: &'a Headers,
    plan: &'a Plan,
) -> Result<std::result::Result<Vec<ScanComponent<'a>>, &'static str>> {
    let (hmax, vmax) = frame.max_sampling();
    let mut out = Vec::with_capacity(frame.comps.len());
    for (c, (xs, ys)) in frame.comps.iter().zip(&plan.axes) {
        if !hmax.is_multiple_of(c.h) || !vmax.is_multiple_of(c.v) {
            return Ok(Err("sampling factors that do not divide the largest"));
        }
        let missing = |what: &str| JpegError(format!("component {}: no {what}", c.id));
        let quant = headers.quant[c.quant].ok_or_else(|| missing("quantisation table"))?;
        let dc = headers.dc[c.dc].as_ref().ok_or_else(|| missing("DC Huffman table"))?;
        let ac = headers.ac[c.ac].as_ref().ok_or_else(|| missing("AC Huffman table"))?;
        let (bh, bv) = frame.blocks_per_mcu(c);
        out.push(ScanComponent { quant, dc, ac, bh, bv, xs, ys });
    }
    Ok(Ok(out))
}

/// Decodes the scan at `pos` up to the crop's last MCU row and accumulates the block sums.
fn scan(
    data: &[u8],
    pos: usize,
    frame: &Frame<'_>,
    headers: &Headers,
    cells: Cells,
    cache: &mut Option<Plan>,
) -> Result<Outcome> {
    let plan = Plan::get(frame, cells, cache);
    let comps = match scan_components(frame, headers, plan)? {
        Ok(comps) => comps,
        Err(reason) => return Ok(Outcome::Unsupported(reason)),
    };
    // the last MCU row any component needs
    let last_row = comps.iter().map(|c| c.ys.iter().rposition(|w| !w.is_empty()).map_or(0, |r| r / c.bv)).max();
    let (mcus_x, mcus_y) = frame.mcus();
    let rows = last_row.unwrap_or(0).min(mcus_y - 1) + 1;
    let mut sums = vec![vec![0.0f64; cells.nx * cells.ny]; comps.len()];
    let entropy = Entropy::read(data, pos);
    decode_mcus(&entropy, &comps, (mcus_x, rows), frame.restart_interval, cells.nx, &mut sums)?;
    let area = f64::from(cells.bx) * f64::from(cells.by);
    let out = if frame.single() {
        sums[0].iter().map(|&y| 3.0 * (y + 128.0 * area)).collect()
    } else {
        let (cb, cr) = (1.772 - 0.344136, 1.402 - 0.714136);
        (0..cells.nx * cells.ny)
            .map(|i| 3.0 * (sums[0][i] + 128.0 * area) + cb * sums[1][i] + cr * sums[2][i])
            .collect()
    };
    Ok(Outcome::Sums { width: frame.width, height: frame.height, sums: out })
}

/// The MCU loop over `mcus = (columns, rows)`: entropy-decodes every block, restart intervals included, and
/// adds the blocks that overlap the crop into `sums` (per component, row-major cells `nx` wide).
fn decode_mcus(
    entropy: &Entropy,
    comps: &[ScanComponent<'_>],
    (mcus_x, mcus_y): (usize, usize),
    restart_interval: u32,
    nx: usize,
    sums: &mut [Vec<f64>],
) -> Result<()> {
    let mut bits = Bits::at(entropy, 0);
    let mut pred = vec![0i32; comps.len()];
    let mut block = Block { coefs: [(0, 0); 64], len: 0 };
    let most = comps.iter().flat_map(|c| c.xs.iter()).map(Vec::len).max().unwrap_or(0)
        * comps.iter().flat_map(|c| c.ys.iter()).map(Vec::len).max().unwrap_or(0);
    let mut acc = vec![[0.0; LANES]; most];
    let (mut to_restart, mut next_rst) = (restart_interval, 0u8);
    for my in 0..mcus_y {
        for mx in 0..mcus_x {
            if restart_interval > 0 {
                if to_restart == 0 {
                    bits.restart(entropy, next_rst)?;
                    next_rst = (next_rst + 1) & 7;
                    to_restart = restart_interval;
                    pred.fill(0);
                }
                to_restart -= 1;
            }
            for ((c, pred), sums) in comps.iter().zip(&mut pred).zip(sums.iter_mut()) {
                for by in 0..c.bv {
                    let ys = &c.ys[my * c.bv + by];
                    for bx in 0..c.bh {
                        let xs = &c.xs[mx * c.bh + bx];
                        let (b, tables) = (&mut bits, (c.dc, c.ac));
                        match (&xs[..], &ys[..]) {
                            ([], _) | (_, []) => decode_block(b, entropy, tables, pred, &mut Discard)?,
                            ([g], [y0]) => decode_rows(b, entropy, c, pred, g, [y0], nx, sums)?,
                            ([g], [y0, y1]) => decode_rows(b, entropy, c, pred, g, [y0, y1], nx, sums)?,
                            ([g], [y0, y1, y2]) => decode_rows(b, entropy, c, pred, g, [y0, y1, y2], nx, sums)?,
                            ([g], [y0, y1, y2, y3]) => decode_rows(b, entropy, c, pred, g, [y0, y1, y2, y3], nx, sums)?,
                            _ => {
                                decode_block(b, entropy, tables, pred, &mut block)?;
                                accumulate(&block, &c.quant, xs, ys, nx, &mut acc, sums);
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// JPEG `EXTEND`: a `t`-bit magnitude category value as a signed difference.
#[inline]
fn extend(v: u32, t: u32) -> i32 {
    if t == 0 {
        0
    } else if v < 1 << (t - 1) {
        v as i32 - (1 << t) + 1
    } else {
        v as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bits MSB first, `FF` stuffed, padded with ones.
    #[derive(Default)]
    struct Writer {
        out: Vec<u8>,
        acc: u32,
        n: u32,
    }

    impl Writer {
        fn put(&mut self, value: u32, bits: u32) {
            for i in (0..bits).rev() {
                self.acc = (self.acc << 1) | ((value >> i) & 1);
                self.n += 1;
                if self.n == 8 {
                    self.out.push(self.acc as u8);
                    if self.acc == 0xFF {
                        self.out.push(0);
                    }
                    (self.acc, self.n) = (0, 0);
                }
            }
        }
        fn align(&mut self) {
            while self.n != 0 {
                self.put(1, 1);
            }
        }
    }

    fn segment(out: &mut Vec<u8>, marker: u8, body: &[u8]) {
        out.extend([0xFF, marker]);
        out.extend(((body.len() + 2) as u16).to_be_bytes());
        out.extend(body);
    }

    /// A grey `8·means.len() × 8` baseline JPEG whose blocks are flat at `means` (DC only): DC table with
    /// every category a 4-bit code (category `t` is code `t`), AC table with one code `0` = end of block,
    /// quantisation 1, a restart interval of `restart` MCUs (0: none), restart markers numbered from
    /// `first_rst`.
    fn flat_jpeg(means: &[u8], restart: u16, first_rst: u8) -> Vec<u8> {
        let mut out = vec![0xFF, 0xD8];
        let mut dqt = vec![0u8];
        dqt.extend([1u8; 64]);
        segment(&mut out, 0xDB, &dqt);
        let w = (8 * means.len()) as u16;
        let mut sof = vec![8, 0, 8];
        sof.extend(w.to_be_bytes());
        sof.extend([1, 1, 0x11, 0]);
        segment(&mut out, 0xC0, &sof);
        let mut dht = vec![0x00, 0, 0, 0, 12, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        dht.extend(0..12u8);
        segment(&mut out, 0xC4, &dht);
        segment(&mut out, 0xC4, &[0x10, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
        if restart > 0 {
            segment(&mut out, 0xDD, &restart.to_be_bytes());
        }
        segment(&mut out, 0xDA, &[1, 1, 0x00, 0, 63, 0]);
        let mut bits = Writer::default();
        let (mut pred, mut rst) = (0i32, first_rst);
        for (k, &m) in means.iter().enumerate() {
            if restart > 0 && k > 0 && k % usize::from(restart) == 0 {
                bits.align();
                bits.out.extend([0xFF, 0xD0 + (rst & 7)]);
                rst += 1;
                pred = 0;
            }
            let dc = 8 * (i32::from(m) - 128);
            let diff = dc - pred;
            pred = dc;
            let t = 32 - diff.unsigned_abs().leading_zeros();
            bits.put(t, 4);
            let v = if diff < 0 { (diff - 1) as u32 & ((1 << t) - 1) } else { diff as u32 };
            bits.put(v, t);
            bits.put(0, 1); // end of block
        }
        bits.align();
        out.extend(bits.out);
        out.extend([0xFF, 0xD9]);
        out
    }

    fn whole_blocks(n: usize) -> impl FnOnce(u32, u32) -> std::result::Result<Cells, String> {
        move |_, _| Ok(Cells { x0: 0, y0: 0, bx: 8, by: 8, nx: n, ny: 1 })
    }

    fn sums(data: &[u8], n: usize) -> Result<Vec<f64>> {
        match block_sums(data, whole_blocks(n), &mut None)? {
            Outcome::Sums { width, height, sums } => {
                assert_eq!((width, height), (8 * n as u32, 8));
                Ok(sums)
            }
            Outcome::Unsupported(why) => panic!("unsupported: {why}"),
        }
    }

    #[test]
    fn flat_blocks_give_their_sums_with_and_without_restarts() {
        let means = [0u8, 17, 128, 200, 255, 3, 90];
        for restart in [0u16, 1, 2, 3] {
            let s = sums(&flat_jpeg(&means, restart, 0), means.len()).unwrap();
            for (got, &m) in s.iter().zip(&means) {
                let want = 3.0 * 64.0 * f64::from(m);
                assert!((got - want).abs() < 1e-9, "restart {restart}: {got} vs {want}");
            }
        }
        // half-block cells: columns 4..12 straddle blocks 0 and 1
        let data = flat_jpeg(&[10, 30], 0, 0);
        let Ok(Outcome::Sums { sums, .. }) =
            block_sums(&data, |_, _| Ok(Cells { x0: 4, y0: 2, bx: 8, by: 3, nx: 1, ny: 1 }), &mut None)
        else {
            panic!("a decode")
        };
        assert!((sums[0] - 3.0 * 3.0 * (4.0 * 10.0 + 4.0 * 30.0)).abs() < 1e-9, "{sums:?}");
    }

    #[test]
    fn restart_markers_and_garbage_are_checked() {
        let means = [40u8, 50, 60, 70];
        // restart markers numbered from 1 instead of 0
        let e = sums(&flat_jpeg(&means, 1, 1), 4).unwrap_err();
        assert!(e.0.contains("RST0"), "{e:?}");
        // a missing restart: intervals of 2 MCUs encoded, 1 declared
        let mut data = flat_jpeg(&means, 2, 0);
        let dri = data.windows(2).position(|w| w == [0xFF, 0xDD]).unwrap();
        data[dri + 5] = 1;
        assert!(sums(&data, 4).is_err());
        // truncated: the entropy data ends after the first block
        let data = flat_jpeg(&means, 0, 0);
        let sos = data.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap() + 10;
        let mut cut = data[..sos + 1].to_vec();
        cut.extend([0xFF, 0xD9]);
        let e = sums(&cut, 4).unwrap_err();
        assert!(e.0.contains("ends"), "{e:?}");
        // all-one bits: code 1111 is category 15 (not in the table: 12 codes), or an AC code 1 (none)
        let mut ones = data.clone();
        ones.splice(sos..data.len() - 2, [0xFF, 0x00, 0xFF, 0x00, 0xFF, 0x00]);
        assert!(sums(&ones, 4).is_err());
        // not a JPEG, and a frame header relabelled progressive
        assert!(block_sums(b"GIF89a", whole_blocks(1), &mut None).is_err());
        let mut prog = flat_jpeg(&means, 0, 0);
        let sof = prog.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
        prog[sof + 1] = 0xC2;
        assert!(matches!(block_sums(&prog, whole_blocks(4), &mut None), Ok(Outcome::Unsupported(_))));
        // a segment longer than the data
        assert!(block_sums(&data[..30], whole_blocks(4), &mut None).is_err());
    }

    #[test]
    fn entropy_data_is_unstuffed_and_split_at_restart_markers() {
        // 0x12, a stuffed FF, 0x34, fill bytes, RST0, 0x56, EOI: two intervals, each followed by zeros
        let jpeg = [0xAA, 0x12, 0xFF, 0x00, 0x34, 0xFF, 0xFF, 0xFF, 0xD0, 0x56, 0xFF, 0xD9];
        let e = Entropy::read(&jpeg, 1);
        let [a, b] = e.intervals[..] else { panic!("{:?}", e.intervals) };
        assert_eq!(&e.data[a.start..a.end], &[0x12, 0xFF, 0x34]);
        assert_eq!((a.rst, a.marker_at, a.origin), (Some(0), 7, 1));
        assert_eq!(&e.data[b.start..b.end], &[0x56]);
        assert_eq!((b.rst, b.marker_at, b.origin), (None, 10, 9));
        assert!(e.data[a.end..b.start].iter().chain(&e.data[b.end..]).all(|&x| x == 0));
        assert!(e.data.len() >= b.end + PAD);
        // reading past an interval is counted, and a restart then moves to the next one
        let mut bits = Bits::at(&e, 0);
        bits.refill(&e.data);
        assert_eq!(bits.buf >> 40, 0x12FF34);
        bits.consume(24);
        assert!(!bits.overrun());
        bits.restart(&e, 0).unwrap();
        bits.refill(&e.data);
        assert_eq!(bits.buf >> 56, 0x56);
        bits.consume(9);
        assert!(bits.overrun());
        // data without any marker is one interval to its end
        let e = Entropy::read(&[1, 2, 3], 0);
        assert_eq!((e.intervals.len(), e.intervals[0].end, e.intervals[0].rst), (1, 3, None));
    }

    #[test]
    fn register_sums_are_bit_for_bit_the_general_ones() {
        // a few thousand random blocks, weights and row counts: the sums kept in registers while decoding
        // (RowSums) must be the very same f64 sums as the general path's (same products, same order)
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut unit = || (next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let mut quant = [0.0; 64];
        quant.iter_mut().for_each(|q| *q = 1.0 + 40.0 * (unit() + 0.5));
        for trial in 0..2000 {
            let mut block = Block { coefs: [(0, 0); 64], len: 1 + trial % 40 };
            for (i, c) in block.coefs[..block.len].iter_mut().enumerate() {
                *c = ((i * 63 / block.len) as u8, (unit() * 600.0) as i32);
            }
            let lanes = 1 + trial % LANES;
            let mut w = [[0.0; LANES]; 8];
            w.iter_mut().flatten().take(8 * LANES).for_each(|x| *x = unit() * 9.0);
            let cols = Columns { cell: trial % 3, len: lanes, w };
            let ny = 1 + trial % 4;
            let ys: Vec<(usize, [f64; 8])> = (0..ny).map(|r| (r, std::array::from_fn(|_| unit() * 7.0))).collect();
            let nx = 8;
            let (mut general, mut fast) = (vec![0.0; nx * ny], vec![0.0; nx * ny]);
            let mut acc = vec![[0.0; LANES]; ny];
            accumulate_groups(&block, &quant, std::slice::from_ref(&cols), &ys, nx, &mut acc, &mut general);
            fn rows<const NY: usize>(block: &Block, rows: &mut RowSums<'_, NY>, nx: usize, sums: &mut [f64]) {
                block.coefs[..block.len].iter().for_each(|&(k, value)| rows.put(usize::from(k), value));
                rows.finish(nx, sums);
            }
            match &ys[..] {
                [y0] => rows(&block, &mut RowSums::new(&quant, &cols, [y0]), nx, &mut fast),
                [y0, y1] => rows(&block, &mut RowSums::new(&quant, &cols, [y0, y1]), nx, &mut fast),
                [y0, y1, y2] => rows(&block, &mut RowSums::new(&quant, &cols, [y0, y1, y2]), nx, &mut fast),
                [y0, y1, y2, y3] => rows(&block, &mut RowSums::new(&quant, &cols, [y0, y1, y2, y3]), nx, &mut fast),
                _ => unreachable!("1 to 4 rows"),
            }
            assert!(general.iter().any(|&s| s != 0.0), "trial {trial}: nothing summed");
            assert_eq!(
                general.iter().map(|s| s.to_bits()).collect::<Vec<_>>(),
                fast.iter().map(|s| s.to_bits()).collect::<Vec<_>>(),
                "trial {trial}"
            );
        }
    }

    #[test]
    fn weights_of_whole_blocks_are_the_dc_term() {
        // a cell covering a whole 8-pixel block: a_0 = 8·(1/√2)/2, every other a_u = 0
        let w = axis_weights(1, 1, 0, 8, 1);
        assert!((w[0][0].1[0] - 8.0 * std::f64::consts::FRAC_1_SQRT_2 / 2.0).abs() < 1e-12);
        assert!(w[0][0].1[1..].iter().all(|a| a.abs() < 1e-12), "{:?}", w[0][0].1);
        // a chroma block (ratio 2) covers 16 pixels: cells 0 (0..6), 1 (6..12), 2 (12..18)
        let w = axis_weights(1, 2, 0, 6, 3);
        assert_eq!(w[0].iter().map(|(c, _)| *c).collect::<Vec<_>>(), vec![0, 1, 2]);
        assert!((w[0][2].1[0] - 4.0 * std::f64::consts::FRAC_1_SQRT_2 / 2.0).abs() < 1e-12);
    }
}
