//! The soak report: what `soak.json` holds and the table `wec-soak` prints.

use std::fmt::Write as _;

use comfy_table::{Cell, CellAlignment, ContentArrangement, Table};
use serde::Serialize;

use wec_plant::PtoCounters;
use wec_process::latency::LatencySummary;
use wec_sim::pto::LoopSummary;

use crate::hist::Percentiles;
use crate::probe::WaitCounts;
use crate::procstat::{ProcPoint, ProcSummary};

/// What was run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunConfig {
    /// Samples per second per WEC.
    pub rate_hz: u32,
    /// WECs through the one estimator daemon.
    pub wecs: u32,
    /// Planned seconds of publishing.
    pub duration_s: f64,
    /// The estimator's and the probe's wait mode.
    pub wait: String,
    /// `synthetic` or `plant`.
    pub source: String,
    /// iceoryx2 prefix of the run.
    pub prefix: String,
    /// CPU of the publisher, estimator, probe (if pinned).
    pub cpus: [Option<usize>; 3],
    /// SCHED_FIFO priority of all three (if asked for).
    pub fifo: Option<i32>,
    /// What ran in the estimator's place: its configuration file, or the bare relay.
    pub estimator: String,
    /// The estimator's threads.
    pub threads: u32,
    /// What woke the estimator: `tick` or `per-topic`.
    pub wake: String,
}

/// The run against its floor (`wec-soak --baseline`): the same publisher, probe, rate, WECs,
/// payload sizes and wait mode around a bare relay instead of the estimator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Baseline {
    /// The floor's end to end, us.
    pub e2e_us: Percentiles,
    /// Samples the floor lost.
    pub lost: u64,
    /// The floor relay's CPU, % of one core.
    pub relay_cpu_avg_pct: Option<f64>,
    /// This run's end-to-end median over the floor's.
    pub p50_ratio: f64,
    /// This run's end-to-end p99.9 over the floor's.
    pub p999_ratio: f64,
    /// `--rounds K` (K > 1): every pair of a floor and a run, in the order they ran; the
    /// fields above are the last pair's.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rounds: Vec<Round>,
    /// The median over `rounds` of the p50 ratios (K > 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p50_ratio_median: Option<f64>,
    /// The median over `rounds` of the p99.9 ratios (K > 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p999_ratio_median: Option<f64>,
}

/// One pair of `--baseline --rounds K`: a floor, then the run right after it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Round {
    /// The floor's end-to-end p50 and p99.9, us.
    pub floor_p50_us: f64,
    /// See `floor_p50_us`.
    pub floor_p999_us: f64,
    /// The run's end-to-end p50 and p99.9, us.
    pub p50_us: f64,
    /// See `p50_us`.
    pub p999_us: f64,
    /// `p50_us / floor_p50_us`.
    pub p50_ratio: f64,
    /// `p999_us / floor_p999_us`.
    pub p999_ratio: f64,
    /// Other work during the floor and during the run, % of all cores ([`Machine::others_pct`]).
    pub floor_others_pct: f64,
    /// See `floor_others_pct`.
    pub others_pct: f64,
    /// Samples lost by the floor and by the run.
    pub floor_lost: u64,
    /// See `floor_lost`.
    pub lost: u64,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::NAN }
}

/// The median of `values` (the mean of the middle two for an even count); NaN for none. NaNs
/// sort last, so a pair with an empty floor does not move the median of the others.
fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    let finite = v.iter().take_while(|x| !x.is_nan()).count();
    match finite {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The smallest and largest of the finite `values`; NaN, NaN for none.
fn spread(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|x| x.is_finite())
        .fold((f64::NAN, f64::NAN), |(lo, hi), x| (lo.min(x), hi.max(x)))
}

impl Baseline {
    /// `run` compared with `floor`.
    pub fn compare(run: &Report, floor: &Report) -> Self {
        Self {
            e2e_us: floor.e2e_us,
            lost: floor.lost,
            relay_cpu_avg_pct: floor.processes.estimator.as_ref().map(|p| p.cpu_avg_pct),
            p50_ratio: ratio(run.e2e_us.p50, floor.e2e_us.p50),
            p999_ratio: ratio(run.e2e_us.p999, floor.e2e_us.p999),
            rounds: Vec::new(),
            p50_ratio_median: None,
            p999_ratio_median: None,
        }
    }

    /// `--rounds K`: the pairs `(floor, run)` in the order they ran. The fields of
    /// [`compare`](Self::compare) are the last pair's; `rounds` has every pair, and the
    /// medians of their ratios are the figures that a drift of the machine over the runs moves
    /// least (each floor runs just before its run, so what changes slowly falls on both).
    /// None for no pairs.
    pub fn of_rounds(pairs: &[(Report, Report)]) -> Option<Self> {
        let (last_floor, last_run) = pairs.last()?;
        let mut b = Self::compare(last_run, last_floor);
        if pairs.len() > 1 {
            b.rounds = pairs
                .iter()
                .map(|(floor, run)| Round {
                    floor_p50_us: floor.e2e_us.p50,
                    floor_p999_us: floor.e2e_us.p999,
                    p50_us: run.e2e_us.p50,
                    p999_us: run.e2e_us.p999,
                    p50_ratio: ratio(run.e2e_us.p50, floor.e2e_us.p50),
                    p999_ratio: ratio(run.e2e_us.p999, floor.e2e_us.p999),
                    floor_others_pct: floor.machine.others_pct,
                    others_pct: run.machine.others_pct,
                    floor_lost: floor.lost,
                    lost: run.lost,
                })
                .collect();
            b.p50_ratio_median = Some(median(b.rounds.iter().map(|r| r.p50_ratio)));
            b.p999_ratio_median = Some(median(b.rounds.iter().map(|r| r.p999_ratio)));
        }
        Some(b)
    }
}

/// The machine during the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    /// CPU model.
    pub cpu: String,
    /// Hardware threads available.
    pub cores: usize,
    /// 1-minute load average when the run started.
    pub load_start: f64,
    /// 1-minute load average when the run ended.
    pub load_end: f64,
    /// Busy share of all cores over the run, %.
    pub busy_pct: f64,
    /// Busy share of all cores not used by the soak's processes, %: other work competing with
    /// the pipeline (builds, other tests). Above a few percent the latencies are pessimistic.
    pub others_pct: f64,
}

/// The three stages of an estimate's way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stages {
    /// Sensor sample sent to estimator receipt (publisher notify, estimator wake-up).
    pub sensor_to_estimator: Percentiles,
    /// Estimator receipt to estimate sent (validation, filter step, loan and write).
    pub estimator_processing: Percentiles,
    /// Estimate sent to probe receipt (estimator notify, probe wake-up).
    pub estimate_to_probe: Percentiles,
}

/// The processes, as sampled once a second.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Processes {
    /// The sensor publisher (synthetic or `wec-sim run`).
    pub publisher: Option<ProcSummary>,
    /// `wec-estimator`.
    pub estimator: Option<ProcSummary>,
    /// The probe.
    pub probe: Option<ProcSummary>,
    /// `wec-controller` (`--closed-loop` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<ProcSummary>,
}

/// The loop's latency, sensor send to command received by the plant, us.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopLatency {
    /// Commands timed.
    pub count: u64,
    /// Smallest, exact.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest, exact.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl From<&LatencySummary> for LoopLatency {
    fn from(s: &LatencySummary) -> Self {
        let us = |ns: u64| ns as f64 * 1e-3;
        Self {
            count: s.count,
            min: us(s.min),
            p50: us(s.p50),
            p90: us(s.p90),
            p99: us(s.p99),
            p999: us(s.p99_9),
            max: us(s.max),
            mean: s.mean * 1e-3,
        }
    }
}

/// The closed loop (`--closed-loop`): the plant's own account of the commands it received
/// (its `--json-summary`), with the law that sent them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoop {
    /// The control law of `wec-controller`.
    pub law: String,
    /// How the plant waited for the commands between its periods.
    pub plant_wait: String,
    /// Sensor sample sent to its command received by the plant, us (`None`: no command).
    pub latency_us: Option<LoopLatency>,
    /// Periods since the first command.
    pub periods: u64,
    /// Of those, periods whose command (from the sample that opened them) had not arrived by
    /// the deadline that closes them.
    pub late_periods: u64,
    /// `late_periods / periods`.
    pub late_fraction: f64,
    /// Commands received by the plant.
    pub commands_received: u64,
    /// Commands applied (as sent or clamped to the force limit).
    pub commands_applied: u64,
    /// Commands rejected (another WEC's, non-finite, out of range, stale).
    pub commands_rejected: u64,
    /// The converter's counters, as the plant wrote them.
    pub counters: PtoCounters,
}

impl ClosedLoop {
    /// The section of `law` from the plant's summary of the loop.
    pub fn new(law: &str, plant: &LoopSummary) -> Self {
        let c = plant.counters;
        Self {
            law: law.to_string(),
            plant_wait: plant.wait.as_str().to_string(),
            latency_us: plant.latency_ns.as_ref().map(LoopLatency::from),
            periods: plant.periods,
            late_periods: plant.late_periods,
            late_fraction: plant.late_fraction,
            commands_received: c.received,
            commands_applied: c.accepted + c.clamped,
            commands_rejected: c.rejected(),
            counters: c,
        }
    }
}

/// One WEC's account.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WecLine {
    /// WEC id.
    pub wec_id: u32,
    /// Sensor samples sent.
    pub sent: u64,
    /// Samples the estimator reported received (its last heartbeat; `None` if none came).
    pub estimator_received: Option<u64>,
    /// Estimates the estimator reported published.
    pub estimator_published: Option<u64>,
    /// Distinct estimates the probe received.
    pub matched: u64,
    /// `sent - matched`.
    pub lost: u64,
    /// Second copies.
    pub duplicates: u64,
    /// Late (out-of-order) arrivals.
    pub reordered: u64,
}

/// Where lost samples went missing, from the estimator's counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LossByStage {
    /// Sent but never received by the estimator.
    pub before_estimator: u64,
    /// Received by the estimator but no estimate reached the probe.
    pub after_estimator: u64,
}

/// One second of the latency-over-time series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeriesPoint {
    /// Seconds since the publisher started (end of the second).
    pub t_s: f64,
    /// Estimates received in that second.
    pub count: u64,
    /// End-to-end p50, us.
    pub p50_us: f64,
    /// End-to-end p99, us.
    pub p99_us: f64,
    /// End-to-end max, us.
    pub max_us: f64,
}

/// One bar of the end-to-end histogram (logarithmic bins).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bucket {
    /// Lower edge, us.
    pub from_us: f64,
    /// Upper edge, us.
    pub to_us: f64,
    /// Estimates in the bin.
    pub count: u64,
}

/// Everything `soak.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// No sample lost, every process ran to the end.
    pub passed: bool,
    /// Why not.
    pub failures: Vec<String>,
    /// What degraded the run without failing it (refused pinning, a loaded machine).
    pub warnings: Vec<String>,
    /// What was run.
    pub config: RunConfig,
    /// The machine.
    pub machine: Machine,
    /// Wall-clock seconds from the publisher's start to its end.
    pub wall_s: f64,
    /// Sensor samples sent, all WECs.
    pub sent: u64,
    /// Estimates received by the probe with a distinct sequence number, all WECs: the
    /// end-to-end latency's sample count.
    pub samples: u64,
    /// Sensor sequence numbers without an estimate at the probe.
    pub lost: u64,
    /// Estimates received twice.
    pub duplicates: u64,
    /// Estimates received after a later one.
    pub reordered: u64,
    /// Where the lost ones were lost (if the estimator's last heartbeat arrived).
    pub loss_by_stage: Option<LossByStage>,
    /// The run against its floor (`--baseline`).
    pub baseline: Option<Baseline>,
    /// End to end (sensor send to probe receipt), us.
    pub e2e_us: Percentiles,
    /// The closed loop (`--closed-loop` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closed_loop: Option<ClosedLoop>,
    /// Per stage, us.
    pub stages_us: Stages,
    /// CPU and memory per process.
    pub processes: Processes,
    /// Publisher ticks later than one period.
    pub publisher_late_ticks: Option<u64>,
    /// Largest publisher lateness, us.
    pub publisher_max_late_us: Option<f64>,
    /// How the probe's waits ended.
    pub probe_wait: WaitCounts,
    /// Per WEC.
    pub per_wec: Vec<WecLine>,
    /// End-to-end latency per second.
    pub series: Vec<SeriesPoint>,
    /// End-to-end histogram.
    pub e2e_histogram: Vec<Bucket>,
    /// Per process: CPU and RSS per second.
    pub process_series: Vec<(String, Vec<ProcPoint>)>,
}

/// A table in the project's one text style (Markdown pipes), numbers right-aligned.
fn grid(header: &[&str]) -> Table {
    let mut t = Table::new();
    t.load_preset(comfy_table::presets::ASCII_MARKDOWN)
        .set_content_arrangement(ContentArrangement::Disabled)
        .set_header(header.iter().map(Cell::new));
    for i in 1..header.len() {
        if let Some(c) = t.column_mut(i) {
            c.set_cell_alignment(CellAlignment::Right);
        }
    }
    t
}

/// The latency table: one row per stage.
fn latency_table(rows: &[(&str, &Percentiles)]) -> Table {
    let mut t = grid(&[
        "latency (us)",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "p99.99",
        "max",
        "samples",
    ]);
    for (name, p) in rows {
        let mut row = vec![name.to_string()];
        row.extend(
            [p.p50, p.p90, p.p99, p.p999, p.p9999, p.max]
                .iter()
                .map(|x| format!("{x:.1}")),
        );
        row.push(p.count.to_string());
        t.add_row(row);
    }
    t
}

/// The process table: CPU and memory of each process.
fn process_table(rows: &[(&str, &Option<ProcSummary>)]) -> Table {
    let mut t = grid(&[
        "process",
        "pid",
        "CPU avg %",
        "CPU max %",
        "CPU s",
        "peak RSS MB",
        "RSS growth",
    ]);
    for (name, p) in rows {
        match p {
            Some(p) => t.add_row(vec![
                name.to_string(),
                p.pid.to_string(),
                format!("{:.1}", p.cpu_avg_pct),
                format!("{:.1}", p.cpu_max_pct),
                format!("{:.2}", p.cpu_s),
                format!("{:.1}", p.peak_rss_kb as f64 / 1024.0),
                format!("{:+} kB", p.rss_growth_kb),
            ]),
            None => t.add_row(vec![name.to_string(), "(not sampled)".into()]),
        };
    }
    t
}

/// Indents every line of a table by two spaces, as the rest of the report.
fn indented(t: &Table) -> String {
    t.to_string().lines().map(|l| format!("  {l}\n")).collect()
}

impl Report {
    /// The table `wec-soak` prints.
    pub fn table(&self) -> String {
        let c = &self.config;
        let m = &self.machine;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "wec-soak: {} WEC(s) x {} Hz, {:.0} s ({:.1} s wall), wait {}, wake {}, {} thread(s), \
             source {}, prefix {}",
            c.wecs,
            c.rate_hz,
            c.duration_s,
            self.wall_s,
            c.wait,
            c.wake,
            c.threads,
            c.source,
            c.prefix
        );
        let _ = writeln!(out, "estimator: {}", c.estimator);
        let _ = writeln!(
            out,
            "machine: {}, {} cores; load {:.2} -> {:.2}; busy {:.0} % of all cores, {:.0} % by \
             other work",
            m.cpu, m.cores, m.load_start, m.load_end, m.busy_pct, m.others_pct
        );
        let s = &self.stages_us;
        out.push('\n');
        out.push_str(&indented(&latency_table(&[
            ("sensor -> estimator", &s.sensor_to_estimator),
            ("estimator processing", &s.estimator_processing),
            ("estimate -> probe", &s.estimate_to_probe),
            ("end to end", &self.e2e_us),
        ])));
        if let Some(b) = &self.baseline {
            let _ = writeln!(
                out,
                "\n  against the floor (a bare relay, same publisher, probe and wait): end to end \
                 p50 {:.1} us vs {:.1} us = {:.2}x, p99.9 {:.1} us vs {:.1} us = {:.2}x; the \
                 floor lost {}",
                self.e2e_us.p50,
                b.e2e_us.p50,
                b.p50_ratio,
                self.e2e_us.p999,
                b.e2e_us.p999,
                b.p999_ratio,
                b.lost
            );
            if let (Some(p50), Some(p999)) = (b.p50_ratio_median, b.p999_ratio_median) {
                let _ = writeln!(
                    out,
                    "  {} rounds, each floor just before its run (the figures above are the \
                     last round's):",
                    b.rounds.len()
                );
                for (i, r) in b.rounds.iter().enumerate() {
                    let _ = writeln!(
                        out,
                        "    round {}: p50 {:.1} / {:.1} us = {:.2}x, p99.9 {:.1} / {:.1} us = \
                         {:.2}x; other work {:.0} % / {:.0} %; lost {} / {}",
                        i + 1,
                        r.p50_us,
                        r.floor_p50_us,
                        r.p50_ratio,
                        r.p999_us,
                        r.floor_p999_us,
                        r.p999_ratio,
                        r.others_pct,
                        r.floor_others_pct,
                        r.lost,
                        r.floor_lost
                    );
                }
                let (lo50, hi50) = spread(b.rounds.iter().map(|r| r.p50_ratio));
                let (lo999, hi999) = spread(b.rounds.iter().map(|r| r.p999_ratio));
                let _ = writeln!(
                    out,
                    "  median of {} rounds: p50 {p50:.2}x (from {lo50:.2}x to {hi50:.2}x), \
                     p99.9 {p999:.2}x (from {lo999:.2}x to {hi999:.2}x)",
                    b.rounds.len()
                );
            }
        }
        if let Some(l) = &self.closed_loop {
            out.push_str(&closed_loop_lines(l));
        }
        let _ = writeln!(
            out,
            "\n  samples: sent {}, received {}, lost {}, duplicates {}, reordered {}",
            self.sent, self.samples, self.lost, self.duplicates, self.reordered
        );
        if let Some(l) = &self.loss_by_stage
            && self.lost > 0
        {
            let _ = writeln!(
                out,
                "  lost before the estimator {}, after it {}",
                l.before_estimator, l.after_estimator
            );
        }
        if let (Some(late), Some(max)) = (self.publisher_late_ticks, self.publisher_max_late_us) {
            let _ = writeln!(
                out,
                "  publisher: {late} ticks later than a period, max lateness {max:.0} us"
            );
        }
        let w = &self.probe_wait;
        let _ = writeln!(
            out,
            "  probe waits: {} calls, {} ready on entry, {} event wake-ups, {} spin hits, {} \
             fallbacks, {} timeouts ({} found estimates only then, after the first: lost \
             wake-ups)",
            w.calls,
            w.ready_on_entry,
            w.event_wakeups,
            w.spin_hits,
            w.fallbacks,
            w.timeouts,
            w.found_after_timeout
        );
        let p = &self.processes;
        out.push('\n');
        let mut rows = vec![
            ("publisher", &p.publisher),
            ("estimator", &p.estimator),
            ("probe", &p.probe),
        ];
        if self.closed_loop.is_some() {
            rows.push(("controller", &p.controller));
        }
        out.push_str(&indented(&process_table(&rows)));
        if let Some(e) = &p.estimator {
            let _ = writeln!(
                out,
                "  (CPU in % of one core; RSS growth from {:.0} s to the publisher's end)",
                e.rss_growth_from_s
            );
        }
        for w in &self.warnings {
            let _ = writeln!(out, "warning: {w}");
        }
        if self.passed {
            let _ = writeln!(
                out,
                "\nresult: PASS (no sample lost, every process ran to the end)"
            );
        } else {
            let _ = writeln!(out, "\nresult: FAIL");
            for f in &self.failures {
                let _ = writeln!(out, "  - {f}");
            }
        }
        out
    }
}

/// The closed loop's lines of the printed report: its latency row, the late periods and the
/// commands' fate.
fn closed_loop_lines(l: &ClosedLoop) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\n  closed loop, `{}` (plant waits {}): sensor send -> command received by the plant",
        l.law, l.plant_wait
    );
    let mut t = grid(&[
        "latency (us)",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        "commands",
    ]);
    match &l.latency_us {
        Some(p) => {
            let mut row = vec!["loop".to_string()];
            row.extend(
                [p.p50, p.p90, p.p99, p.p999, p.max]
                    .iter()
                    .map(|x| format!("{x:.1}")),
            );
            row.push(p.count.to_string());
            t.add_row(row);
        }
        None => {
            t.add_row(vec!["loop", "(no command)"]);
        }
    }
    out.push_str(&indented(&t));
    let c = &l.counters;
    let _ = writeln!(
        out,
        "  late periods (command not in by the period's end): {} of {} ({:.3} %)\n  commands: \
         {} received, {} applied ({} clamped), {} rejected ({} other WEC, {} non-finite, {} out \
         of range, {} stale); {} periods in the fallback damping ({} fallbacks)",
        l.late_periods,
        l.periods,
        100.0 * l.late_fraction,
        l.commands_received,
        l.commands_applied,
        c.clamped,
        l.commands_rejected,
        c.rejected_wrong_wec,
        c.rejected_non_finite,
        c.rejected_out_of_range,
        c.rejected_stale,
        c.fallback_periods,
        c.fallback_entries
    );
    out
}

/// CPU model and hardware threads of this machine.
pub fn machine_identity() -> (String, usize) {
    (
        wec_process::machine::cpu_model(),
        wec_process::machine::hardware_threads(),
    )
}

#[cfg(test)]
mod tests {
    use super::{median, spread};

    #[test]
    fn the_median_of_the_rounds_ignores_an_empty_floor() {
        assert_eq!(median([1.3, 1.1, 1.2].into_iter()), 1.2);
        assert_eq!(median([1.4, 1.1, 1.2, 1.3].into_iter()), 0.5 * (1.2 + 1.3));
        // A floor with no samples gives a NaN ratio: the median is the others'.
        assert_eq!(median([f64::NAN, 1.1, 1.5].into_iter()), 0.5 * (1.1 + 1.5));
        assert!(median([f64::NAN].into_iter()).is_nan());
        assert!(median(std::iter::empty()).is_nan());
    }

    #[test]
    fn the_spread_of_the_rounds_is_their_smallest_and_largest() {
        assert_eq!(spread([1.3, f64::NAN, 0.9, 2.0].into_iter()), (0.9, 2.0));
        let (lo, hi) = spread(std::iter::empty());
        assert!(lo.is_nan() && hi.is_nan());
    }
}
