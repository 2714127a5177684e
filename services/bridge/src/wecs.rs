//! The set of WECs a bridge of many WECs serves (`wec-bridge udp --wec-ids`, `wec-bridge csv
//! --wec-file`), and its output ([`ManyWecs`]).
//!
//! Written as a list (`0,3,7`), a range (`0..100`: ids 0 to 99) or a count (`..100`, the same
//! as `0..100`, as the estimator's `--wec-ids` takes it). The set is checked once, at start:
//! not empty, no id twice, at most [`MAX_FARM_WECS`] ids. A range is checked before any id is
//! made, so `0..4000000000` is an error, not 16 GB of memory.

use std::fmt;

use wec_messages::SensorSample;
use wec_transport::{BatchPublisher, TickNotifier, TopicPublisher, monotonic_ns};

use crate::datagram::Datagram;
use crate::{BridgeError, publish_measurement};

pub use wec_process::cli::{MAX_WEC_IDS as MAX_FARM_WECS, WecIdsError as WecSetError};

/// A non-empty set of distinct WEC ids, with the index of each in the order given (list) or
/// ascending (range). [`index_of`](Self::index_of) allocates nothing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WecSet {
    /// The ids in the order given.
    ids: Vec<u32>,
    /// `(id, index)` sorted by id, for the lookup of a list.
    sorted: Vec<(u32, u32)>,
    /// `Some(first)` if the ids are `first, first + 1, ...` in this order.
    contiguous_from: Option<u32>,
}

impl WecSet {
    /// Parses a list (`0,3,7`), a range (`0..100`) or a count (`..100`), as every
    /// `--wec-ids` is ([`wec_process::cli::parse_wec_ids`]).
    pub fn parse(text: &str) -> Result<Self, WecSetError> {
        wec_process::cli::parse_wec_ids(text).map(Self::from_ids)
    }

    fn from_ids(ids: Vec<u32>) -> Self {
        let mut sorted: Vec<(u32, u32)> = ids.iter().zip(0u32..).map(|(&id, i)| (id, i)).collect();
        sorted.sort_unstable();
        let contiguous_from = ids.first().copied().filter(|&first| {
            ids.iter()
                .zip(0u32..)
                .all(|(&id, i)| u64::from(id) == u64::from(first) + u64::from(i))
        });
        Self {
            ids,
            sorted,
            contiguous_from,
        }
    }

    /// The ids, in the order given.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// How many WECs (at least 1, at most [`MAX_FARM_WECS`]).
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Always false: an empty set is refused by [`parse`](Self::parse).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The index of WEC `id` in [`ids`](Self::ids), `None` if the set does not hold it.
    #[inline]
    pub fn index_of(&self, id: u32) -> Option<usize> {
        if let Some(first) = self.contiguous_from {
            let i = id.checked_sub(first)? as usize;
            return (i < self.ids.len()).then_some(i);
        }
        self.sorted
            .binary_search_by_key(&id, |&(id, _)| id)
            .ok()
            .map(|k| self.sorted[k].1 as usize)
    }
}

impl std::str::FromStr for WecSet {
    type Err = WecSetError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// `0..100` for a contiguous set, else the list (the first 16 ids and a count of the rest).
impl fmt::Display for WecSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.contiguous_from {
            Some(first) if self.ids.len() > 1 => {
                write!(f, "{first}..{}", u64::from(first) + self.ids.len() as u64)
            }
            _ => {
                for (i, id) in self.ids.iter().take(16).enumerate() {
                    if i > 0 {
                        f.write_str(",")?;
                    }
                    write!(f, "{id}")?;
                }
                if self.ids.len() > 16 {
                    write!(f, ",... ({} WECs)", self.ids.len())?;
                }
                Ok(())
            }
        }
    }
}

/// Where a bridge of many WECs publishes ([`crate::run_udp_wecs`], [`crate::replay_wecs`]).
#[derive(Debug, Clone, Copy)]
pub enum WecsOutput<'a> {
    /// One farm batch per wake-up on `wec/farm/sensors` (`messages/README.md`, "Farm
    /// batches"); the publisher's [`max_len`](BatchPublisher::max_len) is the longest batch.
    Farm(&'a BatchPublisher<SensorSample>),
    /// Each sample on its WEC's own `wec/{id}/sensors`: `publishers[i]` is the topic of
    /// `wecs.ids()[i]`.
    Topics(&'a [TopicPublisher<SensorSample>]),
}

/// The output of a bridge of many WECs: each round's samples (a wake-up's datagrams, a row of
/// each replayed file) as one farm batch, or each on its WEC's topic, and one tick per round.
pub struct ManyWecs<'a> {
    wecs: &'a WecSet,
    output: WecsOutput<'a>,
    tick: &'a TickNotifier,
    /// The farm batch being filled (capacity: the publisher's `max_len`, never grown).
    batch: Vec<SensorSample>,
    /// Samples sent on topics since the last tick.
    unticked: bool,
    /// Farm batches sent.
    batches: u64,
}

impl<'a> ManyWecs<'a> {
    /// The output of `wecs` (with [`WecsOutput::Topics`], one publisher per WEC, in the set's
    /// order), notifying `tick` once per round.
    pub fn new(
        wecs: &'a WecSet,
        output: WecsOutput<'a>,
        tick: &'a TickNotifier,
    ) -> Result<Self, BridgeError> {
        let capacity = match output {
            WecsOutput::Farm(p) => p.max_len(),
            WecsOutput::Topics(p) if p.len() != wecs.len() => {
                return Err(BridgeError::Setup(format!(
                    "{} topic publishers for {} WECs",
                    p.len(),
                    wecs.len()
                )));
            }
            WecsOutput::Topics(_) => 0,
        };
        Ok(Self {
            wecs,
            output,
            tick,
            batch: Vec::with_capacity(capacity),
            unticked: false,
            batches: 0,
        })
    }

    /// The WECs served.
    pub fn wecs(&self) -> &WecSet {
        self.wecs
    }

    /// Farm batches sent so far.
    pub fn batches(&self) -> u64 {
        self.batches
    }

    /// The fewest subscribers of any of the outputs' topics (the farm batch's, or each WEC's).
    pub fn subscriber_count(&self) -> usize {
        match self.output {
            WecsOutput::Farm(p) => p.subscriber_count(),
            WecsOutput::Topics(p) => p.iter().map(|t| t.subscriber_count()).min().unwrap_or(0),
        }
    }

    fn send_batch(&mut self, publisher: &BatchPublisher<SensorSample>) -> Result<(), BridgeError> {
        let batch = &self.batch;
        let send_time_ns = monotonic_ns();
        publisher.send_with(batch.len(), |i| SensorSample {
            send_time_ns,
            ..batch[i]
        })?;
        self.batch.clear();
        self.batches += 1;
        self.tick.notify()?;
        Ok(())
    }

    /// Publishes (or queues into the round's batch) the measurement `d` of the WEC at `index`
    /// in [`wecs`](Self::wecs), with its validity `flags`; `Ok(true)`: the batch reached the
    /// publisher's `max_len` and was sent (with the tick) at once. Allocates nothing.
    #[inline]
    pub fn publish(&mut self, index: usize, d: &Datagram, flags: u32) -> Result<bool, BridgeError> {
        match self.output {
            WecsOutput::Farm(publisher) => {
                self.batch.push(SensorSample {
                    seq: d.seq,
                    sample_time_ns: d.sample_time_ns,
                    send_time_ns: 0,
                    z_m: d.z_m,
                    f_em_n: d.f_em_n,
                    wec_id: d.wec_id,
                    flags,
                });
                if self.batch.len() >= publisher.max_len() {
                    self.send_batch(publisher)?;
                    return Ok(true);
                }
                Ok(false)
            }
            WecsOutput::Topics(publishers) => {
                // `index` comes from the set's `index_of`, so it is within it; never panic on it.
                if let Some(publisher) = publishers.get(index) {
                    publish_measurement(
                        publisher,
                        d.wec_id,
                        d.seq,
                        d.sample_time_ns,
                        d.z_m,
                        d.f_em_n,
                    )?;
                    self.unticked = true;
                }
                Ok(false)
            }
        }
    }

    /// The end of a round: sends the batch (if any sample is queued) or, on topics, notifies
    /// the tick (if any sample went out since the last).
    pub fn end_round(&mut self) -> Result<(), BridgeError> {
        match self.output {
            WecsOutput::Farm(publisher) if !self.batch.is_empty() => self.send_batch(publisher),
            WecsOutput::Farm(_) => Ok(()),
            WecsOutput::Topics(_) => {
                if std::mem::take(&mut self.unticked) {
                    self.tick.notify()?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_ranges_and_counts() {
        let list = WecSet::parse("3, 7,0").unwrap();
        assert_eq!(list.ids(), [3, 7, 0]);
        assert_eq!(
            [0, 3, 7, 1, 8].map(|id| list.index_of(id)),
            [Some(2), Some(0), Some(1), None, None]
        );
        assert_eq!(list.to_string(), "3,7,0");
        let range = WecSet::parse("5..9").unwrap();
        assert_eq!(range.ids(), [5, 6, 7, 8]);
        assert_eq!(
            [4, 5, 8, 9].map(|id| range.index_of(id)),
            [None, Some(0), Some(3), None]
        );
        assert_eq!(range.to_string(), "5..9");
        assert_eq!(WecSet::parse("..3").unwrap().ids(), [0, 1, 2]);
        assert_eq!(WecSet::parse("0..100").unwrap().len(), 100);
        assert_eq!(WecSet::parse("9").unwrap().ids(), [9]);
        // a list that happens to be contiguous takes the fast lookup
        let c = WecSet::parse("4,5,6").unwrap();
        assert_eq!(
            (c.index_of(6), c.index_of(7), c.index_of(3)),
            (Some(2), None, None)
        );
        let top = WecSet::parse("4294967294,4294967295").unwrap();
        assert_eq!(top.index_of(u32::MAX), Some(1));
    }

    #[test]
    fn bad_sets_are_refused_by_the_shared_parser() {
        assert!(matches!(
            WecSet::parse("1,2,1"),
            Err(WecSetError::Duplicate { id: 1, .. })
        ));
        assert!(matches!(
            WecSet::parse("..10001"),
            Err(WecSetError::TooMany { .. })
        ));
    }
}
