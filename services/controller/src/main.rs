//! `wec-controller`: the example downstream controller (see the crate docs).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use wec_config::WecConfig;
use wec_control::ControllerKind;
use wec_controller::{ControllerConfig, ImpedanceMatching, PtoControl, run};
use wec_messages::FilterKind;
use wec_model::HydroTable;
use wec_process::CommonArgs;
use wec_process::cli::{self, Failure};
use wec_transport::{Shutdown, WaitConfig, WaitMode, open_node};

/// wec-controller: the example downstream controller to copy. Subscribes to one WEC's estimates, computes the impedance-matching
/// reference velocity v_ref = f_ex / (2 B(omega_p)) with omega_p = 2 pi / Tp and B the
/// radiation damping of the hydrodynamic table, and measures the end-to-end latency of every
/// estimate (receipt minus the sensor's send time).
///
/// With `--controller passive|velocity-tracking|feedforward|predictive` it also drives the WEC's power
/// take-off: each estimate goes through the control law (wec-control), and the setpoint for the
/// newest one is published as a PtoCommand on wec/{id}/pto/command, which the plant's active
/// converter applies (`wec-sim run --pto active`).
///
/// Prints one line per second to stdout (estimates/s, last f_ex, v, v_ref, latency
/// p50/p99/max in us of that second, lost estimates so far) and, at the end, a summary with
/// latency p50/p90/p99/p99.9/max. Exit codes: 0 done (--duration or SIGINT/SIGTERM), 1 runtime
/// failure, 2 bad arguments or output file.
#[derive(Debug, Parser)]
#[command(name = "wec-controller", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,

    /// Id of the WEC to control.
    #[arg(long, default_value_t = 0, value_name = "ID")]
    wec: u32,

    /// Whose estimates to use: `ekf` or `kf`.
    #[arg(long, default_value = "ekf", value_name = "ekf|kf")]
    filter: FilterKind,

    /// The control law driving the power take-off: `passive` (damping tuned to the estimated
    /// sea), `velocity-tracking` (Fusco and Ringwood), `feedforward` (excitation feed-forward),
    /// `predictive` (receding-horizon on the f_ex forecast, wec/{id}/forecast/{filter}, which it
    /// subscribes to; the feed-forward while no fresh forecast arrives).
    /// Without it the controller only computes and reports v_ref.
    #[arg(long, value_name = "LAW")]
    controller: Option<ControllerKind>,

    /// The device the law controls (its converter, stroke and generator); default: the
    /// built-in config/wec.toml.
    #[arg(long, value_name = "FILE")]
    wec_config: Option<PathBuf>,

    /// Peak period Tp of the sea state, seconds: B is taken at omega_p = 2 pi / Tp.
    #[arg(long, value_name = "S", default_value = "13", value_parser = cli::positive_number)]
    peak_period: f64,

    /// How to wait for estimates: `event` sleeps until the estimator notifies (default),
    /// `busy-poll` spins on a core, `predictive` sleeps until shortly before the next estimate
    /// is due (needs --period).
    #[arg(long, value_parser = wec_process::cli::wait_mode_parser(), default_value_t = WaitMode::Event)]
    wait: WaitMode,

    /// Expected estimate period in seconds, for --wait predictive.
    #[arg(long, value_name = "S", default_value = "0.001", value_parser = cli::positive_seconds)]
    period: Duration,

    /// Stop after this many seconds (default: run until SIGINT/SIGTERM).
    #[arg(long, value_name = "S", value_parser = cli::positive_seconds)]
    duration: Option<Duration>,

    /// Write every estimate to this CSV, with the columns
    /// `t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq,v_ref_mps,latency_ns`.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,

    /// Write the final summary (counts, latency percentiles in ns) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json_summary: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common.init_logging();
    // The error, if any, is logged on one line; exit code 2 for a `Failure::Usage` (bad
    // arguments or output file), 1 for any other error.
    cli::exit_code(try_main(&args))
}

fn create(path: &PathBuf) -> Result<BufWriter<File>, Failure> {
    File::create(path)
        .map(|f| BufWriter::with_capacity(1 << 20, f))
        .with_context(|| format!("{}: cannot create", path.display()))
        .map_err(Failure::Usage)
}

fn try_main(args: &Args) -> Result<(), Failure> {
    let shutdown = Shutdown::install()?;
    let law = ImpedanceMatching::new(args.peak_period, &HydroTable::default())
        .map_err(|e| Failure::Usage(e.into()))?;
    let wait = WaitConfig::new(args.wait).with_sample_period(args.period);
    let pto = match args.controller {
        Some(kind) => Some(PtoControl {
            kind,
            wec: WecConfig::load_or_default(args.wec_config.as_deref())
                .map_err(|e| Failure::Usage(e.into()))?,
            hydro: HydroTable::default(),
        }),
        None => None,
    };
    let config = ControllerConfig {
        wec_id: args.wec,
        filter: args.filter,
        law,
        wait,
        duration: args.duration,
        pto,
    };
    let mut record = args.record.as_ref().map(create).transpose()?;
    // Create the summary file now, so a bad path fails before the run, not after it.
    let json = args.json_summary.as_ref().map(create).transpose()?;

    let node = open_node(
        &args.common.prefix,
        &format!("wec-controller-{}-{}", args.wec, args.filter),
    )?;
    tracing::info!(
        wec = args.wec,
        filter = %args.filter,
        wait = args.wait.as_str(),
        peak_period_s = law.peak_period_s,
        omega_p_rad_s = law.omega_p_rad_s,
        radiation_damping_n_s_per_m = law.radiation_damping_n_s_per_m,
        controller = args.controller.map_or("none (v_ref only)", |k| k.as_str()),
        "controller started: v_ref = f_ex / (2 B(omega_p))"
    );
    let mut stdout = std::io::stdout();
    let summary = run(
        &node,
        &config,
        &shutdown,
        record.as_mut().map(|w| w as &mut dyn Write),
        &mut stdout,
    )
    .with_context(|| match &args.record {
        Some(p) => format!("controller (record file {})", p.display()),
        None => "controller".to_owned(),
    })?;
    let _ = summary.print(&mut stdout);
    if let (Some(mut json), Some(path)) = (json, &args.json_summary) {
        serde_json::to_writer_pretty(&mut json, &summary)
            .map_err(std::io::Error::from)
            .and_then(|()| writeln!(json))
            .and_then(|()| json.flush())
            .with_context(|| format!("{}: cannot write the summary", path.display()))?;
    }
    Ok(())
}
