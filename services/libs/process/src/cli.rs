//! The command-line conventions every binary of the project follows: value parsers (their
//! errors become clap usage errors, exit code 2), the one-line error message ([`describe`]) and
//! the exit codes ([`Failure`], [`exit_code`]): 0 for a clean run, 2 for bad arguments or a file
//! that cannot be used (before anything starts), 1 for a failure while running.

use std::process::ExitCode;
use std::time::Duration;

/// Parses a finite number of seconds > 0.
pub fn positive_seconds(text: &str) -> Result<Duration, String> {
    let rule = || format!("`{text}`: must be a finite number of seconds > 0");
    let seconds: f64 = text.trim().parse().map_err(|_| rule())?;
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(rule());
    }
    Duration::try_from_secs_f64(seconds).map_err(|_| rule())
}

/// Parses a finite number of seconds >= 0.
pub fn non_negative_seconds(text: &str) -> Result<Duration, String> {
    let rule = || format!("`{text}`: must be a finite number of seconds >= 0");
    let seconds: f64 = text.trim().parse().map_err(|_| rule())?;
    if !(seconds.is_finite() && seconds >= 0.0) {
        return Err(rule());
    }
    Duration::try_from_secs_f64(seconds).map_err(|_| rule())
}

/// Parses a finite positive number (a rate, a period in other units).
pub fn positive_number(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{text}`: must be a finite number > 0")),
    }
}

/// One line for an error and its causes, `outer: cause: root`, leaving out a cause whose
/// text the line already contains (many errors quote their source in their own message).
/// Use it as `describe(anyhow_error.chain())`.
pub fn describe<'a>(
    chain: impl IntoIterator<Item = &'a (dyn std::error::Error + 'static)>,
) -> String {
    let mut line = String::new();
    for cause in chain {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Why a binary failed, which sets its exit code. `?` makes any error a
/// [`Failure::Runtime`]; errors of bad arguments or files are wrapped in [`Failure::Usage`]
/// where they occur.
#[derive(Debug)]
pub enum Failure {
    /// Bad arguments, or an input or output file that cannot be used: exit code 2.
    Usage(anyhow::Error),
    /// Anything that went wrong while running: exit code 1.
    Runtime(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    /// A configuration error anywhere in the chain (a file, key or value that breaks a rule) is
    /// a usage error; anything else failed while running.
    fn from(e: E) -> Self {
        let e = e.into();
        if e.chain().any(|c| c.is::<wec_config::ConfigError>()) {
            Failure::Usage(e)
        } else {
            Failure::Runtime(e)
        }
    }
}

impl Failure {
    /// A usage error (exit code 2) with this message.
    pub fn usage(message: impl std::fmt::Display) -> Self {
        Failure::Usage(anyhow::anyhow!("{message}"))
    }

    /// The exit code: 2 for [`Failure::Usage`], 1 for [`Failure::Runtime`].
    pub fn code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Runtime(_) => 1,
        }
    }
}

/// The exit code of a binary's run: 0 for `Ok`; for a [`Failure`], 2 ([`Failure::Usage`])
/// or 1 ([`Failure::Runtime`]), after logging the error on one line ([`describe`]).
pub fn exit_code(result: Result<(), Failure>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(e)) => {
            tracing::error!("{}", describe(e.chain()));
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            tracing::error!("{}", describe(e.chain()));
            ExitCode::FAILURE
        }
    }
}

/// The `--wait` flag's parser: `event`, `busy-poll` or `predictive` (listed in `--help`), parsed
/// into the one [`WaitMode`](wec_messages::WaitMode) of `wec-messages`.
pub fn wait_mode_parser() -> impl clap::builder::TypedValueParser<Value = wec_messages::WaitMode> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(wec_messages::WaitMode::ALL.map(|m| m.as_str()))
        .map(|name| name.parse().unwrap_or_default())
}

/// Warns once for each renamed flag (`(old, new)`) the command line still uses. The old spelling
/// keeps working (a clap alias) for one release; call this after logging is set up.
pub fn warn_renamed_flags(renamed: &[(&str, &str)]) {
    let args: Vec<String> = std::env::args_os()
        .skip(1)
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    for (old, new) in renamed {
        let prefix = format!("{old}=");
        if args.iter().any(|a| a == old || a.starts_with(&prefix)) {
            tracing::warn!("`{old}` is now `{new}`; the old spelling works for this release only");
        }
    }
}

/// The WEC ids of a `--wec-ids` flag: a list (`0,1,5`) or a count (`..N`, ids 0..N-1); the
/// error is the rule broken, for the caller to name the flag and the value.
pub fn parse_wec_ids(text: &str) -> Result<Vec<u32>, String> {
    let rule = || "must be a list of WEC ids like `0,1,5` or a count like `..10`".to_string();
    if let Some(n) = text.strip_prefix("..") {
        let n: u32 = n.trim().parse().map_err(|_| rule())?;
        return Ok((0..n).collect());
    }
    text.split(',')
        .map(|s| s.trim().parse::<u32>().map_err(|_| rule()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn describe_skips_repeated_causes() {
        #[derive(Debug, thiserror::Error)]
        #[error("reading x.csv: {source}")]
        struct Outer {
            source: std::io::Error,
        }
        let e = Outer {
            source: std::io::Error::other("disk on fire"),
        };
        assert_eq!(
            describe([&e as &dyn std::error::Error]),
            "reading x.csv: disk on fire"
        );
        let io = std::io::Error::other("root");
        assert_eq!(
            describe([&e as &dyn std::error::Error, &io]),
            "reading x.csv: disk on fire: root"
        );
    }

    #[test]
    fn seconds() {
        assert_eq!(positive_seconds("0.001"), Ok(Duration::from_millis(1)));
        assert_eq!(non_negative_seconds("0"), Ok(Duration::ZERO));
        for bad in ["0", "-1", "nan", "inf", "x", "1e300"] {
            assert!(positive_seconds(bad).is_err(), "{bad}");
        }
        assert!(non_negative_seconds("-0.5").is_err());
        assert_eq!(positive_number("2e4"), Ok(20_000.0));
        assert!(positive_number("0").is_err());
    }

    #[test]
    fn wec_ids_are_a_list_or_a_count() {
        assert_eq!(parse_wec_ids("0, 1,5"), Ok(vec![0, 1, 5]));
        assert_eq!(parse_wec_ids("..3"), Ok(vec![0, 1, 2]));
        assert!(parse_wec_ids("..x").unwrap_err().contains("`..10`"));
        assert!(parse_wec_ids("1,,2").is_err());
        assert!(parse_wec_ids("-1").is_err());
    }
}
