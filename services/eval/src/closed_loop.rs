//! The closed loop in one process: the plant with its active converter, the EKF fed exactly as
//! the daemon feeds it, and a control law, stepped together sample by sample (deterministic:
//! the same numbers on every run and machine), scored by the power the PTO delivers.
//!
//! Per sample k: the plant publishes its sensors; the EKF's channel turns them into the
//! estimate; the law turns the estimate into a setpoint, sent as a `PtoCommand` that the plant
//! receives [`COMMAND_DELAY_FRACTION`] into the period after sample k (a loop latency worse than
//! the live loop's p99, `wec-sim run --pto active`), and the plant integrates that period.
//! A law that wants the f_ex forecast (the predictive law) gets the one the daemon would
//! publish: written by the same channel after the first estimate and every
//! `[forecast] every_samples`-th, at the `[forecast]` horizons, by the daemon's forecaster (`Channel::write_forecast_with`),
//! the newest one passed with every estimate as the live controller passes it.
//!
//! Each scenario is run with (the `power` list of `summary.json`):
//!
//! - the scenario's own load (`resistive-40ohm`: the paper's 40 ohm per phase), end stops on;
//! - `passive-best`: constant damping `f = -B v` from the converter's own velocity, the B that
//!   gives the most electrical power with no stroke violation, found by a sweep on the scored
//!   record itself (an oracle: the strongest passive baseline, not one a real controller can
//!   have);
//! - each law of `wec-control` ([`ControllerKind::ALL`]) on the EKF's estimates, with the
//!   shipped tuning (chosen on other seeds: `wec_control::Tuning`).
//!
//! All with the same force limit, stroke limit and end stops (`config/wec.toml` `[converter]`
//! and `[stroke]`). Powers are means over the scored window (after the transient); the limit
//! is the complex-conjugate limit of the scenario's synthesised sea
//! ([`wec_model::power::conjugate_limit_w`]).

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;
use wec_config::{FilterKind, Load, Scenario};
use wec_control::{
    Controller, ControllerKind, Forecast, ForecastSnapshot, LawStatus, Setpoint, Tuning, command,
};
use wec_filters::{ExcitationForecaster, modelled_wec};
use wec_messages::{
    ExcitationForecast, PtoCommand, TRUTH_COMMAND_CLAMPED, TRUTH_END_STOP, TRUTH_PTO_FALLBACK,
    TRUTH_PTO_SATURATED,
};
use wec_model::power::conjugate_limit_w;
use wec_plant::record::sample_count;
use wec_plant::{Plant, WaveField};

use crate::feed;
use crate::run::{EvalError, EvalSettings};

/// The filter whose estimates the laws use.
pub const LOOP_FILTER: FilterKind = FilterKind::Ekf;
/// Where in the period after its sample a command reaches the plant (0.5: 500 us at 1 kHz).
pub const COMMAND_DELAY_FRACTION: f64 = 0.5;
/// The figure's running mean, s.
pub const RUNNING_MEAN_S: f64 = 60.0;
/// Name of the passive baseline found by the sweep.
pub const PASSIVE_BEST: &str = "passive-best";
/// The sweep of `passive-best`: dampings from 40 kN s/m to 1.2 MN s/m, geometric.
pub const PASSIVE_SWEEP: usize = 17;

/// Who drives the PTO in a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Driver {
    /// The scenario's own passive load (no converter).
    Load,
    /// The converter at a constant damping, N s/m.
    Damping(f64),
    /// A law of `wec-control` on the EKF's estimates.
    Law(ControllerKind),
}

/// What one closed-loop run delivered over the scored window.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoopScore {
    /// Samples scored.
    pub samples: u64,
    /// Mean absorbed power, mean(-f_em v), W.
    pub absorbed_w: f64,
    /// Mean electrical power (load power, or the converter's after copper loss), W.
    pub electrical_w: f64,
    /// Scored samples with |z| beyond the stroke limit.
    pub stroke_violations: u64,
    /// Scored samples whose period had a command beyond the force limit (clamped).
    pub force_violations: u64,
    /// Scored samples at which the converter's reference was at the force limit.
    pub saturated: u64,
    /// Scored samples in the fallback damping (no valid command).
    pub fallback: u64,
    /// Largest |z| scored, m.
    pub max_abs_z_m: f64,
    /// (t, running mean of the electrical power over [`RUNNING_MEAN_S`]) once a second, W.
    pub running_mean: Vec<(f64, f64)>,
    /// The law's status at the end (its last design), for a law.
    pub law: Option<LawStatus>,
}

/// Runs the closed loop of `scenario` for the settings' duration with `driver`.
pub fn simulate(
    scenario: &Scenario,
    settings: &EvalSettings,
    driver: Driver,
    tuning: &Tuning,
) -> Result<LoopScore, EvalError> {
    let wec = &settings.wec;
    let builder = Plant::builder(wec, scenario, &settings.hydro);
    let mut plant = match driver {
        Driver::Load => builder.end_stops().build()?,
        _ => builder.active_pto(feed::OFFLINE_WEC_ID).build()?,
    };
    let model = modelled_wec(wec, scenario);
    let mut channel = feed::channel(LOOP_FILTER, &model, &settings.hydro, &settings.estimator)?;
    let mut law: Option<Box<dyn Controller>> = match driver {
        Driver::Law(kind) => {
            Some(kind.build_tuned(wec, &settings.hydro, feed::OFFLINE_WEC_ID, tuning))
        }
        _ => None,
    };
    // The forecast as the daemon publishes it, for a law that wants one.
    let fc_cfg = &settings.estimator.forecast;
    let wants_forecast = fc_cfg.enabled && law.as_ref().is_some_and(|l| l.wants_forecast());
    let fc_every = u64::from(fc_cfg.every_samples.max(1));
    let mut fc_since_last = fc_every - 1;
    let mut fc_message = ExcitationForecast::default();
    // The daemon's forecaster (`[forecast] method`), fed with every estimate as the daemon does.
    let mut forecaster = ExcitationForecaster::new(fc_cfg, plant.sensor_period_s())
        .map_err(|e| EvalError::Settings(e.to_string()))?;
    let mut fc_newest = ForecastSnapshot::default();
    let ts = plant.sensor_period_s();
    let n = sample_count(settings.duration_s, ts);
    let per_second = (1.0 / ts).round().max(1.0) as u64;
    let window = (RUNNING_MEAN_S / ts).round() as usize;
    let mut ring = vec![0.0; window.max(1)];
    let (mut ring_sum, mut ring_len) = (0.0, 0usize);
    let mut score = LoopScore::default();
    let (mut sum_abs, mut sum_el) = (0.0, 0.0);
    let mut seq_cmd = 0u64;
    for k in 0..n {
        let s = plant.step();
        let t = &s.truth;
        let slot = k as usize % ring.len();
        ring_sum += t.power_w
            - if ring_len == ring.len() {
                ring[slot]
            } else {
                0.0
            };
        ring[slot] = t.power_w;
        ring_len = (ring_len + 1).min(ring.len());
        if k % per_second == 0 {
            score.running_mean.push((s.t_s, ring_sum / ring_len as f64));
        }
        if s.t_s >= settings.transient_s {
            score.samples += 1;
            sum_abs += -t.f_em_n * t.v_mps;
            sum_el += t.power_w;
            score.stroke_violations += u64::from(t.flags & TRUTH_END_STOP != 0);
            score.force_violations += u64::from(t.flags & TRUTH_COMMAND_CLAMPED != 0);
            score.saturated += u64::from(t.flags & TRUTH_PTO_SATURATED != 0);
            score.fallback += u64::from(t.flags & TRUTH_PTO_FALLBACK != 0);
            score.max_abs_z_m = score.max_abs_z_m.max(t.z_m.abs());
        }
        let sample = feed::sensor_sample(s.seq, s.t_s, s.sensors.z_m, s.sensors.f_em_n);
        let estimate = feed::step(&mut channel, &sample).ok_or_else(|| EvalError::Dropped {
            scenario: scenario.name.clone(),
            filter: feed::filter_name(LOOP_FILTER),
            seq: s.seq,
        })?;
        if wants_forecast {
            forecaster.observe(
                estimate.seq,
                estimate.f_ex_n,
                estimate.var_f_ex_n2,
                estimate.flags,
            );
            fc_since_last += 1;
            if fc_since_last >= fc_every {
                fc_since_last = 0;
                channel.write_forecast_with(
                    &mut forecaster,
                    &estimate,
                    fc_cfg.horizon_step_s,
                    fc_cfg.horizon_count(),
                    &mut fc_message,
                );
                // A refused forecast (converging filter) leaves none: the law falls back.
                fc_newest.set_from_message(&fc_message);
            }
        }
        let forecast = (!fc_newest.is_empty()).then_some(&fc_newest as &dyn Forecast);
        let setpoint = match (&mut law, driver) {
            (Some(law), _) => law.update(&estimate, forecast),
            (None, Driver::Damping(b)) => Setpoint::damping(b),
            _ => continue,
        };
        seq_cmd += 1;
        let cmd: PtoCommand = command(&estimate, &setpoint, seq_cmd);
        plant.receive_command(&cmd, COMMAND_DELAY_FRACTION);
    }
    score.law = law.as_ref().map(|l| l.status());
    let m = score.samples.max(1) as f64;
    score.absorbed_w = sum_abs / m;
    score.electrical_w = sum_el / m;
    Ok(score)
}

/// One entry of the `power` list of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerRow {
    /// Scenario name.
    pub scenario: String,
    /// `resistive-40ohm` (or the scenario's load), `passive-best`, or a law's name.
    pub controller: String,
    /// Mean absorbed power, W.
    pub absorbed_power_w: f64,
    /// Mean electrical power after the copper loss, W.
    pub electrical_power_w: f64,
    /// Absorbed power as a fraction of the complex-conjugate limit.
    pub fraction_of_limit: f64,
    /// Electrical power as a fraction of the complex-conjugate limit.
    pub electrical_fraction_of_limit: f64,
    /// Electrical power as a multiple of `passive-best`'s.
    pub electrical_vs_passive_best: f64,
    /// Constraint violations: scored samples beyond the stroke limit plus scored samples whose
    /// period had a command beyond the force limit.
    pub violations: u64,
    /// Scored samples beyond the stroke limit (in the end stops).
    pub stroke_violations: u64,
    /// Scored samples with a command beyond the force limit (clamped by the converter).
    pub force_violations: u64,
    /// Fraction of the scored samples at which the converter's force reference was at its limit.
    pub saturated_fraction: f64,
    /// Largest |z|, m.
    pub max_abs_z_m: f64,
    /// The constant damping of `passive-best`, N s/m (`null` otherwise).
    pub damping_n_s_per_m: Option<f64>,
    /// The complex-conjugate limit of the scenario's sea, W.
    pub conjugate_limit_w: f64,
}

/// One scenario's power table and running means.
#[derive(Debug, Clone)]
pub struct PowerRun {
    /// The scenario as run.
    pub scenario: Scenario,
    /// Its complex-conjugate limit, W.
    pub conjugate_limit_w: f64,
    /// The rows, baselines first.
    pub rows: Vec<PowerRow>,
    /// (controller, running mean of the electrical power) for the figure.
    pub traces: Vec<(String, Vec<(f64, f64)>)>,
}

/// The name of the scenario's own load as a baseline: `resistive-40ohm`, `bridge-40ohm`, `open`.
pub fn load_name(load: &Load) -> String {
    match load {
        Load::Linear { resistance_ohm } => format!("resistive-{resistance_ohm}ohm"),
        Load::DiodeBridge { resistance_ohm, .. } => format!("bridge-{resistance_ohm}ohm"),
        Load::Open => "open".into(),
    }
}

/// The complex-conjugate limit of the scenario's synthesised sea, W.
pub fn scenario_limit_w(scenario: &Scenario, settings: &EvalSettings) -> f64 {
    let field = WaveField::jonswap(&scenario.sea);
    conjugate_limit_w(
        &settings.hydro,
        field
            .components()
            .iter()
            .map(|c| (c.amplitude_m, c.omega_rad_s)),
    )
}

/// The dampings of the passive sweep.
pub fn passive_sweep() -> Vec<f64> {
    (0..PASSIVE_SWEEP)
        .map(|i| 4e4 * 30f64.powf(i as f64 / (PASSIVE_SWEEP - 1) as f64))
        .collect()
}

/// Runs `jobs` in parallel on up to `threads` threads, results in order.
fn parallel<T: Send + Sync, R: Send>(
    items: Vec<T>,
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new(items.iter().map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    results.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}

/// The power tables of `scenarios`: per scenario the load, the passive sweep (and its best)
/// and every law, run on up to `jobs` threads.
pub fn run_power(
    scenarios: &[Scenario],
    settings: &EvalSettings,
    jobs: usize,
) -> Result<Vec<PowerRun>, EvalError> {
    settings.validate()?;
    let tuning = Tuning::default();
    let sweep = passive_sweep();
    let mut work: Vec<(usize, Driver)> = Vec::new();
    for (i, _) in scenarios.iter().enumerate() {
        work.push((i, Driver::Load));
        work.extend(sweep.iter().map(|&b| (i, Driver::Damping(b))));
        work.extend(ControllerKind::ALL.iter().map(|&k| (i, Driver::Law(k))));
    }
    let results = parallel(work.clone(), jobs, |(i, d)| {
        tracing::debug!(scenario = %scenarios[*i].name, driver = ?d, "closed loop");
        simulate(&scenarios[*i], settings, *d, &tuning)
    });
    let mut out = Vec::with_capacity(scenarios.len());
    let mut results = work.into_iter().zip(results);
    for scenario in scenarios {
        let limit = scenario_limit_w(scenario, settings);
        let mut rows = Vec::new();
        let mut traces = Vec::new();
        let mut best: Option<(f64, LoopScore)> = None;
        let mut laws = Vec::new();
        for _ in 0..(1 + sweep.len() + ControllerKind::ALL.len()) {
            let ((_, driver), r) = results.next().expect("one result per job");
            let score = r?;
            match driver {
                Driver::Load => {
                    traces.push((load_name(&scenario.load), score.running_mean.clone()));
                    rows.push((load_name(&scenario.load), score, None));
                }
                Driver::Damping(b) => {
                    if score.stroke_violations == 0
                        && best
                            .as_ref()
                            .is_none_or(|(_, s)| score.electrical_w > s.electrical_w)
                    {
                        best = Some((b, score));
                    }
                }
                Driver::Law(k) => laws.push((k.as_str().to_string(), score)),
            }
        }
        let (b, best) = best.ok_or_else(|| {
            EvalError::Settings(format!(
                "scenario `{}`: every damping of the passive sweep violated the stroke limit",
                scenario.name
            ))
        })?;
        traces.push((PASSIVE_BEST.to_string(), best.running_mean.clone()));
        let reference = best.electrical_w;
        rows.push((PASSIVE_BEST.to_string(), best, Some(b)));
        for (name, score) in laws {
            traces.push((name.clone(), score.running_mean.clone()));
            rows.push((name, score, None));
        }
        let rows = rows
            .into_iter()
            .map(|(controller, s, damping)| PowerRow {
                scenario: scenario.name.clone(),
                controller,
                absorbed_power_w: s.absorbed_w,
                electrical_power_w: s.electrical_w,
                fraction_of_limit: s.absorbed_w / limit,
                electrical_fraction_of_limit: s.electrical_w / limit,
                electrical_vs_passive_best: s.electrical_w / reference,
                violations: s.stroke_violations + s.force_violations,
                stroke_violations: s.stroke_violations,
                force_violations: s.force_violations,
                saturated_fraction: s.saturated as f64 / s.samples.max(1) as f64,
                max_abs_z_m: s.max_abs_z_m,
                damping_n_s_per_m: damping,
                conjugate_limit_w: limit,
            })
            .collect();
        out.push(PowerRun {
            scenario: scenario.clone(),
            conjugate_limit_w: limit,
            rows,
            traces,
        });
    }
    Ok(out)
}

/// The table as `wec-eval` prints it and the README shows it.
pub fn text_table(runs: &[PowerRun]) -> String {
    let mut s = String::from(
        "| scenario | controller | absorbed kW | electrical kW | x passive-best | % of limit (abs / el) | violations (stroke / force) | at force limit |\n\
         |----------|------------|------------:|--------------:|---------------:|----------------------:|----------------------------:|---------------:|\n",
    );
    for run in runs {
        for r in &run.rows {
            let name = match r.damping_n_s_per_m {
                Some(b) => format!("{} ({:.0} kN s/m)", r.controller, b / 1e3),
                None => r.controller.clone(),
            };
            s.push_str(&format!(
                "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} / {:.2} | {} ({} / {}) | {:.1} % |\n",
                crate::table::label(&r.scenario),
                name,
                r.absorbed_power_w / 1e3,
                r.electrical_power_w / 1e3,
                r.electrical_vs_passive_best,
                100.0 * r.fraction_of_limit,
                100.0 * r.electrical_fraction_of_limit,
                r.violations,
                r.stroke_violations,
                r.force_violations,
                100.0 * r.saturated_fraction
            ));
        }
    }
    s
}

/// The closed-loop section of `report.md`.
pub fn markdown_section(o: &mut String, runs: &[PowerRun], settings: &EvalSettings) {
    use std::fmt::Write as _;
    let c = &settings.wec.converter;
    let _ = writeln!(o, "## Power of the closed loop\n");
    let _ = writeln!(
        o,
        "The plant with its active converter (force limit {} kN, current-loop lag {} ms, copper loss \
         of the stator resistance), its end stops at +-{} m, the EKF and a control law stepped \
         together, each command reaching the plant {} of a period after its sample. Mean powers \
         over t >= {} s; the limit is the complex-conjugate limit of the scenario's synthesised sea \
         (sum |F(w)|^2 a^2 / (8 B(w)), unconstrained and lossless). `{PASSIVE_BEST}` is the constant \
         damping (from the converter's own velocity) with the most electrical power and no stroke \
         violation, found by sweeping {PASSIVE_SWEEP} dampings on this record itself; the laws use \
         the shipped tuning, chosen on other seeds (buoys 1001 to 1003 of S1 and S3). Violations: \
         scored samples beyond the stroke limit, and samples whose period had a command beyond the \
         force limit.\n",
        c.force_limit_n / 1e3,
        c.current_loop_time_constant_s * 1e3,
        settings.wec.stroke.limit_m,
        COMMAND_DELAY_FRACTION,
        settings.transient_s
    );
    o.push_str(&text_table(runs));
    o.push('\n');
    for run in runs {
        let _ = writeln!(
            o,
            "![{}: electrical power against time]({})\n",
            run.scenario.description,
            crate::power_plot::power_figure_file(run)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_spans_the_passive_optima() {
        let s = passive_sweep();
        assert_eq!(s.len(), PASSIVE_SWEEP);
        assert!((s[0] - 4e4).abs() < 1e-6 && (s[PASSIVE_SWEEP - 1] - 1.2e6).abs() < 1e-3);
        assert_eq!(
            load_name(&Load::Linear {
                resistance_ohm: 40.0
            }),
            "resistive-40ohm"
        );
    }

    /// On a tuning buoy (never a scored record), the predictive law plans on the forecast the
    /// loop feeds it and beats the constant dampings around the passive optimum, within the
    /// limits.
    #[test]
    fn the_predictive_law_beats_passive_damping_on_a_tuning_buoy() {
        let settings = EvalSettings::default()
            .with_duration_s(100.0)
            .with_transient_s(30.0);
        let s1 = Scenario::builtin("s1").unwrap().for_wec(1001);
        let t = Tuning::default();
        let law = simulate(&s1, &settings, Driver::Law(ControllerKind::Predictive), &t).unwrap();
        let status = law.law.unwrap();
        assert!(status.solves > 5_000, "{status:?}");
        assert!(
            law.stroke_violations == 0 && law.force_violations == 0,
            "{law:?}"
        );
        for b in [1.5e5, 2.7e5, 4e5] {
            let passive = simulate(&s1, &settings, Driver::Damping(b), &t).unwrap();
            assert!(
                law.electrical_w > 1.2 * passive.electrical_w,
                "{b}: {} vs {}",
                law.electrical_w,
                passive.electrical_w
            );
        }
    }

    #[test]
    fn a_short_loop_runs_every_driver_and_the_law_leaves_the_fallback() {
        let settings = EvalSettings::default()
            .with_duration_s(60.0)
            .with_transient_s(0.0);
        let s1 = Scenario::builtin("s1").unwrap();
        let t = Tuning::default();
        let load = simulate(&s1, &settings, Driver::Load, &t).unwrap();
        assert!(load.electrical_w > 0.0 && load.fallback == 0, "{load:?}");
        let damp = simulate(&s1, &settings, Driver::Damping(2e5), &t).unwrap();
        assert!(damp.electrical_w > 0.0, "{damp:?}");
        assert!(
            damp.fallback <= 1,
            "the first sample only: {}",
            damp.fallback
        );
        let law = simulate(&s1, &settings, Driver::Law(ControllerKind::Feedforward), &t).unwrap();
        assert!(
            law.electrical_w > 0.0 && law.force_violations == 0,
            "{law:?}"
        );
        assert_eq!(law.running_mean.len(), 60);
        // Deterministic.
        let again = simulate(&s1, &settings, Driver::Law(ControllerKind::Feedforward), &t).unwrap();
        assert_eq!(law, again);
    }
}
