//! Periodic work spread over a period.

use std::ops::Range;

/// A task done once per period for each of `n` items (a heartbeat, a summary line), the items'
/// turns spread evenly over the period: item i's falls (i + 1) / n of the way through it. No
/// allocation; the items are taken in order, those whose turn has come by each call.
///
/// What a real-time loop of many items does with it: a thousand heartbeats sent in one pass
/// once a second held that pass, and the sample behind it, up for milliseconds; one or two per
/// pass cost nothing anyone sees.
#[derive(Debug)]
pub struct Stagger {
    n: usize,
    period_ns: u64,
    /// Where the current period began.
    start_ns: u64,
    /// The first item not yet done in the current period.
    next: usize,
}

impl Stagger {
    /// `n` items, each once per `period_ns` (at least 1 ns), the first period from `start_ns`.
    pub fn new(n: usize, period_ns: u64, start_ns: u64) -> Self {
        Self {
            n,
            period_ns: period_ns.max(1),
            start_ns,
            next: 0,
        }
    }

    /// The items whose turn has come by `now` and that were not done yet, and whether a new
    /// period began with this call (every item of the last one done and the period over; a
    /// thread held off for more than a whole period starts the next one at `now`).
    pub fn due(&mut self, now: u64) -> (Range<usize>, bool) {
        let mut new_period = false;
        let end = self.start_ns.saturating_add(self.period_ns);
        if self.next >= self.n && now >= end {
            self.start_ns = if now - end >= self.period_ns {
                now
            } else {
                end
            };
            self.next = 0;
            new_period = true;
        }
        let elapsed = u128::from(now.saturating_sub(self.start_ns));
        let turns = (elapsed * self.n as u128 / u128::from(self.period_ns)).min(self.n as u128);
        let upto = (turns as usize).max(self.next);
        let due = self.next..upto;
        self.next = upto;
        (due, new_period)
    }
}

#[cfg(test)]
mod tests {
    use super::Stagger;

    #[test]
    fn each_item_gets_its_turn_once_per_period_spread_over_it() {
        let mut s = Stagger::new(4, 1000, 10_000);
        assert_eq!(s.due(10_000), (0..0, false));
        assert_eq!(
            s.due(10_260),
            (0..1, false),
            "item 0 a quarter of the way through"
        );
        assert_eq!(s.due(10_300), (1..1, false), "nothing twice");
        assert_eq!(
            s.due(11_000),
            (1..4, false),
            "every item by the period's end"
        );
        // The next period starts where the last ended, not at the call.
        assert_eq!(s.due(11_100), (0..0, true));
        assert_eq!(s.due(11_250), (0..1, false));
        assert_eq!(s.due(11_999), (1..3, false));
        assert_eq!(s.due(12_000), (3..4, false));
    }

    #[test]
    fn a_thread_held_off_for_periods_catches_up_once_and_starts_again() {
        let mut s = Stagger::new(3, 1000, 0);
        // Held off through the whole first period and more: its items all at once, once.
        assert_eq!(s.due(3_500), (0..3, false));
        assert_eq!(s.due(3_600), (0..0, true), "a new period from now");
        assert_eq!(s.due(3_934), (0..1, false));
        // No items, and a zero period: nothing is ever due and nothing panics.
        let mut none = Stagger::new(0, 0, 0);
        assert_eq!(none.due(u64::MAX).0, 0..0);
        assert_eq!(none.due(5).0, 0..0);
    }
}
