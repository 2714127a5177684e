//! `wec-eval batch`: the estimators on a recorded sensors CSV, as users run them on wave-tank or
//! sea data, and as a recorded run replays.
//!
//! 1. Read the sensors file ([`read_sensors`], `wec-formats`' reader); every row checked.
//! 2. Find the rows the daemon took as new samples ([`in_sequence`]): a row whose `seq` is at or
//!    below an earlier one's is a duplicate or a late (out-of-order) sample, which the daemon's
//!    channel drops (a `wec-record` recording keeps every sample as it arrived).
//! 3. Take the sensor period Ts from the time column of those rows ([`sensor_period_s`]): the
//!    median step, which must lie within 100 us ..= 10 ms, and every step within
//!    [`UNIFORM_TOLERANCE`] of it (with a `seq` column, a step over a gap of missing sequence
//!    numbers counts per missing sample).
//! 4. Build the filter at that Ts (the WEC configuration with `sensors.period_s` overridden) and
//!    feed it every row, in file order, exactly as the daemon would ([`crate::feed`], the
//!    daemon's `Channel`): duplicates and late rows are dropped and counted, a time stamp that
//!    goes backwards is rejected (predicted through), gaps are predicted through.
//! 5. Write one estimate per sample the channel publishes; with a truth file, score after the
//!    transient ([`crate::score`]).

use std::path::{Path, PathBuf};

use wec_config::wec::SENSOR_PERIOD_RANGE_S;
use wec_config::{EstimatorConfig, FilterKind, Origin, WecConfig};
use wec_filters::BuildError;
use wec_filters::channel::Counters;
use wec_formats::csv::{
    CsvError, CsvWriter, ESTIMATES_HEADER, SensorsCsvReader, TruthCsvReader, ValueRule,
};
use wec_messages::{ESTIMATE_CONVERGING, Estimate};
use wec_model::HydroTable;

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
    /// The floater's hydrodynamic table (the harmonic models' excitation coefficients).
    pub hydro: HydroTable,
    /// Tuning and input rules.
    pub estimator: EstimatorConfig,
}

/// What a batch run did.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchOutcome {
    /// Rows read.
    pub rows: usize,
    /// Estimates written: one per row, but for the duplicate and late rows the channel dropped
    /// (`counters.dropped`).
    pub estimates: usize,
    /// The sensor period taken from the file, s.
    pub period_s: f64,
    /// The record's duration, rows in sequence x Ts, s.
    pub duration_s: f64,
    /// What the input guard did (`dropped`: duplicate and late rows; `rejected`: invalid values
    /// and time stamps that went backwards).
    pub counters: Counters,
    /// Time of the first estimate no longer flagged converging, s.
    pub converged_at_s: Option<f64>,
    /// The sensor-noise scale after the last row (1 without `noise_adaptation`).
    pub noise_scale: f64,
    /// From an EKF that estimates it: the friction scale and its variance after the last row.
    pub friction_scale: Option<(f64, f64)>,
    /// With a truth file: the transient used and the scores.
    pub scores: Option<(f64, Scores)>,
}

/// A sensors file, one entry per row (in file order).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorRecord {
    /// The file read.
    pub path: PathBuf,
    /// Sample times as parsed, s.
    pub t_s: Vec<f64>,
    /// Sample times, ns (exact from the decimal text).
    pub sample_time_ns: Vec<u64>,
    /// Measured heave displacement, m.
    pub z_m: Vec<f64>,
    /// Measured generator force, N.
    pub f_em_n: Vec<f64>,
    /// Sequence numbers: the `seq` column, or the row index without one.
    pub seq: Vec<u64>,
    /// Whether the file has a `seq` column.
    pub has_seq_column: bool,
    /// The column numbers (from 1) of `t_s` and `seq` (or where `seq` would be).
    pub columns: (usize, usize),
    /// The line number of each row (for messages).
    pub lines: Vec<usize>,
}

impl SensorRecord {
    /// Rows read.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether the file has no data row.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// Reads a sensors CSV with `wec-formats`' reader, stopping at the first malformed row. Rows
/// are checked one by one (their order by [`sensor_period_s`]).
pub fn read_sensors(path: &Path) -> Result<SensorRecord, CsvError> {
    let reader = SensorsCsvReader::open(path)?;
    let has_seq_column = reader.has_seq();
    let t_col = reader.column_number("t_s").unwrap_or(1);
    let seq_col = reader.column_number("seq").unwrap_or(4);
    let mut rec = SensorRecord {
        path: path.to_path_buf(),
        t_s: Vec::new(),
        sample_time_ns: Vec::new(),
        z_m: Vec::new(),
        f_em_n: Vec::new(),
        seq: Vec::new(),
        has_seq_column,
        columns: (t_col, seq_col),
        lines: Vec::new(),
    };
    for row in reader {
        let row = row?;
        rec.t_s.push(row.t_s);
        rec.sample_time_ns.push(row.sample_time_ns);
        rec.z_m.push(row.z_m);
        rec.f_em_n.push(row.f_em_n);
        rec.seq.push(row.seq);
        rec.lines.push(row.line);
    }
    Ok(rec)
}

/// The true values of a truth CSV that the scores need.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthRecord {
    /// The file read.
    pub path: PathBuf,
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// True excitation force, N.
    pub f_ex_n: Vec<f64>,
    /// True heave velocity, m/s.
    pub v_mps: Vec<f64>,
    /// The line number of each row.
    pub lines: Vec<usize>,
    /// The column number (from 1) of `t_s`.
    pub t_s_column: usize,
}

/// Reads the `t_s`, `f_ex_n` and `v_mps` columns of a truth CSV (found by name, among others).
pub fn read_truth(path: &Path) -> Result<TruthRecord, CsvError> {
    let reader = TruthCsvReader::open(path)?;
    let mut rec = TruthRecord {
        path: path.to_path_buf(),
        t_s: Vec::new(),
        f_ex_n: Vec::new(),
        v_mps: Vec::new(),
        lines: Vec::new(),
        t_s_column: reader.column_number("t_s").unwrap_or(1),
    };
    for row in reader {
        let row = row?;
        rec.t_s.push(row.t_s);
        rec.f_ex_n.push(row.f_ex_n);
        rec.v_mps.push(row.v_mps);
        rec.lines.push(row.line);
    }
    Ok(rec)
}

/// Which rows the daemon's channel takes as new samples: a row whose `seq` is above every
/// earlier accepted one's, or that jumps back by more than `max_gap_samples` (a restarted
/// publisher, which the channel accepts as a new stream). The others are duplicates or late
/// samples, which the channel drops. (The channel also takes a new stream after a silence
/// longer than its stale limit; a replay has no such silence.)
pub fn in_sequence(rec: &SensorRecord, max_gap_samples: u64) -> Vec<bool> {
    let mut last: Option<u64> = None;
    rec.seq
        .iter()
        .map(|&seq| {
            let new = last.is_none_or(|l| seq > l || l - seq > max_gap_samples);
            if new {
                last = Some(seq);
            }
            new
        })
        .collect()
}

/// The sensor period of a record: the median step of its time column over the rows in
/// sequence (`keep`, from [`in_sequence`]; per sequence number with a `seq` column), snapped to
/// the nearest whole hertz or nanosecond when that changes it by less than 1 ppm (so that a
/// file written at 1 kHz gives exactly 0.001 s), checked for range and uniformity.
///
/// A row in sequence whose time is not after the previous one's is an error without a `seq`
/// column (the rows are numbered by their order: the file is out of order); with one, the daemon
/// rejects that sample (it predicts through it), so it is left out of the period.
pub fn sensor_period_s(rec: &SensorRecord, keep: &[bool]) -> Result<f64, CsvError> {
    let path = &rec.path;
    let kept = keep.iter().filter(|k| **k).count();
    if kept < 2 {
        return Err(CsvError::File {
            path: path.clone(),
            rule: format!(
                "{kept} data rows in sequence: at least 2 are needed to find the sensor period"
            ),
        });
    }
    let value_error = |i: usize, t_s: bool, rule: String| {
        let (name, column, value) = if t_s {
            ("t_s", rec.columns.0, rec.t_s[i].to_string())
        } else {
            ("seq", rec.columns.1, rec.seq[i].to_string())
        };
        CsvError::Value {
            path: path.clone(),
            line: rec.lines[i],
            column,
            name,
            value,
            rule: ValueRule::Custom(rule),
        }
    };
    // (row, previous row, step per sequence number)
    let mut steps: Vec<(usize, usize, f64)> = Vec::with_capacity(kept);
    let mut prev: Option<usize> = None;
    for i in (0..rec.len()).filter(|&i| keep[i]) {
        let Some(p) = prev.filter(|&p| rec.seq[i] > rec.seq[p]) else {
            prev = Some(i); // the first row, or a restarted stream
            continue;
        };
        let dt = rec.t_s[i] - rec.t_s[p];
        if dt.is_nan() || dt <= 0.0 {
            if rec.has_seq_column {
                continue; // rejected by the channel: predicted through
            }
            return Err(value_error(
                i,
                true,
                format!(
                    "not after the previous row's t_s = {} (line {}): the time must increase",
                    rec.t_s[p], rec.lines[p]
                ),
            ));
        }
        steps.push((i, p, dt / (rec.seq[i] - rec.seq[p]) as f64));
        prev = Some(i);
    }
    if steps.is_empty() {
        return Err(CsvError::File {
            path: path.clone(),
            rule: "no two rows in sequence with increasing time: the sensor period cannot be found"
                .into(),
        });
    }
    let mut sorted: Vec<f64> = steps.iter().map(|s| s.2).collect();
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
    for &(i, p, step) in &steps {
        if (step - ts).abs() > UNIFORM_TOLERANCE * ts {
            let n = rec.seq[i] - rec.seq[p];
            let per = if n > 1 {
                format!(" per sequence number over {n}")
            } else {
                String::new()
            };
            return Err(value_error(
                i,
                true,
                format!(
                    "the step from the previous row (line {}) is {} s{per}, not the sensor period {ts} s (the median step) within {} %: the time column must be uniform{}",
                    rec.lines[p],
                    rec.t_s[i] - rec.t_s[p],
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

/// What [`run_filter`] leaves at the end of a record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterEnd {
    /// What the input guard did.
    pub counters: Counters,
    /// The sensor-noise scale (1 without `noise_adaptation`).
    pub noise_scale: f64,
    /// From an EKF that estimates it: the friction scale and its variance.
    pub friction_scale: Option<(f64, f64)>,
}

/// Runs `filter` over every row of `rec`, in file order, as the daemon would, handing each
/// published estimate and its row's index to `sink` (a row the channel drops, a duplicate or a
/// late sample, publishes none). `wec.sensors.period_s` must be the record's period. Returns
/// the counters and, at the end, the sensor-noise scale and (from an EKF that estimates it) the
/// friction scale and its variance.
pub fn run_filter<E: From<BatchError>>(
    rec: &SensorRecord,
    filter: FilterKind,
    wec: &WecConfig,
    hydro: &HydroTable,
    estimator: &EstimatorConfig,
    mut sink: impl FnMut(usize, &Estimate) -> Result<(), E>,
) -> Result<FilterEnd, E> {
    let mut channel = feed::channel(filter, wec, hydro, estimator).map_err(BatchError::from)?;
    for i in 0..rec.len() {
        let s =
            feed::sensor_sample_ns(rec.seq[i], rec.sample_time_ns[i], rec.z_m[i], rec.f_em_n[i]);
        if let Some(e) = feed::step(&mut channel, &s) {
            sink(i, &e)?;
        }
    }
    let f = channel.filter();
    Ok(FilterEnd {
        counters: *channel.counters(),
        noise_scale: f.noise_scale(),
        friction_scale: f.friction_scale(),
    })
}

/// Matches the truth rows to the sensor rows: one truth row per sensor row, or one per row in
/// sequence (a truth recorded without the sensors' duplicates), at the same times (within
/// Ts / 2). Returns the truth row of each sensor row.
fn match_truth(
    truth: &TruthRecord,
    rec: &SensorRecord,
    keep: &[bool],
    ts: f64,
) -> Result<Vec<Option<usize>>, CsvError> {
    let kept = keep.iter().filter(|k| **k).count();
    let map: Vec<Option<usize>> = if truth.t_s.len() == rec.len() {
        (0..rec.len()).map(Some).collect()
    } else if truth.t_s.len() == kept {
        let mut k = 0;
        keep.iter()
            .map(|&new| {
                new.then(|| {
                    k += 1;
                    k - 1
                })
            })
            .collect()
    } else {
        let of = if kept == rec.len() {
            format!("{} rows", rec.len())
        } else {
            format!("{} rows, {kept} of them in sequence", rec.len())
        };
        return Err(CsvError::File {
            path: truth.path.clone(),
            rule: format!(
                "{} data rows: must have one row per row of {} ({of})",
                truth.t_s.len(),
                rec.path.display(),
            ),
        });
    };
    for (i, j) in map.iter().enumerate() {
        let Some(j) = *j else { continue };
        if (truth.t_s[j] - rec.t_s[i]).abs() > 0.5 * ts {
            return Err(CsvError::Value {
                path: truth.path.clone(),
                line: truth.lines[j],
                column: truth.t_s_column,
                name: "t_s",
                value: truth.t_s[j].to_string(),
                rule: ValueRule::Custom(format!(
                    "does not match t_s = {} at line {} of {}",
                    rec.t_s[i],
                    rec.lines[i],
                    rec.path.display()
                )),
            });
        }
    }
    Ok(map)
}

/// Runs the batch tool.
pub fn run(opts: &BatchOptions) -> Result<BatchOutcome, BatchError> {
    if let Some(t) = opts.transient_s
        && !(t.is_finite() && t >= 0.0)
    {
        return Err(BatchError::Transient(t));
    }
    let rec = read_sensors(&opts.sensors)?;
    let keep = in_sequence(&rec, opts.estimator.input.max_gap_samples);
    let ts = sensor_period_s(&rec, &keep)?;
    let wec = wec_at_period(&opts.wec, ts)?;
    let in_seq = keep.iter().filter(|k| **k).count();
    let duration_s = in_seq as f64 * ts;
    let truth = match &opts.truth {
        Some(p) => {
            let t = read_truth(p)?;
            let map = match_truth(&t, &rec, &keep, ts)?;
            Some((t, map))
        }
        None => None,
    };
    let transient_s = opts.transient_s.unwrap_or(if duration_s < SHORT_RECORD_S {
        0.0
    } else {
        DEFAULT_TRANSIENT_S
    });
    let mut scorer = truth.as_ref().map(|_| Scorer::new(transient_s, in_seq));
    let write_error = |source| CsvError::Write {
        path: opts.out.clone(),
        source,
    };
    let mut out = CsvWriter::create(&opts.out, ESTIMATES_HEADER)?;
    let mut converged_at_s = None;
    let mut estimates = 0;
    let FilterEnd {
        counters,
        noise_scale,
        friction_scale,
    } = run_filter(
        &rec,
        opts.filter,
        &wec,
        &opts.hydro,
        &opts.estimator,
        |i, e| {
            out.write_estimate(e).map_err(write_error)?;
            estimates += 1;
            if converged_at_s.is_none() && e.flags & ESTIMATE_CONVERGING == 0 {
                converged_at_s = Some(rec.t_s[i]);
            }
            if let (Some(s), Some((t, map))) = (scorer.as_mut(), truth.as_ref())
                && let Some(j) = map[i]
            {
                s.push(rec.t_s[i], t.f_ex_n[j], t.v_mps[j], e.f_ex_n, e.v_mps);
            }
            Ok::<(), BatchError>(())
        },
    )?;
    out.flush().map_err(write_error)?;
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
        estimates,
        period_s: ts,
        duration_s,
        counters,
        converged_at_s,
        noise_scale,
        friction_scale,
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
            sample_time_ns: t.iter().map(|t| feed::sample_time_ns(*t)).collect(),
            z_m: vec![0.0; t.len()],
            f_em_n: vec![0.0; t.len()],
            seq: seq.map_or_else(|| (0..t.len() as u64).collect(), <[u64]>::to_vec),
            has_seq_column: seq.is_some(),
            columns: (1, 4),
            lines: (2..t.len() + 2).collect(),
        }
    }

    fn period(rec: &SensorRecord) -> Result<f64, CsvError> {
        sensor_period_s(rec, &in_sequence(rec, 1000))
    }

    #[test]
    fn period_is_the_snapped_median_step() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 / 1000.0).collect();
        assert_eq!(period(&record(&t, None)).unwrap(), 0.001);
        // Written as ns * 1e-9 (the recorder's former form).
        let t: Vec<f64> = (0..1000u64)
            .map(|k| (k * 2_500_000) as f64 * 1e-9)
            .collect();
        assert_eq!(period(&record(&t, None)).unwrap(), 0.0025);
        // 3 kHz.
        let t: Vec<f64> = (0..1000).map(|k| k as f64 / 3000.0).collect();
        assert_eq!(period(&record(&t, None)).unwrap(), 1.0 / 3000.0);
    }

    #[test]
    fn gaps_need_a_seq_column() {
        let t = [0.0, 0.001, 0.002, 0.005, 0.006];
        let e = period(&record(&t, None)).unwrap_err().to_string();
        assert!(
            e.starts_with("s.csv:5: column 1 (`t_s`) = `0.005`: the step"),
            "{e}"
        );
        assert!(e.contains("must be uniform"), "{e}");
        let seq = [0, 1, 2, 5, 6];
        assert_eq!(period(&record(&t, Some(&seq))).unwrap(), 0.001);
    }

    #[test]
    fn time_must_increase_without_seq_and_period_in_range() {
        let e = period(&record(&[0.0, 0.001, 0.001, 0.002], None))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv:4: column 1 (`t_s`) = `0.001`: not after"),
            "{e}"
        );
        let e = period(&record(&[0.0, 0.02, 0.04], None))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("is 0.02 s: must be within 0.0001 ..= 0.01 s"),
            "{e}"
        );
        assert!(period(&record(&[0.0], None)).is_err());
    }

    #[test]
    fn duplicate_and_late_rows_are_out_of_sequence() {
        // seq 2 twice, 4 before 3, then a restarted publisher (a jump back beyond the gap limit)
        let seq = [0, 1, 2, 2, 4, 3, 5, 6, 0, 1];
        let t = [0.0, 1.0, 2.0, 2.0, 4.0, 3.0, 5.0, 6.0, 0.0, 1.0].map(|t| t * 0.001);
        let rec = record(&t, Some(&seq));
        let keep = in_sequence(&rec, 3);
        assert_eq!(
            keep,
            [true, true, true, false, true, false, true, true, true, true]
        );
        assert_eq!(sensor_period_s(&rec, &keep).unwrap(), 0.001);
        // with a seq column, a time that goes back is the channel's to reject
        let t = [0.0, 0.001, 0.0005, 0.003, 0.004];
        assert_eq!(period(&record(&t, Some(&[0, 1, 2, 3, 4]))).unwrap(), 0.001);
    }
}
