//! [`BagReader`]: the index through the `rosbag` crate, a time-ordered k-way merge over chunks, and a scanning
//! fallback for bags without a usable index.
use crate::format::{self, parse_record, Fields, RecordError};
use crate::{BagError, BagInfo, BagMessage, ChunkSummary, Compression, Stamp, TopicInfo};
use std::borrow::Cow;
use std::collections::{BinaryHeap, HashMap};
use std::fmt;
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A connection of a bag: what one publisher recorded on one topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionInfo {
    /// Connection id (as stored in the bag).
    pub id: u32,
    /// Topic.
    pub topic: String,
    /// ROS type, e.g. `nav_msgs/Odometry`.
    pub msg_type: String,
    /// MD5 sum of the type, 32 lower-case hex digits.
    pub md5sum: String,
    /// Full message definition, dependencies included, as stored by the recorder.
    pub definition: String,
}

/// A message salvaged from a damaged chunk at open time.
#[derive(Debug, Clone)]
struct RawMsg {
    conn: u32,
    time: i64,
    data: Vec<u8>,
}

#[derive(Debug, Clone)]
struct Chunk {
    pos: u64,
    start: i64,
    end: i64,
    /// (connection id, messages) in the chunk.
    counts: Vec<(u32, u32)>,
    compression: Compression,
    compressed_size: u64,
    uncompressed_size: u64,
    /// Messages recovered from a chunk cut by the end of the file (read at open; the chunk is not re-read).
    salvaged: Option<Arc<Vec<RawMsg>>>,
}

/// Where a bag stops making sense.
#[derive(Debug, Clone)]
struct Damage {
    offset: u64,
    what: String,
    kind: DamageKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DamageKind {
    Truncated,
    Corrupt,
    UnknownCompression,
    Decompress(Compression),
}

#[derive(Debug)]
struct ConnArcs {
    topic: Arc<str>,
    msg_type: Arc<str>,
    md5sum: Arc<str>,
}

/// Reads a ROS 1 bag (format 2.0).
///
/// [`open`](Self::open) reads the version line and file header with this crate's bounds-checked parser, then the
/// index (connection and chunk info records) with the `rosbag` crate, and checks it: counts equal to the header's,
/// chunk positions inside the chunk section, every chunk header readable, every connection id known. If any of
/// that fails (a bag cut while recording has `index_pos = 0`), the chunk section is scanned record by record
/// instead, and reading stops at the first damaged record; [`messages`](Self::messages) then yields every message
/// before the damage and the error last.
pub struct BagReader {
    path: PathBuf,
    file: File,
    size: u64,
    /// `true` when the index was good and is used.
    ///
    /// The `rosbag` crate reads the index through a memory map of the whole file; the map is dropped once the index
    /// is read, and every chunk is read with positional reads and this crate's parser, so the pages of a large bag
    /// do not stay resident for the whole run.
    indexed: bool,
    conns: Vec<ConnectionInfo>,
    arcs: Vec<ConnArcs>,
    by_id: HashMap<u32, usize>,
    /// Sorted by (start time, position).
    chunks: Vec<Chunk>,
    damage: Option<Damage>,
}

impl fmt::Debug for BagReader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BagReader")
            .field("path", &self.path)
            .field("size", &self.size)
            .field("indexed", &self.indexed)
            .field("connections", &self.conns.len())
            .field("chunks", &self.chunks.len())
            .field("damage", &self.damage)
            .finish()
    }
}

/// The file header fields.
struct Header {
    index_pos: u64,
    conn_count: u32,
    chunk_count: u32,
    /// Position of the first record after the file header.
    first_record: u64,
}

impl BagReader {
    /// Opens a bag and reads its index (or scans it, see the type's doc).
    ///
    /// # Errors
    /// [`BagError::Io`] if the file cannot be read; [`BagError::BadMagic`] or [`BagError::UnsupportedVersion`] for a
    /// file that is not a 2.0 bag; [`BagError::Truncated`] or [`BagError::Corrupt`] if the file header record
    /// itself is cut or malformed. Damage after the file header is not an error here: see
    /// [`messages`](Self::messages).
    pub fn open(path: impl AsRef<Path>) -> Result<BagReader, BagError> {
        let path = path.as_ref().to_path_buf();
        let io = |what| {
            let path = path.clone();
            move |source| BagError::Io { path, what, source }
        };
        let file = File::open(&path).map_err(io("open"))?;
        let size = file.metadata().map_err(io("stat"))?.len();
        let header = read_file_header(&path, &file, size)?;
        let mut reader = BagReader {
            path,
            file,
            size,
            indexed: false,
            conns: Vec::new(),
            arcs: Vec::new(),
            by_id: HashMap::new(),
            chunks: Vec::new(),
            damage: None,
        };
        let index_problem = reader.read_index(&header).err();
        if let Some(why) = index_problem {
            reader.indexed = false;
            reader.conns.clear();
            reader.chunks.clear();
            reader.scan(&header);
            if reader.damage.is_none() {
                reader.damage =
                    Some(Damage { offset: format::MAGIC.len() as u64, what: why, kind: DamageKind::Corrupt });
            }
        }
        reader.chunks.sort_by_key(|c| (c.start, c.pos));
        reader.arcs = reader
            .conns
            .iter()
            .map(|c| ConnArcs {
                topic: Arc::from(c.topic.as_str()),
                msg_type: Arc::from(c.msg_type.as_str()),
                md5sum: Arc::from(c.md5sum.as_str()),
            })
            .collect();
        reader.by_id = reader.conns.iter().enumerate().map(|(i, c)| (c.id, i)).collect();
        Ok(reader)
    }

    /// The bag's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The connections, in the order of the index (or of the scan).
    pub fn connections(&self) -> &[ConnectionInfo] {
        &self.conns
    }

    /// `true` if the index was used; `false` if the bag was scanned.
    pub fn is_indexed(&self) -> bool {
        self.indexed
    }

    /// The damage found at open (an invalid or missing index, or the first bad record of the scan), as the error
    /// [`messages`](Self::messages) yields after the last good message.
    pub fn damage(&self) -> Option<BagError> {
        self.damage.as_ref().map(|d| self.damage_error(d))
    }

    /// Start and end time, per-topic counts and types, per-chunk compression, file size.
    pub fn info(&self) -> BagInfo {
        let mut per_conn: HashMap<u32, u64> = HashMap::new();
        let mut chunks: Vec<ChunkSummary> = self
            .chunks
            .iter()
            .map(|c| {
                for &(conn, n) in &c.counts {
                    *per_conn.entry(conn).or_default() += u64::from(n);
                }
                ChunkSummary {
                    offset: c.pos,
                    compression: c.compression,
                    compressed_size: c.compressed_size,
                    uncompressed_size: c.uncompressed_size,
                    start: Stamp(c.start),
                    end: Stamp(c.end),
                    messages: c.counts.iter().map(|&(_, n)| u64::from(n)).sum(),
                }
            })
            .collect();
        chunks.sort_by_key(|c| c.offset);
        let mut topics: Vec<TopicInfo> = Vec::new();
        for c in &self.conns {
            let n = per_conn.get(&c.id).copied().unwrap_or(0);
            match topics.iter_mut().find(|t| t.topic == c.topic) {
                Some(t) => {
                    t.count += n;
                    t.connections += 1;
                }
                None => topics.push(TopicInfo {
                    topic: c.topic.clone(),
                    msg_type: c.msg_type.clone(),
                    md5sum: c.md5sum.clone(),
                    count: n,
                    connections: 1,
                }),
            }
        }
        topics.sort_by(|a, b| a.topic.cmp(&b.topic));
        let with_msgs = || self.chunks.iter().filter(|c| !c.counts.is_empty());
        BagInfo {
            path: self.path.clone(),
            size: self.size,
            start: Stamp(with_msgs().map(|c| c.start).min().unwrap_or(0)),
            end: Stamp(with_msgs().map(|c| c.end).max().unwrap_or(0)),
            messages: topics.iter().map(|t| t.count).sum(),
            topics,
            chunks,
            indexed: self.is_indexed(),
            damage: self.damage().map(|e| e.to_string()),
        }
    }

    /// The messages on `topics` (all topics if empty) in time order across all connections; equal times keep
    /// file order.
    ///
    /// Chunks are decompressed one at a time as the merge reaches their start time, and chunks holding none of
    /// the chosen topics are never read. An error (a chunk that does not decompress, a record running past its
    /// chunk, or the damage found at open) is yielded once and ends the iteration.
    pub fn messages(&self, topics: &[&str]) -> Messages<'_> {
        let wanted: Vec<bool> =
            self.conns.iter().map(|c| topics.is_empty() || topics.contains(&c.topic.as_str())).collect();
        let order: Vec<usize> = (0..self.chunks.len())
            .filter(|&i| {
                self.chunks[i].counts.iter().any(|&(conn, _)| self.by_id.get(&conn).is_some_and(|&k| wanted[k]))
            })
            .collect();
        Messages {
            reader: self,
            wanted,
            order,
            next: 0,
            heap: BinaryHeap::new(),
            seq: 0,
            done: false,
            scratch: Scratch::default(),
        }
    }

    /// Reads every chunk (decompressing it and parsing every record), as [`messages`](Self::messages) would:
    /// `(messages read, the first error)`. The index alone can describe a bag whose chunks are corrupt;
    /// this finds out. Costs one pass over the file.
    pub fn verify(&self) -> (u64, Option<BagError>) {
        let mut read = 0;
        for m in self.messages(&[]) {
            match m {
                Ok(_) => read += 1,
                Err(e) => return (read, Some(e)),
            }
        }
        (read, None)
    }

    fn damage_error(&self, d: &Damage) -> BagError {
        let (path, offset, what) = (self.path.clone(), d.offset, d.what.clone());
        match d.kind {
            DamageKind::Truncated => BagError::Truncated { path, offset, what },
            DamageKind::Corrupt => BagError::Corrupt { path, offset, what },
            DamageKind::UnknownCompression => BagError::UnknownCompression { path, offset, name: what },
            DamageKind::Decompress(c) => BagError::Decompress { path, offset, compression: c.as_str(), what },
        }
    }

    fn corrupt(&self, offset: u64, what: String) -> BagError {
        BagError::Corrupt { path: self.path.clone(), offset, what }
    }

    /// Reads and checks the index with the `rosbag` crate; `Err` says why it cannot be used.
    fn read_index(&mut self, h: &Header) -> Result<(), String> {
        if h.index_pos == 0 {
            return Err("bag has no index (index_pos = 0: it was not closed by its recorder); read by scanning".into());
        }
        if h.index_pos < h.first_record || h.index_pos > self.size {
            return Err(format!(
                "index_pos {} lies outside the chunk section ({} .. {} bytes); read by scanning",
                h.index_pos, h.first_record, self.size
            ));
        }
        let bag = rosbag::RosBag::new(&self.path).map_err(|e| format!("rosbag crate refuses the file: {e}"))?;
        // (chunk position, start, end, per-connection counts) of each chunk info record.
        type Info = (u64, i64, i64, Vec<(u32, u32)>);
        let mut infos: Vec<Info> = Vec::new();
        for rec in bag.index_records() {
            match rec.map_err(|e| format!("index record after offset {}: {e}; read by scanning", h.index_pos))? {
                rosbag::IndexRecord::Connection(c) => self.conns.push(ConnectionInfo {
                    id: c.id,
                    topic: c.topic.to_string(),
                    msg_type: c.tp.to_string(),
                    md5sum: c.md5sum.iter().map(|b| format!("{b:02x}")).collect(),
                    definition: c.message_definition.to_string(),
                }),
                rosbag::IndexRecord::ChunkInfo(ci) => {
                    let counts = ci.entries().map(|e| (e.conn_id, e.count)).collect();
                    infos.push((ci.chunk_pos, ns(ci.start_time), ns(ci.end_time), counts));
                }
                rosbag::IndexRecord::IndexData(_) => {}
            }
        }
        if self.conns.len() != h.conn_count as usize || infos.len() != h.chunk_count as usize {
            return Err(format!(
                "index holds {} connections and {} chunk infos, the file header says {} and {}; read by scanning",
                self.conns.len(),
                infos.len(),
                h.conn_count,
                h.chunk_count
            ));
        }
        let mut ids: Vec<u32> = self.conns.iter().map(|c| c.id).collect();
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) {
            return Err("index holds two connection records with the same id; read by scanning".into());
        }
        for (pos, start, end, counts) in infos {
            if pos < h.first_record || pos >= h.index_pos || start > end {
                return Err(format!(
                    "chunk info for offset {pos} (times {start}..{end}) does not fit the chunk section {}..{}",
                    h.first_record, h.index_pos
                ));
            }
            if let Some(&(conn, _)) = counts.iter().find(|(conn, _)| ids.binary_search(conn).is_err()) {
                return Err(format!("chunk info for offset {pos} names unknown connection {conn}; read by scanning"));
            }
            let ch = self.chunk_header(pos, h.index_pos).map_err(|e| format!("{e}; read by scanning"))?;
            self.chunks.push(Chunk {
                pos,
                start,
                end,
                counts,
                compression: ch.compression,
                compressed_size: ch.data_len,
                uncompressed_size: ch.size,
                salvaged: None,
            });
        }
        self.indexed = true;
        Ok(())
    }

    /// Reads the header of the chunk record at `pos` and checks that the record ends before `limit`.
    fn chunk_header(&self, pos: u64, limit: u64) -> Result<ChunkHeader, String> {
        let (fields_buf, data_len, data_pos) = read_record_head(&self.file, pos, limit)
            .map_err(|e| format!("chunk record at offset {pos}: {}", record_error_text(&e)))?;
        let fields = Fields::parse(&fields_buf).map_err(|e| format!("chunk record at offset {pos}: {e}"))?;
        let op = fields.op().map_err(|e| format!("chunk record at offset {pos}: {e}"))?;
        if op != format::OP_CHUNK {
            return Err(format!("record at offset {pos} has op {op:#04x}, expected a chunk (0x05)"));
        }
        let name = fields.str("compression").map_err(|e| format!("chunk at offset {pos}: {e}"))?;
        let compression = Compression::from_name(name)
            .ok_or_else(|| format!("chunk at offset {pos} has unknown compression {name:?}"))?;
        let size = fields.u32("size").map_err(|e| format!("chunk at offset {pos}: {e}"))?;
        Ok(ChunkHeader { compression, size: u64::from(size), data_len, data_pos })
    }

    /// Scans the file from the first record, collecting connections and chunks, until the end or the first
    /// damaged record (kept in `self.damage`).
    fn scan(&mut self, h: &Header) {
        let mut pos = h.first_record;
        while pos < self.size {
            match self.scan_record(pos) {
                Ok(next) => pos = next,
                Err(d) => {
                    self.damage = Some(d);
                    return;
                }
            }
        }
    }

    /// Scans the record at `pos`; returns the position after it.
    fn scan_record(&mut self, pos: u64) -> Result<u64, Damage> {
        let corrupt = |what: String| Damage { offset: pos, what, kind: DamageKind::Corrupt };
        let (fields_buf, data_len, data_pos) = match read_record_head(&self.file, pos, self.size) {
            Ok(v) => v,
            Err(RecordError::Truncated(what)) => return Err(Damage { offset: pos, what, kind: DamageKind::Truncated }),
            Err(RecordError::Corrupt(what)) => return Err(corrupt(what)),
        };
        let fields = Fields::parse(&fields_buf).map_err(corrupt)?;
        let op = fields.op().map_err(corrupt)?;
        let end = data_pos + data_len;
        let cut = end > self.size;
        match op {
            format::OP_CHUNK => self.scan_chunk(pos, &fields, data_pos, data_len, cut)?,
            format::OP_CONNECTION => {
                if cut {
                    return Err(Damage {
                        offset: pos,
                        what: "connection record runs past the end of the file".into(),
                        kind: DamageKind::Truncated,
                    });
                }
                let data = self.read_at(data_pos, data_len).map_err(corrupt)?;
                add_connection(&mut self.conns, &fields, &data).map_err(corrupt)?;
            }
            format::OP_INDEX_DATA | format::OP_CHUNK_INFO => {
                if cut {
                    return Err(Damage {
                        offset: pos,
                        what: "index record runs past the end of the file".into(),
                        kind: DamageKind::Truncated,
                    });
                }
            }
            op => return Err(corrupt(format!("unexpected record op {op:#04x} in the chunk section"))),
        }
        Ok(end)
    }

    /// Scans the chunk record at `pos` (its data `data_len` bytes at `data_pos`, `cut` short by the end of
    /// the file): decompresses it, counts its messages per connection and keeps it; a damaged chunk keeps
    /// what could be read of it and is reported.
    fn scan_chunk(
        &mut self,
        pos: u64,
        fields: &Fields<'_>,
        data_pos: u64,
        data_len: u64,
        cut: bool,
    ) -> Result<(), Damage> {
        let corrupt = |what: String| Damage { offset: pos, what, kind: DamageKind::Corrupt };
        let avail = if cut { self.size - data_pos } else { data_len };
        let name = fields.str("compression").map_err(corrupt)?;
        let compression = Compression::from_name(name).ok_or_else(|| Damage {
            offset: pos,
            what: name.to_string(),
            kind: DamageKind::UnknownCompression,
        })?;
        let size = u64::from(fields.u32("size").map_err(corrupt)?);
        let data = self.read_at(data_pos, avail).map_err(corrupt)?;
        let (plain, complete) = match decompress(compression, &data, size) {
            Ok(p) => (p, Ok(())),
            Err(e) => (decompress_partial(compression, &data, size), Err(e)),
        };
        let mut msgs = Vec::new();
        let mut counts: Vec<(u32, u32)> = Vec::new();
        let parsed = parse_chunk(&plain, &mut self.conns, |conn, time, data| {
            match counts.iter_mut().find(|e| e.0 == conn) {
                Some(e) => e.1 += 1,
                None => counts.push((conn, 1)),
            }
            msgs.push(RawMsg { conn, time, data: data.to_vec() });
        });
        let start = msgs.iter().map(|m| m.time).min().unwrap_or(0);
        let end_t = msgs.iter().map(|m| m.time).max().unwrap_or(0);
        let whole = !cut && complete.is_ok() && parsed.is_ok();
        let chunk = Chunk {
            pos,
            start,
            end: end_t,
            counts,
            compression,
            compressed_size: data_len,
            uncompressed_size: size,
            // A damaged chunk keeps what could be read of it; a whole one is re-read when merged.
            salvaged: if whole { None } else { Some(Arc::new(msgs)) },
        };
        if !whole {
            if !chunk.counts.is_empty() {
                self.chunks.push(chunk);
            }
            return Err(if cut {
                Damage {
                    offset: pos,
                    what: format!("chunk of {data_len} bytes runs past the end of the file ({avail} bytes there)"),
                    kind: DamageKind::Truncated,
                }
            } else if let Err(what) = complete {
                Damage { offset: pos, what, kind: DamageKind::Decompress(compression) }
            } else {
                let (off, e) = parsed.err().unwrap_or((0, RecordError::Corrupt(String::new())));
                corrupt(format!("record at offset {off} inside the chunk: {}", record_error_text(&e)))
            });
        }
        self.chunks.push(chunk);
        Ok(())
    }

    fn read_at(&self, pos: u64, len: u64) -> Result<Vec<u8>, String> {
        let mut buf = Vec::new();
        self.read_into(pos, len, &mut buf)?;
        Ok(buf)
    }

    /// [`Self::read_at`] into `buf` (its old contents overwritten; only growth is zero-filled first).
    fn read_into(&self, pos: u64, len: u64, buf: &mut Vec<u8>) -> Result<(), String> {
        let len = usize::try_from(len).map_err(|_| format!("record of {len} bytes does not fit in memory"))?;
        buf.truncate(len);
        buf.resize(len, 0);
        self.file.read_exact_at(buf, pos).map_err(|e| format!("read of {len} bytes at offset {pos}: {e}"))
    }

    /// Decompresses chunk `c` (through `scratch`, reused from chunk to chunk) and pushes its wanted messages.
    fn load(
        &self,
        c: &Chunk,
        wanted: &[bool],
        scratch: &mut Scratch,
        mut push: impl FnMut(usize, i64, Vec<u8>),
    ) -> Result<(), BagError> {
        let mut accept = |conn: u32, time: i64, data: &[u8]| -> Result<(), BagError> {
            let k = *self
                .by_id
                .get(&conn)
                .ok_or_else(|| self.corrupt(c.pos, format!("message in chunk names unknown connection {conn}")))?;
            if time < c.start || time > c.end {
                // The merge relies on chunk infos; a message outside its chunk's range would come out of order.
                return Err(self.corrupt(
                    c.pos,
                    format!(
                        "message at time {} lies outside the chunk info's range {}..{}",
                        Stamp(time),
                        Stamp(c.start),
                        Stamp(c.end)
                    ),
                ));
            }
            if wanted[k] {
                push(k, time, data.to_vec());
            }
            Ok(())
        };
        if let Some(msgs) = &c.salvaged {
            for m in msgs.iter() {
                accept(m.conn, m.time, &m.data)?;
            }
            return Ok(());
        }
        // Indexed or scanned: read the chunk with this crate's parser.
        let ch = self.chunk_header(c.pos, self.size).map_err(|what| self.corrupt(c.pos, what))?;
        let Scratch { raw, plain } = scratch;
        self.read_into(ch.data_pos, ch.data_len, raw).map_err(|what| self.corrupt(c.pos, what))?;
        let plain = decompress_into(ch.compression, raw, ch.size, plain).map_err(|what| BagError::Decompress {
            path: self.path.clone(),
            offset: c.pos,
            compression: ch.compression.as_str(),
            what,
        })?;
        let mut pos = 0;
        while pos < plain.len() {
            let (rec, next) = parse_record(plain, pos).map_err(|e| {
                self.corrupt(c.pos, format!("record at offset {pos} inside the chunk: {}", record_error_text(&e)))
            })?;
            if rec.op == format::OP_MSG_DATA {
                let conn = rec.fields.u32("conn").map_err(|e| self.corrupt(c.pos, e))?;
                let time = rec.fields.time("time").map_err(|e| self.corrupt(c.pos, e))?;
                accept(conn, time, rec.data)?;
            }
            pos = next;
        }
        Ok(())
    }
}

struct ChunkHeader {
    compression: Compression,
    size: u64,
    data_len: u64,
    data_pos: u64,
}

fn ns(t: u64) -> i64 {
    i64::try_from(t).unwrap_or(i64::MAX)
}

fn record_error_text(e: &RecordError) -> &str {
    match e {
        RecordError::Truncated(s) | RecordError::Corrupt(s) => s,
    }
}

/// Reads the version line and file header record.
fn read_file_header(path: &Path, file: &File, size: u64) -> Result<Header, BagError> {
    let magic_len = format::MAGIC.len();
    let mut head = vec![0u8; (size.min(magic_len as u64)) as usize];
    file.read_exact_at(&mut head, 0).map_err(|source| BagError::Io {
        path: path.to_path_buf(),
        what: "read version line",
        source,
    })?;
    if head != format::MAGIC {
        if head.starts_with(format::MAGIC_PREFIX) {
            let version = String::from_utf8_lossy(&head[format::MAGIC_PREFIX.len()..]).trim_end().to_string();
            if head.len() < magic_len && format::MAGIC.starts_with(&head) {
                return Err(BagError::Truncated {
                    path: path.to_path_buf(),
                    offset: 0,
                    what: format!("file of {size} bytes ends inside the version line"),
                });
            }
            return Err(BagError::UnsupportedVersion { path: path.to_path_buf(), version });
        }
        if head.len() < magic_len && format::MAGIC.starts_with(&head) {
            return Err(BagError::Truncated {
                path: path.to_path_buf(),
                offset: 0,
                what: format!("file of {size} bytes ends inside the version line"),
            });
        }
        return Err(BagError::BadMagic {
            path: path.to_path_buf(),
            found: String::from_utf8_lossy(&head).into_owned(),
        });
    }
    let pos = magic_len as u64;
    let fail = |e: RecordError| match e {
        RecordError::Truncated(what) => {
            BagError::Truncated { path: path.to_path_buf(), offset: pos, what: format!("file header record: {what}") }
        }
        RecordError::Corrupt(what) => {
            BagError::Corrupt { path: path.to_path_buf(), offset: pos, what: format!("file header record: {what}") }
        }
    };
    let (buf, data_len, data_pos) = read_record_head(file, pos, size).map_err(fail)?;
    let corrupt = |what: String| BagError::Corrupt {
        path: path.to_path_buf(),
        offset: pos,
        what: format!("file header record: {what}"),
    };
    let fields = Fields::parse(&buf).map_err(corrupt)?;
    let op = fields.op().map_err(corrupt)?;
    if op != format::OP_FILE_HEADER {
        return Err(corrupt(format!("op {op:#04x}, expected 0x03")));
    }
    let first_record = data_pos + data_len;
    if first_record > size {
        return Err(fail(RecordError::Truncated(format!(
            "padding of {data_len} bytes runs past the end of the file ({size} bytes)"
        ))));
    }
    Ok(Header {
        index_pos: fields.u64("index_pos").map_err(corrupt)?,
        conn_count: fields.u32("conn_count").map_err(corrupt)?,
        chunk_count: fields.u32("chunk_count").map_err(corrupt)?,
        first_record,
    })
}

/// Reads a record's header bytes at `pos`; returns them, the data length and the data position. The header must
/// end before `limit`; the data may run past it (the caller decides).
fn read_record_head(file: &File, pos: u64, limit: u64) -> Result<(Vec<u8>, u64, u64), RecordError> {
    let left = limit.saturating_sub(pos);
    let mut len = [0u8; 4];
    if left < 4 {
        return Err(RecordError::Truncated(format!("record header length cut ({left} bytes left)")));
    }
    file.read_exact_at(&mut len, pos).map_err(|e| RecordError::Corrupt(format!("read at offset {pos}: {e}")))?;
    let header_len = u64::from(u32::from_le_bytes(len));
    if 4 + header_len + 4 > left {
        return Err(RecordError::Truncated(format!(
            "record header of {header_len} bytes and data length run past the end ({left} bytes left)"
        )));
    }
    let mut buf = vec![0u8; header_len as usize + 4];
    file.read_exact_at(&mut buf, pos + 4).map_err(|e| RecordError::Corrupt(format!("read at offset {pos}: {e}")))?;
    let tail = buf.split_off(header_len as usize);
    let data_len = u64::from(u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]));
    Ok((buf, data_len, pos + 4 + header_len + 4))
}

/// Adds the connection record with header `fields` and data `data`, unless its id is known already.
fn add_connection(conns: &mut Vec<ConnectionInfo>, fields: &Fields<'_>, data: &[u8]) -> Result<(), String> {
    let id = fields.u32("conn")?;
    if conns.iter().any(|c| c.id == id) {
        return Ok(());
    }
    let storage_topic = fields.str("topic")?;
    let inner = Fields::parse(data).map_err(|e| format!("connection {id}: {e}"))?;
    let md5sum = inner.str("md5sum")?;
    if md5sum.len() != 32 || !md5sum.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!("connection {id}: md5sum {md5sum:?} is not 32 hex digits"));
    }
    conns.push(ConnectionInfo {
        id,
        topic: inner.str("topic").unwrap_or(storage_topic).to_string(),
        msg_type: inner.str("type")?.to_string(),
        md5sum: md5sum.to_ascii_lowercase(),
        definition: inner.str("message_definition").unwrap_or("").to_string(),
    });
    Ok(())
}

/// Walks the records of a decompressed chunk: connection records are added to `conns`, messages passed to
/// `msg(conn, time, data)`. Stops at the first bad record, returning its offset in the chunk.
fn parse_chunk(
    plain: &[u8],
    conns: &mut Vec<ConnectionInfo>,
    mut msg: impl FnMut(u32, i64, &[u8]),
) -> Result<(), (usize, RecordError)> {
    let mut pos = 0;
    while pos < plain.len() {
        let (rec, next) = parse_record(plain, pos).map_err(|e| (pos, e))?;
        let bad = |e: String| (pos, RecordError::Corrupt(e));
        match rec.op {
            format::OP_MSG_DATA => {
                let conn = rec.fields.u32("conn").map_err(bad)?;
                let time = rec.fields.time("time").map_err(bad)?;
                if !conns.iter().any(|c| c.id == conn) {
                    return Err(bad(format!("message names connection {conn} before its connection record")));
                }
                msg(conn, time, rec.data);
            }
            format::OP_CONNECTION => add_connection(conns, &rec.fields, rec.data).map_err(bad)?,
            op => return Err(bad(format!("unexpected record op {op:#04x} inside a chunk"))),
        }
        pos = next;
    }
    Ok(())
}

/// The buffers [`BagReader::load`] reads and decompresses chunks into: kept by the [`Messages`] iterator,
/// so that a run does not allocate (and fault in) two fresh chunk-sized buffers per chunk.
#[derive(Debug, Default)]
struct Scratch {
    /// A chunk's bytes as stored.
    raw: Vec<u8>,
    /// The chunk decompressed.
    plain: Vec<u8>,
}

/// Decompresses a whole chunk into `out` (cleared first), which must come out at exactly `size` bytes: the
/// chunk's records, `data` itself when it is not compressed. At most `size + 1` bytes are read (one more
/// shows a size mismatch without reading a bomb to the end).
fn decompress_into<'a>(
    compression: Compression,
    data: &'a [u8],
    size: u64,
    out: &'a mut Vec<u8>,
) -> Result<&'a [u8], String> {
    out.clear();
    let mut read = |r: &mut dyn Read| -> Result<(), String> {
        out.reserve(size.min(64 << 20) as usize);
        r.take(size + 1).read_to_end(out).map(drop).map_err(|e| e.to_string())
    };
    match compression {
        Compression::None => {}
        Compression::Bz2 => read(&mut bzip2::read::BzDecoder::new(data))?,
        Compression::Lz4 => read(&mut lz4_flex::frame::FrameDecoder::new(data))?,
    }
    let plain: &[u8] = if compression == Compression::None { data } else { out };
    if plain.len() as u64 != size {
        return Err(format!("{} bytes after decompression, the chunk header says {size}", plain.len()));
    }
    Ok(plain)
}

/// [`decompress_into`] a buffer of its own.
fn decompress(compression: Compression, data: &[u8], size: u64) -> Result<Cow<'_, [u8]>, String> {
    let mut out = Vec::new();
    decompress_into(compression, data, size, &mut out)?;
    Ok(if compression == Compression::None { Cow::Borrowed(data) } else { Cow::Owned(out) })
}

/// Decompresses as much of a cut chunk as possible.
fn decompress_partial(compression: Compression, data: &[u8], size: u64) -> Cow<'_, [u8]> {
    fn drain(mut r: impl Read, size: u64) -> Vec<u8> {
        let mut out = Vec::new();
        let mut buf = [0u8; 16 * 1024];
        while (out.len() as u64) < size {
            match r.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => out.extend_from_slice(&buf[..n]),
            }
        }
        out
    }
    match compression {
        Compression::None => Cow::Borrowed(data),
        Compression::Bz2 => Cow::Owned(drain(bzip2::read::BzDecoder::new(data), size)),
        Compression::Lz4 => Cow::Owned(drain(lz4_flex::frame::FrameDecoder::new(data), size)),
    }
}

/// A message waiting in the merge heap; ordered so that `BinaryHeap` pops the earliest (time, seq) first.
#[derive(Debug)]
struct Pending {
    time: i64,
    seq: u64,
    conn: usize,
    data: Vec<u8>,
}

impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        (self.time, self.seq) == (o.time, o.seq)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Pending {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.time, o.seq).cmp(&(self.time, self.seq))
    }
}

/// Iterator over a bag's messages in time order, from [`BagReader::messages`].
///
/// A k-way merge by chunk info: chunks are visited in start-time order and a chunk is decompressed only when its
/// start time is at or before the earliest buffered message, so at most the chunks overlapping in time are held.
pub struct Messages<'a> {
    reader: &'a BagReader,
    /// Per connection index: on a chosen topic.
    wanted: Vec<bool>,
    /// Chunks (indices into `reader.chunks`) holding wanted messages, by start time.
    order: Vec<usize>,
    next: usize,
    heap: BinaryHeap<Pending>,
    seq: u64,
    done: bool,
    scratch: Scratch,
}

impl fmt::Debug for Messages<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Messages")
            .field("path", &self.reader.path)
            .field("chunks_left", &(self.order.len() - self.next))
            .field("buffered", &self.heap.len())
            .finish()
    }
}

impl Messages<'_> {
    /// Messages decompressed but not yet returned (a measure of the merge's memory).
    pub fn buffered(&self) -> usize {
        self.heap.len()
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<BagMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        while let Some(&ci) = self.order.get(self.next) {
            let chunk = &self.reader.chunks[ci];
            if self.heap.peek().is_some_and(|head| head.time < chunk.start) {
                break;
            }
            self.next += 1;
            let (heap, seq) = (&mut self.heap, &mut self.seq);
            if let Err(e) = self.reader.load(chunk, &self.wanted, &mut self.scratch, |conn, time, data| {
                heap.push(Pending { time, seq: *seq, conn, data });
                *seq += 1;
            }) {
                self.done = true;
                self.heap.clear();
                return Some(Err(e));
            }
        }
        match self.heap.pop() {
            Some(p) => {
                let a = &self.reader.arcs[p.conn];
                Some(Ok(BagMessage {
                    topic: a.topic.clone(),
                    msg_type: a.msg_type.clone(),
                    time: Stamp(p.time),
                    data: p.data,
                    md5sum: a.md5sum.clone(),
                    conn: self.reader.conns[p.conn].id,
                }))
            }
            None => {
                self.done = true;
                self.reader.damage().map(Err)
            }
        }
    }
}
