//! Process logging: `tracing` to stderr, filtered by `RUST_LOG`.

use tracing_subscriber::EnvFilter;

/// Installs the process-wide `tracing` subscriber: output to stderr (stdout stays free for
/// data), filter from `RUST_LOG` (default `info`), human-readable or one JSON object per line.
///
/// iceoryx2 logs through its own console logger (stderr); its level is set from
/// `IOX2_LOG_LEVEL` (`trace`, `debug`, `info`, `warn`, `error`, `fatal`), default `warn`.
///
/// Calling it again (e.g. from several tests) keeps the first subscriber and does nothing.
pub fn init_logging(json: bool) {
    wec_transport::set_iceoryx_log_level_from_env();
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

/// The log format flag every binary offers (`--log-format text|json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line (for journald / log shippers).
    Json,
}

/// The flags every process shares: deployment prefix and log format. Flatten it into a
/// binary's clap arguments with `#[command(flatten)]`.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// iceoryx2 prefix of the deployment: processes see each other only with the same prefix.
    #[arg(long, default_value = wec_transport::DEFAULT_PREFIX, value_name = "PREFIX")]
    pub prefix: String,
    /// Log format on stderr (level filter: RUST_LOG, default info).
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

impl CommonArgs {
    /// Installs logging in the chosen format.
    pub fn init_logging(&self) {
        init_logging(self.log_format == LogFormat::Json);
    }
}
