//! # wec-control: power take-off control laws on the estimates
//!
//! What a WEC controller does with the estimation service's output: from each [`Estimate`]
//! (and, for a predictive controller, a [`Forecast`] of the excitation force) it computes the
//! [`Setpoint`] of the active power take-off, which a process sends as a
//! [`wec_messages::PtoCommand`] ([`command`]). Pure: no iceoryx2, no clock; the same code runs
//! in `wec-controller` (live) and in `wec-eval` (the closed loop stepped in-process).
//!
//! - [`Controller`]: the trait every law implements; [`ControllerKind`] names the shipped ones;
//! - [`laws`]: passive damping tuned to the sea state ([`laws::PassiveDamping`]), velocity
//!   tracking after Fusco and Ringwood ([`laws::VelocityTracking`]) and the excitation
//!   feed-forward ([`laws::ExcitationFeedforward`]), each within the force and stroke limits;
//! - [`predictive`]: the receding-horizon law on the f_ex forecast, with the force and stroke
//!   limits in its problem ([`predictive::Predictive`]);
//! - [`design`]: the frequency-domain design that tunes them to the estimated sea;
//! - [`signal`]: the excitation force's rate and spectrum from the estimates.
//!
//! The physics (impedance, copper loss, limits) is `wec-model`'s; docs/model.md section 9.6
//! states the laws.
//!
//! ```
//! use wec_config::WecConfig;
//! use wec_control::{Controller, ControllerKind, command};
//! use wec_messages::Estimate;
//! use wec_model::HydroTable;
//!
//! let (wec, hydro) = (WecConfig::default(), HydroTable::default());
//! let mut law = ControllerKind::Feedforward.build(&wec, &hydro, 0);
//! let estimate = Estimate::default(); // from wec/0/estimate/ekf
//! let setpoint = law.update(&estimate, None);
//! let cmd = command(&estimate, &setpoint, 1);
//! assert_eq!(cmd.wec_id, 0);
//! ```

#![warn(missing_docs)]

use core::fmt;
use core::str::FromStr;

use wec_config::WecConfig;
use wec_messages::{Estimate, PtoCommand};
use wec_model::HydroTable;

pub mod design;
pub mod laws;
pub mod predictive;
pub mod signal;

pub use laws::{ExcitationFeedforward, LawStatus, PassiveDamping, Tuning, VelocityTracking};
pub use predictive::{ForecastSnapshot, Predictive, PredictiveTuning};

/// What the power take-off is asked to do until the next setpoint: the converter's force
/// reference is `force_n - damping_n_s_per_m v - stiffness_n_per_m z` (its own v and z),
/// limited to the force limit.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Setpoint {
    /// Force feed-forward on the buoy, N (positive up).
    pub force_n: f64,
    /// Damping, N s/m (>= 0).
    pub damping_n_s_per_m: f64,
    /// Stiffness, N/m.
    pub stiffness_n_per_m: f64,
}

impl Setpoint {
    /// A passive damper.
    pub const fn damping(damping_n_s_per_m: f64) -> Self {
        Self {
            force_n: 0.0,
            damping_n_s_per_m,
            stiffness_n_per_m: 0.0,
        }
    }
}

/// A forecast of the excitation force, as a predictive controller receives it (the estimator's
/// `ExcitationForecast` topic implements it; a test can implement it from a known sea).
pub trait Forecast {
    /// `seq` of the sensor sample the forecast starts from.
    fn origin_seq(&self) -> u64;
    /// The horizons, s, ascending (the first is 0: the present estimate).
    fn horizons_s(&self) -> &[f64];
    /// The forecast excitation force at each horizon, N.
    fn f_ex_n(&self) -> &[f64];
    /// Its variance at each horizon, N^2 (empty if not known).
    fn var_f_ex_n2(&self) -> &[f64];
}

/// A control law: one setpoint per estimate.
pub trait Controller {
    /// The law's name, as command lines and reports spell it ([`ControllerKind::as_str`]).
    fn name(&self) -> &'static str;

    /// The setpoint for the period after the estimate's sample. `forecast` is the newest
    /// forecast if the process has one (laws that do not use it ignore it).
    fn update(&mut self, estimate: &Estimate, forecast: Option<&dyn Forecast>) -> Setpoint;

    /// Whether the law needs a forecast (the process then subscribes to one).
    fn wants_forecast(&self) -> bool {
        false
    }

    /// What the law is doing (its design, counters), for logs and reports.
    fn status(&self) -> LawStatus {
        LawStatus::default()
    }
}

/// The shipped control laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// Passive damping tuned to the estimated sea ([`PassiveDamping`]).
    Passive,
    /// Velocity tracking, Fusco and Ringwood ([`VelocityTracking`]).
    VelocityTracking,
    /// Excitation feed-forward ([`ExcitationFeedforward`]).
    Feedforward,
    /// Receding-horizon control on the f_ex forecast ([`Predictive`]).
    Predictive,
}

impl ControllerKind {
    /// Every shipped law.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::Passive,
        ControllerKind::VelocityTracking,
        ControllerKind::Feedforward,
        ControllerKind::Predictive,
    ];

    /// The name on command lines and in reports.
    pub const fn as_str(self) -> &'static str {
        match self {
            ControllerKind::Passive => "passive",
            ControllerKind::VelocityTracking => "velocity-tracking",
            ControllerKind::Feedforward => "feedforward",
            ControllerKind::Predictive => "predictive",
        }
    }

    /// The law for WEC `wec_id`'s device (`wec`, `hydro`) with the shipped tuning.
    pub fn build(self, wec: &WecConfig, hydro: &HydroTable, wec_id: u32) -> Box<dyn Controller> {
        self.build_tuned(wec, hydro, wec_id, &Tuning::default())
    }

    /// The law with another tuning.
    pub fn build_tuned(
        self,
        wec: &WecConfig,
        hydro: &HydroTable,
        _wec_id: u32,
        tuning: &Tuning,
    ) -> Box<dyn Controller> {
        match self {
            ControllerKind::Passive => Box::new(PassiveDamping::new(wec, hydro, tuning)),
            ControllerKind::VelocityTracking => Box::new(VelocityTracking::new(wec, hydro, tuning)),
            ControllerKind::Feedforward => Box::new(ExcitationFeedforward::new(wec, hydro, tuning)),
            ControllerKind::Predictive => Box::new(Predictive::new(wec, hydro, tuning)),
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ControllerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControllerKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                format!("`{s}`: must be one of passive, velocity-tracking, feedforward, predictive")
            })
    }
}

/// The command that carries `setpoint` for WEC `estimate.wec_id`, computed from `estimate`,
/// as the `seq`-th command of its controller. `send_time_ns` is left 0 for the sender to stamp.
pub fn command(estimate: &Estimate, setpoint: &Setpoint, seq: u64) -> PtoCommand {
    PtoCommand {
        seq,
        source_seq: estimate.seq,
        sensor_send_time_ns: estimate.sensor_send_time_ns,
        send_time_ns: 0,
        force_n: setpoint.force_n,
        damping_n_s_per_m: setpoint.damping_n_s_per_m,
        stiffness_n_per_m: setpoint.stiffness_n_per_m,
        wec_id: estimate.wec_id,
        _reserved: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_round_trip_their_names() {
        for k in ControllerKind::ALL {
            assert_eq!(k.as_str().parse::<ControllerKind>(), Ok(k));
            assert_eq!(k.to_string(), k.as_str());
        }
        assert!("mpc".parse::<ControllerKind>().is_err());
    }

    #[test]
    fn command_carries_the_estimates_identity() {
        let e = Estimate {
            seq: 41,
            sensor_send_time_ns: 7,
            wec_id: 5,
            ..Estimate::default()
        };
        let c = command(&e, &Setpoint::damping(3.0), 9);
        assert_eq!(
            (c.seq, c.source_seq, c.sensor_send_time_ns, c.wec_id),
            (9, 41, 7, 5)
        );
        assert_eq!((c.force_n, c.damping_n_s_per_m), (0.0, 3.0));
    }
}
