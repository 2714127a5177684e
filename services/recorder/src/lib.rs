//! # wec-record: CSV recordings of the WEC topics
//!
//! The `wec-record` binary subscribes to one topic of one WEC (`wec/{id}/sensors`,
//! `wec/{id}/truth` or `wec/{id}/estimate/{ekf,kf}`) and writes every sample as a CSV row until
//! a duration has passed or it is told to stop (SIGINT/SIGTERM), then flushes and prints how
//! many rows it wrote and which sequence gaps it saw.
//!
//! The library is the recording loop ([`record()`]); the CSV formats it writes are those of
//! `wec-formats`, the same that `wec-sim record` writes and `wec-eval` and `wec-bridge csv` read.

#![warn(missing_docs)]

pub mod record;

pub use record::{RecordError, RecordSummary, create_output, record};
