//! The readers: one [`CsvReader`] on `csv::Reader`, streaming rows of one file kind
//! ([`Sensors`], [`Truth`], [`Estimates`]) with their columns found by header name.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, Read};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use super::error::quote;
use super::{
    CsvError, ESTIMATES_HEADER, MAX_LINE_BYTES, SENSORS_HEADER, TRUTH_HEADER, ValueRule, parse_t_s,
};

/// A column of a file kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// Its name in the header.
    pub name: &'static str,
    /// Whether a file must have it (an optional column may be absent, or present with empty
    /// values: a writer that lacks the value).
    pub required: bool,
}

const fn req(name: &'static str) -> Column {
    Column {
        name,
        required: true,
    }
}

const fn opt(name: &'static str) -> Column {
    Column {
        name,
        required: false,
    }
}

/// A file kind: its columns and how a row is read.
pub trait FileKind {
    /// What the file is, in messages (`sensors`).
    const NAME: &'static str;
    /// The header its writers write.
    const HEADER: &'static str;
    /// Its columns (in [`HEADER`](Self::HEADER) order); a reader finds them by name, in any
    /// order, among other columns (which it ignores).
    const COLUMNS: &'static [Column];
    /// A row.
    type Row;
    /// Reads a row; `index` counts the data rows from 0 (malformed ones included).
    fn row(fields: &Fields<'_>, index: u64) -> Result<Self::Row, CsvError>;
}

/// The sensors file ([`SENSORS_HEADER`]); `seq` is optional (older `wec-sim record` files have
/// none: the data row index is the seq).
#[derive(Debug, Clone, Copy)]
pub enum Sensors {}

/// One row of a sensors CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorRow {
    /// Line number in the file (1-based).
    pub line: usize,
    /// The `seq` column, or the 0-based index of the data row when the file has no `seq`
    /// column (blank lines are not rows; malformed rows are, so they leave a gap).
    pub seq: u64,
    /// `t_s` as an `f64` (the nearest to its text).
    pub t_s: f64,
    /// `t_s` in whole nanoseconds ([`parse_t_s`]).
    pub sample_time_ns: u64,
    /// The `z_m` column; may be NaN or infinite (an invalid measurement).
    pub z_m: f64,
    /// The `f_em_n` column; may be NaN or infinite (an invalid measurement).
    pub f_em_n: f64,
}

impl FileKind for Sensors {
    const NAME: &'static str = "sensors";
    const HEADER: &'static str = SENSORS_HEADER;
    const COLUMNS: &'static [Column] = &[req("t_s"), req("z_m"), req("f_em_n"), opt("seq")];
    type Row = SensorRow;
    fn row(f: &Fields<'_>, index: u64) -> Result<SensorRow, CsvError> {
        let (t_s, sample_time_ns) = f.time(0)?;
        Ok(SensorRow {
            line: f.line,
            t_s,
            sample_time_ns,
            z_m: f.f64(1)?,
            f_em_n: f.f64(2)?,
            seq: f.opt_u64(3)?.unwrap_or(index),
        })
    }
}

/// The truth file ([`TRUTH_HEADER`]); `t_s`, `f_ex_n` and `v_mps` are required, the others
/// optional (older files lack `seq` or `v_f_mps`; `wec-record --topic truth` writes `v_f_mps`
/// empty, the truth topic does not carry it).
#[derive(Debug, Clone, Copy)]
pub enum Truth {}

/// One row of a truth CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// Line number in the file (1-based).
    pub line: usize,
    /// `t_s` as an `f64`.
    pub t_s: f64,
    /// `t_s` in whole nanoseconds.
    pub sample_time_ns: u64,
    /// Surface elevation at the buoy, m.
    pub eta_m: Option<f64>,
    /// True excitation force, N.
    pub f_ex_n: f64,
    /// True heave displacement, m.
    pub z_m: Option<f64>,
    /// True heave velocity, m/s.
    pub v_mps: f64,
    /// True generator force, N.
    pub f_em_n: Option<f64>,
    /// Electrical power into the load, W.
    pub power_w: Option<f64>,
    /// Vertical velocity of the water surface, m/s.
    pub v_f_mps: Option<f64>,
    /// Sequence number.
    pub seq: Option<u64>,
}

impl FileKind for Truth {
    const NAME: &'static str = "truth";
    const HEADER: &'static str = TRUTH_HEADER;
    const COLUMNS: &'static [Column] = &[
        req("t_s"),
        opt("eta_m"),
        req("f_ex_n"),
        opt("z_m"),
        req("v_mps"),
        opt("f_em_n"),
        opt("power_w"),
        opt("v_f_mps"),
        opt("seq"),
    ];
    type Row = TruthRow;
    fn row(f: &Fields<'_>, _index: u64) -> Result<TruthRow, CsvError> {
        let (t_s, sample_time_ns) = f.time(0)?;
        Ok(TruthRow {
            line: f.line,
            t_s,
            sample_time_ns,
            eta_m: f.opt_f64(1)?,
            f_ex_n: f.f64(2)?,
            z_m: f.opt_f64(3)?,
            v_mps: f.f64(4)?,
            f_em_n: f.opt_f64(5)?,
            power_w: f.opt_f64(6)?,
            v_f_mps: f.opt_f64(7)?,
            seq: f.opt_u64(8)?,
        })
    }
}

/// The estimates file ([`ESTIMATES_HEADER`]), every column required (the controller's
/// `--record` file is one, with its extra columns ignored).
#[derive(Debug, Clone, Copy)]
pub enum Estimates {}

/// One row of an estimates CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateRow {
    /// Line number in the file (1-based).
    pub line: usize,
    /// `t_s` as an `f64`.
    pub t_s: f64,
    /// `t_s` in whole nanoseconds.
    pub sample_time_ns: u64,
    /// Estimated excitation force, N.
    pub f_ex_n: f64,
    /// Estimated heave velocity, m/s.
    pub v_mps: f64,
    /// Estimated heave displacement, m.
    pub z_m: f64,
    /// Variance of `f_ex_n`, N^2.
    pub var_f_ex: f64,
    /// Variance of `v_mps`, m^2/s^2.
    pub var_v: f64,
    /// Normalized innovation squared.
    pub nis: f64,
    /// `ESTIMATE_*` flags.
    pub flags: u32,
    /// Sequence number (of the sensor sample).
    pub seq: u64,
}

impl FileKind for Estimates {
    const NAME: &'static str = "estimates";
    const HEADER: &'static str = ESTIMATES_HEADER;
    const COLUMNS: &'static [Column] = &[
        req("t_s"),
        req("f_ex_n"),
        req("v_mps"),
        req("z_m"),
        req("var_f_ex"),
        req("var_v"),
        req("nis"),
        req("flags"),
        req("seq"),
    ];
    type Row = EstimateRow;
    fn row(f: &Fields<'_>, _index: u64) -> Result<EstimateRow, CsvError> {
        let (t_s, sample_time_ns) = f.time(0)?;
        let flags = f.u64(7)?;
        Ok(EstimateRow {
            line: f.line,
            t_s,
            sample_time_ns,
            f_ex_n: f.f64(1)?,
            v_mps: f.f64(2)?,
            z_m: f.f64(3)?,
            var_f_ex: f.f64(4)?,
            var_v: f.f64(5)?,
            nis: f.f64(6)?,
            flags: u32::try_from(flags).map_err(|_| f.invalid(7, ValueRule::UnsignedInteger))?,
            seq: f.u64(8)?,
        })
    }
}

/// The fields of one row, by column of the file kind (the index into
/// [`FileKind::COLUMNS`]).
#[derive(Debug)]
pub struct Fields<'a> {
    path: &'a Path,
    /// The row's line number.
    pub line: usize,
    record: &'a ::csv::ByteRecord,
    columns: &'static [Column],
    index: &'a [Option<usize>],
}

impl Fields<'_> {
    /// The text of column `c`, `None` if the file has no such column.
    pub fn text(&self, c: usize) -> Result<Option<&str>, CsvError> {
        let Some(i) = self.index[c] else {
            return Ok(None);
        };
        let bytes = self.record.get(i).unwrap_or_default();
        std::str::from_utf8(bytes)
            .map(Some)
            .map_err(|_| CsvError::Encoding {
                path: self.path.to_owned(),
                line: self.line,
            })
    }

    fn required(&self, c: usize) -> Result<&str, CsvError> {
        // A required column is in the header (checked when the file was opened).
        Ok(self.text(c)?.unwrap_or_default())
    }

    /// The error for the value of column `c`.
    pub fn invalid(&self, c: usize, rule: ValueRule) -> CsvError {
        let i = self.index[c].unwrap_or_default();
        let text = self.record.get(i).unwrap_or_default();
        CsvError::Value {
            path: self.path.to_owned(),
            line: self.line,
            column: i + 1,
            name: self.columns[c].name,
            value: quote(&String::from_utf8_lossy(text)),
            rule,
        }
    }

    /// Column `c` as a time: (`f64` seconds, nanoseconds).
    pub fn time(&self, c: usize) -> Result<(f64, u64), CsvError> {
        let text = self.required(c)?;
        match parse_t_s(text) {
            Some(ns) => Ok((text.parse().unwrap_or(ns as f64 * 1e-9), ns)),
            None => Err(self.invalid(c, ValueRule::Time)),
        }
    }

    /// Column `c` as an `f64`.
    pub fn f64(&self, c: usize) -> Result<f64, CsvError> {
        self.required(c)?
            .parse()
            .map_err(|_| self.invalid(c, ValueRule::Number))
    }

    /// Column `c` as an `f64`, `None` if the column is absent or the value empty.
    pub fn opt_f64(&self, c: usize) -> Result<Option<f64>, CsvError> {
        match self.text(c)? {
            None | Some("") => Ok(None),
            Some(t) => t
                .parse()
                .map(Some)
                .map_err(|_| self.invalid(c, ValueRule::Number)),
        }
    }

    /// Column `c` as a decimal unsigned integer.
    pub fn u64(&self, c: usize) -> Result<u64, CsvError> {
        parse_unsigned(self.required(c)?).ok_or_else(|| self.invalid(c, ValueRule::UnsignedInteger))
    }

    /// Column `c` as a decimal unsigned integer, `None` if the column is absent or the value
    /// empty.
    pub fn opt_u64(&self, c: usize) -> Result<Option<u64>, CsvError> {
        match self.text(c)? {
            None | Some("") => Ok(None),
            Some(t) => parse_unsigned(t)
                .map(Some)
                .ok_or_else(|| self.invalid(c, ValueRule::UnsignedInteger)),
        }
    }
}

/// Decimal digits only (`u64::from_str` would also take a `+`).
fn parse_unsigned(text: &str) -> Option<u64> {
    if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    text.parse().ok()
}

/// The reader settings of every file: no quoting (no value needs it, and a stray `"` must not
/// swallow the rest of the file), fields trimmed, rows of any length (checked here, with the
/// line in the message), `\n` or `\r\n` line ends, a UTF-8 byte order mark skipped.
fn builder() -> ::csv::ReaderBuilder {
    let mut b = ::csv::ReaderBuilder::new();
    b.has_headers(false)
        .flexible(true)
        .quoting(false)
        .trim(::csv::Trim::All)
        .buffer_capacity(1 << 16);
    b
}

fn is_blank(record: &::csv::ByteRecord) -> bool {
    record.iter().all(<[u8]>::is_empty) && record.len() <= 1
}

/// The input of a reader, noting where its lines end: `csv` numbers records, not lines (it
/// skips blank lines without counting them), so the line of a record is found from its byte
/// offset and the newlines before it.
struct Lines<R> {
    inner: R,
    /// Bytes read so far.
    offset: u64,
    /// Offsets of the newlines read but not yet passed by a record.
    newlines: VecDeque<u64>,
    /// Newlines passed.
    passed: usize,
}

impl<R: Read> Read for Lines<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        for (i, _) in buf[..n].iter().enumerate().filter(|(_, b)| **b == b'\n') {
            self.newlines.push_back(self.offset + i as u64);
        }
        self.offset += n as u64;
        Ok(n)
    }
}

impl<R> Lines<R> {
    fn new(inner: R) -> Self {
        Self {
            inner,
            offset: 0,
            newlines: VecDeque::with_capacity(1024),
            passed: 0,
        }
    }

    /// The line number (from 1) of the record that ends at byte `end` (records come in order,
    /// one line each: no quoting): 1 + the newlines before it, not counting its own.
    fn line_ending_at(&mut self, end: u64) -> usize {
        let mut own = false;
        while let Some(&nl) = self.newlines.front() {
            if nl >= end {
                break;
            }
            self.newlines.pop_front();
            self.passed += 1;
            own = nl + 1 == end;
        }
        self.passed + 1 - usize::from(own)
    }
}

/// The line of the record just read.
fn line_of<R: Read>(csv: &mut ::csv::Reader<Lines<R>>) -> usize {
    let end = csv.position().byte();
    csv.get_mut().line_ending_at(end)
}

fn io_error(path: &Path, e: ::csv::Error) -> CsvError {
    CsvError::Io {
        path: path.to_owned(),
        source: io::Error::from(e),
    }
}

/// Streams the rows of a CSV file of kind `K` ([`SensorsCsvReader`], [`TruthCsvReader`],
/// [`EstimatesCsvReader`]).
///
/// [`open`](Self::open) reads the header and finds the columns of `K` by name (in any order;
/// other columns are ignored; a missing required column is a [`CsvError::Header`]). Each
/// [`next_row`](Self::next_row) then yields one data row, or the [`CsvError`] of a malformed one
/// (after which the next call goes on with the next line), or, once, an I/O error after which
/// the iteration ends. Blank lines are skipped, a UTF-8 byte order mark and `\r\n` line ends are
/// accepted, fields may be surrounded by spaces. Rows are not checked against each other
/// (increasing time is the business of the tool that reads them).
///
/// One record buffer is reused: reading a row does not allocate, except to report an error.
pub struct CsvReader<K: FileKind, R = File> {
    path: PathBuf,
    csv: ::csv::Reader<Lines<R>>,
    record: ::csv::ByteRecord,
    header: String,
    header_len: usize,
    index: Vec<Option<usize>>,
    data_rows: u64,
    line: usize,
    done: bool,
    kind: PhantomData<K>,
}

/// The sensors reader.
pub type SensorsCsvReader<R = File> = CsvReader<Sensors, R>;
/// The truth reader.
pub type TruthCsvReader<R = File> = CsvReader<Truth, R>;
/// The estimates reader.
pub type EstimatesCsvReader<R = File> = CsvReader<Estimates, R>;

impl<K: FileKind, R> std::fmt::Debug for CsvReader<K, R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CsvReader")
            .field("kind", &K::NAME)
            .field("path", &self.path)
            .field("header", &self.header)
            .field("line", &self.line)
            .finish_non_exhaustive()
    }
}

impl<K: FileKind> CsvReader<K, File> {
    /// Opens `path` and reads its header.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, CsvError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|source| CsvError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_reader(file, path)
    }
}

impl<K: FileKind, R: Read> CsvReader<K, R> {
    /// Reads the header from `reader`; `path` names the source in error messages.
    pub fn from_reader(reader: R, path: impl Into<PathBuf>) -> Result<Self, CsvError> {
        let path = path.into();
        let mut csv = builder().from_reader(Lines::new(reader));
        let mut record = ::csv::ByteRecord::new();
        loop {
            match csv.read_byte_record(&mut record) {
                Ok(true) if is_blank(&record) => continue,
                Ok(true) => break,
                Ok(false) => {
                    return Err(CsvError::Empty {
                        path,
                        expected: K::HEADER,
                    });
                }
                Err(e) => return Err(io_error(&path, e)),
            }
        }
        let line = line_of(&mut csv);
        let names: Vec<String> = record
            .iter()
            .map(|n| String::from_utf8_lossy(n).into_owned())
            .collect();
        let header = names.join(",");
        let mut index = Vec::with_capacity(K::COLUMNS.len());
        for column in K::COLUMNS {
            let i = names.iter().position(|n| n == column.name);
            if i.is_none() && column.required {
                let optional: Vec<String> = K::COLUMNS
                    .iter()
                    .filter(|c| !c.required)
                    .map(|c| format!("`{}`", c.name))
                    .collect();
                let optional = match optional.len() {
                    0 => String::new(),
                    _ => format!(", {} optional", optional.join(", ")),
                };
                return Err(CsvError::Header {
                    found: quote(&header),
                    path,
                    line,
                    problem: format!(
                        "no column `{}`: a {} file has the columns `{}` (found by name{optional})",
                        column.name,
                        K::NAME,
                        K::HEADER
                    ),
                });
            }
            index.push(i);
        }
        Ok(Self {
            path,
            csv,
            record,
            header_len: names.len(),
            header: quote(&header),
            index,
            data_rows: 0,
            line,
            done: false,
            kind: PhantomData,
        })
    }

    /// The file name used in error messages.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header of the file (as read, trimmed).
    pub fn header(&self) -> &str {
        &self.header
    }

    /// Whether the file has column `name` of the kind.
    pub fn has_column(&self, name: &str) -> bool {
        K::COLUMNS
            .iter()
            .zip(&self.index)
            .any(|(c, i)| c.name == name && i.is_some())
    }

    /// The number (from 1) of column `name` of the kind in this file.
    pub fn column_number(&self, name: &str) -> Option<usize> {
        K::COLUMNS
            .iter()
            .zip(&self.index)
            .find(|(c, _)| c.name == name)
            .and_then(|(_, i)| i.map(|i| i + 1))
    }

    /// The line number of the last line read.
    pub fn line(&self) -> usize {
        self.line
    }

    /// The next row: `None` at the end of the file (or after an I/O error was returned).
    pub fn next_row(&mut self) -> Option<Result<K::Row, CsvError>> {
        if self.done {
            return None;
        }
        loop {
            match self.csv.read_byte_record(&mut self.record) {
                Ok(true) => {}
                Ok(false) => {
                    self.done = true;
                    return None;
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(io_error(&self.path, e)));
                }
            }
            if is_blank(&self.record) {
                continue;
            }
            self.line = line_of(&mut self.csv);
            let index = self.data_rows;
            self.data_rows += 1;
            return Some(self.parse_row(index));
        }
    }

    fn parse_row(&self, index: u64) -> Result<K::Row, CsvError> {
        if self.record.as_slice().len() > MAX_LINE_BYTES {
            return Err(CsvError::LineTooLong {
                path: self.path.clone(),
                line: self.line,
            });
        }
        if self.record.len() != self.header_len {
            return Err(CsvError::ColumnCount {
                path: self.path.clone(),
                line: self.line,
                found: self.record.len(),
                expected: self.header_len,
                header: self.header.clone(),
            });
        }
        K::row(
            &Fields {
                path: &self.path,
                line: self.line,
                record: &self.record,
                columns: K::COLUMNS,
                index: &self.index,
            },
            index,
        )
    }
}

impl<R: Read> CsvReader<Sensors, R> {
    /// True if the file has a `seq` column.
    pub fn has_seq(&self) -> bool {
        self.has_column("seq")
    }
}

impl<K: FileKind, R: Read> Iterator for CsvReader<K, R> {
    type Item = Result<K::Row, CsvError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_row()
    }
}

/// Reads a whole sensors CSV, failing at the first malformed row. For a replay that skips
/// malformed rows, iterate a [`SensorsCsvReader`] instead.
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

/// Reads a whole truth CSV, failing at the first malformed row.
pub fn read_truth_csv(path: impl AsRef<Path>) -> Result<Vec<TruthRow>, CsvError> {
    TruthCsvReader::open(path)?.collect()
}

/// Reads a whole estimates CSV, failing at the first malformed row.
pub fn read_estimates_csv(path: impl AsRef<Path>) -> Result<Vec<EstimateRow>, CsvError> {
    EstimatesCsvReader::open(path)?.collect()
}

/// A CSV file as text: the header's names and each row's fields, with the readers' settings
/// (blank lines and `#` comment lines skipped, fields trimmed, no quoting). For tools and tests
/// that compare files textually.
pub fn read_table(path: impl AsRef<Path>) -> Result<(Vec<String>, Vec<Vec<String>>), CsvError> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|source| CsvError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut csv = builder().comment(Some(b'#')).from_reader(file);
    let mut rows = Vec::new();
    for record in csv.records() {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line() as usize);
                return Err(match e.kind() {
                    ::csv::ErrorKind::Utf8 { .. } => CsvError::Encoding {
                        path: path.to_owned(),
                        line,
                    },
                    _ => io_error(path, e),
                });
            }
        };
        if record.iter().all(str::is_empty) && record.len() <= 1 {
            continue;
        }
        rows.push(record.iter().map(str::to_owned).collect::<Vec<_>>());
    }
    if rows.is_empty() {
        return Err(CsvError::File {
            path: path.to_owned(),
            rule: "empty file: no header".into(),
        });
    }
    let header = rows.remove(0);
    Ok((header, rows))
}
