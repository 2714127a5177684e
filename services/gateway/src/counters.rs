//! What the gateway forwarded, dropped and rejected: process-wide atomic counters, shared by
//! the export and import threads, logged periodically and printed at exit.

use core::fmt;
use std::sync::atomic::{AtomicU64, Ordering};

use wec_messages::frame::FrameError;

/// Why an imported Zenoh sample was not published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// Shorter than a header, longer or shorter than its header says, or a payload length other
    /// than its type's size.
    WrongSize,
    /// Not a frame: bad magic or a frame version this build does not read.
    BadFrame,
    /// A type id no payload of this build has.
    UnknownType,
    /// A known type in another version than this build's.
    UnknownVersion,
    /// The key is not a service name of the contract (under the key prefix).
    BadKey,
    /// The key's WEC id is not one the deployment serves (`--wec-ids`).
    WecNotServed,
    /// The key's topic carries another payload type than the frame.
    KeyTypeMismatch,
    /// The payload's `wec_id` differs from the key's.
    KeyWecMismatch,
    /// More topics than `gateway.max_topics`.
    TooManyTopics,
}

impl Reject {
    /// Every reason, in counter order.
    pub const ALL: [Reject; 9] = [
        Reject::WrongSize,
        Reject::BadFrame,
        Reject::UnknownType,
        Reject::UnknownVersion,
        Reject::BadKey,
        Reject::WecNotServed,
        Reject::KeyTypeMismatch,
        Reject::KeyWecMismatch,
        Reject::TooManyTopics,
    ];

    /// The counter's name in logs and summaries.
    pub const fn name(self) -> &'static str {
        match self {
            Reject::WrongSize => "wrong_size",
            Reject::BadFrame => "bad_frame",
            Reject::UnknownType => "unknown_type",
            Reject::UnknownVersion => "unknown_version",
            Reject::BadKey => "bad_key",
            Reject::WecNotServed => "wec_not_served",
            Reject::KeyTypeMismatch => "key_type_mismatch",
            Reject::KeyWecMismatch => "key_wec_mismatch",
            Reject::TooManyTopics => "too_many_topics",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl From<FrameError> for Reject {
    fn from(e: FrameError) -> Self {
        match e {
            FrameError::TooShort { .. }
            | FrameError::LengthMismatch { .. }
            | FrameError::WrongSize { .. }
            | FrameError::BufferTooSmall { .. } => Reject::WrongSize,
            FrameError::BadMagic { .. } | FrameError::UnsupportedFrameVersion { .. } => {
                Reject::BadFrame
            }
            FrameError::UnknownType { .. } => Reject::UnknownType,
            FrameError::UnknownVersion { .. } => Reject::UnknownVersion,
            FrameError::TypeMismatch { .. } => Reject::KeyTypeMismatch,
        }
    }
}

/// The counters. All relaxed atomics: one add per sample, no lock.
#[derive(Debug, Default)]
pub struct Counters {
    /// iceoryx2 samples put on Zenoh.
    pub exported: AtomicU64,
    /// iceoryx2 samples the exporter never saw: seq gaps in what it read (the iceoryx2 queue
    /// overflowed before the gateway drained it).
    pub export_lost: AtomicU64,
    /// Samples Zenoh refused to put (the sample is dropped).
    pub export_dropped: AtomicU64,
    /// Iceoryx2 services exported.
    pub export_topics: AtomicU64,
    /// Zenoh samples published on the local iceoryx2 topic.
    pub imported: AtomicU64,
    /// Zenoh samples that passed every check but could not be published (the iceoryx2
    /// service could not be opened, or the send failed).
    pub import_dropped: AtomicU64,
    /// Local iceoryx2 topics opened by the importer.
    pub import_topics: AtomicU64,
    rejected: [AtomicU64; Reject::ALL.len()],
}

impl Counters {
    /// Counts one rejected sample.
    #[inline]
    pub fn reject(&self, why: Reject) {
        self.rejected[why.index()].fetch_add(1, Ordering::Relaxed);
    }

    /// Rejected samples for `why` so far.
    pub fn rejected(&self, why: Reject) -> u64 {
        self.rejected[why.index()].load(Ordering::Relaxed)
    }

    /// Adds one to `c`.
    #[inline]
    pub fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }

    /// A copy of every counter now.
    pub fn snapshot(&self) -> Snapshot {
        let l = |c: &AtomicU64| c.load(Ordering::Relaxed);
        Snapshot {
            exported: l(&self.exported),
            export_lost: l(&self.export_lost),
            export_dropped: l(&self.export_dropped),
            export_topics: l(&self.export_topics),
            imported: l(&self.imported),
            import_dropped: l(&self.import_dropped),
            import_topics: l(&self.import_topics),
            rejected: Reject::ALL.map(|r| self.rejected(r)),
        }
    }
}

/// The counters at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Snapshot {
    /// See [`Counters::exported`].
    pub exported: u64,
    /// See [`Counters::export_lost`].
    pub export_lost: u64,
    /// See [`Counters::export_dropped`].
    pub export_dropped: u64,
    /// See [`Counters::export_topics`].
    pub export_topics: u64,
    /// See [`Counters::imported`].
    pub imported: u64,
    /// See [`Counters::import_dropped`].
    pub import_dropped: u64,
    /// See [`Counters::import_topics`].
    pub import_topics: u64,
    /// Per [`Reject`], in [`Reject::ALL`] order.
    pub rejected: [u64; Reject::ALL.len()],
}

impl Snapshot {
    /// All rejected samples.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// Rejected samples for `why`.
    pub fn rejected(&self, why: Reject) -> u64 {
        self.rejected[why.index()]
    }

    /// Forwarded in both directions.
    pub fn forwarded(&self) -> u64 {
        self.exported + self.imported
    }

    /// Dropped in both directions (lost before export, refused by Zenoh, not publishable).
    pub fn dropped(&self) -> u64 {
        self.export_lost + self.export_dropped + self.import_dropped
    }
}

/// One line of `key=value` pairs: `forwarded=.. dropped=.. rejected=.. exported=.. ...
/// rejected_wrong_size=..`; what the periodic log and the final summary print.
impl fmt::Display for Snapshot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "forwarded={} dropped={} rejected={} exported={} export_lost={} export_dropped={} \
             export_topics={} imported={} import_dropped={} import_topics={}",
            self.forwarded(),
            self.dropped(),
            self.rejected_total(),
            self.exported,
            self.export_lost,
            self.export_dropped,
            self.export_topics,
            self.imported,
            self.import_dropped,
            self.import_topics,
        )?;
        for r in Reject::ALL {
            write!(f, " rejected_{}={}", r.name(), self.rejected(r))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshot_line_names_every_counter() {
        let c = Counters::default();
        Counters::add(&c.exported, 5);
        c.reject(Reject::WrongSize);
        c.reject(Reject::WrongSize);
        c.reject(Reject::WecNotServed);
        let s = c.snapshot();
        assert_eq!(s.rejected_total(), 3);
        let line = s.to_string();
        assert!(
            line.starts_with("forwarded=5 dropped=0 rejected=3 exported=5"),
            "{line}"
        );
        assert!(line.contains("rejected_wrong_size=2"), "{line}");
        assert!(line.contains("rejected_wec_not_served=1"), "{line}");
        assert!(line.contains("rejected_unknown_version=0"), "{line}");
    }

    #[test]
    fn frame_errors_map_to_reasons() {
        use wec_messages::frame::PayloadKind;
        assert_eq!(
            Reject::from(FrameError::TooShort { len: 1 }),
            Reject::WrongSize
        );
        assert_eq!(
            Reject::from(FrameError::UnknownVersion {
                kind: PayloadKind::Estimate,
                found: 2,
                known: 1
            }),
            Reject::UnknownVersion
        );
        assert_eq!(
            Reject::from(FrameError::BadMagic { found: 0 }),
            Reject::BadFrame
        );
    }
}
