//! Sequence-number bookkeeping: gaps (lost samples) and backward jumps (restarts, reordering).

use std::fmt;

/// What one observed sequence number meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqEvent {
    /// The first sample seen.
    First,
    /// The expected next number.
    InOrder,
    /// `missing` numbers were skipped: samples lost upstream or in a full queue.
    Gap {
        /// How many numbers were skipped.
        missing: u64,
    },
    /// Not larger than the previous number: a duplicate, a reordered sample or a restarted
    /// publisher. Tracking resynchronises on it.
    Backwards,
}

/// Counts gaps and backward jumps in a stream of sequence numbers (`seq` +1 per sample).
///
/// Plain counters, no allocation; `observe` is meant for the per-sample path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqTracker {
    next: Option<u64>,
    /// Numbers observed.
    pub observed: u64,
    /// Gaps seen (each a run of one or more missing numbers).
    pub gaps: u64,
    /// Missing numbers in all gaps together: the samples lost.
    pub lost: u64,
    /// Backward (or repeated) numbers seen.
    pub backwards: u64,
}

impl SeqTracker {
    /// A tracker that has seen nothing.
    pub const fn new() -> Self {
        Self {
            next: None,
            observed: 0,
            gaps: 0,
            lost: 0,
            backwards: 0,
        }
    }

    /// Accounts for `seq`.
    #[inline]
    pub fn observe(&mut self, seq: u64) -> SeqEvent {
        self.observed += 1;
        let event = match self.next {
            None => SeqEvent::First,
            Some(next) if seq == next => SeqEvent::InOrder,
            Some(next) if seq > next => {
                let missing = seq - next;
                self.gaps += 1;
                self.lost = self.lost.saturating_add(missing);
                SeqEvent::Gap { missing }
            }
            Some(_) => {
                self.backwards += 1;
                SeqEvent::Backwards
            }
        };
        self.next = Some(seq.wrapping_add(1));
        event
    }

    /// The sequence number expected next (`None` before the first).
    pub fn expected(&self) -> Option<u64> {
        self.next
    }
}

impl fmt::Display for SeqTracker {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} lost in {} gap(s), {} backward jump(s)",
            self.lost, self.gaps, self.backwards
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_gaps_and_backward_jumps() {
        let mut t = SeqTracker::new();
        let events: Vec<_> = [5, 6, 9, 10, 10, 0, 1, u64::MAX, 0]
            .into_iter()
            .map(|s| t.observe(s))
            .collect();
        assert_eq!(
            events,
            [
                SeqEvent::First,
                SeqEvent::InOrder,
                SeqEvent::Gap { missing: 2 },
                SeqEvent::InOrder,
                SeqEvent::Backwards,
                SeqEvent::Backwards,
                SeqEvent::InOrder,
                SeqEvent::Gap {
                    missing: u64::MAX - 2
                },
                SeqEvent::InOrder, // wraps without panicking
            ]
        );
        assert_eq!((t.observed, t.gaps, t.backwards), (9, 2, 2));
        assert_eq!(t.lost, u64::MAX);
        assert_eq!(
            t.to_string(),
            format!("{} lost in 2 gap(s), 2 backward jump(s)", u64::MAX)
        );
    }
}
