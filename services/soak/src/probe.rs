//! The latency probe (`wec-soak probe`, started by the orchestrator): subscribes to every WEC's
//! EKF estimates as a controller would, and records per sample, from the estimate's time
//! stamps and its own receipt time (all `CLOCK_MONOTONIC`):
//!
//! | stage                  | value                                          |
//! |------------------------|------------------------------------------------|
//! | sensor -> estimator    | `receive_time_ns - sensor_send_time_ns`        |
//! | estimator processing   | `send_time_ns - receive_time_ns`               |
//! | estimate -> probe      | probe receipt - `send_time_ns`                 |
//! | end to end             | probe receipt - `sensor_send_time_ns`          |
//!
//! each in an HdrHistogram (1 ns .. 60 s, 3 significant digits, allocated up front), a
//! per-second series of the end-to-end p50 / p99 / max, and per WEC which sequence numbers
//! arrived: matched (distinct), duplicates, reordered. Per sample: no allocation, no lock, no
//! log. At SIGTERM it writes everything as JSON (histograms in their V2 encoding) for the
//! orchestrator.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use wec_config::{EstimatorConfig, WaitMode};
use wec_messages::{
    ESTIMATE_FILTER_RESET, ESTIMATE_GAP_FILLED, ESTIMATE_SAMPLE_REJECTED, ESTIMATES_TICK_SERVICE,
    Estimate, FilterKind, estimate_service, farm_estimate_service,
};
use wec_transport::{
    BatchSubscriber, Shutdown, TickGroup, WaitConfig, WaitOutcome, WaitStats, Waiter, monotonic_ns,
    open_node,
};

use crate::apply_realtime;
use crate::hist::{encode, interval_histogram, latency_histogram};

/// Most WECs one soak run serves.
pub const MAX_SOAK_WECS: u32 = 10_000;

/// Sequence numbers remembered behind the highest one seen, per WEC, to tell a late sample
/// (reordered) from a second copy (duplicate). Older arrivals are counted as `too_late`.
pub const SEQ_WINDOW: u64 = 1 << 16;

/// What every role of the pipeline started by `wec-soak` is told (the probe, the bare relay).
#[derive(Debug, Clone, clap::Args)]
pub struct RoleArgs {
    /// iceoryx2 prefix of the deployment.
    #[arg(long)]
    pub prefix: String,
    /// Number of WECs; ids 0..N-1.
    #[arg(long = "wec-count")]
    pub wecs: u32,
    /// Samples per second per WEC (the predictive wait's period).
    #[arg(long)]
    pub rate: u32,
    /// How to wait for input.
    #[arg(long, value_parser = wec_process::cli::wait_mode_parser())]
    pub wait: WaitMode,
    /// Pin to this CPU (a warning if not permitted).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (a warning if not permitted).
    #[arg(long)]
    pub fifo: Option<i32>,
    /// Read (probe) or write (relay) the farm batches, `wec/farm/sensors` and
    /// `wec/farm/estimate/ekf`, as the estimator with `--wake farm` (`messages/README.md`,
    /// "Farm batches").
    #[arg(long)]
    pub farm: bool,
}

/// `wec-soak probe`: the latency probe (started by `wec-soak`, not by hand).
#[derive(Debug, Clone, clap::Args)]
pub struct ProbeArgs {
    /// Where, how many, how fast, how it waits.
    #[command(flatten)]
    pub role: RoleArgs,
    /// Write the measurements to this JSON file at exit.
    #[arg(long)]
    pub out: PathBuf,
}

/// Which sequence numbers of one WEC arrived, over a window of SEQ_WINDOW numbers: the soak
/// matches every estimate to a sent sample (`wec_messages::SeqTracker` is the client-side
/// accounting with a 64-number window; this one counts distinct matches for the loss figure).
#[derive(Debug, Clone)]
pub struct MatchTracker {
    seen: Vec<u64>,
    highest: Option<u64>,
    /// The tally so far.
    pub tally: WecTally,
}

/// What arrived for one WEC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WecTally {
    /// The WEC id.
    pub wec_id: u32,
    /// Distinct sequence numbers received (each is a sensor sample with its estimate).
    pub matched: u64,
    /// Lowest sequence number received (`None` if nothing arrived).
    pub first_seq: Option<u64>,
    /// Highest sequence number received.
    pub highest_seq: Option<u64>,
    /// Estimates of a sequence number already received.
    pub duplicates: u64,
    /// Estimates that arrived after one with a higher sequence number (and were new).
    pub reordered: u64,
    /// Estimates more than [`SEQ_WINDOW`] behind the highest (neither matched nor told apart).
    pub too_late: u64,
    /// Forward jumps of the sequence number by more than one (holes, possibly filled later).
    pub jumps: u64,
    /// Estimates whose `wec_id` is not the topic's.
    pub foreign: u64,
    /// Estimates flagged `ESTIMATE_GAP_FILLED`: the estimator saw a hole in its input.
    pub flagged_gap_filled: u64,
    /// Estimates flagged `ESTIMATE_SAMPLE_REJECTED`.
    pub flagged_rejected: u64,
    /// Estimates flagged `ESTIMATE_FILTER_RESET`.
    pub flagged_reset: u64,
}

impl MatchTracker {
    /// A tracker for WEC `wec_id`.
    pub fn new(wec_id: u32) -> Self {
        Self {
            seen: vec![0; (SEQ_WINDOW / 64) as usize],
            highest: None,
            tally: WecTally {
                wec_id,
                ..WecTally::default()
            },
        }
    }

    #[inline]
    fn bit(seq: u64) -> (usize, u64) {
        let i = seq % SEQ_WINDOW;
        ((i / 64) as usize, 1u64 << (i % 64))
    }

    #[inline]
    fn test_and_set(&mut self, seq: u64) -> bool {
        let (word, mask) = Self::bit(seq);
        let was = self.seen[word] & mask != 0;
        self.seen[word] |= mask;
        was
    }

    #[inline]
    fn clear(&mut self, seq: u64) {
        let (word, mask) = Self::bit(seq);
        self.seen[word] &= !mask;
    }

    /// Accounts for an estimate of sequence number `seq`.
    #[inline]
    pub fn on_seq(&mut self, seq: u64) {
        let t = &mut self.tally;
        t.first_seq = Some(t.first_seq.map_or(seq, |f| f.min(seq)));
        match self.highest {
            None => {
                self.highest = Some(seq);
                self.tally.highest_seq = Some(seq);
                self.test_and_set(seq);
                self.tally.matched += 1;
            }
            Some(h) if seq > h => {
                if seq - h > 1 {
                    self.tally.jumps += 1;
                }
                // The slots of h+1 ..= seq now stand for these numbers: none seen yet.
                if seq - h >= SEQ_WINDOW {
                    self.seen.fill(0);
                } else {
                    for s in h + 1..seq {
                        self.clear(s);
                    }
                    self.clear(seq);
                }
                self.test_and_set(seq);
                self.highest = Some(seq);
                self.tally.highest_seq = Some(seq);
                self.tally.matched += 1;
            }
            Some(h) => {
                if h - seq >= SEQ_WINDOW {
                    self.tally.too_late += 1;
                } else if self.test_and_set(seq) {
                    self.tally.duplicates += 1;
                } else {
                    self.tally.matched += 1;
                    self.tally.reordered += 1;
                }
            }
        }
    }
}

/// One second of the end-to-end latency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SecondPoint {
    /// CLOCK_MONOTONIC at the end of the second, ns.
    pub end_ns: u64,
    /// Estimates received in it.
    pub count: u64,
    /// Median end-to-end latency, us (0 if none).
    pub p50_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// Maximum, us.
    pub max_us: f64,
}

/// [`WaitStats`] as JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WaitCounts {
    /// `wait` calls.
    pub calls: u64,
    /// Calls that found an estimate queued on entry.
    pub ready_on_entry: u64,
    /// Detected after a WaitSet wake-up.
    pub event_wakeups: u64,
    /// Detected while spinning.
    pub spin_hits: u64,
    /// Predictive: found right after the sleep.
    pub early_arrivals: u64,
    /// Predictive: windows without an arrival.
    pub fallbacks: u64,
    /// Calls that ended by timeout.
    pub timeouts: u64,
    /// Waits that slept to the timeout and then found an estimate queued, after the first
    /// estimates (`Recorder::after_drain`): each a lost wake-up.
    #[serde(default)]
    pub found_after_timeout: u64,
}

impl From<WaitStats> for WaitCounts {
    fn from(s: WaitStats) -> Self {
        Self {
            calls: s.calls,
            ready_on_entry: s.ready_on_entry,
            event_wakeups: s.event_wakeups,
            spin_hits: s.spin_hits,
            early_arrivals: s.early_arrivals,
            fallbacks: s.fallbacks,
            timeouts: s.timeouts,
            found_after_timeout: s.found_after_timeout,
        }
    }
}

/// What the probe hands the orchestrator.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProbeReport {
    /// Per WEC, in id order.
    pub wecs: Vec<WecTally>,
    /// End to end, ns, V2-encoded (see [`crate::hist::decode`]).
    pub e2e: String,
    /// Sensor send to estimator receipt, ns.
    pub sensor_to_estimator: String,
    /// Estimator receipt to estimate sent, ns.
    pub estimator_processing: String,
    /// Estimate sent to probe receipt, ns.
    pub estimate_to_probe: String,
    /// End-to-end latency per second.
    pub series: Vec<SecondPoint>,
    /// How the probe's waits ended.
    pub wait: WaitCounts,
    /// CPU pinning or SCHED_FIFO was asked for but refused.
    pub rt_degraded: bool,
}

/// The probe's measurements while running.
pub struct Recorder {
    trackers: Vec<MatchTracker>,
    e2e: Histogram<u64>,
    sensor_to_estimator: Histogram<u64>,
    estimator_processing: Histogram<u64>,
    estimate_to_probe: Histogram<u64>,
    second: Histogram<u64>,
    second_end_ns: Option<u64>,
    series: Vec<SecondPoint>,
    /// The waiter's `found_after_timeout` when the first estimates had arrived.
    startup_found: Option<u64>,
}

impl Recorder {
    /// A recorder for WEC ids `0..wecs`, with room for `expected_s` seconds of series.
    pub fn new(wecs: u32, expected_s: usize) -> Self {
        Self {
            trackers: (0..wecs).map(MatchTracker::new).collect(),
            e2e: latency_histogram(),
            sensor_to_estimator: latency_histogram(),
            estimator_processing: latency_histogram(),
            estimate_to_probe: latency_histogram(),
            second: interval_histogram(),
            second_end_ns: None,
            series: Vec::with_capacity(expected_s + 64),
            startup_found: None,
        }
    }

    /// Records estimate `e` of the WEC at position `index`, received at `receipt_ns`.
    #[inline]
    pub fn record(&mut self, index: usize, e: &Estimate, receipt_ns: u64) {
        let tracker = &mut self.trackers[index];
        if e.wec_id != tracker.tally.wec_id {
            tracker.tally.foreign += 1;
            return;
        }
        tracker.on_seq(e.seq);
        let t = &mut tracker.tally;
        t.flagged_gap_filled += u64::from(e.flags & ESTIMATE_GAP_FILLED != 0);
        t.flagged_rejected += u64::from(e.flags & ESTIMATE_SAMPLE_REJECTED != 0);
        t.flagged_reset += u64::from(e.flags & ESTIMATE_FILTER_RESET != 0);
        let ns = |later: u64, earlier: u64| later.saturating_sub(earlier).max(1);
        let e2e = ns(receipt_ns, e.sensor_send_time_ns);
        self.e2e.saturating_record(e2e);
        self.second.saturating_record(e2e);
        self.sensor_to_estimator
            .saturating_record(ns(e.receive_time_ns, e.sensor_send_time_ns));
        self.estimator_processing
            .saturating_record(ns(e.send_time_ns, e.receive_time_ns));
        self.estimate_to_probe
            .saturating_record(ns(receipt_ns, e.send_time_ns));
        if self.second_end_ns.is_none() {
            self.second_end_ns = Some(receipt_ns + 1_000_000_000);
        }
    }

    /// Call after each drain with the waiter's `found_after_timeout`: the first time estimates
    /// have arrived, remembers how many came with them, which the report leaves out. That is
    /// the start-up: a subscriber connects to a new publisher lazily, so the first estimates of
    /// a pipeline that starts after the probe can wait unseen for a wait's timeout.
    #[inline]
    pub fn after_drain(&mut self, found_after_timeout: u64) {
        if self.startup_found.is_none() && self.second_end_ns.is_some() {
            self.startup_found = Some(found_after_timeout);
        }
    }

    /// Closes the seconds that ended before `now_ns` (call it between drains, not per sample).
    pub fn roll(&mut self, now_ns: u64) {
        while let Some(end) = self.second_end_ns
            && now_ns >= end
        {
            self.close_second(end);
            self.second_end_ns = Some(end + 1_000_000_000);
        }
    }

    fn close_second(&mut self, end_ns: u64) {
        let h = &self.second;
        let us = |ns: u64| ns as f64 * 1e-3;
        let point = if h.is_empty() {
            SecondPoint {
                end_ns,
                count: 0,
                p50_us: 0.0,
                p99_us: 0.0,
                max_us: 0.0,
            }
        } else {
            SecondPoint {
                end_ns,
                count: h.len(),
                p50_us: us(h.value_at_quantile(0.5)),
                p99_us: us(h.value_at_quantile(0.99)),
                max_us: us(h.max()),
            }
        };
        self.series.push(point);
        self.second.reset();
    }

    /// The report, closing the last partial second.
    pub fn finish(mut self, wait: WaitStats, rt_degraded: bool) -> anyhow::Result<ProbeReport> {
        if !self.second.is_empty() {
            let end = self.second_end_ns.unwrap_or_else(monotonic_ns);
            self.close_second(end.min(monotonic_ns()));
        }
        Ok(ProbeReport {
            wecs: self.trackers.iter().map(|t| t.tally).collect(),
            e2e: encode(&self.e2e)?,
            sensor_to_estimator: encode(&self.sensor_to_estimator)?,
            estimator_processing: encode(&self.estimator_processing)?,
            estimate_to_probe: encode(&self.estimate_to_probe)?,
            series: self.series,
            wait: WaitCounts {
                found_after_timeout: wait
                    .found_after_timeout
                    .saturating_sub(self.startup_found.unwrap_or(wait.found_after_timeout)),
                ..wait.into()
            },
            rt_degraded,
        })
    }
}

/// The probe's wait configuration: the predictive window mirrors the estimator's
/// (`daemon.predictive_margin_s` of the built-in configuration, late window at least a quarter
/// period).
pub fn wait_config(mode: WaitMode, rate_hz: u32) -> WaitConfig {
    let period = Duration::from_nanos(1_000_000_000 / u64::from(rate_hz.max(1)));
    let mut cfg = WaitConfig::new(mode).with_sample_period(period);
    if mode == WaitMode::Predictive {
        let margin = Duration::from_secs_f64(EstimatorConfig::default().daemon.predictive_margin_s);
        cfg = cfg.with_window(margin, margin.max(period / 4));
    }
    cfg
}

/// Runs until `shutdown`, then returns the measurements.
pub fn run(probe: &ProbeArgs, shutdown: &Shutdown) -> anyhow::Result<ProbeReport> {
    let args = &probe.role;
    anyhow::ensure!(
        args.wecs > 0 && args.wecs <= MAX_SOAK_WECS,
        "--wec-count {}: must be within 1 ..= {MAX_SOAK_WECS}",
        args.wecs
    );
    let rt_degraded = apply_realtime("probe", args.cpu, args.fifo);
    if let Err(e) = wec_process::raise_open_file_limit() {
        tracing::warn!("keeping the open-file limit: {e}");
    }
    let node = open_node(&args.prefix, "wec-soak-probe")?;
    if args.farm {
        return run_farm(args, &node, shutdown, rt_degraded);
    }
    // Woken once per estimator pass by the estimates' tick, whatever the number of WECs.
    let names: Vec<String> = (0..args.wecs)
        .map(|id| estimate_service(id, FilterKind::Ekf))
        .collect();
    let group = [TickGroup::<Estimate>::open(
        &node,
        ESTIMATES_TICK_SERVICE,
        &names,
    )?];
    let subs = group[0].subscribers();
    let mut waiter = Waiter::new(wait_config(args.wait, args.rate))?;
    let mut waiter = waiter.attach(&group)?;
    let mut rec = Recorder::new(args.wecs, 4 * 3600);
    tracing::info!(
        wecs = args.wecs,
        wait = args.wait.as_str(),
        "probe subscribed"
    );
    println!("ready: {} estimate topics", subs.len());
    std::io::stdout().flush().context("stdout")?;
    loop {
        let outcome = waiter.wait(shutdown)?;
        for (i, sub) in subs.iter().enumerate() {
            while let Some(e) = sub.try_recv()? {
                rec.record(i, &e, monotonic_ns());
            }
        }
        rec.after_drain(waiter.stats().found_after_timeout);
        rec.roll(monotonic_ns());
        if outcome == WaitOutcome::Shutdown {
            break;
        }
    }
    let stats = waiter.stats();
    tracing::info!(?stats, "probe stopped");
    rec.finish(stats, rt_degraded)
}

/// The probe of a farm: each estimator pass's estimates as one batch of
/// `wec/farm/estimate/ekf`, woken by the estimates' tick.
fn run_farm(
    args: &RoleArgs,
    node: &wec_transport::IpcNode,
    shutdown: &Shutdown,
    rt_degraded: bool,
) -> anyhow::Result<ProbeReport> {
    let batch = [BatchSubscriber::<Estimate>::open(
        node,
        &farm_estimate_service(FilterKind::Ekf),
        ESTIMATES_TICK_SERVICE,
    )?];
    let mut waiter = Waiter::new(wait_config(args.wait, args.rate))?;
    let mut waiter = waiter.attach(&batch)?;
    let mut rec = Recorder::new(args.wecs, 4 * 3600);
    tracing::info!(
        wecs = args.wecs,
        wait = args.wait.as_str(),
        "probe subscribed to the farm batches"
    );
    println!("ready: 1 farm batch topic");
    std::io::stdout().flush().context("stdout")?;
    loop {
        let outcome = waiter.wait(shutdown)?;
        loop {
            let receipt_ns = monotonic_ns();
            // An id beyond the run's WECs lands on WEC 0's tracker, which counts it foreign.
            let taken = batch[0].recv_each(|e| {
                let index = if e.wec_id < args.wecs {
                    e.wec_id as usize
                } else {
                    0
                };
                rec.record(index, e, receipt_ns);
            })?;
            if taken.is_none() {
                break;
            }
        }
        rec.after_drain(waiter.stats().found_after_timeout);
        rec.roll(monotonic_ns());
        if outcome == WaitOutcome::Shutdown {
            break;
        }
    }
    let stats = waiter.stats();
    tracing::info!(?stats, "probe stopped");
    rec.finish(stats, rt_degraded)
}

/// `wec-soak probe`: runs and writes the report.
pub fn main(args: &ProbeArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::install().context("installing the SIGINT/SIGTERM handler")?;
    let report = run(args, &shutdown)?;
    let text = serde_json::to_string(&report)?;
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tally(seqs: &[u64]) -> WecTally {
        let mut t = MatchTracker::new(0);
        for &s in seqs {
            t.on_seq(s);
        }
        t.tally
    }

    #[test]
    fn in_order_stream() {
        let t = tally(&(0..1000).collect::<Vec<_>>());
        assert_eq!(
            (t.matched, t.duplicates, t.reordered, t.jumps),
            (1000, 0, 0, 0)
        );
        assert_eq!((t.first_seq, t.highest_seq), (Some(0), Some(999)));
    }

    #[test]
    fn holes_duplicates_and_late_arrivals() {
        let t = tally(&[0, 1, 2, 5, 5, 3, 3, 6, 1]);
        assert_eq!(t.matched, 6, "0 1 2 3 5 6");
        assert_eq!(t.duplicates, 3, "5, 3 and 1 again");
        assert_eq!(t.reordered, 1, "3 after 5");
        assert_eq!(t.jumps, 1, "2 -> 5");
    }

    #[test]
    fn the_window_wraps_without_false_duplicates() {
        let mut t = MatchTracker::new(0);
        for s in 0..3 * SEQ_WINDOW {
            t.on_seq(s);
        }
        t.on_seq(10 * SEQ_WINDOW);
        t.on_seq(10 * SEQ_WINDOW - 5);
        t.on_seq(2);
        let t = t.tally;
        assert_eq!(t.matched, 3 * SEQ_WINDOW + 2);
        assert_eq!((t.duplicates, t.reordered, t.too_late), (0, 1, 1));
    }

    #[test]
    fn lost_wake_ups_are_counted_after_the_first_estimates() {
        let found = |n: u64| WaitStats {
            found_after_timeout: n,
            ..WaitStats::default()
        };
        let mut rec = Recorder::new(1, 10);
        rec.after_drain(1); // waits before anything arrived
        rec.record(0, &Estimate::default(), 1_000);
        rec.after_drain(2); // the first estimates, found after a timeout
        rec.after_drain(4);
        let report = rec.finish(found(5), false).unwrap();
        assert_eq!(report.wait.found_after_timeout, 3);
        let mut idle = Recorder::new(1, 10);
        idle.after_drain(2);
        let report = idle.finish(found(2), false).unwrap();
        assert_eq!(
            report.wait.found_after_timeout, 0,
            "no estimate ever arrived"
        );
    }

    #[test]
    fn stages_come_from_the_time_stamps() {
        let mut rec = Recorder::new(1, 10);
        let e = Estimate {
            seq: 0,
            sensor_send_time_ns: 1_000_000,
            receive_time_ns: 1_010_000,
            send_time_ns: 1_011_000,
            wec_id: 0,
            ..Estimate::default()
        };
        rec.record(0, &e, 1_031_000);
        let other = Estimate { wec_id: 5, ..e };
        rec.record(0, &other, 1_031_000);
        rec.roll(1_031_000 + 2_000_000_000);
        let report = rec.finish(WaitStats::default(), false).unwrap();
        let h = |s: &str| crate::hist::decode(s).unwrap();
        assert!((h(&report.e2e).max() as i64 - 31_000).abs() < 32);
        assert!((h(&report.sensor_to_estimator).value_at_quantile(0.5) as i64 - 10_000).abs() < 10);
        assert!((h(&report.estimator_processing).value_at_quantile(0.5) as i64 - 1_000).abs() < 2);
        assert!((h(&report.estimate_to_probe).value_at_quantile(0.5) as i64 - 20_000).abs() < 20);
        assert_eq!(report.wecs[0].matched, 1);
        assert_eq!(report.wecs[0].foreign, 1);
        assert_eq!(
            report.series.len(),
            2,
            "the second with the sample and an empty one"
        );
        assert_eq!(report.series[0].count, 1);
        assert_eq!(report.series[1].count, 0);
    }
}
