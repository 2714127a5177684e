//! `wec-soak`: soak-test the pipeline (publisher, estimator daemon, latency probe) and report
//! latency per stage, loss, CPU and memory. `wec-soak --help`; the roles `publish` and `probe`
//! are started by `wec-soak` itself.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use wec_process::cli::{self, Failure};
use wec_process::{LogFormat, init_logging};
use wec_soak::orchestrate::{self, SoakArgs};
use wec_soak::probe::{self, ProbeArgs};
use wec_soak::publish::{self, PublishArgs};
use wec_soak::relay::{self, RelayArgs};
use wec_transport::Shutdown;

/// wec-soak: soak-tests the real-time pipeline: a sensor publisher, the estimator daemon and a latency
/// probe as separate processes, for `--duration` seconds. Prints per-stage latency percentiles,
/// lost samples, CPU and peak memory per process; writes soak.json and soak.png to `--out`.
/// Exits 0 only if no sample was lost and every process ran to the end.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    role: Option<Role>,
    #[command(flatten)]
    soak: SoakArgs,
    /// Log format on stderr (level filter: RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = LogFormat::Text, global = true)]
    log_format: LogFormat,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// The synthetic sensor publisher.
    #[command(hide = true)]
    Publish(PublishArgs),
    /// The latency probe.
    #[command(hide = true)]
    Probe(ProbeArgs),
    /// The bare relay of `--baseline`.
    #[command(hide = true)]
    Relay(RelayArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.log_format == LogFormat::Json);
    cli::warn_renamed_flags(&[("--wecs", "--wec-count")]);
    cli::exit_code(match &cli.role {
        Some(Role::Publish(args)) => publish::main(args).map_err(Failure::Runtime),
        Some(Role::Probe(args)) => probe::main(args).map_err(Failure::Runtime),
        Some(Role::Relay(args)) => relay::main(args).map_err(Failure::Runtime),
        None => soak(&cli.soak),
    })
}

/// Exit 0 if the soak passed, 1 if it ran and failed (samples lost, a process died), 2 if it
/// could not start (bad arguments, missing binaries, a configuration error).
fn soak(args: &SoakArgs) -> Result<(), Failure> {
    let shutdown = Shutdown::install()?;
    if !args.series.is_empty() {
        let points = orchestrate::run_series(args, &shutdown).map_err(Failure::Usage)?;
        print!("\n{}", wec_soak::series::table(&points));
        println!(
            "series: {}, {}",
            args.out.join("series.json").display(),
            args.out.join("cpu-vs-count.png").display()
        );
        return if points.iter().all(|p| p.passed) && points.len() == args.series.len() {
            Ok(())
        } else {
            Err(Failure::Runtime(anyhow::anyhow!(
                "the series failed at {:?} WECs",
                points
                    .iter()
                    .filter(|p| !p.passed)
                    .map(|p| p.wecs)
                    .collect::<Vec<_>>()
            )))
        };
    }
    // As before the one convention: a run that cannot be set up or carried out exits 2.
    let report = orchestrate::run(args, &shutdown).map_err(Failure::Usage)?;
    print!("{}", report.table());
    println!(
        "report: {} and {}",
        args.out.join("soak.json").display(),
        args.out.join("soak.png").display()
    );
    if report.passed {
        Ok(())
    } else {
        Err(Failure::Runtime(anyhow::anyhow!(
            "the soak failed: {}",
            report.failures.join("; ")
        )))
    }
}
