//! Typed, validated configuration of the WEC estimation service, and the one definition of the
//! physical model that the plant and the estimators share.
//!
//! - [`wec`]: the floater, drag, friction, radiation, generator and sensor parameters
//!   (`config/wec.toml`);
//! - [`physics`]: the heave equations of motion and each force law;
//! - [`hydro`]: the frequency-domain hydrodynamic table (`config/hydro/`);
//! - [`scenario`]: the evaluation scenarios (`config/scenarios/`);
//! - [`estimator`]: the estimator daemon and filter tuning (`config/estimator.toml`).
//!
//! Every shipped file is compiled in as the built-in default, so every binary runs with no
//! configuration file. Errors name the file, the key, the value and the rule on one line.

pub mod error;
pub mod estimator;
pub mod hydro;
pub mod physics;
pub mod scenario;
pub mod wec;

pub use error::{ConfigError, Origin};
pub use estimator::{EstimatorConfig, FilterChoice, FilterTuning, WaitMode};
pub use hydro::HydroTable;
pub use scenario::{Load, Scenario};
pub use wec::WecConfig;
