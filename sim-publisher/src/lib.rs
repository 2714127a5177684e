//! # wec-sim: the simulated plant as a process
//!
//! The `wec-sim` binary runs the plant of `wec-plant` live, publishing sensor samples (and the
//! truth) on iceoryx2 at the sensor rate ([`live`]), records it to CSV (`wec-sim record`), or
//! checks the sea state of a scenario (`wec-sim check-sea`).

pub mod live;
pub mod pto;
