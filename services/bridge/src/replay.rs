//! `wec-bridge csv`: replaying a sensors CSV onto `wec/{id}/sensors`.

use std::io::Read;
use std::time::Duration;

use wec_formats::{CsvError, SensorRow, SensorsCsvReader};
use wec_messages::SensorSample;
use wec_transport::{
    Shutdown, TopicPublisher, duration_ns, monotonic_ns, sleep_until_monotonic_ns,
};

use crate::{BridgeError, publish_measurement};

/// How fast a replay publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Pace {
    /// At the file's time stamps: row k is published `t_s[k] - t_s[first]` after the first row
    /// (absolute deadlines, so the replay does not drift).
    File,
    /// As fast as the subscribers can take it: bursts of 64 samples (`MAX_PACE_BURST`) at an
    /// average of --max-rate samples/s.
    Max,
}

/// Samples published back to back in [`Pace::Max`] before the replay sleeps until the
/// burst's deadline. Small against the subscribers' 4096-sample queues, so a subscriber that
/// keeps up with the average rate loses nothing.
pub const MAX_PACE_BURST: u64 = 64;

/// Malformed rows logged one by one; further ones are only counted.
pub const MALFORMED_LOGGED: usize = 10;

/// How often a replay logs its progress.
pub const PROGRESS_INTERVAL: Duration = Duration::from_secs(10);

/// Settings of a replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayConfig {
    /// WEC id written into every sample.
    pub wec_id: u32,
    /// Pacing.
    pub pace: Pace,
    /// Average rate of [`Pace::Max`], samples/s (> 0).
    pub max_rate_hz: f64,
}

/// What a replay did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplaySummary {
    /// Data rows read, malformed ones included.
    pub rows: u64,
    /// Samples published.
    pub published: u64,
    /// Malformed rows skipped (not published).
    pub malformed: u64,
    /// Line numbers of the first [`MALFORMED_LOGGED`] malformed rows.
    pub malformed_lines: Vec<usize>,
    /// Rows whose time stamp is earlier than the previous row's (published at once).
    pub time_backwards: u64,
    /// Samples published with `z_m` non-finite (flag `SENSOR_Z_VALID` cleared).
    pub z_invalid: u64,
    /// Samples published with `f_em_n` non-finite (flag `SENSOR_F_EM_VALID` cleared).
    pub f_em_invalid: u64,
    /// From the first sample published to the last.
    pub elapsed: Duration,
    /// True if the replay was stopped by shutdown before the end of the file.
    pub interrupted: bool,
}

/// Sleeps until `deadline_ns` (`CLOCK_MONOTONIC`) in slices of at most 100 ms; false if
/// shutdown was requested meanwhile.
pub fn sleep_until_or_shutdown(deadline_ns: u64, shutdown: &Shutdown) -> bool {
    const SLICE_NS: u64 = 100_000_000;
    loop {
        if shutdown.requested() {
            return false;
        }
        let now = monotonic_ns();
        if now >= deadline_ns {
            return true;
        }
        sleep_until_monotonic_ns(deadline_ns.min(now + SLICE_NS));
    }
}

/// Result of [`wait_for_subscribers`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubscriberWait {
    /// At least the requested number is connected (the number found).
    Ready(usize),
    /// The timeout passed with this many connected.
    TimedOut(usize),
    /// Shutdown was requested.
    Shutdown,
}

/// Waits until `publisher`'s topic has at least `min` subscribers, polling every 10 ms, for at
/// most `timeout`.
pub fn wait_for_subscribers(
    publisher: &TopicPublisher<SensorSample>,
    min: usize,
    timeout: Duration,
    shutdown: &Shutdown,
) -> SubscriberWait {
    let deadline_ns = monotonic_ns().saturating_add(duration_ns(timeout));
    loop {
        let n = publisher.subscriber_count();
        if n >= min {
            return SubscriberWait::Ready(n);
        }
        if shutdown.requested() {
            return SubscriberWait::Shutdown;
        }
        let now = monotonic_ns();
        if now >= deadline_ns {
            return SubscriberWait::TimedOut(n);
        }
        sleep_until_monotonic_ns(deadline_ns.min(now + 10_000_000));
    }
}

/// Publishes the rows of `rows` on `publisher`, paced per `config`, until the end of the file
/// or shutdown.
///
/// Each sample gets `seq` and `sample_time_ns` from its row, `wec_id` from the config,
/// `send_time_ns` = `CLOCK_MONOTONIC` right before the send, and the validity flags from the
/// finiteness of its values ([`validity_flags`](crate::validity_flags)). Malformed rows are
/// never published: each is counted and the first [`MALFORMED_LOGGED`] are logged with their
/// line. An I/O error ends the replay with an error. The per-row path does not allocate
/// (except for the first malformed rows' messages).
pub fn replay<R: Read>(
    rows: &mut SensorsCsvReader<R>,
    publisher: &TopicPublisher<SensorSample>,
    config: &ReplayConfig,
    shutdown: &Shutdown,
) -> Result<ReplaySummary, BridgeError> {
    let mut summary = ReplaySummary {
        malformed_lines: Vec::with_capacity(MALFORMED_LOGGED),
        ..Default::default()
    };
    let max_period_ns = 1e9 / config.max_rate_hz;
    // (monotonic time of the first send, sample time of the first row)
    let mut origin: Option<(u64, u64)> = None;
    let mut previous_time_ns = 0u64;
    let mut next_progress_ns = 0u64;

    while let Some(item) = rows.next_row() {
        summary.rows += 1;
        let row = match item {
            Ok(row) => row,
            Err(e) if e.is_row_error() => {
                skip_malformed(&mut summary, &e);
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let (start_ns, first_time_ns) =
            *origin.get_or_insert_with(|| (monotonic_ns(), row.sample_time_ns));
        if summary.published == 0 {
            next_progress_ns = start_ns + duration_ns(PROGRESS_INTERVAL);
        } else if row.sample_time_ns < previous_time_ns {
            summary.time_backwards += 1;
        }
        previous_time_ns = row.sample_time_ns;

        let deadline_ns = match config.pace {
            Pace::File => start_ns + row.sample_time_ns.saturating_sub(first_time_ns),
            Pace::Max if summary.published.is_multiple_of(MAX_PACE_BURST) => {
                start_ns + (summary.published as f64 * max_period_ns) as u64
            }
            Pace::Max => 0,
        };
        if !sleep_until_or_shutdown(deadline_ns, shutdown) {
            summary.interrupted = true;
            break;
        }
        publish(publisher, config.wec_id, &row, &mut summary)?;

        let now = monotonic_ns();
        if now >= next_progress_ns {
            next_progress_ns = now + duration_ns(PROGRESS_INTERVAL);
            tracing::info!(
                published = summary.published,
                malformed = summary.malformed,
                line = row.line,
                "replaying"
            );
        }
    }
    if let Some((start_ns, _)) = origin {
        summary.elapsed = Duration::from_nanos(monotonic_ns().saturating_sub(start_ns));
    }
    Ok(summary)
}

#[inline]
fn publish(
    publisher: &TopicPublisher<SensorSample>,
    wec_id: u32,
    row: &SensorRow,
    summary: &mut ReplaySummary,
) -> Result<(), BridgeError> {
    summary.z_invalid += u64::from(!row.z_m.is_finite());
    summary.f_em_invalid += u64::from(!row.f_em_n.is_finite());
    publish_measurement(
        publisher,
        wec_id,
        row.seq,
        row.sample_time_ns,
        row.z_m,
        row.f_em_n,
    )?;
    summary.published += 1;
    Ok(())
}

#[cold]
fn skip_malformed(summary: &mut ReplaySummary, e: &CsvError) {
    summary.malformed += 1;
    if summary.malformed_lines.len() < MALFORMED_LOGGED {
        if let Some(line) = e.line() {
            summary.malformed_lines.push(line);
        }
        tracing::warn!("skipping malformed row, not published: {e}");
        if summary.malformed_lines.len() == MALFORMED_LOGGED {
            tracing::warn!(
                "{MALFORMED_LOGGED} malformed rows logged; further ones are only counted"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_messages::{SENSOR_F_EM_VALID, SENSOR_Z_VALID, sensors_service};
    use wec_transport::{TopicSubscriber, open_node};

    use crate::test_support::RemovePrefixFiles;

    #[test]
    fn sleep_returns_false_on_shutdown_and_true_past_deadline() {
        let shutdown = Shutdown::new();
        assert!(sleep_until_or_shutdown(monotonic_ns(), &shutdown));
        shutdown.request();
        assert!(!sleep_until_or_shutdown(
            monotonic_ns() + 10_000_000_000,
            &shutdown
        ));
    }

    /// In-process: replays a small file with malformed rows at file pace and checks what a
    /// subscriber receives, the pacing and the subscriber count.
    #[test]
    fn replays_valid_rows_only_and_keeps_the_file_timing() {
        let prefix = format!("wecbrg{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "replay_test").unwrap();
        let service = sensors_service(4);
        let shutdown = Shutdown::new();
        let publisher = TopicPublisher::<SensorSample>::open(&node, &service).unwrap();
        assert_eq!(
            wait_for_subscribers(&publisher, 1, Duration::from_millis(30), &shutdown),
            SubscriberWait::TimedOut(0)
        );
        let subscriber = TopicSubscriber::<SensorSample>::open(&node, &service).unwrap();
        assert_eq!(
            wait_for_subscribers(&publisher, 1, Duration::from_secs(1), &shutdown),
            SubscriberWait::Ready(1)
        );
        // the subscriber connects to the new publisher (maps its data segment)
        assert!(!subscriber.has_samples().unwrap());
        let text = "t_s,z_m,f_em_n,seq\n0.5,1,2,10\n0.51,oops,2,11\n0.52,NaN,3,12\n0.53,4,inf,13\n0.54,5,6\n0.55,7,8,15\n";
        let mut rows = SensorsCsvReader::from_reader(text.as_bytes(), "t.csv").unwrap();
        let config = ReplayConfig {
            wec_id: 4,
            pace: Pace::File,
            max_rate_hz: 1e4,
        };
        let summary = replay(&mut rows, &publisher, &config, &shutdown).unwrap();
        assert_eq!(
            (summary.rows, summary.published, summary.malformed),
            (6, 4, 2)
        );
        assert_eq!(summary.malformed_lines, [3, 6]);
        assert_eq!((summary.z_invalid, summary.f_em_invalid), (1, 1));
        assert!(!summary.interrupted);
        // samples delivered before the publisher goes away stay readable
        drop(publisher);
        // 0.5 s to 0.55 s in the file: 50 ms of replay
        assert!(
            summary.elapsed >= Duration::from_millis(50),
            "{:?}",
            summary.elapsed
        );
        let mut got = Vec::new();
        while let Some(s) = subscriber.try_recv().unwrap() {
            got.push(s);
        }
        let seqs: Vec<u64> = got.iter().map(|s| s.seq).collect();
        assert_eq!(seqs, [10, 12, 13, 15]);
        assert_eq!(got[0].sample_time_ns, 500_000_000);
        assert_eq!(got[0].flags, SENSOR_Z_VALID | SENSOR_F_EM_VALID);
        assert_eq!(got[1].flags, SENSOR_F_EM_VALID);
        assert_eq!(got[2].flags, SENSOR_Z_VALID);
        assert!(got.iter().all(|s| s.wec_id == 4 && s.send_time_ns > 0));
        let spacing = got[3].send_time_ns - got[0].send_time_ns;
        assert!(spacing >= 50_000_000, "{spacing} ns");
    }
}
