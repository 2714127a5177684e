//! Process logging: `tracing` to stderr, filtered by `RUST_LOG`.

use iceoryx2::prelude::{LogLevel, set_log_level_from_env_or};
use tracing_subscriber::EnvFilter;

/// Installs the process-wide `tracing` subscriber: output to stderr (stdout stays free for
/// data), filter from `RUST_LOG` (default `info`), human-readable or one JSON object per line.
///
/// iceoryx2 logs through its own console logger (stderr); its level is set from
/// `IOX2_LOG_LEVEL` (`trace`, `debug`, `info`, `warn`, `error`, `fatal`), default `warn`.
///
/// Calling it again (e.g. from several tests) keeps the first subscriber and does nothing.
pub fn init_logging(json: bool) {
    set_log_level_from_env_or(LogLevel::Warn);
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    // `try_init` fails only if a global subscriber is already set, which is fine.
    let _ = if json {
        builder.json().try_init()
    } else {
        builder.try_init()
    };
}
