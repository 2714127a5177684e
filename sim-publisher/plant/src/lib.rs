//! # wec-plant: the simulated WEC plant (wave to wire)
//!
//! The higher-fidelity system the estimators are scored against (docs/model.md section 4): a seeded
//! JONSWAP sea ([`waves`]), the true excitation force from the floater's hydrodynamic table,
//! the heave mechanics of [`wec_model::physics`] with the plant's sharp friction and
//! relative-velocity drag, the PMLG with a linear or diode-bridge load ([`generator`]) and the
//! noisy sensors ([`sensors`]), integrated by [`Plant`] at the sensor rate. [`record`] writes runs
//! to CSV and [`spectrum`] checks the sea state of a record. For the closed loop the active
//! converter replaces the passive load ([`PlantBuilder::active_pto`]): it follows the
//! `PtoCommand`s a controller sends, checked and counted by [`pto`], and falls back to a safe
//! passive damping when they stop; the end stops of the stroke act then.
//!
//! ```no_run
//! use wec_config::{Scenario, WecConfig};
//! use wec_model::HydroTable;
//! use wec_plant::Plant;
//!
//! let (wec, hydro) = (WecConfig::default(), HydroTable::default());
//! let scenario = Scenario::resolve("s1")?;
//! let mut plant = Plant::new(&wec, &scenario, &hydro)?;
//! for _ in 0..1000 {
//!     let sample = plant.step(); // t = 0, Ts, 2 Ts, ...
//!     let _ = (sample.sensors.z_m, sample.sensors.f_em_n, sample.truth.f_ex_n);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The plant never depends on the estimators: they share only `wec-config` and `wec-model`.

pub mod generator;
pub mod plant;
pub mod pto;
pub mod record;
pub mod sensors;
pub mod spectrum;
pub mod waves;

pub use generator::{
    ActiveConverter, DiodeBridge, Generator, GeneratorModel, LinearLoad, Pmlg, PtoReference,
};
pub use plant::{Plant, PlantBuilder, PlantError, PlantSample, Truth};
pub use pto::{PtoCounters, PtoSupervisor, Transition, Verdict};
pub use record::{RecordError, RecordSummary};
pub use sensors::SensorReading;
pub use waves::{Jonswap, WaveField, WaveSynthesizer};
