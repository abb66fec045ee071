//! The timing decisions of the `attractor` and `experience_map` receive loops: when to flush after
//! idle input, save the state file, publish the map, announce a restarted map and stop waiting for
//! the other node (see [`crate::restart`] for the protocol). Each is a small state machine whose
//! inputs are events and the current time, passed in; the nodes only ask it and act, so every
//! decision is tested here without ROS or a clock.
//!
//! ```
//! use cogmap_ros::schedule::Every;
//! use std::time::{Duration, Instant};
//! let t0 = Instant::now();
//! let mut save = Every::new(Duration::from_secs(1), t0);
//! assert!(!save.due(t0 + Duration::from_secs(5)), "nothing changed: nothing to save");
//! save.mark();
//! assert!(!save.due(t0 + Duration::from_millis(500)) && save.due(t0 + Duration::from_secs(1)));
//! save.done(t0 + Duration::from_secs(1));
//! assert!(!save.due(t0 + Duration::from_secs(9)));
//! ```
use crate::node_params::{AttractorNode, MapNode};
use cogmap_core::Stamp;
use std::time::{Duration, Instant};

/// Something done at most every `period`, and only after something new was [`Every::mark`]ed.
#[derive(Debug, Clone, Copy)]
pub struct Every {
    period: Duration,
    last: Instant,
    pending: bool,
}

impl Every {
    /// Nothing pending; the period counts from `now`.
    pub fn new(period: Duration, now: Instant) -> Self {
        Every { period, last: now, pending: false }
    }

    /// There is something new to do it for.
    pub fn mark(&mut self) {
        self.pending = true;
    }

    /// Whether it is due at `now`: something pending and a period since it was last done.
    pub fn due(&self, now: Instant) -> bool {
        self.pending && now.saturating_duration_since(self.last) >= self.period
    }

    /// It was done at `now`.
    pub fn done(&mut self, now: Instant) {
        (self.last, self.pending) = (now, false);
    }
}

/// The idle flush: after `after` without input, what is buffered is processed once.
#[derive(Debug, Clone, Copy)]
pub struct Idle {
    after: Duration,
    last_input: Instant,
    pending: bool,
}

impl Idle {
    /// No input yet.
    pub fn new(after: Duration, now: Instant) -> Self {
        Idle { after, last_input: now, pending: false }
    }

    /// Input arrived at `now`.
    pub fn input(&mut self, now: Instant) {
        (self.last_input, self.pending) = (now, true);
    }

    /// Whether a flush is due at `now` (input since the last flush, none for `after`); if so, it is
    /// taken: the next is due only after new input.
    pub fn take(&mut self, now: Instant) -> bool {
        let due = self.pending && now.saturating_duration_since(self.last_input) >= self.after;
        if due {
            self.pending = false;
        }
        due
    }
}

/// Why a holding experience map goes on without the attractor's answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// No attractor publishes its sync answer, `~sync_wait` after the start.
    NoAttractor {
        /// `~sync_wait`.
        sync_wait: Duration,
    },
    /// An attractor is there but has not answered within twice `~idle_flush` of the hold (the
    /// `waited` time).
    NoAnswer {
        /// Since the hold began.
        waited: Duration,
    },
}

/// The experience map's loop: the re-synchronisation hold, the idle flush, saving and publishing.
#[derive(Debug, Clone)]
pub struct MapLoop {
    sync_wait: Duration,
    answer_wait: Duration,
    started: Instant,
    /// When the current hold began: at the start (waiting for the attractor's replay), or at a gap.
    hold_since: Instant,
    announced: bool,
    idle: Idle,
    save: Every,
    publish: Every,
}

impl MapLoop {
    /// The loop of a map node with parameters `p`, started at `now` (holding: see [`crate::restart`]).
    pub fn new(p: &MapNode, now: Instant) -> Self {
        let secs = Duration::from_secs_f64;
        let idle_flush = secs(p.idle_flush_s);
        MapLoop {
            sync_wait: secs(p.sync_wait_s),
            answer_wait: idle_flush + idle_flush,
            started: now,
            hold_since: now,
            announced: false,
            idle: Idle::new(idle_flush, now),
            save: Every::new(secs(p.save_period_s), now),
            publish: Every::new(secs(p.publish_period_s), now),
        }
    }

    /// Whether to announce the map's sync now: once, when the attractor's publishers are `connected`
    /// (so that its answer arrives).
    pub fn announce(&mut self, connected: bool) -> bool {
        let now = connected && !self.announced;
        self.announced |= now;
        now
    }

    /// Whether a map that is `holding` stops waiting at `now`, and why; `attractor_up`: something
    /// publishes the attractor's sync answer. When it does, call [`MapLoop::changed`].
    pub fn release(&self, now: Instant, holding: bool, attractor_up: bool) -> Option<Release> {
        if !holding {
            return None;
        }
        if !attractor_up && now.saturating_duration_since(self.started) >= self.sync_wait {
            return Some(Release::NoAttractor { sync_wait: self.sync_wait });
        }
        let waited = now.saturating_duration_since(self.hold_since);
        (waited >= self.answer_wait).then_some(Release::NoAnswer { waited })
    }

    /// The stage holds again at `now` (it asked the attractor for lost actions).
    pub fn hold_again(&mut self, now: Instant) {
        self.hold_since = now;
    }

    /// An input message arrived at `now`.
    pub fn input(&mut self, now: Instant) {
        self.idle.input(now);
        self.changed();
    }

    /// The map changed (without input): it is to be saved and published.
    pub fn changed(&mut self) {
        self.save.mark();
        self.publish.mark();
    }

    /// Whether the idle flush is due at `now` (taken: the map counts as changed).
    pub fn flush(&mut self, now: Instant) -> bool {
        let due = self.idle.take(now);
        if due {
            self.changed();
        }
        due
    }

    /// The save timer (`~save_period`).
    pub fn save(&mut self) -> &mut Every {
        &mut self.save
    }

    /// The publish timer (`~publish_period`).
    pub fn publish(&mut self) -> &mut Every {
        &mut self.publish
    }
}

/// What the attractor does with an input message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Emit what the stage can decide now.
    Poll,
    /// A correction arrived while draining after an idle flush: flush again at once, as the
    /// offline pipeline drains its stages at the end.
    Flush,
}

/// The attractor's loop: the idle flush and draining, re-sending a CREATE_EDGE whose correction
/// does not come, saving and the activity images.
#[derive(Debug, Clone)]
pub struct AttractorLoop {
    idle_flush: Duration,
    idle: Idle,
    draining: bool,
    /// The CREATE_EDGE the stage waits for a correction of, and since when.
    gate: Option<(Stamp, Instant)>,
    save: Every,
    activity: Option<Every>,
}

impl AttractorLoop {
    /// The loop of an attractor node with parameters `p`, started at `now`.
    pub fn new(p: &AttractorNode, now: Instant) -> Self {
        let activity =
            (p.activity_period_s > 0.0).then(|| Every::new(Duration::from_secs_f64(p.activity_period_s), now));
        AttractorLoop {
            idle_flush: p.idle_flush(),
            idle: Idle::new(p.idle_flush(), now),
            draining: false,
            gate: None,
            save: Every::new(p.save_period(), now),
            activity,
        }
    }

    /// An input message (other than the map's sync) arrived at `now`; `correction`: it is a map
    /// correction. Returns what to do with it.
    pub fn input(&mut self, now: Instant, correction: bool) -> Step {
        self.save.mark();
        if correction && self.draining {
            return Step::Flush;
        }
        self.draining = false;
        self.idle.input(now);
        Step::Poll
    }

    /// Whether the idle flush is due at `now`; if so, the loop drains: corrections that arrive while
    /// the input stays quiet are flushed at once.
    pub fn flush(&mut self, now: Instant) -> bool {
        let due = self.idle.take(now);
        self.draining |= due;
        due
    }

    /// The stage waits for the correction of the CREATE_EDGE at `waiting` (`None`: it does not).
    /// Whether to send that edge again at `now`: once it has waited `~idle_flush` while the loop
    /// went on, and again every `~idle_flush` after.
    pub fn resend(&mut self, now: Instant, waiting: Option<Stamp>) -> bool {
        match (waiting, self.gate) {
            (None, _) => {
                self.gate = None;
                false
            }
            (Some(t), Some((g, since))) if g == t => {
                let due = now.saturating_duration_since(since) >= self.idle_flush;
                if due {
                    self.gate = Some((t, now));
                }
                due
            }
            (Some(t), _) => {
                self.gate = Some((t, now));
                false
            }
        }
    }

    /// The save timer (`~save_period`; marked by every input).
    pub fn save(&mut self) -> &mut Every {
        &mut self.save
    }

    /// Whether the activity images are due at `now` (every `~activity_period`, never when it is 0);
    /// if so, taken.
    pub fn activity(&mut self, now: Instant) -> bool {
        let Some(a) = &mut self.activity else { return false };
        a.mark();
        let due = a.due(now);
        if due {
            a.done(now);
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(secs: f64) -> Duration {
        Duration::from_secs_f64(secs)
    }

    #[test]
    fn idle_flushes_once_per_quiet_spell() {
        let t0 = Instant::now();
        let mut idle = Idle::new(s(2.0), t0);
        assert!(!idle.take(t0 + s(10.0)), "no input: nothing to flush");
        idle.input(t0 + s(1.0));
        assert!(!idle.take(t0 + s(2.9)));
        assert!(idle.take(t0 + s(3.0)));
        assert!(!idle.take(t0 + s(9.0)), "taken");
        idle.input(t0 + s(9.5));
        assert!(idle.take(t0 + s(11.5)));
    }

    fn map_node() -> MapNode {
        MapNode { idle_flush_s: 5.0, sync_wait_s: 2.0, publish_period_s: 0.5, save_period_s: 1.0, ..MapNode::default() }
    }

    #[test]
    fn a_map_without_an_attractor_waits_sync_wait_from_the_start() {
        let t0 = Instant::now();
        let mut m = MapLoop::new(&map_node(), t0);
        assert_eq!(m.release(t0 + s(1.9), true, false), None);
        assert_eq!(m.release(t0 + s(2.0), true, false), Some(Release::NoAttractor { sync_wait: s(2.0) }));
        assert_eq!(m.release(t0 + s(2.0), false, false), None, "not holding: nothing to release");
        // A hold at a gap, long after the start, with no attractor: released at once.
        m.hold_again(t0 + s(60.0));
        assert_eq!(m.release(t0 + s(60.0), true, false), Some(Release::NoAttractor { sync_wait: s(2.0) }));
    }

    #[test]
    fn a_map_waits_twice_idle_flush_for_an_answer_from_the_hold() {
        let t0 = Instant::now();
        let mut m = MapLoop::new(&map_node(), t0);
        assert_eq!(m.release(t0 + s(9.9), true, true), None, "an attractor is up: wait for its answer");
        assert_eq!(m.release(t0 + s(10.0), true, true), Some(Release::NoAnswer { waited: s(10.0) }));
        m.hold_again(t0 + s(30.0));
        assert_eq!(m.release(t0 + s(39.0), true, true), None, "the wait counts from the new hold");
        assert_eq!(m.release(t0 + s(41.0), true, true), Some(Release::NoAnswer { waited: s(11.0) }));
    }

    #[test]
    fn a_map_announces_once_when_connected() {
        let mut m = MapLoop::new(&map_node(), Instant::now());
        assert!(!m.announce(false));
        assert!(m.announce(true));
        assert!(!m.announce(true), "only once");
    }

    #[test]
    fn a_map_flushes_saves_and_publishes_only_after_changes() {
        let t0 = Instant::now();
        let mut m = MapLoop::new(&map_node(), t0);
        assert!(!m.flush(t0 + s(100.0)) && !m.save().due(t0 + s(100.0)) && !m.publish().due(t0 + s(100.0)));
        m.input(t0 + s(100.0));
        assert!(m.save().due(t0 + s(100.0)) && m.publish().due(t0 + s(100.0)), "periods long past");
        m.save().done(t0 + s(100.0));
        m.publish().done(t0 + s(100.0));
        assert!(!m.flush(t0 + s(104.9)));
        assert!(m.flush(t0 + s(105.0)), "idle_flush after the last input");
        assert!(!m.save().due(t0 + s(100.9)) && m.save().due(t0 + s(101.0)), "the flush changed the map");
        assert!(!m.publish().due(t0 + s(100.4)) && m.publish().due(t0 + s(100.5)));
        assert!(!m.flush(t0 + s(200.0)), "one flush per quiet spell");
        m.changed();
        assert!(m.save().due(t0 + s(200.0)));
    }

    fn attractor_node(activity_period_s: f64) -> AttractorNode {
        AttractorNode { idle_flush_s: 2.0, save_period_s: 1.0, activity_period_s, ..AttractorNode::default() }
    }

    #[test]
    fn the_attractor_drains_corrections_after_an_idle_flush() {
        let t0 = Instant::now();
        let mut a = AttractorLoop::new(&attractor_node(0.2), t0);
        assert_eq!(a.input(t0 + s(1.0), true), Step::Poll, "not draining: poll");
        assert!(!a.flush(t0 + s(2.9)));
        assert!(a.flush(t0 + s(3.0)));
        assert_eq!(a.input(t0 + s(3.5), true), Step::Flush, "a correction while draining: flush at once");
        assert_eq!(a.input(t0 + s(3.6), true), Step::Flush);
        assert!(!a.flush(t0 + s(10.0)), "a correction while draining is not new input");
        assert_eq!(a.input(t0 + s(11.0), false), Step::Poll, "odometry ends the draining");
        assert_eq!(a.input(t0 + s(11.1), true), Step::Poll);
        assert!(a.flush(t0 + s(13.1)));
    }

    #[test]
    fn the_attractor_resends_an_unanswered_edge_every_idle_flush() {
        let t0 = Instant::now();
        let mut a = AttractorLoop::new(&attractor_node(0.2), t0);
        let (e1, e2) = (Stamp::from_secs_f64(5.0), Stamp::from_secs_f64(7.0));
        assert!(!a.resend(t0, None));
        assert!(!a.resend(t0 + s(1.0), Some(e1)), "starts waiting");
        assert!(!a.resend(t0 + s(2.9), Some(e1)));
        assert!(a.resend(t0 + s(3.0), Some(e1)), "idle_flush without its correction");
        assert!(!a.resend(t0 + s(4.9), Some(e1)));
        assert!(a.resend(t0 + s(5.0), Some(e1)), "and again");
        assert!(!a.resend(t0 + s(6.0), Some(e2)), "another edge: the wait starts again");
        assert!(!a.resend(t0 + s(7.9), Some(e2)));
        assert!(!a.resend(t0 + s(8.0), None), "answered");
        assert!(!a.resend(t0 + s(8.1), Some(e2)), "waiting again counts from now");
        assert!(a.resend(t0 + s(10.1), Some(e2)));
    }

    #[test]
    fn the_attractor_saves_after_input_and_draws_its_activity_periodically() {
        let t0 = Instant::now();
        let mut a = AttractorLoop::new(&attractor_node(0.2), t0);
        assert!(!a.save().due(t0 + s(5.0)));
        a.input(t0 + s(5.0), false);
        assert!(a.save().due(t0 + s(5.0)));
        assert!(!a.activity(t0 + s(0.1)) && a.activity(t0 + s(0.2)) && !a.activity(t0 + s(0.3)));
        assert!(a.activity(t0 + s(0.4)));
        let mut never = AttractorLoop::new(&attractor_node(0.0), t0);
        assert!(!never.activity(t0 + s(100.0)), "~activity_period 0: never");
    }
}
