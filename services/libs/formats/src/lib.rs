//! # wec-formats: the project's file formats
//!
//! One definition of every CSV file the project reads or writes, on the `csv` crate
//! ([`csv`](mod@csv)). Every writer of a file kind writes the same header; every reader finds
//! its columns by name, ignores unknown ones and accepts files without the optional ones.
//!
//! | file      | written by | columns (header order) | required to read |
//! |-----------|------------|------------------------|------------------|
//! | sensors   | `wec-sim record`, `wec-record --topic sensors` | `t_s` s, `z_m` m, `f_em_n` N, `seq` | all but `seq` (without it, the data row index is the seq) |
//! | truth     | `wec-sim record`, `wec-record --topic truth` | `t_s` s, `eta_m` m, `f_ex_n` N, `z_m` m, `v_mps` m/s, `f_em_n` N, `power_w` W, `v_f_mps` m/s, `seq` | `t_s`, `f_ex_n`, `v_mps` |
//! | status    | `wec-record --topic status` | every field of `EstimatorStatus` in order ([`STATUS_HEADER`]) | (written only) |
//! | estimates | `wec-record --topic estimate`, `wec-eval batch`, `wec-controller --record` (+ `v_ref_mps,latency_ns`) | `t_s` s, `f_ex_n` N, `v_mps` m/s, `z_m` m, `var_f_ex` N², `var_v` m²/s², `nis`, `flags`, `seq` | all |
//!
//! Conventions ([`csv::text`]):
//!
//! * **Floats** are written with Rust's `{}` Display ([`csv::F64Text`]): the shortest text that
//!   parses back to the same bits, `NaN`, `inf`, `-inf`, `-0`, never an exponent. Reading gives
//!   back every `f64` bit for bit (NaN payloads aside).
//! * **`t_s`** is the sample time in integer nanoseconds written as exact decimal seconds
//!   ([`csv::TimeText`]): `{s}.{ns:09}` with trailing zeros trimmed, `0` for zero, no `.` for
//!   whole seconds (9 000 000 ns is `0.009`, 2 s is `2`). Readers parse a plain decimal back to
//!   the exact nanoseconds ([`csv::parse_t_s`]); other number text (`1e-3`, the
//!   `ns as f64 * 1e-9` of older files) via `f64`, rounded to whole nanoseconds.
//! * **A value a writer does not have** is written empty: `wec-record --topic truth` writes
//!   `v_f_mps` empty (the truth topic does not carry it). Readers read an empty optional value
//!   as `None`.
//! * **Integers** (`seq`, `flags`) are decimal; lines end with `\n`; fields are never quoted;
//!   readers also accept `\r\n`, a UTF-8 byte order mark, blank lines and spaces around fields.
//! * **Errors** ([`CsvError`]) name the file, the line and, for a value, the column number and
//!   name, the value and the rule: ``sensors.csv:5: column 2 (`z_m`) = `1.0e`: must be a number
//!   (NaN, inf and -inf included)``.
//!
//! Writers ([`CsvWriter`]) do not allocate per row; readers ([`CsvReader`]) stream row by row
//! with one reused record and go on after a malformed row (the bridge's replay skips it).

#![warn(missing_docs)]

pub mod csv;

pub use crate::csv::{
    CsvError, CsvReader, CsvRecord, CsvWriter, ESTIMATES_HEADER, EstimateRow, EstimatesCsvReader,
    MAX_LINE_BYTES, SENSORS_HEADER, STATUS_HEADER, SensorRow, SensorsCsvReader, TRUTH_HEADER,
    TruthCsvReader, TruthRow, ValueRule, parse_sensors_csv, parse_t_s, read_estimates_csv,
    read_sensors_csv, read_table, read_truth_csv, sample_time_ns_from_t_s, t_s, t_s_text,
};
