//! The `wec-soak` command: runs the pipeline as processes, measures it, reports.
//!
//! Order: the estimator and the probe first; once the estimator's first heartbeat has arrived
//! and the probe has printed `ready`, the publisher. Once a second, each process's CPU time and
//! resident memory are read and the estimator's heartbeats are collected. When the publisher has
//! sent its last sample, the pipeline drains (`--drain-ms`), then the estimator and the probe get
//! SIGTERM; the probe writes its histograms, the publisher its sent counts, and the report is
//! assembled from both: lost = sent - matched.
//!
//! Children run in their own process group (a terminal's Ctrl-C reaches only `wec-soak`, which
//! then stops them in order) and get SIGTERM if `wec-soak` itself dies (`PR_SET_PDEATHSIG`).

use std::collections::BTreeMap;
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use anyhow::{Context, bail};
use wec_config::{Origin, WaitMode, WecConfig};
use wec_messages::{
    EstimatorStatus, FilterKind, STATUS_RT_DEGRADED, STATUS_SHUTTING_DOWN, status_service,
};
use wec_transport::{
    DEFAULT_PREFIX, MAX_WAIT_SUBSCRIBERS, Shutdown, TopicSubscriber, cleanup_dead_nodes,
    monotonic_ns, open_node, remove_prefix_files, sleep_until_monotonic_ns,
};

use crate::hist::{Percentiles, decode};
use crate::probe::ProbeReport;
use crate::procstat::{self, ProcTrack};
use crate::publish::PublishSummary;
use crate::report::{
    Bucket, LossByStage, Machine, Processes, Report, RunConfig, SeriesPoint, Stages, WecLine,
    machine_identity,
};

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
    /// WECs served by the one estimator daemon, 1 ..= 256 (ids 0..N-1).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=MAX_WAIT_SUBSCRIBERS as i64))]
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
}

/// A child process with its log files.
struct Proc {
    label: &'static str,
    child: Child,
    log: PathBuf,
    status: Option<ExitStatus>,
}

impl Proc {
    fn start(label: &'static str, bin: &Path, args: &[String], dir: &Path) -> anyhow::Result<Self> {
        let out = dir.join(format!("{label}.out"));
        let log = dir.join(format!("{label}.log"));
        let mut cmd = Command::new(bin);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(File::create(&out).with_context(|| format!("creating {}", out.display()))?)
            .stderr(File::create(&log).with_context(|| format!("creating {}", log.display()))?)
            .process_group(0);
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "info");
        }
        // The logs go to files: no terminal colour codes in them.
        if std::env::var_os("NO_COLOR").is_none() {
            cmd.env("NO_COLOR", "1");
        }
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {}", bin.display()))?;
        tracing::debug!(label, pid = child.id(), "started");
        Ok(Self {
            label,
            child,
            log,
            status: None,
        })
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    fn terminate(&mut self) {
        if self.poll().is_none() {
            // SAFETY: kill(2) on our own child, not yet reaped.
            unsafe {
                libc::kill(self.child.id() as i32, libc::SIGTERM);
            }
        }
    }

    /// Waits up to `timeout`; SIGKILL after that. `(status, killed)`.
    fn wait(&mut self, timeout: Duration) -> (Option<ExitStatus>, bool) {
        let deadline = monotonic_ns() + timeout.as_nanos() as u64;
        while monotonic_ns() < deadline {
            if let Some(s) = self.poll() {
                return (Some(s), false);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if let Some(s) = self.poll() {
            return (Some(s), false);
        }
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
        (self.status, true)
    }

    fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(5)..].join("\n    ");
        format!("{} (log {}):\n    {tail}", self.label, self.log.display())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A binary next to `wec-soak`, or an error that says how to build it.
pub fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the wec-soak executable")?;
    let path = exe
        .parent()
        .context("the executable has no directory")?
        .join(name);
    if !path.exists() {
        bail!(
            "{} not found: build the workspace's binaries first with \
             `cargo build --release --workspace --bins`",
            path.display()
        );
    }
    Ok(path)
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
/// `sent_per_wec` or `wec-sim run`'s `samples_per_wec`; plus (late ticks, max lateness us).
fn read_publisher_summary(path: &Path) -> anyhow::Result<(u64, u64, f64, bool)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if let Ok(s) = serde_json::from_str::<PublishSummary>(&text) {
        return Ok((s.sent_per_wec, s.late_ticks, s.max_late_us, s.rt_degraded));
    }
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let sent = v["samples_per_wec"]
        .as_u64()
        .with_context(|| format!("{}: no `samples_per_wec`", path.display()))?;
    Ok((
        sent,
        v["late_periods"].as_u64().unwrap_or(0),
        v["max_late_us"].as_f64().unwrap_or(0.0),
        false,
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

/// The estimator's heartbeats, latest per WEC.
struct Heartbeats {
    subs: Vec<TopicSubscriber<EstimatorStatus>>,
    last: Vec<Option<EstimatorStatus>>,
    rt_degraded: bool,
}

impl Heartbeats {
    fn drain(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        for (sub, last) in self.subs.iter().zip(self.last.iter_mut()) {
            while let Some(s) = sub.try_recv()? {
                self.rt_degraded |= s.flags & STATUS_RT_DEGRADED != 0;
                *last = Some(s);
                any = true;
            }
        }
        Ok(any)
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

/// Runs the soak and returns its report (also written to `--out`).
pub fn run(args: &SoakArgs, shutdown: &Shutdown) -> anyhow::Result<Report> {
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 7.0 * 86_400.0) {
        bail!(
            "--duration {}: must be a number of seconds > 0 (at most a week)",
            args.duration
        );
    }
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| format!("soak{}_", std::process::id()));
    let own_prefix = args.prefix.is_none();
    let estimator_bin = sibling("wec-estimator")?;
    let me = std::env::current_exe().context("locating the wec-soak executable")?;
    let plant_bin = match args.source {
        Source::Plant => Some(sibling("wec-sim")?),
        Source::Synthetic => None,
    };
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let wec_toml = out.join("wec.toml");
    write_wec_config(args.rate, &wec_toml)?;
    let probe_json = out.join("probe.json");
    let publisher_json = out.join("publisher.json");
    for stale in [&probe_json, &publisher_json] {
        let _ = std::fs::remove_file(stale);
    }

    let mut warnings = Vec::new();
    let (cpu_model, cores) = machine_identity();
    if args.wait == WaitMode::BusyPoll && cores < 3 {
        warnings.push(format!(
            "busy-poll: the estimator and the probe each spin on a core, and this machine has \
             {cores}: the publisher and everything else compete with them"
        ));
    }
    let s = |x: &str| x.to_string();
    let node = open_node(&prefix, "wec-soak")?;
    let mut heartbeats = Heartbeats {
        subs: (0..args.wecs)
            .map(|id| TopicSubscriber::open(&node, &status_service(id, FilterKind::Ekf)))
            .collect::<Result<Vec<_>, _>>()?,
        last: vec![None; args.wecs as usize],
        rt_degraded: false,
    };

    let mut est_args = vec![
        s("--prefix"),
        prefix.clone(),
        s("--wecs"),
        format!("..{}", args.wecs),
        s("--filter"),
        s("ekf"),
        s("--wait"),
        s(args.wait.as_str()),
        s("--wec-config"),
        wec_toml.display().to_string(),
    ];
    if let Some(cpu) = args.cpu_estimator {
        est_args.extend([s("--cpu"), cpu.to_string()]);
    }
    if let Some(prio) = args.fifo {
        est_args.extend([s("--fifo"), prio.to_string()]);
    }
    let mut estimator = Proc::start("estimator", &estimator_bin, &est_args, out)?;
    let mut probe_args = vec![
        s("probe"),
        s("--prefix"),
        prefix.clone(),
        s("--wecs"),
        args.wecs.to_string(),
        s("--rate"),
        args.rate.to_string(),
        s("--wait"),
        s(args.wait.as_str()),
        s("--out"),
        probe_json.display().to_string(),
    ];
    if let Some(cpu) = args.cpu_probe {
        probe_args.extend([s("--cpu"), cpu.to_string()]);
    }
    if let Some(prio) = args.fifo {
        probe_args.extend([s("--fifo"), prio.to_string()]);
    }
    let mut probe = Proc::start("probe", &me, &probe_args, out)?;

    // Up: the estimator's first heartbeat, the probe's "ready".
    let up_deadline = monotonic_ns() + 30_000_000_000;
    let probe_out = out.join("probe.out");
    let (mut estimator_up, mut probe_up) = (false, false);
    while !(estimator_up && probe_up) {
        estimator_up |= heartbeats.drain()?;
        probe_up |= std::fs::read_to_string(&probe_out).is_ok_and(|t| t.contains("ready"));
        for p in [&mut estimator, &mut probe] {
            if let Some(status) = p.poll() {
                bail!(
                    "{} exited during start-up ({status}): {}",
                    p.label,
                    p.log_tail()
                );
            }
        }
        if shutdown.requested() {
            bail!("interrupted during start-up");
        }
        if monotonic_ns() > up_deadline {
            bail!(
                "not up within 30 s (estimator heartbeat: {estimator_up}, probe ready: \
                 {probe_up}): {}\n{}",
                estimator.log_tail(),
                probe.log_tail()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let load_start = procstat::load_average().unwrap_or(0.0);

    // The publisher.
    let duration = format!("{}", args.duration);
    let mut publisher = match &plant_bin {
        None => {
            let mut a = vec![
                s("publish"),
                s("--prefix"),
                prefix.clone(),
                s("--rate"),
                args.rate.to_string(),
                s("--wecs"),
                args.wecs.to_string(),
                s("--duration"),
                duration.clone(),
                s("--json-summary"),
                publisher_json.display().to_string(),
            ];
            if let Some(cpu) = args.cpu_publisher {
                a.extend([s("--cpu"), cpu.to_string()]);
            }
            if let Some(prio) = args.fifo {
                a.extend([s("--fifo"), prio.to_string()]);
            }
            Proc::start("publisher", &me, &a, out)?
        }
        Some(bin) => {
            let a = vec![
                s("run"),
                s("--prefix"),
                prefix.clone(),
                s("--scenario"),
                args.scenario.clone(),
                s("--wecs"),
                args.wecs.to_string(),
                s("--duration"),
                duration.clone(),
                s("--speed"),
                s("1"),
                s("--no-truth"),
                s("--config"),
                wec_toml.display().to_string(),
                s("--json-summary"),
                publisher_json.display().to_string(),
            ];
            let p = Proc::start("publisher", bin, &a, out)?;
            if realtime_for_pid(p.pid(), args.cpu_publisher, args.fifo) {
                warnings.push("publisher: CPU pinning or SCHED_FIFO refused".into());
            }
            p
        }
    };
    let origin_ns = monotonic_ns();
    let (jiffies_start_busy, jiffies_start_total) = procstat::machine_jiffies().unwrap_or((0, 0));
    let mut tracks = [
        ProcTrack::new("publisher", publisher.pid()),
        ProcTrack::new("estimator", estimator.pid()),
        ProcTrack::new("probe", probe.pid()),
    ];
    for t in &mut tracks {
        t.sample(origin_ns);
    }
    println!(
        "wec-soak: {} WEC(s) x {} Hz for {} s, wait {}, source {}, prefix {prefix}; logs in {}",
        args.wecs,
        args.rate,
        args.duration,
        args.wait.as_str(),
        args.source.as_str(),
        out.display()
    );

    let mut failures = Vec::new();
    let give_up_ns = origin_ns + ((args.duration + 30.0) * 1e9) as u64;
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
            publisher.terminate();
        }
        let now = monotonic_ns();
        if now >= next_ns {
            // The publisher only while it publishes: not its exit (freeing memory, writing JSON).
            let publishing = now + 500_000_000 < origin_ns + (args.duration * 1e9) as u64;
            for t in &mut tracks[usize::from(!publishing)..] {
                t.sample(origin_ns);
            }
            heartbeats.drain()?;
            next_ns += 1_000_000_000;
        }
        if now >= next_progress_ns {
            let received: u64 = heartbeats.last.iter().flatten().map(|s| s.received).sum();
            println!(
                "  {:.0} s: estimator received {received} samples",
                (now - origin_ns) as f64 * 1e-9
            );
            next_progress_ns += 60_000_000_000;
        }
        let mut died = false;
        for p in [&mut estimator, &mut probe] {
            if let Some(status) = p.poll() {
                failures.push(format!(
                    "{} died during the run ({status}): {}",
                    p.label,
                    p.log_tail()
                ));
                died = true;
            }
        }
        if let Some(status) = publisher.poll() {
            break Some(status);
        }
        if died {
            publisher.terminate();
            break publisher.wait(Duration::from_secs(5)).0;
        }
        if now > give_up_ns {
            failures.push(format!(
                "publisher still running {:.0} s after its duration: stopped",
                (now - origin_ns) as f64 * 1e-9 - args.duration
            ));
            publisher.terminate();
            break publisher.wait(Duration::from_secs(5)).0;
        }
    };
    let end_ns = monotonic_ns();
    match publisher_status {
        Some(s) if s.success() => {}
        Some(s) if interrupted => tracing::info!("publisher stopped by the interruption ({s})"),
        other => failures.push(format!(
            "publisher ended with {}: {}",
            other.map_or("no status".to_string(), |s| s.to_string()),
            publisher.log_tail()
        )),
    }

    // Drain, then stop the estimator and the probe.
    std::thread::sleep(Duration::from_millis(args.drain_ms));
    for t in &mut tracks[1..] {
        t.sample(origin_ns);
    }
    let (jiffies_end_busy, jiffies_end_total) = procstat::machine_jiffies().unwrap_or((0, 0));
    let load_end = procstat::load_average().unwrap_or(0.0);
    let died_early = [estimator.poll().is_some(), probe.poll().is_some()];
    estimator.terminate();
    probe.terminate();
    for (p, died_early) in [&mut estimator, &mut probe].into_iter().zip(died_early) {
        let (status, killed) = p.wait(Duration::from_secs(10));
        if died_early || (!killed && status.is_some_and(|s| s.success())) {
            continue;
        }
        failures.push(format!(
            "{} did not stop cleanly ({}{}): {}",
            p.label,
            status.map_or("no status".to_string(), |s| s.to_string()),
            if killed { ", killed after 10 s" } else { "" },
            p.log_tail()
        ));
    }
    heartbeats.drain()?;

    // Results.
    let (sent_per_wec, late_ticks, max_late_us, publisher_degraded) =
        match read_publisher_summary(&publisher_json) {
            Ok(v) => (Some(v.0), Some(v.1), Some(v.2), v.3),
            Err(e) => {
                failures.push(format!("no publisher summary: {e:#}"));
                (None, None, None, false)
            }
        };
    let probe_report: Option<ProbeReport> = match std::fs::read_to_string(&probe_json)
        .with_context(|| format!("reading {}", probe_json.display()))
        .and_then(|t| serde_json::from_str(&t).context("parsing the probe's report"))
    {
        Ok(r) => Some(r),
        Err(e) => {
            failures.push(format!("no probe report: {e:#}"));
            None
        }
    };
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
    let empty = crate::hist::latency_histogram();
    let hist = |text: Option<&String>| -> anyhow::Result<hdrhistogram::Histogram<u64>> {
        text.map_or_else(|| Ok(empty.clone()), |t| decode(t))
    };
    let e2e = hist(probe_report.as_ref().map(|r| &r.e2e))?;
    let stages = Stages {
        sensor_to_estimator: Percentiles::of_ns(&hist(
            probe_report.as_ref().map(|r| &r.sensor_to_estimator),
        )?),
        estimator_processing: Percentiles::of_ns(&hist(
            probe_report.as_ref().map(|r| &r.estimator_processing),
        )?),
        estimate_to_probe: Percentiles::of_ns(&hist(
            probe_report.as_ref().map(|r| &r.estimate_to_probe),
        )?),
    };

    let mut per_wec = Vec::with_capacity(args.wecs as usize);
    for id in 0..args.wecs {
        let tally = probe_report
            .as_ref()
            .and_then(|r| r.wecs.iter().find(|t| t.wec_id == id).copied())
            .unwrap_or_default();
        let status = heartbeats.last[id as usize];
        let sent = sent_per_wec.unwrap_or(0);
        per_wec.push(WecLine {
            wec_id: id,
            sent,
            estimator_received: status.map(|s| s.received),
            estimator_published: status.map(|s| s.published),
            matched: tally.matched,
            lost: sent.saturating_sub(tally.matched),
            duplicates: tally.duplicates,
            reordered: tally.reordered,
        });
    }
    let sent: u64 = per_wec.iter().map(|w| w.sent).sum();
    let samples: u64 = per_wec.iter().map(|w| w.matched).sum();
    let lost: u64 = per_wec.iter().map(|w| w.lost).sum();
    let duplicates: u64 = per_wec.iter().map(|w| w.duplicates).sum();
    let reordered: u64 = per_wec.iter().map(|w| w.reordered).sum();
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

    let run_s = (end_ns - origin_ns) as f64 * 1e-9;
    // Memory growth up to the last reading while the publisher surely still published (a
    // subscriber unmaps a departed publisher's shared memory, which is no shrinking).
    let publishing_until_s = (args.duration - 0.5).min(run_s);
    let summaries: Vec<_> = tracks
        .iter()
        .map(|t| t.summary(args.duration, publishing_until_s))
        .collect();
    let ours_pct: f64 = summaries.iter().map(|s| s.cpu_avg_pct).sum();
    let busy_pct = if jiffies_end_total > jiffies_start_total {
        100.0 * (jiffies_end_busy - jiffies_start_busy) as f64
            / (jiffies_end_total - jiffies_start_total) as f64
    } else {
        0.0
    };
    let others_pct = (busy_pct - ours_pct / cores.max(1) as f64).max(0.0);
    if others_pct > 10.0 {
        warnings.push(format!(
            "other work used {others_pct:.0} % of the machine during the run: the latencies are \
             pessimistic"
        ));
    }
    let series = probe_report
        .as_ref()
        .map(|r| {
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
        })
        .unwrap_or_default();
    let report = Report {
        passed: failures.is_empty(),
        failures,
        warnings,
        config: RunConfig {
            rate_hz: args.rate,
            wecs: args.wecs,
            duration_s: args.duration,
            wait: args.wait.as_str().to_string(),
            source: args.source.as_str().to_string(),
            prefix: prefix.clone(),
            cpus: [args.cpu_publisher, args.cpu_estimator, args.cpu_probe],
            fifo: args.fifo,
        },
        machine: Machine {
            cpu: cpu_model,
            cores,
            load_start,
            load_end,
            busy_pct,
            others_pct,
        },
        wall_s: run_s,
        sent,
        samples,
        lost,
        duplicates,
        reordered,
        loss_by_stage,
        e2e_us: Percentiles::of_ns(&e2e),
        stages_us: stages,
        processes: Processes {
            publisher: Some(summaries[0].clone()),
            estimator: Some(summaries[1].clone()),
            probe: Some(summaries[2].clone()),
        },
        publisher_late_ticks: late_ticks,
        publisher_max_late_us: max_late_us,
        probe_wait: probe_report.as_ref().map(|r| r.wait).unwrap_or_default(),
        per_wec,
        series,
        e2e_histogram: log_buckets(&e2e),
        process_series: tracks
            .iter()
            .map(|t| (t.label.clone(), t.points.clone()))
            .collect(),
    };

    drop(heartbeats);
    drop(node);
    let _ = cleanup_dead_nodes(&prefix);
    if own_prefix && prefix != DEFAULT_PREFIX {
        let _ = remove_prefix_files(&prefix);
    }
    let json = out.join("soak.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json.display()))?;
    let png = out.join("soak.png");
    if let Err(e) = crate::plot::draw(&report, &png) {
        tracing::warn!("no figure: {e:#}");
    }
    Ok(report)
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
