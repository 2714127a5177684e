//! The CSV files of the batch tool — the sensors it reads, the truth it scores against, the
//! estimates it writes — in the formats of `wec-formats`, their one definition (re-exported
//! here): readers, writer, headers and the one error type [`CsvError`].

pub use wec_formats::csv::*;
