//! `wec-sim run`: the plant live on iceoryx2.

use std::path::PathBuf;

use anyhow::Context;
use wec_sim::live::{self, LiveOptions, Speed};
use wec_transport::Shutdown;

use crate::common::{self, ConfigArgs, UsageError};

/// Run the plant live: publish each buoy's sensor samples on wec/{id}/sensors and its true
/// values on wec/{id}/truth, notifying listeners after each send.
///
/// Paced by absolute deadlines (no drift) at `--speed` times real time, or as fast as possible
/// with `--speed max` (subscribers slower than that lose samples: the transport overwrites the
/// oldest queued sample rather than block the plant). Stops after `--duration` simulated
/// seconds, or on SIGINT/SIGTERM, and exits 0.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Scenario: a built-in name (s0, s1, s2, s3, s4) or a path to a scenario TOML file.
    #[arg(long, value_name = "NAME|FILE", default_value = "s1")]
    pub scenario: String,
    /// Number of buoys; buoy i has WEC id first-id + i and its own waves and sensor noise.
    /// (Formerly `--wecs`.)
    #[arg(long, value_name = "N", default_value_t = 1, alias = "wecs")]
    pub wec_count: u32,
    /// WEC id of the first buoy.
    #[arg(long, value_name = "ID", default_value_t = 0)]
    pub first_id: u32,
    /// Simulated seconds to run; default: the scenario's `duration_s`. 0 = until stopped.
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Pace: a factor of real time (1 = real time, 10 = ten times faster) or `max`.
    #[arg(long, value_name = "FACTOR|max", default_value = "1")]
    pub speed: Speed,
    /// Do not publish the truth topics (what a real deployment would have).
    #[arg(long)]
    pub no_truth: bool,
    /// Write the run's summary (samples per WEC, lateness) to this JSON file at exit.
    #[arg(long, value_name = "FILE")]
    pub json_summary: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// iceoryx2 prefix of the deployment: processes see each other only with the same prefix.
    #[arg(long, default_value = wec_transport::DEFAULT_PREFIX, value_name = "PREFIX")]
    pub prefix: String,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (wec, hydro) = args.config.load()?;
    let scenario = common::scenario(&args.scenario)?;
    if args.wec_count == 0 || args.wec_count > 1000 {
        return Err(UsageError(format!(
            "--wec-count {}: must be within 1 ..= 1000",
            args.wec_count
        ))
        .into());
    }
    let duration_s = match args.duration.unwrap_or(scenario.duration_s) {
        0.0 => None,
        d if d.is_finite() && d > 0.0 => Some(d),
        d => {
            return Err(
                UsageError(format!("--duration {d}: must be a number of seconds >= 0")).into(),
            );
        }
    };
    let shutdown = Shutdown::install().context("installing the SIGINT/SIGTERM handler")?;
    let opts = LiveOptions {
        wec,
        scenario,
        hydro,
        wecs: args.wec_count,
        first_id: args.first_id,
        duration_s,
        speed: args.speed,
        prefix: args.prefix.clone(),
        truth: !args.no_truth,
    };
    let summary = live::run(&opts, &shutdown)?;
    println!(
        "{}: published {} samples per WEC for {} WEC(s), {:.1} s simulated in {:.1} s; {} late periods, max lateness {:.0} us",
        opts.scenario.name,
        summary.samples_per_wec,
        summary.wecs,
        summary.simulated_s,
        summary.wall_s,
        summary.late_periods,
        summary.max_late_us
    );
    if let Some(path) = &args.json_summary {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
