//! [`StampQueue`], a buffer that hands its items out in stamp order (ties in arrival order), and
//! [`StampMerge`], odometry and one kind of event merged by the stamp-ordering rule.
use super::InputCounts;
use cogmap_core::{OdomStep, Odometry, Stamp};
use std::collections::VecDeque;

/// Items sorted by stamp. Pushing in stamp order (the normal case) is O(1).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct StampQueue<T> {
    items: VecDeque<(Stamp, T)>,
}

impl<T> Default for StampQueue<T> {
    fn default() -> Self {
        StampQueue { items: VecDeque::new() }
    }
}

impl<T> StampQueue<T> {
    pub(crate) fn push(&mut self, stamp: Stamp, item: T) {
        // After every item with a stamp ≤ this one: equal stamps keep their arrival order.
        let at = self.items.iter().rposition(|(s, _)| *s <= stamp).map_or(0, |i| i + 1);
        self.items.insert(at, (stamp, item));
    }
    pub(crate) fn front_stamp(&self) -> Option<Stamp> {
        self.items.front().map(|(s, _)| *s)
    }
    /// Items with a stamp in `(after, last]`.
    pub(crate) fn count_in(&self, after: Option<Stamp>, last: Stamp) -> usize {
        self.items.iter().filter(|(s, _)| Some(*s) > after && *s <= last).count()
    }
    pub(crate) fn front(&self) -> Option<(Stamp, &T)> {
        self.items.front().map(|(s, t)| (*s, t))
    }
    pub(crate) fn pop(&mut self) -> Option<(Stamp, T)> {
        self.items.pop_front()
    }
    pub(crate) fn len(&self) -> usize {
        self.items.len()
    }
    /// `true` when an item has exactly `stamp`.
    pub(crate) fn contains(&self, stamp: Stamp) -> bool {
        self.items.iter().any(|(s, _)| *s == stamp)
    }
    /// Removes the first item with exactly `stamp`.
    pub(crate) fn take(&mut self, stamp: Stamp) -> Option<T> {
        let i = self.items.iter().position(|(s, _)| *s == stamp)?;
        self.items.remove(i).map(|(_, t)| t)
    }
}

/// Whose turn it is in a [`StampMerge`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Turn {
    /// The oldest odometry sample.
    Odometry,
    /// The oldest event.
    Event,
    /// Nothing may be processed now: held, or what is buffered may still be preceded by input to come.
    Wait,
}

/// The stamp-ordering rule of `docs/ARCHITECTURE.md` for a stage fed odometry and one kind of event
/// (the attractor's view templates, the map's actions): an event at `t` goes after all odometry `≤ t`
/// (a tie goes to the odometry), and only once odometry with stamp `≥ t` has been pushed; odometry goes
/// once an event at or after it has been processed. `force` (a stage's `flush`) drops the waiting for
/// input to come. A hold `H` (the attractor's correction gate, a restarted map's wait for the replay)
/// stops everything until it is released; inputs are still buffered.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct StampMerge<E, H> {
    odometry: StampQueue<Odometry>,
    events: StampQueue<E>,
    newest_odometry: Option<Stamp>,
    last_odometry: Option<Stamp>,
    last_event: Option<Stamp>,
    hold: Option<H>,
}

impl<E, H> StampMerge<E, H> {
    /// An empty merge whose last processed event was at `last_event` (a map loaded from a file).
    pub(crate) fn new(last_event: Option<Stamp>) -> Self {
        StampMerge {
            odometry: StampQueue::default(),
            events: StampQueue::default(),
            newest_odometry: None,
            last_odometry: None,
            last_event,
            hold: None,
        }
    }

    /// Buffers one odometry sample, counted `received`.
    pub(crate) fn push_odometry(&mut self, o: Odometry, counts: &mut InputCounts) {
        counts.received += 1;
        self.newest_odometry = self.newest_odometry.max(Some(o.stamp));
        self.odometry.push(o.stamp, o);
    }

    /// The next odometry sample, not yet taken (when an event's turn has come, the first after it).
    pub(crate) fn front_odometry(&self) -> Option<&Odometry> {
        self.odometry.front().map(|(_, o)| o)
    }

    /// Buffers one event, counted `received`.
    pub(crate) fn push_event(&mut self, stamp: Stamp, e: E, counts: &mut InputCounts) {
        counts.received += 1;
        self.events.push(stamp, e);
    }

    /// Whose turn it is; `force`: do not wait for input to come.
    pub(crate) fn turn(&self, force: bool) -> Turn {
        if self.hold.is_some() {
            return Turn::Wait;
        }
        match (self.odometry.front_stamp(), self.events.front_stamp()) {
            (Some(o), Some(t)) if o <= t => Turn::Odometry,
            (Some(_), Some(_)) => Turn::Event,
            (Some(o), None) if force || self.last_event >= Some(o) => Turn::Odometry,
            (None, Some(t)) if force || self.newest_odometry >= Some(t) => Turn::Event,
            _ => Turn::Wait,
        }
    }

    /// Hands the oldest odometry sample to `integrate`, counting it `processed`, `late` (after a later
    /// event) and `rejected` (as `integrate` says).
    pub(crate) fn integrate_odometry(
        &mut self,
        counts: &mut InputCounts,
        integrate: impl FnOnce(&Odometry) -> OdomStep,
    ) {
        let Some((s, o)) = self.odometry.pop() else { return };
        counts.processed += 1;
        if self.last_event >= Some(s) {
            counts.late += 1;
        }
        if let OdomStep::Rejected(_) = integrate(&o) {
            counts.rejected += 1;
        }
        self.last_odometry = self.last_odometry.max(Some(s));
    }

    /// The oldest event, left in place.
    pub(crate) fn front_event(&self) -> Option<(Stamp, &E)> {
        self.events.front()
    }

    /// Takes the oldest event, counting it `processed` and `late` (after later odometry).
    pub(crate) fn pop_event(&mut self, counts: &mut InputCounts) -> Option<(Stamp, E)> {
        let (s, e) = self.events.pop()?;
        counts.processed += 1;
        if self.last_odometry > Some(s) {
            counts.late += 1;
        }
        self.last_event = self.last_event.max(Some(s));
        Some((s, e))
    }

    /// The stamp of the newest event processed.
    pub(crate) fn last_event(&self) -> Option<Stamp> {
        self.last_event
    }

    /// `true` when a buffered event has exactly `stamp`.
    pub(crate) fn has_event(&self, stamp: Stamp) -> bool {
        self.events.contains(stamp)
    }

    /// Buffered events with a stamp in `(last processed, last]`.
    pub(crate) fn events_up_to(&self, last: Stamp) -> usize {
        self.events.count_in(self.last_event, last)
    }

    /// Buffered odometry samples and events.
    pub(crate) fn pending(&self) -> (usize, usize) {
        (self.odometry.len(), self.events.len())
    }

    /// Stops everything until [`StampMerge::release`] (replaces a hold in force).
    pub(crate) fn hold(&mut self, why: H) {
        self.hold = Some(why);
    }

    /// The hold in force.
    pub(crate) fn held(&self) -> Option<&H> {
        self.hold.as_ref()
    }

    /// Ends the hold; returns it.
    pub(crate) fn release(&mut self) -> Option<H> {
        self.hold.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorts_by_stamp_keeping_arrival_order_of_ties() {
        let mut q = StampQueue::default();
        for (s, v) in [(3, 'a'), (1, 'b'), (3, 'c'), (2, 'd'), (1, 'e')] {
            q.push(Stamp(s), v);
        }
        assert_eq!(q.take(Stamp(2)), Some('d'));
        let order: Vec<char> = std::iter::from_fn(|| q.pop().map(|(_, v)| v)).collect();
        assert_eq!(order, ['b', 'e', 'a', 'c']);
    }
    fn odo(t: i64) -> Odometry {
        Odometry::new(Stamp(t), 0.1, 0.0)
    }

    /// Pops everything whose turn has come (`force` as a stage's flush), naming each input `o<stamp>` or
    /// `e<stamp>`.
    fn drain(m: &mut StampMerge<char, &'static str>, force: bool, c: &mut [InputCounts; 2]) -> Vec<String> {
        let mut order = Vec::new();
        loop {
            match m.turn(force) {
                Turn::Odometry => m.integrate_odometry(&mut c[0], |o| {
                    order.push(format!("o{}", o.stamp.0));
                    OdomStep::First
                }),
                Turn::Event => {
                    let (s, _) = m.pop_event(&mut c[1]).unwrap();
                    order.push(format!("e{}", s.0));
                }
                Turn::Wait => return order,
            }
        }
    }

    #[test]
    fn odometry_goes_first_on_a_tie_and_an_event_waits_for_the_odometry_after_it() {
        let (mut m, mut c) = (StampMerge::new(None), [InputCounts::default(); 2]);
        m.push_event(Stamp(10), 'a', &mut c[1]);
        m.push_odometry(odo(5), &mut c[0]);
        assert_eq!(drain(&mut m, false, &mut c), ["o5"], "the event at 10 waits: odometry up to 10 may come");
        m.push_odometry(odo(10), &mut c[0]);
        m.push_odometry(odo(15), &mut c[0]);
        assert_eq!(drain(&mut m, false, &mut c), ["o10", "e10"], "a tie: the odometry first");
        assert_eq!(m.pending(), (1, 0), "odometry after the last event waits for the next event");
        m.push_event(Stamp(20), 'b', &mut c[1]);
        assert_eq!(drain(&mut m, false, &mut c), ["o15"], "the event at 20 waits for odometry ≥ 20");
        assert_eq!(drain(&mut m, true, &mut c), ["e20"], "force: no waiting");
        assert_eq!((c[0].processed, c[1].processed, c[0].late, c[1].late), (3, 2, 0, 0));
        assert_eq!(m.last_event(), Some(Stamp(20)));
    }

    #[test]
    fn input_that_comes_after_later_input_was_processed_is_processed_at_once_and_counted_late() {
        let (mut m, mut c) = (StampMerge::new(None), [InputCounts::default(); 2]);
        m.push_odometry(odo(10), &mut c[0]);
        m.push_event(Stamp(10), 'a', &mut c[1]);
        assert_eq!(drain(&mut m, false, &mut c), ["o10", "e10"]);
        m.push_odometry(odo(7), &mut c[0]);
        assert_eq!(drain(&mut m, false, &mut c), ["o7"], "older than the last event: its turn has come");
        m.push_event(Stamp(3), 'b', &mut c[1]);
        assert_eq!(drain(&mut m, false, &mut c), ["e3"]);
        assert_eq!((c[0].late, c[1].late), (1, 1));
        assert_eq!(m.last_event(), Some(Stamp(10)), "the newest, not the last");
    }

    #[test]
    fn a_hold_stops_everything_even_forced_until_it_is_released() {
        let (mut m, mut c) = (StampMerge::new(Some(Stamp(4))), [InputCounts::default(); 2]);
        m.hold("replay");
        m.push_odometry(odo(2), &mut c[0]);
        m.push_event(Stamp(8), 'x', &mut c[1]);
        m.push_event(Stamp(6), 'y', &mut c[1]);
        assert_eq!(drain(&mut m, true, &mut c), Vec::<String>::new());
        assert_eq!(m.held(), Some(&"replay"));
        assert_eq!((m.events_up_to(Stamp(7)), m.events_up_to(Stamp(8))), (1, 2), "after the last event 4");
        assert!(m.has_event(Stamp(6)) && !m.has_event(Stamp(7)));
        assert_eq!(m.front_event(), Some((Stamp(6), &'y')), "in stamp order");
        assert_eq!(m.release(), Some("replay"));
        assert_eq!(drain(&mut m, false, &mut c), ["o2"], "odometry before the last event (4) goes");
        assert_eq!(drain(&mut m, true, &mut c), ["e6", "e8"]);
        assert_eq!(m.release(), None);
    }

    #[test]
    fn rejected_odometry_is_counted() {
        let (mut m, mut c) = (StampMerge::<char, ()>::new(None), InputCounts::default());
        m.push_odometry(odo(1), &mut c);
        assert_eq!(m.turn(true), Turn::Odometry);
        m.integrate_odometry(&mut c, |_| {
            OdomStep::Rejected(cogmap_core::OdometryRejection::TooFast { v: 9.0, omega: 0.0 })
        });
        assert_eq!((c.received, c.processed, c.rejected), (1, 1, 1));
        assert_eq!(m.turn(true), Turn::Wait);
    }
}
