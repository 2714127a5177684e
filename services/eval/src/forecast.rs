//! Scoring the f_ex forecast (docs/model.md section 9.7): the forecast the daemon publishes,
//! made by the same forecaster (`[forecast] method`) fed by the same estimates at the same
//! instants (every `[forecast] every_samples` estimates, at the horizons of `[forecast]`),
//! against the true f_ex that followed, per horizon: the NMSE of `wec_filters::metrics`,
//! beside the naive forecast (the present estimate held) and the filter's own excitation model
//! run forward (`method = "filter"`). Forecasts made during the transient, or whose target lies
//! beyond the record, are not scored.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;
use wec_config::{FilterKind, ForecastConfig, ForecastMethod};
use wec_filters::{ExcitationForecaster, Filter, ForecasterError, metrics};
use wec_messages::Estimate;

use crate::feed::filter_name;
use crate::plot::{PlotError, SIZE_PX};
use crate::run::ScenarioRun;

/// The horizons of the text tables, s (the figure shows every horizon).
pub const TABLE_HORIZONS_S: [f64; 7] = [0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0];

/// One horizon's score.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HorizonScore {
    /// Horizon, s.
    pub horizon_s: f64,
    /// NMSE of the forecast against the true f_ex `horizon_s` later, percent.
    pub nmse_fex: f64,
    /// NMSE of the naive forecast (the estimate at the forecast's instant, held), percent.
    pub naive_nmse_fex: f64,
    /// NMSE of the filter's own excitation model run forward (`method = "filter"`), percent.
    pub filter_model_nmse_fex: f64,
    /// Forecasts scored.
    pub samples: usize,
}

/// One filter's forecast scores in one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ForecastRun {
    /// Which filter.
    pub filter: FilterKind,
    /// Which forecaster.
    pub method: ForecastMethod,
    /// One per horizon of `[forecast]`, in order.
    pub horizons: Vec<HorizonScore>,
}

impl ForecastRun {
    /// The score at the horizon nearest `horizon_s`.
    pub fn at(&self, horizon_s: f64) -> Option<&HorizonScore> {
        self.horizons.iter().min_by(|a, b| {
            (a.horizon_s - horizon_s)
                .abs()
                .total_cmp(&(b.horizon_s - horizon_s).abs())
        })
    }
}

/// Collects the forecasts of one filter during a run and the true f_ex of every sample.
#[derive(Debug, Clone)]
pub struct ForecastScorer {
    filter: FilterKind,
    step_s: f64,
    every: u64,
    /// Horizon j's distance in samples.
    offsets: Vec<usize>,
    transient_s: f64,
    t0_s: Option<f64>,
    /// The true f_ex of every sample.
    truth: Vec<f64>,
    /// (sample index, forecast per horizon) of every scored forecast, and the filter model's.
    made_at: Vec<usize>,
    made: Vec<f64>,
    made_filter: Vec<f64>,
    scratch_var: Vec<f64>,
    forecaster: ExcitationForecaster,
    count: u64,
}

impl ForecastScorer {
    /// A scorer for `filter`'s forecasts as `config` makes them, at sensor period `ts_s`,
    /// skipping forecasts made in the first `transient_s`; `samples` is the record's length.
    pub fn new(
        filter: FilterKind,
        config: &ForecastConfig,
        ts_s: f64,
        transient_s: f64,
        samples: usize,
    ) -> Result<Self, ForecasterError> {
        let offsets: Vec<usize> = config
            .horizons_s()
            .map(|h| (h / ts_s).round() as usize)
            .collect();
        let every = u64::from(config.every_samples.max(1));
        let forecasts = samples / every as usize + 1;
        Ok(Self {
            filter,
            step_s: config.horizon_step_s,
            every,
            scratch_var: vec![0.0; offsets.len()],
            forecaster: ExcitationForecaster::new(config, ts_s)?,
            made: Vec::with_capacity(forecasts * offsets.len()),
            made_filter: Vec::with_capacity(forecasts * offsets.len()),
            made_at: Vec::with_capacity(forecasts),
            offsets,
            transient_s,
            t0_s: None,
            truth: Vec::with_capacity(samples),
            count: 0,
        })
    }

    /// Adds one sample: its time, the true f_ex, the filter after its update and the estimate
    /// it published (what the forecaster is fed, as in the daemon).
    pub fn push(&mut self, t_s: f64, f_ex_n: f64, filter: &Filter, estimate: &Estimate) {
        self.forecaster.observe(
            estimate.seq,
            estimate.f_ex_n,
            estimate.var_f_ex_n2,
            estimate.flags,
        );
        let t0 = *self.t0_s.get_or_insert(t_s);
        let k = self.truth.len();
        self.truth.push(f_ex_n);
        let due = self.count.is_multiple_of(self.every);
        self.count += 1;
        if !due || t_s - t0 < self.transient_s {
            return;
        }
        let n = self.offsets.len();
        let start = self.made.len();
        self.made.resize(start + n, 0.0);
        self.forecaster.forecast_into(
            filter,
            self.step_s,
            &mut self.made[start..],
            &mut self.scratch_var,
        );
        self.made_filter.resize(start + n, 0.0);
        filter.forecast_into(
            self.step_s,
            &mut self.made_filter[start..],
            &mut self.scratch_var,
        );
        self.made_at.push(k);
    }

    /// The scores per horizon; `None` if no forecast could be scored at some horizon.
    pub fn scores(&self) -> Option<ForecastRun> {
        let n = self.offsets.len();
        let mut horizons = Vec::with_capacity(n);
        let (mut truth, mut forecast, mut naive, mut own) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (j, &d) in self.offsets.iter().enumerate() {
            truth.clear();
            forecast.clear();
            naive.clear();
            own.clear();
            for (i, &k) in self.made_at.iter().enumerate() {
                let Some(&target) = self.truth.get(k + d) else {
                    break;
                };
                truth.push(target);
                forecast.push(self.made[i * n + j]);
                naive.push(self.made_filter[i * n]);
                own.push(self.made_filter[i * n + j]);
            }
            if truth.len() < 2 {
                return None;
            }
            horizons.push(HorizonScore {
                horizon_s: j as f64 * self.step_s,
                nmse_fex: metrics::nmse(&truth, &forecast),
                naive_nmse_fex: metrics::nmse(&truth, &naive),
                filter_model_nmse_fex: metrics::nmse(&truth, &own),
                samples: truth.len(),
            });
        }
        Some(ForecastRun {
            filter: self.filter,
            method: self.forecaster.method(),
            horizons,
        })
    }
}

/// One object of `summary.json`'s `forecast`: one scenario, filter and horizon.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ForecastRow {
    pub scenario: String,
    pub filter: &'static str,
    /// The forecaster (`[forecast] method`).
    pub method: &'static str,
    pub horizon_s: f64,
    pub nmse_fex: f64,
    pub naive_nmse_fex: f64,
    /// The filter's own excitation model run forward (`method = "filter"`).
    pub filter_model_nmse_fex: f64,
    pub samples: usize,
}

/// The rows of `summary.json`'s `forecast`, scenario by scenario, EKF then KF, by horizon.
pub fn summary_rows(runs: &[ScenarioRun]) -> Vec<ForecastRow> {
    let mut rows = Vec::new();
    for run in runs {
        for f in &run.forecasts {
            for h in &f.horizons {
                rows.push(ForecastRow {
                    scenario: run.scenario.name.clone(),
                    filter: filter_name(f.filter),
                    method: f.method.as_str(),
                    horizon_s: h.horizon_s,
                    nmse_fex: h.nmse_fex,
                    naive_nmse_fex: h.naive_nmse_fex,
                    filter_model_nmse_fex: h.filter_model_nmse_fex,
                    samples: h.samples,
                });
            }
        }
    }
    rows
}

/// The forecast skill table (Markdown, also printed by `wec-eval`): per scenario, filter and
/// forecaster, the NMSE at [`TABLE_HORIZONS_S`], the naive forecast's in parentheses and the
/// filter's own model's in brackets.
pub fn text_table(runs: &[ScenarioRun]) -> String {
    let mut o = String::from("| scenario | filter | forecaster |");
    for h in TABLE_HORIZONS_S {
        let _ = write!(o, " {h} s |");
    }
    o.push_str("\n|---|---|---|");
    o.push_str(&"---:|".repeat(TABLE_HORIZONS_S.len()));
    o.push('\n');
    for run in runs {
        for f in &run.forecasts {
            let _ = write!(
                o,
                "| {} | {} | {} |",
                run.scenario.name.to_uppercase(),
                filter_name(f.filter).to_uppercase(),
                f.method.as_str()
            );
            for h in TABLE_HORIZONS_S {
                match f.at(h).filter(|s| (s.horizon_s - h).abs() < 1e-9) {
                    Some(s) => {
                        let _ = write!(
                            o,
                            " {:.1} ({:.1}) [{:.1}] |",
                            s.nmse_fex, s.naive_nmse_fex, s.filter_model_nmse_fex
                        );
                    }
                    None => o.push_str(" - |"),
                }
            }
            o.push('\n');
        }
    }
    o
}

/// The report's section: the table and the figures.
pub fn markdown_section(o: &mut String, runs: &[ScenarioRun], config: &ForecastConfig) {
    let _ = writeln!(o, "## Forecast of f_ex\n");
    let _ = writeln!(
        o,
        "The forecast the daemon publishes (`ExcitationForecast`, `[forecast] method = \"{}\"`), \
         made every {} samples after the transient at the horizons 0 to {} s every {} s, scored \
         against the true f_ex that followed: NMSE in percent, the naive forecast (the estimate \
         held) in parentheses, the filter's own excitation model run forward (`method = \
         \"filter\"`) in brackets.\n",
        config.method.as_str(),
        config.every_samples,
        config.horizon_max_s,
        config.horizon_step_s
    );
    o.push_str(&text_table(runs));
    o.push('\n');
    for run in runs {
        let _ = writeln!(
            o,
            "![{}: forecast skill against horizon]({})\n",
            run.scenario.description,
            forecast_figure_file(run)
        );
    }
}

/// The figure's file name for a scenario: `forecast_<name>.png`.
pub fn forecast_figure_file(run: &ScenarioRun) -> String {
    format!("forecast_{}.png", crate::report::file_stem(&run.scenario))
}

/// Draws the forecast skill against horizon of `run` (each filter, and its naive forecast
/// dashed) to `path`.
pub fn forecast_figure(path: &Path, run: &ScenarioRun) -> Result<(), PlotError> {
    draw(path, run).map_err(|message| PlotError {
        path: path.to_path_buf(),
        message,
    })
}

fn draw(path: &Path, run: &ScenarioRun) -> Result<(), String> {
    wec_figures::init().map_err(|e| e.to_string())?;
    let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let h_max = run
        .forecasts
        .iter()
        .flat_map(|f| f.horizons.last().map(|h| h.horizon_s))
        .fold(1.0f64, f64::max);
    let lo = run
        .forecasts
        .iter()
        .flat_map(|f| f.horizons.iter())
        .flat_map(|h| [h.nmse_fex, h.naive_nmse_fex, h.filter_model_nmse_fex])
        .filter(|y| y.is_finite())
        .fold(0.0f64, f64::min)
        .max(-100.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: forecast of f_ex, NMSE against horizon",
                run.scenario.description
            ),
            (wec_figures::FONT, 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..h_max, lo..100.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("horizon (s)")
        .y_desc("NMSE of f_ex (%)")
        .label_style((wec_figures::FONT, 16))
        .axis_desc_style((wec_figures::FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    for f in &run.forecasts {
        let (name, color) = match f.filter {
            FilterKind::Ekf => ("EKF", RGBColor(214, 39, 40)),
            FilterKind::Kf => ("KF", RGBColor(31, 119, 180)),
        };
        chart
            .draw_series(LineSeries::new(
                f.horizons.iter().map(|h| (h.horizon_s, h.nmse_fex.max(lo))),
                color.stroke_width(3),
            ))
            .map_err(|e| e.to_string())?
            .label(format!("{name} forecast"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
            });
        chart
            .draw_series(DashedLineSeries::new(
                f.horizons
                    .iter()
                    .map(|h| (h.horizon_s, h.naive_nmse_fex.max(lo))),
                8,
                6,
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(format!("{name} estimate held (naive)"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(1))
            });
        chart
            .draw_series(LineSeries::new(
                f.horizons
                    .iter()
                    .map(|h| (h.horizon_s, h.filter_model_nmse_fex.max(lo))),
                color.mix(0.45).stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(format!("{name} filter's own model"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.mix(0.45).stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((wec_figures::FONT, 16))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_config::{EstimatorConfig, WecConfig};
    use wec_filters::StateEstimator;
    use wec_model::HydroTable;

    /// The forecast at horizon 0 is the estimate, so its score equals the naive one there; the
    /// offsets and the truth alignment follow the horizons.
    #[test]
    fn horizon_zero_is_the_estimate_and_targets_align() {
        let est = EstimatorConfig::default();
        let wec = WecConfig::default();
        let filter = Filter::new(
            FilterKind::Ekf,
            &wec,
            &HydroTable::default(),
            est.tuning(FilterKind::Ekf),
            1e-3,
        )
        .unwrap();
        let config = ForecastConfig {
            enabled: true,
            horizon_max_s: 0.004,
            horizon_step_s: 0.002,
            every_samples: 2,
            ..ForecastConfig::default()
        };
        let mut s = ForecastScorer::new(FilterKind::Ekf, &config, 1e-3, 0.0, 20).unwrap();
        assert_eq!(s.offsets, vec![0, 2, 4]);
        for k in 0..20 {
            let e = Estimate {
                seq: k,
                ..Estimate::default()
            };
            s.push(k as f64 * 1e-3, (k as f64).sin() * 1e3, &filter, &e);
        }
        assert_eq!(s.made_at.len(), 10);
        let r = s.scores().unwrap();
        assert_eq!(r.horizons.len(), 3);
        assert_eq!(r.horizons[0].nmse_fex, r.horizons[0].naive_nmse_fex);
        assert_eq!(r.horizons[0].samples, 10);
        // Targets beyond the record are not scored: forecasts at 16 and 18 have no k + 4.
        assert_eq!(r.horizons[2].samples, 8);
        let e = filter.estimate();
        assert_eq!(filter.forecast(0.0).0, e.excitation_force_n);
    }
}
