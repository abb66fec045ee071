//! The replayer's pure parts: which slice of the bag to play, when each message is due, and the
//! progress line. `cogmap-replayer` is the wiring around them.
//!
//! Pacing: at `rate > 0` a message of bag time `t` is due `(t − t_first) / rate` wall seconds after
//! the first one (absolute deadlines, so sleeping late never accumulates drift). At `rate = 0` the
//! replayer plays as fast as the pipeline keeps up: it keeps at most `window` camera images *in
//! flight* (published but not yet answered by a `LocalView/Template` with the same stamp), so a
//! slow consumer slows the replay instead of growing queues without bound.
//!
//! ```
//! use cogmap_core::Stamp;
//! use cogmap_ros::replay::{Pace, Slice};
//! let s = Slice::new(Stamp::from_secs_f64(100.0), Stamp::from_secs_f64(200.0), 10.0, 30.0);
//! assert!(s.contains(Stamp::from_secs_f64(125.0)) && !s.contains(Stamp::from_secs_f64(145.0)));
//! let pace = Pace::new(10.0);
//! assert_eq!(pace.due(Stamp::from_secs_f64(110.0), Stamp::from_secs_f64(130.0)), Some(std::time::Duration::from_secs(2)));
//! assert_eq!(Pace::new(0.0).due(Stamp(0), Stamp(5)), None);
//! ```
use cogmap_core::Stamp;
use std::time::Duration;

/// The part of a bag to play: `[first + start, first + start + duration)` (duration `0` = to the end).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slice {
    /// First bag time played.
    pub from: Stamp,
    /// First bag time no longer played (exclusive); `None` = to the end.
    pub until: Option<Stamp>,
}

impl Slice {
    /// The slice `start` seconds after the bag's first message `first`, lasting `duration` s (0 = all).
    /// `_last` is the bag's last time (kept for symmetry with `rosbag play -s -u`).
    pub fn new(first: Stamp, _last: Stamp, start: f64, duration: f64) -> Self {
        let from = Stamp(first.0 + Stamp::from_secs_f64(start.max(0.0)).0);
        let until = (duration > 0.0).then(|| Stamp(from.0 + Stamp::from_secs_f64(duration).0));
        Slice { from, until }
    }

    /// Whether bag time `t` is played.
    pub fn contains(&self, t: Stamp) -> bool {
        t >= self.from && self.until.is_none_or(|u| t < u)
    }
}

/// Playback speed: a factor of real time, or `0` = as fast as the pipeline keeps up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pace {
    rate: f64,
}

impl Pace {
    /// Playback at `rate` × real time; `rate ≤ 0` (or not finite) = as fast as possible.
    pub fn new(rate: f64) -> Self {
        Pace { rate: if rate.is_finite() && rate > 0.0 { rate } else { 0.0 } }
    }

    /// The rate factor (0 = as fast as possible).
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Wall time after the first message at which the message of bag time `t` is due, `None` when
    /// playing as fast as possible.
    pub fn due(&self, first: Stamp, t: Stamp) -> Option<Duration> {
        (self.rate > 0.0).then(|| Duration::from_secs_f64((t.seconds_since(first) / self.rate).max(0.0)))
    }
}

/// When to publish `/clock`: once at least [`ClockTicks::PERIOD`] of bag time *and* of wall time have passed since
/// the last tick (and at the first message). At real time that is every 10 ms of bag time; faster, it is
/// 100 Hz of wall time as `rosbag play` publishes it, instead of a hundred ticks per bag second for every node
/// with `use_sim_time` to receive (96 000 on the 16-minute bag at any speed before).
#[derive(Debug, Clone, Copy, Default)]
pub struct ClockTicks {
    last: Option<(Stamp, std::time::Instant)>,
}

impl ClockTicks {
    /// The least bag and wall time between two ticks.
    pub const PERIOD: Duration = Duration::from_millis(10);

    /// Whether `/clock` is due for a message of bag time `t` played at wall time `now`; if so, counts it as sent.
    pub fn due(&mut self, t: Stamp, now: std::time::Instant) -> bool {
        let period = Self::PERIOD.as_secs_f64();
        let due = self.last.is_none_or(|(bag, wall)| {
            t.seconds_since(bag) >= period && now.saturating_duration_since(wall) >= Self::PERIOD
        });
        if due {
            self.last = Some((t, now));
        }
        due
    }
}

/// The `header.stamp` of a serialised message that starts with a `std_msgs/Header` (`seq: u32`,
/// `stamp: time`, …), read without decoding the rest; `None` if the bytes are too short.
pub fn header_stamp(data: &[u8]) -> Option<Stamp> {
    let word = |i: usize| data.get(i..i + 4).and_then(|b| b.try_into().ok()).map(u32::from_le_bytes);
    Some(Stamp::from_sec_nsec(word(4)?, word(8)?))
}

/// One progress line: percent of the slice, bag time played, achieved rate.
pub fn progress_line(played_bag_s: f64, total_bag_s: f64, wall_s: f64, messages: u64) -> String {
    let pct = if total_bag_s > 0.0 { 100.0 * played_bag_s / total_bag_s } else { 100.0 };
    let rate = if wall_s > 0.0 { played_bag_s / wall_s } else { 0.0 };
    format!("{pct:5.1}%  bag {played_bag_s:8.2} / {total_bag_s:.2} s  wall {wall_s:7.2} s  {rate:6.2}x real time  {messages} msgs")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_ticks_every_10_ms_of_bag_time_and_of_wall_time() {
        let (t0, w0) = (Stamp::from_secs_f64(50.0), std::time::Instant::now());
        let at = |bag_s: f64, wall_ms: u64| (Stamp::from_secs_f64(50.0 + bag_s), w0 + Duration::from_millis(wall_ms));
        // Real time: every message 5 ms apart, a tick every other one.
        let mut c = ClockTicks::default();
        let ticks: Vec<bool> = (0..6)
            .map(|k| {
                let (t, w) = at(0.005 * k as f64, 5 * k);
                c.due(t, w)
            })
            .collect();
        assert_eq!(ticks, [true, false, true, false, true, false]);
        // A hundred times real time: 1 000 messages over 0.5 s of bag time in 5 ms of wall time: one tick.
        let mut c = ClockTicks::default();
        assert!(c.due(t0, w0));
        let n = (1..1000)
            .filter(|&k| {
                let (t, w) = at(0.0005 * k as f64, k / 200);
                c.due(t, w)
            })
            .count();
        assert_eq!(n, 0, "no second tick within 10 ms of wall time");
        let (t, w) = at(1.0, 10);
        assert!(c.due(t, w), "10 ms of wall time and 1 s of bag time later");
        // Bag time standing still (messages of one stamp) gives no tick however long the wall waits.
        assert!(!c.due(t, w + Duration::from_secs(1)));
    }

    #[test]
    fn slice_bounds() {
        let (a, b) = (Stamp::from_secs_f64(10.0), Stamp::from_secs_f64(20.0));
        let all = Slice::new(a, b, 0.0, 0.0);
        assert!(all.contains(a) && all.contains(b) && !all.contains(Stamp(a.0 - 1)));
        let part = Slice::new(a, b, 2.0, 3.0);
        assert!(!part.contains(Stamp::from_secs_f64(11.999)));
        assert!(part.contains(Stamp::from_secs_f64(12.0)));
        assert!(part.contains(Stamp::from_secs_f64(14.999)));
        assert!(!part.contains(Stamp::from_secs_f64(15.0)));
    }

    #[test]
    fn pace_deadlines() {
        let p = Pace::new(5.0);
        let first = Stamp::from_secs_f64(100.0);
        assert_eq!(p.due(first, Stamp::from_secs_f64(110.0)), Some(Duration::from_secs(2)));
        assert_eq!(p.due(first, Stamp::from_secs_f64(99.0)), Some(Duration::ZERO));
        assert_eq!(Pace::new(f64::NAN).rate(), 0.0);
        assert_eq!(Pace::new(-1.0).due(first, first), None);
    }

    #[test]
    fn reads_the_header_stamp_of_raw_bytes() {
        use cogmap_msgs::{sensor_msgs::CompressedImage, RosMessage};
        let mut m = CompressedImage::default();
        m.header.seq = 9;
        m.header.stamp = cogmap_msgs::Time { sec: 1_322_458_898, nsec: 42 };
        m.format = "jpeg".into();
        let bytes = m.encode();
        assert_eq!(header_stamp(&bytes), Some(Stamp::from_sec_nsec(1_322_458_898, 42)));
        assert_eq!(header_stamp(&bytes[..10]), None);
    }

    #[test]
    fn progress_reports_the_achieved_rate() {
        let l = progress_line(50.0, 100.0, 5.0, 1234);
        assert!(l.contains(" 50.0%") && l.contains("10.00x") && l.contains("1234 msgs"), "{l}");
    }
}
