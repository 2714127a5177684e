//! # wec-estimator: the estimator daemon
//!
//! The `wec-estimator` binary is a thin command line over [`daemon::run`]: it opens one sensor
//! subscriber per WEC and one estimate and status publisher per WEC and filter, waits for
//! samples in the configured wait mode, runs each sample through the WEC's
//! [`wec_filters::channel::Channel`] and publishes the estimate. The filters themselves, and the
//! per-sample input handling, are the pure library `wec-filters`.

pub mod daemon;
