//! The writers: one [`CsvWriter`] on `csv::Writer`, one row method per file kind.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use wec_messages::{Estimate, EstimatorStatus, PlantTruth, SensorSample};

use super::text::{F64Text, TimeText};
use super::{CsvError, ESTIMATES_HEADER, SENSORS_HEADER, STATUS_HEADER, TRUTH_HEADER};

/// Bytes `csv::Writer` buffers before it writes to the output.
const CSV_BUFFER_BYTES: usize = 1 << 16;

/// Writes a CSV file: the header, then rows field by field on a `csv::Writer` (which checks
/// that every row has as many fields as the header).
///
/// Rows are formatted into the writer's reused buffer and stack buffers ([`F64Text`],
/// [`TimeText`]): writing a row does not allocate. Fields are never quoted (no value of these
/// formats needs it); lines end with `\n`.
pub struct CsvWriter<W: Write> {
    csv: ::csv::Writer<W>,
}

impl<W: Write> std::fmt::Debug for CsvWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CsvWriter").finish_non_exhaustive()
    }
}

impl CsvWriter<BufWriter<File>> {
    /// Creates (or truncates) `path` and writes `header`.
    pub fn create(path: impl AsRef<Path>, header: &str) -> Result<Self, CsvError> {
        let path = path.as_ref();
        let err = |source| CsvError::Write {
            path: path.to_owned(),
            source,
        };
        let file = File::create(path).map_err(err)?;
        Self::new(BufWriter::with_capacity(1 << 20, file), header).map_err(err)
    }
}

impl<W: Write> CsvWriter<W> {
    /// A writer into `out` (give it a `BufWriter` or a `Vec`), the `header` line written first
    /// (column names separated by commas, e.g. [`SENSORS_HEADER`]).
    pub fn new(out: W, header: &str) -> io::Result<Self> {
        let mut csv = ::csv::WriterBuilder::new()
            .has_headers(false)
            .quote_style(::csv::QuoteStyle::Never)
            .terminator(::csv::Terminator::Any(b'\n'))
            .buffer_capacity(CSV_BUFFER_BYTES)
            .from_writer(out);
        csv.write_record(header.split(','))?;
        Ok(Self { csv })
    }

    /// A writer of the file kind of `T`, [`CsvRecord::HEADER`] written first.
    pub fn for_record<T: CsvRecord>(out: W) -> io::Result<Self> {
        Self::new(out, T::HEADER)
    }

    /// Appends an `f64` field in its `{}` text ([`F64Text`]).
    #[inline]
    pub fn f64(&mut self, x: f64) -> io::Result<()> {
        Ok(self.csv.write_field(F64Text::new(x).as_bytes())?)
    }

    /// Appends an optional `f64`: empty when `None` (a value this writer does not have).
    #[inline]
    pub fn opt_f64(&mut self, x: Option<f64>) -> io::Result<()> {
        match x {
            Some(x) => self.f64(x),
            None => Ok(self.csv.write_field(b"")?),
        }
    }

    /// Appends an unsigned integer field, in decimal.
    #[inline]
    pub fn u64(&mut self, n: u64) -> io::Result<()> {
        let mut buf = [0u8; 20];
        let mut i = buf.len();
        let mut n = n;
        loop {
            i -= 1;
            buf[i] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        Ok(self.csv.write_field(&buf[i..])?)
    }

    /// Appends a `t_s` field: `sample_time_ns` as exact decimal seconds ([`TimeText`]).
    #[inline]
    pub fn t_s(&mut self, sample_time_ns: u64) -> io::Result<()> {
        Ok(self
            .csv
            .write_field(TimeText::new(sample_time_ns).as_bytes())?)
    }

    /// Ends the row (checks its field count against the header's).
    #[inline]
    pub fn end_row(&mut self) -> io::Result<()> {
        Ok(self.csv.write_record(None::<&[u8]>)?)
    }

    /// Writes the fields of `record` and ends the row.
    #[inline]
    pub fn write<T: CsvRecord + ?Sized>(&mut self, record: &T) -> io::Result<()> {
        record.write_fields(self)?;
        self.end_row()
    }

    /// Writes one sensors row ([`SENSORS_HEADER`]).
    #[inline]
    pub fn write_sensors(&mut self, s: &SensorSample) -> io::Result<()> {
        self.write_sensor_fields(s)?;
        self.end_row()
    }

    fn write_sensor_fields(&mut self, s: &SensorSample) -> io::Result<()> {
        self.t_s(s.sample_time_ns)?;
        self.f64(s.z_m)?;
        self.f64(s.f_em_n)?;
        self.u64(s.seq)
    }

    /// Writes one truth row ([`TRUTH_HEADER`]); `v_f_mps` (which [`PlantTruth`] does not carry)
    /// is written empty when `None`.
    #[inline]
    pub fn write_truth(&mut self, t: &PlantTruth, v_f_mps: Option<f64>) -> io::Result<()> {
        self.write_truth_fields(t, v_f_mps)?;
        self.end_row()
    }

    fn write_truth_fields(&mut self, t: &PlantTruth, v_f_mps: Option<f64>) -> io::Result<()> {
        self.t_s(t.sample_time_ns)?;
        for x in [t.eta_m, t.f_ex_n, t.z_m, t.v_mps, t.f_em_n, t.power_w] {
            self.f64(x)?;
        }
        self.opt_f64(v_f_mps)?;
        self.u64(t.seq)
    }

    /// Writes the estimate columns ([`ESTIMATES_HEADER`]) without ending the row, for files that
    /// append columns of their own (the controller's `--record` adds `v_ref_mps,latency_ns`:
    /// then [`f64`](Self::f64), [`u64`](Self::u64), [`end_row`](Self::end_row)).
    #[inline]
    pub fn estimate_fields(&mut self, e: &Estimate) -> io::Result<()> {
        self.t_s(e.sample_time_ns)?;
        for x in [
            e.f_ex_n,
            e.v_mps,
            e.z_m,
            e.var_f_ex_n2,
            e.var_v_m2ps2,
            e.nis,
        ] {
            self.f64(x)?;
        }
        self.u64(u64::from(e.flags))?;
        self.u64(e.seq)
    }

    /// Writes one estimates row ([`ESTIMATES_HEADER`]).
    #[inline]
    pub fn write_estimate(&mut self, e: &Estimate) -> io::Result<()> {
        self.estimate_fields(e)?;
        self.end_row()
    }

    /// Flushes the buffered rows into the output and flushes it.
    pub fn flush(&mut self) -> io::Result<()> {
        self.csv.flush()
    }

    /// Flushes and returns the output.
    pub fn into_inner(self) -> io::Result<W> {
        self.csv.into_inner().map_err(|e| e.into_error())
    }
}

/// A message with a CSV file kind: its header and its row.
pub trait CsvRecord {
    /// The header line (without the newline).
    const HEADER: &'static str;
    /// The sequence number of the sample, for gap detection (`None`: the payload has none, as
    /// the status heartbeat).
    fn seq(&self) -> Option<u64>;
    /// Writes the fields of the row (not its end).
    fn write_fields<W: Write>(&self, w: &mut CsvWriter<W>) -> io::Result<()>;
}

impl CsvRecord for SensorSample {
    const HEADER: &'static str = SENSORS_HEADER;
    fn seq(&self) -> Option<u64> {
        Some(self.seq)
    }
    fn write_fields<W: Write>(&self, w: &mut CsvWriter<W>) -> io::Result<()> {
        w.write_sensor_fields(self)
    }
}

/// The truth topic carries no `v_f_mps`: the column is written empty.
impl CsvRecord for PlantTruth {
    const HEADER: &'static str = TRUTH_HEADER;
    fn seq(&self) -> Option<u64> {
        Some(self.seq)
    }
    fn write_fields<W: Write>(&self, w: &mut CsvWriter<W>) -> io::Result<()> {
        w.write_truth_fields(self, None)
    }
}

impl CsvRecord for Estimate {
    const HEADER: &'static str = ESTIMATES_HEADER;
    fn seq(&self) -> Option<u64> {
        Some(self.seq)
    }
    fn write_fields<W: Write>(&self, w: &mut CsvWriter<W>) -> io::Result<()> {
        w.estimate_fields(self)
    }
}

/// The status heartbeat, one row per heartbeat: every field of `EstimatorStatus`, in order
/// ([`STATUS_HEADER`]); times in integer nanoseconds, `input_rate_hz` a float.
impl CsvRecord for EstimatorStatus {
    const HEADER: &'static str = STATUS_HEADER;
    fn seq(&self) -> Option<u64> {
        None
    }
    fn write_fields<W: Write>(&self, w: &mut CsvWriter<W>) -> io::Result<()> {
        for n in [
            self.send_time_ns,
            self.uptime_ns,
            self.received,
            self.used,
            self.rejected,
            self.dropped,
            self.gap_filled,
            self.gated,
            self.resets,
            self.published,
            self.last_seq,
            self.last_sample_age_ns,
            self.proc_p50_ns,
            self.proc_p99_ns,
            self.proc_max_ns,
        ] {
            w.u64(n)?;
        }
        w.f64(self.input_rate_hz)?;
        for n in [self.wec_id, self.filter_kind, self.flags, self.wait_mode] {
            w.u64(u64::from(n))?;
        }
        w.u64(self.sample_period_ns)
    }
}
