//! `wec-eval`: the paper's table from the simulated plant and both filters (default command), and
//! `wec-eval batch`: the estimators on a recorded sensors CSV. The logic is in the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use wec_config::{ConfigError, EstimatorConfig, FilterKind, Scenario, WecConfig};
use wec_eval::batch::{self, BatchError, BatchOptions};
use wec_eval::closed_loop;
use wec_eval::report::{self, Sources};
use wec_eval::run::{self, EvalError, EvalSettings};
use wec_eval::{feed, table, targets, tune};
use wec_model::HydroTable;
use wec_plant::PlantError;
use wec_process::cli::{self, Failure};

/// wec-eval: offline evaluation of the WEC estimators (docs/model.md sections 5 and 6).
///
/// Without a subcommand: run the simulated plant and both filters (EKF and KF) over the
/// scenarios, print the paper's table with our numbers beside the paper's and the target checks,
/// and write summary.json, report.md and one figure per scenario into --out. `batch`: run one
/// filter on a recorded sensors CSV.
///
/// Exit code 0 when the run completes (even if targets are missed: they are reported), 2 for
/// configuration, usage and input errors (one line on stderr), 1 for other errors.
#[derive(Debug, Parser)]
#[command(name = "wec-eval", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    evaluate: EvalArgs,
    /// Log format on stderr (level filter: RUST_LOG, default info).
    #[arg(long, global = true, value_enum, default_value_t = wec_process::LogFormat::Text)]
    log_format: wec_process::LogFormat,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The default command (the same as giving no subcommand).
    Evaluate(EvalArgs),
    Batch(BatchArgs),
    Tune(TuneArgs),
    ForecastTune(ForecastTuneArgs),
    Seeds(SeedsArgs),
    Mismatch(MismatchArgs),
}

/// Score both filters on fresh seeds, several per scenario (mean [min, max]): the buoy indices
/// from --first-seed on, which tuned nothing (the shipped tuning came from index 1001's
/// records). Writes seeds.md and seeds.json into --out.
#[derive(Debug, Clone, clap::Args)]
struct SeedsArgs {
    /// Scenarios, as for the default command.
    #[arg(long, value_name = "NAME|FILE|all", default_value = "all")]
    scenario: String,
    /// Seeds per scenario.
    #[arg(long, value_name = "N", default_value_t = 3)]
    seeds: u32,
    /// The first buoy index scored.
    #[arg(long, value_name = "INDEX", default_value_t = wec_eval::generalise::FIRST_SCORING_SEED_INDEX)]
    first_seed: u32,
    #[command(flatten)]
    common: RunArgs,
}

/// Score both filters on a plant that differs from the filter's model: mass +-10 %, drag
/// coefficient +-50 %, friction force +-50 %, radiation output +-20 %, sensor noise x4, and
/// (with S2) friction modelled on the frictionless device. Writes mismatch.md and
/// mismatch.json into --out.
#[derive(Debug, Clone, clap::Args)]
struct MismatchArgs {
    /// Scenarios, as for the default command.
    #[arg(long, value_name = "NAME|FILE|all", default_value = "all")]
    scenario: String,
    /// The buoy index (seeds) scored.
    #[arg(long, value_name = "INDEX", default_value_t = wec_eval::generalise::FIRST_SCORING_SEED_INDEX)]
    seed: u32,
    #[command(flatten)]
    common: RunArgs,
}

/// What the generalisation commands share.
#[derive(Debug, Clone, clap::Args)]
struct RunArgs {
    /// Simulated duration per run, s.
    #[arg(long, value_name = "SECONDS", default_value_t = run::DEFAULT_DURATION_S)]
    duration: f64,
    /// Initial transient not scored, s.
    #[arg(long, value_name = "SECONDS", default_value_t = run::DEFAULT_TRANSIENT_S)]
    transient: f64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "report")]
    out: PathBuf,
    /// Runs in parallel; default: the available cores.
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    #[command(flatten)]
    config: ConfigArgs,
}

impl RunArgs {
    fn settings(&self) -> anyhow::Result<(EvalSettings, usize)> {
        let (wec, estimator) = self.config.load()?;
        let settings = EvalSettings {
            wec,
            estimator,
            hydro: self.config.hydro()?,
            duration_s: self.duration,
            transient_s: self.transient,
            window_start_s: None,
            plant_wec: None,
            filter_wec: None,
        };
        settings.validate()?;
        let jobs = self.jobs.unwrap_or_else(|| {
            std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
        });
        if jobs == 0 {
            return Err(UsageError("--jobs 0: must be at least 1".into()).into());
        }
        std::fs::create_dir_all(&self.out)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", self.out.display()))?;
        Ok((settings, jobs))
    }

    fn write(&self, name: &str, markdown: &str, json: String) -> anyhow::Result<()> {
        for (file, text) in [
            (format!("{name}.md"), markdown.to_string()),
            (format!("{name}.json"), json),
        ] {
            let path = self.out.join(file);
            std::fs::write(&path, text)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        }
        println!(
            "wrote {} and {}",
            self.out.join(format!("{name}.md")).display(),
            self.out.join(format!("{name}.json")).display()
        );
        Ok(())
    }
}

fn describe_tuning(settings: &EvalSettings) -> String {
    let t = |f: &wec_config::FilterTuning| match &f.excitation {
        wec_config::estimator::Excitation::RandomWalk(_) => "random walk".to_string(),
        wec_config::estimator::Excitation::Harmonic(h) => {
            format!("harmonic, {} oscillators", h.components)
        }
    };
    format!(
        "EKF: {}; KF: {}",
        t(&settings.estimator.ekf),
        t(&settings.estimator.kf)
    )
}

fn seeds(args: &SeedsArgs) -> anyhow::Result<()> {
    let (settings, jobs) = args.common.settings()?;
    if args.seeds == 0 {
        return Err(UsageError("--seeds 0: must be at least 1".into()).into());
    }
    let scenarios = scenarios(&args.scenario)?;
    let last = args.first_seed + args.seeds - 1;
    println!(
        "wec-eval seeds: {} scenario(s) x buoy indices {}..={last}, {} s each, scored after {} s ({})",
        scenarios.len(),
        args.first_seed,
        settings.duration_s,
        settings.transient_s,
        describe_tuning(&settings)
    );
    let (rows, _) =
        wec_eval::generalise::seeds(&scenarios, &settings, args.first_seed, args.seeds, jobs)?;
    let table = wec_eval::generalise::seeds_table(&rows);
    println!("\npercent, mean [min, max] over the seeds\n{table}");
    let md = format!(
        "# Fresh seeds\n\n{} s per run scored after {} s; buoy indices {}..={last} of each scenario \
         (seeds derived by `Scenario::for_wec`; the shipped tuning came from index {}'s records, \
         without truth). {}.\n\npercent, mean [min, max] over the seeds\n\n{table}",
        settings.duration_s,
        settings.transient_s,
        args.first_seed,
        wec_eval::generalise::TUNING_SEED_INDEX,
        describe_tuning(&settings)
    );
    let json = serde_json::to_string_pretty(&rows).unwrap_or_default() + "\n";
    args.common.write("seeds", &md, json)
}

fn mismatch(args: &MismatchArgs) -> anyhow::Result<()> {
    let (settings, jobs) = args.common.settings()?;
    let scenarios = scenarios(&args.scenario)?;
    println!(
        "wec-eval mismatch: {} scenario(s) at buoy index {}, {} s each, scored after {} s ({})",
        scenarios.len(),
        args.seed,
        settings.duration_s,
        settings.transient_s,
        describe_tuning(&settings)
    );
    let rows = wec_eval::generalise::mismatch(&scenarios, &settings, args.seed, jobs)?;
    let table = wec_eval::generalise::mismatch_table(&rows);
    println!("\npercent; the plant as named, the filters nominal\n{table}");
    let md = format!(
        "# Model mismatch\n\nThe plant's device as named, the filters' model nominal \
         (config/wec.toml). {} s per run scored after {} s, buoy index {}. {}.\n\n{table}",
        settings.duration_s,
        settings.transient_s,
        args.seed,
        describe_tuning(&settings)
    );
    let json = serde_json::to_string_pretty(&rows).unwrap_or_default() + "\n";
    args.common.write("mismatch", &md, json)
}

/// Configuration files shared by both commands.
#[derive(Debug, Clone, clap::Args)]
struct ConfigArgs {
    /// WEC parameters (floater, friction, radiation, generator, sensors, plant); default: the
    /// built-in config/wec.toml.
    #[arg(long, value_name = "FILE", alias = "config")]
    wec_config: Option<PathBuf>,
    /// Estimator configuration (filter tuning, input rules); default: the built-in
    /// config/estimator.toml.
    #[arg(long, value_name = "FILE")]
    estimator_config: Option<PathBuf>,
    /// Hydrodynamic table of the floater (Capytaine CSV): the plant's, and the harmonic
    /// models' excitation coefficients; default: the built-in one.
    #[arg(long, value_name = "FILE")]
    hydro: Option<PathBuf>,
}

impl ConfigArgs {
    fn load(&self) -> Result<(WecConfig, EstimatorConfig), ConfigError> {
        Ok((
            WecConfig::load_or_default(self.wec_config.as_deref())?,
            EstimatorConfig::load_or_default(self.estimator_config.as_deref())?,
        ))
    }

    fn hydro(&self) -> Result<HydroTable, ConfigError> {
        match &self.hydro {
            Some(p) => HydroTable::load(p),
            None => Ok(HydroTable::default()),
        }
    }
}

/// Run the plant and both filters over the scenarios and report.
#[derive(Debug, Clone, clap::Args)]
struct EvalArgs {
    /// Scenarios: `all` (S1..S4, the paper's), a built-in name (s0..s4), a scenario TOML file,
    /// or a comma-separated list of these.
    #[arg(long, value_name = "NAME|FILE|all", default_value = "all")]
    scenario: String,
    /// Simulated duration per scenario, s.
    #[arg(long, value_name = "SECONDS", default_value_t = run::DEFAULT_DURATION_S)]
    duration: f64,
    /// Initial transient not scored, s.
    #[arg(long, value_name = "SECONDS", default_value_t = run::DEFAULT_TRANSIENT_S)]
    transient: f64,
    /// Start of the figures' 60 s window, s; default 300, or the last 60 s of a shorter run.
    #[arg(long, value_name = "SECONDS")]
    window_start: Option<f64>,
    /// Output directory for summary.json, report.md and the figures (created if missing).
    #[arg(long, value_name = "DIR", default_value = "report")]
    out: PathBuf,
    /// Scenarios run in parallel; default: the available cores.
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Skip the closed loop's power table (the plant with its active converter, the EKF and
    /// each control law; about 20 closed-loop runs per scenario).
    #[arg(long)]
    no_power: bool,
    #[command(flatten)]
    config: ConfigArgs,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum FilterArg {
    Ekf,
    Kf,
}

impl From<FilterArg> for FilterKind {
    fn from(f: FilterArg) -> Self {
        match f {
            FilterArg::Ekf => FilterKind::Ekf,
            FilterArg::Kf => FilterKind::Kf,
        }
    }
}

/// Run one filter on a recorded sensors CSV and write its estimates.
///
/// The sensors file has the header `t_s,z_m,f_em_n` (optionally a 4th column `seq`; without it
/// the row index is the seq). The sensor period is the median step of `t_s` (100 us ..= 10 ms);
/// the time must increase uniformly (with `seq`, gaps of missing samples are allowed). Writes
/// `t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq`, one row per input row. With --truth,
/// also prints the NMSE of f_ex and v and the IED.
#[derive(Debug, Clone, clap::Args)]
struct BatchArgs {
    /// The sensors CSV (e.g. `wec-sim record`'s sensors.csv).
    #[arg(long, value_name = "FILE")]
    sensors: PathBuf,
    /// Which filter.
    #[arg(long, value_enum, default_value_t = FilterArg::Ekf)]
    filter: FilterArg,
    /// The estimates CSV to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// A truth CSV with the columns t_s, f_ex_n and v_mps (by header name), one row per sensors
    /// row: score the estimates against it.
    #[arg(long, value_name = "FILE")]
    truth: Option<PathBuf>,
    /// Initial transient not scored, s; default 30, or 0 for a record shorter than 60 s.
    #[arg(long, value_name = "SECONDS")]
    transient: Option<f64>,
    /// Model the device as in this scenario (a built-in name or a file): the filter drops the
    /// forces the scenario switches off (S2: no friction), as `wec-eval` does. Default: the
    /// device of --wec-config as it is.
    #[arg(long, value_name = "NAME|FILE")]
    scenario: Option<String>,
    #[command(flatten)]
    config: ConfigArgs,
}

/// Choose the autoregressive forecaster's parameters (`[forecast] ar_order`,
/// `ar_sample_period_s`, `ar_memory_s`) on recorded estimates and their truth: every
/// combination of the grid, scored by the mean NMSE of f_ex at 1, 2 and 3 s over the records.
/// Use records never scored (`wec-sim record --wec-index 1001 ...`, then `wec-eval batch`).
#[derive(Debug, Clone, clap::Args)]
struct ForecastTuneArgs {
    /// An estimates CSV (`wec-eval batch --out`); repeat, one per --truth.
    #[arg(long, value_name = "FILE", required = true)]
    estimates: Vec<PathBuf>,
    /// The truth CSV of the same record (`wec-sim record`'s truth.csv), in --estimates order.
    #[arg(long, value_name = "FILE", required = true)]
    truth: Vec<PathBuf>,
    /// AR orders tried.
    #[arg(long, value_delimiter = ',', default_values_t = [8usize, 12, 16, 24, 32])]
    orders: Vec<usize>,
    /// AR sample periods tried, s.
    #[arg(long, value_delimiter = ',', default_values_t = [0.05, 0.1, 0.2, 0.25])]
    sample_periods: Vec<f64>,
    /// Forgetting time constants tried, s.
    #[arg(long, value_delimiter = ',', default_values_t = [60.0, 120.0, 300.0, 600.0])]
    memories: Vec<f64>,
    /// Seconds of each record not scored, s.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    transient: f64,
    /// The estimator configuration whose [forecast] horizons and decimation are used.
    #[arg(long, value_name = "FILE")]
    estimator_config: Option<PathBuf>,
}

fn forecast_tune(args: &ForecastTuneArgs) -> anyhow::Result<()> {
    use wec_eval::forecast_tune::{self as ft, TuneRecord};
    if args.estimates.len() != args.truth.len() {
        return Err(UsageError(format!(
            "{} --estimates but {} --truth: give one truth per estimates file",
            args.estimates.len(),
            args.truth.len()
        ))
        .into());
    }
    let base = EstimatorConfig::load_or_default(args.estimator_config.as_deref())?.forecast;
    let records = args
        .estimates
        .iter()
        .zip(&args.truth)
        .map(|(e, t)| TuneRecord::read(e, t))
        .collect::<Result<Vec<_>, _>>()?;
    println!(
        "forecast-tune: {} record(s); NMSE of f_ex (percent, mean over the records) at 0.5 / 1 / 2 / 3 s; criterion: mean of 1, 2, 3 s",
        records.len()
    );
    for r in &records {
        let naive = ft::score(
            r,
            &wec_config::ForecastConfig {
                method: wec_config::ForecastMethod::Autoregressive,
                ..base.clone()
            },
            args.transient,
            &ft::PRINTED_HORIZONS_S,
        )?;
        println!(
            "  {}: estimate held {:.1} / {:.1} / {:.1} / {:.1}",
            r.name, naive[0].1, naive[1].1, naive[2].1, naive[3].1
        );
    }
    println!("order  dt_s  memory_s |  0.5 s   1 s   2 s   3 s | criterion");
    let grid = ft::sweep(
        &records,
        &base,
        &args.orders,
        &args.sample_periods,
        &args.memories,
        args.transient,
        |g| {
            println!(
                "{:5} {:5} {:9} | {:6.1} {:5.1} {:5.1} {:5.1} | {:6.2}",
                g.order,
                g.sample_period_s,
                g.memory_s,
                g.nmse[0],
                g.nmse[1],
                g.nmse[2],
                g.nmse[3],
                g.criterion
            )
        },
    )?;
    if let Some(best) = grid
        .iter()
        .filter(|g| g.criterion.is_finite())
        .max_by(|a, b| a.criterion.total_cmp(&b.criterion))
    {
        println!(
            "best: ar_order = {}, ar_sample_period_s = {}, ar_memory_s = {} (criterion {:.2}: {:.1} / {:.1} / {:.1} / {:.1})",
            best.order,
            best.sample_period_s,
            best.memory_s,
            best.criterion,
            best.nmse[0],
            best.nmse[1],
            best.nmse[2],
            best.nmse[3]
        );
    }
    Ok(())
}

/// Tune the filters' noise (and the harmonic model's size, band and spacing) from sensor records alone,
/// by maximum likelihood of the innovations (no truth needed), and write a complete
/// estimator.toml that `wec-estimator --estimator-config` and `wec-eval --estimator-config` take
/// as it is. Prints each improvement as it is found and the criterion's value.
#[derive(Debug, Clone, clap::Args)]
struct TuneArgs {
    /// A sensors CSV (`wec-sim record`'s sensors.csv, or a bridge's record); repeat for
    /// several records: the criterion is their mean.
    #[arg(long, value_name = "FILE", required = true)]
    sensors: Vec<PathBuf>,
    /// The estimator.toml to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// The filters to tune (the others keep the starting configuration's tuning).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [FilterArg::Ekf, FilterArg::Kf])]
    filter: Vec<FilterArg>,
    /// The excitation model to tune: the starting configuration's, or one of these (starting
    /// from the shipped configuration of that model).
    #[arg(long, value_enum)]
    model: Option<ModelArg>,
    /// Only the noise intensities: keep the harmonic model's oscillator count, band and spacing.
    #[arg(long)]
    noise_only: bool,
    /// Seconds of each record the criterion skips (the filter's start), s.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    transient: f64,
    /// Model the device as in this scenario (the filter drops the forces it switches off).
    #[arg(long, value_name = "NAME|FILE")]
    scenario: Option<String>,
    #[command(flatten)]
    config: ConfigArgs,
}

/// An excitation model on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ModelArg {
    Harmonic,
    RandomWalk,
}

/// A flag value that parses but cannot be used (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct UsageError(String);

fn scenarios(spec: &str) -> anyhow::Result<Vec<Scenario>> {
    let mut out = Vec::new();
    for item in spec.split(',').map(str::trim) {
        if item.is_empty() {
            return Err(UsageError(format!("--scenario `{spec}`: an empty name")).into());
        }
        if item == "all" {
            for name in targets::TARGET_SCENARIOS {
                out.push(Scenario::resolve(name)?);
            }
        } else {
            out.push(Scenario::resolve(item)?);
        }
    }
    Ok(out)
}

fn evaluate(args: &EvalArgs) -> anyhow::Result<()> {
    let (wec, estimator) = args.config.load()?;
    let hydro = args.config.hydro()?;
    let scenarios = scenarios(&args.scenario)?;
    let settings = EvalSettings {
        wec,
        estimator,
        hydro,
        duration_s: args.duration,
        transient_s: args.transient,
        window_start_s: args.window_start,
        plant_wec: None,
        filter_wec: None,
    };
    settings.validate()?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    if jobs == 0 {
        return Err(UsageError("--jobs 0: must be at least 1".into()).into());
    }
    let ts = settings.wec.sensors.period_s;
    println!(
        "wec-eval: {} scenario(s), {} s each at Ts = {ts} s, scored after {} s, EKF and KF",
        scenarios.len(),
        settings.duration_s,
        settings.transient_s
    );
    let runs = run::run_scenarios(&scenarios, &settings, jobs)?;
    let checks = targets::checks(&runs);
    println!();
    print!("{}", table::text_table(&runs));
    println!();
    let f = &settings.estimator.forecast;
    println!(
        "forecast of f_ex ([forecast] method = \"{}\"): NMSE (percent) against the horizon, the estimate held (naive) in parentheses, the filter's own model (method = \"filter\") in brackets; every {} samples after the transient",
        f.method.as_str(),
        f.every_samples
    );
    print!("{}", wec_eval::forecast::text_table(&runs));
    println!();
    if !settings.is_target_setting() {
        println!(
            "note: the targets are defined for the built-in configuration, 630 s scored after 30 s; these checks are indicative"
        );
    }
    print!("{}", targets::text(&checks));
    let missing = targets::missing_scenarios(&runs);
    if !missing.is_empty() {
        println!("not run, so not checked: {}", missing.join(", "));
    }
    println!(
        "targets: {} of {} checks pass",
        checks.iter().filter(|c| c.pass).count(),
        checks.len()
    );
    let show = |p: &Option<PathBuf>, builtin: &str| {
        p.as_ref().map_or_else(
            || format!("built-in {builtin}"),
            |p| p.display().to_string(),
        )
    };
    let sources = Sources {
        wec: show(&args.config.wec_config, "config/wec.toml"),
        estimator: show(&args.config.estimator_config, "config/estimator.toml"),
        hydro: show(
            &args.config.hydro,
            "config/hydro/cylinder_r2.5_t1.5_capytaine.csv",
        ),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let power = if args.no_power {
        Vec::new()
    } else {
        println!();
        println!(
            "closed loop: plant with its active converter, EKF and control laws, {} scenario(s)",
            scenarios.len()
        );
        let power = closed_loop::run_power(&scenarios, &settings, jobs)?;
        print!("{}", closed_loop::text_table(&power));
        power
    };
    let written = report::write(&args.out, &runs, &settings, &sources, &checks, &power)?;
    println!(
        "wrote {}, {} and {} figure(s): {}",
        written.summary.display(),
        written.report.display(),
        written.figures.len(),
        written
            .figures
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn batch(args: &BatchArgs) -> anyhow::Result<()> {
    let (mut wec, estimator) = args.config.load()?;
    if let Some(s) = &args.scenario {
        wec = wec_filters::modelled_wec(&wec, &Scenario::resolve(s)?);
    }
    let filter = FilterKind::from(args.filter);
    let opts = BatchOptions {
        sensors: args.sensors.clone(),
        out: args.out.clone(),
        filter,
        truth: args.truth.clone(),
        transient_s: args.transient,
        wec,
        hydro: args.config.hydro()?,
        estimator,
    };
    let o = batch::run(&opts)?;
    let name = feed::filter_name(filter).to_uppercase();
    let c = &o.counters;
    println!(
        "{}: {} rows, Ts = {} s ({} Hz, the median step of t_s), {} s; {} {name} estimates written to {}",
        args.sensors.display(),
        o.rows,
        o.period_s,
        1.0 / o.period_s,
        o.duration_s,
        o.estimates,
        args.out.display()
    );
    if c.dropped > 0 {
        println!(
            "{name}: {} duplicate or late rows dropped (a sequence number at or below an earlier one), as the daemon drops them",
            c.dropped
        );
    }
    println!(
        "{name}: converged at {}; updates gated by NIS: {}, samples rejected: {}, missing samples predicted through: {}, resets: {}",
        o.converged_at_s
            .map_or_else(|| "never".into(), |t| format!("t = {t} s")),
        c.gated,
        c.rejected,
        c.gap_filled,
        c.resets
    );
    if opts_adapts_noise(&opts.estimator, filter) {
        println!(
            "{name}: sensor-noise scale at the end {:.3} (R and q_v times it; 1 is the configured noise)",
            o.noise_scale
        );
    }
    if let Some((scale, var)) = o.friction_scale {
        println!(
            "{name}: friction scale at the end {scale:.3} (std {:.3}; 1 is the device's law)",
            var.max(0.0).sqrt()
        );
    }
    if let (Some((transient, s)), Some(truth)) = (o.scores, &args.truth) {
        println!(
            "{name} against {} after {transient} s ({} samples): NMSE f_ex {:.2} %, NMSE v {:.2} %, IED {:.2} % \
             ({:.2} points per ms of lag of f_ex, docs/model.md section 6.1)",
            truth.display(),
            s.samples,
            s.nmse_fex,
            s.nmse_v,
            s.ied,
            s.ied_per_ms_lag
        );
    }
    Ok(())
}

/// Whether `filter`'s tuning in `cfg` matches its noise to the innovations.
fn opts_adapts_noise(cfg: &wec_config::EstimatorConfig, filter: FilterKind) -> bool {
    cfg.tuning(filter).noise_adaptation.is_some()
}

fn tune(args: &TuneArgs) -> anyhow::Result<()> {
    let (mut wec, mut base) = args.config.load()?;
    if let Some(s) = &args.scenario {
        wec = wec_filters::modelled_wec(&wec, &Scenario::resolve(s)?);
    }
    match (args.model, base.ekf.excitation_name()) {
        (Some(ModelArg::Harmonic), "random-walk") => {
            let d = EstimatorConfig::default();
            (base.ekf, base.kf) = (d.ekf, d.kf);
        }
        (Some(ModelArg::RandomWalk), "harmonic") => {
            let d = EstimatorConfig::random_walk();
            (base.ekf, base.kf) = (d.ekf, d.kf);
        }
        _ => {}
    }
    let mut filters: Vec<FilterKind> = args.filter.iter().map(|f| FilterKind::from(*f)).collect();
    filters.dedup();
    let opts = tune::TuneOptions {
        sensors: args.sensors.clone(),
        filters,
        base,
        wec,
        hydro: args.config.hydro()?,
        transient_s: args.transient,
        search_structure: !args.noise_only,
    };
    eprintln!(
        "wec-eval tune: {} record(s), criterion: mean innovation log-likelihood per sample after {} s",
        opts.sensors.len(),
        opts.transient_s
    );
    let tuned = tune::tune(&opts)?;
    let cfg = tune::tuned_config(&opts.base, &tuned);
    cfg.validate(&wec_config::Origin::Builtin("the tuned configuration"))?;
    let text = tune::config_text(&cfg, &tuned, &opts.sensors);
    std::fs::write(&args.out, &text)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", args.out.display()))?;
    for t in &tuned {
        println!(
            "{}: {} model, log-likelihood {:.6} per sample (start {:.6}, {} evaluations)",
            t.filter.as_str(),
            t.tuning.excitation_name(),
            t.log_likelihood,
            t.start_log_likelihood,
            t.evaluations
        );
        for (k, v) in t.tuning.named_q() {
            println!("  {k} = {v:e}");
        }
        println!("  r_z_m2 = {:e}", t.tuning.r_z_m2);
        if let wec_config::estimator::Excitation::Harmonic(h) = &t.tuning.excitation {
            println!(
                "  components = {}, band_rad_per_s = {:?}, spacing = \"{}\"",
                h.components,
                h.band_rad_per_s,
                h.spacing.as_str()
            );
        }
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The project's exit-code convention (`wec_process::cli`): configuration, usage and input
/// errors (a bad file, scenario or flag value, a CSV row that breaks a rule) exit 2 with one
/// line; anything else 1.
fn failure(e: anyhow::Error) -> Failure {
    let usage = e.chain().any(|c| {
        c.is::<ConfigError>()
            || c.is::<PlantError>()
            || c.is::<UsageError>()
            || c.downcast_ref::<EvalError>()
                .is_some_and(|e| e.exit_code() == 2)
            || c.downcast_ref::<BatchError>()
                .is_some_and(|e| e.exit_code() == 2)
            || c.downcast_ref::<tune::TuneError>()
                .is_some_and(|e| match e {
                    tune::TuneError::Batch(b) => b.exit_code() == 2,
                    _ => true,
                })
    });
    if usage {
        Failure::Usage(e)
    } else {
        Failure::Runtime(e)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    wec_process::init_logging(cli.log_format == wec_process::LogFormat::Json);
    cli::warn_renamed_flags(&[("--config", "--wec-config")]);
    let result = match &cli.command {
        None => evaluate(&cli.evaluate),
        Some(Command::Evaluate(args)) => evaluate(args),
        Some(Command::Batch(args)) => batch(args),
        Some(Command::Tune(args)) => tune(args),
        Some(Command::ForecastTune(args)) => forecast_tune(args),
        Some(Command::Seeds(args)) => seeds(args),
        Some(Command::Mismatch(args)) => mismatch(args),
    };
    cli::exit_code(result.map_err(failure))
}
