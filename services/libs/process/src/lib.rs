//! # wec-process: what every process of the project shares
//!
//! The binaries (`wec-estimator`, `wec-sim`, `wec-bridge`, `wec-record`, `wec-controller`,
//! `wec-eval`, `wec-demo`, `wec-soak`) are thin command lines over their libraries; the
//! conventions they have in common are defined once, here:
//!
//! - [`cli`]: exit codes (0 clean, 1 failed while running, 2 bad arguments or files) and the
//!   one-line error naming what is wrong and where, plus the value parsers of common flags;
//! - [`CommonArgs`], [`init_logging`]: `--prefix` and `--log-format` of every binary; logs go to
//!   stderr through `tracing`, filtered by `RUST_LOG`;
//! - [`rt`](mod@rt): CPU pinning, `SCHED_FIFO`, memory locking, timer slack;
//! - [`supervise`]: starting, watching and stopping the project's binaries as child processes
//!   (the demo, the soak harness and the multi-process tests);
//! - [`latency`]: the latency histogram and the summaries every report prints;
//! - [`systemd`]: readiness and watchdog notifications for `Type=notify` units;
//! - [`machine`]: what machine a measurement was made on;
//! - [`Stagger`]: once-a-period work for many items (heartbeats, summary lines) spread over
//!   the period.

#![warn(missing_docs)]

pub mod cli;
pub mod latency;
mod logging;
pub mod machine;
pub mod rt;
mod stagger;
pub mod supervise;
pub mod systemd;

pub use stagger::Stagger;

pub use logging::{CommonArgs, LogFormat, init_logging};
pub use rt::{
    OPEN_FILES_MARGIN, available_cpus, lock_memory, open_files, open_files_exhausted, pin_to_cpu,
    raise_open_file_limit, set_sched_fifo, set_timer_slack_ns,
};
