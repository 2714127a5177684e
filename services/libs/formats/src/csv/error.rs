//! The one error type of every CSV reader and writer of the project.

use std::io;
use std::path::PathBuf;

use super::MAX_LINE_BYTES;

/// Why a CSV file, or one of its rows, could not be read or written. Every variant names the
/// file; those about a row name its line; a [`Value`](CsvError::Value) names the column (number
/// from 1 and name), the value and the rule it breaks:
///
/// ```text
/// sensors.csv:5: column 2 (`z_m`) = `1.0e`: must be a number (NaN, inf and -inf included)
/// ```
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// The file could not be created or written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// The file has no header line.
    #[error("{}: empty file: expected a header with the columns `{expected}`", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
        /// The columns of the file kind.
        expected: &'static str,
    },
    /// The header lacks a column the file kind needs.
    #[error("{}:{line}: header `{found}`: {problem}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// Its line number.
        line: usize,
        /// The header found (escaped, shortened).
        found: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A row has another number of fields than the header.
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
        /// The header (shortened).
        header: String,
    },
    /// A value does not parse or breaks a rule.
    #[error("{}:{line}: column {column} (`{name}`) = `{value}`: {rule}", path.display())]
    Value {
        /// The file.
        path: PathBuf,
        /// The line number.
        line: usize,
        /// The column number in the file, from 1.
        column: usize,
        /// The column name.
        name: &'static str,
        /// The value (escaped, shortened).
        value: String,
        /// The rule it breaks.
        rule: ValueRule,
    },
    /// A field is not UTF-8.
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
    /// A rule over the whole file that a tool checks (too few rows, a sensor period out of
    /// range, files that do not match).
    #[error("{}: {rule}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// The rule.
        rule: String,
    },
}

/// The rule a value breaks ([`CsvError::Value`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ValueRule {
    /// `t_s`: a number of seconds >= 0 whose nanoseconds fit a `u64`
    /// ([`parse_t_s`](super::parse_t_s)).
    Time,
    /// A float column: a number (`NaN`, `inf` and `-inf` are numbers; in the sensors file they
    /// are invalid measurements that the estimator rejects).
    Number,
    /// `seq`, `flags`: a decimal unsigned integer.
    UnsignedInteger,
    /// A rule of the tool reading the file (time must increase, uniform steps, ...).
    Custom(String),
}

impl ValueRule {
    /// The rule as the messages word it.
    pub fn as_str(&self) -> &str {
        match self {
            ValueRule::Time => "must be a finite number of seconds >= 0 (and < 1.8e10)",
            ValueRule::Number => "must be a number (NaN, inf and -inf included)",
            ValueRule::UnsignedInteger => "must be a decimal unsigned integer",
            ValueRule::Custom(rule) => rule,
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
            CsvError::Io { .. }
            | CsvError::Write { .. }
            | CsvError::Empty { .. }
            | CsvError::File { .. } => None,
            CsvError::Header { line, .. }
            | CsvError::ColumnCount { line, .. }
            | CsvError::Value { line, .. }
            | CsvError::Encoding { line, .. }
            | CsvError::LineTooLong { line, .. } => Some(*line),
        }
    }

    /// The number (from 1, in the file's header) of the column a [`CsvError::Value`] is
    /// about; `None` for the other errors.
    pub fn column_number(&self) -> Option<usize> {
        match self {
            CsvError::Value { column, .. } => Some(*column),
            _ => None,
        }
    }

    /// True for errors about one row, after which reading can go on with the next row; false
    /// for errors about the file (I/O, missing or wrong header, a tool's file rule).
    pub fn is_row_error(&self) -> bool {
        matches!(
            self,
            CsvError::ColumnCount { .. }
                | CsvError::Value { .. }
                | CsvError::Encoding { .. }
                | CsvError::LineTooLong { .. }
        )
    }

    /// Whether the error lies in the input (a tool exits with 2) rather than in writing (1).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, CsvError::Write { .. })
    }
}

/// A value quoted in an error message: control characters escaped, at most 64 characters.
pub(crate) fn quote(s: &str) -> String {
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
