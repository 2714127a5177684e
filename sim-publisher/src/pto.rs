//! The live plant's side of the closed loop: receiving each buoy's `PtoCommand`s on
//! `wec/{id}/pto/command` between the plant's periods, time-stamping them, and measuring the
//! loop: from the sensor sample's send (carried in the command) to the command's receipt by the
//! plant, which applies it from that instant ([`wec_plant::pto`] judges it).
//!
//! Between its deadlines the plant waits on the command topics: in event mode it sleeps in a
//! WaitSet on their listeners until shortly before the next deadline and then sleeps to the
//! deadline itself (so the pacing stays exact); in busy-poll mode it spins on them up to the
//! deadline. A command's arrival, as a fraction of the period, is where it takes over in the
//! plant's integration of that period.
//!
//! A period is *late* when the command computed from the sample that opened it had not arrived
//! by the deadline that closes it (the loop did not close within one sample period); periods
//! count from the buoy's first command. Nothing here allocates after [`CommandIntake::open`].

use serde::{Deserialize, Serialize};
use wec_messages::{PtoCommand, pto_command_service};
use wec_plant::PtoCounters;
use wec_process::latency::{LatencyStats, LatencySummary};
use wec_transport::{
    IpcNode, Shutdown, TopicSubscriber, TransportError, WaitConfig, WaitMode, Waiter, monotonic_ns,
    sleep_until_monotonic_ns,
};

/// In event mode the WaitSet wait ends this long before the deadline; the plant sleeps the rest
/// with an absolute `clock_nanosleep`, whose wake-up is more precise.
pub const EVENT_MARGIN_NS: u64 = 200_000;

/// The loop's timing and the commands' fate over a run, all buoys together.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopSummary {
    /// How the plant waited for commands: `event` or `busy-poll`.
    pub wait: WaitMode,
    /// Commands received.
    pub commands: u64,
    /// Periods since each buoy's first command, summed over the buoys.
    pub periods: u64,
    /// Of those, periods whose command (from the sample that opened them) had not arrived by the
    /// deadline that closes them.
    pub late_periods: u64,
    /// `late_periods / periods`.
    pub late_fraction: f64,
    /// Sensor send to command receipt by the plant, ns (`null` without commands).
    pub latency_ns: Option<LatencySummary>,
    /// What the converters did with the commands (summed over the buoys).
    pub counters: PtoCounters,
}

/// The command topics of the plant's buoys and the loop's statistics.
#[derive(Debug)]
pub struct CommandIntake {
    ids: Vec<u32>,
    subs: Vec<TopicSubscriber<PtoCommand>>,
    waiter: Waiter,
    mode: WaitMode,
    latency: LatencyStats,
    /// Per buoy: the newest source seq received before the current deadline.
    newest: Vec<Option<u64>>,
    commands: u64,
    periods: u64,
    late: u64,
}

impl CommandIntake {
    /// Subscribes to the command topics of WECs `ids` (creating them if no controller runs
    /// yet); `mode` is how to wait (`predictive` is taken as `event`).
    pub fn open(node: &IpcNode, ids: &[u32], mode: WaitMode) -> Result<Self, TransportError> {
        let subs = ids
            .iter()
            .map(|&id| TopicSubscriber::open(node, &pto_command_service(id)))
            .collect::<Result<Vec<_>, _>>()?;
        let mode = match mode {
            WaitMode::BusyPoll => WaitMode::BusyPoll,
            _ => WaitMode::Event,
        };
        Ok(Self {
            ids: ids.to_vec(),
            subs,
            waiter: Waiter::new(WaitConfig::new(mode))?,
            mode,
            latency: LatencyStats::new(),
            newest: vec![None; ids.len()],
            commands: 0,
            periods: 0,
            late: 0,
        })
    }

    /// Receives commands until `deadline_ns` (`CLOCK_MONOTONIC`), the end of the period that
    /// began at `start_ns` after sample `seq` of every buoy, and hands each to `deliver(buoy
    /// index, command, fraction of the period at its arrival)`. Returns at the deadline (or at
    /// once on shutdown), then accounts the period: on time if each buoy had the command of
    /// sample `seq`.
    pub fn receive_until(
        &mut self,
        seq: u64,
        start_ns: u64,
        deadline_ns: u64,
        shutdown: &Shutdown,
        mut deliver: impl FnMut(usize, &PtoCommand, f64),
    ) -> Result<(), TransportError> {
        let span = deadline_ns.saturating_sub(start_ns).max(1) as f64;
        loop {
            self.drain(start_ns, span, &mut deliver)?;
            let now = monotonic_ns();
            if now >= deadline_ns || shutdown.requested() {
                break;
            }
            match self.mode {
                WaitMode::BusyPoll => core::hint::spin_loop(),
                _ => {
                    let until = deadline_ns.saturating_sub(EVENT_MARGIN_NS);
                    if now >= until {
                        sleep_until_monotonic_ns(deadline_ns);
                    } else {
                        self.waiter.wait_until(&self.subs, shutdown, until)?;
                    }
                }
            }
        }
        for &newest in self.newest.iter().flatten() {
            self.periods += 1;
            if newest < seq {
                self.late += 1;
            }
        }
        Ok(())
    }

    fn drain(
        &mut self,
        start_ns: u64,
        span: f64,
        deliver: &mut impl FnMut(usize, &PtoCommand, f64),
    ) -> Result<(), TransportError> {
        for (i, sub) in self.subs.iter().enumerate() {
            while let Some(cmd) = sub.try_recv()? {
                let now = monotonic_ns();
                self.commands += 1;
                if cmd.wec_id == self.ids[i]
                    && cmd.sensor_send_time_ns != 0
                    && cmd.sensor_send_time_ns <= now
                {
                    self.latency.record(now - cmd.sensor_send_time_ns);
                    let n = &mut self.newest[i];
                    *n = Some(n.map_or(cmd.source_seq, |n| n.max(cmd.source_seq)));
                }
                let fraction = now.saturating_sub(start_ns) as f64 / span;
                deliver(i, &cmd, fraction.min(1.0));
            }
        }
        Ok(())
    }

    /// The latencies of the window since the last call, for the periodic log (then a new
    /// window).
    pub fn take_window(&mut self) -> Option<wec_process::latency::WindowLatency> {
        let w = self.latency.window();
        self.latency.reset_window();
        w
    }

    /// The run so far, with the converters' counters summed by the caller.
    pub fn summary(&self, counters: PtoCounters) -> LoopSummary {
        LoopSummary {
            wait: self.mode,
            commands: self.commands,
            periods: self.periods,
            late_periods: self.late,
            late_fraction: self.late as f64 / self.periods.max(1) as f64,
            latency_ns: self.latency.summary(),
            counters,
        }
    }
}

/// Adds `b`'s counts to `a`.
pub fn add_counters(a: &mut PtoCounters, b: &PtoCounters) {
    a.received += b.received;
    a.accepted += b.accepted;
    a.clamped += b.clamped;
    a.rejected_wrong_wec += b.rejected_wrong_wec;
    a.rejected_non_finite += b.rejected_non_finite;
    a.rejected_out_of_range += b.rejected_out_of_range;
    a.rejected_stale += b.rejected_stale;
    a.fallback_periods += b.fallback_periods;
    a.fallback_entries += b.fallback_entries;
}
