//! # wec-soak: soak test of the real-time pipeline
//!
//! `wec-soak` starts the pipeline as separate processes in a deployment (iceoryx2 prefix) of its
//! own, runs it for `--duration`, stops it and reports:
//!
//! ```text
//!  wec-soak publish (synthetic)  ─ wec/{id}/sensors ─> wec-estimator ─ wec/{id}/estimate/ekf ─> wec-soak probe
//!  or wec-sim run (plant)                              └ wec/{id}/status/ekf (1 Hz) ─> wec-soak (readiness, counters)
//! ```
//!
//! * [`orchestrate`]: the `wec-soak` command: starts the estimator and the probe, waits until
//!   both are up, starts the publisher, samples each process's CPU and memory once a second
//!   ([`procstat`]), stops everything in order, and writes the report ([`report`], [`plot`]).
//! * [`publish`]: `wec-soak publish`, the synthetic publisher (cheap valid samples at any rate
//!   from 100 Hz to 10 kHz, absolute-deadline pacing).
//! * [`probe`]: `wec-soak probe`, the latency probe: subscribes like a controller, records the
//!   end-to-end and per-stage latencies in HdrHistograms ([`hist`]) and accounts for every
//!   sequence number.
//!
//! * `--closed-loop LAW`: the plant with its active power take-off as the publisher and
//!   `wec-controller --controller LAW` between the estimates and the plant's commands; the
//!   report adds the loop's latency (sensor send to command received by the plant), its late
//!   periods and the commands' fate, from the plant's `--json-summary`.
//! * [`series`]: `wec-soak --series 1,10,100`: one soak per count and the CPU-vs-count figure.
//! * [`relay`]: `wec-soak relay`, the bare relay of `wec-soak --baseline`: the estimator's
//!   transport without its work, the floor the run is compared with.
//!
//! The roles are hidden subcommands of the one binary, so a soak needs only `wec-soak`,
//! `wec-estimator` and (for `--source plant`) `wec-sim` side by side, and `wec-controller` for
//! `--closed-loop`.

pub use wec_process::latency as hist;
pub mod orchestrate;
pub mod plot;
pub mod probe;
pub mod procstat;
pub mod publish;
pub mod relay;
pub mod report;
pub mod series;

/// Pins the calling thread to `cpu` and switches it to SCHED_FIFO at `fifo`, as asked; each
/// refusal is a warning, not an error. Returns true if something asked for was refused.
pub fn apply_realtime(role: &str, cpu: Option<usize>, fifo: Option<i32>) -> bool {
    let mut degraded = false;
    if let Some(cpu) = cpu
        && let Err(e) = wec_process::pin_to_cpu(cpu)
    {
        tracing::warn!("{role}: cannot pin to CPU {cpu}: {e}; running unpinned");
        degraded = true;
    }
    if let Some(prio) = fifo
        && let Err(e) = wec_process::set_sched_fifo(prio)
    {
        tracing::warn!("{role}: cannot use SCHED_FIFO priority {prio}: {e}; running SCHED_OTHER");
        degraded = true;
    }
    degraded
}
