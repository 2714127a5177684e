//! `wec-soak`: soak-test the pipeline (publisher, estimator daemon, latency probe) and report
//! latency per stage, loss, CPU and memory. `wec-soak --help`; the roles `publish` and `probe`
//! are started by `wec-soak` itself.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use wec_process::{LogFormat, init_logging};
use wec_soak::orchestrate::{self, SoakArgs};
use wec_soak::probe::{self, ProbeArgs};
use wec_soak::publish::{self, PublishArgs};
use wec_transport::Shutdown;

/// Soak-test the real-time pipeline: a sensor publisher, the estimator daemon and a latency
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.log_format == LogFormat::Json);
    let result = match &cli.role {
        Some(Role::Publish(args)) => publish::main(args).map(|()| true),
        Some(Role::Probe(args)) => probe::main(args).map(|()| true),
        None => soak(&cli.soak),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("wec-soak: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn soak(args: &SoakArgs) -> anyhow::Result<bool> {
    let shutdown = Shutdown::install()?;
    let report = orchestrate::run(args, &shutdown)?;
    print!("{}", report.table());
    println!(
        "report: {} and {}",
        args.out.join("soak.json").display(),
        args.out.join("soak.png").display()
    );
    Ok(report.passed)
}
