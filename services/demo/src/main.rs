//! `wec-demo`: the project in one command. Starts the plant (`wec-sim run`), the estimator
//! daemon (`wec-estimator`, EKF and KF side by side) and the example controller
//! (`wec-controller`) as separate processes in a deployment of their own, shows a live readout
//! once a second, stops them, and prints the score (NMSE, IED) and the latency percentiles.
//! With `--controller LAW` the loop is closed: the controller drives the plant's active
//! converter (`wec-sim run --pto active`), and the demo also shows the power the PTO delivers
//! and the loop's timing. Exits 0 only if every process ended cleanly.
//!
//! The run is a sequence of lifecycle steps: [`prepare`] (check the arguments, find the
//! binaries, write the modelled device), [`start`] (subscribe, start the estimator and wait for
//! its heartbeat, then the controller and the plant), [`sample`] (the live readout until the
//! plant ends), [`stop`] and [`report`].

use std::path::PathBuf;
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use wec_config::{FilterKind, Scenario, WaitMode, WecConfig};
use wec_control::ControllerKind;
use wec_demo::score::Track;
use wec_filters::paper::{cell, paper};
use wec_messages::{
    Estimate, EstimatorStatus, PlantTruth, estimate_service, status_service, truth_service,
};
use wec_process::cli::{self, Failure};
use wec_process::latency::{LatencyStats, Percentiles};
use wec_process::supervise::{Child, Stopped, sibling};
use wec_process::{LogFormat, init_logging};
use wec_transport::{
    IpcNode, Shutdown, TopicSubscriber, WaitConfig, Waitable, Waiter, monotonic_ns, open_node,
};

/// wec-demo: the quick-start demo. Plant, estimator and controller as processes, a live readout, a final score.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    /// Scenario: s0..s4 or a scenario TOML file.
    #[arg(long, default_value = "s1")]
    scenario: String,
    /// Simulated (and, at --speed 1, wall-clock) seconds.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Pace of the plant: a factor of real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Seconds of initial transient left out of the score (default: 30 s, or a third of a
    /// shorter run).
    #[arg(long)]
    transient: Option<f64>,
    /// How the estimator and the controller wait for samples.
    #[arg(long, value_parser = cli::wait_mode_parser(), default_value_t = WaitMode::Event)]
    wait: WaitMode,
    /// iceoryx2 prefix; default: one of the demo's own, so it never meets another deployment.
    #[arg(long)]
    prefix: Option<String>,
    /// Close the loop with this control law (`passive`, `velocity-tracking`, `feedforward`,
    /// `predictive`, which plans on the estimator's f_ex forecast): the controller drives the
    /// plant's active converter. Without it the plant keeps the
    /// scenario's passive load and the controller only listens.
    #[arg(long, value_name = "LAW")]
    controller: Option<ControllerKind>,
    /// Directory for the processes' logs and the controller's record (default: report/demo).
    #[arg(long, default_value = "report/demo")]
    out: PathBuf,
    /// Log format of the demo itself.
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
}

/// The plant's `--json-summary` in the output directory (closed loop only).
const PLANT_SUMMARY: &str = "plant.json";

/// How long a process may take to stop after SIGTERM.
const GRACE: Duration = Duration::from_secs(5);
/// How long the estimator may take to send its first heartbeat.
const READY_TIMEOUT: Duration = Duration::from_secs(20);

fn main() -> ExitCode {
    let args = Args::parse();
    init_logging(args.log_format == LogFormat::Json);
    cli::exit_code(run(&args))
}

fn run(args: &Args) -> Result<(), Failure> {
    let plan = prepare(args)?;
    let shutdown = Shutdown::install()?;
    let mut running = start(&plan, &shutdown)?;
    let seen = sample(&plan, &mut running, &shutdown)?;
    let stopped = stop(&mut running);
    let clean = report(&plan, &seen, &stopped, &running.controller_summary);
    running.remove_deployment(plan.own_prefix);
    if clean {
        Ok(())
    } else {
        Err(Failure::Runtime(anyhow::anyhow!(
            "a process did not end cleanly (logs in {})",
            plan.out.display()
        )))
    }
}

/// What the run will be, checked before anything starts.
struct Plan {
    args_scenario: String,
    scenario: Scenario,
    duration_s: f64,
    speed: f64,
    wait: WaitMode,
    ts_s: f64,
    transient_s: f64,
    prefix: String,
    own_prefix: bool,
    out: PathBuf,
    controller: Option<ControllerKind>,
    /// The device as the filters model it, written for the estimator when it differs.
    modelled_wec: Option<PathBuf>,
    plant_bin: PathBuf,
    estimator_bin: PathBuf,
    controller_bin: PathBuf,
}

/// Checks the arguments, finds the binaries and writes the modelled device (S2: no friction).
fn prepare(args: &Args) -> Result<Plan, Failure> {
    let scenario = Scenario::resolve(&args.scenario)?;
    if !(args.duration.is_finite() && args.duration >= 3.0) {
        return Err(Failure::usage(format!(
            "--duration {}: must be at least 3 seconds",
            args.duration
        )));
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err(Failure::usage(format!(
            "--speed {}: must be a factor of real time > 0",
            args.speed
        )));
    }
    let wec = WecConfig::default();
    let ts_s = wec.sensors.period_s;
    let transient_s = args.transient.unwrap_or((args.duration / 3.0).min(30.0));
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))
        .map_err(Failure::Usage)?;
    // The estimator models the scenario's device: in S2 it has no friction (as wec-eval does).
    let modelled = wec_filters::modelled_wec(&wec, &scenario);
    let modelled_wec = if modelled != wec {
        let path = args.out.join("wec-modelled.toml");
        std::fs::write(&path, toml::to_string(&modelled)?)
            .with_context(|| format!("writing {}", path.display()))?;
        Some(path)
    } else {
        None
    };
    Ok(Plan {
        args_scenario: args.scenario.clone(),
        scenario,
        duration_s: args.duration,
        speed: args.speed,
        wait: args.wait,
        ts_s,
        transient_s,
        prefix: args
            .prefix
            .clone()
            .unwrap_or_else(|| format!("demo{}_", std::process::id())),
        own_prefix: args.prefix.is_none(),
        out: args.out.clone(),
        controller: args.controller,
        modelled_wec,
        plant_bin: sibling("wec-sim").map_err(|e| Failure::Usage(e.into()))?,
        estimator_bin: sibling("wec-estimator").map_err(|e| Failure::Usage(e.into()))?,
        controller_bin: sibling("wec-controller").map_err(|e| Failure::Usage(e.into()))?,
    })
}

/// The demo's own subscriptions.
struct Subs {
    truth: TopicSubscriber<PlantTruth>,
    ekf: TopicSubscriber<Estimate>,
    kf: TopicSubscriber<Estimate>,
    status: TopicSubscriber<EstimatorStatus>,
}

/// The deployment while it runs.
struct Running {
    prefix: String,
    subs: Option<Subs>,
    node: Option<IpcNode>,
    estimator: Child,
    controller: Child,
    plant: Child,
    controller_summary: PathBuf,
}

impl Running {
    /// Closes the demo's own services and removes what dead processes left; with the demo's
    /// own prefix, also what iceoryx2 keeps per prefix.
    fn remove_deployment(mut self, own_prefix: bool) {
        self.subs = None;
        self.node = None;
        let _ = wec_transport::cleanup_dead_nodes(&self.prefix);
        if own_prefix {
            let _ = wec_transport::remove_prefix_files(&self.prefix);
        }
    }
}

fn command(bin: &std::path::Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(bin);
    cmd.args(args);
    cmd
}

/// Subscribes first (so nothing of the run is missed), starts the estimator and waits for its
/// first heartbeat, then the controller and the plant.
fn start(plan: &Plan, shutdown: &Shutdown) -> Result<Running, Failure> {
    let node = open_node(&plan.prefix, "wec-demo")?;
    let subs = Subs {
        truth: TopicSubscriber::open(&node, &truth_service(0))?,
        ekf: TopicSubscriber::open(&node, &estimate_service(0, FilterKind::Ekf))?,
        kf: TopicSubscriber::open(&node, &estimate_service(0, FilterKind::Kf))?,
        status: TopicSubscriber::open(&node, &status_service(0, FilterKind::Ekf))?,
    };
    println!(
        "wec-demo: {} ({}), {} s at {}x real time; deployment prefix {}; logs in {}",
        plan.scenario.name,
        plan.scenario.description,
        plan.duration_s,
        plan.speed,
        plan.prefix,
        plan.out.display()
    );
    let wait = plan.wait.as_str();
    let mut cmd = command(
        &plan.estimator_bin,
        &[
            "--prefix",
            &plan.prefix,
            "--wec-ids",
            "0",
            "--filter",
            "both",
            "--wait",
            wait,
        ],
    );
    if let Some(path) = &plan.modelled_wec {
        cmd.arg("--wec-config").arg(path);
    }
    let estimator = Child::start("estimator", cmd, &plan.out)?;
    // The daemon is serving once its first heartbeat arrives.
    if !first_sample(&subs.status, shutdown, READY_TIMEOUT)? {
        return Err(Failure::Runtime(anyhow::anyhow!(
            "the estimator sent no heartbeat within {} s: {}",
            READY_TIMEOUT.as_secs(),
            estimator.log_tail(5)
        )));
    }
    let record = plan.out.join("controller.csv");
    let controller_summary = plan.out.join("controller.json");
    let mut cmd = command(
        &plan.controller_bin,
        &[
            "--prefix",
            &plan.prefix,
            "--wec",
            "0",
            "--filter",
            "ekf",
            "--peak-period",
            &plan.scenario.sea.tp_s.to_string(),
            "--wait",
            wait,
        ],
    );
    cmd.arg("--record")
        .arg(&record)
        .arg("--json-summary")
        .arg(&controller_summary);
    if let Some(law) = plan.controller {
        cmd.args(["--controller", law.as_str()]);
    }
    let controller = Child::start("controller", cmd, &plan.out)?;
    // Give the controller a moment to subscribe (it has no heartbeat of its own).
    std::thread::sleep(Duration::from_millis(500));
    let mut cmd = command(
        &plan.plant_bin,
        &[
            "run",
            "--prefix",
            &plan.prefix,
            "--scenario",
            &plan.args_scenario,
            "--duration",
            &plan.duration_s.to_string(),
            "--speed",
            &plan.speed.to_string(),
        ],
    );
    if plan.controller.is_some() {
        let pto_wait = match plan.wait {
            WaitMode::BusyPoll => "busy-poll",
            _ => "event",
        };
        cmd.args(["--pto", "active", "--pto-wait", pto_wait, "--json-summary"])
            .arg(plan.out.join(PLANT_SUMMARY));
    }
    let plant = Child::start("plant", cmd, &plan.out)?;
    Ok(Running {
        prefix: plan.prefix.clone(),
        subs: Some(subs),
        node: Some(node),
        estimator,
        controller,
        plant,
        controller_summary,
    })
}

/// What the demo saw of the run.
struct Seen {
    ekf: Track,
    kf: Track,
    latency: LatencyStats,
    power: PtoPower,
}

/// The power take-off's power as the truth shows it: over the last second (for the readout)
/// and over the scored part of the run.
#[derive(Debug, Default)]
struct PtoPower {
    second: (f64, u64),
    scored_absorbed_w: f64,
    scored_electrical_w: f64,
    scored: u64,
    fallback: u64,
    end_stop: u64,
}

impl PtoPower {
    fn push(&mut self, t: &PlantTruth, scored: bool) {
        self.second.0 += t.power_w;
        self.second.1 += 1;
        if scored {
            self.scored_absorbed_w += -t.f_em_n * t.v_mps;
            self.scored_electrical_w += t.power_w;
            self.scored += 1;
            self.fallback += u64::from(t.flags & wec_messages::TRUTH_PTO_FALLBACK != 0);
            self.end_stop += u64::from(t.flags & wec_messages::TRUTH_END_STOP != 0);
        }
    }

    /// The mean electrical power of the last second, W (then a new second).
    fn take_second(&mut self) -> f64 {
        let (sum, n) = std::mem::take(&mut self.second);
        if n == 0 { f64::NAN } else { sum / n as f64 }
    }
}

/// The live readout, once a second, until the plant has ended (and 300 ms more for the last
/// estimates), a signal arrives, or another process ends early.
fn sample(plan: &Plan, running: &mut Running, shutdown: &Shutdown) -> Result<Seen, Failure> {
    let subs = running
        .subs
        .as_ref()
        .expect("subscriptions live until the deployment is removed");
    let mut seen = Seen {
        ekf: Track::default(),
        kf: Track::default(),
        latency: LatencyStats::new(),
        power: PtoPower::default(),
    };
    let scored_from_ns = (plan.transient_s * 1e9) as u64;
    let mut last_truth: Option<PlantTruth> = None;
    let waitables: [&dyn Waitable; 3] = [&subs.truth, &subs.ekf, &subs.kf];
    let mut live = Waiter::new(
        WaitConfig::new(plan.wait).with_sample_period(Duration::from_secs_f64(plan.ts_s)),
    )?;
    let mut next_line = Instant::now() + Duration::from_secs(1);
    println!(
        "{:>6}  {:>10} {:>10} {:>10}  {:>8} {:>8} {:>8}  {:>9} {:>9}{}",
        "t [s]",
        "f_ex [kN]",
        "EKF",
        "KF",
        "v [m/s]",
        "EKF",
        "KF",
        "p50 [us]",
        "p99 [us]",
        if plan.controller.is_some() {
            "  P_el [kW]  PTO"
        } else {
            ""
        }
    );
    let mut drain_until: Option<Instant> = None;
    loop {
        live.wait(&waitables, shutdown)?;
        while let Some(t) = subs.truth.try_recv()? {
            seen.ekf.push_truth(&t);
            seen.kf.push_truth(&t);
            seen.power.push(&t, t.sample_time_ns >= scored_from_ns);
            last_truth = Some(t);
        }
        while let Some(e) = subs.ekf.try_recv()? {
            seen.latency
                .record(monotonic_ns().saturating_sub(e.sensor_send_time_ns).max(1));
            seen.ekf.push_estimate(&e);
        }
        while let Some(e) = subs.kf.try_recv()? {
            seen.kf.push_estimate(&e);
        }
        while subs.status.try_recv()?.is_some() {}
        let now = Instant::now();
        if now >= next_line {
            let p_el = seen.power.take_second();
            print_line(&last_truth, &seen, plan.controller.map(|_| p_el));
            seen.latency.reset_window();
            next_line += Duration::from_secs(1);
        }
        if drain_until.is_none() && !running.plant.running() {
            drain_until = Some(now + Duration::from_millis(300));
        }
        if drain_until.is_some_and(|d| now >= d) || shutdown.requested() {
            return Ok(seen);
        }
        if !running.estimator.running() || !running.controller.running() {
            eprintln!("wec-demo: a process ended early; stopping");
            return Ok(seen);
        }
    }
}

/// Stops the plant first, then the estimator and the controller.
fn stop(running: &mut Running) -> [(&'static str, Stopped); 3] {
    [
        ("plant", running.plant.stop(GRACE)),
        ("estimator", running.estimator.stop(GRACE)),
        ("controller", running.controller.stop(GRACE)),
    ]
}

/// Prints the score, the latencies and how each process ended; whether all ended cleanly.
fn report(
    plan: &Plan,
    seen: &Seen,
    stopped: &[(&'static str, Stopped); 3],
    controller_summary: &std::path::Path,
) -> bool {
    let from_seq = (plan.transient_s / plan.ts_s).round() as u64;
    println!();
    println!(
        "Score over t >= {:.1} s (docs/model.md section 6): ours (the paper's, where it has one; \
         it scored 600 s, a short demo scores less):",
        plan.transient_s
    );
    println!(
        "{:<6} {:>16} {:>16} {:>16} {:>9}",
        "filter", "NMSE f_ex [%]", "NMSE v [%]", "IED [%]", "samples"
    );
    for (name, kind, track) in [
        ("EKF", FilterKind::Ekf, &seen.ekf),
        ("KF", FilterKind::Kf, &seen.kf),
    ] {
        let p = paper(&plan.scenario.name, kind);
        match track.score(from_seq, plan.ts_s) {
            Some((f, v, i, n)) => println!(
                "{name:<6} {:>16} {:>16} {:>16} {n:>9}",
                cell(f, p.and_then(|p| p.nmse_fex)),
                cell(v, p.and_then(|p| p.nmse_v)),
                cell(i, p.and_then(|p| p.ied)),
            ),
            None => println!("{name:<6} {:>16}", "(too few samples to score)"),
        }
    }
    println!();
    println!(
        "End-to-end latency, sensor send -> estimate received ({} EKF estimates, {} truth samples):",
        seen.ekf.estimates(),
        seen.ekf.truth_len()
    );
    println!(
        "  demo's subscriber: {}",
        Percentiles::of_ns(seen.latency.total()).line()
    );
    if let Some(line) = controller_latency(controller_summary) {
        println!("  wec-controller:    {line}");
    }
    if let Some(law) = plan.controller {
        closed_loop_report(plan, law, &seen.power);
    }
    println!();
    let mut clean = true;
    for (label, s) in stopped {
        clean &= s.clean();
        if s.clean() {
            println!("  {label:<10} {}", s.describe());
        } else {
            println!(
                "  {label:<10} FAILED: {} (log: {}/{label}.log)",
                s.describe(),
                plan.out.display()
            );
        }
    }
    clean
}

/// The closed loop's power and timing: the truth's means over the scored part, the plant's
/// `--json-summary` for the loop.
fn closed_loop_report(plan: &Plan, law: ControllerKind, p: &PtoPower) {
    println!();
    let n = p.scored.max(1) as f64;
    println!(
        "Closed loop with `{law}` over t >= {:.1} s: absorbed {:.2} kW, electrical {:.2} kW (after the copper loss); {} samples in the fallback damping, {} beyond the stroke limit",
        plan.transient_s,
        p.scored_absorbed_w / n / 1e3,
        p.scored_electrical_w / n / 1e3,
        p.fallback,
        p.end_stop
    );
    let path = plan.out.join(PLANT_SUMMARY);
    let l = match wec_sim::live::LiveSummary::read(&path) {
        Ok(wec_sim::live::LiveSummary { pto: Some(l), .. }) => l,
        Ok(_) => {
            println!("  (no loop in {}: the plant ran passive)", path.display());
            return;
        }
        Err(e) => {
            println!("  (no loop summary: {e})");
            return;
        }
    };
    let us = |f: fn(&wec_process::latency::LatencySummary) -> u64| {
        l.latency_ns
            .as_ref()
            .map_or(f64::NAN, |s| f(s) as f64 * 1e-3)
    };
    println!(
        "  loop (sensor send -> command received by the plant, {} wait): p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us; {} of {} periods late ({:.3} %)",
        l.wait,
        us(|s| s.p50),
        us(|s| s.p99),
        us(|s| s.p99_9),
        us(|s| s.max),
        l.late_periods,
        l.periods,
        100.0 * l.late_fraction
    );
    let c = &l.counters;
    println!(
        "  commands: {} received, {} applied ({} clamped), {} rejected as stale",
        c.received,
        c.accepted + c.clamped,
        c.clamped,
        c.rejected_stale
    );
}

/// The controller's own latency percentiles, from its `--json-summary`.
fn controller_latency(path: &std::path::Path) -> Option<String> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let l = &v["latency_ns"];
    let us = |k: &str| l[k].as_f64().map_or(f64::NAN, |x| x * 1e-3);
    Some(format!(
        "p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us ({} estimates, {} lost)",
        us("p50"),
        us("p90"),
        us("p99"),
        us("p99_9"),
        us("max"),
        v["estimates"],
        v["lost"]
    ))
}

/// Waits until `sub` has a sample (consumed), up to `timeout`.
fn first_sample<T: wec_transport::Topic>(
    sub: &TopicSubscriber<T>,
    shutdown: &Shutdown,
    timeout: Duration,
) -> Result<bool, Failure> {
    let mut waiter = Waiter::new(WaitConfig::event())?;
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline && !shutdown.requested() {
        waiter.wait(std::slice::from_ref(sub), shutdown)?;
        if sub.try_recv()?.is_some() {
            return Ok(true);
        }
    }
    Ok(false)
}

fn print_line(truth: &Option<PlantTruth>, seen: &Seen, p_el_w: Option<f64>) {
    let (Some(t), Some(e)) = (truth, seen.ekf.last) else {
        println!("  (waiting for the plant and the estimates)");
        return;
    };
    let k = seen.kf.last.unwrap_or_default();
    let (p50, p99) = seen.latency.window().map_or((f64::NAN, f64::NAN), |w| {
        (w.p50_ns as f64 * 1e-3, w.p99_ns as f64 * 1e-3)
    });
    let pto = p_el_w.map_or(String::new(), |p| {
        let mode = if t.flags & wec_messages::TRUTH_PTO_FALLBACK != 0 {
            "fallback"
        } else {
            "control"
        };
        format!("  {:>9.2}  {mode}", p * 1e-3)
    });
    println!(
        "{:>6.1}  {:>10.1} {:>10.1} {:>10.1}  {:>8.3} {:>8.3} {:>8.3}  {:>9.1} {:>9.1}{pto}",
        t.sample_time_ns as f64 * 1e-9,
        t.f_ex_n * 1e-3,
        e.f_ex_n * 1e-3,
        k.f_ex_n * 1e-3,
        t.v_mps,
        e.v_mps,
        k.v_mps,
        p50,
        p99,
    );
}
