//! # wec-record: CSV recordings of the WEC topics
//!
//! The `wec-record` binary subscribes to one topic of one WEC (`wec/{id}/sensors`,
//! `wec/{id}/truth` or `wec/{id}/estimate/{ekf,kf}`) and writes every sample as a CSV row until
//! a duration has passed or it is told to stop (SIGINT/SIGTERM), then flushes and prints how
//! many rows it wrote and which sequence gaps it saw.
//!
//! The library is the one definition of the project's CSV formats, for every tool that reads or
//! writes them:
//!
//! * [`csv`]: the headers, the row writers ([`write_sensor_row`], [`write_truth_row`],
//!   [`write_estimate_row`], [`write_estimate_fields`]), the [`CsvRecord`] trait and the
//!   sensors-CSV reader ([`SensorsCsvReader`], [`read_sensors_csv`]) the bridge replays and
//!   `wec-eval batch` reads;
//! * [`seq`]: [`SeqTracker`], gap and restart counting on sequence numbers;
//! * [`record`](mod@record): the recording loop ([`record()`]).
//!
//! ```
//! use wec_messages::SensorSample;
//! use wec_record::{SENSORS_HEADER, parse_sensors_csv, write_sensor_row};
//!
//! let mut text = format!("{SENSORS_HEADER}\n").into_bytes();
//! let sample = SensorSample { seq: 4, sample_time_ns: 2_500_000, z_m: 0.1, f_em_n: -2e3, ..Default::default() };
//! write_sensor_row(&mut text, &sample).unwrap();
//! assert_eq!(text, b"t_s,z_m,f_em_n,seq\n0.0025,0.1,-2000,4\n");
//! let rows = parse_sensors_csv(std::str::from_utf8(&text).unwrap(), "in-memory").unwrap();
//! assert_eq!((rows[0].seq, rows[0].sample_time_ns, rows[0].z_m), (4, 2_500_000, 0.1));
//! ```

#![warn(missing_docs)]

pub mod csv;
pub mod record;
pub mod seq;

pub use csv::{
    CsvError, CsvRecord, ESTIMATES_HEADER, SENSORS_HEADER, SENSORS_HEADER_WITHOUT_SEQ, SensorRow,
    SensorsCsvReader, TRUTH_HEADER, ValueRule, parse_sensors_csv, read_sensors_csv,
    sample_time_ns_from_t_s, t_s, write_estimate_fields, write_estimate_row, write_sensor_row,
    write_truth_row,
};
pub use record::{RecordError, RecordSummary, create_output, record};
pub use seq::{SeqEvent, SeqTracker};

/// Command-line helpers shared by the project's binaries: value parsers (their errors become
/// clap usage errors, exit code 2), the one-line error message ([`describe`](cli::describe))
/// and the exit codes ([`Failure`](cli::Failure), [`exit_code`](cli::exit_code)).
pub mod cli {
    use std::process::ExitCode;
    use std::time::Duration;

    /// Parses a finite number of seconds > 0.
    pub fn positive_seconds(text: &str) -> Result<Duration, String> {
        let rule = || format!("`{text}`: must be a finite number of seconds > 0");
        let seconds: f64 = text.trim().parse().map_err(|_| rule())?;
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(rule());
        }
        Duration::try_from_secs_f64(seconds).map_err(|_| rule())
    }

    /// Parses a finite number of seconds >= 0.
    pub fn non_negative_seconds(text: &str) -> Result<Duration, String> {
        let rule = || format!("`{text}`: must be a finite number of seconds >= 0");
        let seconds: f64 = text.trim().parse().map_err(|_| rule())?;
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(rule());
        }
        Duration::try_from_secs_f64(seconds).map_err(|_| rule())
    }

    /// Parses a finite positive number (a rate, a period in other units).
    pub fn positive_number(text: &str) -> Result<f64, String> {
        match text.trim().parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
            _ => Err(format!("`{text}`: must be a finite number > 0")),
        }
    }

    /// One line for an error and its causes, `outer: cause: root`, leaving out a cause whose
    /// text the line already contains (many errors quote their source in their own message).
    /// Use it as `describe(anyhow_error.chain())`.
    pub fn describe<'a>(
        chain: impl IntoIterator<Item = &'a (dyn std::error::Error + 'static)>,
    ) -> String {
        let mut line = String::new();
        for cause in chain {
            let text = cause.to_string();
            if line.contains(&text) {
                continue;
            }
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        line
    }

    /// Why a binary failed, which sets its exit code. `?` makes any error a
    /// [`Failure::Runtime`]; errors of bad arguments or files are wrapped in [`Failure::Usage`]
    /// where they occur.
    #[derive(Debug)]
    pub enum Failure {
        /// Bad arguments, or an input or output file that cannot be used: exit code 2.
        Usage(anyhow::Error),
        /// Anything that went wrong while running: exit code 1.
        Runtime(anyhow::Error),
    }

    impl<E: Into<anyhow::Error>> From<E> for Failure {
        fn from(e: E) -> Self {
            Failure::Runtime(e.into())
        }
    }

    /// The exit code of a binary's run: 0 for `Ok`; for a [`Failure`], 2 ([`Failure::Usage`])
    /// or 1 ([`Failure::Runtime`]), after logging the error on one line ([`describe`]).
    pub fn exit_code(result: Result<(), Failure>) -> ExitCode {
        match result {
            Ok(()) => ExitCode::SUCCESS,
            Err(Failure::Usage(e)) => {
                tracing::error!("{}", describe(e.chain()));
                ExitCode::from(2)
            }
            Err(Failure::Runtime(e)) => {
                tracing::error!("{}", describe(e.chain()));
                ExitCode::FAILURE
            }
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn describe_skips_repeated_causes() {
            #[derive(Debug, thiserror::Error)]
            #[error("reading x.csv: {source}")]
            struct Outer {
                source: std::io::Error,
            }
            let e = Outer {
                source: std::io::Error::other("disk on fire"),
            };
            assert_eq!(
                describe([&e as &dyn std::error::Error]),
                "reading x.csv: disk on fire"
            );
            let io = std::io::Error::other("root");
            assert_eq!(
                describe([&e as &dyn std::error::Error, &io]),
                "reading x.csv: disk on fire: root"
            );
        }

        #[test]
        fn seconds() {
            assert_eq!(positive_seconds("0.001"), Ok(Duration::from_millis(1)));
            assert_eq!(non_negative_seconds("0"), Ok(Duration::ZERO));
            for bad in ["0", "-1", "nan", "inf", "x", "1e300"] {
                assert!(positive_seconds(bad).is_err(), "{bad}");
            }
            assert!(non_negative_seconds("-0.5").is_err());
            assert_eq!(positive_number("2e4"), Ok(20_000.0));
            assert!(positive_number("0").is_err());
        }
    }
}
