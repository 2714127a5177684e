//! `wec-bridge csv`: replaying a sensors CSV onto `wec/{id}/sensors` ([`replay`]), or the
//! files of many WECs row by row as farm batches or on each WEC's topic ([`replay_wecs`]).

use std::io::Read;
use std::time::Duration;

use wec_formats::{CsvError, SensorRow, SensorsCsvReader};
use wec_messages::SensorSample;
use wec_transport::{
    Shutdown, TopicPublisher, duration_ns, monotonic_ns, sleep_until_monotonic_ns,
};

use crate::datagram::Datagram;
use crate::wecs::ManyWecs;
use crate::{BridgeError, publish_measurement, validity_flags};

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
    /// Rounds of a replay of many WECs ([`replay_wecs`]; 0 for one WEC): row k of every file
    /// that has one, published together and followed by one tick.
    pub rounds: u64,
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

/// Waits until `count` (the subscribers of a topic now: `|| publisher.subscriber_count()`) is
/// at least `min`, polling every 10 ms, for at most `timeout`.
pub fn wait_for_subscribers(
    count: impl Fn() -> usize,
    min: usize,
    timeout: Duration,
    shutdown: &Shutdown,
) -> SubscriberWait {
    let deadline_ns = monotonic_ns().saturating_add(duration_ns(timeout));
    loop {
        let n = count();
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

/// When a replay sends: the deadline of each sample (or round) per [`Pace`], the progress
/// log's clock and the replay's elapsed time, for [`replay`] and [`replay_wecs`] alike.
struct Pacer {
    pace: Pace,
    /// 1 s / `--max-rate`, ns.
    max_period_ns: f64,
    /// (monotonic time of the first send, sample time of the first row or round)
    origin: Option<(u64, u64)>,
    next_progress_ns: u64,
}

impl Pacer {
    fn new(pace: Pace, max_rate_hz: f64) -> Self {
        Self {
            pace,
            max_period_ns: 1e9 / max_rate_hz,
            origin: None,
            next_progress_ns: 0,
        }
    }

    /// The deadline of the `sent`-th send (0-based), whose sample time is `sample_time_ns`:
    /// at the file's pace, its time after the first's; at `max`, `sent / rate` at the start of
    /// each burst of [`MAX_PACE_BURST`], else at once.
    fn deadline_ns(&mut self, sample_time_ns: u64, sent: u64) -> u64 {
        let (start_ns, first_time_ns) = *self.origin.get_or_insert_with(|| {
            let now = monotonic_ns();
            self.next_progress_ns = now + duration_ns(PROGRESS_INTERVAL);
            (now, sample_time_ns)
        });
        match self.pace {
            Pace::File => start_ns + sample_time_ns.saturating_sub(first_time_ns),
            Pace::Max if sent.is_multiple_of(MAX_PACE_BURST) => {
                start_ns + (sent as f64 * self.max_period_ns) as u64
            }
            Pace::Max => 0,
        }
    }

    /// Whether the progress log is due (then it is due again [`PROGRESS_INTERVAL`] later).
    fn progress_due(&mut self) -> bool {
        let now = monotonic_ns();
        let due = now >= self.next_progress_ns;
        if due {
            self.next_progress_ns = now + duration_ns(PROGRESS_INTERVAL);
        }
        due
    }

    /// From the first send to now (zero if nothing was sent).
    fn elapsed(&self) -> Duration {
        self.origin.map_or(Duration::ZERO, |(start_ns, _)| {
            Duration::from_nanos(monotonic_ns().saturating_sub(start_ns))
        })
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
    let mut pacer = Pacer::new(config.pace, config.max_rate_hz);
    let mut previous_time_ns = 0u64;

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
        if summary.published > 0 && row.sample_time_ns < previous_time_ns {
            summary.time_backwards += 1;
        }
        previous_time_ns = row.sample_time_ns;

        let deadline_ns = pacer.deadline_ns(row.sample_time_ns, summary.published);
        if !sleep_until_or_shutdown(deadline_ns, shutdown) {
            summary.interrupted = true;
            break;
        }
        publish(publisher, config.wec_id, &row, &mut summary)?;

        if pacer.progress_due() {
            tracing::info!(
                published = summary.published,
                malformed = summary.malformed,
                line = row.line,
                "replaying"
            );
        }
    }
    summary.elapsed = pacer.elapsed();
    Ok(summary)
}

/// Publishes the files of many WECs (`files[i]` is WEC `sink.wecs().ids()[i]`), row by row:
/// round k takes row k of every file that still has rows and publishes them together
/// ([`ManyWecs`]: one farm batch, or each on its WEC's topic, then one tick), until every file
/// has ended or shutdown.
///
/// Each sample keeps its own row's `seq` and `sample_time_ns`. [`Pace::File`] sends round k
/// at the earliest time stamp among its rows (after the first round's earliest), [`Pace::Max`]
/// at an average of `max_rate_hz` rounds a second, in bursts of [`MAX_PACE_BURST`]. A
/// malformed row is skipped and counted as in [`replay`]: its WEC has no sample in that round,
/// and the other files stay aligned by row. Files of different lengths end at their own last
/// row. The per-round path allocates nothing.
pub fn replay_wecs<R: Read>(
    files: &mut [SensorsCsvReader<R>],
    sink: &mut ManyWecs<'_>,
    pace: Pace,
    max_rate_hz: f64,
    shutdown: &Shutdown,
) -> Result<ReplaySummary, BridgeError> {
    if files.len() != sink.wecs().len() {
        return Err(BridgeError::Setup(format!(
            "{} files for {} WECs",
            files.len(),
            sink.wecs().len()
        )));
    }
    let mut summary = ReplaySummary {
        malformed_lines: Vec::with_capacity(MALFORMED_LOGGED),
        ..Default::default()
    };
    let mut pacer = Pacer::new(pace, max_rate_hz);
    let n = files.len();
    let mut ended = vec![false; n];
    let mut round: Vec<Option<SensorRow>> = vec![None; n];
    let mut previous_time_ns = vec![None::<u64>; n];
    loop {
        // Row k of every file that has one.
        let mut any_row = false;
        let mut earliest_ns = u64::MAX;
        for (i, file) in files.iter_mut().enumerate() {
            round[i] = None;
            if ended[i] {
                continue;
            }
            let Some(item) = file.next_row() else {
                ended[i] = true;
                continue;
            };
            any_row = true;
            summary.rows += 1;
            match item {
                Ok(row) => {
                    if previous_time_ns[i].is_some_and(|t| row.sample_time_ns < t) {
                        summary.time_backwards += 1;
                    }
                    previous_time_ns[i] = Some(row.sample_time_ns);
                    earliest_ns = earliest_ns.min(row.sample_time_ns);
                    round[i] = Some(row);
                }
                Err(e) if e.is_row_error() => skip_malformed(&mut summary, &e),
                Err(e) => return Err(e.into()),
            }
        }
        if !any_row {
            break;
        }
        if earliest_ns == u64::MAX {
            continue; // every row of this round was malformed
        }
        let deadline_ns = pacer.deadline_ns(earliest_ns, summary.rounds);
        if !sleep_until_or_shutdown(deadline_ns, shutdown) {
            summary.interrupted = true;
            break;
        }
        for (i, row) in round.iter().enumerate() {
            let Some(row) = row else { continue };
            summary.z_invalid += u64::from(!row.z_m.is_finite());
            summary.f_em_invalid += u64::from(!row.f_em_n.is_finite());
            let d = Datagram {
                wec_id: sink.wecs().ids()[i],
                seq: row.seq,
                sample_time_ns: row.sample_time_ns,
                z_m: row.z_m,
                f_em_n: row.f_em_n,
            };
            sink.publish(i, &d, validity_flags(row.z_m, row.f_em_n))?;
            summary.published += 1;
        }
        sink.end_round()?;
        summary.rounds += 1;

        if pacer.progress_due() {
            tracing::info!(
                rounds = summary.rounds,
                published = summary.published,
                malformed = summary.malformed,
                "replaying"
            );
        }
    }
    summary.elapsed = pacer.elapsed();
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
    use wec_messages::{
        FARM_SENSORS_SERVICE, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SENSORS_TICK_SERVICE,
        sensors_service,
    };
    use wec_transport::{
        BatchPublisher, BatchSubscriber, TickNotifier, TopicSubscriber, Waitable, open_node,
    };

    use crate::WecsOutput;
    use crate::wecs::WecSet;

    use crate::test_support::{RemovePrefixFiles, recv_batches};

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
            wait_for_subscribers(
                || publisher.subscriber_count(),
                1,
                Duration::from_millis(30),
                &shutdown
            ),
            SubscriberWait::TimedOut(0)
        );
        let subscriber = TopicSubscriber::<SensorSample>::open(&node, &service).unwrap();
        assert_eq!(
            wait_for_subscribers(
                || publisher.subscriber_count(),
                1,
                Duration::from_secs(1),
                &shutdown
            ),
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

    /// In-process: three files of different lengths, one with a malformed row, replayed row by
    /// row as farm batches: round k holds row k of every file that has one, each sample with
    /// its own seq and time, and the tick follows each batch.
    #[test]
    fn the_files_of_many_wecs_go_out_row_by_row_as_farm_batches() {
        let prefix = format!("wecbrgfarm{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "replay_farm_test").unwrap();
        let sub = BatchSubscriber::<SensorSample>::open(
            &node,
            FARM_SENSORS_SERVICE,
            SENSORS_TICK_SERVICE,
        )
        .unwrap();
        let wecs = WecSet::parse("4,9,2").unwrap();
        let publisher =
            BatchPublisher::<SensorSample>::open(&node, FARM_SENSORS_SERVICE, wecs.len()).unwrap();
        let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
        let mut sink = ManyWecs::new(&wecs, WecsOutput::Farm(&publisher), &tick).unwrap();
        assert_eq!(sink.subscriber_count(), 1);
        let texts = [
            "t_s,z_m,f_em_n\n0.0,1,1\n0.001,1,1\n0.002,1,1\n",
            "t_s,z_m,f_em_n,seq\n0.0,2,2,70\n0.001,oops,2,71\n0.002,NaN,2,72\n0.003,2,2,73\n",
            "t_s,z_m,f_em_n\n0.0005,3,3\n",
        ];
        let mut files: Vec<_> = texts
            .iter()
            .map(|t| SensorsCsvReader::from_reader(t.as_bytes(), "t.csv").unwrap())
            .collect();
        let shutdown = Shutdown::new();
        let summary = replay_wecs(&mut files, &mut sink, Pace::File, 1e4, &shutdown).unwrap();
        assert_eq!(
            (
                summary.rows,
                summary.published,
                summary.malformed,
                summary.rounds
            ),
            (8, 7, 1, 4)
        );
        assert_eq!(summary.malformed_lines, [3]);
        assert_eq!((summary.z_invalid, sink.batches()), (1, 4));
        assert!(
            sub.drain_events().unwrap() >= 1,
            "the sensors tick was notified"
        );
        let batches = recv_batches(&sub);
        let ids: Vec<Vec<(u32, u64)>> = batches
            .iter()
            .map(|b| b.iter().map(|s| (s.wec_id, s.seq)).collect())
            .collect();
        assert_eq!(
            ids,
            [
                vec![(4, 0), (9, 70), (2, 0)],
                vec![(4, 1)], // WEC 9's row 2 is malformed; WEC 2's file has ended
                vec![(4, 2), (9, 72)],
                vec![(9, 73)],
            ]
        );
        assert_eq!(batches[0][2].sample_time_ns, 500_000);
        assert_eq!(batches[2][1].flags, SENSOR_F_EM_VALID);
        assert!(batches.iter().flatten().all(|s| s.send_time_ns > 0));
        // at the files' pace: 3 ms from the first round to the last
        assert!(
            summary.elapsed >= Duration::from_millis(3),
            "{:?}",
            summary.elapsed
        );
        // a file per WEC, or an error that says so
        let mut two: Vec<_> = texts[..2]
            .iter()
            .map(|t| SensorsCsvReader::from_reader(t.as_bytes(), "t.csv").unwrap())
            .collect();
        assert!(matches!(
            replay_wecs(&mut two, &mut sink, Pace::Max, 1e4, &shutdown),
            Err(BridgeError::Setup(_))
        ));
    }
}
