//! The synthetic sensor publisher (`wec-soak publish`, started by the orchestrator): cheap valid
//! samples for N WECs at a fixed rate, so that rates beyond the plant's real-time speed can be
//! soaked.
//!
//! Pacing is by absolute deadlines `start + k / rate`, so the rate does not drift however long
//! the run: up to [`SLEEP_ONLY_MAX_HZ`] the publisher sleeps to each deadline (absolute
//! `clock_nanosleep`, 1 us timer slack); above it, it sleeps until `spin` before the deadline
//! and spins the rest, because a sleep's wake-up latency (tens of microseconds on a loaded
//! machine) is a large part of a 100 us period. A late tick sends at once, so a stall is caught
//! up with a burst and the mean rate holds. Per tick every WEC gets one sample, in id order, and
//! then the sensors' tick one notification.
//!
//! At exit (the planned number of ticks, or SIGTERM) it writes how many samples it sent per WEC
//! as JSON: the orchestrator's loss count is sent minus the probe's matched estimates.

use std::path::PathBuf;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use wec_messages::{
    FARM_SENSORS_SERVICE, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SENSORS_TICK_SERVICE, SensorSample,
    sensors_service,
};
use wec_transport::{
    BatchPublisher, Shutdown, TickNotifier, TopicPublisher, monotonic_ns, open_node,
    set_timer_slack_ns, sleep_until_monotonic_ns,
};

use crate::apply_realtime;

/// Highest rate paced by sleeping alone; faster rates spin through the end of each period.
pub const SLEEP_ONLY_MAX_HZ: u32 = 2_000;
/// Default spin window before each deadline above [`SLEEP_ONLY_MAX_HZ`], us.
pub const DEFAULT_SPIN_US: u64 = 40;

/// `wec-soak publish`: the synthetic publisher (started by `wec-soak`, not by hand).
#[derive(Debug, Clone, clap::Args)]
pub struct PublishArgs {
    /// iceoryx2 prefix of the deployment.
    #[arg(long)]
    pub prefix: String,
    /// Samples per second per WEC.
    #[arg(long)]
    pub rate: u32,
    /// Number of WECs; ids 0..N-1.
    #[arg(long = "wec-count")]
    pub wecs: u32,
    /// Seconds to publish (rate x duration ticks).
    #[arg(long)]
    pub duration: f64,
    /// Spin this many microseconds before each deadline (default: 0 up to 2 kHz, 40 above).
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// Pin to this CPU (a warning if not permitted).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (a warning if not permitted).
    #[arg(long)]
    pub fifo: Option<i32>,
    /// Write the summary (samples sent per WEC) to this JSON file at exit.
    #[arg(long)]
    pub json_summary: PathBuf,
    /// Send each tick's samples as one batch on `wec/farm/sensors` (`messages/README.md`,
    /// "Farm batches") instead of one sample per WEC topic.
    #[arg(long)]
    pub farm: bool,
}

/// Where the samples go: one topic per WEC, or one farm batch per tick.
enum Output {
    Topics(Vec<TopicPublisher<SensorSample>>),
    Farm(BatchPublisher<SensorSample>),
}

/// What the publisher did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PublishSummary {
    /// Samples per second per WEC.
    pub rate_hz: u32,
    /// WECs (ids 0..wecs-1).
    pub wecs: u32,
    /// Samples sent to each WEC (the same for all: one per tick each).
    pub sent_per_wec: u64,
    /// Wall-clock seconds from the first deadline to the end.
    pub wall_s: f64,
    /// Ticks that started more than one period after their deadline.
    pub late_ticks: u64,
    /// Largest lateness of a tick's start after its deadline, us.
    pub max_late_us: f64,
    /// CPU pinning or SCHED_FIFO was asked for but refused.
    pub rt_degraded: bool,
}

/// A cheap, valid, plausible sample: a slow heave oscillation, the generator opposing it.
#[inline]
fn synthetic(wec_id: u32, seq: u64, period_ns: u64) -> SensorSample {
    const OMEGA_RAD_S: f64 = 2.0 * std::f64::consts::PI / 8.0;
    const AMPLITUDE_M: f64 = 0.5;
    const DAMPING_N_S_PER_M: f64 = 13_000.0;
    let sample_time_ns = seq * period_ns;
    let phase = OMEGA_RAD_S * sample_time_ns as f64 * 1e-9 + f64::from(wec_id) * 0.7;
    let (sin, cos) = phase.sin_cos();
    SensorSample {
        seq,
        sample_time_ns,
        send_time_ns: 0,
        z_m: AMPLITUDE_M * sin,
        f_em_n: -DAMPING_N_S_PER_M * AMPLITUDE_M * OMEGA_RAD_S * cos,
        wec_id,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
    }
}

/// Publishes until the planned ticks are sent or `shutdown` is requested.
pub fn run(args: &PublishArgs, shutdown: &Shutdown) -> anyhow::Result<PublishSummary> {
    anyhow::ensure!(args.rate > 0, "--rate must be > 0");
    anyhow::ensure!(args.wecs > 0, "--wec-count must be > 0");
    let rt_degraded = apply_realtime("publisher", args.cpu, args.fifo);
    if let Err(e) = set_timer_slack_ns(1_000) {
        tracing::warn!("keeping the default timer slack (pacing is coarser): {e}");
    }
    if let Err(e) = wec_process::raise_open_file_limit() {
        tracing::warn!("keeping the open-file limit: {e}");
    }
    let node = open_node(&args.prefix, "wec-soak-publish")?;
    let output = if args.farm {
        Output::Farm(BatchPublisher::open(
            &node,
            FARM_SENSORS_SERVICE,
            args.wecs as usize,
        )?)
    } else {
        Output::Topics(
            (0..args.wecs)
                .map(|id| TopicPublisher::<SensorSample>::open(&node, &sensors_service(id)))
                .collect::<Result<Vec<_>, _>>()?,
        )
    };
    let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE)?;
    let period_ns = 1_000_000_000 / u64::from(args.rate);
    let ticks = (args.duration * f64::from(args.rate)).round() as u64;
    let spin_ns = 1_000
        * args.spin_us.unwrap_or(if args.rate > SLEEP_ONLY_MAX_HZ {
            DEFAULT_SPIN_US
        } else {
            0
        });
    tracing::info!(
        rate_hz = args.rate,
        wecs = args.wecs,
        ticks,
        spin_us = spin_ns / 1_000,
        farm = args.farm,
        prefix = %args.prefix,
        "synthetic publisher running"
    );
    // Start on a whole period a little ahead, so the first deadline is not already late.
    let start_ns = monotonic_ns() + period_ns;
    let mut late_ticks = 0u64;
    let mut max_late_ns = 0u64;
    let mut k = 0u64;
    while k < ticks && !shutdown.requested() {
        let deadline = start_ns + k * period_ns;
        if spin_ns > 0 {
            sleep_until_monotonic_ns(deadline.saturating_sub(spin_ns));
            while monotonic_ns() < deadline {
                core::hint::spin_loop();
            }
        } else {
            sleep_until_monotonic_ns(deadline);
        }
        let late_ns = monotonic_ns().saturating_sub(deadline);
        if late_ns > period_ns {
            late_ticks += 1;
        }
        max_late_ns = max_late_ns.max(late_ns);
        match &output {
            Output::Topics(publishers) => {
                for (id, publisher) in (0u32..).zip(publishers) {
                    let sample = synthetic(id, k, period_ns);
                    publisher.send_with(|slot| {
                        *slot = sample;
                        slot.send_time_ns = monotonic_ns();
                    })?;
                }
            }
            Output::Farm(batch) => {
                // One time stamp for the batch, taken before it is written: every sample's
                // latency then includes the writing of those before it.
                let send_ns = monotonic_ns();
                batch.send_with(args.wecs as usize, |i| SensorSample {
                    send_time_ns: send_ns,
                    ..synthetic(i as u32, k, period_ns)
                })?;
            }
        }
        // One wake-up per tick for all WECs (messages/README.md, "Ticks").
        tick.notify()?;
        k += 1;
    }
    let summary = PublishSummary {
        rate_hz: args.rate,
        wecs: args.wecs,
        sent_per_wec: k,
        wall_s: monotonic_ns().saturating_sub(start_ns) as f64 * 1e-9,
        late_ticks,
        max_late_us: max_late_ns as f64 * 1e-3,
        rt_degraded,
    };
    tracing::info!(?summary, "synthetic publisher stopped");
    Ok(summary)
}

/// `wec-soak publish`: runs and writes the summary.
pub fn main(args: &PublishArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::install().context("installing the SIGINT/SIGTERM handler")?;
    let summary = run(args, &shutdown)?;
    let text = serde_json::to_string_pretty(&summary)?;
    std::fs::write(&args.json_summary, text)
        .with_context(|| format!("writing {}", args.json_summary.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_samples_are_valid_and_sequenced() {
        for k in 0..10_000u64 {
            let s = synthetic(3, k, 1_000_000);
            assert_eq!((s.seq, s.wec_id, s.sample_time_ns), (k, 3, k * 1_000_000));
            assert_eq!(s.flags, SENSOR_Z_VALID | SENSOR_F_EM_VALID);
            assert!(s.z_m.abs() <= 0.5 && s.f_em_n.abs() < 6_000.0);
        }
    }
}
