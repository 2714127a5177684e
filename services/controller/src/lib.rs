//! # wec-controller: the example downstream controller
//!
//! Start your own controller from this one. It shows everything a consumer of the
//! estimation service does:
//!
//! 1. subscribe to one WEC's estimates, `wec/{id}/estimate/{ekf,kf}`
//!    ([`wec_messages::estimate_service`]), through [`wec_transport::TopicSubscriber`];
//! 2. sleep until the estimator publishes ([`wec_transport::Waiter`], event-driven by default)
//!    and drain every queued estimate at each wake-up;
//! 3. compute a control quantity from each estimate: here the impedance-matching reference
//!    velocity `v_ref = f_ex / (2 B(omega_p))` ([`control`]) and, with `--controller`, the
//!    power take-off's setpoint from a law of `wec-control` (passive damping tuned to the sea,
//!    velocity tracking, excitation feed-forward, the predictive law on the f_ex forecast of
//!    `wec/{id}/forecast/{ekf,kf}`), published as a `PtoCommand` on
//!    `wec/{id}/pto/command` for the newest estimate of each wake-up;
//! 4. measure the end-to-end latency of each estimate, `CLOCK_MONOTONIC` at receipt minus the
//!    sensor's send time carried in `Estimate::sensor_send_time_ns`
//!    (`wec_process::latency::LatencyStats`), and count
//!    lost estimates from gaps in their sequence numbers;
//! 5. report once a second, and summarise at the end (text, and JSON for tools).
//!
//! The whole loop is [`run()`] in [`mod@run`], about sixty lines; `src/main.rs` only parses
//! the command line, opens the output files and the iceoryx2 node, and prints the summary.

#![warn(missing_docs)]

pub mod control;
pub mod run;

pub use control::{ControlError, ImpedanceMatching};
pub use run::{
    CONTROL_RECORD_HEADER, ControllerConfig, ControllerError, LastEstimate, PtoControl,
    RECORD_HEADER, Summary, run,
};
