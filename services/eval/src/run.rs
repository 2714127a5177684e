//! The scenario runner: the plant (`wec-sim`) and both filters in one process.
//!
//! Per plant sample, each filter receives the sample as the daemon would ([`crate::feed`]) and
//! its estimate is scored against the plant's truth after the transient ([`crate::score`]). The
//! filters model the device of the scenario ([`wec_filters::modelled_wec`]: no friction in the
//! frictionless S2), the plant is the full wave-to-wire model. Scenarios run in parallel threads,
//! each one plant and two filters on one thread, so a run's numbers do not depend on the threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use wec_config::{EstimatorConfig, FilterKind, Scenario, WecConfig};

use wec_filters::channel::{Channel, Counters};
use wec_filters::{BuildError, modelled_wec};
use wec_messages::{ESTIMATE_CONVERGING, Estimate};
use wec_model::HydroTable;
use wec_plant::record::{PowerStatistics, sample_count};
use wec_plant::{Plant, PlantError, PlantSample};

use crate::feed;
use crate::forecast::{ForecastRun, ForecastScorer};
use crate::score::{Scorer, Scores};

/// Default simulated duration, s (10 minutes scored after the transient).
pub const DEFAULT_DURATION_S: f64 = 630.0;
/// Default transient skipped before scoring, s.
pub const DEFAULT_TRANSIENT_S: f64 = 30.0;
/// Length of the figures' window, s.
pub const FIGURE_WINDOW_S: f64 = 60.0;
/// Default start of the figures' window, s (the last 60 s of a shorter run).
pub const FIGURE_WINDOW_START_S: f64 = 300.0;
/// The filters every scenario runs, in the table's order.
pub const FILTERS: [FilterKind; 2] = [FilterKind::Ekf, FilterKind::Kf];

/// A run that cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The plant cannot be built from the configuration.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// A filter cannot be built from the configuration.
    #[error("{0}")]
    Build(#[from] BuildError),
    /// A duration, transient or window that cannot be used.
    #[error("{0}")]
    Settings(String),
    /// A channel dropped a sample of the plant's (never expected: the plant's sequence numbers
    /// increase by one).
    #[error("scenario `{scenario}`: the {filter} channel dropped sample {seq}")]
    Dropped {
        scenario: String,
        filter: &'static str,
        seq: u64,
    },
}

impl EvalError {
    /// The exit code: 2 for configuration and usage errors, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            EvalError::Dropped { .. } => 1,
            _ => wec_config::ConfigError::EXIT_CODE,
        }
    }
}

/// Everything a run needs.
#[derive(Debug, Clone)]
pub struct EvalSettings {
    /// The WEC (plant and filters; the sensor period comes from here).
    pub wec: WecConfig,
    /// Tuning and input rules of the filters.
    pub estimator: EstimatorConfig,
    /// The hydrodynamic table of the plant.
    pub hydro: HydroTable,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seconds skipped before scoring.
    pub transient_s: f64,
    /// Start of the figures' 60 s window; default [`FIGURE_WINDOW_START_S`], or the last 60 s
    /// of a shorter run.
    pub window_start_s: Option<f64>,
    /// The device the plant simulates when it is not the one the filters model (the mismatch
    /// table: a heavier buoy, more drag...); `None`: `wec`.
    pub plant_wec: Option<WecConfig>,
    /// The device the filters model when it is not `wec` with the scenario's switched-off forces
    /// removed ([`modelled_wec`]); `None`: that.
    pub filter_wec: Option<WecConfig>,
}

impl Default for EvalSettings {
    /// The built-in configuration, 630 s scored after 30 s.
    fn default() -> Self {
        Self {
            wec: WecConfig::default(),
            estimator: EstimatorConfig::default(),
            hydro: HydroTable::default(),
            duration_s: DEFAULT_DURATION_S,
            transient_s: DEFAULT_TRANSIENT_S,
            window_start_s: None,
            plant_wec: None,
            filter_wec: None,
        }
    }
}

impl EvalSettings {
    /// With another duration.
    pub fn with_duration_s(mut self, duration_s: f64) -> Self {
        self.duration_s = duration_s;
        self
    }

    /// With another transient.
    pub fn with_transient_s(mut self, transient_s: f64) -> Self {
        self.transient_s = transient_s;
        self
    }

    /// Checks the duration, the transient and the window.
    pub fn validate(&self) -> Result<(), EvalError> {
        let ts = self.wec.sensors.period_s;
        if !(self.transient_s.is_finite() && self.transient_s >= 0.0) {
            return Err(EvalError::Settings(format!(
                "--transient {}: must be a finite number of seconds >= 0",
                self.transient_s
            )));
        }
        if !(self.duration_s.is_finite() && self.duration_s >= self.transient_s + 10.0 * ts) {
            return Err(EvalError::Settings(format!(
                "--duration {}: must be a finite number of seconds longer than the transient ({} s) by at least 10 sensor periods",
                self.duration_s, self.transient_s
            )));
        }
        if let Some(w) = self.window_start_s
            && !(w.is_finite() && w >= 0.0 && w < self.duration_s)
        {
            return Err(EvalError::Settings(format!(
                "--window-start {w}: must be a finite number of seconds within 0 ..< the duration ({} s)",
                self.duration_s
            )));
        }
        Ok(())
    }

    /// The figures' window [start, end), s.
    pub fn window_s(&self) -> (f64, f64) {
        let start = self.window_start_s.unwrap_or(
            if self.duration_s >= FIGURE_WINDOW_START_S + FIGURE_WINDOW_S {
                FIGURE_WINDOW_START_S
            } else {
                (self.duration_s - FIGURE_WINDOW_S).max(0.0)
            },
        );
        (start, (start + FIGURE_WINDOW_S).min(self.duration_s))
    }

    /// Whether the settings are those the targets are defined for: the built-in configuration,
    /// 630 s scored after 30 s.
    pub fn is_target_setting(&self) -> bool {
        self.wec == WecConfig::default()
            && self.estimator == EstimatorConfig::default()
            && self.hydro == HydroTable::default()
            && self.duration_s == DEFAULT_DURATION_S
            && self.transient_s == DEFAULT_TRANSIENT_S
            && self.plant_wec.is_none()
            && self.filter_wec.is_none()
    }
}

/// One filter's result in one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterRun {
    /// Which filter.
    pub filter: FilterKind,
    /// Its scores after the transient.
    pub scores: Scores,
    /// What its input guard did.
    pub counters: Counters,
    /// Time of the first estimate no longer flagged converging, s.
    pub converged_at_s: Option<f64>,
}

/// One filter's estimates in the figures' window.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EstimatedTrace {
    /// Which filter.
    pub filter: Option<FilterKind>,
    /// Estimated excitation force, N.
    pub f_ex_n: Vec<f64>,
    /// Estimated heave velocity, m/s.
    pub v_mps: Vec<f64>,
}

/// Truth and estimates over the figures' window.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// True excitation force, N.
    pub f_ex_n: Vec<f64>,
    /// True heave velocity, m/s.
    pub v_mps: Vec<f64>,
    /// The filters' estimates, in [`FILTERS`] order.
    pub estimated: Vec<EstimatedTrace>,
}

/// One scenario's result.
#[derive(Debug, Clone)]
pub struct ScenarioRun {
    /// The scenario as run (seeds included).
    pub scenario: Scenario,
    /// Plant samples.
    pub samples: u64,
    /// Sensor period, s.
    pub period_s: f64,
    /// The filters' results, in [`FILTERS`] order.
    pub filters: Vec<FilterRun>,
    /// The plant's power over the whole record.
    pub power: PowerStatistics,
    /// The filters' forecast scores, in [`FILTERS`] order.
    pub forecasts: Vec<ForecastRun>,
    /// The figures' window.
    pub trace: Trace,
    /// Wall-clock time of the scenario, s.
    pub wall_s: f64,
}

impl ScenarioRun {
    /// The result of one filter.
    pub fn filter(&self, choice: FilterKind) -> Option<&FilterRun> {
        self.filters.iter().find(|f| f.filter == choice)
    }
}

/// Runs the plant of `scenario` for the settings' duration and both filters ([`FILTERS`]) on
/// its samples, handing every sample, the two estimates and the two channels (their filters
/// after the update) to `observe`. Returns the counters
/// of the two channels. The lowest layer: [`run_scenario`] scores through it, tests compare its
/// estimates with the batch tool's.
pub fn simulate(
    scenario: &Scenario,
    settings: &EvalSettings,
    mut observe: impl FnMut(&PlantSample, &[Estimate; 2], &[Channel; 2]),
) -> Result<[Counters; 2], EvalError> {
    let plant_wec = settings.plant_wec.as_ref().unwrap_or(&settings.wec);
    let mut plant = Plant::new(plant_wec, scenario, &settings.hydro)?;
    let model = settings
        .filter_wec
        .clone()
        .unwrap_or_else(|| modelled_wec(&settings.wec, scenario));
    let (h, e) = (&settings.hydro, &settings.estimator);
    let mut channels = [
        feed::channel(FILTERS[0], &model, h, e)?,
        feed::channel(FILTERS[1], &model, h, e)?,
    ];
    let n = sample_count(settings.duration_s, plant.sensor_period_s());
    let mut est = [Estimate::default(); 2];
    for _ in 0..n {
        let p = plant.step();
        let s = feed::sensor_sample(p.seq, p.t_s, p.sensors.z_m, p.sensors.f_em_n);
        for (k, ch) in channels.iter_mut().enumerate() {
            est[k] = feed::step(ch, &s).ok_or_else(|| EvalError::Dropped {
                scenario: scenario.name.clone(),
                filter: feed::filter_name(FILTERS[k]),
                seq: p.seq,
            })?;
        }
        observe(&p, &est, &channels);
    }
    Ok([*channels[0].counters(), *channels[1].counters()])
}

/// Runs and scores one scenario.
pub fn run_scenario(
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<ScenarioRun, EvalError> {
    settings.validate()?;
    let start = Instant::now();
    let ts = settings.wec.sensors.period_s;
    let n = sample_count(settings.duration_s, ts) as usize;
    let scored = n.saturating_sub((settings.transient_s / ts) as usize) + 1;
    let mut scorers = [
        Scorer::new(settings.transient_s, scored),
        Scorer::new(settings.transient_s, scored),
    ];
    let mut converged: [Option<f64>; 2] = [None; 2];
    let mut power = PowerStatistics::default();
    let (w0, w1) = settings.window_s();
    let mut trace = Trace {
        estimated: FILTERS
            .iter()
            .map(|f| EstimatedTrace {
                filter: Some(*f),
                ..EstimatedTrace::default()
            })
            .collect(),
        ..Trace::default()
    };
    let forecasters = FILTERS
        .map(|f| ForecastScorer::new(f, &settings.estimator.forecast, ts, settings.transient_s, n));
    let [f0, f1] = forecasters;
    let mut forecasters = [
        f0.map_err(|e| EvalError::Settings(e.to_string()))?,
        f1.map_err(|e| EvalError::Settings(e.to_string()))?,
    ];
    let counters = simulate(scenario, settings, |p, est, channels| {
        let t = &p.truth;
        power.push(t);
        for ((fc, ch), e) in forecasters.iter_mut().zip(channels).zip(est) {
            fc.push(p.t_s, t.f_ex_n, ch.filter(), e);
        }
        for k in 0..2 {
            scorers[k].push(p.t_s, t.f_ex_n, t.v_mps, est[k].f_ex_n, est[k].v_mps);
            if converged[k].is_none() && est[k].flags & ESTIMATE_CONVERGING == 0 {
                converged[k] = Some(p.t_s);
            }
        }
        if p.t_s >= w0 && p.t_s < w1 {
            trace.t_s.push(p.t_s);
            trace.f_ex_n.push(t.f_ex_n);
            trace.v_mps.push(t.v_mps);
            for (tr, e) in trace.estimated.iter_mut().zip(est) {
                tr.f_ex_n.push(e.f_ex_n);
                tr.v_mps.push(e.v_mps);
            }
        }
    })?;
    let mut filters = Vec::with_capacity(2);
    for k in 0..2 {
        let scores = scorers[k].scores(ts).ok_or_else(|| {
            EvalError::Settings(format!(
                "scenario `{}`: nothing left to score after the transient",
                scenario.name
            ))
        })?;
        filters.push(FilterRun {
            filter: FILTERS[k],
            scores,
            counters: counters[k],
            converged_at_s: converged[k],
        });
    }
    let forecasts = forecasters
        .iter()
        .map(|f| {
            f.scores().ok_or_else(|| {
                EvalError::Settings(format!(
                    "scenario `{}`: no forecast to score after the transient (the record is shorter than the transient plus [forecast] horizon_max_s)",
                    scenario.name
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ScenarioRun {
        scenario: scenario.clone(),
        samples: n as u64,
        period_s: ts,
        filters,
        power,
        forecasts,
        trace,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Runs the scenarios on up to `jobs` threads; the results in the scenarios' order.
pub fn run_scenarios(
    scenarios: &[Scenario],
    settings: &EvalSettings,
    jobs: usize,
) -> Result<Vec<ScenarioRun>, EvalError> {
    settings.validate()?;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<ScenarioRun, EvalError>>>> =
        Mutex::new(scenarios.iter().map(|_| None).collect());
    let jobs = jobs.clamp(1, scenarios.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(scenario) = scenarios.get(i) else {
                        break;
                    };
                    tracing::info!(scenario = %scenario.name, "running");
                    let r = run_scenario(scenario, settings);
                    if let Ok(run) = &r {
                        tracing::info!(scenario = %scenario.name, wall_s = run.wall_s, "done");
                    }
                    let mut all = results.lock().unwrap_or_else(|p| p.into_inner());
                    all[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(EvalError::Settings("a scenario did not run".into()))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_300_to_360_or_the_last_minute() {
        let s = EvalSettings::default();
        assert_eq!(s.window_s(), (300.0, 360.0));
        assert_eq!(s.clone().with_duration_s(120.0).window_s(), (60.0, 120.0));
        assert_eq!(s.clone().with_duration_s(40.0).window_s(), (0.0, 40.0));
        assert!(s.is_target_setting());
        assert!(!s.clone().with_duration_s(120.0).is_target_setting());
    }

    #[test]
    fn settings_are_checked() {
        let s = EvalSettings::default();
        let e = s.clone().with_duration_s(20.0).validate().unwrap_err();
        assert!(e.to_string().starts_with("--duration 20: must be"), "{e}");
        assert_eq!(e.exit_code(), 2);
        assert!(s.clone().with_transient_s(f64::NAN).validate().is_err());
        assert!(
            s.with_duration_s(20.0)
                .with_transient_s(0.0)
                .validate()
                .is_ok()
        );
    }
}
