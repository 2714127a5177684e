//! What an evaluation writes into its output directory: `summary.json` (`scores`: one object
//! per scenario and filter; `forecast`: one per scenario, filter and horizon; `power`: one per
//! scenario and controller of the closed loop), `report.md` (the tables, the settings, the
//! method, the target checks) and the figures (`fig_<scenario>.png`, `forecast_<scenario>.png`,
//! `power_<scenario>.png`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use wec_config::estimator::Excitation;
use wec_config::{FilterTuning, Load, Scenario};

use crate::closed_loop::{self, PowerRow, PowerRun};
use crate::feed::filter_name;
use crate::plot::{self, PlotError};
use crate::run::{EvalSettings, FILTERS, ScenarioRun};
use crate::table::{self, label, paper};
use crate::targets::{self, Check};

/// File name of the summary.
pub const SUMMARY_FILE: &str = "summary.json";
/// File name of the report.
pub const REPORT_FILE: &str = "report.md";

/// A report that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file or the directory could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Where the configuration came from, for the report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sources {
    /// The WEC configuration (a path or "built-in config/wec.toml").
    pub wec: String,
    /// The estimator configuration.
    pub estimator: String,
    /// The hydrodynamic table.
    pub hydro: String,
    /// The command line, for reproducing the run.
    pub command: String,
}

impl Default for Sources {
    fn default() -> Self {
        Self {
            wec: "built-in config/wec.toml".into(),
            estimator: "built-in config/estimator.toml".into(),
            hydro: "built-in config/hydro/cylinder_r2.5_t1.5_capytaine.csv".into(),
            command: "wec-eval".into(),
        }
    }
}

/// One object of `summary.json`: one scenario, one filter. Scores in percent; the paper's values
/// are `null` where the paper has none.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    pub scenario: String,
    pub filter: &'static str,
    pub description: String,
    pub nmse_fex: f64,
    pub nmse_v: f64,
    pub ied: f64,
    pub paper_nmse_fex: Option<f64>,
    pub paper_nmse_v: Option<f64>,
    pub paper_ied: Option<f64>,
    pub duration_s: f64,
    pub transient_s: f64,
    pub sensor_period_s: f64,
    pub samples_scored: usize,
    pub sea_seed: u64,
    pub sensor_seed: u64,
    /// First estimate no longer flagged converging, s (`null` if it never cleared).
    pub converged_at_s: Option<f64>,
    /// Samples whose update the NIS gate skipped.
    pub samples_gated: u64,
    /// Samples the input guard rejected.
    pub samples_rejected: u64,
    /// Filter resets.
    pub resets: u64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The estimators' scores, scenario by scenario, EKF then KF.
    pub scores: Vec<SummaryRow>,
    /// The forecast's NMSE per scenario, filter and horizon.
    pub forecast: Vec<crate::forecast::ForecastRow>,
    /// The closed loop's power per scenario and controller (empty when not run).
    pub power: Vec<PowerRow>,
}

/// The rows of `summary.json`'s `scores`, scenario by scenario, EKF then KF.
pub fn summary_rows(runs: &[ScenarioRun], settings: &EvalSettings) -> Vec<SummaryRow> {
    let mut rows = Vec::new();
    for run in runs {
        for f in &run.filters {
            let p = paper(&run.scenario.name, f.filter);
            rows.push(SummaryRow {
                scenario: run.scenario.name.clone(),
                filter: filter_name(f.filter),
                description: run.scenario.description.clone(),
                nmse_fex: f.scores.nmse_fex,
                nmse_v: f.scores.nmse_v,
                ied: f.scores.ied,
                paper_nmse_fex: p.and_then(|p| p.nmse_fex),
                paper_nmse_v: p.and_then(|p| p.nmse_v),
                paper_ied: p.and_then(|p| p.ied),
                duration_s: settings.duration_s,
                transient_s: settings.transient_s,
                sensor_period_s: run.period_s,
                samples_scored: f.scores.samples,
                sea_seed: run.scenario.sea.seed,
                sensor_seed: run.scenario.sensors.seed,
                converged_at_s: f.converged_at_s,
                samples_gated: f.counters.gated,
                samples_rejected: f.counters.rejected,
                resets: f.counters.resets,
            });
        }
    }
    rows
}

/// A scenario's name kept to [A-Za-z0-9_-], for file names.
pub fn file_stem(scenario: &Scenario) -> String {
    scenario
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The file name of a scenario's figure: `fig_<name>.png`, the name kept to [A-Za-z0-9_-].
pub fn figure_file(scenario: &Scenario) -> String {
    format!("fig_{}.png", file_stem(scenario))
}

/// The figure's title.
pub fn figure_title(run: &ScenarioRun) -> String {
    let t = &run.trace.t_s;
    let (t0, t1) = (
        t.first().copied().unwrap_or(0.0),
        t.last().map_or(0.0, |t| t + run.period_s),
    );
    format!(
        "{}: true and estimated f_ex and v, t = {t0:.0}..{t1:.0} s",
        run.scenario.description
    )
}

fn load_text(load: &Load) -> String {
    match load {
        Load::Linear { resistance_ohm } => format!("linear, {resistance_ohm} ohm per phase"),
        Load::DiodeBridge {
            capacitance_f,
            resistance_ohm,
        } => format!(
            "diode bridge, {} mF, {resistance_ohm} ohm",
            capacitance_f * 1e3
        ),
        Load::Open => "open terminals".into(),
    }
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn tuning_rows(out: &mut String, name: &str, t: &FilterTuning) {
    let named = |v: Vec<(&str, f64)>| {
        v.into_iter()
            .map(|(k, x)| format!("{k} = {x:e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let model = match &t.excitation {
        Excitation::RandomWalk(_) => "random walk".to_string(),
        Excitation::Harmonic(h) => format!(
            "harmonic: {} oscillators over {}..{} rad/s ({} spacing), zeta {}",
            h.components,
            h.band_rad_per_s[0],
            h.band_rad_per_s[1],
            h.spacing.as_str(),
            h.damping_ratio
        ),
    };
    let nonlinear = t
        .nonlinear
        .as_ref()
        .map_or("linear model".to_string(), |n| {
            format!(
                "friction {:?} (k = {} s/m), drag on {:?} velocity",
                n.friction, n.friction_sharpness_s_per_m, n.drag_velocity
            )
            .to_lowercase()
        });
    let _ = writeln!(
        out,
        "| {name} | {model} | {nonlinear} | {} | {:e} | {} | {} |",
        named(t.named_q()),
        t.r_z_m2,
        named(t.named_p0()),
        t.converged_std_f_ex_n
    );
}

/// The text of `report.md`.
pub fn markdown(
    runs: &[ScenarioRun],
    settings: &EvalSettings,
    sources: &Sources,
    checks: &[Check],
    power: &[PowerRun],
) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# WEC estimator evaluation: the paper's table, ours beside it\n"
    );
    let _ = writeln!(
        o,
        "Made by `wec-eval` {} with `{}`. Every number below comes from this one run.\n",
        env!("CARGO_PKG_VERSION"),
        sources.command
    );
    results_section(&mut o, runs, settings);
    targets_section(&mut o, runs, settings, checks);
    figures_section(&mut o, runs);
    crate::forecast::markdown_section(&mut o, runs, &settings.estimator.forecast);
    if !power.is_empty() {
        closed_loop::markdown_section(&mut o, power, settings);
    }
    settings_section(&mut o, runs, settings, sources);
    tuning_section(&mut o, settings);
    diagnostics_section(&mut o, runs);
    method_section(&mut o, settings);
    o
}

/// The table of scores, ours beside the paper's.
fn results_section(o: &mut String, runs: &[ScenarioRun], settings: &EvalSettings) {
    let _ = writeln!(o, "## Results\n");
    let _ = writeln!(
        o,
        "Percent; each cell is ours (the paper's, Jama et al., section 4 and docs/model.md section 6; `-` \
         where the paper gives none). NMSE: 100 is a perfect fit. IED: 0 is perfect, positive when the estimates \
         under-state the incident energy. {} s records, scored after {} s.\n",
        settings.duration_s, settings.transient_s
    );
    o.push_str(&table::markdown_table(runs));
    o.push('\n');
}

/// The targets and which pass.
fn targets_section(
    o: &mut String,
    runs: &[ScenarioRun],
    settings: &EvalSettings,
    checks: &[Check],
) {
    let _ = writeln!(o, "## Targets\n");
    let passed = checks.iter().filter(|c| c.pass).count();
    let _ = writeln!(
        o,
        "The targets: the EKF's NMSE of f_ex at least the paper's EKF in S1..S4 and at least 97 \
         in S1 and S2; its NMSE of v at least 99 in S1..S4; its |IED| below the paper's EKF \
         value in S1..S4; the EKF better than the KF in NMSE of f_ex and in |IED| in every \
         scenario with friction.\n"
    );
    if !settings.is_target_setting() {
        let _ = writeln!(
            o,
            "**Note:** the targets are defined for the built-in configuration, 630 s records \
             scored after 30 s; this run differs, so the checks below are indicative only.\n"
        );
    }
    let missing = targets::missing_scenarios(runs);
    if !missing.is_empty() {
        let _ = writeln!(
            o,
            "Not run, so not checked: {} (run `--scenario all`).\n",
            missing.join(", ")
        );
    }
    let _ = writeln!(o, "**{passed} of {} checks pass.**\n", checks.len());
    if !checks.is_empty() {
        let _ = writeln!(
            o,
            "| result | scenario | target | ours |\n|---|---|---|---|"
        );
        for c in checks {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} |",
                if c.pass { "PASS" } else { "**FAIL**" },
                label(&c.scenario),
                cell_text(&c.rule),
                cell_text(&c.detail)
            );
        }
        o.push('\n');
    }
}

/// One figure per scenario.
fn figures_section(o: &mut String, runs: &[ScenarioRun]) {
    let _ = writeln!(o, "## Figures\n");
    for run in runs {
        let _ = writeln!(
            o,
            "![{}]({})\n",
            figure_title(run),
            figure_file(&run.scenario)
        );
    }
}

/// The run's settings and each scenario's sea, load and seeds.
fn settings_section(
    o: &mut String,
    runs: &[ScenarioRun],
    settings: &EvalSettings,
    sources: &Sources,
) {
    let ts = settings.wec.sensors.period_s;
    let _ = writeln!(o, "## Settings\n");
    let (w0, w1) = settings.window_s();
    let _ = writeln!(
        o,
        "- duration {} s per scenario, scored after a transient of {} s (the first {} s of \
         every record are not scored); figures over t = {w0}..{w1} s",
        settings.duration_s, settings.transient_s, settings.transient_s
    );
    let _ = writeln!(
        o,
        "- sensor period Ts = {ts} s ({} Hz); plant: RK4, at least {} steps per sensor period; \
         sensor noise: z {} m std, quantised to {} m; f_em {} N std",
        1.0 / ts,
        settings.wec.plant.substeps,
        settings.wec.sensors.z_noise_std_m,
        settings.wec.sensors.z_quantum_m,
        settings.wec.sensors.f_em_noise_std_n
    );
    let _ = writeln!(o, "- WEC configuration: {}", sources.wec);
    let _ = writeln!(o, "- estimator configuration: {}", sources.estimator);
    let _ = writeln!(o, "- hydrodynamic table: {}\n", sources.hydro);

    let _ = writeln!(
        o,
        "| scenario | Hs (m) | Tp (s) | gamma | components | load | friction | drag | wave seed | sensor seed | mean absorbed power (kW) |\n|---|---:|---:|---:|---:|---|---|---|---:|---:|---:|"
    );
    for run in runs {
        let s = &run.scenario;
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |",
            label(&s.name),
            s.sea.hs_m,
            s.sea.tp_s,
            s.sea.gamma,
            s.sea.components,
            load_text(&s.load),
            yes_no(s.friction),
            yes_no(s.drag),
            s.sea.seed,
            s.sensors.seed,
            run.power.mean_absorbed_power_w() / 1e3
        );
    }
    o.push('\n');
}

/// The filters' tuning and the input rules.
fn tuning_section(o: &mut String, settings: &EvalSettings) {
    let _ = writeln!(
        o,
        "Filter tuning (the keys of config/estimator.toml; Q_k = Ts q):\n\n\
         | filter | excitation model | nonlinear forces | q (units^2/s) | r_z (m^2) | p0 | converged below sqrt(P_f_ex) (N) |\n|---|---|---|---|---|---|---:|"
    );
    tuning_rows(o, "EKF", &settings.estimator.ekf);
    tuning_rows(o, "KF", &settings.estimator.kf);
    let i = &settings.estimator.input;
    let _ = writeln!(
        o,
        "\nInput rules: NIS gate {}, |z| <= {} m, |f_em| <= {} N, gaps up to {} samples bridged.\n",
        i.nis_gate, i.max_abs_z_m, i.max_abs_f_em_n, i.max_gap_samples
    );
}

/// Per scenario and filter: convergence, gated updates, rejected samples, resets.
fn diagnostics_section(o: &mut String, runs: &[ScenarioRun]) {
    let _ = writeln!(
        o,
        "Filter diagnostics:\n\n| scenario | filter | converged at (s) | updates gated by NIS | samples rejected | resets |\n|---|---|---:|---:|---:|---:|"
    );
    for run in runs {
        for f in FILTERS {
            if let Some(r) = run.filter(f) {
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {} | {} | {} |",
                    label(&run.scenario.name),
                    filter_name(f).to_uppercase(),
                    r.converged_at_s
                        .map_or_else(|| "never".into(), |t| format!("{t:.3}")),
                    r.counters.gated,
                    r.counters.rejected,
                    r.counters.resets
                );
            }
        }
    }
    o.push('\n');
}

/// How the numbers were made: the same computation as the daemon's and `wec-eval batch`'s.
fn method_section(o: &mut String, settings: &EvalSettings) {
    let ts = settings.wec.sensors.period_s;
    let _ = writeln!(o, "## How the numbers were made\n");
    let _ = writeln!(
        o,
        "For each scenario one process runs the simulated plant (`wec-plant`'s `Plant`: the \
         seeded JONSWAP sea, the true excitation force from the hydrodynamic table, the heave \
         mechanics with the sharp friction and the relative-velocity drag, the generator with \
         its load, the noisy sensors) for {} s at Ts = {ts} s, and both filters on its samples. \
         Each sample reaches each filter exactly as it reaches the estimator daemon: as a \
         `wec_messages::SensorSample` (seq, sample time round(t * 1e9) ns, z, f_em, both flagged \
         valid, WEC id 0) through the daemon's per-WEC input guard and filter step \
         (`wec_filters::channel::Channel::on_sample`, receipt time = sample time), and the \
         estimate it returns (`f_ex_n`, `v_mps`) is scored against the plant's truth at the same \
         sample. The filters model the scenario's device (`wec_filters::modelled_wec`: S2, \
         without friction, is a device without friction); they never see the plant's v_f or its \
         sharp friction law. The scores use every sample from t = {} s to the end: \
         NMSE = 100 (1 - sum((x - x_hat)^2) / sum((x - mean x)^2)) for f_ex and v, and \
         IED = 100 (E - E_hat) / E with E = Ts sum(f_ex v) from the truth and \
         E_hat = Ts sum(f_ex_hat v_hat) from the estimates (`wec_filters::metrics`). \
         `wec-eval batch` on a `wec-sim record` of the same scenario and seeds gives the same \
         estimates bit for bit (tested), so offline, batch and daemon numbers are one \
         computation.",
        settings.duration_s, settings.transient_s
    );
}

fn cell_text(s: &str) -> String {
    s.replace('|', "\\|")
}

fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// What [`write`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// `summary.json`.
    pub summary: PathBuf,
    /// `report.md`.
    pub report: PathBuf,
    /// One figure per scenario (and one power figure per closed-loop scenario).
    pub figures: Vec<PathBuf>,
}

/// Writes `summary.json`, `report.md` and the figures into `dir` (created if missing).
pub fn write(
    dir: &Path,
    runs: &[ScenarioRun],
    settings: &EvalSettings,
    sources: &Sources,
    checks: &[Check],
    power: &[PowerRun],
) -> Result<Written, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let summary = dir.join(SUMMARY_FILE);
    let all = Summary {
        scores: summary_rows(runs, settings),
        forecast: crate::forecast::summary_rows(runs),
        power: power.iter().flat_map(|p| p.rows.iter().cloned()).collect(),
    };
    let json = serde_json::to_string_pretty(&all)
        .unwrap_or_else(|e| format!("\"cannot serialise the summary: {e}\""));
    write_file(&summary, &(json + "\n"))?;
    let mut figures = Vec::with_capacity(runs.len());
    for run in runs {
        let path = dir.join(figure_file(&run.scenario));
        plot::figure(&path, &figure_title(run), &run.trace)?;
        figures.push(path);
    }
    for run in runs {
        let path = dir.join(crate::forecast::forecast_figure_file(run));
        crate::forecast::forecast_figure(&path, run)?;
        figures.push(path);
    }
    for p in power {
        let path = dir.join(crate::power_plot::power_figure_file(p));
        crate::power_plot::power_figure(&path, p)?;
        figures.push(path);
    }
    let report = dir.join(REPORT_FILE);
    write_file(&report, &markdown(runs, settings, sources, checks, power))?;
    Ok(Written {
        summary,
        report,
        figures,
    })
}
