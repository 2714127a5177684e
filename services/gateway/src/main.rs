//! `wec-gateway`: carries topics between an iceoryx2 deployment and Zenoh.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use wec_gateway::bench::{BenchArgs, run_bench};
use wec_gateway::config::Mode;
use wec_gateway::{GatewayConfig, GatewayFile, Overrides};
use wec_process::CommonArgs;
use wec_process::cli::{self, Failure};
use wec_transport::Shutdown;

/// wec-gateway: a farm across hosts. Carries chosen topics of one iceoryx2 deployment to Zenoh
/// (export) or from Zenoh into it (import), one frame per sample (messages/README.md, "Frames
/// over Zenoh"), every field bit for bit.
///
/// Exit codes: 0 stopped by SIGINT/SIGTERM, 1 runtime failure, 2 bad arguments or
/// configuration file. Logs go to stderr (RUST_LOG); the final counters to stdout.
#[derive(Debug, Parser)]
#[command(name = "wec-gateway", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a gateway in the foreground until SIGINT/SIGTERM; then print its counters.
    Run(RunArgs),
    /// Measure the latency one gateway hop adds (p50/p99) and the throughput at N WECs:
    /// starts an exporting and an importing gateway (this binary) between two deployments
    /// joined by TCP on 127.0.0.1, publishes estimates in the first, receives them in both.
    Bench(BenchArgs),
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    #[command(flatten)]
    common: CommonArgs,

    /// The gateway's configuration (config/gateway.toml); without it, the built-in defaults
    /// (peer, no endpoints, scouting off) and the routes of the command line.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,

    /// WEC ids the deployment serves (`0,1,5` or `..N`): only their topics cross; imported
    /// keys of other WECs are rejected and counted. Default: every id.
    #[arg(long, value_name = "IDS")]
    wec_ids: Option<String>,

    /// Export the iceoryx2 topics matching PATTERN to Zenoh (repeatable); --export and
    /// --import replace the file's routes.
    #[arg(long, value_name = "PATTERN")]
    export: Vec<String>,

    /// Import the Zenoh keys matching PATTERN into the deployment (repeatable).
    #[arg(long, value_name = "PATTERN")]
    import: Vec<String>,

    /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable; replaces the file's).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,

    /// Zenoh endpoint to connect to, e.g. tcp/10.0.0.2:7447 (repeatable; replaces the file's).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,

    /// Zenoh session mode, overriding the file's.
    #[arg(long, value_enum)]
    mode: Option<Mode>,

    /// Prefix of every Zenoh key (`site-a` -> `site-a/wec/1/estimate/ekf`), overriding the
    /// file's.
    #[arg(long, value_name = "KEY")]
    key_prefix: Option<String>,

    /// Send every exported sample at once (Zenoh express) instead of batching: lower latency,
    /// more packets (`zenoh.express` in the file).
    #[arg(long)]
    express: bool,

    /// Seconds between two counter lines in the log, overriding the file's.
    #[arg(long, value_name = "S", value_parser = cli::positive_seconds)]
    stats_interval: Option<Duration>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => {
            args.common.init_logging();
            cli::exit_code(run(&args))
        }
        Command::Bench(args) => {
            wec_process::init_logging(false);
            cli::exit_code(run_bench(&args).map_err(Failure::from))
        }
    }
}

fn run(args: &RunArgs) -> Result<(), Failure> {
    let shutdown = Shutdown::install()?;
    let file = match &args.config {
        Some(path) => Some((
            path.as_path(),
            GatewayFile::load(path).map_err(|e| Failure::Usage(e.into()))?,
        )),
        None => None,
    };
    let overrides = Overrides {
        prefix: args.common.prefix.clone(),
        wec_ids: args.wec_ids.clone(),
        mode: args.mode,
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        key_prefix: args.key_prefix.clone(),
        export: args.export.clone(),
        import: args.import.clone(),
        stats_interval: args.stats_interval,
        express: args.express,
    };
    let config = GatewayConfig::build(file, &overrides).map_err(|e| Failure::Usage(e.into()))?;
    let summary = wec_gateway::run(&config, &shutdown)?;
    println!("wec-gateway summary: {summary}");
    Ok(())
}
