//! `wec-sim`: the simulated WEC plant.
//!
//! A small dispatcher: each subcommand lives in its own module with its `Args` and `run`.

mod check_sea;
mod common;
mod record;
mod run;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// wec-sim: the simulated wave energy converter, live on iceoryx2 (`run`), recorded to CSV
/// (`record`), or its sea checked (`check-sea`). Seeded JONSWAP seas, true excitation force, heave
/// mechanics, PMLG with a linear or diode-bridge load, noisy sensors (docs/model.md section 4).
///
/// Logs go to stderr; set RUST_LOG (e.g. RUST_LOG=debug) to change their level. Configuration
/// errors print one line and exit with code 2.
#[derive(Debug, Parser)]
#[command(name = "wec-sim", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Log format on stderr (level filter: RUST_LOG, default info).
    #[arg(long, global = true, value_enum, default_value_t = wec_process::LogFormat::Text)]
    log_format: wec_process::LogFormat,
}

/// Each subcommand's help is the doc comment of its `Args` (in its own module).
#[derive(Debug, Subcommand)]
enum Command {
    Record(record::Args),
    Run(run::Args),
    CheckSea(check_sea::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    wec_process::init_logging(cli.log_format == wec_process::LogFormat::Json);
    wec_process::cli::warn_renamed_flags(&[
        ("--config", "--wec-config"),
        ("--wecs", "--wec-count"),
    ]);
    let result = match cli.command {
        Command::Record(args) => record::run(&args),
        Command::Run(args) => run::run(&args),
        Command::CheckSea(args) => check_sea::run(&args),
    };
    wec_process::cli::exit_code(result.map_err(common::failure))
}
