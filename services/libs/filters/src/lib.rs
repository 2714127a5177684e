//! # wec-filters: the estimators, as a pure library
//!
//! Real-time estimators of the wave excitation force f_ex and the heave velocity v of a heaving
//! point-absorber WEC, from the measured heave displacement z and generator force f_em
//! (docs/model.md sections 3 and 5; Jama et al., sections 3.2 and 3.3, corrected by docs/model.md section 8).
//!
//! Every filter shares one predict/update core, [`Kalman`], generic over its
//! [`TransitionModel`] and state dimension (adskalman style). Two excitation models:
//!
//! - the paper's **random walk** over x = [z, v, q_r (4), f_ex] (eq. 13):
//!   [`Kf`] = `Kalman<`[`LinearModel`]`, 7>`, the linear model without drag and friction,
//!   discretised exactly (zero-order hold, matrix exponential) once at construction (paper eq.
//!   15-20); [`Ekf`] = `Kalman<`[`NonlinearModel`]`, 7>`, the nonlinear model of
//!   [`wec_model::physics`] with the smooth tanh friction and the drag at v_f = 0, explicit
//!   Euler (paper eq. 14), analytic Jacobian F = I + Ts J and W = Ts I (paper eq. 21-26);
//! - the **harmonic** model ([`harmonic`], the default): f_ex the sum of C oscillators over the
//!   wave band, 6 + 2C states, [`HarmonicKf`] discretised exactly and [`HarmonicEkf`] with the
//!   drag on the relative velocity v - v_f rebuilt from the oscillators.
//!
//! Every filter implements [`StateEstimator`], the interface the offline evaluation and the
//! real-time daemon share; [`Filter`] selects one at run time. One step
//! ([`StateEstimator::predict`] then [`StateEstimator::update`]) is O(1) on static nalgebra
//! matrices and allocates nothing. [`metrics`] scores a record (NMSE and IED, docs/model.md section 6);
//! [`paper`] holds the paper's scores to compare with. [`channel::Channel`] is the daemon's
//! per-sample input handling (gaps, duplicates, rejected values, resets), here so that the
//! daemon, `wec-eval batch` and the tests run exactly the same logic.
//!
//! The library links neither iceoryx2 nor clap: it is what an offline user (a notebook binding,
//! `wec-eval`, a test) needs, and nothing more.
//!
//! Initialisation: the filter starts uninitialised; [`StateEstimator::predict`] does nothing
//! until the first finite measurement, which sets z to the measured value (its variance to R)
//! and every other state to 0 with the variances of P0. [`StateEstimator::reset`] returns there.
//! The estimate is flagged `converging` until sqrt(P[f_ex]) has settled below
//! `converged_std_f_ex_n` (3-4 s with the shipped tuning).
//!
//! Tuning (Q, R, P0 and the settling rule) comes from `config/estimator.toml`, whose comments
//! say how the shipped values were chosen. For an evaluation scenario that switches a force off,
//! build the filter for [`modelled_wec`] (S2: the device has no friction).
//!
//! ```
//! use wec_config::{EstimatorConfig, FilterKind, WecConfig};
//! use wec_filters::{Filter, StateEstimator};
//! use wec_model::HydroTable;
//!
//! let (wec, hydro) = (WecConfig::default(), HydroTable::default());
//! let tuning = EstimatorConfig::default().ekf; // the harmonic model
//! let mut ekf = Filter::new(FilterKind::Ekf, &wec, &hydro, &tuning, wec.sensors.period_s).unwrap();
//! let mut f_em_prev_n = 0.0;
//! for (z_m, f_em_n) in [(0.010, -120.0), (0.011, -130.0), (0.012, -125.0)] {
//!     ekf.predict(f_em_prev_n); // the previous f_em sample drives the step to this one
//!     let update = ekf.update(z_m, f64::INFINITY); // no innovation gate
//!     assert!(update.applied);
//!     f_em_prev_n = f_em_n;
//! }
//! let estimate = ekf.estimate();
//! assert!(estimate.converging); // three samples are far from the end of the transient
//! assert!(ekf.health().is_ok());
//! ```

pub mod channel;
mod filter;
pub mod forecaster;
pub mod harmonic;
mod kalman;
mod kernels;
pub mod metrics;
mod model;
pub mod paper;

pub use filter::{Ekf, Filter, HarmonicEkf, HarmonicKf, Kf};
pub use forecaster::{
    ArForecaster, ArParameters, ExcitationForecaster, ForecasterError, refit_phase,
};
pub use harmonic::{HarmonicEkfModel, HarmonicKfModel, Oscillators};
pub use kalman::{
    BuildError, Estimate, HealthError, Kalman, StateEstimator, TransitionModel, Update,
};
pub use model::{LinearModel, NonlinearModel, STATE_NAMES, stable_friction_sharpness};
use wec_config::{Scenario, WecConfig};
pub use wec_messages::FilterKind;

/// The random-walk models' state x = [z, v, q_r1, q_r2, q_r3, q_r4, f_ex].
pub type StateVector = nalgebra::SVector<f64, STATE_DIM>;
/// A matrix over the random-walk models' state (covariance, transition Jacobian).
pub type StateMatrix = nalgebra::SMatrix<f64, STATE_DIM, STATE_DIM>;

/// Number of states of the random-walk models.
pub const STATE_DIM: usize = 7;
/// Index of the heave displacement z, m.
pub const Z: usize = wec_model::physics::Z;
/// Index of the heave velocity v, m/s.
pub const V: usize = wec_model::physics::V;
/// Index of the first of the four radiation states q_r.
pub const QR: usize = wec_model::physics::QR;
/// Index of the wave excitation force f_ex in the random-walk models, N.
pub const F_EX: usize = 6;

/// The WEC as a filter should model it in an evaluation scenario: the device of `wec` with the
/// forces the scenario switches off removed (friction parameters zero when
/// `scenario.friction` is false, the drag coefficient zero when `scenario.drag` is false).
///
/// A scenario without friction (S2) is a device without friction, and an estimator built for
/// that device does not model friction the device lacks (paper section 4: "the friction force
/// was omitted"). The mismatches the estimator must live with are the unmeasurable ones: v_f = 0
/// in the drag and the smooth tanh(alpha v) in place of the sharp friction (docs/model.md section 3).
pub fn modelled_wec(wec: &WecConfig, scenario: &Scenario) -> WecConfig {
    let mut modelled = wec.clone();
    if !scenario.friction {
        let f = &mut modelled.friction;
        f.normal_force_n = 0.0;
        f.viscous_n_s_per_m = 0.0;
    }
    if !scenario.drag {
        modelled.drag.coefficient = 0.0;
    }
    modelled
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_model::physics::HeaveModel;

    #[test]
    fn modelled_wec_drops_what_the_scenario_switches_off() {
        let wec = WecConfig::default();
        let s1 = Scenario::builtin("s1").unwrap();
        assert_eq!(modelled_wec(&wec, &s1), wec);
        let s2 = Scenario::builtin("s2").unwrap();
        assert!(!s2.friction);
        let m = HeaveModel::estimator(&modelled_wec(&wec, &s2), 10.0);
        for v in [-1.0, -0.05, 0.0, 0.05, 1.0] {
            assert_eq!(m.friction.force_n(v), 0.0);
        }
        assert!(m.drag.force_n(1.0) < 0.0, "S2 keeps the drag");
        let mut no_drag = s1.clone();
        no_drag.drag = false;
        let m = HeaveModel::estimator(&modelled_wec(&wec, &no_drag), 10.0);
        assert_eq!(m.drag.force_n(1.0), 0.0);
        assert!(m.friction.force_n(1.0) < 0.0);
    }
}
