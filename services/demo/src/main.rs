//! `wec-demo`: the project in one command. Starts the plant (`wec-sim run`), the estimator
//! daemon (`wec-estimator`, EKF and KF side by side) and the example controller
//! (`wec-controller`) as separate processes in a deployment of their own, shows a live readout
//! once a second, stops them, and prints the score (NMSE, IED) and the latency percentiles.
//! Exits 0 only if every process ended cleanly.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use wec_config::{FilterChoice, Scenario};
use wec_demo::procs::{Proc, sibling};
use wec_demo::score::{Latency, Track, quantile_us};
use wec_eval::table::{cell, paper};
use wec_messages::{
    Estimate, EstimatorStatus, FilterKind, PlantTruth, estimate_service, status_service,
    truth_service,
};
use wec_transport::{
    LogFormat, Shutdown, TopicSubscriber, WaitConfig, Waitable, Waiter, init_logging, monotonic_ns,
    open_node,
};

/// The demo: plant, estimator and controller as processes, a live readout, a final score.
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
    #[arg(long, value_enum, default_value_t = wec_config::WaitMode::Event)]
    wait: wec_config::WaitMode,
    /// iceoryx2 prefix; default: one of the demo's own, so it never meets another deployment.
    #[arg(long)]
    prefix: Option<String>,
    /// Directory for the processes' logs and the controller's record (default: report/demo).
    #[arg(long, default_value = "report/demo")]
    out: PathBuf,
    /// Log format of the demo itself.
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
}

fn main() -> ExitCode {
    let args = Args::parse();
    init_logging(args.log_format == LogFormat::Json);
    match demo(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("wec-demo: error: {e:#}");
            ExitCode::from(if e.is::<wec_config::ConfigError>() {
                2
            } else {
                1
            })
        }
    }
}

struct Subs {
    truth: TopicSubscriber<PlantTruth>,
    ekf: TopicSubscriber<Estimate>,
    kf: TopicSubscriber<Estimate>,
    status: TopicSubscriber<EstimatorStatus>,
}

fn demo(args: &Args) -> anyhow::Result<bool> {
    let scenario = Scenario::resolve(&args.scenario)?;
    if !(args.duration.is_finite() && args.duration >= 3.0) {
        bail!("--duration {}: must be at least 3 seconds", args.duration);
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed {}: must be a factor of real time > 0", args.speed);
    }
    let wec = wec_config::WecConfig::default();
    let ts = wec.sensors.period_s;
    // The estimator models the scenario's device: in S2 it has no friction (as wec-eval does).
    let modelled = wec_estimator::modelled_wec(&wec, &scenario);
    let transient = args.transient.unwrap_or((args.duration / 3.0).min(30.0));
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| format!("demo{}_", std::process::id()));
    let bins = [
        sibling("wec-sim")?,
        sibling("wec-estimator")?,
        sibling("wec-controller")?,
    ];
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let shutdown = Shutdown::install()?;

    // Our own subscriptions first, so nothing of the run is missed.
    let node = open_node(&prefix, "wec-demo")?;
    let subs = Subs {
        truth: TopicSubscriber::open(&node, &truth_service(0))?,
        ekf: TopicSubscriber::open(&node, &estimate_service(0, FilterKind::Ekf))?,
        kf: TopicSubscriber::open(&node, &estimate_service(0, FilterKind::Kf))?,
        status: TopicSubscriber::open(&node, &status_service(0, FilterKind::Ekf))?,
    };

    println!(
        "wec-demo: {} ({}), {} s at {}x real time; deployment prefix {prefix}; logs in {}",
        scenario.name,
        scenario.description,
        args.duration,
        args.speed,
        args.out.display()
    );
    let s = |x: &str| x.to_string();
    let wait = args.wait.as_str().to_string();
    let mut estimator_args = vec![
        s("--prefix"),
        prefix.clone(),
        s("--wecs"),
        s("0"),
        s("--filter"),
        s("both"),
        s("--wait"),
        wait.clone(),
    ];
    if modelled != wec {
        let path = args.out.join("wec-modelled.toml");
        std::fs::write(&path, toml::to_string(&modelled)?)
            .with_context(|| format!("writing {}", path.display()))?;
        estimator_args.extend([s("--wec-config"), path.display().to_string()]);
    }
    let mut estimator = Proc::start("estimator", &bins[1], &estimator_args, &args.out)?;
    // The daemon is serving once its first heartbeat arrives.
    let mut waiter = Waiter::new(WaitConfig::event())?;
    let up = wait_for(
        &mut waiter,
        &subs.status,
        &shutdown,
        Duration::from_secs(20),
    )?;
    if !up {
        bail!(
            "the estimator sent no heartbeat within 20 s (log: {})",
            estimator.log.display()
        );
    }
    let peak_period = format!("{}", scenario.sea.tp_s);
    let record = args.out.join("controller.csv");
    let summary = args.out.join("controller.json");
    let mut controller = Proc::start(
        "controller",
        &bins[2],
        &[
            s("--prefix"),
            prefix.clone(),
            s("--wec"),
            s("0"),
            s("--filter"),
            s("ekf"),
            s("--peak-period"),
            peak_period,
            s("--wait"),
            wait,
            s("--record"),
            record.display().to_string(),
            s("--json-summary"),
            summary.display().to_string(),
        ],
        &args.out,
    )?;
    // Give the controller a moment to subscribe (it has no heartbeat of its own).
    std::thread::sleep(Duration::from_millis(500));
    let mut plant = Proc::start(
        "plant",
        &bins[0],
        &[
            s("run"),
            s("--prefix"),
            prefix.clone(),
            s("--scenario"),
            args.scenario.clone(),
            s("--duration"),
            format!("{}", args.duration),
            s("--speed"),
            format!("{}", args.speed),
        ],
        &args.out,
    )?;

    let mut ekf = Track::default();
    let mut kf = Track::default();
    let mut latency = Latency::default();
    let mut last_truth: Option<PlantTruth> = None;
    let waitables: [&dyn Waitable; 3] = [&subs.truth, &subs.ekf, &subs.kf];
    let mut live =
        Waiter::new(WaitConfig::new(args.wait).with_sample_period(Duration::from_secs_f64(ts)))?;
    let started = Instant::now();
    let mut next_line = started + Duration::from_secs(1);
    println!(
        "{:>6}  {:>10} {:>10} {:>10}  {:>8} {:>8} {:>8}  {:>9} {:>9}",
        "t [s]", "f_ex [kN]", "EKF", "KF", "v [m/s]", "EKF", "KF", "p50 [us]", "p99 [us]"
    );
    let mut plant_done = None;
    let mut drain_until: Option<Instant> = None;
    loop {
        live.wait(&waitables, &shutdown)?;
        while let Some(t) = subs.truth.try_recv()? {
            ekf.push_truth(&t);
            kf.push_truth(&t);
            last_truth = Some(t);
        }
        while let Some(e) = subs.ekf.try_recv()? {
            latency.record(&e, monotonic_ns());
            ekf.push_estimate(&e);
        }
        while let Some(e) = subs.kf.try_recv()? {
            kf.push_estimate(&e);
        }
        while subs.status.try_recv()?.is_some() {}
        let now = Instant::now();
        if now >= next_line {
            print_line(&last_truth, &ekf, &kf, &mut latency);
            next_line += Duration::from_secs(1);
        }
        if plant_done.is_none()
            && let Some(status) = plant.poll()
        {
            plant_done = Some(status);
            drain_until = Some(now + Duration::from_millis(300));
        }
        if drain_until.is_some_and(|d| now >= d) || shutdown.requested() {
            break;
        }
        if estimator.poll().is_some() || controller.poll().is_some() {
            eprintln!("wec-demo: a process ended early; stopping");
            break;
        }
    }

    let grace = Duration::from_secs(5);
    let statuses = [
        ("plant", plant.stop(grace)),
        ("estimator", estimator.stop(grace)),
        ("controller", controller.stop(grace)),
    ];
    let from_seq = (transient / ts).round() as u64;
    println!();
    println!(
        "Score over t >= {transient:.1} s (SPEC section 6): ours (the paper's, where it has one; it \
         scored 600 s, a short demo scores less):"
    );
    println!(
        "{:<6} {:>16} {:>16} {:>16} {:>9}",
        "filter", "NMSE f_ex [%]", "NMSE v [%]", "IED [%]", "samples"
    );
    for (name, choice, track) in [
        ("EKF", FilterChoice::Ekf, &ekf),
        ("KF", FilterChoice::Kf, &kf),
    ] {
        let p = paper(&scenario.name, choice);
        match track.score(from_seq, ts) {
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
        ekf.estimates(),
        ekf.truth_len()
    );
    let h = &latency.total;
    println!(
        "  demo's subscriber: p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
        quantile_us(h, 0.5),
        quantile_us(h, 0.9),
        quantile_us(h, 0.99),
        quantile_us(h, 0.999),
        if h.is_empty() {
            f64::NAN
        } else {
            h.max() as f64 * 1e-3
        }
    );
    if let Some(line) = controller_latency(&summary) {
        println!("  wec-controller:    {line}");
    }
    let mut clean = true;
    println!();
    for (label, status) in statuses {
        let ok = status.is_some_and(|s| s.success());
        clean &= ok;
        println!(
            "  {label:<10} {}",
            match status {
                Some(s) if s.success() => "exited cleanly (0)".to_string(),
                Some(s) => format!("FAILED: {s} (log: {}/{label}.log)", args.out.display()),
                None => "FAILED: did not exit".to_string(),
            }
        );
    }
    drop(subs);
    drop(node);
    let _ = wec_transport::cleanup_dead_nodes(&prefix);
    if args.prefix.is_none() {
        // The deployment was the demo's own: remove what iceoryx2 keeps per prefix, too.
        let _ = wec_transport::remove_prefix_files(&prefix);
    }
    Ok(clean)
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
fn wait_for<T: wec_transport::Topic>(
    waiter: &mut Waiter,
    sub: &TopicSubscriber<T>,
    shutdown: &Shutdown,
    timeout: Duration,
) -> anyhow::Result<bool> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline && !shutdown.requested() {
        waiter.wait(std::slice::from_ref(sub), shutdown)?;
        if sub.try_recv()?.is_some() {
            return Ok(true);
        }
    }
    Ok(false)
}

fn print_line(truth: &Option<PlantTruth>, ekf: &Track, kf: &Track, latency: &mut Latency) {
    let (Some(t), Some(e)) = (truth, ekf.last) else {
        println!("  (waiting for the plant and the estimates)");
        return;
    };
    let k = kf.last.unwrap_or_default();
    let w = &latency.window;
    println!(
        "{:>6.1}  {:>10.1} {:>10.1} {:>10.1}  {:>8.3} {:>8.3} {:>8.3}  {:>9.1} {:>9.1}",
        t.sample_time_ns as f64 * 1e-9,
        t.f_ex_n * 1e-3,
        e.f_ex_n * 1e-3,
        k.f_ex_n * 1e-3,
        t.v_mps,
        e.v_mps,
        k.v_mps,
        quantile_us(w, 0.5),
        quantile_us(w, 0.99),
    );
    latency.window.reset();
}
