//! Sequence-number bookkeeping for a client of a topic: what was lost, what came late, what
//! came twice, where the publisher restarted.
//!
//! Every payload carries `seq`, +1 per sample of its WEC. A subscriber (the recorder, the
//! controller, the bridge for its datagrams, your own client) keeps one [`SeqTracker`] per
//! stream and calls [`SeqTracker::observe`] for every sample. It remembers which of the last
//! [`SeqTracker::WINDOW`] numbers below the highest it has seen, so that:
//!
//! - a number above the highest is in order, or a [`SeqEvent::Gap`] whose missing numbers count
//!   as `lost`;
//! - a number within the window that had not arrived is [`SeqEvent::Late`]: it was counted lost
//!   when the gap opened and is taken back out (`lost` - 1, `late` + 1), so a swapped pair is one
//!   late sample and nothing lost;
//! - a number within the window that had arrived is a [`SeqEvent::Duplicate`];
//! - a number further back, or a 0 after anything else, is a [`SeqEvent::Restart`]: the
//!   publisher started again; tracking resynchronises on it.
//!
//! Plain counters and one 64-bit mask: no allocation, O(1) per sample.

use core::fmt;

/// What one observed sequence number meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqEvent {
    /// The first sample seen.
    First,
    /// The expected next number.
    InOrder,
    /// `missing` numbers were skipped (they count as lost until they arrive late).
    Gap {
        /// How many numbers were skipped.
        missing: u64,
    },
    /// A number of an earlier gap, arriving after a higher one (reordering).
    Late,
    /// A number that had already arrived.
    Duplicate,
    /// Far below the highest, or 0 again: a restarted publisher. Tracking resynchronises.
    Restart,
}

/// Counts gaps, late and duplicate samples and restarts in a stream of sequence numbers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqTracker {
    /// Highest number seen since the start or the last restart.
    highest: Option<u64>,
    /// Lowest number seen since the start or the last restart (nothing below it is lost).
    first: u64,
    /// Bit i set: `highest - i` has been seen.
    seen: u64,
    /// Numbers observed.
    pub observed: u64,
    /// Gaps seen (each a run of one or more missing numbers).
    pub gaps: u64,
    /// Numbers skipped by the gaps that never arrived: the samples lost.
    pub lost: u64,
    /// Numbers that arrived after a higher one (and were new).
    pub late: u64,
    /// Numbers that had already arrived.
    pub duplicates: u64,
    /// Restarts of the publisher (a jump back beyond the window, or to 0).
    pub restarts: u64,
}

impl SeqTracker {
    /// How far below the highest number a late or duplicate sample is still told apart.
    pub const WINDOW: u64 = 64;

    /// A tracker that has seen nothing.
    pub const fn new() -> Self {
        Self {
            highest: None,
            first: 0,
            seen: 0,
            observed: 0,
            gaps: 0,
            lost: 0,
            late: 0,
            duplicates: 0,
            restarts: 0,
        }
    }

    fn resync(&mut self, seq: u64) {
        self.highest = Some(seq);
        self.first = seq;
        self.seen = 1;
    }

    /// Accounts for `seq`.
    #[inline]
    pub fn observe(&mut self, seq: u64) -> SeqEvent {
        self.observed += 1;
        let Some(highest) = self.highest else {
            self.resync(seq);
            return SeqEvent::First;
        };
        if seq > highest {
            let ahead = seq - highest;
            self.seen = if ahead >= Self::WINDOW {
                1
            } else {
                (self.seen << ahead) | 1
            };
            self.highest = Some(seq);
            if ahead == 1 {
                return SeqEvent::InOrder;
            }
            let missing = ahead - 1;
            self.gaps += 1;
            self.lost = self.lost.saturating_add(missing);
            return SeqEvent::Gap { missing };
        }
        let back = highest - seq;
        if back >= Self::WINDOW || seq < self.first || (seq == 0 && highest > 0) {
            self.restarts += 1;
            self.resync(seq);
            return SeqEvent::Restart;
        }
        let bit = 1u64 << back;
        if self.seen & bit != 0 {
            self.duplicates += 1;
            SeqEvent::Duplicate
        } else {
            self.seen |= bit;
            self.late += 1;
            self.lost = self.lost.saturating_sub(1);
            SeqEvent::Late
        }
    }

    /// The sequence number expected next (`None` before the first).
    pub fn expected(&self) -> Option<u64> {
        self.highest.map(|h| h.wrapping_add(1))
    }
}

impl fmt::Display for SeqTracker {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} lost in {} gap(s), {} late, {} duplicate(s), {} restart(s)",
            self.lost, self.gaps, self.late, self.duplicates, self.restarts
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(seqs: &[u64]) -> (SeqTracker, Vec<SeqEvent>) {
        let mut t = SeqTracker::new();
        let events = seqs.iter().map(|&s| t.observe(s)).collect();
        (t, events)
    }

    #[test]
    fn a_swapped_pair_is_one_late_sample_and_nothing_lost() {
        let (t, events) = track(&[5, 7, 6, 8]);
        assert_eq!(
            events,
            [
                SeqEvent::First,
                SeqEvent::Gap { missing: 1 },
                SeqEvent::Late,
                SeqEvent::InOrder
            ]
        );
        assert_eq!(
            (t.lost, t.late, t.gaps, t.duplicates, t.restarts),
            (0, 1, 1, 0, 0)
        );
    }

    #[test]
    fn a_duplicate_is_a_duplicate_not_a_jump() {
        let (t, events) = track(&[1, 2, 2, 3, 1]);
        assert_eq!(events[2], SeqEvent::Duplicate);
        assert_eq!(events[4], SeqEvent::Duplicate);
        assert_eq!((t.lost, t.duplicates, t.restarts), (0, 2, 0));
    }

    #[test]
    fn gaps_count_what_never_arrived() {
        let (t, _) = track(&[0, 1, 5, 3, 6]);
        assert_eq!((t.gaps, t.lost, t.late), (1, 2, 1), "2 and 4 lost, 3 late");
        assert_eq!(
            t.to_string(),
            "2 lost in 1 gap(s), 1 late, 0 duplicate(s), 0 restart(s)"
        );
    }

    #[test]
    fn a_restarted_publisher_resynchronises() {
        let (t, events) = track(&[100, 101, 102, 0, 1, 2]);
        assert_eq!(events[3], SeqEvent::Restart);
        assert_eq!(&events[4..], [SeqEvent::InOrder, SeqEvent::InOrder]);
        assert_eq!((t.lost, t.restarts), (0, 1));
        let (t, events) = track(&[1000, 1001, 500, 501]);
        assert_eq!(
            (events[2], events[3]),
            (SeqEvent::Restart, SeqEvent::InOrder)
        );
        assert_eq!(t.restarts, 1);
    }

    #[test]
    fn a_long_gap_and_the_extremes_do_not_overflow() {
        let (t, events) = track(&[5, 6, u64::MAX, 0, 1]);
        assert_eq!(
            events[2],
            SeqEvent::Gap {
                missing: u64::MAX - 7
            }
        );
        assert_eq!(events[3], SeqEvent::Restart);
        assert_eq!(t.lost, u64::MAX - 7);
        // After a jump beyond the window, numbers below the new highest within the window but
        // before the jump are late (they were counted lost).
        let (t, _) = track(&[0, 200, 150, 199]);
        assert_eq!((t.lost, t.late), (197, 2));
    }
}
