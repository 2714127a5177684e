//! Typed, validated configuration of the WEC estimation service. Only the parameters and their
//! rules live here; what the parameters mean physically (the force laws, the hydrodynamic
//! table) is the device model, `wec-model`.
//!
//! - [`wec`]: the floater, drag, friction, radiation, generator and sensor parameters
//!   (`config/wec.toml`);
//! - [`scenario`]: the evaluation scenarios (`config/scenarios/`);
//! - [`estimator`]: the estimator daemon and filter tuning (`config/estimator.toml`).
//!
//! Every shipped file is compiled in as the built-in default, so every binary runs with no
//! configuration file. Errors name the file, the key, the value and the rule on one line.

pub mod error;
pub mod estimator;
pub mod scenario;
pub mod wec;

pub use error::{ConfigError, Origin};
pub use estimator::{
    EstimatorConfig, FilterKind, FilterTuning, ForecastConfig, ForecastMethod, MAX_DAEMON_THREADS,
    PinThreads, TOPIC_EVENTS_AUTO_MAX_WECS, TopicEvents, WaitMode, Wake,
};
pub use scenario::{Load, Scenario};
pub use wec::WecConfig;
