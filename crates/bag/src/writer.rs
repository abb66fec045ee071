//! [`BagWriter`]: ROS bag format 2.0, chunked, with the index rosbag writes.
use crate::format::{self, put_field, put_record, time_bytes};
use crate::{BagError, Compression, Stamp};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// rosbag's default chunk size (`rosbag record --chunksize` default, 768 KiB).
pub const DEFAULT_CHUNK_THRESHOLD: usize = 768 * 1024;

/// A connection handle returned by [`BagWriter::add_connection`]; it is the connection id stored in the bag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ConnId(pub u32);

/// What [`BagWriter::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagSummary {
    /// The finished bag (the final name, after the rename from `<path>.active`).
    pub path: PathBuf,
    /// Message data records written.
    pub messages: u64,
    /// Chunk records written.
    pub chunks: u32,
    /// Connection records in the index.
    pub connections: u32,
    /// Earliest message time, `None` for an empty bag.
    pub start: Option<Stamp>,
    /// Latest message time, `None` for an empty bag.
    pub end: Option<Stamp>,
    /// File size in bytes.
    pub bytes: u64,
}

#[derive(Debug)]
struct Conn {
    topic: String,
    msg_type: String,
    md5sum: String,
    definition: String,
    /// Its connection record was already put into a chunk.
    in_chunk: bool,
}

#[derive(Debug)]
struct ChunkInfo {
    pos: u64,
    start: u64,
    end: u64,
    /// (connection id, message count) in the chunk.
    counts: Vec<(u32, u32)>,
}

/// Writes a ROS 1 bag (format 2.0) the way `rosbag record` does, so that `rosbag info/check/play`, Python's
/// `rosbag` module and the `rosbag` crate read it.
///
/// Layout: the version line; a file header record padded to 4096 bytes (first written with `index_pos = 0`);
/// chunks of about [`with_chunk_threshold`](Self::with_chunk_threshold) uncompressed bytes, each holding the
/// connection record of every connection first used in it plus message data records, compressed as a whole
/// (bz2, or an LZ4 *frame* as roslz4 reads it), each followed by one index data record per connection; then the
/// index: every connection record and one chunk info record per chunk; finally the header is rewritten with the
/// index position and counts.
///
/// While it is being written the bag lives at `<path>.active` (as with `rosbag record`); [`finish`](Self::finish)
/// renames it to `path`. A writer dropped without `finish` leaves the `.active` file holding every chunk flushed
/// so far but no index: [`BagReader`](crate::BagReader) still reads it, by scanning.
///
/// Messages may be written in any time order: chunk infos carry each chunk's time range and the index data
/// records are sorted by time, so readers return them sorted.
#[derive(Debug)]
pub struct BagWriter {
    path: PathBuf,
    active: PathBuf,
    file: BufWriter<File>,
    /// Bytes written to `file` so far (the position of the next record).
    pos: u64,
    compression: Compression,
    threshold: usize,
    conns: Vec<Conn>,
    chunk: Vec<u8>,
    chunk_index: BTreeMap<u32, Vec<(u64, u32)>>,
    chunk_start: u64,
    chunk_end: u64,
    chunks: Vec<ChunkInfo>,
    messages: u64,
    start: Option<u64>,
    end: Option<u64>,
    scratch: Vec<u8>,
    /// Reused buffer for compressed chunk data.
    packed: Vec<u8>,
}

impl BagWriter {
    /// Creates `<path>.active` and writes the version line and a placeholder file header.
    ///
    /// # Errors
    /// [`BagError::Io`] if the file cannot be created or written.
    pub fn create(path: impl AsRef<Path>, compression: Compression) -> Result<BagWriter, BagError> {
        let path = path.as_ref().to_path_buf();
        let mut active = path.clone().into_os_string();
        active.push(".active");
        let active = PathBuf::from(active);
        let file =
            File::create(&active).map_err(|source| BagError::Io { path: active.clone(), what: "create", source })?;
        let mut w = BagWriter {
            path,
            active,
            file: BufWriter::with_capacity(1 << 20, file),
            pos: 0,
            compression,
            threshold: DEFAULT_CHUNK_THRESHOLD,
            conns: Vec::new(),
            chunk: Vec::new(),
            chunk_index: BTreeMap::new(),
            chunk_start: u64::MAX,
            chunk_end: 0,
            chunks: Vec::new(),
            messages: 0,
            start: None,
            end: None,
            scratch: Vec::new(),
            packed: Vec::new(),
        };
        w.put(format::MAGIC, "write version line")?;
        w.put(&format::file_header_record(0, 0, 0), "write file header")?;
        Ok(w)
    }

    /// Sets the uncompressed size at which a chunk is closed and written (default
    /// [`DEFAULT_CHUNK_THRESHOLD`], 768 KiB like rosbag). A chunk always holds at least one message.
    pub fn with_chunk_threshold(mut self, bytes: usize) -> Self {
        self.threshold = bytes;
        self
    }

    /// The compression chosen at [`create`](Self::create).
    pub fn compression(&self) -> Compression {
        self.compression
    }

    /// The final path of the bag (without `.active`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds a connection for messages of type `T` on `topic`; type name, MD5 sum and full message definition
    /// (with its dependencies, as `rosbag record` stores it) come from `T`.
    ///
    /// # Errors
    /// [`BagError::InvalidInput`] if the topic is empty or `T`'s MD5 is malformed.
    pub fn add_connection<T: cogmap_msgs::RosMessage>(&mut self, topic: &str) -> Result<ConnId, BagError> {
        self.add_raw_connection(topic, T::TYPE, T::MD5, &genmsg_order(T::TYPE, T::DEFINITION))
    }

    /// Adds a connection from its parts (for relaying raw bytes, e.g. copying from another bag).
    ///
    /// Several connections may share a topic (as when several publishers were recorded).
    ///
    /// # Errors
    /// [`BagError::InvalidInput`] if the topic or type is empty or `md5` is not 32 lower-case hex digits.
    pub fn add_raw_connection(
        &mut self,
        topic: &str,
        msg_type: &str,
        md5: &str,
        definition: &str,
    ) -> Result<ConnId, BagError> {
        if topic.is_empty() || msg_type.is_empty() {
            return Err(
                self.invalid(format!("connection needs a topic and a type (topic {topic:?}, type {msg_type:?})"))
            );
        }
        if md5.len() != 32 || !md5.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)) {
            return Err(self
                .invalid(format!("connection {topic} ({msg_type}): md5sum {md5:?} is not 32 lower-case hex digits")));
        }
        if definition.len() > u32::MAX as usize / 2 {
            return Err(self.invalid(format!("connection {topic}: message definition too long")));
        }
        let id = u32::try_from(self.conns.len()).map_err(|_| self.invalid("more than 2^32 connections".into()))?;
        self.conns.push(Conn {
            topic: topic.to_string(),
            msg_type: msg_type.to_string(),
            md5sum: md5.to_string(),
            definition: definition.to_string(),
            in_chunk: false,
        });
        Ok(ConnId(id))
    }

    /// Serialises `msg` and writes it on `conn` with receive time `time`.
    ///
    /// # Errors
    /// As [`write_raw`](Self::write_raw).
    pub fn write<T: cogmap_msgs::RosMessage>(&mut self, conn: ConnId, time: Stamp, msg: &T) -> Result<(), BagError> {
        let mut buf = std::mem::take(&mut self.scratch);
        buf.clear();
        cogmap_msgs::wire::Wire::write(msg, &mut buf);
        let res = self.write_raw(conn, time, &buf);
        self.scratch = buf;
        res
    }

    /// Writes already serialised message bytes (ROS serialisation, without a length prefix) on `conn`.
    ///
    /// # Errors
    /// [`BagError::InvalidInput`] for an unknown `conn`, a time before the epoch or past 2106, or data of 4 GiB
    /// or more; [`BagError::Io`] if a full chunk cannot be written.
    pub fn write_raw(&mut self, conn: ConnId, time: Stamp, data: &[u8]) -> Result<(), BagError> {
        self.conn(conn)?;
        let t = u64::try_from(time.nanos())
            .ok()
            .filter(|&t| t / 1_000_000_000 <= u64::from(u32::MAX))
            .ok_or_else(|| self.invalid(format!("time {} ns is outside a ROS time (0 .. 2^32 s)", time.nanos())))?;
        if data.len() >= u32::MAX as usize - 64 {
            return Err(self.invalid(format!("message of {} bytes is too long for a bag record", data.len())));
        }
        let ConnId(id) = conn;
        let c = &mut self.conns[id as usize];
        if !c.in_chunk {
            c.in_chunk = true;
            let (h, d) = connection_record(id, c);
            put_record(&mut self.chunk, &h, &d);
        }
        let offset = u32::try_from(self.chunk.len()).map_err(|_| self.invalid("chunk grew past 4 GiB".into()))?;
        let mut h = Vec::with_capacity(40);
        put_field(&mut h, "op", &[format::OP_MSG_DATA]);
        put_field(&mut h, "conn", &id.to_le_bytes());
        put_field(&mut h, "time", &time_bytes(t));
        put_record(&mut self.chunk, &h, data);
        self.chunk_index.entry(id).or_default().push((t, offset));
        self.chunk_start = self.chunk_start.min(t);
        self.chunk_end = self.chunk_end.max(t);
        self.start = Some(self.start.map_or(t, |s| s.min(t)));
        self.end = Some(self.end.map_or(t, |e| e.max(t)));
        self.messages += 1;
        if self.chunk.len() >= self.threshold {
            self.flush_chunk()?;
        }
        Ok(())
    }

    /// Writes the open chunk, the index (connection and chunk info records) and the final file header, then
    /// renames `<path>.active` to `path`.
    ///
    /// # Errors
    /// [`BagError::Io`] if writing, seeking or renaming fails.
    pub fn finish(mut self) -> Result<BagSummary, BagError> {
        self.flush_chunk()?;
        let index_pos = self.pos;
        let mut out = Vec::new();
        for (id, c) in self.conns.iter().enumerate() {
            let (h, d) = connection_record(id as u32, c);
            put_record(&mut out, &h, &d);
        }
        for ci in &self.chunks {
            let mut h = Vec::with_capacity(120);
            put_field(&mut h, "op", &[format::OP_CHUNK_INFO]);
            put_field(&mut h, "ver", &1u32.to_le_bytes());
            put_field(&mut h, "chunk_pos", &ci.pos.to_le_bytes());
            put_field(&mut h, "start_time", &time_bytes(ci.start));
            put_field(&mut h, "end_time", &time_bytes(ci.end));
            put_field(&mut h, "count", &(ci.counts.len() as u32).to_le_bytes());
            let mut d = Vec::with_capacity(ci.counts.len() * 8);
            for &(conn, count) in &ci.counts {
                d.extend_from_slice(&conn.to_le_bytes());
                d.extend_from_slice(&count.to_le_bytes());
            }
            put_record(&mut out, &h, &d);
        }
        self.put(&out, "write index")?;
        let conn_count = self.conns.len() as u32;
        let chunk_count = u32::try_from(self.chunks.len()).map_err(|_| self.invalid("more than 2^32 chunks".into()))?;
        let header = format::file_header_record(index_pos, conn_count, chunk_count);
        fn io<'p>(what: &'static str, path: &'p Path) -> impl FnOnce(std::io::Error) -> BagError + 'p {
            move |source| BagError::Io { path: path.to_path_buf(), what, source }
        }
        self.file.seek(SeekFrom::Start(format::MAGIC.len() as u64)).map_err(io("seek to file header", &self.active))?;
        self.file.write_all(&header).map_err(io("rewrite file header", &self.active))?;
        self.file.flush().map_err(io("flush", &self.active))?;
        std::fs::rename(&self.active, &self.path).map_err(io("rename from .active", &self.path))?;
        Ok(BagSummary {
            path: self.path.clone(),
            messages: self.messages,
            chunks: chunk_count,
            connections: conn_count,
            start: self.start.map(|t| Stamp(t as i64)),
            end: self.end.map(|t| Stamp(t as i64)),
            bytes: self.pos,
        })
    }

    /// Compresses and writes the open chunk and its index data records; no-op when the chunk is empty.
    fn flush_chunk(&mut self) -> Result<(), BagError> {
        if self.chunk_index.is_empty() {
            return Ok(());
        }
        let uncompressed = u32::try_from(self.chunk.len()).map_err(|_| self.invalid("chunk grew past 4 GiB".into()))?;
        let mut packed = std::mem::take(&mut self.packed);
        packed.clear();
        let data: &[u8] =
            match self.compression {
                Compression::None => &self.chunk,
                Compression::Bz2 => {
                    let mut enc = bzip2::write::BzEncoder::new(&mut packed, bzip2::Compression::best());
                    enc.write_all(&self.chunk).and_then(|()| enc.finish().map(|_| ())).map_err(|source| {
                        BagError::Io { path: self.active.clone(), what: "bz2-compress chunk", source }
                    })?;
                    &packed
                }
                Compression::Lz4 => {
                    lz4_frame(&self.chunk, &mut packed).map_err(|source| BagError::Io {
                        path: self.active.clone(),
                        what: "lz4-compress chunk",
                        source,
                    })?;
                    &packed
                }
            };
        let mut out = Vec::with_capacity(data.len() + 256);
        let mut h = Vec::with_capacity(48);
        put_field(&mut h, "op", &[format::OP_CHUNK]);
        put_field(&mut h, "compression", self.compression.as_str().as_bytes());
        put_field(&mut h, "size", &uncompressed.to_le_bytes());
        put_record(&mut out, &h, data);
        let mut counts = Vec::with_capacity(self.chunk_index.len());
        for (&conn, entries) in &mut self.chunk_index {
            entries.sort_unstable();
            counts.push((conn, entries.len() as u32));
            let mut h = Vec::with_capacity(48);
            put_field(&mut h, "op", &[format::OP_INDEX_DATA]);
            put_field(&mut h, "ver", &1u32.to_le_bytes());
            put_field(&mut h, "conn", &conn.to_le_bytes());
            put_field(&mut h, "count", &(entries.len() as u32).to_le_bytes());
            let mut d = Vec::with_capacity(entries.len() * 12);
            for &(t, off) in entries.iter() {
                d.extend_from_slice(&time_bytes(t));
                d.extend_from_slice(&off.to_le_bytes());
            }
            put_record(&mut out, &h, &d);
        }
        self.packed = packed;
        self.chunks.push(ChunkInfo { pos: self.pos, start: self.chunk_start, end: self.chunk_end, counts });
        self.put(&out, "write chunk")?;
        self.chunk.clear();
        self.chunk_index.clear();
        self.chunk_start = u64::MAX;
        self.chunk_end = 0;
        Ok(())
    }

    fn put(&mut self, bytes: &[u8], what: &'static str) -> Result<(), BagError> {
        self.file.write_all(bytes).map_err(|source| BagError::Io { path: self.active.clone(), what, source })?;
        self.pos += bytes.len() as u64;
        Ok(())
    }

    fn conn(&self, conn: ConnId) -> Result<&Conn, BagError> {
        self.conns
            .get(conn.0 as usize)
            .ok_or_else(|| self.invalid(format!("unknown connection id {} ({} connections)", conn.0, self.conns.len())))
    }

    fn invalid(&self, what: String) -> BagError {
        BagError::InvalidInput { path: self.path.clone(), what }
    }
}

/// The header and data of a connection record (op 0x07) as rosbag writes it.
fn connection_record(id: u32, c: &Conn) -> (Vec<u8>, Vec<u8>) {
    let mut h = Vec::with_capacity(32 + c.topic.len());
    put_field(&mut h, "op", &[format::OP_CONNECTION]);
    put_field(&mut h, "conn", &id.to_le_bytes());
    put_field(&mut h, "topic", c.topic.as_bytes());
    let mut d = Vec::with_capacity(64 + c.topic.len() + c.msg_type.len() + c.definition.len());
    put_field(&mut d, "topic", c.topic.as_bytes());
    put_field(&mut d, "type", c.msg_type.as_bytes());
    put_field(&mut d, "md5sum", c.md5sum.as_bytes());
    put_field(&mut d, "message_definition", c.definition.as_bytes());
    (h, d)
}

/// The separator between the message texts of a full definition.
const SEPARATOR: &str = "\n================================================================================\nMSG: ";

/// Reorders the dependency sections of a full message definition into genmsg's order (`compute_full_text`:
/// depth-first, each dependency at its first use, fields in file order), which is what `rosbag record` stores
/// for roscpp and rospy publishers. rosrust lists the same sections breadth-first. Sections that cannot be
/// placed stay at the end in their order, so no text is ever lost.
fn genmsg_order(msg_type: &str, definition: &str) -> String {
    let mut parts = definition.split(SEPARATOR);
    let main = parts.next().unwrap_or_default();
    let sections: Vec<(&str, &str)> = parts.map(|p| p.split_once('\n').unwrap_or((p, ""))).collect();
    let mut order: Vec<usize> = Vec::with_capacity(sections.len());
    fn visit(text: &str, package: &str, sections: &[(&str, &str)], order: &mut Vec<usize>) {
        const BUILTIN: [&str; 17] = [
            "bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64",
            "string", "time", "duration", "byte", "char", "Header",
        ];
        for line in text.lines() {
            let line = line.split('#').next().unwrap_or_default().trim();
            let Some(ty) = line.split_whitespace().next() else { continue };
            let ty = ty.split('[').next().unwrap_or(ty);
            let full = match ty {
                "Header" => "std_msgs/Header".to_string(),
                t if BUILTIN.contains(&t) => continue,
                t if t.contains('/') => t.to_string(),
                t => format!("{package}/{t}"),
            };
            if let Some(i) = sections.iter().position(|(name, _)| *name == full) {
                if !order.contains(&i) {
                    order.push(i);
                    let pkg = full.split('/').next().unwrap_or_default();
                    visit(sections[i].1, pkg, sections, order);
                }
            }
        }
    }
    visit(main, msg_type.split('/').next().unwrap_or_default(), &sections, &mut order);
    order.extend((0..sections.len()).filter(|i| !order.contains(i)).collect::<Vec<_>>());
    let mut out = String::with_capacity(definition.len());
    out.push_str(main);
    for i in order {
        let (name, text) = sections[i];
        out.push_str(SEPARATOR);
        out.push_str(name);
        out.push('\n');
        out.push_str(text);
    }
    out
}

/// Compresses `data` as one LZ4 frame of the kind roslz4 writes and reads (frame descriptor `64 60 85`):
/// version 1, independent blocks of up to 1 MiB (block size id 6, rosbag's), no block checksums, no content
/// size, a content checksum. roslz4 rejects linked-block frames ("malformed data to decompress").
fn lz4_frame(data: &[u8], out: &mut Vec<u8>) -> std::io::Result<()> {
    use lz4_flex::frame::{BlockMode, BlockSize, FrameEncoder, FrameInfo};
    let info = FrameInfo::new().block_size(BlockSize::Max1MB).block_mode(BlockMode::Independent).content_checksum(true);
    let mut enc = FrameEncoder::with_frame_info(info, out);
    enc.write_all(data)?;
    enc.finish().map_err(std::io::Error::other)?;
    Ok(())
}
