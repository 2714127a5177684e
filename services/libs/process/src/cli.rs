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

/// Most WECs one `--wec-ids` names. A process sizes its memory for its whole set at start (a
/// farm batch publisher, `wec_transport::BATCH_QOS`: 4 x 258 batches of 48-byte samples, about
/// 495 MB of virtual memory at 10,000 WECs, touched only as used); the estimator names topics
/// for ids up to 9,999.
pub const MAX_WEC_IDS: usize = 10_000;

/// Why a `--wec-ids` value was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WecIdsError {
    /// Nothing, `..0`, or a range whose end is not above its start.
    #[error("`{text}` is an empty set of WECs: give a list like `0,3,7` or a range like `0..100`")]
    Empty {
        /// The value given.
        text: String,
    },
    /// An id that is not a number in `0 ..= 4294967295`, or a malformed range.
    #[error(
        "`{text}`: `{item}` is not a WEC id (a number from 0 to 4294967295); give a list like \
         `0,3,7` or a range like `0..100`"
    )]
    Malformed {
        /// The value given.
        text: String,
        /// The part that does not parse.
        item: String,
    },
    /// The same id twice.
    #[error("`{text}`: WEC {id} is listed twice")]
    Duplicate {
        /// The value given.
        text: String,
        /// The id.
        id: u32,
    },
    /// More ids than one process serves.
    #[error(
        "`{text}` has {count} WECs, more than the {MAX_WEC_IDS} one process serves (it sizes \
         its memory for the whole set at start): split the farm over several processes"
    )]
    TooMany {
        /// The value given.
        text: String,
        /// How many ids it has (or would have).
        count: u64,
    },
}

/// The WEC ids of a `--wec-ids` flag, in the order given: a list (`0,3,7`), a range (`0..100`:
/// ids 0 to 99) or a count (`..100`, the same); spaces around the parts are ignored. Not
/// empty, no id twice, at most [`MAX_WEC_IDS`]; a range is checked before any id is made, so
/// `0..4000000000` is an error, not 16 GB of memory.
pub fn parse_wec_ids(text: &str) -> Result<Vec<u32>, WecIdsError> {
    let malformed = |item: &str| WecIdsError::Malformed {
        text: text.to_owned(),
        item: item.trim().to_owned(),
    };
    let trimmed = text.trim();
    if trimmed.is_empty() {
        return Err(WecIdsError::Empty {
            text: text.to_owned(),
        });
    }
    let id = |s: &str| s.trim().parse::<u32>().map_err(|_| malformed(s));
    if let Some((start, end)) = trimmed.split_once("..") {
        let start = if start.trim().is_empty() {
            0
        } else {
            id(start)?
        };
        let end = id(end)?;
        let count = u64::from(end.saturating_sub(start));
        if count == 0 {
            return Err(WecIdsError::Empty {
                text: text.to_owned(),
            });
        }
        if count > MAX_WEC_IDS as u64 {
            return Err(WecIdsError::TooMany {
                text: text.to_owned(),
                count,
            });
        }
        return Ok((start..end).collect());
    }
    let mut ids = Vec::new();
    for item in trimmed.split(',') {
        ids.push(id(item)?);
        if ids.len() > MAX_WEC_IDS {
            return Err(WecIdsError::TooMany {
                text: text.to_owned(),
                count: trimmed.split(',').count() as u64,
            });
        }
    }
    let mut sorted = ids.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(WecIdsError::Duplicate {
            text: text.to_owned(),
            id: w[0],
        });
    }
    Ok(ids)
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
    fn wec_ids_are_a_list_a_range_or_a_count() {
        assert_eq!(parse_wec_ids("0, 1,5"), Ok(vec![0, 1, 5]));
        assert_eq!(parse_wec_ids("..3"), Ok(vec![0, 1, 2]));
        assert_eq!(parse_wec_ids("5..8"), Ok(vec![5, 6, 7]));
        for empty in ["", "  ", "..0", "5..5", "9..3"] {
            assert!(
                matches!(parse_wec_ids(empty), Err(WecIdsError::Empty { .. })),
                "{empty:?}"
            );
        }
        for (bad, item) in [
            ("1,,2", ""),
            ("1,x", "x"),
            ("-1", "-1"),
            ("..x", "x"),
            ("0..", ""),
            ("a..4", "a"),
            ("0..4..6", "4..6"),
            ("4294967296", "4294967296"),
            ("1.5", "1.5"),
        ] {
            match parse_wec_ids(bad) {
                Err(WecIdsError::Malformed { item: found, .. }) => {
                    assert_eq!(found, item, "{bad:?}")
                }
                other => panic!("{bad:?}: {other:?}"),
            }
        }
        assert_eq!(
            parse_wec_ids("1,2,1"),
            Err(WecIdsError::Duplicate {
                text: "1,2,1".into(),
                id: 1
            })
        );
        let e = parse_wec_ids("..4000000000").unwrap_err();
        assert!(
            matches!(
                e,
                WecIdsError::TooMany {
                    count: 4_000_000_000,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("10000"), "{e}");
        assert!(parse_wec_ids("..10000").is_ok());
        assert!(parse_wec_ids("..10001").is_err());
        let many: Vec<String> = (0..=MAX_WEC_IDS).map(|i| (i * 2).to_string()).collect();
        assert!(matches!(
            parse_wec_ids(&many.join(",")),
            Err(WecIdsError::TooMany { .. })
        ));
    }
}
