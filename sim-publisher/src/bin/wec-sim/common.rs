//! What every subcommand shares: logging, configuration loading, error reporting.

use std::path::{Path, PathBuf};

use wec_config::{ConfigError, Scenario, WecConfig};
use wec_process::cli::Failure;

use wec_model::HydroTable;
use wec_plant::{PlantError, RecordError};

/// Configuration flags common to the subcommands.
#[derive(Debug, Clone, clap::Args)]
pub struct ConfigArgs {
    /// WEC parameters file (floater, friction, radiation, generator, sensors, plant);
    /// default: the built-in config/wec.toml. (Formerly `--config`.)
    #[arg(long, value_name = "FILE", alias = "config")]
    pub wec_config: Option<PathBuf>,
    /// Hydrodynamic table (Capytaine CSV); default: the built-in
    /// config/hydro/cylinder_r2.5_t1.5_capytaine.csv.
    #[arg(long, value_name = "FILE")]
    pub hydro: Option<PathBuf>,
}

impl ConfigArgs {
    /// The WEC configuration and the hydrodynamic table.
    pub fn load(&self) -> Result<(WecConfig, HydroTable), ConfigError> {
        let wec = WecConfig::load_or_default(self.wec_config.as_deref())?;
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

/// The project's exit-code convention (`wec_process::cli`): configuration and usage errors
/// (a bad file, an unknown scenario, a plant that cannot be built from the parameters, a bad
/// duration) exit 2 with one line; anything else 1.
pub fn failure(e: anyhow::Error) -> Failure {
    let usage = e.chain().any(|c| {
        c.is::<ConfigError>()
            || c.is::<PlantError>()
            || c.is::<UsageError>()
            || matches!(c.downcast_ref(), Some(RecordError::InvalidDuration(_)))
    });
    if usage {
        Failure::Usage(e)
    } else {
        Failure::Runtime(e)
    }
}

/// A path for messages.
pub fn show(p: &Path) -> std::path::Display<'_> {
    p.display()
}
