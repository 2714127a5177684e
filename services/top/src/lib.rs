//! # wec-top: a live terminal view of a deployment
//!
//! `wec-top` shows every estimator of a deployment (one row per WEC and filter, from the 1 Hz
//! `EstimatorStatus` heartbeats), marks the rows where something is wrong, and charts the
//! selected WEC's f_ex and v estimates beside the plant's truth when there is one.
//!
//! The library is split so the view can be tested without IPC and without a terminal:
//!
//! * [`model`]: the state, fed with `EstimatorStatus`, `Estimate` and `PlantTruth` values;
//!   the problems of a row; bounded, decimated series;
//! * [`view`]: drawing a model with ratatui (into a terminal or a `TestBackend`);
//! * [`ipc`]: discovering the deployment's topics and draining the subscribers, never blocking;
//! * [`run`]: the terminal, the refresh loop, `--snapshot`, the exit code.

#![warn(missing_docs)]

pub mod args;
pub mod ipc;
pub mod model;
pub mod run;
pub mod view;

pub use args::Args;
pub use model::{Model, Watch};
