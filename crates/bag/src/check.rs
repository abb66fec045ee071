//! The analysis behind `cogmap bag check`, in the spirit of cartographer's `rosbag_validate`: per topic, the
//! order of header stamps, gaps longer than a multiple of the median period, the rate, and the offset between
//! bag (receive) time and header stamp.
//!
//! Header stamps are read without knowing the message type: for every connection whose definition's first
//! field is `Header header`, the message starts with a `std_msgs/Header` (`uint32 seq`, `time stamp`,
//! `string frame_id`), and only that prefix is decoded.
//!
//! ```
//! use cogmap_bag::check::{CheckParams, TopicSeries};
//! use cogmap_bag::Stamp;
//! let mut s = TopicSeries::new("/odom", "nav_msgs/Odometry");
//! for (k, t) in [0, 50, 100, 90, 400].into_iter().enumerate() {
//!     s.push(Stamp(1_000_000 * (t + k as i64)), Some(Stamp(1_000_000 * t)));
//! }
//! let r = s.report(&CheckParams::default());
//! assert_eq!(r.order_violations, 1);            // 100 ms then 90 ms
//! assert_eq!(r.gaps.len(), 1);                  // 90 → 400 ms is more than 3 × the 50 ms median
//! assert!(r.errors().iter().any(|e| e.contains("backwards")));
//! ```
use crate::{BagError, BagInfo, BagReader, Stamp};
use std::collections::BTreeMap;
use std::fmt;

/// Thresholds of the check.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckParams {
    /// A gap between consecutive messages of a topic is reported when it exceeds this multiple of the topic's
    /// median period (default: `3.0`).
    pub gap_factor: f64,
    /// A warning is given when |bag time − header stamp| exceeds this, in seconds (default: `0.5`).
    pub max_offset_s: f64,
    /// At most this many gaps and order violations are listed per topic; all are counted (default: `5`).
    pub max_listed: usize,
    /// An error is given when the header-stamp clocks of two topics differ by more than this, in seconds
    /// ([`clock_offset_s`]) (default: `1.0`).
    pub max_clock_offset_s: f64,
}

impl Default for CheckParams {
    fn default() -> Self {
        CheckParams { gap_factor: 3.0, max_offset_s: 0.5, max_listed: 5, max_clock_offset_s: 1.0 }
    }
}

/// A gap between two consecutive messages of a topic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Time of the message before the gap (header stamp if the topic has headers, else bag time).
    pub after: Stamp,
    /// Length of the gap in seconds.
    pub seconds: f64,
}

/// A header stamp earlier than the one before it on the same topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OrderViolation {
    /// Index of the message on its topic (0-based).
    pub index: u64,
    /// Its header stamp.
    pub stamp: Stamp,
    /// The previous message's header stamp.
    pub previous: Stamp,
}

/// The findings for one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicReport {
    /// Topic.
    pub topic: String,
    /// ROS type.
    pub msg_type: String,
    /// Messages read.
    pub count: u64,
    /// `true` if the type starts with `Header header` (stamps were checked).
    pub has_header: bool,
    /// Messages per second over the topic's span (`None` for fewer than two messages).
    pub rate_hz: Option<f64>,
    /// Median period in seconds (`None` for fewer than two messages).
    pub median_period_s: Option<f64>,
    /// Header stamps earlier than their predecessor (counted; see `violations` for the first few).
    pub order_violations: u64,
    /// Header stamps equal to their predecessor.
    pub duplicate_stamps: u64,
    /// The first order violations.
    pub violations: Vec<OrderViolation>,
    /// Gaps longer than `gap_factor` × the median period (all of them, in time order; see
    /// [`CheckParams::max_listed`] for printing).
    pub gaps: Vec<Gap>,
    /// Bag time − header stamp in seconds: (min, mean, max); `None` without headers.
    pub offset_s: Option<(f64, f64, f64)>,
    /// Messages whose header prefix did not decode.
    pub bad_headers: u64,
    /// Distinct header `frame_id`s (at most 8 listed).
    pub frame_ids: Vec<String>,
    /// Header stamps equal to 0 (an unset clock).
    pub zero_stamps: u64,
    /// First and last header stamp (`None` without headers).
    pub stamp_span: Option<(Stamp, Stamp)>,
    max_listed: usize,
    max_offset_s: f64,
    gap_factor: f64,
}

impl TopicReport {
    /// Problems that make the bag unusable for SLAM as recorded: stamps going backwards, undecodable headers.
    pub fn errors(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.order_violations > 0 {
            out.push(format!(
                "{}: {} header stamps go backwards (first at message {}: {} after {})",
                self.topic,
                self.order_violations,
                self.violations.first().map_or(0, |v| v.index),
                self.violations.first().map_or(Stamp(0), |v| v.stamp),
                self.violations.first().map_or(Stamp(0), |v| v.previous),
            ));
        }
        if self.bad_headers > 0 {
            out.push(format!("{}: {} messages have no decodable std_msgs/Header prefix", self.topic, self.bad_headers));
        }
        if self.zero_stamps > 0 {
            out.push(format!(
                "{}: {} of {} header stamps are 0 (unset clock)",
                self.topic, self.zero_stamps, self.count
            ));
        }
        out
    }

    /// Things worth a look: gaps, duplicate stamps, large or negative bag-time offsets.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let (Some(longest), Some(median)) =
            (self.gaps.iter().map(|g| g.seconds).reduce(f64::max), self.median_period_s)
        {
            out.push(format!(
                "{}: {} gaps longer than {:.0}× the median period {:.4} s (longest {:.3} s)",
                self.topic,
                self.gaps.len(),
                self.gap_factor,
                median,
                longest
            ));
        }
        if self.duplicate_stamps > 0 {
            out.push(format!("{}: {} messages repeat the previous header stamp", self.topic, self.duplicate_stamps));
        }
        if let Some((min, _, max)) = self.offset_s {
            if min < -1e-9 {
                out.push(format!("{}: header stamps up to {:.3} s later than bag time", self.topic, -min));
            }
            if max.abs().max(min.abs()) > self.max_offset_s {
                out.push(format!(
                    "{}: bag time − header stamp spans {min:.3} .. {max:.3} s (more than {} s)",
                    self.topic, self.max_offset_s
                ));
            }
        }
        out
    }
}

/// The stamps of one topic, collected message by message (public so that the analysis can be used without a
/// bag, as in the module example).
#[derive(Debug, Clone)]
pub struct TopicSeries {
    topic: String,
    msg_type: String,
    bag_times: Vec<i64>,
    stamps: Vec<i64>,
    bad_headers: u64,
    frame_ids: Vec<String>,
}

impl TopicSeries {
    /// An empty series for `topic` of type `msg_type`.
    pub fn new(topic: &str, msg_type: &str) -> Self {
        TopicSeries {
            topic: topic.to_string(),
            msg_type: msg_type.to_string(),
            bag_times: Vec::new(),
            stamps: Vec::new(),
            bad_headers: 0,
            frame_ids: Vec::new(),
        }
    }

    /// Adds a message with bag time `bag_time` and header stamp `stamp` (`None` for a type without header).
    pub fn push(&mut self, bag_time: Stamp, stamp: Option<Stamp>) {
        self.bag_times.push(bag_time.nanos());
        if let Some(s) = stamp {
            self.stamps.push(s.nanos());
        }
    }

    fn push_message(&mut self, bag_time: Stamp, data: &[u8], has_header: bool) {
        if !has_header {
            self.push(bag_time, None);
            return;
        }
        match header_prefix(data) {
            Some((stamp, frame_id)) => {
                self.push(bag_time, Some(stamp));
                if self.frame_ids.len() < 8 && !self.frame_ids.iter().any(|f| f == frame_id) {
                    self.frame_ids.push(frame_id.to_string());
                }
            }
            None => {
                self.bag_times.push(bag_time.nanos());
                self.bad_headers += 1;
            }
        }
    }

    /// The findings.
    pub fn report(&self, p: &CheckParams) -> TopicReport {
        let has_header = !self.stamps.is_empty() || self.bad_headers > 0;
        // Periods and gaps on header stamps when there are headers (sensor timing), else on bag time.
        let series: &[i64] = if has_header && self.bad_headers == 0 { &self.stamps } else { &self.bag_times };
        let mut periods: Vec<i64> = series.windows(2).map(|w| w[1] - w[0]).filter(|&d| d > 0).collect();
        periods.sort_unstable();
        let median = (!periods.is_empty()).then(|| periods[periods.len() / 2] as f64 * 1e-9);
        let gaps = match median {
            Some(m) if m > 0.0 => series
                .windows(2)
                .filter(|w| (w[1] - w[0]) as f64 * 1e-9 > p.gap_factor * m)
                .map(|w| Gap { after: Stamp(w[0]), seconds: (w[1] - w[0]) as f64 * 1e-9 })
                .collect(),
            _ => Vec::new(),
        };
        let span = match (series.iter().min(), series.iter().max()) {
            (Some(a), Some(b)) if b > a => Some((b - a) as f64 * 1e-9),
            _ => None,
        };
        let mut violations = Vec::new();
        let (mut backwards, mut duplicates) = (0u64, 0u64);
        for (i, w) in self.stamps.windows(2).enumerate() {
            if w[1] < w[0] {
                backwards += 1;
                if violations.len() < p.max_listed {
                    violations.push(OrderViolation { index: i as u64 + 1, stamp: Stamp(w[1]), previous: Stamp(w[0]) });
                }
            } else if w[1] == w[0] {
                duplicates += 1;
            }
        }
        let offset_s = (has_header && self.bad_headers == 0 && !self.stamps.is_empty()).then(|| {
            let d: Vec<f64> = self.bag_times.iter().zip(&self.stamps).map(|(b, s)| (b - s) as f64 * 1e-9).collect();
            let min = d.iter().copied().fold(f64::INFINITY, f64::min);
            let max = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (min, d.iter().sum::<f64>() / d.len() as f64, max)
        });
        TopicReport {
            topic: self.topic.clone(),
            msg_type: self.msg_type.clone(),
            count: self.bag_times.len() as u64,
            has_header,
            rate_hz: span.map(|s| (series.len() - 1) as f64 / s),
            median_period_s: median,
            order_violations: backwards,
            duplicate_stamps: duplicates,
            violations,
            gaps,
            offset_s,
            bad_headers: self.bad_headers,
            frame_ids: self.frame_ids.clone(),
            zero_stamps: self.stamps.iter().filter(|&&t| t == 0).count() as u64,
            stamp_span: self.stamps.first().zip(self.stamps.last()).map(|(&a, &b)| (Stamp(a), Stamp(b))),
            max_listed: p.max_listed,
            max_offset_s: p.max_offset_s,
            gap_factor: p.gap_factor,
        }
    }
}

/// The whole check of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// What the index says.
    pub info: BagInfo,
    /// Per topic, sorted by topic.
    pub topics: Vec<TopicReport>,
    /// The error that stopped reading, if any (damage, an undecompressable chunk).
    pub read_error: Option<String>,
    /// Pairs of topics whose header-stamp clocks differ by more than
    /// [`CheckParams::max_clock_offset_s`]: `(topic a, topic b, seconds a is ahead of b)`.
    pub clock_offsets: Vec<(String, String, f64)>,
}

impl CheckReport {
    /// All errors: the read error, every topic's, and clock offsets between topics.
    pub fn errors(&self) -> Vec<String> {
        let mut out: Vec<String> = self.read_error.iter().cloned().collect();
        out.extend(self.topics.iter().flat_map(TopicReport::errors));
        for (a, b, s) in &self.clock_offsets {
            out.push(format!("{a}: header-stamp clock runs {s:.3} s ahead of the clock of {b}"));
        }
        out
    }

    /// All warnings.
    pub fn warnings(&self) -> Vec<String> {
        self.topics.iter().flat_map(TopicReport::warnings).collect()
    }

    /// `true` when there are no errors.
    pub fn is_ok(&self) -> bool {
        self.errors().is_empty()
    }
}

/// `true` if a message definition's first field is `Header header`.
pub fn starts_with_header(definition: &str) -> bool {
    definition.lines().map(|l| l.split('#').next().unwrap_or_default().trim()).find(|l| !l.is_empty()).is_some_and(
        |l| {
            let mut w = l.split_whitespace();
            matches!(w.next(), Some("Header" | "std_msgs/Header")) && w.next() == Some("header")
        },
    )
}

/// The `stamp` and `frame_id` of a serialised `std_msgs/Header` at the start of `data`.
pub fn header_prefix(data: &[u8]) -> Option<(Stamp, &str)> {
    let u32_at = |i: usize| data.get(i..i + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    let (sec, nsec, len) = (u32_at(4)?, u32_at(8)?, u32_at(12)? as usize);
    let frame_id = std::str::from_utf8(data.get(16..16usize.checked_add(len)?)?).ok()?;
    Some((Stamp::from_sec_nsec(sec, nsec), frame_id))
}

/// The offset between the clocks of two topics, seconds, from their header-stamp spans `(first, last)`: the
/// smaller of the start and end differences when both have the same sign (one clock runs ahead of the
/// other over the whole bag), else 0 (a topic that starts late or stops early is not an offset). A camera
/// clock 1 000 s ahead of odometry gives 1 000.
pub fn clock_offset_s(a: (Stamp, Stamp), b: (Stamp, Stamp)) -> f64 {
    let start = a.0.seconds_since(b.0);
    let end = a.1.seconds_since(b.1);
    if start * end > 0.0 {
        start.abs().min(end.abs())
    } else {
        0.0
    }
}

/// Reads every message of `bag` and checks each topic.
pub fn check(bag: &BagReader, params: &CheckParams) -> CheckReport {
    let mut series: BTreeMap<String, TopicSeries> = BTreeMap::new();
    let headers: BTreeMap<u32, bool> =
        bag.connections().iter().map(|c| (c.id, starts_with_header(&c.definition))).collect();
    for c in bag.connections() {
        series.entry(c.topic.clone()).or_insert_with(|| TopicSeries::new(&c.topic, &c.msg_type));
    }
    let mut read_error = None;
    for m in bag.messages(&[]) {
        match m {
            Ok(m) => {
                let has_header = headers.get(&m.conn).copied().unwrap_or(false);
                if let Some(s) = series.get_mut(&*m.topic) {
                    s.push_message(m.time, &m.data, has_header);
                }
            }
            Err(e) => read_error = Some(e.to_string()),
        }
    }
    let topics: Vec<TopicReport> = series.values().map(|s| s.report(params)).collect();
    let mut clock_offsets = Vec::new();
    for (i, a) in topics.iter().enumerate() {
        for b in &topics[i + 1..] {
            if let (Some(sa), Some(sb)) = (a.stamp_span, b.stamp_span) {
                let off = clock_offset_s(sa, sb);
                if off > params.max_clock_offset_s {
                    let ahead = sa.0 > sb.0;
                    let (x, y) = if ahead { (a, b) } else { (b, a) };
                    clock_offsets.push((x.topic.clone(), y.topic.clone(), off));
                }
            }
        }
    }
    CheckReport { info: bag.info(), topics, read_error, clock_offsets }
}

/// Opens `path` and checks it.
///
/// # Errors
/// Whatever [`BagReader::open`] returns; damage found later is part of the report.
pub fn check_path(path: impl AsRef<std::path::Path>, params: &CheckParams) -> Result<CheckReport, BagError> {
    Ok(check(&BagReader::open(path)?, params))
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "bag:       {}", self.info.path.display())?;
        writeln!(
            f,
            "span:      {} .. {} ({:.3} s), {} messages{}",
            self.info.start,
            self.info.end,
            self.info.duration_secs(),
            self.info.messages,
            if self.info.indexed { "" } else { ", NOT INDEXED (scanned)" }
        )?;
        for t in &self.topics {
            writeln!(f, "{} ({}): {} msgs", t.topic, t.msg_type, t.count)?;
            let rate = t.rate_hz.map_or("-".to_string(), |r| format!("{r:.2} Hz"));
            let med = t.median_period_s.map_or("-".to_string(), |m| format!("{:.1} ms", m * 1e3));
            write!(f, "    rate {rate}, median period {med}")?;
            if t.has_header {
                write!(f, ", stamps backwards {}, repeated {}", t.order_violations, t.duplicate_stamps)?;
            } else {
                write!(f, ", no header (bag time used)")?;
            }
            writeln!(f, ", gaps > {}x median {}", t.gap_factor, t.gaps.len())?;
            if let Some((min, mean, max)) = t.offset_s {
                writeln!(f, "    bag time - header stamp: min {min:.4} s, mean {mean:.4} s, max {max:.4} s")?;
            }
            if !t.frame_ids.is_empty() {
                writeln!(f, "    frame_id: {}", t.frame_ids.join(", "))?;
            }
            for g in t.gaps.iter().take(t.max_listed) {
                writeln!(f, "    gap of {:.3} s after {}", g.seconds, g.after)?;
            }
            for v in &t.violations {
                writeln!(f, "    message {}: stamp {} before previous {}", v.index, v.stamp, v.previous)?;
            }
        }
        for w in self.warnings() {
            writeln!(f, "WARNING: {w}")?;
        }
        for e in self.errors() {
            writeln!(f, "ERROR: {e}")?;
        }
        let n = self.errors().len();
        write!(f, "{}", if n == 0 { "OK: no errors".to_string() } else { format!("FAILED: {n} errors") })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_detection_skips_comments() {
        assert!(starts_with_header("# An odometry\n\nHeader header\nstring child_frame_id\n"));
        assert!(starts_with_header("std_msgs/Header header\n"));
        assert!(!starts_with_header("string data\nHeader header\n"));
        assert!(!starts_with_header(""));
    }

    #[test]
    fn header_prefix_is_bounds_checked() {
        let mut d = Vec::new();
        d.extend_from_slice(&7u32.to_le_bytes());
        d.extend_from_slice(&12u32.to_le_bytes());
        d.extend_from_slice(&500u32.to_le_bytes());
        d.extend_from_slice(&3u32.to_le_bytes());
        d.extend_from_slice(b"mapXYZ");
        assert_eq!(header_prefix(&d), Some((Stamp(12_000_000_500), "map")));
        for cut in 0..19 {
            assert_eq!(header_prefix(&d[..cut]), None, "cut {cut}");
        }
        d[12] = 0xFF;
        assert_eq!(header_prefix(&d), None);
    }

    #[test]
    fn rate_gaps_and_offsets() {
        let mut s = TopicSeries::new("/cam", "sensor_msgs/CompressedImage");
        // 10 Hz for 2 s with one 0.5 s hole, received 20 ms after the stamp.
        let mut t = 0i64;
        for k in 0..20 {
            t += if k == 10 { 500 } else { 100 };
            s.push(Stamp((t + 20) * 1_000_000), Some(Stamp(t * 1_000_000)));
        }
        let r = s.report(&CheckParams::default());
        assert_eq!(r.count, 20);
        assert_eq!(r.median_period_s, Some(0.1));
        assert_eq!(r.gaps.len(), 1);
        assert!((r.gaps[0].seconds - 0.5).abs() < 1e-9);
        let (min, mean, max) = r.offset_s.expect("offsets");
        assert!((min - 0.02).abs() < 1e-9 && (mean - 0.02).abs() < 1e-9 && (max - 0.02).abs() < 1e-9);
        assert!((r.rate_hz.expect("rate") - 19.0 / 2.3).abs() < 1e-9);
        assert!(r.errors().is_empty());
        assert_eq!(r.warnings().len(), 1, "{:?}", r.warnings());
    }
}
