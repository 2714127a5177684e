//! `wec-sim run`: the plant live on iceoryx2.

use std::path::PathBuf;

use anyhow::Context;
use wec_sim::live::{self, LiveOptions, Speed};
use wec_transport::{Shutdown, WaitMode};

use crate::common::{self, ConfigArgs, UsageError};

/// Run the plant live: publish each buoy's sensor samples on wec/{id}/sensors and its true
/// values on wec/{id}/truth, notifying listeners after each send.
///
/// Paced by absolute deadlines (no drift) at `--speed` times real time, or as fast as possible
/// with `--speed max` (subscribers slower than that lose samples: the transport overwrites the
/// oldest queued sample rather than block the plant). Stops after `--duration` simulated
/// seconds, or on SIGINT/SIGTERM, and exits 0.
///
/// With `--pto active` the closed loop: each buoy's generator is driven by the active converter
/// (config/wec.toml [converter], end stops [stroke]) instead of the scenario's load, and follows
/// the newest valid PtoCommand on wec/{id}/pto/command (a controller publishes them, e.g.
/// `wec-controller --controller feedforward`); without one for converter.command_timeout_periods
/// it falls back to its passive damping, logs it and flags it in the truth. The summary (and
/// --json-summary) then reports the loop's latency, sensor send to command receipt, and the
/// fraction of periods whose command came too late.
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
    /// The generator's load: `scenario` (the scenario's passive load) or `active` (the active
    /// converter, following PTO commands).
    #[arg(long, value_enum, default_value_t = PtoArg::Scenario)]
    pub pto: PtoArg,
    /// With --pto active: how the plant waits for commands between its periods, `event` (a
    /// WaitSet, then an exact sleep to the deadline) or `busy-poll` (spins on a core).
    #[arg(long, value_parser = wec_process::cli::wait_mode_parser(), default_value_t = WaitMode::Event)]
    pub pto_wait: WaitMode,
    /// Send the sensors as one batch per period on `wec/farm/sensors` (read by
    /// `wec-estimator --wake farm`; `messages/README.md`, "Farm batches") instead of one
    /// sample per WEC on `wec/{id}/sensors`; the truth stays per WEC.
    #[arg(long)]
    pub farm: bool,
    /// Write the run's summary (samples per WEC, lateness) to this JSON file at exit.
    #[arg(long, value_name = "FILE")]
    pub json_summary: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// iceoryx2 prefix of the deployment: processes see each other only with the same prefix.
    #[arg(long, default_value = wec_transport::DEFAULT_PREFIX, value_name = "PREFIX")]
    pub prefix: String,
}

/// `--pto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PtoArg {
    /// The scenario's passive load.
    Scenario,
    /// The active converter, following the PTO commands.
    Active,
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
        pto: (args.pto == PtoArg::Active).then_some(args.pto_wait),
        farm: args.farm,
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
    if let Some(l) = &summary.pto {
        let c = &l.counters;
        println!(
            "{}: closed loop ({} wait): {} commands, {} applied ({} clamped), {} rejected ({} other WEC, {} non-finite, {} out of range, {} stale); {} periods in the fallback damping ({} fallbacks)",
            opts.scenario.name,
            l.wait,
            l.commands,
            c.accepted + c.clamped,
            c.clamped,
            c.rejected(),
            c.rejected_wrong_wec,
            c.rejected_non_finite,
            c.rejected_out_of_range,
            c.rejected_stale,
            c.fallback_periods,
            c.fallback_entries
        );
        match &l.latency_ns {
            Some(lat) => println!(
                "{}: loop latency (sensor send -> command received by the plant), us: p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}  (n = {}); late periods {} of {} ({:.4} %)",
                opts.scenario.name,
                lat.p50 as f64 * 1e-3,
                lat.p99 as f64 * 1e-3,
                lat.p99_9 as f64 * 1e-3,
                lat.max as f64 * 1e-3,
                lat.count,
                l.late_periods,
                l.periods,
                100.0 * l.late_fraction
            ),
            None => println!("{}: no PTO command received", opts.scenario.name),
        }
    }
    if let Some(path) = &args.json_summary {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
