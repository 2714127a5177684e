//! `wec-sim record`: run the plant and write DIR/sensors.csv and DIR/truth.csv.

use std::path::PathBuf;

use anyhow::Context;
use wec_plant::{Plant, RecordError};

use crate::common::{self, ConfigArgs};

/// Record a plant run.
///
/// Writes DIR/sensors.csv (`t_s,z_m,f_em_n,seq`: what the sensors measured) and DIR/truth.csv
/// (`t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w,v_f_mps,seq`: the plant's true values; the
/// formats of `wec-formats`, the same that `wec-record` writes), one row per
/// sensor sample at t = 0, Ts, ..., with numbers that parse back to the same f64. Prints how many
/// times faster than real time the run was, the mean absorbed power and the effective damping.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Scenario: a built-in name (s0, s1, s2, s3, s4) or a path to a scenario TOML file.
    #[arg(long, value_name = "NAME|FILE")]
    pub scenario: String,
    /// Simulated duration in seconds; default: the scenario's `duration_s`.
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Output directory (created if missing; existing sensors.csv and truth.csv are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Buoy index in a farm: 0 (default) uses the scenario's own wave and sensor seeds; any other
    /// index derives distinct ones, so that each buoy of a farm gets its own waves and noise.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub wec_index: u32,
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (wec, hydro) = args.config.load()?;
    let scenario = common::scenario(&args.scenario)?.for_wec(args.wec_index);
    let duration = args.duration.unwrap_or(scenario.duration_s);
    let mut plant = Plant::new(&wec, &scenario, &hydro)?;
    if !(duration.is_finite() && duration >= plant.sensor_period_s()) {
        return Err(RecordError::InvalidDuration(duration).into());
    }
    tracing::info!(
        scenario = %scenario.name,
        wec_index = args.wec_index,
        duration_s = duration,
        sensor_period_s = plant.sensor_period_s(),
        substeps = plant.substeps(),
        out = %common::show(&args.out),
        "recording"
    );
    let summary = wec_plant::record::record(&mut plant, duration, &args.out)
        .with_context(|| format!("recording scenario `{}`", scenario.name))?;
    let p = &summary.power;
    println!(
        "{}: recorded {} s ({} samples at {} Hz) in {:.2} s: {:.0}x real time",
        scenario.name,
        summary.simulated_s,
        summary.samples,
        1.0 / plant.sensor_period_s(),
        summary.wall_s,
        summary.speedup()
    );
    println!(
        "{}: mean absorbed power {:.2} kW (into the load {:.2} kW), effective damping RMS f_em / RMS v = {:.2} kN s/m",
        scenario.name,
        p.mean_absorbed_power_w() / 1e3,
        p.mean_load_power_w() / 1e3,
        p.effective_damping_n_s_per_m() / 1e3
    );
    println!(
        "{}: wrote {} and {}",
        scenario.name,
        common::show(&args.out.join(wec_plant::record::SENSORS_FILE)),
        common::show(&args.out.join(wec_plant::record::TRUTH_FILE))
    );
    Ok(())
}
