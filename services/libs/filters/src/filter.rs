//! The two filters by name, and [`Filter`] for choosing one at run time without a `Box`.

use wec_config::{FilterKind, FilterTuning, WecConfig};

use crate::kalman::{BuildError, Estimate, HealthError, Kalman, StateEstimator, Update};
use crate::model::{LinearModel, NonlinearModel};
use crate::{StateMatrix, StateVector};

/// The linear Kalman filter (paper section 3.2).
pub type Kf = Kalman<LinearModel>;
/// The extended Kalman filter (paper section 3.3).
pub type Ekf = Kalman<NonlinearModel>;

/// Either filter, chosen at run time (`daemon.filters` in `config/estimator.toml`).
#[derive(Debug, Clone, PartialEq)]
pub enum Filter {
    Ekf(Ekf),
    Kf(Kf),
}

impl Filter {
    /// The filter `choice` for one WEC at sensor period `ts_s`.
    pub fn new(
        choice: FilterKind,
        wec: &WecConfig,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        Ok(match choice {
            FilterKind::Ekf => Filter::Ekf(Ekf::new(wec, tuning, ts_s)?),
            FilterKind::Kf => Filter::Kf(Kf::new(wec, tuning, ts_s)?),
        })
    }

    /// Checks that P is positive definite (O(n^3): diagnostics and tests).
    pub fn covariance_is_positive_definite(&self) -> bool {
        match self {
            Filter::Ekf(f) => f.covariance_is_positive_definite(),
            Filter::Kf(f) => f.covariance_is_positive_definite(),
        }
    }
}

macro_rules! delegate {
    ($self:ident, $f:ident => $e:expr) => {
        match $self {
            Filter::Ekf($f) => $e,
            Filter::Kf($f) => $e,
        }
    };
}

impl StateEstimator for Filter {
    fn kind(&self) -> FilterKind {
        delegate!(self, f => f.kind())
    }

    fn sample_period_s(&self) -> f64 {
        delegate!(self, f => f.sample_period_s())
    }

    #[inline]
    fn predict(&mut self, f_em_prev_n: f64) {
        delegate!(self, f => f.predict(f_em_prev_n))
    }

    #[inline]
    fn update(&mut self, z_m: f64, nis_gate: f64) -> Update {
        delegate!(self, f => f.update(z_m, nis_gate))
    }

    fn estimate(&self) -> Estimate {
        delegate!(self, f => f.estimate())
    }

    fn state(&self) -> &StateVector {
        delegate!(self, f => f.state())
    }

    fn covariance(&self) -> &StateMatrix {
        delegate!(self, f => f.covariance())
    }

    fn gain(&self) -> &StateVector {
        delegate!(self, f => f.gain())
    }

    fn reset(&mut self) {
        delegate!(self, f => f.reset())
    }

    fn health(&self) -> Result<(), HealthError> {
        delegate!(self, f => f.health())
    }
}
