//! `wec-eval forecast-tune`: the autoregressive forecaster's parameters (`[forecast] ar_*`)
//! chosen on recorded estimates and their truth (`wec-eval batch --out` and `wec-sim record`'s
//! truth.csv), never on a scored record (docs/model.md section 9.7).
//!
//! **Criterion.** The mean, over the records given, of the forecast's NMSE of f_ex at 1, 2
//! and 3 s ahead (the targets' horizons), forecasts made as the daemon makes them (every
//! `[forecast] every_samples` estimates, after the transient). Every combination of the grid
//! (order x sample period x memory) is scored; the best is printed last.

use std::path::PathBuf;

use wec_config::{ForecastConfig, ForecastMethod};
use wec_filters::{ArForecaster, ArParameters, metrics};
use wec_formats::{EstimateRow, TruthRow};

/// The horizons of the criterion, s.
pub const CRITERION_HORIZONS_S: [f64; 3] = [1.0, 2.0, 3.0];
/// The horizons printed, s.
pub const PRINTED_HORIZONS_S: [f64; 4] = [0.5, 1.0, 2.0, 3.0];

/// One record: the estimates of a filter and the truth, row for row.
#[derive(Debug, Clone)]
pub struct TuneRecord {
    pub name: String,
    pub estimates: Vec<EstimateRow>,
    pub truth: Vec<TruthRow>,
}

/// What went wrong reading or pairing the records.
#[derive(Debug, thiserror::Error)]
pub enum ForecastTuneError {
    #[error(transparent)]
    Csv(#[from] wec_formats::CsvError),
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Forecaster(#[from] wec_filters::ForecasterError),
}

impl TuneRecord {
    /// Reads an estimates CSV and its truth CSV (the same rows).
    pub fn read(estimates: &PathBuf, truth: &PathBuf) -> Result<Self, ForecastTuneError> {
        let e = wec_formats::read_estimates_csv(estimates)?;
        let t = wec_formats::read_truth_csv(truth)?;
        if e.len() != t.len() || e.len() < 2 {
            return Err(ForecastTuneError::Input(format!(
                "{} has {} rows, {} has {}: need the same number (>= 2)",
                estimates.display(),
                e.len(),
                truth.display(),
                t.len()
            )));
        }
        Ok(Self {
            name: estimates.display().to_string(),
            estimates: e,
            truth: t,
        })
    }

    /// The sensor period, s (the first step).
    pub fn period_s(&self) -> f64 {
        self.estimates[1].t_s - self.estimates[0].t_s
    }
}

/// The NMSE (percent) of `config`'s forecaster on `record` at each of `horizons_s`, and that of
/// the estimate held; forecasts in the first `transient_s` are not scored. Before the AR model
/// is ready the estimate is held (the filter's own forecast is not available offline).
pub fn score(
    record: &TuneRecord,
    config: &ForecastConfig,
    transient_s: f64,
    horizons_s: &[f64],
) -> Result<Vec<(f64, f64)>, ForecastTuneError> {
    let ts = record.period_s();
    // The period as the recorder wrote it: round to the microsecond.
    let ts = (ts * 1e6).round() / 1e6;
    let mut fc = ArForecaster::new(ArParameters::from_config(config), ts, config.horizon_max_s)?;
    let mut scratch = vec![0.0; fc.scratch_len()];
    let n_h = config.horizon_count();
    let (mut mean, mut var) = (vec![0.0; n_h], vec![0.0; n_h]);
    let cols: Vec<(usize, usize)> = horizons_s
        .iter()
        .map(|h| {
            (
                (h / config.horizon_step_s).round() as usize,
                (h / ts).round() as usize,
            )
        })
        .collect();
    let n = record.estimates.len();
    let mut truth: Vec<Vec<f64>> = vec![Vec::with_capacity(n / 10); horizons_s.len()];
    let mut made: Vec<Vec<f64>> = truth.clone();
    let mut naive: Vec<Vec<f64>> = truth.clone();
    let every = config.every_samples.max(1) as usize;
    let t0 = record.estimates[0].t_s;
    for (k, e) in record.estimates.iter().enumerate() {
        if e.flags & wec_messages::ESTIMATE_FILTER_RESET != 0 {
            fc.reset();
        }
        if e.flags & wec_messages::ESTIMATE_CONVERGING == 0 {
            fc.push(e.seq, e.f_ex_n, e.var_f_ex);
        }
        if !k.is_multiple_of(every) || e.t_s - t0 < transient_s {
            continue;
        }
        if !fc.forecast_into(config.horizon_step_s, &mut mean, &mut var, &mut scratch) {
            mean.fill(e.f_ex_n);
        }
        for (j, &(col, d)) in cols.iter().enumerate() {
            let Some(target) = record.truth.get(k + d) else {
                continue;
            };
            truth[j].push(target.f_ex_n);
            made[j].push(mean[col.min(n_h - 1)]);
            naive[j].push(e.f_ex_n);
        }
    }
    Ok((0..horizons_s.len())
        .map(|j| {
            (
                metrics::nmse(&truth[j], &made[j]),
                metrics::nmse(&truth[j], &naive[j]),
            )
        })
        .collect())
}

/// One grid point's scores: the mean NMSE over the records at [`PRINTED_HORIZONS_S`] and the
/// criterion.
#[derive(Debug, Clone)]
pub struct GridScore {
    pub order: usize,
    pub sample_period_s: f64,
    pub memory_s: f64,
    pub nmse: [f64; 4],
    pub criterion: f64,
}

/// Scores every combination of the grid on every record, in grid order.
pub fn sweep(
    records: &[TuneRecord],
    base: &ForecastConfig,
    orders: &[usize],
    sample_periods_s: &[f64],
    memories_s: &[f64],
    transient_s: f64,
    mut progress: impl FnMut(&GridScore),
) -> Result<Vec<GridScore>, ForecastTuneError> {
    let mut out = Vec::new();
    for &order in orders {
        for &sample_period_s in sample_periods_s {
            for &memory_s in memories_s {
                let config = ForecastConfig {
                    method: ForecastMethod::Autoregressive,
                    ar_order: order,
                    ar_sample_period_s: sample_period_s,
                    ar_memory_s: memory_s,
                    ..base.clone()
                };
                let mut nmse = [0.0; 4];
                for r in records {
                    let s = score(r, &config, transient_s, &PRINTED_HORIZONS_S)?;
                    for (acc, (m, _)) in nmse.iter_mut().zip(s) {
                        *acc += m / records.len() as f64;
                    }
                }
                let criterion = (nmse[1] + nmse[2] + nmse[3]) / 3.0;
                let g = GridScore {
                    order,
                    sample_period_s,
                    memory_s,
                    nmse,
                    criterion,
                };
                progress(&g);
                out.push(g);
            }
        }
    }
    Ok(out)
}
