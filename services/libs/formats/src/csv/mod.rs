//! The CSV formats of the project, one definition each, on the `csv` crate: the headers
//! ([`SENSORS_HEADER`], [`TRUTH_HEADER`], [`ESTIMATES_HEADER`]), the writer ([`CsvWriter`]),
//! the readers ([`CsvReader`] of [`Sensors`], [`Truth`], [`Estimates`]), the text of floats and
//! times ([`text`]) and the one error type ([`CsvError`]). See the [crate docs](crate) for the
//! table of files and columns.

mod error;
mod read;
pub mod text;
mod write;

#[cfg(test)]
mod tests;

pub use error::{CsvError, ValueRule};
pub use read::{
    Column, CsvReader, EstimateRow, Estimates, EstimatesCsvReader, Fields, FileKind, SensorRow,
    Sensors, SensorsCsvReader, Truth, TruthCsvReader, TruthRow, parse_sensors_csv,
    read_estimates_csv, read_sensors_csv, read_table, read_truth_csv,
};
pub use text::{F64Text, TimeText, parse_t_s, sample_time_ns_from_t_s, t_s, t_s_text};
pub use write::{CsvRecord, CsvWriter};

/// Header of a sensors CSV (`wec-sim record`, `wec-record --topic sensors`).
pub const SENSORS_HEADER: &str = "t_s,z_m,f_em_n,seq";
/// Header of a truth CSV (`wec-sim record`, `wec-record --topic truth`).
pub const TRUTH_HEADER: &str = "t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,v_f_mps,seq";
/// Header of an estimates CSV (`wec-record --topic estimate`, `wec-eval batch`; the
/// controller's `--record` file appends `v_ref_mps,latency_ns`).
pub const ESTIMATES_HEADER: &str = "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq";
/// Header of a status CSV (`wec-record --topic status`): every field of the heartbeat, in
/// order; times are integer nanoseconds.
pub const STATUS_HEADER: &str = "send_time_ns,uptime_ns,received,used,rejected,dropped,gap_filled,gated,resets,published,last_seq,last_sample_age_ns,proc_p50_ns,proc_p99_ns,proc_max_ns,input_rate_hz,wec_id,filter_kind,flags,wait_mode,sample_period_ns";

/// Longest line a reader accepts, in bytes (a sensors row is < 100 bytes); longer lines are
/// reported as [`CsvError::LineTooLong`] and skipped.
pub const MAX_LINE_BYTES: usize = 4096;
