//! The CSV files of the batch tool: the sensors it reads, the truth it scores against, the
//! estimates it writes. The sensors are read by the recorder's reader
//! ([`wec_formats::SensorsCsvReader`], the one definition of that format, which the bridge
//! replays); the truth and estimates readers are the batch tool's own.
//!
//! | file      | header                                                   |
//! |-----------|----------------------------------------------------------|
//! | sensors   | `t_s,z_m,f_em_n` or `t_s,z_m,f_em_n,seq` (without `seq`, the row index is the seq) |
//! | truth     | any columns that include `t_s`, `f_ex_n` and `v_mps`, found by name (`wec-sim record`'s `truth.csv`, the recorder's) |
//! | estimates | `t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq`      |
//!
//! Every `f64` is written with Rust's `{}` Display, the shortest text that parses back to the
//! same bits; integers are decimal. Fields may be padded with spaces, lines may end in `\r\n`,
//! blank lines are skipped. Every error names the file and the line, and a bad value its column.
//! `NaN` and `inf` parse as numbers in `z_m` and `f_em_n`: the estimator rejects such a sample
//! and predicts through it (flag `SAMPLE_REJECTED` in the estimates), as the daemon does.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use wec_formats::csv::{
    MAX_LINE_BYTES, SENSORS_HEADER, SENSORS_HEADER_WITHOUT_SEQ, SensorsCsvReader, ValueRule,
};
use wec_messages::Estimate;

/// Header of the estimates CSV.
pub const ESTIMATES_HEADER: &str = wec_formats::csv::ESTIMATES_HEADER;
/// The columns a truth CSV must have (by name, in any order, among others).
pub const TRUTH_COLUMNS: [&str; 3] = ["t_s", "f_ex_n", "v_mps"];

/// A CSV file that cannot be read, parsed or written. Displayed on one line.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file could not be created or written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The first line is not a header the reader knows.
    #[error("{}: line {line}: header `{found}`: {rule}", path.display())]
    Header {
        path: PathBuf,
        line: usize,
        found: String,
        rule: String,
    },
    /// A row with the wrong number of fields.
    #[error("{}: line {line}: {found} columns: must have {expected} ({header})", path.display())]
    Columns {
        path: PathBuf,
        line: usize,
        found: usize,
        expected: usize,
        header: String,
    },
    /// A field that does not parse or breaks a rule (column numbers from 1).
    #[error("{}: line {line}, column {column} (`{name}`): `{value}`: {rule}", path.display())]
    Value {
        path: PathBuf,
        line: usize,
        column: usize,
        name: String,
        value: String,
        rule: String,
    },
    /// A rule over the whole file (too few rows, a period out of range, files that do not match).
    #[error("{}: {rule}", path.display())]
    File { path: PathBuf, rule: String },
}

impl CsvError {
    /// Whether the error lies in the input (exit code 2) rather than in writing (exit code 1).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, CsvError::Write { .. })
    }
}

/// An error of the sensors reader, worded as the batch tool's other errors:
/// ``sensors.csv: line 3, column 2 (`z_m`): `abc`: not a number``.
impl From<wec_formats::CsvError> for CsvError {
    fn from(e: wec_formats::CsvError) -> Self {
        use wec_formats::CsvError as Sensors;
        let column = e.column_number().unwrap_or_default();
        match e {
            Sensors::Io { path, source } => CsvError::Read { path, source },
            Sensors::Empty { path } => CsvError::File {
                path,
                rule: format!(
                    "empty file: must start with the header `{SENSORS_HEADER_WITHOUT_SEQ}`"
                ),
            },
            Sensors::Header { path, line, found } => CsvError::Header {
                path,
                line,
                found,
                rule: format!("must be `{SENSORS_HEADER_WITHOUT_SEQ}` or `{SENSORS_HEADER}`"),
            },
            Sensors::ColumnCount {
                path,
                line,
                found,
                expected,
                header,
            } => CsvError::Columns {
                path,
                line,
                found,
                expected,
                header: header.to_string(),
            },
            Sensors::Value {
                path,
                line,
                column: name,
                value,
                rule,
            } => CsvError::Value {
                path,
                line,
                column,
                name: name.to_string(),
                value,
                rule: match rule {
                    ValueRule::Time => rule.as_str(),
                    ValueRule::Number => "not a number",
                    ValueRule::UnsignedInteger => "not a decimal unsigned integer",
                }
                .to_string(),
            },
            Sensors::Encoding { path, line } => CsvError::File {
                path,
                rule: format!("line {line}: not UTF-8 text"),
            },
            Sensors::LineTooLong { path, line } => CsvError::File {
                path,
                rule: format!("line {line}: longer than {MAX_LINE_BYTES} bytes"),
            },
        }
    }
}

/// The data lines of a file with their line numbers (from 1), blank lines skipped.
struct Lines {
    path: PathBuf,
    reader: BufReader<File>,
    line: usize,
    buf: Vec<u8>,
}

impl Lines {
    fn open(path: &Path) -> Result<Self, CsvError> {
        let file = File::open(path).map_err(|source| CsvError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(1 << 20, file),
            line: 0,
            buf: Vec::with_capacity(256),
        })
    }

    /// The next non-blank line (without its line ending) and its number.
    fn next_line(&mut self) -> Result<Option<(usize, &str)>, CsvError> {
        loop {
            self.buf.clear();
            let n = self
                .reader
                .read_until(b'\n', &mut self.buf)
                .map_err(|source| CsvError::Read {
                    path: self.path.clone(),
                    source,
                })?;
            if n == 0 {
                return Ok(None);
            }
            self.line += 1;
            let len = {
                let text = std::str::from_utf8(&self.buf).map_err(|_| CsvError::File {
                    path: self.path.clone(),
                    rule: format!("line {}: not UTF-8 text", self.line),
                })?;
                let text = text.trim_end_matches(['\n', '\r']);
                if text.trim().is_empty() {
                    continue;
                }
                text.len()
            };
            // Valid UTF-8 (checked above), cut at a character boundary (before the line ending).
            let text = std::str::from_utf8(&self.buf[..len]).unwrap_or_default();
            return Ok(Some((self.line, text)));
        }
    }
}

/// Splits a row into exactly `header.len()` trimmed fields.
fn fields<'a>(
    path: &Path,
    line: usize,
    text: &'a str,
    header: &[&str],
    out: &mut Vec<&'a str>,
) -> Result<(), CsvError> {
    out.clear();
    out.extend(text.split(',').map(str::trim));
    if out.len() != header.len() {
        return Err(CsvError::Columns {
            path: path.to_path_buf(),
            line,
            found: out.len(),
            expected: header.len(),
            header: header.join(","),
        });
    }
    Ok(())
}

fn value_error(
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
    value: &str,
    rule: &str,
) -> CsvError {
    CsvError::Value {
        path: path.to_path_buf(),
        line,
        column: column + 1,
        name: name.to_string(),
        value: value.to_string(),
        rule: rule.to_string(),
    }
}

/// Parses field `column` (from 0) named `name` as an f64.
fn parse_f64(
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
    text: &str,
) -> Result<f64, CsvError> {
    text.parse::<f64>()
        .map_err(|_| value_error(path, line, column, name, text, "not a number"))
}

/// Parses a time: a finite number of seconds >= 0.
fn parse_time(
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
    text: &str,
) -> Result<f64, CsvError> {
    let t = parse_f64(path, line, column, name, text)?;
    if t.is_finite() && t >= 0.0 {
        Ok(t)
    } else {
        Err(value_error(
            path,
            line,
            column,
            name,
            text,
            "must be a finite number of seconds >= 0",
        ))
    }
}

/// Parses field `column` as a decimal unsigned integer.
fn parse_uint<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
    text: &str,
) -> Result<T, CsvError> {
    text.parse::<T>().map_err(|_| {
        value_error(
            path,
            line,
            column,
            name,
            text,
            "not a decimal unsigned integer",
        )
    })
}

fn header_names(text: &str) -> Vec<String> {
    text.split(',').map(|s| s.trim().to_string()).collect()
}

/// A sensors file, one entry per row.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorRecord {
    /// The file read.
    pub path: PathBuf,
    /// Sample times as parsed, s.
    pub t_s: Vec<f64>,
    /// Measured heave displacement, m.
    pub z_m: Vec<f64>,
    /// Measured generator force, N.
    pub f_em_n: Vec<f64>,
    /// Sequence numbers: the `seq` column, or the row index without one.
    pub seq: Vec<u64>,
    /// Whether the file has a `seq` column.
    pub has_seq_column: bool,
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

/// Reads a sensors CSV (`t_s,z_m,f_em_n[,seq]`) with [`SensorsCsvReader`], stopping at the first
/// malformed row. Rows are checked one by one (the time column's spacing is checked by
/// [`crate::batch::sensor_period_s`]).
pub fn read_sensors(path: &Path) -> Result<SensorRecord, CsvError> {
    let reader = SensorsCsvReader::open(path)?;
    let mut rec = SensorRecord {
        path: path.to_path_buf(),
        t_s: Vec::new(),
        z_m: Vec::new(),
        f_em_n: Vec::new(),
        seq: Vec::new(),
        has_seq_column: reader.has_seq(),
        lines: Vec::new(),
    };
    for row in reader {
        let row = row?;
        rec.t_s.push(row.t_s);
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

/// Reads the `t_s`, `f_ex_n` and `v_mps` columns of a truth CSV, found by their header names.
pub fn read_truth(path: &Path) -> Result<TruthRecord, CsvError> {
    let mut lines = Lines::open(path)?;
    let need = TRUTH_COLUMNS.join(", ");
    let Some((line, text)) = lines.next_line()? else {
        return Err(CsvError::File {
            path: path.to_path_buf(),
            rule: format!("empty file: must start with a header naming the columns {need}"),
        });
    };
    let names = header_names(text);
    let mut index = [0usize; 3];
    for (slot, want) in index.iter_mut().zip(TRUTH_COLUMNS) {
        *slot = names
            .iter()
            .position(|n| n == want)
            .ok_or_else(|| CsvError::Header {
                path: path.to_path_buf(),
                line,
                found: text.to_string(),
                rule: format!("has no column `{want}` (a truth file needs the columns {need})"),
            })?;
    }
    let header: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut rec = TruthRecord {
        path: path.to_path_buf(),
        t_s: Vec::new(),
        f_ex_n: Vec::new(),
        v_mps: Vec::new(),
        lines: Vec::new(),
        t_s_column: index[0] + 1,
    };
    while let Some((line, text)) = lines.next_line()? {
        let mut f = Vec::with_capacity(header.len());
        fields(path, line, text, &header, &mut f)?;
        let [it, ifx, iv] = index;
        rec.t_s.push(parse_time(path, line, it, header[it], f[it])?);
        rec.f_ex_n
            .push(parse_f64(path, line, ifx, header[ifx], f[ifx])?);
        rec.v_mps
            .push(parse_f64(path, line, iv, header[iv], f[iv])?);
        rec.lines.push(line);
    }
    Ok(rec)
}

/// Writes the estimates CSV.
#[derive(Debug)]
pub struct EstimatesWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl EstimatesWriter {
    /// Creates (or replaces) the file and writes the header.
    pub fn create(path: &Path) -> Result<Self, CsvError> {
        let err = |source| CsvError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut out = BufWriter::with_capacity(1 << 20, File::create(path).map_err(err)?);
        writeln!(out, "{ESTIMATES_HEADER}").map_err(err)?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
        })
    }

    /// Appends the estimate of the sample at `t_s` (the input row's time as parsed).
    pub fn write(&mut self, e: &Estimate) -> Result<(), CsvError> {
        // The row format of `wec-record` (one definition): t_s from the sample time, so a batch
        // run and a recording of the live pipeline print the same text.
        wec_formats::csv::write_estimate_row(&mut self.out, e).map_err(|source| CsvError::Write {
            path: self.path.clone(),
            source,
        })
    }

    /// Flushes the file.
    pub fn finish(mut self) -> Result<(), CsvError> {
        self.out.flush().map_err(|source| CsvError::Write {
            path: self.path.clone(),
            source,
        })
    }
}

/// One row of an estimates CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateRow {
    pub t_s: f64,
    pub f_ex_n: f64,
    pub v_mps: f64,
    pub z_m: f64,
    pub var_f_ex: f64,
    pub var_v: f64,
    pub nis: f64,
    pub flags: u32,
    pub seq: u64,
}

/// Reads an estimates CSV as [`EstimatesWriter`] writes it.
pub fn read_estimates(path: &Path) -> Result<Vec<EstimateRow>, CsvError> {
    let mut lines = Lines::open(path)?;
    let header: Vec<&str> = ESTIMATES_HEADER.split(',').collect();
    match lines.next_line()? {
        Some((_, text)) if header_names(text) == header => {}
        Some((line, text)) => {
            return Err(CsvError::Header {
                path: path.to_path_buf(),
                line,
                found: text.to_string(),
                rule: format!("must be `{ESTIMATES_HEADER}`"),
            });
        }
        None => {
            return Err(CsvError::File {
                path: path.to_path_buf(),
                rule: format!("empty file: must start with the header `{ESTIMATES_HEADER}`"),
            });
        }
    }
    let mut rows = Vec::new();
    while let Some((line, text)) = lines.next_line()? {
        let mut f = Vec::with_capacity(header.len());
        fields(path, line, text, &header, &mut f)?;
        let num = |i: usize| parse_f64(path, line, i, header[i], f[i]);
        rows.push(EstimateRow {
            t_s: num(0)?,
            f_ex_n: num(1)?,
            v_mps: num(2)?,
            z_m: num(3)?,
            var_f_ex: num(4)?,
            var_v: num(5)?,
            nis: num(6)?,
            flags: parse_uint(path, line, 7, header[7], f[7])?,
            seq: parse_uint(path, line, 8, header[8], f[8])?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_file(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("wec-eval-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_sensors_with_and_without_seq() {
        let p = temp_file(
            "a.csv",
            "t_s,z_m,f_em_n\n0,0.1,-5\r\n0.001, 0.2 ,NaN\n\n0.002,0.3,inf\n",
        );
        let r = read_sensors(&p).unwrap();
        assert_eq!(r.t_s, [0.0, 0.001, 0.002]);
        assert_eq!(r.seq, [0, 1, 2]);
        assert_eq!(r.lines, [2, 3, 5]);
        assert!(r.f_em_n[1].is_nan() && r.f_em_n[2].is_infinite());
        let p = temp_file("b.csv", "t_s,z_m,f_em_n,seq\n0,0.1,-5,7\n0.001,0.2,3,9\n");
        let r = read_sensors(&p).unwrap();
        assert!(r.has_seq_column);
        assert_eq!(r.seq, [7, 9]);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let p = temp_file("c.csv", "t_s,z_m,f_em_n\n0,0.1,-5\n0.001,abc,3\n");
        let e = read_sensors(&p).unwrap_err().to_string();
        assert!(
            e.ends_with("c.csv: line 3, column 2 (`z_m`): `abc`: not a number"),
            "{e}"
        );
        let p = temp_file("d.csv", "t_s,z_m,f_em_n\n0,0.1\n");
        let e = read_sensors(&p).unwrap_err().to_string();
        assert!(
            e.ends_with("d.csv: line 2: 2 columns: must have 3 (t_s,z_m,f_em_n)"),
            "{e}"
        );
        let p = temp_file("e.csv", "t,z,f\n");
        let e = read_sensors(&p).unwrap_err().to_string();
        assert!(
            e.contains("e.csv: line 1: header `t,z,f`: must be `t_s,z_m,f_em_n`"),
            "{e}"
        );
        let p = temp_file("f.csv", "t_s,z_m,f_em_n,seq\n-1,0,0,0\n");
        let e = read_sensors(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 2, column 1 (`t_s`): `-1`: must be a finite number of seconds >= 0"),
            "{e}"
        );
        let p = temp_file("g.csv", "t_s,z_m,f_em_n,seq\n0,0,0,-3\n");
        let e = read_sensors(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 2, column 4 (`seq`): `-3`: not a decimal unsigned integer"),
            "{e}"
        );
    }

    #[test]
    fn truth_columns_by_name() {
        let p = temp_file("t.csv", "v_mps,x,t_s,f_ex_n\n0.5,zz,0,1000\n");
        let r = read_truth(&p).unwrap();
        assert_eq!((r.t_s[0], r.f_ex_n[0], r.v_mps[0]), (0.0, 1000.0, 0.5));
        let p = temp_file("u.csv", "t_s,f_ex_n\n0,1\n");
        let e = read_truth(&p).unwrap_err().to_string();
        assert!(e.contains("has no column `v_mps`"), "{e}");
    }

    #[test]
    fn estimates_round_trip_bit_for_bit() {
        let p = std::env::temp_dir().join(format!("wec-eval-est-{}.csv", std::process::id()));
        let e = Estimate {
            seq: 42,
            sample_time_ns: 42_000_000,
            f_ex_n: 0.1 + 0.2,
            v_mps: -1.0 / 3.0,
            z_m: 1e-300,
            var_f_ex_n2: 1.6e9,
            var_v_m2ps2: f64::MIN_POSITIVE,
            nis: 0.0,
            flags: 9,
            ..Estimate::default()
        };
        let mut w = EstimatesWriter::create(&p).unwrap();
        w.write(&e).unwrap();
        w.finish().unwrap();
        let rows = read_estimates(&p).unwrap();
        let r = rows[0];
        assert_eq!(
            (
                r.t_s, r.f_ex_n, r.v_mps, r.z_m, r.var_f_ex, r.var_v, r.nis, r.flags, r.seq
            ),
            (
                42_000_000.0 * 1e-9,
                e.f_ex_n,
                e.v_mps,
                e.z_m,
                e.var_f_ex_n2,
                e.var_v_m2ps2,
                0.0,
                9,
                42
            )
        );
        std::fs::remove_file(p).unwrap();
    }
}
