//! `wec-record`: records one topic of one WEC to a CSV file.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use wec_formats::CsvRecord;
use wec_messages::{
    Estimate, EstimatorStatus, FilterKind, PlantTruth, SensorSample, estimate_service,
    sensors_service, status_service, truth_service,
};
use wec_process::CommonArgs;
use wec_process::cli::{self, Failure};
use wec_record::{RecordError, create_output, record};
use wec_transport::{
    IpcNode, Shutdown, Topic, TopicSubscriber, WaitConfig, WaitMode, Waiter, open_node,
};

/// wec-record: records one topic of one WEC to CSV, every sample, until --duration has passed or
/// SIGINT/SIGTERM; then flush and print the number of rows and the sequence gaps seen.
///
/// Formats (those of wec-formats, the same as `wec-sim record`'s; one row per sample, f64 in
/// shortest round-trip form, t_s = the sample time in ns as exact decimal seconds):
///   sensors   t_s,z_m,f_em_n,seq
///   truth     t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,v_f_mps,seq (v_f_mps empty: the
///             truth topic does not carry it)
///   estimate  t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq
///   status    send_time_ns,uptime_ns,received,used,rejected,dropped,gap_filled,gated,resets,
///             published,last_seq,last_sample_age_ns,proc_p50_ns,proc_p99_ns,proc_max_ns,
///             input_rate_hz,wec_id,filter_kind,flags,wait_mode,sample_period_ns (one row
///             per heartbeat)
///
/// Only samples published after the recorder subscribed are recorded (no history). Exit codes:
/// 0 done, 1 runtime failure, 2 bad arguments or output file.
#[derive(Debug, Parser)]
#[command(name = "wec-record", version, verbatim_doc_comment)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,

    /// The topic to record.
    #[arg(long, value_enum)]
    topic: TopicArg,

    /// Estimator whose estimates (or status) are recorded with --topic estimate|status.
    #[arg(long, default_value = "ekf", value_name = "ekf|kf")]
    filter: FilterKind,

    /// Id of the WEC whose topic is recorded.
    #[arg(long, default_value_t = 0, value_name = "ID")]
    wec: u32,

    /// Output CSV file (created, or truncated if it exists).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,

    /// Stop after this many seconds (default: record until SIGINT/SIGTERM).
    #[arg(long, value_name = "S", value_parser = cli::positive_seconds)]
    duration: Option<Duration>,

    /// How to wait for samples: `event` sleeps until the publisher notifies (default),
    /// `busy-poll` spins on a core, `predictive` sleeps until shortly before the next sample
    /// is due (needs --period).
    #[arg(long, value_parser = wec_process::cli::wait_mode_parser(), default_value_t = WaitMode::Event)]
    wait: WaitMode,

    /// Expected sample period in seconds, for --wait predictive.
    #[arg(long, value_name = "S", default_value = "0.001", value_parser = cli::positive_seconds)]
    period: Duration,
}

/// The topics a recorder can record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TopicArg {
    /// Sensor samples, wec/{id}/sensors.
    Sensors,
    /// The simulated plant's ground truth, wec/{id}/truth.
    Truth,
    /// Estimates, wec/{id}/estimate/{filter}.
    Estimate,
    /// The estimator's status heartbeat, wec/{id}/status/{filter} (1 Hz).
    Status,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common.init_logging();
    cli::exit_code(run(&args))
}

fn run(args: &Args) -> Result<(), Failure> {
    let shutdown = Shutdown::install()?;
    let wait = WaitConfig::new(args.wait).with_sample_period(args.period);
    let waiter = Waiter::new(wait).map_err(|e| Failure::Usage(e.into()))?;
    let out = create_output(&args.out).map_err(|e| Failure::Usage(e.into()))?;
    let topic = format!("{:?}", args.topic).to_lowercase();
    let node = open_node(
        &args.common.prefix,
        &format!("wec-record-{topic}-{}", args.wec),
    )?;
    match args.topic {
        TopicArg::Sensors => record_topic::<SensorSample>(
            &node,
            &sensors_service(args.wec),
            args,
            waiter,
            out,
            &shutdown,
        ),
        TopicArg::Truth => record_topic::<PlantTruth>(
            &node,
            &truth_service(args.wec),
            args,
            waiter,
            out,
            &shutdown,
        ),
        TopicArg::Estimate => record_topic::<Estimate>(
            &node,
            &estimate_service(args.wec, args.filter),
            args,
            waiter,
            out,
            &shutdown,
        ),
        TopicArg::Status => record_topic::<EstimatorStatus>(
            &node,
            &status_service(args.wec, args.filter),
            args,
            waiter,
            out,
            &shutdown,
        ),
    }
}

fn record_topic<T: Topic + CsvRecord>(
    node: &IpcNode,
    service: &str,
    args: &Args,
    mut waiter: Waiter,
    mut out: impl std::io::Write,
    shutdown: &Shutdown,
) -> Result<(), Failure> {
    let subscriber = TopicSubscriber::<T>::open(node, service)?;
    tracing::info!(
        service,
        out = %args.out.display(),
        duration_s = args.duration.map(|d| d.as_secs_f64()),
        wait = args.wait.as_str(),
        "recording"
    );
    let summary = record(
        &subscriber,
        &mut waiter,
        &mut out,
        &args.out,
        args.duration,
        shutdown,
    )
    .map_err(|e: RecordError| anyhow::Error::from(e))
    .with_context(|| format!("recording `{service}`"))?;
    let s = &summary.seq;
    tracing::info!(
        service,
        rows = summary.rows,
        lost = s.lost,
        gaps = s.gaps,
        late = s.late,
        duplicates = s.duplicates,
        restarts = s.restarts,
        elapsed_s = summary.elapsed.as_secs_f64(),
        "recording finished"
    );
    println!(
        "wec-record: {} rows of `{service}` written to {} in {:.3} s; sequence: {}",
        summary.rows,
        args.out.display(),
        summary.elapsed.as_secs_f64(),
        summary.seq
    );
    Ok(())
}
