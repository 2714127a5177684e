//! `wec-eval batch`: the estimators on a recorded sensors CSV, as users run them on wave-tank or
//! sea data.
//!
//! 1. Read the sensors file ([`crate::csv::read_sensors`]); every row checked.
//! 2. Take the sensor period Ts from the time column ([`sensor_period_s`]): the median step,
//!    which must lie within 100 us ..= 10 ms, and every step within [`UNIFORM_TOLERANCE`] of it
//!    (with a `seq` column, a step over a gap of missing sequence numbers counts per missing
//!    sample).
//! 3. Build the filter at that Ts (the WEC configuration with `sensors.period_s` overridden) and
//!    feed it every row exactly as the daemon would ([`crate::feed`]).
//! 4. Write one estimate per row; with a truth file, score after the transient ([`crate::score`]).

use std::path::PathBuf;

use wec_config::wec::SENSOR_PERIOD_RANGE_S;
use wec_config::{EstimatorConfig, FilterKind, Origin, WecConfig};
use wec_filters::BuildError;
use wec_filters::channel::Counters;
use wec_messages::{ESTIMATE_CONVERGING, Estimate};

use crate::csv::{CsvError, EstimatesWriter, SensorRecord, TruthRecord, read_sensors, read_truth};
use crate::feed;
use crate::score::{Scorer, Scores};

/// Every step of the time column must be within this fraction of the sensor period.
pub const UNIFORM_TOLERANCE: f64 = 0.05;
/// Default transient skipped before scoring, s.
pub const DEFAULT_TRANSIENT_S: f64 = 30.0;
/// Records shorter than this are scored from their first sample by default, s.
pub const SHORT_RECORD_S: f64 = 60.0;

/// A batch run that cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// An input file is malformed, or writing the output failed.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// The filter cannot be built (a configuration error).
    #[error("{0}")]
    Build(#[from] BuildError),
    /// The WEC configuration with the file's sensor period is invalid.
    #[error(transparent)]
    Config(#[from] wec_config::ConfigError),
    /// A meaningless `--transient`.
    #[error("--transient {0}: must be a finite number of seconds >= 0")]
    Transient(f64),
    /// The transient leaves nothing to score.
    #[error(
        "{}: the record lasts {duration_s} s: nothing is left to score after the transient of {transient_s} s (set --transient)",
        path.display()
    )]
    NothingScored {
        path: PathBuf,
        duration_s: f64,
        transient_s: f64,
    },
}

impl BatchError {
    /// The exit code: 2 for input and configuration errors, 1 for a failed write.
    pub fn exit_code(&self) -> i32 {
        match self {
            BatchError::Csv(e) if !e.is_input_error() => 1,
            _ => wec_config::ConfigError::EXIT_CODE,
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// The sensors CSV.
    pub sensors: PathBuf,
    /// The estimates CSV to write.
    pub out: PathBuf,
    /// Which filter.
    pub filter: FilterKind,
    /// A truth CSV to score against.
    pub truth: Option<PathBuf>,
    /// Seconds skipped before scoring; default [`DEFAULT_TRANSIENT_S`], or 0 for a record
    /// shorter than [`SHORT_RECORD_S`].
    pub transient_s: Option<f64>,
    /// The WEC (its `sensors.period_s` is replaced by the file's).
    pub wec: WecConfig,
    /// Tuning and input rules.
    pub estimator: EstimatorConfig,
}

/// What a batch run did.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchOutcome {
    /// Rows read and estimates written.
    pub rows: usize,
    /// The sensor period taken from the file, s.
    pub period_s: f64,
    /// The record's duration, rows x Ts, s.
    pub duration_s: f64,
    /// What the input guard did.
    pub counters: Counters,
    /// Time of the first estimate no longer flagged converging, s.
    pub converged_at_s: Option<f64>,
    /// With a truth file: the transient used and the scores.
    pub scores: Option<(f64, Scores)>,
}

/// The sensor period of a record: the median step of its time column (per sequence number with a
/// `seq` column), snapped to the nearest whole hertz or nanosecond when that changes it by less
/// than 1 ppm (so that a file written at 1 kHz gives exactly 0.001 s), checked for range and
/// uniformity.
pub fn sensor_period_s(rec: &SensorRecord) -> Result<f64, CsvError> {
    let path = &rec.path;
    if rec.len() < 2 {
        return Err(CsvError::File {
            path: path.clone(),
            rule: format!(
                "{} data rows: at least 2 are needed to find the sensor period",
                rec.len()
            ),
        });
    }
    let value_error = |i: usize, column: usize, rule: String| {
        let (name, value) = if column == 1 {
            ("t_s", rec.t_s[i].to_string())
        } else {
            ("seq", rec.seq[i].to_string())
        };
        CsvError::Value {
            path: path.clone(),
            line: rec.lines[i],
            column,
            name: name.to_string(),
            value,
            rule,
        }
    };
    let mut steps = Vec::with_capacity(rec.len() - 1);
    for i in 1..rec.len() {
        let dt = rec.t_s[i] - rec.t_s[i - 1];
        if dt.is_nan() || dt <= 0.0 {
            return Err(value_error(
                i,
                1,
                format!(
                    "not after the previous row's t_s = {} (line {}): the time must increase",
                    rec.t_s[i - 1],
                    rec.lines[i - 1]
                ),
            ));
        }
        if rec.seq[i] <= rec.seq[i - 1] {
            return Err(value_error(
                i,
                4,
                format!(
                    "not after the previous row's seq = {} (line {}): the sequence numbers must increase",
                    rec.seq[i - 1],
                    rec.lines[i - 1]
                ),
            ));
        }
        steps.push(dt / (rec.seq[i] - rec.seq[i - 1]) as f64);
    }
    let mut sorted = steps.clone();
    let mid = sorted.len() / 2;
    let median = *sorted.select_nth_unstable_by(mid, f64::total_cmp).1;
    let ts = snap_period_s(median);
    let (lo, hi) = SENSOR_PERIOD_RANGE_S;
    if !(lo..=hi).contains(&ts) {
        return Err(CsvError::File {
            path: path.clone(),
            rule: format!(
                "the sensor period (the median step of t_s) is {ts} s: must be within {lo} ..= {hi} s"
            ),
        });
    }
    for (k, step) in steps.iter().enumerate() {
        if (step - ts).abs() > UNIFORM_TOLERANCE * ts {
            let i = k + 1;
            let per = if rec.seq[i] - rec.seq[i - 1] > 1 {
                format!(" per sequence number over {}", rec.seq[i] - rec.seq[i - 1])
            } else {
                String::new()
            };
            return Err(value_error(
                i,
                1,
                format!(
                    "the step from the previous row (line {}) is {} s{per}, not the sensor period {ts} s (the median step) within {} %: the time column must be uniform{}",
                    rec.lines[i - 1],
                    rec.t_s[i] - rec.t_s[i - 1],
                    UNIFORM_TOLERANCE * 100.0,
                    if rec.has_seq_column {
                        ""
                    } else {
                        " (a file with a `seq` column may have gaps)"
                    },
                ),
            ));
        }
    }
    Ok(ts)
}

/// The nearest whole-hertz period, else the nearest whole nanosecond, if within 1 ppm.
fn snap_period_s(median_s: f64) -> f64 {
    let hz = (1.0 / median_s).round();
    if hz >= 1.0 && (1.0 / hz - median_s).abs() <= 1e-6 * median_s {
        return 1.0 / hz;
    }
    let ns = (median_s * 1e9).round();
    if ns >= 1.0 && (ns / 1e9 - median_s).abs() <= 1e-6 * median_s {
        return ns / 1e9;
    }
    median_s
}

/// The WEC with the record's sensor period.
pub fn wec_at_period(wec: &WecConfig, period_s: f64) -> Result<WecConfig, wec_config::ConfigError> {
    let mut w = wec.clone();
    w.sensors.period_s = period_s;
    w.validate(&Origin::Builtin(
        "the WEC configuration with the file's sensor period",
    ))?;
    Ok(w)
}

/// Runs `filter` over every row of `rec` as the daemon would, handing each row's index and
/// estimate to `sink`. `wec.sensors.period_s` must be the record's period. Returns the counters.
pub fn run_filter<E: From<BatchError>>(
    rec: &SensorRecord,
    filter: FilterKind,
    wec: &WecConfig,
    estimator: &EstimatorConfig,
    mut sink: impl FnMut(usize, &Estimate) -> Result<(), E>,
) -> Result<Counters, E> {
    let mut channel = feed::channel(filter, wec, estimator).map_err(BatchError::from)?;
    for i in 0..rec.len() {
        let s = feed::sensor_sample(rec.seq[i], rec.t_s[i], rec.z_m[i], rec.f_em_n[i]);
        // The sequence numbers increase (checked by `sensor_period_s`): the channel publishes
        // an estimate for every sample.
        if let Some(e) = feed::step(&mut channel, &s) {
            sink(i, &e)?;
        }
    }
    Ok(*channel.counters())
}

/// Checks that the truth has one row per sensor row at the same times (within Ts / 2).
fn check_truth(truth: &TruthRecord, rec: &SensorRecord, ts: f64) -> Result<(), CsvError> {
    if truth.t_s.len() != rec.len() {
        return Err(CsvError::File {
            path: truth.path.clone(),
            rule: format!(
                "{} data rows: must have one row per row of {} ({} rows)",
                truth.t_s.len(),
                rec.path.display(),
                rec.len()
            ),
        });
    }
    for i in 0..rec.len() {
        if (truth.t_s[i] - rec.t_s[i]).abs() > 0.5 * ts {
            return Err(CsvError::Value {
                path: truth.path.clone(),
                line: truth.lines[i],
                column: truth.t_s_column,
                name: "t_s".into(),
                value: truth.t_s[i].to_string(),
                rule: format!(
                    "does not match t_s = {} at line {} of {}",
                    rec.t_s[i],
                    rec.lines[i],
                    rec.path.display()
                ),
            });
        }
    }
    Ok(())
}

/// Runs the batch tool.
pub fn run(opts: &BatchOptions) -> Result<BatchOutcome, BatchError> {
    if let Some(t) = opts.transient_s
        && !(t.is_finite() && t >= 0.0)
    {
        return Err(BatchError::Transient(t));
    }
    let rec = read_sensors(&opts.sensors)?;
    let ts = sensor_period_s(&rec)?;
    let wec = wec_at_period(&opts.wec, ts)?;
    let duration_s = rec.len() as f64 * ts;
    let truth = match &opts.truth {
        Some(p) => {
            let t = read_truth(p)?;
            check_truth(&t, &rec, ts)?;
            Some(t)
        }
        None => None,
    };
    let transient_s = opts.transient_s.unwrap_or(if duration_s < SHORT_RECORD_S {
        0.0
    } else {
        DEFAULT_TRANSIENT_S
    });
    let mut scorer = truth.as_ref().map(|_| Scorer::new(transient_s, rec.len()));
    let mut out = EstimatesWriter::create(&opts.out)?;
    let mut converged_at_s = None;
    let counters = run_filter(&rec, opts.filter, &wec, &opts.estimator, |i, e| {
        out.write(e)?;
        if converged_at_s.is_none() && e.flags & ESTIMATE_CONVERGING == 0 {
            converged_at_s = Some(rec.t_s[i]);
        }
        if let (Some(s), Some(t)) = (scorer.as_mut(), truth.as_ref()) {
            s.push(rec.t_s[i], t.f_ex_n[i], t.v_mps[i], e.f_ex_n, e.v_mps);
        }
        Ok::<(), BatchError>(())
    })?;
    out.finish()?;
    let scores = match scorer {
        Some(s) => Some((
            transient_s,
            s.scores(ts).ok_or_else(|| BatchError::NothingScored {
                path: opts.sensors.clone(),
                duration_s,
                transient_s,
            })?,
        )),
        None => None,
    };
    Ok(BatchOutcome {
        rows: rec.len(),
        period_s: ts,
        duration_s,
        counters,
        converged_at_s,
        scores,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(t: &[f64], seq: Option<&[u64]>) -> SensorRecord {
        SensorRecord {
            path: "s.csv".into(),
            t_s: t.to_vec(),
            z_m: vec![0.0; t.len()],
            f_em_n: vec![0.0; t.len()],
            seq: seq.map_or_else(|| (0..t.len() as u64).collect(), <[u64]>::to_vec),
            has_seq_column: seq.is_some(),
            lines: (2..t.len() + 2).collect(),
        }
    }

    #[test]
    fn period_is_the_snapped_median_step() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 / 1000.0).collect();
        assert_eq!(sensor_period_s(&record(&t, None)).unwrap(), 0.001);
        // Written as ns * 1e-9 (the recorder's form).
        let t: Vec<f64> = (0..1000u64)
            .map(|k| (k * 2_500_000) as f64 * 1e-9)
            .collect();
        assert_eq!(sensor_period_s(&record(&t, None)).unwrap(), 0.0025);
        // 3 kHz.
        let t: Vec<f64> = (0..1000).map(|k| k as f64 / 3000.0).collect();
        assert_eq!(sensor_period_s(&record(&t, None)).unwrap(), 1.0 / 3000.0);
    }

    #[test]
    fn gaps_need_a_seq_column() {
        let t = [0.0, 0.001, 0.002, 0.005, 0.006];
        let e = sensor_period_s(&record(&t, None)).unwrap_err().to_string();
        assert!(
            e.starts_with("s.csv: line 5, column 1 (`t_s`): `0.005`: the step"),
            "{e}"
        );
        assert!(e.contains("must be uniform"), "{e}");
        let seq = [0, 1, 2, 5, 6];
        assert_eq!(sensor_period_s(&record(&t, Some(&seq))).unwrap(), 0.001);
    }

    #[test]
    fn time_and_seq_must_increase_and_period_in_range() {
        let e = sensor_period_s(&record(&[0.0, 0.001, 0.001, 0.002], None))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4, column 1 (`t_s`): `0.001`: not after"),
            "{e}"
        );
        let e = sensor_period_s(&record(&[0.0, 0.001, 0.002], Some(&[0, 2, 2])))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4, column 4 (`seq`): `2`: not after"),
            "{e}"
        );
        let e = sensor_period_s(&record(&[0.0, 0.02, 0.04], None))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("is 0.02 s: must be within 0.0001 ..= 0.01 s"),
            "{e}"
        );
        assert!(sensor_period_s(&record(&[0.0], None)).is_err());
    }
}
