//! The CSV formats of the project: one definition, shared by the recorder, the controller's
//! `--record` file, the bridge's CSV replay and the offline tools.
//!
//! | file      | header                                                  |
//! |-----------|---------------------------------------------------------|
//! | sensors   | `t_s,z_m,f_em_n,seq` (readers also accept `t_s,z_m,f_em_n`, as written by `wec-sim record`) |
//! | truth     | `t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,seq`         |
//! | estimates | `t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq`     |
//!
//! * `t_s` is `sample_time_ns as f64 * 1e-9` ([`t_s`]); a reader converts it back with
//!   [`sample_time_ns_from_t_s`], exact for sample times below 10^15 ns (11.5 days).
//! * Every `f64` is written with Rust's `{}` Display: the shortest text that parses back to the
//!   same bits, `NaN`, `inf` and `-inf` for non-finite values.
//! * Integers (`seq`, `flags`) are decimal; lines end with `\n`; no quoting, no comments.
//!
//! The writers format into any [`Write`]; they do not allocate (give them a `BufWriter` on the
//! per-sample path). [`SensorsCsvReader`] streams a sensors file row by row with one reused line
//! buffer, reporting each malformed row as a [`CsvError`] that names the file, the line, the
//! column and the value, and goes on with the next row (the bridge's replay); [`read_sensors_csv`]
//! is the strict variant that stops at the first error. `wec-eval batch` reads its sensors
//! through the same reader, and words its errors in its own style from their fields
//! ([`CsvError::column_number`], [`ValueRule`]).

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use wec_messages::{Estimate, PlantTruth, SensorSample};

/// Header of a sensors CSV, as written by the recorder.
pub const SENSORS_HEADER: &str = "t_s,z_m,f_em_n,seq";
/// Header of a sensors CSV without the `seq` column (`wec-sim record`); the row index is the seq.
pub const SENSORS_HEADER_WITHOUT_SEQ: &str = "t_s,z_m,f_em_n";
/// Header of a truth CSV.
pub const TRUTH_HEADER: &str = "t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,seq";
/// Header of an estimates CSV.
pub const ESTIMATES_HEADER: &str = "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq";

/// Longest line a reader accepts, in bytes (a sensors row is < 100 bytes); longer lines are
/// reported as [`CsvError::LineTooLong`] and skipped.
pub const MAX_LINE_BYTES: usize = 4096;

/// The `t_s` column: a sample time in nanoseconds as seconds.
#[inline]
pub fn t_s(sample_time_ns: u64) -> f64 {
    sample_time_ns as f64 * 1e-9
}

/// The inverse of [`t_s`]: seconds to whole nanoseconds (rounded). `None` unless `t_s` is a
/// finite number >= 0 whose nanoseconds fit a `u64` (t_s < 1.8e10 s).
///
/// `sample_time_ns_from_t_s(t_s(ns)) == Some(ns)` for every `ns` < 10^15.
#[inline]
pub fn sample_time_ns_from_t_s(t_s: f64) -> Option<u64> {
    if !(t_s.is_finite() && t_s >= 0.0) {
        return None;
    }
    let ns = (t_s * 1e9).round();
    // 2^64 is exactly representable; anything below it fits.
    (ns < u64::MAX as f64).then_some(ns as u64)
}

/// Writes one sensors row (`t_s,z_m,f_em_n,seq`), newline included.
#[inline]
pub fn write_sensor_row<W: Write + ?Sized>(w: &mut W, s: &SensorSample) -> io::Result<()> {
    writeln!(
        w,
        "{},{},{},{}",
        t_s(s.sample_time_ns),
        s.z_m,
        s.f_em_n,
        s.seq
    )
}

/// Writes one truth row (`t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,seq`), newline included.
#[inline]
pub fn write_truth_row<W: Write + ?Sized>(w: &mut W, t: &PlantTruth) -> io::Result<()> {
    writeln!(
        w,
        "{},{},{},{},{},{},{},{}",
        t_s(t.sample_time_ns),
        t.eta_m,
        t.f_ex_n,
        t.z_m,
        t.v_mps,
        t.f_em_n,
        t.power_w,
        t.seq
    )
}

/// Writes the estimate columns (`t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq`) *without*
/// the newline, for files that append columns of their own (the controller's record adds
/// `,v_ref_mps,latency_ns`).
#[inline]
pub fn write_estimate_fields<W: Write + ?Sized>(w: &mut W, e: &Estimate) -> io::Result<()> {
    write!(
        w,
        "{},{},{},{},{},{},{},{},{}",
        t_s(e.sample_time_ns),
        e.f_ex_n,
        e.v_mps,
        e.z_m,
        e.var_f_ex_n2,
        e.var_v_m2ps2,
        e.nis,
        e.flags,
        e.seq
    )
}

/// Writes one estimates row ([`ESTIMATES_HEADER`]), newline included.
#[inline]
pub fn write_estimate_row<W: Write + ?Sized>(w: &mut W, e: &Estimate) -> io::Result<()> {
    write_estimate_fields(w, e)?;
    w.write_all(b"\n")
}

/// A payload with a CSV format: its header and its row writer.
pub trait CsvRecord {
    /// The header line (without the newline).
    const HEADER: &'static str;
    /// The sequence number of the sample (for gap detection).
    fn seq(&self) -> u64;
    /// Writes the row, newline included.
    fn write_row<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()>;
}

impl CsvRecord for SensorSample {
    const HEADER: &'static str = SENSORS_HEADER;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn write_row<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        write_sensor_row(w, self)
    }
}

impl CsvRecord for PlantTruth {
    const HEADER: &'static str = TRUTH_HEADER;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn write_row<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        write_truth_row(w, self)
    }
}

impl CsvRecord for Estimate {
    const HEADER: &'static str = ESTIMATES_HEADER;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn write_row<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        write_estimate_row(w, self)
    }
}

/// One row of a sensors CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorRow {
    /// Line number in the file (1-based; the header is line 1 unless blank lines precede it).
    pub line: usize,
    /// The `seq` column, or the 0-based index of the data row when the file has no `seq` column
    /// (blank lines are not rows; malformed rows are, so they leave a gap).
    pub seq: u64,
    /// The `t_s` column as read.
    pub t_s: f64,
    /// `t_s` in whole nanoseconds ([`sample_time_ns_from_t_s`]).
    pub sample_time_ns: u64,
    /// The `z_m` column; may be NaN or infinite (an invalid measurement).
    pub z_m: f64,
    /// The `f_em_n` column; may be NaN or infinite (an invalid measurement).
    pub f_em_n: f64,
}

/// Why a CSV file, or one of its rows, could not be read. Every variant names the file and,
/// where there is one, the line.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// The file has no header line.
    #[error("{}: empty file: expected the header `{SENSORS_HEADER}` or `{SENSORS_HEADER_WITHOUT_SEQ}`", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The header is not one of the accepted ones.
    #[error("{}:{line}: header `{found}`: expected `{SENSORS_HEADER}` or `{SENSORS_HEADER_WITHOUT_SEQ}`", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// Its line number.
        line: usize,
        /// The header found (escaped, shortened).
        found: String,
    },
    /// A row has the wrong number of columns.
    #[error("{}:{line}: {found} columns, expected {expected} (`{header}`)", path.display())]
    ColumnCount {
        /// The file.
        path: PathBuf,
        /// The line number.
        line: usize,
        /// Columns found.
        found: usize,
        /// Columns of the header.
        expected: usize,
        /// The header.
        header: &'static str,
    },
    /// A value does not parse or breaks its rule.
    #[error("{}:{line}: column `{column}` = `{value}`: {rule}", path.display())]
    Value {
        /// The file.
        path: PathBuf,
        /// The line number.
        line: usize,
        /// The column name.
        column: &'static str,
        /// The value (escaped, shortened).
        value: String,
        /// The rule it breaks.
        rule: ValueRule,
    },
    /// A line is not UTF-8.
    #[error("{}:{line}: not UTF-8 text", path.display())]
    Encoding {
        /// The file.
        path: PathBuf,
        /// The line number.
        line: usize,
    },
    /// A line is longer than [`MAX_LINE_BYTES`].
    #[error("{}:{line}: line longer than {MAX_LINE_BYTES} bytes", path.display())]
    LineTooLong {
        /// The file.
        path: PathBuf,
        /// The line number.
        line: usize,
    },
}

/// The rule a value of a sensors CSV breaks ([`CsvError::Value`]); displayed as the reader
/// words it. Tools that word their messages differently match on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueRule {
    /// `t_s`: a finite number of seconds >= 0 whose nanoseconds fit a `u64`
    /// ([`sample_time_ns_from_t_s`]).
    Time,
    /// `z_m`, `f_em_n`: a number (`NaN` and `inf` are accepted as invalid measurements).
    Number,
    /// `seq`: a decimal unsigned integer.
    UnsignedInteger,
}

impl ValueRule {
    /// The rule as the reader's messages word it.
    pub fn as_str(self) -> &'static str {
        match self {
            ValueRule::Time => "must be a finite number of seconds >= 0 (and < 1.8e10)",
            ValueRule::Number => {
                "must be a number (NaN and inf are accepted as invalid measurements)"
            }
            ValueRule::UnsignedInteger => "must be an unsigned integer",
        }
    }
}

impl std::fmt::Display for ValueRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl CsvError {
    /// The line the error is about (`None` for file-level errors).
    pub fn line(&self) -> Option<usize> {
        match self {
            CsvError::Io { .. } | CsvError::Empty { .. } => None,
            CsvError::Header { line, .. }
            | CsvError::ColumnCount { line, .. }
            | CsvError::Value { line, .. }
            | CsvError::Encoding { line, .. }
            | CsvError::LineTooLong { line, .. } => Some(*line),
        }
    }

    /// The number (from 1) of the column a [`CsvError::Value`] is about, in
    /// [`SENSORS_HEADER`] (whose first columns are [`SENSORS_HEADER_WITHOUT_SEQ`]); `None` for
    /// the other errors.
    pub fn column_number(&self) -> Option<usize> {
        match self {
            CsvError::Value { column, .. } => SENSORS_HEADER
                .split(',')
                .position(|name| name == *column)
                .map(|i| i + 1),
            _ => None,
        }
    }

    /// True for errors about one row, after which reading can go on with the next row; false
    /// for errors about the file (I/O, missing or wrong header).
    pub fn is_row_error(&self) -> bool {
        matches!(
            self,
            CsvError::ColumnCount { .. }
                | CsvError::Value { .. }
                | CsvError::Encoding { .. }
                | CsvError::LineTooLong { .. }
        )
    }
}

/// A value quoted in an error message: control characters escaped, at most 64 characters.
fn quote(s: &str) -> String {
    const MAX_CHARS: usize = 64;
    let mut out: String = s
        .chars()
        .take(MAX_CHARS)
        .flat_map(char::escape_debug)
        .collect();
    if s.chars().nth(MAX_CHARS).is_some() {
        out.push('…');
    }
    out
}

/// Streams the rows of a sensors CSV ([`SENSORS_HEADER`] or [`SENSORS_HEADER_WITHOUT_SEQ`]).
///
/// [`open`](Self::open) reads and checks the header; each `next()` then yields one data row, or
/// the [`CsvError`] of a malformed one (after which the next call goes on with the next line),
/// or, once, an I/O error after which the iteration ends. Blank lines are skipped, a UTF-8 byte
/// order mark and `\r\n` line ends are accepted, fields may be surrounded by spaces. `z_m` and
/// `f_em_n` may be `NaN`/`inf` (invalid measurements); `t_s` must be a finite number >= 0 and
/// `seq` an unsigned integer. Rows are not checked for increasing time (that is the replayer's
/// business).
///
/// One line buffer is reused: reading a row does not allocate, except to report an error.
pub struct SensorsCsvReader<R = BufReader<File>> {
    path: PathBuf,
    reader: R,
    buf: Vec<u8>,
    line: usize,
    has_seq: bool,
    data_rows: u64,
    done: bool,
}

impl<R> std::fmt::Debug for SensorsCsvReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SensorsCsvReader")
            .field("path", &self.path)
            .field("line", &self.line)
            .field("has_seq", &self.has_seq)
            .finish_non_exhaustive()
    }
}

impl SensorsCsvReader<BufReader<File>> {
    /// Opens `path` and reads its header.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, CsvError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|source| CsvError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_reader(BufReader::with_capacity(1 << 16, file), path)
    }
}

impl<R: BufRead> SensorsCsvReader<R> {
    /// Reads the header from `reader`; `path` names the source in error messages.
    pub fn from_reader(reader: R, path: impl Into<PathBuf>) -> Result<Self, CsvError> {
        let mut this = Self {
            path: path.into(),
            reader,
            buf: Vec::with_capacity(256),
            line: 0,
            has_seq: false,
            data_rows: 0,
            done: false,
        };
        loop {
            match this.read_line() {
                Ok(true) => {}
                Ok(false) => {
                    return Err(CsvError::Empty {
                        path: this.path.clone(),
                    });
                }
                Err(e) => return Err(e),
            }
            let Ok(text) = std::str::from_utf8(&this.buf) else {
                return Err(this.encoding_error());
            };
            let text = text.strip_prefix('\u{feff}').unwrap_or(text);
            if text.trim().is_empty() {
                continue;
            }
            let names = text.split(',').map(str::trim);
            if names.clone().eq(SENSORS_HEADER.split(',')) {
                this.has_seq = true;
            } else if names.eq(SENSORS_HEADER_WITHOUT_SEQ.split(',')) {
                this.has_seq = false;
            } else {
                return Err(CsvError::Header {
                    path: this.path.clone(),
                    line: this.line,
                    found: quote(text),
                });
            }
            return Ok(this);
        }
    }

    /// The file name used in error messages.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True if the file has a `seq` column.
    pub fn has_seq(&self) -> bool {
        self.has_seq
    }

    /// The header this file uses.
    pub fn header(&self) -> &'static str {
        if self.has_seq {
            SENSORS_HEADER
        } else {
            SENSORS_HEADER_WITHOUT_SEQ
        }
    }

    /// The line number of the last line read.
    pub fn line(&self) -> usize {
        self.line
    }

    fn encoding_error(&self) -> CsvError {
        CsvError::Encoding {
            path: self.path.clone(),
            line: self.line,
        }
    }

    fn io_error(&self, source: io::Error) -> CsvError {
        CsvError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// Reads the next line, without its terminator, into `self.buf`. `Ok(false)` at the end.
    fn read_line(&mut self) -> Result<bool, CsvError> {
        self.buf.clear();
        let limit = MAX_LINE_BYTES as u64 + 1;
        let n = match (&mut self.reader)
            .take(limit)
            .read_until(b'\n', &mut self.buf)
        {
            Ok(n) => n,
            Err(e) => return Err(self.io_error(e)),
        };
        if n == 0 {
            return Ok(false);
        }
        self.line += 1;
        if self.buf.last() == Some(&b'\n') {
            self.buf.pop();
        } else if self.buf.len() > MAX_LINE_BYTES {
            // Skip the rest of the over-long line, so the next call reads the next line.
            if let Err(e) = self.reader.skip_until(b'\n') {
                return Err(self.io_error(e));
            }
            return Err(CsvError::LineTooLong {
                path: self.path.clone(),
                line: self.line,
            });
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        Ok(true)
    }

    /// The next row: `None` at the end of the file (or after an I/O error was returned).
    pub fn next_row(&mut self) -> Option<Result<SensorRow, CsvError>> {
        if self.done {
            return None;
        }
        loop {
            match self.read_line() {
                Ok(true) => {}
                Ok(false) => {
                    self.done = true;
                    return None;
                }
                Err(e) => {
                    if e.is_row_error() {
                        self.data_rows += 1;
                    } else {
                        self.done = true;
                    }
                    return Some(Err(e));
                }
            }
            let Ok(text) = std::str::from_utf8(&self.buf) else {
                self.data_rows += 1;
                return Some(Err(self.encoding_error()));
            };
            if text.trim().is_empty() {
                continue;
            }
            let index = self.data_rows;
            self.data_rows += 1;
            return Some(self.parse_row(text, index));
        }
    }

    fn parse_row(&self, text: &str, index: u64) -> Result<SensorRow, CsvError> {
        let expected = if self.has_seq { 4 } else { 3 };
        let mut fields = [""; 4];
        let mut found = 0;
        for field in text.split(',') {
            if let Some(slot) = fields.get_mut(found) {
                *slot = field.trim();
            }
            found += 1;
        }
        if found != expected {
            return Err(CsvError::ColumnCount {
                path: self.path.clone(),
                line: self.line,
                found,
                expected,
                header: self.header(),
            });
        }
        let invalid = |column: &'static str, value: &str, rule: ValueRule| CsvError::Value {
            path: self.path.clone(),
            line: self.line,
            column,
            value: quote(value),
            rule,
        };
        let number = |column: &'static str, value: &str| {
            value
                .parse::<f64>()
                .map_err(|_| invalid(column, value, ValueRule::Number))
        };
        let t_s = fields[0].parse::<f64>().ok();
        let sample_time_ns = t_s
            .and_then(sample_time_ns_from_t_s)
            .ok_or_else(|| invalid("t_s", fields[0], ValueRule::Time))?;
        let z_m = number("z_m", fields[1])?;
        let f_em_n = number("f_em_n", fields[2])?;
        let seq = if self.has_seq {
            fields[3]
                .parse::<u64>()
                .map_err(|_| invalid("seq", fields[3], ValueRule::UnsignedInteger))?
        } else {
            index
        };
        Ok(SensorRow {
            line: self.line,
            seq,
            t_s: t_s.unwrap_or_default(),
            sample_time_ns,
            z_m,
            f_em_n,
        })
    }
}

impl<R: BufRead> Iterator for SensorsCsvReader<R> {
    type Item = Result<SensorRow, CsvError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_row()
    }
}

/// Reads a whole sensors CSV, failing at the first malformed row (whose error names the file,
/// the line, the column and the value). For a replay that skips malformed rows, iterate a
/// [`SensorsCsvReader`] instead.
pub fn read_sensors_csv(path: impl AsRef<Path>) -> Result<Vec<SensorRow>, CsvError> {
    SensorsCsvReader::open(path)?.collect()
}

/// [`read_sensors_csv`] on text in memory; `origin` names it in error messages.
pub fn parse_sensors_csv(
    text: &str,
    origin: impl Into<PathBuf>,
) -> Result<Vec<SensorRow>, CsvError> {
    SensorsCsvReader::from_reader(text.as_bytes(), origin)?.collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(seq: u64, sample_time_ns: u64, z_m: f64, f_em_n: f64) -> SensorSample {
        SensorSample {
            seq,
            sample_time_ns,
            z_m,
            f_em_n,
            ..Default::default()
        }
    }

    fn sensors_file(samples: &[SensorSample]) -> String {
        let mut out = Vec::new();
        writeln!(out, "{SENSORS_HEADER}").unwrap();
        for s in samples {
            write_sensor_row(&mut out, s).unwrap();
        }
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn rows_have_the_documented_columns() {
        let mut out = Vec::new();
        write_sensor_row(&mut out, &sample(7, 1_500_000_000, 0.25, -1e5)).unwrap();
        assert_eq!(out, b"1.5,0.25,-100000,7\n");

        let truth = PlantTruth {
            seq: 3,
            sample_time_ns: 2_000_000,
            eta_m: 1.0,
            f_ex_n: 2.0,
            z_m: 3.0,
            v_mps: 4.0,
            f_em_n: 5.0,
            power_w: 6.5,
            ..Default::default()
        };
        let mut out = Vec::new();
        write_truth_row(&mut out, &truth).unwrap();
        assert_eq!(out, b"0.002,1,2,3,4,5,6.5,3\n");
        assert_eq!(TRUTH_HEADER.split(',').count(), 8);

        let estimate = Estimate {
            seq: 9,
            sample_time_ns: 1_000,
            f_ex_n: 1.25,
            v_mps: -0.5,
            z_m: f64::NAN,
            var_f_ex_n2: 1e6,
            var_v_m2ps2: 1e-6,
            nis: f64::INFINITY,
            flags: 0x21,
            ..Default::default()
        };
        let mut out = Vec::new();
        write_estimate_row(&mut out, &estimate).unwrap();
        // t_s is `ns as f64 * 1e-9`, the product's rounding shows
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "0.0000010000000000000002,1.25,-0.5,NaN,1000000,0.000001,inf,33,9\n"
        );
        assert_eq!(ESTIMATES_HEADER.split(',').count(), 9);
    }

    #[test]
    fn sensors_round_trip_bit_exactly() {
        let samples = [
            sample(0, 0, 0.1, -0.0),
            sample(1, 100_000, -1.234_567_890_123_456_7e-300, 6.02e23),
            sample(5, 999_999_999_999_999, f64::NAN, f64::NEG_INFINITY),
            sample(u64::MAX, 123_456_789, f64::MIN_POSITIVE, f64::MAX),
        ];
        let rows = parse_sensors_csv(&sensors_file(&samples), "mem.csv").unwrap();
        assert_eq!(rows.len(), samples.len());
        for (row, s) in rows.iter().zip(&samples) {
            assert_eq!(row.seq, s.seq);
            assert_eq!(row.sample_time_ns, s.sample_time_ns);
            assert_eq!(row.z_m.to_bits(), s.z_m.to_bits());
            assert_eq!(row.f_em_n.to_bits(), s.f_em_n.to_bits());
        }
        assert_eq!(rows[0].line, 2);
    }

    #[test]
    fn file_without_seq_column_numbers_rows_from_zero() {
        let text = "t_s,z_m,f_em_n\n0,1,2\n\n0.001,3,4\r\n0.002,bad,6\n0.003,7,8";
        let rows: Vec<_> = SensorsCsvReader::from_reader(text.as_bytes(), "sim.csv")
            .unwrap()
            .collect();
        assert_eq!(rows.len(), 4);
        let ok = |i: usize| rows[i].as_ref().unwrap();
        assert_eq!((ok(0).seq, ok(0).line), (0, 2));
        assert_eq!((ok(1).seq, ok(1).line, ok(1).z_m), (1, 4, 3.0));
        // the malformed row keeps its index: the next row is seq 3
        let e = rows[2].as_ref().unwrap_err();
        assert_eq!(e.line(), Some(5));
        assert_eq!((ok(3).seq, ok(3).sample_time_ns), (3, 3_000_000));
    }

    #[test]
    fn errors_name_file_line_column_and_value() {
        let text = "\u{feff}t_s, z_m ,f_em_n,seq\n0,1,2,0\n-1,1,2,1\n0.1,x\u{7},2,2\n0.2,1,2\n0.3,1,2,-4\n0.4,nan,INF,5\n";
        let mut reader = SensorsCsvReader::from_reader(text.as_bytes(), "data/s.csv").unwrap();
        assert!(reader.has_seq());
        assert!(reader.next().unwrap().is_ok());
        let msgs: Vec<String> = reader
            .by_ref()
            .take(4)
            .map(|r| r.unwrap_err().to_string())
            .collect();
        assert_eq!(
            msgs,
            [
                "data/s.csv:3: column `t_s` = `-1`: must be a finite number of seconds >= 0 (and < 1.8e10)",
                "data/s.csv:4: column `z_m` = `x\\u{7}`: must be a number (NaN and inf are accepted as invalid measurements)",
                "data/s.csv:5: 3 columns, expected 4 (`t_s,z_m,f_em_n,seq`)",
                "data/s.csv:6: column `seq` = `-4`: must be an unsigned integer",
            ]
        );
        let last = reader.next().unwrap().unwrap();
        assert!(last.z_m.is_nan() && last.f_em_n == f64::INFINITY);
        assert!(reader.next().is_none());
        assert!(reader.next().is_none());
    }

    #[test]
    fn value_errors_give_their_column_number_and_rule() {
        let text = "t_s,z_m,f_em_n\n0,x,1\n";
        let e = parse_sensors_csv(text, "n.csv").unwrap_err();
        assert_eq!((e.line(), e.column_number()), (Some(2), Some(2)));
        assert!(matches!(
            e,
            CsvError::Value {
                rule: ValueRule::Number,
                ..
            }
        ));
        let e = parse_sensors_csv("t_s,z_m,f_em_n,seq\n0,1,2,x\n", "n.csv").unwrap_err();
        assert_eq!(e.column_number(), Some(4));
        let e = parse_sensors_csv("t_s,z_m,f_em_n\n0,1\n", "n.csv").unwrap_err();
        assert_eq!(e.column_number(), None);
    }

    #[test]
    fn strict_reader_stops_at_the_first_bad_row() {
        let e = parse_sensors_csv("t_s,z_m,f_em_n\n0,1,2\n0.1,1,2,3\n", "f.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:3: 4 columns, expected 3 (`t_s,z_m,f_em_n`)"
        );
    }

    #[test]
    fn file_level_errors() {
        let e = parse_sensors_csv("", "e.csv").unwrap_err();
        assert!(e.to_string().starts_with("e.csv: empty file"), "{e}");
        let e = parse_sensors_csv("\n\ntime,z\n", "h.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "h.csv:3: header `time,z`: expected `t_s,z_m,f_em_n,seq` or `t_s,z_m,f_em_n`"
        );
        let e = read_sensors_csv("/nonexistent/x.csv").unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/x.csv: "), "{e}");
        let bytes: &[u8] = b"t_s,z_m,f_em_n\n0,\xff,1\n0,1,2\n";
        let rows: Vec<_> = SensorsCsvReader::from_reader(bytes, "b.csv")
            .unwrap()
            .collect();
        assert_eq!(
            rows[0].as_ref().unwrap_err().to_string(),
            "b.csv:2: not UTF-8 text"
        );
        assert_eq!(rows[1].as_ref().unwrap().seq, 1);
    }

    #[test]
    fn over_long_lines_are_skipped() {
        let long = "9".repeat(MAX_LINE_BYTES * 3);
        let text = format!("t_s,z_m,f_em_n\n{long}\n0,1,2\n");
        let rows: Vec<_> = SensorsCsvReader::from_reader(text.as_bytes(), "l.csv")
            .unwrap()
            .collect();
        assert_eq!(rows.len(), 2);
        assert!(matches!(
            rows[0],
            Err(CsvError::LineTooLong { line: 2, .. })
        ));
        assert_eq!(rows[1].as_ref().unwrap().line, 3);
    }

    proptest! {
        #[test]
        fn t_s_round_trips_below_1e15_ns(ns in 0u64..1_000_000_000_000_000) {
            prop_assert_eq!(sample_time_ns_from_t_s(t_s(ns)), Some(ns));
        }

        #[test]
        fn any_sensor_sample_round_trips(seq: u64, ns in 0u64..1_000_000_000_000_000, z: u64, f: u64) {
            let s = sample(seq, ns, f64::from_bits(z), f64::from_bits(f));
            let rows = parse_sensors_csv(&sensors_file(&[s]), "p.csv").unwrap();
            prop_assert_eq!(rows.len(), 1);
            prop_assert_eq!((rows[0].seq, rows[0].sample_time_ns), (seq, ns));
            // NaN payloads are not preserved by text; everything else is bit-exact
            if s.z_m.is_nan() { prop_assert!(rows[0].z_m.is_nan()) } else { prop_assert_eq!(rows[0].z_m.to_bits(), z) }
            if s.f_em_n.is_nan() { prop_assert!(rows[0].f_em_n.is_nan()) } else { prop_assert_eq!(rows[0].f_em_n.to_bits(), f) }
        }

        #[test]
        fn reader_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
            let mut text = b"t_s,z_m,f_em_n,seq\n".to_vec();
            text.extend_from_slice(&bytes);
            if let Ok(reader) = SensorsCsvReader::from_reader(&text[..], "fuzz.csv") {
                for row in reader.take(1000) {
                    let _ = row.map_err(|e| e.to_string());
                }
            }
            let _ = SensorsCsvReader::from_reader(&bytes[..], "fuzz.csv");
        }
    }
}
