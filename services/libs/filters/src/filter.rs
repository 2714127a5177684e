//! The filters by name, and [`Filter`] for choosing one at run time.

use wec_config::estimator::Excitation;
use wec_config::{FilterKind, FilterTuning, WecConfig};
use wec_model::HydroTable;

use crate::STATE_DIM;
use crate::harmonic::{HarmonicEkfModel, HarmonicKfModel};
use crate::kalman::{BuildError, Estimate, HealthError, Kalman, StateEstimator, Update};
use crate::model::{LinearModel, NonlinearModel};

/// The linear Kalman filter with the random-walk excitation (paper section 3.2).
pub type Kf = Kalman<LinearModel, STATE_DIM>;
/// The extended Kalman filter with the random-walk excitation (paper section 3.3).
pub type Ekf = Kalman<NonlinearModel, STATE_DIM>;
/// The EKF with the harmonic excitation model of N = 6 + 2 C states (C oscillators).
pub type HarmonicEkf<const N: usize> = Kalman<HarmonicEkfModel<N>, N>;
/// The KF with the harmonic excitation model of N = 6 + 2 C states.
pub type HarmonicKf<const N: usize> = Kalman<HarmonicKfModel<N>, N>;

macro_rules! filters {
    (
        inline { $( $variant:ident ( $ty:ty ) ),* $(,)? }
        boxed { $( $bvariant:ident ( $bty:ty ) ),* $(,)? }
    ) => {
        /// Any filter, chosen at run time (`daemon.filters` and each filter's `excitation` in
        /// `config/estimator.toml`). The harmonic variants are named by their oscillator count.
        ///
        /// The random-walk filters (about 2 kB) are held inline; the harmonic ones (up to 26 kB
        /// for 30 states) in a `Box` made once, when the filter is built, so that a `Filter` is
        /// as small as the random-walk ones: a daemon holds one per WEC and filter, and with
        /// 1,000 random-walk EKFs inline the largest variant's size put each WEC's filter on
        /// its own pages (a cache and TLB miss per sample, measured with `perf`). The step
        /// itself never allocates.
        #[derive(Debug, Clone, PartialEq)]
        #[allow(clippy::large_enum_variant)] // the random-walk filters inline, read in place
        pub enum Filter {
            $( $variant($ty), )*
            $( $bvariant(Box<$bty>), )*
        }

        macro_rules! delegate {
            ($self:ident, $f:ident => $e:expr) => {
                match $self {
                    $( Filter::$variant($f) => $e, )*
                    $( Filter::$bvariant($f) => $e, )*
                }
            };
        }
    };
}

filters! {
    inline {
        Ekf(Ekf),
        Kf(Kf),
    }
    boxed {
        EkfHarmonic4(HarmonicEkf<14>),
        EkfHarmonic6(HarmonicEkf<18>),
        EkfHarmonic8(HarmonicEkf<22>),
        EkfHarmonic10(HarmonicEkf<26>),
        EkfHarmonic12(HarmonicEkf<30>),
        KfHarmonic4(HarmonicKf<14>),
        KfHarmonic6(HarmonicKf<18>),
        KfHarmonic8(HarmonicKf<22>),
        KfHarmonic10(HarmonicKf<26>),
        KfHarmonic12(HarmonicKf<30>),
        EkfHarmonic4Friction(HarmonicEkf<15>),
        EkfHarmonic6Friction(HarmonicEkf<19>),
        EkfHarmonic8Friction(HarmonicEkf<23>),
        EkfHarmonic10Friction(HarmonicEkf<27>),
        EkfHarmonic12Friction(HarmonicEkf<31>),
    }
}

impl Filter {
    /// The filter `choice` for one WEC at sensor period `ts_s`, with the excitation model its
    /// tuning names.
    pub fn new(
        choice: FilterKind,
        wec: &WecConfig,
        hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        let args = (wec, hydro, tuning, ts_s);
        let components = match &tuning.excitation {
            Excitation::RandomWalk(_) => 0,
            Excitation::Harmonic(h) => h.components,
        };
        let friction = tuning
            .nonlinear
            .as_ref()
            .is_some_and(|n| n.estimates_friction());
        macro_rules! build {
            ($variant:ident) => {
                Filter::$variant(Kalman::new(args.0, args.1, args.2, args.3)?)
            };
            (boxed $variant:ident) => {
                Filter::$variant(Box::new(Kalman::new(args.0, args.1, args.2, args.3)?))
            };
        }
        Ok(match (choice, components, friction) {
            // The random-walk EKF rejects an estimated friction itself (a clear error).
            (FilterKind::Ekf, 0, _) => build!(Ekf),
            (FilterKind::Kf, 0, _) => build!(Kf),
            (FilterKind::Ekf, 4, false) => build!(boxed EkfHarmonic4),
            (FilterKind::Ekf, 6, false) => build!(boxed EkfHarmonic6),
            (FilterKind::Ekf, 8, false) => build!(boxed EkfHarmonic8),
            (FilterKind::Ekf, 10, false) => build!(boxed EkfHarmonic10),
            (FilterKind::Ekf, 12, false) => build!(boxed EkfHarmonic12),
            (FilterKind::Ekf, 4, true) => build!(boxed EkfHarmonic4Friction),
            (FilterKind::Ekf, 6, true) => build!(boxed EkfHarmonic6Friction),
            (FilterKind::Ekf, 8, true) => build!(boxed EkfHarmonic8Friction),
            (FilterKind::Ekf, 10, true) => build!(boxed EkfHarmonic10Friction),
            (FilterKind::Ekf, 12, true) => build!(boxed EkfHarmonic12Friction),
            (FilterKind::Kf, 4, _) => build!(boxed KfHarmonic4),
            (FilterKind::Kf, 6, _) => build!(boxed KfHarmonic6),
            (FilterKind::Kf, 8, _) => build!(boxed KfHarmonic8),
            (FilterKind::Kf, 10, _) => build!(boxed KfHarmonic10),
            (FilterKind::Kf, 12, _) => build!(boxed KfHarmonic12),
            (_, n, _) => {
                return Err(BuildError::Model(format!(
                    "excitation.components = {n}: must be one of {:?}",
                    wec_config::estimator::HARMONIC_COMPONENTS
                )));
            }
        })
    }

    /// The number of states.
    pub fn dimension(&self) -> usize {
        self.state().len()
    }

    /// The sensor-noise scale lambda (1 without `noise_adaptation`).
    pub fn noise_scale(&self) -> f64 {
        delegate!(self, f => f.noise_scale())
    }

    /// The friction scale the EKF estimates (`nonlinear.friction = "estimated"`) and its
    /// variance; `None` for every other filter.
    pub fn friction_scale(&self) -> Option<(f64, f64)> {
        fn read<const N: usize>(f: &HarmonicEkf<N>) -> (f64, f64) {
            let i = HarmonicEkfModel::<N>::FRICTION_SCALE;
            (f.state_vector()[i], f.covariance_matrix()[(i, i)])
        }
        match self {
            Filter::EkfHarmonic4Friction(f) => Some(read(f)),
            Filter::EkfHarmonic6Friction(f) => Some(read(f)),
            Filter::EkfHarmonic8Friction(f) => Some(read(f)),
            Filter::EkfHarmonic10Friction(f) => Some(read(f)),
            Filter::EkfHarmonic12Friction(f) => Some(read(f)),
            _ => None,
        }
    }

    /// Checks that P is exactly symmetric (the update keeps it so).
    pub fn covariance_is_symmetric(&self) -> bool {
        delegate!(self, f => f.covariance_matrix() == &f.covariance_matrix().transpose())
    }

    /// Checks that P is positive definite (O(n^3): diagnostics and tests).
    pub fn covariance_is_positive_definite(&self) -> bool {
        delegate!(self, f => f.covariance_is_positive_definite())
    }

    /// f_ex predicted `horizon_s` ahead from the current state without further measurements,
    /// with its variance (N, N^2): the excitation model propagated alone. A random walk
    /// predicts the present value with a variance that grows linearly.
    pub fn forecast(&self, horizon_s: f64) -> (f64, f64) {
        delegate!(self, f => f.forecast(horizon_s))
    }

    /// [`Filter::forecast`] at the horizons `0, step_s, 2 step_s, ...`, one per element of
    /// `f_ex_n` (and of `var_f_ex_n2`, which must be as long): what an `ExcitationForecast`
    /// carries. Allocation-free.
    pub fn forecast_into(&self, step_s: f64, f_ex_n: &mut [f64], var_f_ex_n2: &mut [f64]) {
        debug_assert_eq!(f_ex_n.len(), var_f_ex_n2.len());
        delegate!(self, f => f.forecast_into(step_s, f_ex_n, var_f_ex_n2))
    }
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

    fn state(&self) -> &[f64] {
        delegate!(self, f => f.state())
    }

    fn covariance(&self) -> &[f64] {
        delegate!(self, f => f.covariance())
    }

    fn gain(&self) -> &[f64] {
        delegate!(self, f => f.gain())
    }

    fn reset(&mut self) {
        delegate!(self, f => f.reset())
    }

    fn health(&self) -> Result<(), HealthError> {
        delegate!(self, f => f.health())
    }
}
