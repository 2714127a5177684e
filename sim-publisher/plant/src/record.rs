//! Recording a plant run to CSV: `DIR/sensors.csv` (what the sensors measured, the estimator's
//! batch input) and `DIR/truth.csv` (the plant's true values), one row per sensor sample.
//!
//! The formats are those of `wec-formats` (one definition, the same that `wec-record` writes):
//! `t_s` is the sample time in whole nanoseconds (`round(t_s * 1e9)`, as the live publisher
//! stamps `sample_time_ns`) written as exact decimal seconds, and every f64 is written with
//! Rust's `{}` Display, the shortest text that parses back to the same f64, so re-reading a file
//! gives back exactly the values the plant produced (and an estimator fed from the file
//! reproduces an in-process run bit for bit).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use wec_formats::{CsvWriter, sample_time_ns_from_t_s};
use wec_messages::{PlantTruth, SensorSample};

use crate::plant::{Plant, PlantSample, Truth};

/// Header of `sensors.csv` ([`wec_formats::SENSORS_HEADER`]).
pub const SENSORS_HEADER: &str = wec_formats::SENSORS_HEADER;
/// Header of `truth.csv` ([`wec_formats::TRUTH_HEADER`]).
pub const TRUTH_HEADER: &str = wec_formats::TRUTH_HEADER;
/// File name of the sensor record.
pub const SENSORS_FILE: &str = "sensors.csv";
/// File name of the truth record.
pub const TRUTH_FILE: &str = "truth.csv";

/// A record that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The output directory could not be created.
    #[error("{}: cannot create the output directory: {source}", path.display())]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file could not be created or written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A meaningless duration.
    #[error("record: duration = {0} s: must be a finite number of seconds >= one sensor period")]
    InvalidDuration(f64),
}

/// The number of samples of a record of `duration_s`: t = 0, Ts, ..., up to but excluding
/// `duration_s` (rounded to whole periods).
pub fn sample_count(duration_s: f64, period_s: f64) -> u64 {
    (duration_s / period_s).round() as u64
}

/// Writes plant samples to the two CSV files.
#[derive(Debug)]
pub struct CsvRecorder {
    sensors: CsvWriter<BufWriter<File>>,
    truth: CsvWriter<BufWriter<File>>,
    sensors_path: PathBuf,
    truth_path: PathBuf,
}

impl CsvRecorder {
    /// Creates `dir` (if needed) and the two files with their headers.
    pub fn create(dir: &Path) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir).map_err(|source| RecordError::CreateDir {
            path: dir.to_path_buf(),
            source,
        })?;
        let open = |name: &str,
                    header: &str|
         -> Result<(CsvWriter<BufWriter<File>>, PathBuf), RecordError> {
            let path = dir.join(name);
            let err = |source| RecordError::Write {
                path: path.clone(),
                source,
            };
            let file = File::create(&path).map_err(err)?;
            let w = CsvWriter::new(BufWriter::with_capacity(1 << 20, file), header).map_err(err)?;
            Ok((w, path))
        };
        let (sensors, sensors_path) = open(SENSORS_FILE, SENSORS_HEADER)?;
        let (truth, truth_path) = open(TRUTH_FILE, TRUTH_HEADER)?;
        Ok(Self {
            sensors,
            truth,
            sensors_path,
            truth_path,
        })
    }

    /// Appends one sample to both files: the messages the live publisher would send for it
    /// (`sample_time_ns` = `round(t_s * 1e9)`), and the truth's `v_f_mps`.
    pub fn write(&mut self, s: &PlantSample) -> Result<(), RecordError> {
        let sample_time_ns = sample_time_ns_from_t_s(s.t_s).unwrap_or(0);
        let sensors = SensorSample {
            seq: s.seq,
            sample_time_ns,
            z_m: s.sensors.z_m,
            f_em_n: s.sensors.f_em_n,
            ..SensorSample::default()
        };
        self.sensors
            .write_sensors(&sensors)
            .map_err(|source| RecordError::Write {
                path: self.sensors_path.clone(),
                source,
            })?;
        let t = &s.truth;
        let truth = PlantTruth {
            seq: s.seq,
            sample_time_ns,
            eta_m: t.eta_m,
            f_ex_n: t.f_ex_n,
            z_m: t.z_m,
            v_mps: t.v_mps,
            f_em_n: t.f_em_n,
            power_w: t.power_w,
            flags: t.flags,
            ..PlantTruth::default()
        };
        self.truth
            .write_truth(&truth, Some(t.v_f_mps))
            .map_err(|source| RecordError::Write {
                path: self.truth_path.clone(),
                source,
            })
    }

    /// Flushes both files.
    pub fn finish(mut self) -> Result<(), RecordError> {
        for (w, path) in [
            (&mut self.sensors, &self.sensors_path),
            (&mut self.truth, &self.truth_path),
        ] {
            w.flush().map_err(|source| RecordError::Write {
                path: path.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

/// Running power and damping statistics of a record (over every sample).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PowerStatistics {
    /// Samples seen.
    pub samples: u64,
    sum_f_v: f64,
    sum_f2: f64,
    sum_v2: f64,
    sum_load_w: f64,
}

impl PowerStatistics {
    /// Adds one sample.
    pub fn push(&mut self, t: &Truth) {
        self.samples += 1;
        self.sum_f_v += t.f_em_n * t.v_mps;
        self.sum_f2 += t.f_em_n * t.f_em_n;
        self.sum_v2 += t.v_mps * t.v_mps;
        self.sum_load_w += t.power_w;
    }

    /// Mean mechanical power the generator absorbs from the buoy, mean(-f_em v).
    pub fn mean_absorbed_power_w(&self) -> f64 {
        -self.sum_f_v / self.samples.max(1) as f64
    }

    /// Mean electrical power into the load, mean(power_w).
    pub fn mean_load_power_w(&self) -> f64 {
        self.sum_load_w / self.samples.max(1) as f64
    }

    /// Effective damping, RMS f_em / RMS v.
    pub fn effective_damping_n_s_per_m(&self) -> f64 {
        (self.sum_f2 / self.sum_v2).sqrt()
    }
}

/// What a record run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordSummary {
    /// Rows written to each file.
    pub samples: u64,
    /// Simulated time, samples x Ts.
    pub simulated_s: f64,
    /// Wall-clock time of the run (simulation and writing).
    pub wall_s: f64,
    /// Power and damping over the record.
    pub power: PowerStatistics,
}

impl RecordSummary {
    /// How many times faster than real time the record ran.
    pub fn speedup(&self) -> f64 {
        self.simulated_s / self.wall_s
    }
}

/// Samples per batch handed from the simulation to the writer thread.
const BATCH: usize = 4096;

/// Runs the plant for `duration_s` from its current state and writes both files into `dir`.
///
/// The plant runs on the calling thread; formatting and writing run on a second thread fed with
/// batches of samples (recycled, so the steady state does not allocate). The files do not depend
/// on the threading: they hold the samples in order.
pub fn record(
    plant: &mut Plant,
    duration_s: f64,
    dir: &Path,
) -> Result<RecordSummary, RecordError> {
    let period = plant.sensor_period_s();
    if !(duration_s.is_finite() && duration_s >= period) {
        return Err(RecordError::InvalidDuration(duration_s));
    }
    let samples = sample_count(duration_s, period);
    let start = Instant::now();
    let mut out = CsvRecorder::create(dir)?;
    let mut power = PowerStatistics::default();
    let (full_tx, full_rx) = std::sync::mpsc::sync_channel::<Vec<PlantSample>>(4);
    let (empty_tx, empty_rx) = std::sync::mpsc::channel::<Vec<PlantSample>>();
    let written = std::thread::scope(|scope| {
        let writer = scope.spawn(move || -> Result<(), RecordError> {
            for mut batch in full_rx {
                for s in &batch {
                    out.write(s)?;
                }
                batch.clear();
                // The simulation may have finished and dropped its end: nothing to recycle.
                let _ = empty_tx.send(batch);
            }
            out.finish()
        });
        let mut remaining = samples;
        while remaining > 0 {
            let mut batch = empty_rx
                .try_recv()
                .unwrap_or_else(|_| Vec::with_capacity(BATCH));
            let n = remaining.min(BATCH as u64);
            for _ in 0..n {
                let s = plant.step();
                power.push(&s.truth);
                batch.push(s);
            }
            remaining -= n;
            if full_tx.send(batch).is_err() {
                break; // the writer failed; its error is returned by join
            }
        }
        drop(full_tx);
        writer
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    });
    written?;
    Ok(RecordSummary {
        samples,
        simulated_s: samples as f64 * period,
        wall_s: start.elapsed().as_secs_f64(),
        power,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_config::{Scenario, WecConfig};
    use wec_model::HydroTable;

    #[test]
    fn files_have_headers_one_row_per_sample_and_round_trip() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let s = Scenario::builtin("s3").unwrap();
        let dir = std::env::temp_dir().join(format!("wec-sim-record-{}", std::process::id()));
        let summary = record(&mut Plant::new(&wec, &s, &hydro).unwrap(), 2.0, &dir).unwrap();
        assert_eq!(summary.samples, 2000);
        let sensors = std::fs::read_to_string(dir.join(SENSORS_FILE)).unwrap();
        let truth = std::fs::read_to_string(dir.join(TRUTH_FILE)).unwrap();
        let (sl, tl): (Vec<_>, Vec<_>) = (sensors.lines().collect(), truth.lines().collect());
        assert_eq!((sl[0], tl[0]), (SENSORS_HEADER, TRUTH_HEADER));
        assert_eq!((sl.len(), tl.len()), (2001, 2001));
        // Re-reading (with the formats' readers) gives back the plant's f64 values exactly.
        let srows = wec_formats::read_sensors_csv(dir.join(SENSORS_FILE)).unwrap();
        let trows = wec_formats::read_truth_csv(dir.join(TRUTH_FILE)).unwrap();
        let mut p = Plant::new(&wec, &s, &hydro).unwrap();
        for (rs, rt) in srows.iter().zip(&trows) {
            let smp = p.step();
            let ns = wec_formats::sample_time_ns_from_t_s(smp.t_s).unwrap();
            assert_eq!((rs.seq, rs.sample_time_ns, rs.t_s), (smp.seq, ns, smp.t_s));
            assert_eq!((rs.z_m, rs.f_em_n), (smp.sensors.z_m, smp.sensors.f_em_n));
            let tr = smp.truth;
            assert_eq!((rt.seq, rt.sample_time_ns), (Some(smp.seq), ns));
            assert_eq!(
                [
                    rt.eta_m,
                    Some(rt.f_ex_n),
                    rt.z_m,
                    Some(rt.v_mps),
                    rt.f_em_n,
                    rt.power_w,
                    rt.v_f_mps
                ],
                [
                    tr.eta_m, tr.f_ex_n, tr.z_m, tr.v_mps, tr.f_em_n, tr.power_w, tr.v_f_mps
                ]
                .map(Some)
            );
        }
        assert_eq!((srows.len(), trows.len()), (2000, 2000));
        assert_eq!(sl[2].split(',').next(), Some("0.001"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
