//! The `wec-soak` command: runs the pipeline as processes, measures it, reports.
//!
//! Order: the estimator and the probe first; once the estimator's first heartbeat has arrived
//! and the probe has printed `ready`, the publisher. Once a second, each process's CPU time and
//! resident memory are read and the estimator's heartbeats are collected. When the publisher has
//! sent its last sample, the pipeline drains (`--drain-ms`), then the estimator and the probe get
//! SIGTERM; the probe writes its histograms, the publisher its sent counts, and the report is
//! assembled from both: lost = sent - matched.
//!
//! With `--closed-loop LAW` the publisher is the plant with its active power take-off
//! (`wec-sim run --pto active`) and `wec-controller --controller LAW` closes the loop between
//! the estimator's estimates and the plant's commands: it starts after the estimator and the
//! probe, before the plant, and stops with them; the report adds the plant's account of the
//! loop (its `--json-summary`, [`wec_sim::live::LiveSummary`]) and the controller's CPU and
//! memory.
//!
//! The children are started by the project's one supervisor (`wec_process::supervise`): in
//! their own process group (a terminal's Ctrl-C reaches only `wec-soak`, which then stops them
//! in order), with SIGTERM if `wec-soak` itself dies (`PR_SET_PDEATHSIG`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use anyhow::{Context, bail};
use wec_config::{Origin, Scenario, WaitMode, WecConfig};
use wec_control::ControllerKind;
use wec_messages::{
    EstimatorStatus, FilterKind, STATUS_RT_DEGRADED, STATUS_SHUTTING_DOWN, status_service,
};
use wec_process::supervise::{Child, sibling};
use wec_transport::{
    DEFAULT_PREFIX, IpcNode, Shutdown, TopicSubscriber, cleanup_dead_nodes, monotonic_ns,
    open_node, remove_prefix_files, sleep_until_monotonic_ns,
};

use crate::hist::{Percentiles, decode};
use crate::probe::{MAX_SOAK_WECS, ProbeReport};
use crate::procstat::{self, ProcTrack};
use crate::publish::PublishSummary;
use crate::report::{
    Baseline, Bucket, ClosedLoop, LossByStage, Machine, Processes, Report, RunConfig, SeriesPoint,
    Stages, WecLine, machine_identity,
};
use wec_sim::live::LiveSummary;
use wec_sim::pto::LoopSummary;

/// Where the sensor samples come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Source {
    /// `wec-soak publish`: cheap valid samples, any rate from 100 Hz to 10 kHz.
    Synthetic,
    /// `wec-sim run`: the simulated plant in real time (its CPU cost grows with the rate and the
    /// number of WECs).
    Plant,
}

impl Source {
    fn as_str(self) -> &'static str {
        match self {
            Source::Synthetic => "synthetic",
            Source::Plant => "plant",
        }
    }
}

/// `wec-soak`: soak the pipeline (publisher, estimator, probe) and report latency, loss, CPU and
/// memory.
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// Sensor samples per second per WEC, 100 ..= 10000.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(100..=10_000))]
    pub rate: u32,
    /// WECs served by the one estimator daemon, 1 ..= 10000 (ids 0..N-1).
    /// (Formerly `--wecs`.)
    #[arg(long = "wec-count", alias = "wecs", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=MAX_SOAK_WECS as i64))]
    pub wecs: u32,
    /// Seconds to publish (the run takes about 3 s more for start-up and drain).
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// How the estimator and the probe wait for samples.
    #[arg(long, value_parser = wec_process::cli::wait_mode_parser(), default_value_t = WaitMode::Event)]
    pub wait: WaitMode,
    /// Where the sensor samples come from.
    #[arg(long, value_enum, default_value_t = Source::Synthetic)]
    pub source: Source,
    /// Pin the publisher to this CPU (a warning if not permitted).
    #[arg(long, value_name = "CPU")]
    pub cpu_publisher: Option<usize>,
    /// Pin the estimator to this CPU (a warning if not permitted).
    #[arg(long, value_name = "CPU")]
    pub cpu_estimator: Option<usize>,
    /// Pin the probe to this CPU (a warning if not permitted).
    #[arg(long, value_name = "CPU")]
    pub cpu_probe: Option<usize>,
    /// Run publisher, estimator and probe under SCHED_FIFO at this priority, 1-99 (a warning if
    /// not permitted). Never with busy-poll on a shared core: a spinning FIFO thread starves
    /// the core.
    #[arg(long, value_name = "PRIO")]
    pub fifo: Option<i32>,
    /// Directory for soak.json, soak.png and the processes' logs.
    #[arg(long, default_value = "report/soak")]
    pub out: PathBuf,
    /// iceoryx2 prefix; default: `soak<pid>_`, a deployment of the run's own.
    #[arg(long)]
    pub prefix: Option<String>,
    /// Scenario of the plant (`--source plant`).
    #[arg(long, default_value = "s1")]
    pub scenario: String,
    /// Milliseconds between the publisher's last sample and stopping the estimator and probe.
    #[arg(long, default_value_t = 200)]
    pub drain_ms: u64,
    /// The estimator's configuration (its filters' tuning and excitation model); default: the
    /// built-in config/estimator.toml (harmonic). `config/estimator-random-walk.toml` is the
    /// paper's random-walk EKF.
    #[arg(long, value_name = "FILE")]
    pub estimator_config: Option<PathBuf>,
    /// The estimator publishes no forecasts (`wec-estimator --no-forecast`).
    #[arg(long)]
    pub no_forecast: bool,
    /// Threads of the estimator (`wec-estimator --threads`).
    #[arg(long, default_value_t = 1)]
    pub threads: u32,
    /// What wakes the estimator: `tick` (one notification per period for all WECs),
    /// `per-topic` (each WEC's own; at most 256 WECs per thread) or `farm` (the publisher
    /// sends each tick's samples as one batch on `wec/farm/sensors`, the estimator answers
    /// each with one batch on `wec/farm/estimate/ekf`, which the probe reads; synthetic
    /// source only).
    #[arg(long, default_value = "tick", value_parser = ["tick", "per-topic", "farm"])]
    pub wake: String,
    /// First run the floor: the same publisher and probe around a bare relay (`wec-soak relay`:
    /// the estimator's transport without its work) for the same duration, then the real run;
    /// the report gives the real run's end-to-end p50 and p99.9 as ratios to the floor's.
    #[arg(long)]
    pub baseline: bool,
    /// With `--baseline`: K pairs of a floor and a run, alternating (floor, run, floor, run,
    /// ...), each pair into `--out`/round-N (its floor in round-N/baseline), so that what the
    /// machine does slowly over the runs (the host's other guests, the load) falls on floors
    /// and runs alike. The report in `--out` is the last round's, and its comparison carries
    /// every round's ratios and their medians.
    #[arg(long, default_value_t = 1, requires = "baseline", value_name = "K",
          value_parser = clap::value_parser!(u32).range(1..=50))]
    pub rounds: u32,
    /// Run one soak per WEC count of this list (e.g. `1,10,100,1000`; `--wec-count` is then
    /// ignored), each into `--out`/wecs-N, and write how the CPU of the estimator, the
    /// publisher and the probe grows with the count: a table, series.json and
    /// cpu-vs-count.png in `--out`.
    #[arg(long, value_delimiter = ',', value_name = "COUNTS", value_parser = clap::value_parser!(u32).range(1..=MAX_SOAK_WECS as i64))]
    pub series: Vec<u32>,
    /// Close the loop with this control law (`passive`, `velocity-tracking`, `feedforward`,
    /// `predictive`, as `wec-controller --controller`): the source is then the plant with its
    /// active power take-off (`wec-sim run --pto active`, `--scenario`), driven by a
    /// `wec-controller` on the estimates; the plant and the controller wait as `--wait` says.
    /// The report adds the loop: sensor send -> command received by the plant, late periods,
    /// the commands' fate. One WEC; not with `--baseline`.
    #[arg(long, value_name = "LAW")]
    pub closed_loop: Option<ControllerKind>,
}

/// The built-in WEC configuration with the sensor period of `rate_hz`, written to `path` and
/// checked, so the estimator (and the plant) run at the soak's rate.
pub fn write_wec_config(rate_hz: u32, path: &Path) -> anyhow::Result<()> {
    const KEY: &str = "period_s = 0.001";
    let builtin = wec_config::wec::BUILTIN_WEC_TOML;
    anyhow::ensure!(
        builtin.contains(KEY),
        "the built-in wec.toml has no `{KEY}` line to replace"
    );
    let period_s = 1.0 / f64::from(rate_hz);
    let text = builtin.replacen(KEY, &format!("period_s = {period_s:?}"), 1);
    WecConfig::from_toml(&text, &Origin::Builtin("wec-soak's wec.toml"))?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Pins another process's main thread to `cpu` and/or sets SCHED_FIFO (for `wec-sim`, which has
/// no such flags). Warnings on refusal; true if degraded.
fn realtime_for_pid(pid: u32, cpu: Option<usize>, fifo: Option<i32>) -> bool {
    let mut degraded = false;
    if let Some(cpu) = cpu {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; the index is checked.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = core::mem::zeroed();
            if cpu < libc::CPU_SETSIZE as usize {
                libc::CPU_SET(cpu, &mut set);
            }
            libc::sched_setaffinity(pid as i32, size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            tracing::warn!(
                "publisher: cannot pin pid {pid} to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            );
            degraded = true;
        }
    }
    if let Some(prio) = fifo {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: a valid sched_param for the call's duration.
        let rc = unsafe { libc::sched_setscheduler(pid as i32, libc::SCHED_FIFO, &param) };
        if rc != 0 {
            tracing::warn!(
                "publisher: cannot set SCHED_FIFO {prio} on pid {pid}: {}",
                std::io::Error::last_os_error()
            );
            degraded = true;
        }
    }
    degraded
}

/// Sent count per WEC from the publisher's JSON summary: the synthetic publisher's
/// `sent_per_wec` or `wec-sim run`'s `samples_per_wec` ([`LiveSummary`]); plus (late ticks, max
/// lateness us), and the plant's account of the closed loop (`--pto active` only).
#[allow(clippy::type_complexity)]
fn read_publisher_summary(
    path: &Path,
) -> anyhow::Result<((u64, u64, f64, bool), Option<LoopSummary>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if let Ok(s) = serde_json::from_str::<PublishSummary>(&text) {
        return Ok((
            (s.sent_per_wec, s.late_ticks, s.max_late_us, s.rt_degraded),
            None,
        ));
    }
    let s = LiveSummary::from_json(&text)
        .with_context(|| format!("parsing {} (a wec-sim run summary)", path.display()))?;
    Ok((
        (s.samples_per_wec, s.late_periods, s.max_late_us, false),
        s.pto,
    ))
}

/// The end-to-end histogram in logarithmic bins, 20 per decade.
fn log_buckets(h: &hdrhistogram::Histogram<u64>) -> Vec<Bucket> {
    const PER_DECADE: f64 = 20.0;
    let mut bins: BTreeMap<i64, u64> = BTreeMap::new();
    for v in h.iter_recorded() {
        let us = (v.value_iterated_to() as f64 * 1e-3).max(1e-3);
        let bin = (us.log10() * PER_DECADE).floor() as i64;
        *bins.entry(bin).or_default() += v.count_at_value();
    }
    bins.into_iter()
        .map(|(bin, count)| Bucket {
            from_us: 10f64.powf(bin as f64 / PER_DECADE),
            to_us: 10f64.powf((bin + 1) as f64 / PER_DECADE),
            count,
        })
        .collect()
}

/// Most WECs whose heartbeats the harness reads; above it, an even sample of them. Each
/// subscription is a shared-memory connection, i.e. a file descriptor in the estimator too,
/// and at 1,000 WECs the estimator's are close to the usual hard limit of 20,000.
const MAX_HEARTBEAT_WECS: u32 = 250;

/// The WECs whose heartbeats the harness reads: all of `0..wecs`, or an even sample of
/// [`MAX_HEARTBEAT_WECS`] of them (always WEC 0).
fn heartbeat_ids(wecs: u32) -> Vec<u32> {
    if wecs <= MAX_HEARTBEAT_WECS {
        (0..wecs).collect()
    } else {
        (0..MAX_HEARTBEAT_WECS)
            .map(|i| (u64::from(i) * u64::from(wecs) / u64::from(MAX_HEARTBEAT_WECS)) as u32)
            .collect()
    }
}

/// The estimator's heartbeats, latest per WEC read ([`heartbeat_ids`]; `None` for the others).
struct Heartbeats {
    ids: Vec<u32>,
    subs: Vec<TopicSubscriber<EstimatorStatus>>,
    last: Vec<Option<EstimatorStatus>>,
    rt_degraded: bool,
}

impl Heartbeats {
    fn drain(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        for (sub, &id) in self.subs.iter().zip(&self.ids) {
            let last = &mut self.last[id as usize];
            while let Some(s) = sub.try_recv()? {
                self.rt_degraded |= s.flags & STATUS_RT_DEGRADED != 0;
                *last = Some(s);
                any = true;
            }
        }
        Ok(any)
    }

    /// Whether every WEC read has sent a heartbeat: with `--threads N` each thread starts
    /// serving (and sending heartbeats) as soon as it has opened its own topics, one thread
    /// after the other, so the first heartbeat says only that the first thread serves.
    fn all_seen(&self) -> bool {
        self.ids.iter().all(|&id| self.last[id as usize].is_some())
    }
}

/// Sleeps until `deadline_ns` in slices, returning early on shutdown.
fn nap_until(deadline_ns: u64, shutdown: &Shutdown) {
    while !shutdown.requested() {
        let now = monotonic_ns();
        if now >= deadline_ns {
            return;
        }
        sleep_until_monotonic_ns(deadline_ns.min(now + 50_000_000));
    }
}

/// Runs the soak and returns its report (also written to `--out`), as lifecycle steps:
/// [`prepare`], [`start`] (which waits until the estimator and the probe are ready, then starts
/// the publisher), [`sample`] (until the publisher is done), [`drain_and_stop`],
/// [`assemble_report`] and [`write_report`].
///
/// With `--baseline`, the floor runs first (a bare relay in the estimator's place, its report
/// in `--out`/baseline), then the real run, whose report carries the comparison. With
/// `--rounds K`, K such pairs one after the other, in `--out`/round-N; the report in `--out` is
/// the last round's, its comparison with every round's ratios (a stop request ends the rounds
/// after the pair under way, and the report has the pairs that ran).
pub fn run(args: &SoakArgs, shutdown: &Shutdown) -> anyhow::Result<Report> {
    if !args.baseline {
        return run_once(args, false, shutdown);
    }
    let rounds = args.rounds.max(1);
    let mut pairs: Vec<(Report, Report)> = Vec::with_capacity(rounds as usize);
    for round in 1..=rounds {
        if round > 1 && shutdown.requested() {
            break;
        }
        let mut real = args.clone();
        if rounds > 1 {
            real.out = args.out.join(format!("round-{round}"));
            println!("wec-soak: round {round} of {rounds}");
        }
        let mut bare = real.clone();
        bare.out = real.out.join("baseline");
        bare.prefix = args.prefix.as_ref().map(|p| format!("{p}b"));
        println!("wec-soak: the floor first (a bare relay in the estimator's place)");
        let floor = run_once(&bare, true, shutdown)?;
        print!("{}", floor.table());
        println!("\nwec-soak: now the estimator");
        let mut report = run_once(&real, false, shutdown)?;
        if rounds > 1 {
            // The round's own report; with one round it is the final one, written below.
            report.baseline = Some(Baseline::compare(&report, &floor));
            write_report(&real.out, &report)?;
        }
        if round < rounds {
            print!("{}", report.table());
        }
        pairs.push((floor, report));
    }
    let baseline = Baseline::of_rounds(&pairs);
    let (_, mut report) = pairs.pop().context("--baseline ran no round")?;
    report.baseline = baseline;
    if rounds > 1 {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?;
    }
    write_report(&args.out, &report)?;
    Ok(report)
}

/// `--series`: one [`run`] per count into `out/wecs-N`, then the series' table, JSON and
/// figure in `out`. Returns the points, in the order given.
pub fn run_series(
    args: &SoakArgs,
    shutdown: &Shutdown,
) -> anyhow::Result<Vec<crate::series::CountPoint>> {
    anyhow::ensure!(!args.series.is_empty(), "--series needs at least one count");
    let mut points = Vec::with_capacity(args.series.len());
    for &wecs in &args.series {
        if shutdown.requested() {
            break;
        }
        let mut one = args.clone();
        one.wecs = wecs;
        one.series = Vec::new();
        one.out = args.out.join(format!("wecs-{wecs}"));
        one.prefix = args.prefix.as_ref().map(|p| format!("{p}{wecs}_"));
        println!("wec-soak: series, {wecs} WEC(s)");
        let report = run(&one, shutdown)?;
        print!("{}", report.table());
        points.push(crate::series::CountPoint::of(&report));
    }
    std::fs::create_dir_all(&args.out)?;
    std::fs::write(
        args.out.join("series.json"),
        serde_json::to_string_pretty(&points)?,
    )?;
    let title = format!(
        "wec-soak: CPU against WEC count, {} Hz, {:.0} s per run, wait {}",
        args.rate,
        args.duration,
        args.wait.as_str()
    );
    crate::series::draw(&points, &title, &args.out.join("cpu-vs-count.png"))?;
    Ok(points)
}

/// One run: the estimator (or, `relay`, the bare relay) between the publisher and the probe.
fn run_once(args: &SoakArgs, relay: bool, shutdown: &Shutdown) -> anyhow::Result<Report> {
    let mut plan = prepare(args)?;
    plan.relay = relay;
    let report = run_planned(&mut plan, shutdown);
    if report.is_err() {
        // The failed run's processes are gone (dropped, so killed): what they left under the
        // run's own prefix (a process that exited during start-up leaves its node's files and
        // the prefix's shared management segment) goes too.
        remove_leftovers(&plan);
    }
    let report = report?;
    write_report(&plan.args.out, &report)?;
    Ok(report)
}

/// [`run_once`] after the plan: start, sample, stop, report, and remove the deployment.
fn run_planned(plan: &mut Plan, shutdown: &Shutdown) -> anyhow::Result<Report> {
    let mut dep = start(plan, shutdown)?;
    let mut end = sample(plan, &mut dep, shutdown)?;
    drain_and_stop(plan, &mut dep, &mut end)?;
    let report = assemble_report(plan, &dep, end)?;
    dep.remove(plan);
    Ok(report)
}

/// Removes what dead processes left under the plan's prefix, and, when the prefix is the run's
/// own, every file of it.
fn remove_leftovers(plan: &Plan) {
    let _ = cleanup_dead_nodes(&plan.prefix);
    if plan.own_prefix && plan.prefix != DEFAULT_PREFIX {
        let _ = remove_prefix_files(&plan.prefix);
    }
}

/// The run as planned before anything starts.
struct Plan {
    args: SoakArgs,
    prefix: String,
    own_prefix: bool,
    estimator_bin: PathBuf,
    /// `wec-soak` itself, for its `probe` and `publish` subcommands.
    me: PathBuf,
    plant_bin: Option<PathBuf>,
    wec_toml: PathBuf,
    probe_json: PathBuf,
    publisher_json: PathBuf,
    /// `wec-controller` and its summary file, and the sea's peak period (`--closed-loop`).
    controller_bin: Option<PathBuf>,
    controller_json: PathBuf,
    peak_period_s: f64,
    warnings: Vec<String>,
    cpu_model: String,
    cores: usize,
    /// The bare relay instead of the estimator (`--baseline`'s floor).
    relay: bool,
}

/// Checks the arguments, finds the binaries, writes the run's `wec.toml`.
fn prepare(args: &SoakArgs) -> anyhow::Result<Plan> {
    if let Err(e) = wec_process::raise_open_file_limit() {
        tracing::warn!("keeping the open-file limit: {e}");
    }
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 7.0 * 86_400.0) {
        bail!(
            "--duration {}: must be a number of seconds > 0 (at most a week)",
            args.duration
        );
    }
    let mut args = args.clone();
    let mut peak_period_s = 0.0;
    if let Some(law) = args.closed_loop {
        if args.wecs != 1 {
            bail!(
                "--closed-loop {law} with --wec-count {}: the closed loop runs one WEC (one \
                 wec-controller)",
                args.wecs
            );
        }
        if args.baseline {
            bail!("--closed-loop with --baseline: the floor (a bare relay) drives no controller");
        }
        // The loop's plant: the simulated one, with its active power take-off.
        args.source = Source::Plant;
        peak_period_s = Scenario::resolve(&args.scenario)
            .with_context(|| format!("--scenario {}", args.scenario))?
            .sea
            .tp_s;
    }
    let args = &args;
    if args.wake == "farm" && args.source != Source::Synthetic {
        bail!("--wake farm: the farm batches come from the synthetic source (--source synthetic)");
    }
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let wec_toml = out.join("wec.toml");
    write_wec_config(args.rate, &wec_toml)?;
    let probe_json = out.join("probe.json");
    let publisher_json = out.join("publisher.json");
    let controller_json = out.join("controller.json");
    for stale in [&probe_json, &publisher_json, &controller_json] {
        let _ = std::fs::remove_file(stale);
    }
    let (cpu_model, cores) = machine_identity();
    let mut warnings = Vec::new();
    if args.wait == WaitMode::BusyPoll && args.closed_loop.is_some() && cores < 4 {
        warnings.push(format!(
            "busy-poll: the estimator, the probe, the controller and the plant each spin on a \
             core, and this machine has {cores}: they compete for them"
        ));
    } else if args.wait == WaitMode::BusyPoll && cores < 3 {
        warnings.push(format!(
            "busy-poll: the estimator and the probe each spin on a core, and this machine has \
             {cores}: the publisher and everything else compete with them"
        ));
    }
    Ok(Plan {
        args: args.clone(),
        prefix: args
            .prefix
            .clone()
            .unwrap_or_else(|| format!("soak{}_", std::process::id())),
        own_prefix: args.prefix.is_none(),
        estimator_bin: sibling("wec-estimator")?,
        me: std::env::current_exe().context("locating the wec-soak executable")?,
        plant_bin: match args.source {
            Source::Plant => Some(sibling("wec-sim")?),
            Source::Synthetic => None,
        },
        controller_bin: match args.closed_loop {
            Some(_) => Some(sibling("wec-controller")?),
            None => None,
        },
        wec_toml,
        probe_json,
        publisher_json,
        controller_json,
        peak_period_s,
        warnings,
        cpu_model,
        cores,
        relay: false,
    })
}

/// The running deployment.
struct Deployment {
    node: Option<IpcNode>,
    heartbeats: Option<Heartbeats>,
    estimator: Child,
    probe: Child,
    publisher: Child,
    /// `wec-controller` (`--closed-loop`).
    controller: Option<Child>,
    /// publisher, estimator, probe (and controller).
    tracks: Vec<ProcTrack>,
    origin_ns: u64,
    load_start: f64,
    idle_start: Option<procstat::MachineIdle>,
}

impl Deployment {
    fn heartbeats(&mut self) -> &mut Heartbeats {
        self.heartbeats
            .as_mut()
            .expect("the heartbeats live until the deployment is removed")
    }

    /// Closes the harness's own services and removes what the processes left.
    fn remove(mut self, plan: &Plan) {
        self.heartbeats = None;
        self.node = None;
        remove_leftovers(plan);
    }
}

/// A command with `args`, the value of each flag given as text.
///
/// The child inherits no descriptor but its standard streams: iceoryx2 opens its files (static
/// service configs, port tags, node details) without `O_CLOEXEC`, so without this every
/// process the harness starts held a copy of the harness's own heartbeat subscribers' files,
/// two per WEC read, in its open-file budget.
fn command(bin: &Path, args: &[String]) -> Command {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(bin);
    cmd.args(args);
    // SAFETY: `close_range` is async-signal-safe and touches no memory; it runs in the child
    // between fork and exec, after the standard streams are in place.
    unsafe {
        cmd.pre_exec(|| {
            // Descriptors 3 and up close at exec. Old kernels without close_range (ENOSYS)
            // keep them: a larger open-file count, not an error.
            libc::close_range(
                3,
                libc::c_uint::MAX,
                libc::CLOSE_RANGE_CLOEXEC as libc::c_int,
            );
            Ok(())
        });
    }
    cmd
}

fn flag_values(args: &mut Vec<String>, flag: &str, value: Option<impl ToString>) {
    if let Some(v) = value {
        args.extend([flag.to_string(), v.to_string()]);
    }
}

/// The arguments of `wec-soak`'s own role `role` (`probe`, `relay`): the deployment, the
/// WECs, the rate, the wait, the CPU and the priority (`wec_soak::probe::RoleArgs`).
fn role_args(plan: &Plan, role: &str, cpu: Option<usize>) -> Vec<String> {
    let a = &plan.args;
    let mut args: Vec<String> = [
        role,
        "--prefix",
        &plan.prefix,
        "--wec-count",
        &a.wecs.to_string(),
        "--rate",
        &a.rate.to_string(),
        "--wait",
        a.wait.as_str(),
    ]
    .map(str::to_string)
    .into();
    flag_values(&mut args, "--cpu", cpu);
    flag_values(&mut args, "--fifo", a.fifo);
    if a.wake == "farm" {
        args.push("--farm".to_string());
    }
    args
}

/// Subscribes to the heartbeats, starts the estimator and the probe, waits until both are
/// ready (the estimator's first heartbeat, the probe's `ready`), then starts the publisher.
fn start(plan: &mut Plan, shutdown: &Shutdown) -> anyhow::Result<Deployment> {
    let a = &plan.args;
    let s = |x: &str| x.to_string();
    let node = open_node(&plan.prefix, "wec-soak")?;
    let ids = heartbeat_ids(a.wecs);
    let mut heartbeats = Heartbeats {
        // Polled once a second: no listeners (a socket each) needed.
        subs: ids
            .iter()
            .map(|&id| {
                TopicSubscriber::open_without_listener(&node, &status_service(id, FilterKind::Ekf))
            })
            .collect::<Result<Vec<_>, _>>()?,
        ids,
        last: vec![None; a.wecs as usize],
        rt_degraded: false,
    };
    let mut est_args = vec![
        s("--prefix"),
        plan.prefix.clone(),
        s("--wec-ids"),
        format!("..{}", a.wecs),
        s("--filter"),
        s("ekf"),
        s("--wait"),
        s(a.wait.as_str()),
        s("--wec-config"),
        plan.wec_toml.display().to_string(),
        s("--threads"),
        a.threads.to_string(),
        s("--wake"),
        a.wake.clone(),
    ];
    flag_values(
        &mut est_args,
        "--estimator-config",
        a.estimator_config.as_ref().map(|p| p.display()),
    );
    flag_values(&mut est_args, "--cpu", a.cpu_estimator);
    flag_values(&mut est_args, "--fifo", a.fifo);
    if a.no_forecast {
        est_args.push(s("--no-forecast"));
    }
    let estimator_cmd = if plan.relay {
        let mut relay_args = role_args(plan, "relay", a.cpu_estimator);
        if a.wake != "farm" {
            relay_args.extend([s("--wake"), a.wake.clone()]);
        }
        command(&plan.me, &relay_args)
    } else {
        command(&plan.estimator_bin, &est_args)
    };
    let mut estimator = Child::start("estimator", estimator_cmd, &a.out)?;
    let mut probe_args = role_args(plan, "probe", a.cpu_probe);
    probe_args.extend([s("--out"), plan.probe_json.display().to_string()]);
    let mut probe = Child::start("probe", command(&plan.me, &probe_args), &a.out)?;
    wait_until_ready(
        &mut heartbeats,
        &mut estimator,
        &mut probe,
        a.wecs,
        shutdown,
    )?;
    let controller = match (&plan.controller_bin, a.closed_loop) {
        (Some(bin), Some(law)) => {
            let c = start_controller(plan, bin, law, shutdown)?;
            if realtime_for_pid(c.pid(), None, a.fifo) {
                plan.warnings.push("controller: SCHED_FIFO refused".into());
            }
            Some(c)
        }
        _ => None,
    };
    let load_start = procstat::load_average().unwrap_or(0.0);

    let duration = format!("{}", a.duration);
    let publisher = match &plan.plant_bin {
        None => {
            let mut pa = vec![
                s("publish"),
                s("--prefix"),
                plan.prefix.clone(),
                s("--rate"),
                a.rate.to_string(),
                s("--wec-count"),
                a.wecs.to_string(),
                s("--duration"),
                duration,
                s("--json-summary"),
                plan.publisher_json.display().to_string(),
            ];
            flag_values(&mut pa, "--cpu", a.cpu_publisher);
            flag_values(&mut pa, "--fifo", a.fifo);
            if a.wake == "farm" {
                pa.push(s("--farm"));
            }
            Child::start("publisher", command(&plan.me, &pa), &a.out)?
        }
        Some(bin) => {
            let mut pa = vec![
                s("run"),
                s("--prefix"),
                plan.prefix.clone(),
                s("--scenario"),
                a.scenario.clone(),
                s("--wec-count"),
                a.wecs.to_string(),
                s("--duration"),
                duration,
                s("--speed"),
                s("1"),
                s("--no-truth"),
                s("--wec-config"),
                plan.wec_toml.display().to_string(),
                s("--json-summary"),
                plan.publisher_json.display().to_string(),
            ];
            if a.closed_loop.is_some() {
                let pto_wait = match a.wait {
                    WaitMode::BusyPoll => "busy-poll",
                    _ => "event",
                };
                pa.extend([s("--pto"), s("active"), s("--pto-wait"), s(pto_wait)]);
            }
            let p = Child::start("publisher", command(bin, &pa), &a.out)?;
            if realtime_for_pid(p.pid(), a.cpu_publisher, a.fifo) {
                plan.warnings
                    .push("publisher: CPU pinning or SCHED_FIFO refused".into());
            }
            p
        }
    };
    let origin_ns = monotonic_ns();
    let idle_start = procstat::machine_idle();
    let mut tracks = vec![
        ProcTrack::new("publisher", publisher.pid()),
        ProcTrack::new("estimator", estimator.pid()),
        ProcTrack::new("probe", probe.pid()),
    ];
    if let Some(c) = &controller {
        tracks.push(ProcTrack::new("controller", c.pid()));
    }
    for t in &mut tracks {
        t.sample(origin_ns);
    }
    println!(
        "wec-soak: {} WEC(s) x {} Hz for {} s, wait {}, source {}{}, prefix {}; logs in {}",
        a.wecs,
        a.rate,
        a.duration,
        a.wait.as_str(),
        a.source.as_str(),
        a.closed_loop
            .map_or(String::new(), |law| format!(", closed loop `{law}`")),
        plan.prefix,
        a.out.display()
    );
    Ok(Deployment {
        node: Some(node),
        heartbeats: Some(heartbeats),
        estimator,
        probe,
        publisher,
        controller,
        tracks,
        origin_ns,
        load_start,
        idle_start,
    })
}

/// Starts `wec-controller --controller law` on WEC 0's EKF estimates, with the soak's wait
/// mode, rate and device, and waits until it has started (its `controller started` log line)
/// and has had a moment to subscribe.
fn start_controller(
    plan: &Plan,
    bin: &Path,
    law: ControllerKind,
    shutdown: &Shutdown,
) -> anyhow::Result<Child> {
    let a = &plan.args;
    let ca: Vec<String> = [
        "--prefix",
        &plan.prefix,
        "--wec",
        "0",
        "--filter",
        "ekf",
        "--controller",
        law.as_str(),
        "--wait",
        a.wait.as_str(),
        "--period",
        &format!("{:?}", 1.0 / f64::from(a.rate)),
        "--peak-period",
        &plan.peak_period_s.to_string(),
        "--wec-config",
        &plan.wec_toml.display().to_string(),
        "--json-summary",
        &plan.controller_json.display().to_string(),
    ]
    .map(str::to_string)
    .into();
    let mut c = Child::start("controller", command(bin, &ca), &a.out)?;
    let deadline = monotonic_ns() + ready_timeout_ns(1);
    while !c.log_text().contains("controller started") {
        if let Some(status) = c.poll() {
            bail!(
                "controller exited during start-up ({status}): {}",
                c.log_tail(5)
            );
        }
        if shutdown.requested() {
            bail!("interrupted during start-up");
        }
        if monotonic_ns() > deadline {
            bail!("controller not up: {}", c.log_tail(5));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // Its subscriptions and command publisher follow the log line.
    std::thread::sleep(Duration::from_millis(300));
    Ok(c)
}

/// How long the estimator and the probe may take to come up: 30 s, and 150 ms more per WEC
/// (creating a WEC's services and ports takes tens of milliseconds, most of it sizing and
/// initialising the publishers' shared memory).
fn ready_timeout_ns(wecs: u32) -> u64 {
    30_000_000_000 + u64::from(wecs) * 150_000_000
}

/// Waits for a heartbeat from every WEC read (so every estimator thread serves: the publisher
/// must not start while one is still opening its topics, or that thread's WECs lose their first
/// samples) and the probe's `ready`, failing if either exits.
fn wait_until_ready(
    heartbeats: &mut Heartbeats,
    estimator: &mut Child,
    probe: &mut Child,
    wecs: u32,
    shutdown: &Shutdown,
) -> anyhow::Result<()> {
    let timeout_ns = ready_timeout_ns(wecs);
    let deadline = monotonic_ns() + timeout_ns;
    let (mut estimator_up, mut probe_up) = (false, false);
    while !(estimator_up && probe_up) {
        heartbeats.drain()?;
        estimator_up = heartbeats.all_seen();
        probe_up |= probe.out_text().contains("ready");
        for p in [&mut *estimator, &mut *probe] {
            if let Some(status) = p.poll() {
                bail!(
                    "{} exited during start-up ({status}): {}",
                    p.label(),
                    p.log_tail(5)
                );
            }
        }
        if shutdown.requested() {
            bail!("interrupted during start-up");
        }
        if monotonic_ns() > deadline {
            bail!(
                "not up within {} s (a heartbeat from every WEC read: {estimator_up}, probe ready: \
                 {probe_up}): {}\n{}",
                timeout_ns / 1_000_000_000,
                estimator.log_tail(5),
                probe.log_tail(5)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// What happened while the publisher published.
struct RunEnd {
    failures: Vec<String>,
    interrupted: bool,
    end_ns: u64,
    load_end: f64,
    idle_end: Option<procstat::MachineIdle>,
}

/// Once a second: CPU and memory of each process, the heartbeats; until the publisher ends, a
/// process dies, a signal arrives, or the publisher overruns its duration by 30 s.
fn sample(plan: &Plan, dep: &mut Deployment, shutdown: &Shutdown) -> anyhow::Result<RunEnd> {
    let a = &plan.args;
    let origin_ns = dep.origin_ns;
    let mut failures = Vec::new();
    let give_up_ns = origin_ns + ((a.duration + 30.0) * 1e9) as u64;
    let mut next_ns = origin_ns + 1_000_000_000;
    let mut next_progress_ns = origin_ns + 60_000_000_000;
    let mut interrupted = false;
    let publisher_status = loop {
        if interrupted {
            std::thread::sleep(Duration::from_millis(10));
        }
        nap_until(next_ns, shutdown);
        if shutdown.requested() && !interrupted {
            interrupted = true;
            failures.push("interrupted: the run is incomplete".to_string());
            dep.publisher.signal(libc::SIGTERM);
        }
        let now = monotonic_ns();
        if now >= next_ns {
            // The publisher only while it publishes: not its exit (freeing memory, writing JSON).
            let publishing = now + 500_000_000 < origin_ns + (a.duration * 1e9) as u64;
            for t in &mut dep.tracks[usize::from(!publishing)..] {
                t.sample(origin_ns);
            }
            dep.heartbeats().drain()?;
            next_ns += 1_000_000_000;
        }
        if now >= next_progress_ns {
            let received: u64 = dep
                .heartbeats()
                .last
                .iter()
                .flatten()
                .map(|s| s.received)
                .sum();
            println!(
                "  {:.0} s: estimator received {received} samples",
                (now - origin_ns) as f64 * 1e-9
            );
            next_progress_ns += 60_000_000_000;
        }
        let mut died = false;
        for p in [
            Some(&mut dep.estimator),
            Some(&mut dep.probe),
            dep.controller.as_mut(),
        ]
        .into_iter()
        .flatten()
        {
            if let Some(status) = p.poll() {
                failures.push(format!(
                    "{} died during the run ({status}): {}",
                    p.label(),
                    p.log_tail(5)
                ));
                died = true;
            }
        }
        if let Some(status) = dep.publisher.poll() {
            break Some(status);
        }
        if died {
            break dep.publisher.stop(Duration::from_secs(5)).status;
        }
        if now > give_up_ns {
            failures.push(format!(
                "publisher still running {:.0} s after its duration: stopped",
                (now - origin_ns) as f64 * 1e-9 - a.duration
            ));
            break dep.publisher.stop(Duration::from_secs(5)).status;
        }
    };
    match publisher_status {
        Some(s) if s.success() => {}
        Some(s) if interrupted => tracing::info!("publisher stopped by the interruption ({s})"),
        other => failures.push(format!(
            "publisher ended with {}: {}",
            other.map_or("no status".to_string(), |s| s.to_string()),
            dep.publisher.log_tail(5)
        )),
    }
    Ok(RunEnd {
        failures,
        interrupted,
        end_ns: monotonic_ns(),
        load_end: 0.0,
        idle_end: None,
    })
}

/// Lets the pipeline drain (`--drain-ms`), then stops the estimator and the probe (and the
/// controller; SIGTERM to all, then up to 10 s each) and collects the last heartbeats.
fn drain_and_stop(plan: &Plan, dep: &mut Deployment, end: &mut RunEnd) -> anyhow::Result<()> {
    std::thread::sleep(Duration::from_millis(plan.args.drain_ms));
    for t in &mut dep.tracks[1..] {
        t.sample(dep.origin_ns);
    }
    end.idle_end = procstat::machine_idle();
    end.load_end = procstat::load_average().unwrap_or(0.0);
    let mut children: Vec<&mut Child> = [
        Some(&mut dep.estimator),
        Some(&mut dep.probe),
        dep.controller.as_mut(),
    ]
    .into_iter()
    .flatten()
    .collect();
    let died_early: Vec<bool> = children.iter_mut().map(|p| !p.running()).collect();
    for p in &mut children {
        p.signal(libc::SIGTERM);
    }
    for (p, died_early) in children.into_iter().zip(died_early) {
        let stopped = p.stop(Duration::from_secs(10));
        if died_early || stopped.clean() {
            continue;
        }
        end.failures.push(format!(
            "{} did not stop cleanly ({}): {}",
            p.label(),
            stopped.describe(),
            p.log_tail(5)
        ));
    }
    dep.heartbeats().drain()?;
    Ok(())
}

/// The histogram of a probe report's field (empty without a report).
fn probe_histogram(text: Option<&String>) -> anyhow::Result<hdrhistogram::Histogram<u64>> {
    text.map_or_else(|| Ok(crate::hist::latency_histogram()), |t| decode(t))
}

/// Every WEC's tally: sent by the publisher, received and published by the estimator (its last
/// heartbeat), matched by the probe.
fn wec_lines(
    wecs: u32,
    sent: Option<u64>,
    probe: Option<&ProbeReport>,
    heartbeats: &Heartbeats,
) -> Vec<WecLine> {
    (0..wecs)
        .map(|id| {
            let tally = probe
                .and_then(|r| r.wecs.iter().find(|t| t.wec_id == id).copied())
                .unwrap_or_default();
            let status = heartbeats.last[id as usize];
            let sent = sent.unwrap_or(0);
            WecLine {
                wec_id: id,
                sent,
                estimator_received: status.map(|s| s.received),
                estimator_published: status.map(|s| s.published),
                matched: tally.matched,
                lost: sent.saturating_sub(tally.matched),
                duplicates: tally.duplicates,
                reordered: tally.reordered,
            }
        })
        .collect()
}

/// What the publisher and the probe wrote at exit.
struct Outputs {
    /// Sent per WEC, late ticks, max lateness (us), real-time setup refused.
    publisher: (Option<u64>, Option<u64>, Option<f64>, bool),
    /// The plant's account of the closed loop.
    plant_loop: Option<LoopSummary>,
    probe: Option<ProbeReport>,
}

/// Reads the publisher's summary and the probe's report; a missing one is a failure.
fn read_outputs(plan: &Plan, failures: &mut Vec<String>) -> Outputs {
    let (publisher, plant_loop) = match read_publisher_summary(&plan.publisher_json) {
        Ok((v, plant_loop)) => ((Some(v.0), Some(v.1), Some(v.2), v.3), plant_loop),
        Err(e) => {
            failures.push(format!("no publisher summary: {e:#}"));
            ((None, None, None, false), None)
        }
    };
    let probe = match std::fs::read_to_string(&plan.probe_json)
        .with_context(|| format!("reading {}", plan.probe_json.display()))
        .and_then(|t| serde_json::from_str(&t).context("parsing the probe's report"))
    {
        Ok(r) => Some(r),
        Err(e) => {
            failures.push(format!("no probe report: {e:#}"));
            None
        }
    };
    Outputs {
        publisher,
        plant_loop,
        probe,
    }
}

/// The probe's per-second latency points, in seconds since the publisher started.
fn latency_series(r: &ProbeReport, origin_ns: u64) -> Vec<SeriesPoint> {
    r.series
        .iter()
        .map(|p| SeriesPoint {
            t_s: p.end_ns.saturating_sub(origin_ns) as f64 * 1e-9,
            count: p.count,
            p50_us: p.p50_us,
            p99_us: p.p99_us,
            max_us: p.max_us,
        })
        .collect()
}

/// Reads the publisher's and the probe's files and puts the report together.
fn assemble_report(plan: &mut Plan, dep: &Deployment, end: RunEnd) -> anyhow::Result<Report> {
    let a = &plan.args;
    let RunEnd {
        mut failures,
        interrupted,
        end_ns,
        load_end,
        idle_end,
    } = end;
    let heartbeats = dep
        .heartbeats
        .as_ref()
        .expect("the heartbeats live until the deployment is removed");
    let outputs = read_outputs(plan, &mut failures);
    let (sent_per_wec, late_ticks, max_late_us, publisher_degraded) = outputs.publisher;
    let probe_report = outputs.probe;
    let closed_loop = a
        .closed_loop
        .zip(outputs.plant_loop.as_ref())
        .map(|(law, l)| ClosedLoop::new(law.as_str(), l));
    if a.closed_loop.is_some() && !interrupted {
        match &closed_loop {
            None => failures.push("no closed-loop account in the plant's summary".into()),
            Some(l) if l.commands_received == 0 => {
                failures.push("no PTO command reached the plant".into());
            }
            Some(_) => {}
        }
    }
    let mut warnings = std::mem::take(&mut plan.warnings);
    if publisher_degraded
        || heartbeats.rt_degraded
        || probe_report.as_ref().is_some_and(|r| r.rt_degraded)
    {
        warnings.push(
            "CPU pinning or SCHED_FIFO was refused for at least one process (see the logs); it \
             ran without"
                .into(),
        );
    }
    let pr = probe_report.as_ref();
    if let Some(lost) = pr.map(|r| r.wait.found_after_timeout).filter(|&n| n > 0) {
        warnings.push(format!(
            "the probe found estimates queued after {lost} of its waits had slept to their \
             timeout: a wake-up lost each time (messages/README.md, \"Consume again\"); the \
             tail latencies hold these stalls"
        ));
    }
    let e2e = probe_histogram(pr.map(|r| &r.e2e))?;
    let stages = Stages {
        sensor_to_estimator: Percentiles::of_ns(&probe_histogram(
            pr.map(|r| &r.sensor_to_estimator),
        )?),
        estimator_processing: Percentiles::of_ns(&probe_histogram(
            pr.map(|r| &r.estimator_processing),
        )?),
        estimate_to_probe: Percentiles::of_ns(&probe_histogram(pr.map(|r| &r.estimate_to_probe))?),
    };
    let per_wec = wec_lines(a.wecs, sent_per_wec, pr, heartbeats);
    let sent: u64 = per_wec.iter().map(|w| w.sent).sum();
    let samples: u64 = per_wec.iter().map(|w| w.matched).sum();
    let lost: u64 = per_wec.iter().map(|w| w.lost).sum();
    let final_heartbeats = heartbeats
        .last
        .iter()
        .all(|s| s.is_some_and(|s| s.flags & STATUS_SHUTTING_DOWN != 0));
    let loss_by_stage = final_heartbeats.then(|| LossByStage {
        before_estimator: per_wec
            .iter()
            .map(|w| w.sent.saturating_sub(w.estimator_received.unwrap_or(0)))
            .sum(),
        after_estimator: per_wec
            .iter()
            .map(|w| w.estimator_published.unwrap_or(0).saturating_sub(w.matched))
            .sum(),
    });
    if lost > 0 {
        failures.push(format!("{lost} of {sent} samples lost"));
    }
    if samples == 0 && !interrupted {
        failures.push("no estimate reached the probe".into());
    }

    let run_s = (end_ns - dep.origin_ns) as f64 * 1e-9;
    // Memory growth up to the last reading while the publisher surely still published (a
    // subscriber unmaps a departed publisher's shared memory, which is no shrinking).
    let publishing_until_s = (a.duration - 0.5).min(run_s);
    let summaries: Vec<_> = dep
        .tracks
        .iter()
        .map(|t| t.summary(a.duration, publishing_until_s))
        .collect();
    let ours_pct: f64 = summaries.iter().map(|s| s.cpu_avg_pct).sum();
    let busy_pct = match (&dep.idle_start, &idle_end) {
        (Some(a), Some(b)) => procstat::busy_percent(a, b, procstat::ticks_per_second()),
        _ => 0.0,
    };
    let others_pct = (busy_pct - ours_pct / plan.cores.max(1) as f64).max(0.0);
    if others_pct > 10.0 {
        warnings.push(format!(
            "other work used {others_pct:.0} % of the machine during the run: the latencies are \
             pessimistic"
        ));
    }
    let series = pr.map_or_else(Vec::new, |r| latency_series(r, dep.origin_ns));
    Ok(Report {
        passed: failures.is_empty(),
        failures,
        warnings,
        config: RunConfig {
            rate_hz: a.rate,
            wecs: a.wecs,
            duration_s: a.duration,
            wait: a.wait.as_str().to_string(),
            source: a.source.as_str().to_string(),
            prefix: plan.prefix.clone(),
            cpus: [a.cpu_publisher, a.cpu_estimator, a.cpu_probe],
            fifo: a.fifo,
            estimator: if plan.relay {
                "bare relay (the floor)".to_string()
            } else {
                let file = a.estimator_config.as_ref().map_or_else(
                    || "built-in config/estimator.toml".to_string(),
                    |p| p.display().to_string(),
                );
                if a.no_forecast {
                    format!("{file}, no forecast")
                } else {
                    file
                }
            },
            threads: a.threads,
            wake: a.wake.clone(),
        },
        baseline: None,
        machine: Machine {
            cpu: plan.cpu_model.clone(),
            cores: plan.cores,
            load_start: dep.load_start,
            load_end,
            busy_pct,
            others_pct,
        },
        wall_s: run_s,
        sent,
        samples,
        lost,
        duplicates: per_wec.iter().map(|w| w.duplicates).sum(),
        reordered: per_wec.iter().map(|w| w.reordered).sum(),
        loss_by_stage,
        e2e_us: Percentiles::of_ns(&e2e),
        closed_loop,
        stages_us: stages,
        processes: Processes {
            publisher: Some(summaries[0].clone()),
            estimator: Some(summaries[1].clone()),
            probe: Some(summaries[2].clone()),
            controller: summaries.get(3).cloned(),
        },
        publisher_late_ticks: late_ticks,
        publisher_max_late_us: max_late_us,
        probe_wait: pr.map(|r| r.wait).unwrap_or_default(),
        per_wec,
        series,
        e2e_histogram: log_buckets(&e2e),
        process_series: dep
            .tracks
            .iter()
            .map(|t| (t.label.clone(), t.points.clone()))
            .collect(),
    })
}

/// `soak.json` and `soak.png` in `out` (a warning if the figure cannot be drawn).
fn write_report(out: &Path, report: &Report) -> anyhow::Result<()> {
    let json = out.join("soak.json");
    std::fs::write(&json, serde_json::to_string_pretty(report)?)
        .with_context(|| format!("writing {}", json.display()))?;
    let png = out.join("soak.png");
    if let Err(e) = crate::plot::draw(report, &png) {
        tracing::warn!("no figure: {e:#}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wec_config_takes_the_rate() {
        let dir = std::env::temp_dir().join(format!("wec-soak-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("wec.toml");
        for rate in [100, 1000, 3000, 10_000] {
            write_wec_config(rate, &path).unwrap();
            let wec = WecConfig::load(&path).unwrap();
            assert!((wec.sensors.period_s * f64::from(rate) - 1.0).abs() < 1e-12);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn buckets_cover_the_histogram() {
        let mut h = crate::hist::latency_histogram();
        for v in [900u64, 10_000, 10_500, 1_000_000] {
            h.record(v).unwrap();
        }
        let b = log_buckets(&h);
        assert_eq!(b.iter().map(|b| b.count).sum::<u64>(), 4);
        assert!(b.windows(2).all(|w| w[0].to_us <= w[1].from_us + 1e-9));
        assert!(b[0].from_us <= 0.9 && b.last().unwrap().to_us >= 1000.0);
    }
}
