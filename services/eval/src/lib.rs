//! # wec-eval: offline evaluation of the WEC estimators
//!
//! Two tools over one computation:
//!
//! - **evaluate** ([`run`], [`report`], [`plot`]): the simulated plant (`wec-sim`) and both
//!   filters in one process over the evaluation scenarios; the paper's table with our numbers
//!   beside the paper's ([`table`]), the target checks ([`targets`]), `summary.json`,
//!   `report.md` and one figure per scenario;
//! - **batch** ([`batch`]): the estimators on a recorded sensors CSV ([`csv`]), as users run them
//!   on wave-tank or sea data, optionally scored against a truth CSV.
//!
//! Both feed every sample to the filters exactly as the estimator daemon does ([`feed`]: a
//! `wec_messages::SensorSample` through a `wec_filters::channel::Channel`, the daemon's
//! per-WEC input guard and filter step) and score with the same code ([`score`], on
//! `wec_filters::metrics`), so offline, batch and daemon numbers are the same computation:
//! `wec-eval batch` on a `wec-sim record` of a scenario reproduces the in-process estimates bit
//! for bit (tested).
//!
//! ```no_run
//! use wec_config::Scenario;
//! use wec_eval::run::{EvalSettings, run_scenario};
//!
//! let settings = EvalSettings::default().with_duration_s(120.0);
//! let run = run_scenario(&Scenario::resolve("s1")?, &settings)?;
//! for f in &run.filters {
//!     println!("{:?}: NMSE f_ex {:.2} %", f.filter, f.scores.nmse_fex);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod batch;
pub mod closed_loop;
pub mod csv;
pub mod feed;
pub mod forecast;
pub mod forecast_tune;
pub mod generalise;
pub mod plot;
pub mod power_plot;
pub mod report;
pub mod run;
pub mod score;
pub mod table;
pub mod targets;
pub mod tune;
