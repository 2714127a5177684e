//! The command line of `wec-top` and what it selects: which WECs and filters to watch.

use std::collections::BTreeSet;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use wec_messages::FilterKind;
use wec_process::CommonArgs;
use wec_process::cli;

/// wec-top: a live terminal view of a WEC estimation deployment.
///
/// One row per WEC and filter from the estimators' 1 Hz status heartbeats (input rate, samples
/// received, rejected, gated, gap-filled, filter resets, stale input, processing time p50/p99,
/// age of the last heartbeat and of the last sample); a row is marked `!` and shown in red when
/// something is wrong: stale input, no heartbeat for more than 3 s, resets or rejections rising
/// since the previous heartbeat, real-time setup degraded, estimator shutting down. Below it, a
/// scrolling chart of the selected WEC's f_ex and v estimates, with the plant's truth when the
/// deployment publishes one (simulation).
///
/// WECs are discovered: wec-top lists the deployment's iceoryx2 services once a second and
/// subscribes to the status topic of every WEC and filter it finds that --wec-ids and --filter
/// admit, so it can start before the estimator and shows what appears. It subscribes to the
/// estimates (and truth) of the selected WEC only: every subscriber costs the real-time
/// publisher a delivery per sample.
///
/// Keys: Up/Down or k/j select a WEC, Home/End the first/last, q, Esc or Ctrl-C quit.
///
/// --snapshot subscribes for --for-s seconds, then prints one frame as plain text to stdout and
/// exits (no raw mode; for scripts and for logs). Rows with a problem start with `!`, the
/// selected WEC's rows with `>`.
///
/// Logs: while the view owns the terminal, logs go to --log-file or nowhere (stderr is the
/// terminal); with --snapshot they go to stderr unless --log-file is given. Exit codes: 0 done,
/// 1 failed while running, 2 bad arguments.
#[derive(Debug, Parser)]
#[command(name = "wec-top", version, verbatim_doc_comment)]
pub struct Args {
    /// Deployment prefix and log format.
    #[command(flatten)]
    pub common: CommonArgs,

    /// WEC ids to watch: a list (`0,1,5`) or a count (`..N` = ids 0 to N-1).
    #[arg(long = "wec-ids", alias = "wecs", default_value = "..16", value_name = "..N|0,1,5", value_parser = parse_wec_set)]
    pub wecs: WecSet,

    /// Filters to watch.
    #[arg(long, value_enum, default_value_t = FilterArg::Both)]
    pub filter: FilterArg,

    /// Refresh period of the view in milliseconds (20 to 10000).
    #[arg(long, default_value_t = 250, value_name = "MS",
          value_parser = clap::value_parser!(u64).range(20..=10_000))]
    pub refresh_ms: u64,

    /// Length of the chart's time window in seconds (1 to 300).
    #[arg(long, default_value = "20", value_name = "S", value_parser = parse_window)]
    pub window_s: Duration,

    /// Print one frame as plain text to stdout after --for-s seconds, then exit (no TUI).
    #[arg(long, visible_alias = "once")]
    pub snapshot: bool,

    /// With --snapshot: how long to subscribe before printing the frame.
    #[arg(long, default_value = "3", value_name = "S", value_parser = cli::positive_seconds)]
    pub for_s: Duration,

    /// With --snapshot: width of the printed frame in columns.
    #[arg(long, default_value_t = 120, value_name = "COLS",
          value_parser = clap::value_parser!(u16).range(60..=1000))]
    pub width: u16,

    /// With --snapshot: height of the printed frame in lines (default: the table's rows plus
    /// a chart of 24 lines).
    #[arg(long, value_name = "LINES", value_parser = clap::value_parser!(u16).range(10..=1000))]
    pub height: Option<u16>,

    /// Write logs to this file (appended). Default: none while the view owns the terminal,
    /// stderr with --snapshot.
    #[arg(long, value_name = "FILE")]
    pub log_file: Option<PathBuf>,
}

/// `--filter`: one filter kind or both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FilterArg {
    /// The extended Kalman filter only.
    Ekf,
    /// The linear Kalman filter only.
    Kf,
    /// Both.
    Both,
}

impl FilterArg {
    /// The filter kinds selected.
    pub fn kinds(self) -> Vec<FilterKind> {
        match self {
            FilterArg::Ekf => vec![FilterKind::Ekf],
            FilterArg::Kf => vec![FilterKind::Kf],
            FilterArg::Both => FilterKind::ALL.to_vec(),
        }
    }
}

/// The WEC ids to watch: `..N` (ids 0 to N-1) or an explicit list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WecSet {
    /// Ids `0..n`.
    Count(u32),
    /// These ids.
    List(BTreeSet<u32>),
}

impl WecSet {
    /// Whether `id` is watched.
    pub fn contains(&self, id: u32) -> bool {
        match self {
            WecSet::Count(n) => id < *n,
            WecSet::List(ids) => ids.contains(&id),
        }
    }

    /// The watched ids, ascending.
    pub fn ids(&self) -> Vec<u32> {
        match self {
            WecSet::Count(n) => (0..*n).collect(),
            WecSet::List(ids) => ids.iter().copied().collect(),
        }
    }
}

impl fmt::Display for WecSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WecSet::Count(n) => write!(f, "..{n}"),
            WecSet::List(ids) => {
                let ids: Vec<String> = ids.iter().map(u32::to_string).collect();
                f.write_str(&ids.join(","))
            }
        }
    }
}

/// Parses `--wec-ids`: `0,1,5` or `..N` (as `wec-estimator --wec-ids`).
pub fn parse_wec_set(text: &str) -> Result<WecSet, String> {
    let rule =
        || format!("`{text}`: must be a list of WEC ids like `0,1,5` or a count like `..16`");
    if let Some(n) = text.trim().strip_prefix("..") {
        let n: u32 = n.trim().parse().map_err(|_| rule())?;
        if n == 0 {
            return Err(format!("`{text}`: the count must be at least 1"));
        }
        return Ok(WecSet::Count(n));
    }
    let ids = text
        .split(',')
        .map(|s| s.trim().parse::<u32>().map_err(|_| rule()))
        .collect::<Result<BTreeSet<u32>, String>>()?;
    Ok(WecSet::List(ids))
}

fn parse_window(text: &str) -> Result<Duration, String> {
    let d = cli::positive_seconds(text)?;
    if !(1.0..=300.0).contains(&d.as_secs_f64()) {
        return Err(format!("`{text}`: must be between 1 and 300 seconds"));
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wec_sets() {
        assert_eq!(parse_wec_set("..16"), Ok(WecSet::Count(16)));
        assert_eq!(
            parse_wec_set("5, 0,1"),
            Ok(WecSet::List([0, 1, 5].into_iter().collect()))
        );
        for bad in ["", "..", "..0", "a", "1,,2", "-1", "..x"] {
            assert!(parse_wec_set(bad).is_err(), "{bad}");
        }
        let s = parse_wec_set("..3").unwrap();
        assert!(s.contains(2) && !s.contains(3));
        assert_eq!(s.ids(), vec![0, 1, 2]);
        assert_eq!(parse_wec_set("1,0").unwrap().to_string(), "0,1");
    }

    #[test]
    fn command_line() {
        use clap::CommandFactory;
        Args::command().debug_assert();
        let a = Args::try_parse_from([
            "wec-top",
            "--snapshot",
            "--wec-ids",
            "0,1",
            "--filter",
            "ekf",
        ])
        .unwrap();
        assert!(a.snapshot);
        assert_eq!(a.filter.kinds(), vec![FilterKind::Ekf]);
        assert_eq!(a.refresh_ms, 250);
        for bad in [
            &["wec-top", "--refresh-ms", "0"][..],
            &["wec-top", "--wec-ids", "x"],
            &["wec-top", "--filter", "ukf"],
            &["wec-top", "--for-s", "-1"],
            &["wec-top", "--window-s", "1000"],
        ] {
            let e = Args::try_parse_from(bad).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{bad:?}");
        }
    }
}
