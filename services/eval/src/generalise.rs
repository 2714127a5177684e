//! Scores that generalise: the filters on seeds that tuned nothing, several per scenario
//! (`wec-eval seeds`), and on a plant that differs from the filter's model (`wec-eval
//! mismatch`).
//!
//! **Which seeds did what.** A scenario's seeds are derived per buoy index
//! ([`Scenario::for_wec`]): index 0 is the scenario file's own seeds, on which the paper-era
//! random-walk tuning was swept; the shipped harmonic tuning came from `wec-eval tune` on the
//! records of index [`TUNING_SEED_INDEX`] (no truth used); the tables here score indices
//! [`FIRST_SCORING_SEED_INDEX`] and up, which nothing was tuned on.

use std::fmt::Write as _;

use serde::Serialize;
use wec_config::{FilterKind, Scenario, WecConfig};

use crate::run::{self, EvalError, EvalSettings, FILTERS, ScenarioRun};
use crate::score::Scores;
use crate::table::label;

/// The buoy index whose records tuned the shipped defaults (`wec-sim record --wec-index 1001`).
pub const TUNING_SEED_INDEX: u32 = 1001;
/// The first buoy index the generalisation tables score.
pub const FIRST_SCORING_SEED_INDEX: u32 = 1;

/// Mean, smallest and largest of one score over the seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let n = values.clone().count().max(1) as f64;
        Self {
            mean: values.clone().sum::<f64>() / n,
            min: values.clone().fold(f64::INFINITY, f64::min),
            max: values.fold(f64::NEG_INFINITY, f64::max),
        }
    }

    fn cell(&self) -> String {
        format!("{:.2} [{:.2}, {:.2}]", self.mean, self.min, self.max)
    }
}

/// One scenario and filter over the scoring seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedRow {
    pub scenario: String,
    pub filter: FilterKind,
    /// The buoy indices scored.
    pub seed_indices: Vec<u32>,
    pub nmse_fex: Spread,
    pub nmse_v: Spread,
    pub ied: Spread,
    /// Points of IED per ms of lag of the f_ex estimate ([`crate::score::Scores`]).
    pub ied_per_ms_lag: Spread,
    /// The forecast's NMSE of f_ex 1 s and 2 s ahead.
    pub forecast_1s: Spread,
    pub forecast_2s: Spread,
}

/// The forecast NMSE of filter `f` at `horizon_s` in a run (NaN where that horizon is not
/// configured).
fn forecast_at(run: &ScenarioRun, f: FilterKind, horizon_s: f64) -> f64 {
    run.forecasts
        .iter()
        .find(|x| x.filter == f)
        .and_then(|x| x.at(horizon_s))
        .filter(|h| (h.horizon_s - horizon_s).abs() < 1e-9)
        .map_or(f64::NAN, |h| h.nmse_fex)
}

/// Runs every scenario at buoy indices `first .. first + count` and summarises each filter.
pub fn seeds(
    scenarios: &[Scenario],
    settings: &EvalSettings,
    first: u32,
    count: u32,
    jobs: usize,
) -> Result<(Vec<SeedRow>, Vec<ScenarioRun>), EvalError> {
    let indices: Vec<u32> = (first..first + count).collect();
    let expanded: Vec<Scenario> = scenarios
        .iter()
        .flat_map(|s| indices.iter().map(|&i| s.for_wec(i)))
        .collect();
    let runs = run::run_scenarios(&expanded, settings, jobs)?;
    let mut rows = Vec::new();
    for (si, s) in scenarios.iter().enumerate() {
        let mine = &runs[si * indices.len()..(si + 1) * indices.len()];
        for f in FILTERS {
            let scores: Vec<Scores> = mine
                .iter()
                .filter_map(|r| r.filter(f).map(|x| x.scores))
                .collect();
            rows.push(SeedRow {
                scenario: s.name.clone(),
                filter: f,
                seed_indices: indices.clone(),
                nmse_fex: Spread::of(scores.iter().map(|s| s.nmse_fex)),
                nmse_v: Spread::of(scores.iter().map(|s| s.nmse_v)),
                ied: Spread::of(scores.iter().map(|s| s.ied)),
                ied_per_ms_lag: Spread::of(scores.iter().map(|s| s.ied_per_ms_lag)),
                forecast_1s: Spread::of(mine.iter().map(|r| forecast_at(r, f, 1.0))),
                forecast_2s: Spread::of(mine.iter().map(|r| forecast_at(r, f, 2.0))),
            });
        }
    }
    Ok((rows, runs))
}

/// The seeds table in Markdown: mean [min, max] per cell.
pub fn seeds_table(rows: &[SeedRow]) -> String {
    let mut o = String::from(
        "| scenario | filter | NMSE f_ex | NMSE v | IED | IED per ms of lag | forecast 1 s | forecast 2 s |\n|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            label(&r.scenario),
            r.filter.as_str().to_uppercase(),
            r.nmse_fex.cell(),
            r.nmse_v.cell(),
            r.ied.cell(),
            r.ied_per_ms_lag.cell(),
            r.forecast_1s.cell(),
            r.forecast_2s.cell()
        );
    }
    o
}

/// One way the plant differs from the filter's model.
#[derive(Debug, Clone)]
pub struct Mismatch {
    /// What differs, e.g. "mass +10 %".
    pub name: String,
    /// The plant's device.
    pub plant: WecConfig,
    /// The filter's device, when not the scenario's modelled one.
    pub filter: Option<WecConfig>,
}

/// The mismatch cases of the table: the plant perturbed, the filter nominal.
pub fn mismatches(wec: &WecConfig) -> Vec<Mismatch> {
    let case = |name: &str, edit: &dyn Fn(&mut WecConfig)| {
        let mut plant = wec.clone();
        edit(&mut plant);
        Mismatch {
            name: name.to_string(),
            plant,
            filter: None,
        }
    };
    vec![
        case("none", &|_| {}),
        case("mass +10 %", &|w| w.floater.mass_kg *= 1.1),
        case("mass -10 %", &|w| w.floater.mass_kg *= 0.9),
        case("drag coefficient +50 %", &|w| w.drag.coefficient *= 1.5),
        case("drag coefficient -50 %", &|w| w.drag.coefficient *= 0.5),
        case("friction force +50 %", &|w| {
            w.friction.normal_force_n *= 1.5
        }),
        case("friction force -50 %", &|w| {
            w.friction.normal_force_n *= 0.5
        }),
        case("radiation output +20 %", &|w| {
            w.radiation.c.iter_mut().for_each(|c| *c *= 1.2)
        }),
        case("radiation output -20 %", &|w| {
            w.radiation.c.iter_mut().for_each(|c| *c *= 0.8)
        }),
        case("sensor noise x4", &|w| {
            w.sensors.z_noise_std_m *= 4.0;
            w.sensors.f_em_noise_std_n *= 4.0;
        }),
    ]
}

/// One mismatch in one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MismatchRow {
    pub scenario: String,
    pub mismatch: String,
    pub filter: FilterKind,
    pub seed_index: u32,
    pub nmse_fex: f64,
    pub nmse_v: f64,
    pub ied: f64,
}

/// Runs every mismatch in every scenario at buoy index `seed_index`, plus S2 with the friction
/// the frictionless device lacks in the filter's model, when S2 is among the scenarios.
pub fn mismatch(
    scenarios: &[Scenario],
    settings: &EvalSettings,
    seed_index: u32,
    jobs: usize,
) -> Result<Vec<MismatchRow>, EvalError> {
    let mut cases = mismatches(&settings.wec);
    if scenarios.iter().any(|s| !s.friction) {
        cases.push(Mismatch {
            name: "friction modelled on a frictionless device".into(),
            plant: settings.wec.clone(),
            filter: Some(settings.wec.clone()),
        });
    }
    let fresh: Vec<Scenario> = scenarios.iter().map(|s| s.for_wec(seed_index)).collect();
    let mut rows = Vec::new();
    for case in &cases {
        let mut st = settings.clone();
        st.plant_wec = Some(case.plant.clone());
        st.filter_wec = case.filter.clone();
        let which: Vec<Scenario> = match case.filter {
            // the friction case applies to the frictionless scenarios only
            Some(_) => fresh.iter().filter(|s| !s.friction).cloned().collect(),
            None => fresh.clone(),
        };
        tracing::info!(mismatch = %case.name, "running");
        for run in run::run_scenarios(&which, &st, jobs)? {
            for f in &run.filters {
                rows.push(MismatchRow {
                    scenario: run.scenario.name.clone(),
                    mismatch: case.name.clone(),
                    filter: f.filter,
                    seed_index,
                    nmse_fex: f.scores.nmse_fex,
                    nmse_v: f.scores.nmse_v,
                    ied: f.scores.ied,
                });
            }
        }
    }
    Ok(rows)
}

/// The mismatch table in Markdown, one line per case and scenario, EKF then KF.
pub fn mismatch_table(rows: &[MismatchRow]) -> String {
    let mut o = String::from(
        "| mismatch | scenario | EKF NMSE f_ex | EKF NMSE v | EKF IED | KF NMSE f_ex | KF IED |\n|---|---|---:|---:|---:|---:|---:|\n",
    );
    for e in rows.iter().filter(|r| r.filter == FilterKind::Ekf) {
        let kf = rows.iter().find(|r| {
            r.filter == FilterKind::Kf && r.scenario == e.scenario && r.mismatch == e.mismatch
        });
        let (kn, ki) = kf.map_or(("-".into(), "-".into()), |k| {
            (format!("{:.2}", k.nmse_fex), format!("{:.2}", k.ied))
        });
        let _ = writeln!(
            o,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {kn} | {ki} |",
            e.mismatch,
            label(&e.scenario),
            e.nmse_fex,
            e.nmse_v,
            e.ied
        );
    }
    o
}
