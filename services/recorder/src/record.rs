//! The recording loop: wait, drain the subscriber completely, write one CSV row per sample.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use wec_transport::{
    Shutdown, Topic, TopicSubscriber, TransportError, WaitOutcome, Waiter, duration_ns,
    monotonic_ns,
};

use wec_formats::{CsvRecord, CsvWriter};
use wec_messages::SeqTracker;

/// Size of the output buffer: about 10 000 rows, so the recorder makes one `write` system call
/// every second at 10 kHz.
pub const OUTPUT_BUFFER_BYTES: usize = 1 << 20;

/// How often the recorder logs its progress.
pub const PROGRESS_INTERVAL: Duration = Duration::from_secs(10);

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The output file could not be created.
    #[error("{}: cannot create the output file: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// Writing or flushing the output failed (disk full, closed pipe, ...).
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// Subscribing, waiting or receiving failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// What a recording did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordSummary {
    /// Rows written (one per sample received).
    pub rows: u64,
    /// Sequence gaps and backward jumps seen.
    pub seq: SeqTracker,
    /// Wall time from the start of recording to the end.
    pub elapsed: Duration,
}

/// Creates (or truncates) the output file, buffered with [`OUTPUT_BUFFER_BYTES`].
pub fn create_output(path: &Path) -> Result<BufWriter<File>, RecordError> {
    let file = File::create(path).map_err(|source| RecordError::Create {
        path: path.to_owned(),
        source,
    })?;
    Ok(BufWriter::with_capacity(OUTPUT_BUFFER_BYTES, file))
}

/// Records `subscriber` into `out` (header first) until `duration` has passed (if given) or
/// `shutdown` is requested, then drains what is still queued, flushes and returns.
///
/// Each wake-up of `waiter` drains the subscriber completely, so nothing is lost as long as
/// the recorder keeps up on average and never falls more than the subscriber queue (4096
/// samples, 0.4 s at 10 kHz) behind. Losses upstream or in the queue show as sequence gaps in
/// the summary. `path` names the output in error messages. The rows are written by
/// `wec-formats`' [`CsvWriter`]; the per-sample path formats into its buffer and does not
/// allocate, lock or log; progress is logged every
/// [`PROGRESS_INTERVAL`].
pub fn record<T, W>(
    subscriber: &TopicSubscriber<T>,
    waiter: &mut Waiter,
    out: &mut W,
    path: &Path,
    duration: Option<Duration>,
    shutdown: &Shutdown,
) -> Result<RecordSummary, RecordError>
where
    T: Topic + CsvRecord,
    W: Write,
{
    let write_error = |source| RecordError::Write {
        path: path.to_owned(),
        source,
    };
    let mut csv = CsvWriter::for_record::<T>(out).map_err(write_error)?;

    let subs = [subscriber];
    let start_ns = monotonic_ns();
    let stop_ns = duration.map(|d| start_ns.saturating_add(duration_ns(d)));
    let mut next_progress_ns = start_ns + duration_ns(PROGRESS_INTERVAL);
    let mut rows = 0u64;
    let mut seq = SeqTracker::new();

    let mut drain = |rows: &mut u64, seq: &mut SeqTracker| -> Result<(), RecordError> {
        while let Some(sample) = subscriber.try_recv()? {
            if let Some(n) = sample.seq() {
                seq.observe(n);
            }
            csv.write(&sample).map_err(write_error)?;
            *rows += 1;
        }
        Ok(())
    };

    loop {
        let outcome = waiter.wait(&subs, shutdown)?;
        drain(&mut rows, &mut seq)?;
        let now = monotonic_ns();
        if outcome == WaitOutcome::Shutdown || stop_ns.is_some_and(|stop| now >= stop) {
            break;
        }
        if now >= next_progress_ns {
            next_progress_ns = now + duration_ns(PROGRESS_INTERVAL);
            tracing::info!(
                service = subscriber.service_name(),
                rows,
                lost = seq.lost,
                gaps = seq.gaps,
                late = seq.late,
                duplicates = seq.duplicates,
                restarts = seq.restarts,
                "recording"
            );
        }
    }
    // Whatever arrived between the last wake-up and the stop decision.
    drain(&mut rows, &mut seq)?;
    csv.flush().map_err(write_error)?;
    Ok(RecordSummary {
        rows,
        seq,
        elapsed: Duration::from_nanos(monotonic_ns() - start_ns),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_messages::{SENSOR_Z_VALID, SensorSample, sensors_service};
    use wec_transport::{TopicPublisher, WaitConfig, open_node, remove_prefix_files};

    /// Removes the test's iceoryx2 files when dropped, also when the test panics.
    struct RemovePrefixFiles(String);

    impl Drop for RemovePrefixFiles {
        fn drop(&mut self) {
            let _ = remove_prefix_files(&self.0);
        }
    }

    /// In-process: one publisher, one subscriber on a private prefix; the samples are queued
    /// before recording starts, and the recording must contain all of them and report the gap.
    #[test]
    fn records_every_queued_sample_and_reports_gaps() {
        let prefix = format!("wecrec{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "record_test").unwrap();
        let service = sensors_service(3);
        let subscriber = TopicSubscriber::<SensorSample>::open(&node, &service).unwrap();
        let publisher = TopicPublisher::<SensorSample>::open(&node, &service).unwrap();
        let seqs: Vec<u64> = (0..100).chain(105..1000).collect();
        for &seq in &seqs {
            publisher
                .send_with(|s| {
                    s.seq = seq;
                    s.sample_time_ns = seq * 1_000_000;
                    s.z_m = seq as f64 * 0.1;
                    s.flags = SENSOR_Z_VALID;
                })
                .unwrap();
        }
        let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
        let mut out = Vec::new();
        let summary = record(
            &subscriber,
            &mut waiter,
            &mut out,
            Path::new("mem.csv"),
            Some(Duration::from_millis(150)),
            &Shutdown::new(),
        )
        .unwrap();
        assert_eq!(summary.rows, seqs.len() as u64);
        assert_eq!((summary.seq.gaps, summary.seq.lost), (1, 5));
        let text = String::from_utf8(out).unwrap();
        let rows = wec_formats::parse_sensors_csv(&text, "mem.csv").unwrap();
        assert_eq!(rows.iter().map(|r| r.seq).collect::<Vec<_>>(), seqs);
        assert_eq!(rows[10].sample_time_ns, 10_000_000);
        assert_eq!(rows[10].z_m, 10.0 * 0.1);
    }
}
