//! `wec-estimator`: the estimator daemon. Runs in the foreground (systemd style), one filter (or
//! two) per WEC, until SIGINT or SIGTERM.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use wec_config::{
    ConfigError, EstimatorConfig, FilterKind, PinThreads, TopicEvents, WaitMode, Wake, WecConfig,
};
use wec_estimator::daemon::{DaemonSettings, run};
use wec_process::cli::{self, Failure};
use wec_process::{LogFormat, init_logging};
use wec_transport::Shutdown;

/// Which filters to run per WEC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FilterArg {
    /// The extended Kalman filter (nonlinear model).
    Ekf,
    /// The linear Kalman filter.
    Kf,
    /// Both, side by side on separate topics.
    Both,
}

/// What wakes the daemon (`daemon.wake`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum WakeArg {
    /// One notification per period for all WECs (`wec/tick/sensors`), from the publisher.
    Tick,
    /// Each WEC's own topic notifications.
    PerTopic,
    /// One batch per period on `wec/farm/sensors`, woken by the sensors' tick; each pass's
    /// estimates also as one batch on `wec/farm/estimate/{filter}`.
    Farm,
}

/// Whether each estimate and status topic has its own event service (`daemon.topic_events`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum TopicEventsArg {
    /// `on` up to 256 WECs, `off` above.
    Auto,
    /// Every estimate and status topic notifies its own event service.
    On,
    /// Only `wec/tick/estimates` is notified: three open files less per topic.
    Off,
}

/// Whether several threads are pinned (`daemon.pin_threads`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PinThreadsArg {
    /// Pinned while the threads are fewer than the usable CPUs.
    Auto,
    /// Always pinned, thread k to CPU k.
    On,
    /// Never pinned.
    Off,
}

/// wec-estimator: the estimator daemon. Subscribes to wec/{id}/sensors, runs the EKF (or KF)
/// per WEC and publishes wec/{id}/estimate/{ekf,kf} per sample and wec/{id}/status/{ekf,kf}
/// each second. Runs in the foreground; SIGINT/SIGTERM stop it cleanly.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    /// Estimator configuration (WECs, filters, wait mode, input rules, tuning).
    /// Default: the built-in config/estimator.toml. (Formerly `--config`.)
    #[arg(long, value_name = "FILE", alias = "config")]
    estimator_config: Option<PathBuf>,
    /// WEC configuration (floater, sensors: the sensor period comes from here).
    /// Default: the built-in config/wec.toml.
    #[arg(long, value_name = "FILE")]
    wec_config: Option<PathBuf>,
    /// WEC ids to serve, overriding `daemon.wecs`: a list (`0,1,5`) or a range (`..N` = ids
    /// 0..N-1). (Formerly `--wecs`.)
    #[arg(long, value_name = "IDS", alias = "wecs")]
    wec_ids: Option<String>,
    /// Filters per WEC, overriding `daemon.filters`.
    #[arg(long, value_enum)]
    filter: Option<FilterArg>,
    /// How to wait for samples, overriding `daemon.wait` (README: latency and CPU of each).
    #[arg(long, value_parser = wec_process::cli::wait_mode_parser())]
    wait: Option<WaitMode>,
    /// iceoryx2 prefix of the deployment, overriding `daemon.ipc_prefix`.
    #[arg(long, value_name = "PREFIX")]
    prefix: Option<String>,
    /// What wakes the daemon, overriding `daemon.wake`: `tick` (one notification per period
    /// for all WECs, from the publisher), `per-topic` (each WEC's own notifications) or `farm`
    /// (one batch of every WEC's sample per period on `wec/farm/sensors`).
    #[arg(long, value_enum)]
    wake: Option<WakeArg>,
    /// Whether each estimate and status topic has its own event service, overriding
    /// `daemon.topic_events`: `off` leaves only the estimates tick (`wec/tick/estimates`) to
    /// wake clients and saves three open files per topic, which 1,000 WECs need under a
    /// 20,000 open-file limit; `auto` is `on` up to 256 WECs.
    #[arg(long, value_enum)]
    topic_events: Option<TopicEventsArg>,
    /// Publish no f_ex forecasts (`[forecast] enabled = false`): each WEC and filter then
    /// holds 7 open files less (8 with a forecast subscriber).
    #[arg(long)]
    no_forecast: bool,
    /// Threads to spread the WECs over, overriding `daemon.threads`; thread k is pinned to CPU
    /// `--cpu + k`, or to CPU k as `--pin-threads` says, where permitted.
    #[arg(long, value_name = "N")]
    threads: Option<u32>,
    /// Whether several threads are pinned, overriding `daemon.pin_threads`: `auto` pins them
    /// while they are fewer than the usable CPUs (a CPU left for the publisher and clients).
    #[arg(long, value_enum)]
    pin_threads: Option<PinThreadsArg>,
    /// Pin the event loop (with `--threads`, the first thread) to this CPU (a warning if not
    /// permitted).
    #[arg(long, value_name = "CPU")]
    cpu: Option<usize>,
    /// Run under SCHED_FIFO at this priority, 1-99 (a warning if not permitted).
    #[arg(long, value_name = "PRIO")]
    fifo: Option<i32>,
    /// Log format on stderr (level filter: RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
    /// Check the configuration, print it as TOML and exit without starting.
    #[arg(long)]
    check: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    init_logging(args.log_format == LogFormat::Json);
    cli::warn_renamed_flags(&[("--config", "--estimator-config"), ("--wecs", "--wec-ids")]);
    cli::exit_code(run_daemon(&args))
}

/// A configuration error is a usage error (exit 2, one line, nothing started); a failure while
/// serving exits 1.
fn run_daemon(args: &Args) -> Result<(), Failure> {
    let settings = settings(args)?;
    if args.check {
        println!("{}", toml::to_string(&settings.estimator)?);
        return Ok(());
    }
    let shutdown = Shutdown::install().context("installing the SIGINT/SIGTERM handler")?;
    run(&settings, &shutdown)?;
    Ok(())
}

/// Loads and validates the files, then applies the command line, validating the result again
/// so an override breaks the same rules a file would.
fn settings(args: &Args) -> Result<DaemonSettings, ConfigError> {
    let wec = WecConfig::load_or_default(args.wec_config.as_deref())?;
    let mut estimator = EstimatorConfig::load_or_default(args.estimator_config.as_deref())?;
    let cli = wec_config::Origin::Builtin("command line");
    if let Some(ids) = &args.wec_ids {
        estimator.daemon.wecs = cli::parse_wec_ids(ids).map_err(|e| ConfigError::Invalid {
            origin: cli.clone(),
            key: "--wec-ids".into(),
            value: ids.clone(),
            rule: e.to_string(),
        })?;
    }
    if let Some(f) = args.filter {
        estimator.daemon.filters = match f {
            FilterArg::Ekf => vec![FilterKind::Ekf],
            FilterArg::Kf => vec![FilterKind::Kf],
            FilterArg::Both => vec![FilterKind::Ekf, FilterKind::Kf],
        };
    }
    if let Some(w) = args.wait {
        estimator.daemon.wait = w;
    }
    if let Some(p) = &args.prefix {
        estimator.daemon.ipc_prefix = p.clone();
    }
    if let Some(w) = args.wake {
        estimator.daemon.wake = match w {
            WakeArg::Tick => Wake::Tick,
            WakeArg::PerTopic => Wake::PerTopic,
            WakeArg::Farm => Wake::Farm,
        };
    }
    if let Some(t) = args.topic_events {
        estimator.daemon.topic_events = match t {
            TopicEventsArg::Auto => TopicEvents::Auto,
            TopicEventsArg::On => TopicEvents::On,
            TopicEventsArg::Off => TopicEvents::Off,
        };
    }
    if args.no_forecast {
        estimator.forecast.enabled = false;
    }
    if let Some(n) = args.threads {
        estimator.daemon.threads = n;
    }
    if let Some(p) = args.pin_threads {
        estimator.daemon.pin_threads = match p {
            PinThreadsArg::Auto => PinThreads::Auto,
            PinThreadsArg::On => PinThreads::On,
            PinThreadsArg::Off => PinThreads::Off,
        };
    }
    estimator.validate(&cli)?;
    Ok(DaemonSettings {
        wec,
        estimator,
        cpu: args.cpu,
        fifo_priority: args.fifo,
    })
}
