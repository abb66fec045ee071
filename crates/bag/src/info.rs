//! [`BagInfo`]: what `rosbag info` shows, and its text form.
use crate::{Compression, Stamp};
use std::fmt;
use std::path::PathBuf;

/// Per-topic totals of [`BagInfo`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic.
    pub topic: String,
    /// ROS type (of the first connection on the topic).
    pub msg_type: String,
    /// MD5 sum of that type.
    pub md5sum: String,
    /// Messages on the topic (all its connections).
    pub count: u64,
    /// Connections on the topic.
    pub connections: usize,
}

/// One chunk of [`BagInfo`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkSummary {
    /// Byte offset of the chunk record.
    pub offset: u64,
    /// Compression of its data.
    pub compression: Compression,
    /// Bytes of chunk data in the file.
    pub compressed_size: u64,
    /// Bytes of chunk data once decompressed.
    pub uncompressed_size: u64,
    /// Earliest message time in the chunk.
    pub start: Stamp,
    /// Latest message time in the chunk.
    pub end: Stamp,
    /// Messages in the chunk.
    pub messages: u64,
}

/// What `rosbag info` shows, from the index (or the scan).
#[derive(Debug, Clone, PartialEq)]
pub struct BagInfo {
    /// The file.
    pub path: PathBuf,
    /// File size in bytes.
    pub size: u64,
    /// Earliest message time (`Stamp(0)` for a bag without messages).
    pub start: Stamp,
    /// Latest message time (`Stamp(0)` for a bag without messages).
    pub end: Stamp,
    /// Total messages.
    pub messages: u64,
    /// Per topic, sorted by topic name.
    pub topics: Vec<TopicInfo>,
    /// Per chunk, in file order.
    pub chunks: Vec<ChunkSummary>,
    /// `true` if the index was read; `false` if the bag was scanned because the index was missing or invalid.
    pub indexed: bool,
    /// The damage found while opening, if any (the same error [`BagReader::messages`](crate::BagReader::messages) yields last).
    pub damage: Option<String>,
}

impl BagInfo {
    /// `end − start` in seconds.
    pub fn duration_secs(&self) -> f64 {
        self.end.seconds_since(self.start)
    }

    /// Per compression: number of chunks, compressed bytes, uncompressed bytes (in `Compression` order).
    pub fn compression_totals(&self) -> Vec<(Compression, usize, u64, u64)> {
        let mut out: Vec<(Compression, usize, u64, u64)> = Vec::new();
        for c in &self.chunks {
            match out.iter_mut().find(|e| e.0 == c.compression) {
                Some(e) => {
                    e.1 += 1;
                    e.2 += c.compressed_size;
                    e.3 += c.uncompressed_size;
                }
                None => out.push((c.compression, 1, c.compressed_size, c.uncompressed_size)),
            }
        }
        out.sort_by_key(|e| e.0);
        out
    }
}

/// `secs` since the epoch as `YYYY-MM-DD hh:mm:ss.ss` (UTC).
fn utc(t: Stamp) -> String {
    let secs = t.nanos().div_euclid(1_000_000_000);
    let frac = t.nanos().rem_euclid(1_000_000_000) as f64 * 1e-9;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:05.2}", rem / 3600, rem / 60 % 60, (rem % 60) as f64 + frac)
}

fn bytes(n: u64) -> String {
    let n = n as f64;
    match n {
        n if n >= 1e9 => format!("{:.1} GB", n / 1e9),
        n if n >= 1e6 => format!("{:.1} MB", n / 1e6),
        n if n >= 1e3 => format!("{:.1} KB", n / 1e3),
        n => format!("{n:.0} B"),
    }
}

/// Like `rosbag info`, plus a rate per topic.
impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = self.duration_secs();
        writeln!(f, "path:         {}", self.path.display())?;
        writeln!(f, "version:      2.0{}", if self.indexed { "" } else { " (not indexed: scanned)" })?;
        writeln!(f, "duration:     {d:.3} s")?;
        writeln!(f, "start:        {} UTC ({})", utc(self.start), self.start)?;
        writeln!(f, "end:          {} UTC ({})", utc(self.end), self.end)?;
        writeln!(f, "size:         {}", bytes(self.size))?;
        writeln!(f, "messages:     {}", self.messages)?;
        let totals = self.compression_totals();
        let n = self.chunks.len();
        let text: Vec<String> = totals
            .iter()
            .map(|&(c, k, packed, plain)| {
                let pct = if plain > 0 { 100.0 * packed as f64 / plain as f64 } else { 100.0 };
                format!("{c} [{k}/{n} chunks; {pct:.2}%]")
            })
            .collect();
        writeln!(f, "compression:  {}", if text.is_empty() { "none [0 chunks]".to_string() } else { text.join(", ") })?;
        let plain: u64 = totals.iter().map(|t| t.3).sum();
        let packed: u64 = totals.iter().map(|t| t.2).sum();
        if packed != plain {
            writeln!(f, "uncompressed: {}", bytes(plain))?;
            writeln!(f, "compressed:   {}", bytes(packed))?;
        }
        let width = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        let twidth = self.topics.iter().map(|t| t.msg_type.len()).max().unwrap_or(0);
        let mut types: Vec<(&str, &str)> =
            self.topics.iter().map(|t| (t.msg_type.as_str(), t.md5sum.as_str())).collect();
        types.sort_unstable();
        types.dedup();
        for (i, (ty, md5)) in types.iter().enumerate() {
            writeln!(f, "{}{ty:<twidth$} [{md5}]", if i == 0 { "types:        " } else { "              " })?;
        }
        for (i, t) in self.topics.iter().enumerate() {
            let rate =
                if d > 0.0 && t.count > 1 { format!("{:8.2} Hz", t.count as f64 / d) } else { "       - Hz".into() };
            let conns = if t.connections > 1 { format!(" ({} connections)", t.connections) } else { String::new() };
            writeln!(
                f,
                "{}{:<width$} {:>7} msgs {rate} : {}{conns}",
                if i == 0 { "topics:       " } else { "              " },
                t.topic,
                t.count,
                t.msg_type
            )?;
        }
        if let Some(d) = &self.damage {
            writeln!(f, "damage:       {d}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc(Stamp(0)), "1970-01-01 00:00:00.00");
        // The iRat 2011 bag starts at 1322458898 s (rosbag info: Nov 28 2011 05:41:38).
        assert_eq!(utc(Stamp(1_322_458_898_250_000_000)), "2011-11-28 05:41:38.25");
        assert_eq!(utc(Stamp(951_782_400_000_000_000)), "2000-02-29 00:00:00.00");
    }
}
