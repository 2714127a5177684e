//! # wec-formats: the project's file formats
//!
//! One definition of every CSV file the project reads or writes; see [`csv`](mod@csv).

#![warn(missing_docs)]

pub mod csv;

pub use crate::csv::{
    CsvError, CsvRecord, ESTIMATES_HEADER, SENSORS_HEADER, SENSORS_HEADER_WITHOUT_SEQ, SensorRow,
    SensorsCsvReader, TRUTH_HEADER, ValueRule, parse_sensors_csv, read_sensors_csv,
    sample_time_ns_from_t_s, t_s, write_estimate_fields, write_estimate_row, write_sensor_row,
    write_truth_row,
};
