//! What every subcommand shares: logging, configuration loading, error reporting.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use wec_config::{ConfigError, Scenario, WecConfig};

use wec_model::HydroTable;
use wec_plant::{PlantError, RecordError};

/// Configuration flags common to the subcommands.
#[derive(Debug, Clone, clap::Args)]
pub struct ConfigArgs {
    /// WEC parameters file (floater, friction, radiation, generator, sensors, plant);
    /// default: the built-in config/wec.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Hydrodynamic table (Capytaine CSV); default: the built-in
    /// config/hydro/cylinder_r2.5_t1.5_capytaine.csv.
    #[arg(long, value_name = "FILE")]
    pub hydro: Option<PathBuf>,
}

impl ConfigArgs {
    /// The WEC configuration and the hydrodynamic table.
    pub fn load(&self) -> Result<(WecConfig, HydroTable), ConfigError> {
        let wec = WecConfig::load_or_default(self.config.as_deref())?;
        let hydro = match &self.hydro {
            Some(p) => HydroTable::load(p)?,
            None => HydroTable::default(),
        };
        Ok((wec, hydro))
    }
}

/// A scenario by built-in name or file path.
pub fn scenario(name_or_path: &str) -> Result<Scenario, ConfigError> {
    Scenario::resolve(name_or_path)
}

/// A flag value that parses but cannot be used (exit code 2, like clap's own usage errors).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Prints the error on one line; exit code 2 for configuration and usage errors, 1 otherwise.
pub fn report(e: &anyhow::Error) -> ExitCode {
    let config = e.chain().any(|c| {
        c.is::<ConfigError>()
            || c.is::<PlantError>()
            || c.is::<UsageError>()
            || matches!(c.downcast_ref(), Some(RecordError::InvalidDuration(_)))
    });
    let code = if config { ConfigError::EXIT_CODE } else { 1 };
    // The chain on one line, skipping causes that a message already quotes (ConfigError::Read
    // shows its io::Error, for instance).
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !msg.contains(&text) {
            if !msg.is_empty() {
                msg.push_str(": ");
            }
            msg.push_str(&text);
        }
    }
    eprintln!("wec-sim: error: {}", msg.replace('\n', " "));
    ExitCode::from(code as u8)
}

/// A path for messages.
pub fn show(p: &Path) -> std::path::Display<'_> {
    p.display()
}
