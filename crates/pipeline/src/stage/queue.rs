//! A buffer that hands its items out in stamp order (ties in arrival order).
use cogmap_core::Stamp;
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
}
