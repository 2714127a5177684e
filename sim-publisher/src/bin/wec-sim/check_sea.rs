//! `wec-sim check-sea`: Hs and Tp of the synthesised seas against their settings.

use wec_config::Scenario;
use wec_plant::spectrum::sea_statistics;
use wec_plant::{WaveField, WaveSynthesizer};

use crate::common::{self, ConfigArgs};

/// Measure Hs (4 sqrt(m0), m0 from the Welch spectrum; also from the record's variance) and Tp
/// (1 / peak of the smoothed Welch spectrum) of the elevation each scenario's plant records,
/// sampled at the sensor rate, and compare them with the settings.
///
/// The elevation is the plant's own (the same wave synthesizer, bit for bit); the buoy's motion
/// does not affect it, so the mechanics are not run.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Scenarios to check (built-in names or TOML files); repeat the flag for several.
    /// Default: every built-in scenario, s0 to s4.
    #[arg(long, value_name = "NAME|FILE")]
    pub scenario: Vec<String>,
    /// Record length in seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 1200.0)]
    pub duration: f64,
    /// Buoy index (as for `record`).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub wec_index: u32,
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (wec, hydro) = args.config.load()?;
    let scenarios = if args.scenario.is_empty() {
        Scenario::all_builtin()
    } else {
        args.scenario
            .iter()
            .map(|s| common::scenario(s))
            .collect::<Result<Vec<_>, _>>()?
    };
    if !(args.duration.is_finite() && args.duration >= 60.0) {
        return Err(common::UsageError(format!(
            "check-sea: --duration = {}: must be a finite number of seconds >= 60",
            args.duration
        ))
        .into());
    }
    let ts = wec.sensors.period_s;
    let n = wec_plant::record::sample_count(args.duration, ts) as usize;
    println!(
        "sea-state check: {} s records at {} Hz, Hs = 4 sqrt(m0), Tp = 1 / peak of the smoothed Welch spectrum",
        args.duration,
        1.0 / ts
    );
    println!(
        "{:<8} {:>6} {:>8} {:>7} {:>10} {:>7} {:>8} {:>7} {:>6} {:>5}",
        "scenario",
        "Hs m",
        "meas. m",
        "err %",
        "4sqrt(var)",
        "Tp s",
        "meas. s",
        "err %",
        "comps",
        "seed"
    );
    for s in scenarios {
        let s = s.for_wec(args.wec_index);
        let field = WaveField::jonswap(&s.sea);
        let mut synth = WaveSynthesizer::new(&field, &hydro, ts);
        let mut eta = Vec::with_capacity(n);
        eta.push(synth.current().eta_m);
        for _ in 1..n {
            eta.push(synth.advance().eta_m);
        }
        let st = sea_statistics(&eta, ts);
        println!(
            "{:<8} {:>6.2} {:>8.3} {:>+7.2} {:>10.3} {:>7.2} {:>8.3} {:>+7.2} {:>6} {:>5}",
            s.name,
            s.sea.hs_m,
            st.hs_m,
            100.0 * (st.hs_m / s.sea.hs_m - 1.0),
            4.0 * st.variance_m2.sqrt(),
            s.sea.tp_s,
            st.tp_s,
            100.0 * (st.tp_s / s.sea.tp_s - 1.0),
            s.sea.components,
            s.sea.seed
        );
        tracing::debug!(
            scenario = %s.name,
            synthesised_hs_m = 4.0 * field.variance_m2().sqrt(),
            segments = st.spectrum.segments,
            df_hz = st.spectrum.df_hz,
            "sea statistics"
        );
    }
    Ok(())
}
