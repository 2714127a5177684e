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
use wec_eval::{feed, table, targets};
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
}

impl ConfigArgs {
    fn load(&self) -> Result<(WecConfig, EstimatorConfig), ConfigError> {
        Ok((
            WecConfig::load_or_default(self.wec_config.as_deref())?,
            EstimatorConfig::load_or_default(self.estimator_config.as_deref())?,
        ))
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
    /// Hydrodynamic table of the plant (Capytaine CSV); default: the built-in one.
    #[arg(long, value_name = "FILE")]
    hydro: Option<PathBuf>,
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
    let hydro = match &args.hydro {
        Some(p) => HydroTable::load(p)?,
        None => HydroTable::default(),
    };
    let scenarios = scenarios(&args.scenario)?;
    let settings = EvalSettings {
        wec,
        estimator,
        hydro,
        duration_s: args.duration,
        transient_s: args.transient,
        window_start_s: args.window_start,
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
        hydro: show(&args.hydro, "config/hydro/cylinder_r2.5_t1.5_capytaine.csv"),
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
    if let (Some((transient, s)), Some(truth)) = (o.scores, &args.truth) {
        println!(
            "{name} against {} after {transient} s ({} samples): NMSE f_ex {:.2} %, NMSE v {:.2} %, IED {:.2} %",
            truth.display(),
            s.samples,
            s.nmse_fex,
            s.nmse_v,
            s.ied
        );
    }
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
    };
    cli::exit_code(result.map_err(failure))
}
