//! The predict/update core shared by both filters, generic over the transition model.
//!
//! Measurement: y_k = z_k + sigma_k, H = [1 0 0 0 0 0 0], R = `r_z_m2` (paper eq. 14-15, both
//! filters). Process noise: Q_k = Ts diag(q), q the intensities of continuous white
//! noise on each state (units^2 per second), so the tuning holds at any sensor rate. This is the
//! paper's W Q W^T with W = Ts I (eq. 22) and Q = diag(q) / Ts, the covariance of white
//! noise of that intensity sampled at Ts.

use nalgebra::{SMatrix, SVector};
use wec_config::wec::SENSOR_PERIOD_RANGE_S;
use wec_config::{FilterKind, FilterTuning, WecConfig};
use wec_model::HydroTable;

use crate::{V, Z};

/// The state transition of one sensor period over an N-dimensional state: what distinguishes
/// the filters (KF or EKF, random-walk or harmonic excitation). The state always begins with
/// the heave states [z, v, q_r (4)]; the excitation model's states follow.
pub trait TransitionModel<const N: usize>: Sized {
    /// Which filter this model makes.
    const KIND: FilterKind;

    /// The model of a WEC at sensor period `ts_s` (already checked to be in range), with the
    /// tuning's excitation model and nonlinear options (already checked to hold their rules).
    fn build(
        wec: &WecConfig,
        hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError>;

    /// x_k^- = f(x_{k-1}^+, u_{k-1}) with u the generator force f_em in N, and writes the
    /// transition Jacobian F_{k-1} = df/dx at x_{k-1}^+ into `f` (its structural zeros, those
    /// outside [`jacobian_pattern`](Self::jacobian_pattern), may be left as they are). `f` is
    /// either zero or what the previous call wrote (the filter keeps it between steps), so
    /// entries that do not depend on the state need only be written when it is zero.
    fn transition(
        &self,
        x: &SVector<f64, N>,
        u_n: f64,
        f: &mut SMatrix<f64, N, N>,
    ) -> SVector<f64, N>;

    /// Where F may be non-zero (`pattern[i][j]`: F_ij). The covariance propagation skips the
    /// structural zeros; the default is a dense F.
    fn jacobian_pattern(&self) -> [[bool; N]; N] {
        [[true; N]; N]
    }

    /// P <- F P F^T for a symmetric P, in place, when the model knows a faster way than the
    /// generic sparse product over [`jacobian_pattern`](Self::jacobian_pattern); returns
    /// whether it did (`false`: the generic product is used). `FUSED`: whether the products
    /// are summed with fused multiply-adds (the step's copies on FMA hardware).
    #[inline]
    fn propagate_covariance<const FUSED: bool>(
        &self,
        _p: &mut SMatrix<f64, N, N>,
        _f: &SMatrix<f64, N, N>,
    ) -> bool {
        false
    }

    /// Sees the covariance before each prediction (a model whose law depends on the filter's
    /// own uncertainty; the default ignores it).
    #[inline(always)]
    fn observe_covariance(&mut self, _p: &SMatrix<f64, N, N>) {}

    /// Moves the model's state frame on by one period, after each prediction.
    ///
    /// A model may carry some states in a frame that changes from step to step (the harmonic
    /// models carry each oscillator pair in a frame that turns with it, so the pairs' block of
    /// F is the identity: docs/model.md section 9.8). Every other method then takes and gives
    /// x and P in the current frame; H = e_z and the diagonal Q must be the same in every
    /// frame. The default is the fixed frame.
    #[inline]
    fn advance_frame(&mut self) {}

    /// Back to the initial frame (the filter is initialised or reset, P = P0).
    fn reset_frame(&mut self) {}

    /// x and P in the fixed (physical) frame, from the current frame's (diagnostics and
    /// tests; the default: the frame is fixed).
    fn to_physical(&self, _x: &mut SVector<f64, N>, _p: &mut SMatrix<f64, N, N>) {}

    /// Diagonal of the discrete process noise Q_k (Ts times the intensities).
    fn process_noise(&self) -> SVector<f64, N>;

    /// The state before the first measurement (which then sets z); the default is zero.
    /// A parameter the filter estimates starts at its nominal value here.
    fn initial_state(&self) -> SVector<f64, N> {
        SVector::zeros()
    }

    /// The state that describes the device rather than the sea (a friction scale), which a reset
    /// keeps ([`StateEstimator::reset`]); the default: none.
    fn device_state(&self) -> Option<usize> {
        None
    }

    /// Keeps the state within what the model allows, after each measurement update (a
    /// parameter that cannot be negative); the default allows everything.
    #[inline(always)]
    fn constrain(&self, _x: &mut SVector<f64, N>) {}

    /// Diagonal of the initial covariance P0.
    fn initial_variances(&self) -> SVector<f64, N>;

    /// f_ex (N) and its variance (N^2) from the state and covariance.
    fn excitation(&self, x: &SVector<f64, N>, p: &SMatrix<f64, N, N>) -> (f64, f64);

    /// The name of state `index` (for diagnostics).
    fn state_name(index: usize) -> &'static str;

    /// f_ex `horizon_s` ahead of the state (x, P) without measurements, and its variance: the
    /// excitation model propagated alone (`ts_s` the sensor period).
    fn forecast(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        horizon_s: f64,
        ts_s: f64,
    ) -> (f64, f64);

    /// [`forecast`](Self::forecast) at the horizons 0, `step_s`, 2 `step_s`, ..., one per
    /// element of `mean` and `var` (as long as each other), when the model knows a faster way
    /// than one forecast per horizon.
    #[inline]
    fn forecast_into(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        step_s: f64,
        ts_s: f64,
        mean: &mut [f64],
        var: &mut [f64],
    ) {
        for (j, (m, v)) in mean.iter_mut().zip(var.iter_mut()).enumerate() {
            (*m, *v) = self.forecast(x, p, j as f64 * step_s, ts_s);
        }
    }
}

/// The non-zero columns of each row of F, for the covariance propagation.
#[derive(Debug, Clone, PartialEq)]
struct Sparsity<const N: usize> {
    cols: [[u8; N]; N],
    len: [u8; N],
}

impl<const N: usize> Sparsity<N> {
    fn new(pattern: &[[bool; N]; N]) -> Self {
        let mut s = Self {
            cols: [[0; N]; N],
            len: [0; N],
        };
        for (i, row) in pattern.iter().enumerate() {
            for (j, &nz) in row.iter().enumerate() {
                if nz {
                    s.cols[i][s.len[i] as usize] = j as u8;
                    s.len[i] += 1;
                }
            }
        }
        s
    }

    /// Number of structural non-zeros of F.
    #[cfg(test)]
    fn non_zeros(&self) -> usize {
        self.len.iter().map(|&n| n as usize).sum()
    }

    /// X F^T: column i is the sum over the non-zero F_ik of F_ik X[:, k] (contiguous columns).
    #[inline]
    fn times_f_transpose(
        &self,
        x: &SMatrix<f64, N, N>,
        f: &SMatrix<f64, N, N>,
    ) -> SMatrix<f64, N, N> {
        let mut out = SMatrix::<f64, N, N>::zeros();
        for i in 0..N {
            let mut col = SVector::<f64, N>::zeros();
            for &k in &self.cols[i][..self.len[i] as usize] {
                let k = k as usize;
                col.axpy(f[(i, k)], &x.column(k), 1.0);
            }
            out.set_column(i, &col);
        }
        out
    }

    /// F P F^T for a symmetric P: with G(X) = X F^T, G(P) = (F P)^T and G(F P) = F P F^T.
    #[inline]
    fn propagate(&self, p: &SMatrix<f64, N, N>, f: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        let fp = self.times_f_transpose(p, f).transpose();
        self.times_f_transpose(&fp, f)
    }
}

/// The outcome of one measurement update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// y_k - H x_k^-, m.
    pub innovation_m: f64,
    /// S = H P^- H^T + R, m^2.
    pub innovation_variance_m2: f64,
    /// Normalised innovation squared, innovation^2 / S (chi-square with 1 degree of freedom for a
    /// consistent filter).
    pub nis: f64,
    /// Whether the measurement was used. It is not when the NIS exceeds the gate, or when the
    /// measurement or S is not finite (the state and covariance then stay the prediction).
    pub applied: bool,
}

/// The quantities a controller uses, with their variances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// f_ex, N.
    pub excitation_force_n: f64,
    /// Variance of f_ex, N^2.
    pub excitation_force_var_n2: f64,
    /// v, m/s.
    pub heave_velocity_mps: f64,
    /// Variance of v, m^2/s^2.
    pub heave_velocity_var_m2ps2: f64,
    /// z, m.
    pub heave_displacement_m: f64,
    /// Variance of z, m^2.
    pub heave_displacement_var_m2: f64,
    /// True during the initial transient: until sqrt(P[f_ex]) is below `converged_std_f_ex_n`
    /// and has changed by at most `settle_relative_change` over one `settle_window_s`.
    pub converging: bool,
}

/// A filter that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The sensor period is outside the supported range.
    #[error("sensor period Ts = {ts_s} s: must be a finite number of s within {min} ..= {max}", min = SENSOR_PERIOD_RANGE_S.0, max = SENSOR_PERIOD_RANGE_S.1)]
    SamplePeriod { ts_s: f64 },
    /// A tuning value breaks its rule (a tuning loaded through `wec_config` never does).
    #[error("filter tuning: `{key}` = {value}: {rule}")]
    Tuning {
        key: String,
        value: f64,
        rule: &'static str,
    },
    /// The tuning asks for a model this filter type is not (e.g. a harmonic tuning given to the
    /// random-walk EKF type): build through [`crate::Filter::new`], which picks the type.
    #[error("filter tuning: {0}")]
    Model(String),
    /// The model's discretisation is not finite (a WEC configuration that was not validated).
    #[error("the discretised model of the WEC has a non-finite entry: check the WEC configuration")]
    NonFiniteModel,
}

/// A filter whose state or covariance can no longer be trusted: reset it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum HealthError {
    /// A state is NaN or infinite (a non-finite input, or a diverged filter).
    #[error("state {name} (x[{index}]) is not finite: {value}")]
    NonFiniteState {
        index: usize,
        name: &'static str,
        value: f64,
    },
    /// A covariance entry is NaN or infinite.
    #[error("covariance P[{row}][{col}] is not finite: {value}")]
    NonFiniteCovariance { row: usize, col: usize, value: f64 },
    /// A variance is not positive: P has lost positive definiteness.
    #[error("variance of {name} (P[{index}][{index}]) is not positive: {value}")]
    NonPositiveVariance {
        index: usize,
        name: &'static str,
        value: f64,
    },
}

/// The interface the evaluation tool and the real-time daemon share.
///
/// Per sample k: [`predict`](Self::predict) with f_em of sample k-1, then
/// [`update`](Self::update) with z of sample k, then read [`estimate`](Self::estimate).
pub trait StateEstimator {
    /// Which filter this is.
    fn kind(&self) -> FilterKind;
    /// The sensor period Ts the filter was built for, s.
    fn sample_period_s(&self) -> f64;
    /// Time update over one sensor period with the previous generator force sample
    /// f_em_{k-1} (N). Does nothing before the first measurement has initialised the filter.
    fn predict(&mut self, f_em_prev_n: f64);
    /// Measurement update with the displacement z_k (m). The update is skipped
    /// (`applied == false`) when the NIS exceeds `nis_gate`; `f64::INFINITY` disables the gate.
    fn update(&mut self, z_m: f64, nis_gate: f64) -> Update;
    /// The current estimate of f_ex, v and z.
    fn estimate(&self) -> Estimate;
    /// The state x = [z, v, q_r (4), excitation states...] (the model's dimension), in the
    /// model's current frame (the harmonic models' pairs turn with their frame:
    /// [`Kalman::physical_state`]); the heave states are the same in every frame.
    fn state(&self) -> &[f64];
    /// The covariance P, column by column (in the state's frame, as [`state`](Self::state)).
    fn covariance(&self) -> &[f64];
    /// The gain K of the last update (zero before the first).
    fn gain(&self) -> &[f64];
    /// Back to the state before the first sample: x = 0, P = P0, converging. What the filter has
    /// learnt of the device and its sensors is kept: a state the model names as the device's
    /// ([`TransitionModel::device_state`], the friction scale) with its variance, and the
    /// sensor-noise scale; a gap in the data does not change the device.
    fn reset(&mut self);
    /// Checks that the state and the covariance are finite and the variances positive.
    fn health(&self) -> Result<(), HealthError>;
}

/// Tracks whether sqrt(P[f_ex]) has settled (the "converging" flag). Latches once settled until
/// the filter is reset.
#[derive(Debug, Clone, PartialEq)]
struct Settling {
    threshold_std_n: f64,
    relative_change: f64,
    window_samples: u32,
    count: u32,
    window_start_std_n: f64,
    converged: bool,
}

impl Settling {
    fn new(tuning: &FilterTuning, ts_s: f64) -> Self {
        Self {
            threshold_std_n: tuning.converged_std_f_ex_n,
            relative_change: tuning.settle_relative_change,
            window_samples: ((tuning.settle_window_s / ts_s).round() as u32).max(1),
            count: 0,
            window_start_std_n: f64::INFINITY,
            converged: false,
        }
    }

    fn reset(&mut self) {
        self.count = 0;
        self.window_start_std_n = f64::INFINITY;
        self.converged = false;
    }

    #[inline]
    fn observe(&mut self, std_n: f64) {
        if self.converged {
            return;
        }
        if self.count == 0 {
            self.window_start_std_n = std_n;
        }
        self.count += 1;
        if self.count >= self.window_samples {
            self.count = 0;
            self.converged = std_n < self.threshold_std_n
                && (std_n - self.window_start_std_n).abs() <= self.relative_change * std_n;
        }
    }
}

/// The sensor-noise scale lambda matched to the innovations (`noise_adaptation` in the tuning):
/// for a consistent filter E[e^2] = P^-[z][z] + R, so the noise the innovations show is
/// mean(e^2) - mean(P^-[z][z]), and lambda is that over the configured R.
///
/// The innovations hold the states' errors too until the estimate has converged, so they are
/// used from the first converged update on. Before that, lambda comes from the z sensor alone
/// (docs/model.md section 9.10): it starts at `max_scale`, the noisiest sensors the
/// configuration allows, so that the first samples are trusted least, and after
/// [`FIRST_ESTIMATE_DIFFERENCES`] second differences of consecutive samples
/// d_k = z_k - 2 z_k-1 + z_k-2 it becomes their mean square over 6 R (for white noise
/// E[d^2] = 6 R; the motion adds Ts^2 dv/dt, about 1e-6 m at 1 kHz against the noise's 1e-3 m).
#[derive(Debug, Clone, Copy, PartialEq)]
struct NoiseAdapter {
    /// Ts / time constant: the weight of each new update in the means.
    alpha: f64,
    min_scale: f64,
    max_scale: f64,
    /// Whether the means hold anything (they start at the first converged update).
    started: bool,
    mean_innovation2_m2: f64,
    mean_prior_var_z_m2: f64,
    scale: f64,
    /// The first estimate from the second differences: their count and sum of squares, the
    /// last two z, and how many consecutive samples those are (0 ..= 2). Done once the count
    /// is reached or the means have started.
    first_done: bool,
    differences: u32,
    sum_d2_m2: f64,
    last_z_m: [f64; 2],
    run: u8,
}

/// Second differences of z that give lambda's first value: the mean square of 100 of them is
/// within about 20 % (one sd) of 6 R; the innovations refine it from the first converged
/// update on. 0.1 s at 1 kHz, 1 s at 100 Hz.
pub const FIRST_ESTIMATE_DIFFERENCES: u32 = 100;

impl NoiseAdapter {
    fn new(a: &wec_config::estimator::NoiseAdaptation, ts_s: f64) -> Self {
        Self {
            alpha: (ts_s / a.time_constant_s).min(1.0),
            min_scale: a.min_scale,
            max_scale: a.max_scale,
            started: false,
            mean_innovation2_m2: 0.0,
            mean_prior_var_z_m2: 0.0,
            scale: a.max_scale,
            first_done: false,
            differences: 0,
            sum_d2_m2: 0.0,
            last_z_m: [0.0; 2],
            run: 0,
        }
    }

    /// The means start again (from the current lambda, which is kept), and so do the runs of
    /// consecutive samples.
    fn restart(&mut self) {
        self.started = false;
        self.run = 0;
    }

    /// Before the first estimate: one measurement, `follows` whether it is the sample right
    /// after the one before. Returns lambda when this one completes the estimate.
    #[inline]
    fn observe_measurement(&mut self, z_m: f64, follows: bool, r0_m2: f64) -> Option<f64> {
        if !z_m.is_finite() {
            self.run = 0;
            return None;
        }
        if !follows {
            self.run = 0;
        }
        if self.run == 2 {
            let d2 = z_m - 2.0 * self.last_z_m[0] + self.last_z_m[1];
            self.sum_d2_m2 += d2 * d2;
            self.differences += 1;
        }
        self.last_z_m = [z_m, self.last_z_m[0]];
        self.run = (self.run + 1).min(2);
        if self.differences < FIRST_ESTIMATE_DIFFERENCES {
            return None;
        }
        self.first_done = true;
        let noise = self.sum_d2_m2 / (6.0 * f64::from(self.differences) * r0_m2);
        // NaN-safe, as below
        self.scale = noise.max(self.min_scale).min(self.max_scale);
        Some(self.scale)
    }

    /// One update's innovation^2 and prior P[z][z]; the new lambda for the configured R.
    #[inline]
    fn observe(&mut self, innovation2_m2: f64, prior_var_z_m2: f64, r0_m2: f64) -> f64 {
        if !self.started {
            // the means start where the current lambda puts them
            self.started = true;
            self.first_done = true;
            self.mean_innovation2_m2 = prior_var_z_m2 + self.scale * r0_m2;
            self.mean_prior_var_z_m2 = prior_var_z_m2;
        }
        self.mean_innovation2_m2 += self.alpha * (innovation2_m2 - self.mean_innovation2_m2);
        self.mean_prior_var_z_m2 += self.alpha * (prior_var_z_m2 - self.mean_prior_var_z_m2);
        let noise = (self.mean_innovation2_m2 - self.mean_prior_var_z_m2) / r0_m2;
        // NaN-safe: a NaN noise keeps the bound below
        self.scale = noise.max(self.min_scale).min(self.max_scale);
        self.scale
    }
}

/// The Kalman filter over a transition model: state, covariance, tuning and the one
/// predict/update core of every filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Kalman<M, const N: usize> {
    model: M,
    ts_s: f64,
    /// Diagonal of the discrete process noise Q_k = Ts diag(q).
    q: SVector<f64, N>,
    r_m2: f64,
    /// The configured R and q_v Ts (`q` and `r_m2` are lambda times them under adaptation).
    r0_m2: f64,
    q_v0: f64,
    adapter: Option<NoiseAdapter>,
    /// The device's state and its variance, kept through a reset for the next initialisation.
    kept_device: Option<(f64, f64)>,
    /// Diagonal of P0.
    p0: SVector<f64, N>,
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    /// The transition Jacobian of the last prediction (its structural zeros stay zero).
    f: SMatrix<f64, N, N>,
    k: SVector<f64, N>,
    initialised: bool,
    settling: Settling,
    sparsity: Sparsity<N>,
    /// f_ex and its variance after the last update (`None` after a prediction).
    excitation: Option<(f64, f64)>,
    /// Predictions since the last update (1: this update's sample follows the last one).
    predictions_since_update: u32,
}

fn check_tuning(t: &FilterTuning) -> Result<(), BuildError> {
    let bad = |key: &str, value: f64, rule| {
        Err(BuildError::Tuning {
            key: key.to_string(),
            value,
            rule,
        })
    };
    const POSITIVE: &str = "must be a finite number > 0";
    for (key, value) in t.named_q().into_iter().chain(t.named_p0()).chain([
        ("r_z_m2", t.r_z_m2),
        ("converged_std_f_ex_n", t.converged_std_f_ex_n),
        ("settle_window_s", t.settle_window_s),
        ("settle_relative_change", t.settle_relative_change),
    ]) {
        if !(value.is_finite() && value > 0.0) {
            return bad(key, value, POSITIVE);
        }
    }
    Ok(())
}

impl<M: TransitionModel<N>, const N: usize> Kalman<M, N> {
    /// A filter for one WEC (its parameters and its floater's hydrodynamic table, which the
    /// harmonic models read the excitation coefficients from) at sensor period `ts_s`, tuned by
    /// `tuning`.
    pub fn new(
        wec: &WecConfig,
        hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        let (lo, hi) = SENSOR_PERIOD_RANGE_S;
        if !(ts_s.is_finite() && (lo..=hi).contains(&ts_s)) {
            return Err(BuildError::SamplePeriod { ts_s });
        }
        check_tuning(tuning)?;
        let model = M::build(wec, hydro, tuning, ts_s)?;
        let mut f = SMatrix::<f64, N, N>::zeros();
        let probe = model.transition(&SVector::zeros(), 0.0, &mut f);
        if !(probe.iter().all(|x| x.is_finite()) && f.iter().all(|x| x.is_finite())) {
            return Err(BuildError::NonFiniteModel);
        }
        let p0 = model.initial_variances();
        let mut q = model.process_noise();
        let q_v0 = q[V];
        let adapter = tuning
            .noise_adaptation
            .as_ref()
            .map(|a| NoiseAdapter::new(a, ts_s));
        // R and q_v start at lambda's start (1 without adaptation)
        let scale = adapter.as_ref().map_or(1.0, |a| a.scale);
        q[V] = scale * q_v0;
        Ok(Self {
            ts_s,
            q,
            r_m2: scale * tuning.r_z_m2,
            r0_m2: tuning.r_z_m2,
            q_v0,
            adapter,
            kept_device: None,
            p0,
            x: SVector::zeros(),
            p: SMatrix::from_diagonal(&p0),
            f,
            k: SVector::zeros(),
            initialised: false,
            settling: Settling::new(tuning, ts_s),
            sparsity: Sparsity::new(&model.jacobian_pattern()),
            excitation: None,
            predictions_since_update: 0,
            model,
        })
    }

    /// The sensor-noise scale lambda now: 1 without `noise_adaptation` (R and q_v are lambda
    /// times the configured).
    pub fn noise_scale(&self) -> f64 {
        self.adapter.map_or(1.0, |a| a.scale)
    }

    /// The transition model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The state vector.
    pub fn state_vector(&self) -> &SVector<f64, N> {
        &self.x
    }

    /// The covariance matrix.
    pub fn covariance_matrix(&self) -> &SMatrix<f64, N, N> {
        &self.p
    }

    /// The gain of the last update.
    pub fn gain_vector(&self) -> &SVector<f64, N> {
        &self.k
    }

    /// Whether a measurement has initialised the filter since construction or reset.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Checks that P is positive definite (a Cholesky factorisation; O(n^3), for diagnostics
    /// and tests rather than every sample).
    pub fn covariance_is_positive_definite(&self) -> bool {
        self.p.cholesky().is_some()
    }

    /// f_ex predicted `horizon_s` ahead without further measurements, and its variance
    /// (N, N^2).
    pub fn forecast(&self, horizon_s: f64) -> (f64, f64) {
        self.model.forecast(&self.x, &self.p, horizon_s, self.ts_s)
    }

    /// [`forecast`](Self::forecast) at the horizons 0, `step_s`, 2 `step_s`, ..., one per
    /// element of `mean` and `var` (as long as each other). Allocation-free.
    pub fn forecast_into(&self, step_s: f64, mean: &mut [f64], var: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if crate::kernels::wide_vectors() {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time just above).
            unsafe { self.forecast_wide(step_s, mean, var) };
            return;
        }
        self.model
            .forecast_into(&self.x, &self.p, step_s, self.ts_s, mean, var)
    }

    /// [`forecast_into`](Self::forecast_into) compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn forecast_wide(&self, step_s: f64, mean: &mut [f64], var: &mut [f64]) {
        self.model
            .forecast_into(&self.x, &self.p, step_s, self.ts_s, mean, var)
    }

    /// The state and covariance in the fixed frame (the harmonic models carry their pairs in
    /// a turning frame: [`TransitionModel::advance_frame`]).
    pub fn physical_state(&self) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let (mut x, mut p) = (self.x, self.p);
        self.model.to_physical(&mut x, &mut p);
        (x, p)
    }

    /// Computes f_ex and its variance, keeps them for `estimate`, and feeds the settling flag.
    #[inline(always)]
    fn observe_excitation(&mut self) {
        let e = self.model.excitation(&self.x, &self.p);
        self.excitation = Some(e);
        self.settling.observe(e.1.max(0.0).sqrt());
    }

    /// The first measurement: z from it, the other states zero, P = P0 with the z variance
    /// replaced by R (the measurement is all that is known of z).
    fn initialise(&mut self, z_m: f64) -> Update {
        self.x = self.model.initial_state();
        self.x[Z] = z_m;
        self.p = SMatrix::from_diagonal(&self.p0);
        self.p[(Z, Z)] = self.r_m2;
        if let (Some(i), Some((value, var))) = (self.model.device_state(), self.kept_device.take())
        {
            self.x[i] = value;
            self.p[(i, i)] = var;
        }
        self.k = SVector::zeros();
        self.k[Z] = 1.0;
        self.initialised = true;
        self.model.reset_frame();
        self.observe_excitation();
        Update {
            innovation_m: 0.0,
            innovation_variance_m2: self.r_m2,
            nis: 0.0,
            applied: true,
        }
    }
}

/// The step itself, and its copies compiled for wider vectors (the same operations in the same
/// order, so the same numbers to the last bit: [`crate::kernels::wide_vectors`]).
impl<M: TransitionModel<N>, const N: usize> Kalman<M, N> {
    #[inline(always)]
    fn predict_step<const FUSED: bool>(&mut self, f_em_prev_n: f64) {
        if !self.initialised {
            return;
        }
        // x_k^- = f(x_{k-1}^+, u_{k-1}) (eq. 18, 23); P_k^- = F P F^T + Q (eq. 16, 22).
        self.model.observe_covariance(&self.p);
        self.x = self.model.transition(&self.x, f_em_prev_n, &mut self.f);
        if !self
            .model
            .propagate_covariance::<FUSED>(&mut self.p, &self.f)
        {
            self.p = self.sparsity.propagate(&self.p, &self.f);
        }
        for i in 0..N {
            self.p[(i, i)] += self.q[i];
        }
        self.model.advance_frame();
        self.excitation = None;
        self.predictions_since_update = self.predictions_since_update.saturating_add(1);
    }

    #[inline(always)]
    fn update_step(&mut self, z_m: f64, nis_gate: f64) -> Update {
        if !self.initialised {
            if !z_m.is_finite() {
                return Update {
                    innovation_m: f64::NAN,
                    innovation_variance_m2: f64::NAN,
                    nis: f64::NAN,
                    applied: false,
                };
            }
            return self.initialise(z_m);
        }
        let follows = self.predictions_since_update == 1;
        self.predictions_since_update = 0;
        // H = e_z: H P^- H^T = P[z][z], P^- H^T = column z (eq. 17, 24).
        let innovation = z_m - self.x[Z];
        let prior_var_z = self.p[(Z, Z)];
        let s = prior_var_z + self.r_m2;
        let nis = innovation * innovation / s;
        let applied = nis.is_finite() && s > 0.0 && nis <= nis_gate;
        // lambda for the next step (this update keeps the S it was gated with): from the
        // innovations once converged, before that its first value from the sensor alone
        let scale = match &mut self.adapter {
            Some(a) if applied && self.settling.converged => {
                Some(a.observe(innovation * innovation, prior_var_z, self.r0_m2))
            }
            Some(a) if !a.first_done => a.observe_measurement(z_m, follows, self.r0_m2),
            _ => None,
        };
        if let Some(scale) = scale {
            self.r_m2 = scale * self.r0_m2;
            self.q[V] = scale * self.q_v0;
        }
        if applied {
            // Plain arrays rather than nalgebra's iterators: the loops vectorise.
            let ph: [f64; N] = *crate::kernels::column(self.p.as_slice(), Z);
            let mut k = [0.0; N];
            for (ki, &phi) in k.iter_mut().zip(&ph) {
                *ki = phi / s;
            }
            self.k = SVector::from(k);
            // x^+ = x^- + K (y - H x^-) (eq. 19, 25).
            let x: &mut [f64; N] = self.x.as_mut_slice().try_into().expect("N states");
            crate::kernels::axpy::<false, N>(x, innovation, &k);
            self.model.constrain(&mut self.x);
            // Joseph form P^+ = (I - K H) P^- (I - K H)^T + K R K^T (eq. 20, 26 in a stable
            // form). With H = e_z, I - K H is a rank-one correction of I, and the product is
            //   P^+_ij = P_ij - K_i P_zj - P_iz K_j + (P_zz + R) K_i K_j
            //          = P_ij + (K_i b_j + b_i K_j),   b = (S / 2) K - P[:, z],
            // the dense form's products in O(n^2). Each entry's two products are the same two
            // in P^+_ji, added in either order, so P stays exactly symmetric without a mirror,
            // and each column is one contiguous pass.
            let mut b = [0.0; N];
            for (bi, (&ki, &phi)) in b.iter_mut().zip(k.iter().zip(ph.iter())) {
                *bi = 0.5 * s * ki - phi;
            }
            let pd = self.p.as_mut_slice(); // column-major
            for j in 0..N {
                let (kj, bj) = (k[j], b[j]);
                let col = &mut pd[j * N..j * N + N];
                for ((c, &ki), &bi) in col.iter_mut().zip(&k).zip(&b) {
                    *c += ki * bj + bi * kj;
                }
            }
        }
        self.observe_excitation();
        Update {
            innovation_m: innovation,
            innovation_variance_m2: s,
            nis,
            applied,
        }
    }

    /// [`predict_step`](Self::predict_step) compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn predict_wide(&mut self, f_em_prev_n: f64) {
        self.predict_step::<true>(f_em_prev_n)
    }

    /// [`update_step`](Self::update_step) compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn update_wide(&mut self, z_m: f64, nis_gate: f64) -> Update {
        self.update_step(z_m, nis_gate)
    }
}

impl<M: TransitionModel<N>, const N: usize> StateEstimator for Kalman<M, N> {
    fn kind(&self) -> FilterKind {
        M::KIND
    }

    fn sample_period_s(&self) -> f64 {
        self.ts_s
    }

    #[inline]
    fn predict(&mut self, f_em_prev_n: f64) {
        #[cfg(target_arch = "x86_64")]
        if crate::kernels::wide_vectors() {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time just above).
            unsafe { self.predict_wide(f_em_prev_n) };
            return;
        }
        self.predict_step::<{ crate::kernels::BASELINE_FUSED }>(f_em_prev_n)
    }

    #[inline]
    fn update(&mut self, z_m: f64, nis_gate: f64) -> Update {
        #[cfg(target_arch = "x86_64")]
        if crate::kernels::wide_vectors() {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time just above).
            return unsafe { self.update_wide(z_m, nis_gate) };
        }
        self.update_step(z_m, nis_gate)
    }

    fn estimate(&self) -> Estimate {
        let (f_ex, f_ex_var) = self
            .excitation
            .unwrap_or_else(|| self.model.excitation(&self.x, &self.p));
        Estimate {
            excitation_force_n: f_ex,
            excitation_force_var_n2: f_ex_var,
            heave_velocity_mps: self.x[V],
            heave_velocity_var_m2ps2: self.p[(V, V)],
            heave_displacement_m: self.x[Z],
            heave_displacement_var_m2: self.p[(Z, Z)],
            converging: !self.settling.converged,
        }
    }

    fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    fn covariance(&self) -> &[f64] {
        self.p.as_slice()
    }

    fn gain(&self) -> &[f64] {
        self.k.as_slice()
    }

    fn reset(&mut self) {
        if let Some(i) = self.model.device_state()
            && self.initialised
        {
            let (value, var) = (self.x[i], self.p[(i, i)]);
            // a reset after a divergence keeps nothing that is not a number
            if value.is_finite() && var.is_finite() && var > 0.0 {
                self.kept_device = Some((value, var));
            }
        }
        self.x = SVector::zeros();
        self.p = SMatrix::from_diagonal(&self.p0);
        self.k = SVector::zeros();
        self.initialised = false;
        self.predictions_since_update = 0;
        // lambda (and the R and q_v it scales) is kept; its means start again
        if let Some(a) = &mut self.adapter {
            a.restart();
        }
        self.settling.reset();
        self.model.reset_frame();
        self.excitation = None;
    }

    fn health(&self) -> Result<(), HealthError> {
        // Checked on every step: first without a branch per entry (`all_finite`, vectorised),
        // then, only if something is wrong, entry by entry for the error's details.
        let variances_positive = (0..N).fold(true, |ok, i| ok & (self.p[(i, i)] > 0.0));
        if variances_positive
            && crate::kernels::all_finite(self.x.as_slice())
            && crate::kernels::all_finite(self.p.as_slice())
        {
            return Ok(());
        }
        if let Some((index, &value)) = self.x.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            let name = M::state_name(index);
            return Err(HealthError::NonFiniteState { index, name, value });
        }
        for col in 0..N {
            for row in 0..N {
                let value = self.p[(row, col)];
                if !value.is_finite() {
                    return Err(HealthError::NonFiniteCovariance { row, col, value });
                }
            }
        }
        for index in 0..N {
            let value = self.p[(index, index)];
            if value <= 0.0 {
                let name = M::state_name(index);
                return Err(HealthError::NonPositiveVariance { index, name, value });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
impl<M, const N: usize> Kalman<M, N> {
    /// Overwrites the state (tests of the health check).
    pub(crate) fn state_mut(&mut self) -> &mut SVector<f64, N> {
        self.excitation = None;
        &mut self.x
    }

    /// Overwrites the covariance (tests of the health check).
    pub(crate) fn covariance_mut(&mut self) -> &mut SMatrix<f64, N, N> {
        self.excitation = None;
        &mut self.p
    }

    /// The model, to change (tests of the harmonic models' frame).
    pub(crate) fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ekf, F_EX, Kf, StateMatrix, StateVector};
    use wec_config::EstimatorConfig;

    fn ekf() -> Ekf {
        let wec = WecConfig::default();
        let rw = EstimatorConfig::random_walk();
        Ekf::new(&wec, &HydroTable::default(), &rw.ekf, 1e-3).unwrap()
    }

    #[test]
    fn sparse_propagation_equals_dense() {
        let wec = WecConfig::default();
        let rw = EstimatorConfig::random_walk();
        let mut kf = Kf::new(&wec, &HydroTable::default(), &rw.kf, 1e-3).unwrap();
        let mut ekf = ekf();
        // A full symmetric positive definite P.
        let m = StateMatrix::from_fn(|i, j| ((i * 7 + j) as f64 * 0.37).sin());
        let p = m * m.transpose() + StateMatrix::identity();
        let x = StateVector::from([0.3, -0.4, 0.1, -0.2, 0.05, 0.0, 2e4]);
        for (s, f) in [
            (&ekf.sparsity, {
                let mut f = StateMatrix::zeros();
                ekf.model.transition(&x, 1e3, &mut f);
                f
            }),
            (&kf.sparsity, {
                let mut f = StateMatrix::zeros();
                kf.model.transition(&x, 1e3, &mut f);
                f
            }),
        ] {
            let want = f * p * f.transpose();
            let got = s.propagate(&p, &f);
            assert!((got - want).abs().max() < 1e-12 * want.abs().max());
        }
        // The EKF's pattern is sparse (30 of 49), the KF's A_l has a sparse f_ex row.
        assert_eq!(ekf.sparsity.non_zeros(), 30);
        assert_eq!(kf.sparsity.len[F_EX], 1);
        ekf.reset();
        kf.reset();
    }

    #[test]
    fn joseph_update_equals_the_textbook_update_and_is_symmetric() {
        let mut f = ekf();
        f.update(0.0, f64::INFINITY);
        let m = StateMatrix::from_fn(|i, j| ((i * 5 + j * 3) as f64 * 0.71).cos());
        let p = m * m.transpose() + StateMatrix::identity() * 0.1;
        *f.covariance_mut() = p;
        let r = f.r_m2;
        let upd = f.update(0.01, f64::INFINITY);
        assert!(upd.applied);
        let h = StateVector::from([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let k = p * h / (p[(0, 0)] + r);
        let a = StateMatrix::identity() - k * h.transpose();
        let joseph = a * p * a.transpose() + k * k.transpose() * r;
        assert!((f.p - joseph).abs().max() < 1e-12);
        assert_eq!(f.p, f.p.transpose());
        assert!((f.k - k).abs().max() < 1e-15);
    }

    #[test]
    fn health_names_the_broken_entry() {
        let mut f = ekf();
        assert!(f.health().is_ok());
        f.state_mut()[F_EX] = f64::INFINITY;
        assert_eq!(
            f.health().unwrap_err().to_string(),
            "state f_ex (x[6]) is not finite: inf"
        );
        f.reset();
        f.covariance_mut()[(2, 4)] = f64::NAN;
        assert!(matches!(
            f.health(),
            Err(HealthError::NonFiniteCovariance { row: 2, col: 4, .. })
        ));
        f.reset();
        f.covariance_mut()[(1, 1)] = -1.0;
        assert_eq!(
            f.health().unwrap_err().to_string(),
            "variance of v (P[1][1]) is not positive: -1"
        );
        f.reset();
        assert!(f.health().is_ok());
    }

    #[test]
    fn first_measurement_initialises_z_and_predict_waits_for_it() {
        let mut f = ekf();
        f.predict(5e4);
        assert_eq!(
            *f.state_vector(),
            StateVector::zeros(),
            "no prediction before the first sample"
        );
        assert!(!f.is_initialised());
        let upd = f.update(0.42, 25.0);
        assert!(upd.applied && upd.nis == 0.0);
        assert!(f.is_initialised());
        assert_eq!(f.state_vector()[Z], 0.42);
        assert_eq!(f.covariance_matrix()[(Z, Z)], f.r_m2);
        assert_eq!(f.covariance_matrix()[(F_EX, F_EX)], f.p0[F_EX]);
        let x0 = *f.state_vector();
        f.predict(5e4);
        let mut jac = StateMatrix::zeros();
        assert_eq!(*f.state_vector(), f.model.transition(&x0, 5e4, &mut jac));
        assert!(f.state_vector()[V] != 0.0);
    }

    /// The AVX2 copy of the step computes the baseline's fused variant's numbers to the last bit
    /// (the same fused multiply-adds, correctly rounded in either, and no reordering), and the
    /// unfused variant's to rounding, for the random-walk EKF and the shipped harmonic filters.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_wide_step_equals_the_baseline_step_bit_for_bit() {
        use crate::harmonic::{HarmonicEkfModel, HarmonicKfModel};
        if !crate::kernels::wide_vectors() {
            eprintln!("this CPU has no AVX2: nothing to compare");
            return;
        }
        fn compare<M: TransitionModel<N> + Clone, const N: usize>(mut a: Kalman<M, N>) {
            let (mut b, mut unfused) = (a.clone(), a.clone());
            let mut u_prev = 0.0;
            for k in 0..3000 {
                let t = k as f64 * 1e-3;
                let z = 0.8 * (0.6 * t).sin() + 0.3 * (1.3 * t + 1.0).sin();
                a.predict_step::<true>(u_prev);
                unfused.predict_step::<false>(u_prev);
                // SAFETY: wide_vectors() said the CPU has AVX2 and FMA.
                unsafe { b.predict_wide(u_prev) };
                let ua = a.update_step(z, 25.0);
                unfused.update_step(z, 25.0);
                // SAFETY: as above.
                let ub = unsafe { b.update_wide(z, 25.0) };
                assert_eq!(ua, ub, "step {k}");
                assert_eq!(a.x, b.x, "step {k}");
                assert_eq!(a.p, b.p, "step {k}");
                u_prev = -13_000.0 * 0.5 * (0.6 * t).cos();
            }
            // Roundings apart: relative to each state's own scale (its standard deviation).
            for i in 0..N {
                let scale = a.p[(i, i)].sqrt();
                let dx = (a.x[i] - unfused.x[i]).abs();
                assert!(dx <= 1e-6 * scale, "x[{i}]: {} vs {}", a.x[i], unfused.x[i]);
                let dp = (a.p[(i, i)] - unfused.p[(i, i)]).abs();
                assert!(dp <= 1e-9 * a.p[(i, i)], "P[{i}][{i}]");
            }
        }
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let est = EstimatorConfig::default();
        compare(ekf());
        // the shipped EKF (12 oscillators and the friction scale), and its law held
        compare(
            Kalman::<HarmonicEkfModel<31>, 31>::new(
                &wec,
                &hydro,
                est.tuning(FilterKind::Ekf),
                1e-3,
            )
            .unwrap(),
        );
        let mut held = est.tuning(FilterKind::Ekf).clone();
        if let Some(n) = &mut held.nonlinear {
            n.friction = wec_config::estimator::FrictionModel::Smooth;
            (n.friction_scale_q_per_s, n.friction_scale_p0) = (None, None);
        }
        compare(Kalman::<HarmonicEkfModel<30>, 30>::new(&wec, &hydro, &held, 1e-3).unwrap());
        compare(
            Kalman::<HarmonicKfModel<30>, 30>::new(&wec, &hydro, est.tuning(FilterKind::Kf), 1e-3)
                .unwrap(),
        );
    }

    #[test]
    fn settling_needs_a_low_and_steady_std() {
        let tuning = FilterTuning {
            converged_std_f_ex_n: 100.0,
            settle_window_s: 0.01,
            settle_relative_change: 0.01,
            ..EstimatorConfig::random_walk().ekf
        };
        let mut s = Settling::new(&tuning, 1e-3);
        assert_eq!(s.window_samples, 10);
        // Falling fast below the threshold: not settled.
        for k in 0..10 {
            s.observe(90.0 - k as f64 * 5.0);
        }
        assert!(!s.converged);
        // Steady but above the threshold: not settled.
        let mut s2 = s.clone();
        for _ in 0..30 {
            s2.observe(150.0);
        }
        assert!(!s2.converged);
        // Steady below: settled after one full window.
        for _ in 0..10 {
            s.observe(50.0);
        }
        assert!(s.converged);
        s.observe(1e9);
        assert!(s.converged, "latched");
        s.reset();
        assert!(!s.converged);
    }
    /// lambda's first value comes from the z sensor alone: it starts at `max_scale`, and the
    /// second differences of consecutive samples of a slow motion plus white noise give the
    /// noise's variance within their statistical error, whatever the motion; a gap starts the
    /// run of consecutive samples again, so no difference spans it.
    #[test]
    fn the_first_noise_scale_comes_from_the_second_differences_of_z() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let shipped = EstimatorConfig::default();
        let a = shipped.ekf.noise_adaptation.clone().expect("shipped");
        let r0 = shipped.ekf.r_z_m2;
        let ts = 1e-3;
        for (factor, seed) in [(1.0, 1), (4.0, 2), (0.5, 3)] {
            let mut ad = NoiseAdapter::new(&a, ts);
            assert_eq!(ad.scale, a.max_scale);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let noise = Normal::new(0.0, factor * r0.sqrt()).unwrap();
            let mut first = None;
            let mut k = 0u32;
            while first.is_none() {
                let t = f64::from(k) * ts;
                // a 0.5 m swell at 0.5 rad/s, and every 10th sample missing
                let z = 0.5 * (0.5 * t).sin() + noise.sample(&mut rng);
                let follows = k % 10 != 1;
                if !k.is_multiple_of(10) {
                    first = ad.observe_measurement(z, follows, r0);
                }
                k += 1;
                assert!(k < 1000, "no estimate after {k} samples");
            }
            // the sample after a gap starts a run: 7 differences per 10 samples
            assert_eq!(ad.differences, FIRST_ESTIMATE_DIFFERENCES);
            assert!(k > 120, "{k}");
            let scale = first.unwrap();
            let want = factor * factor;
            assert!(
                (scale / want - 1.0).abs() < 0.5,
                "noise x{factor}: scale {scale}, want {want}"
            );
            assert!(ad.first_done);
        }
        // A non-finite sample breaks the run and counts nothing.
        let mut ad = NoiseAdapter::new(&a, ts);
        for z in [0.0, 0.0, f64::NAN, 0.0, 0.0] {
            assert_eq!(ad.observe_measurement(z, true, r0), None);
        }
        assert_eq!(ad.differences, 0);
    }

    /// With noise adaptation the filter starts at `max_scale` times the configured R and q_v
    /// (it trusts its first samples least); without, at the configured noise.
    #[test]
    fn the_adapting_filter_starts_at_the_largest_noise() {
        let shipped = EstimatorConfig::default();
        let wec = WecConfig::default();
        let max = shipped.ekf.noise_adaptation.as_ref().unwrap().max_scale;
        let f = crate::Filter::new(
            FilterKind::Ekf,
            &wec,
            &HydroTable::default(),
            &shipped.ekf,
            1e-3,
        )
        .unwrap();
        assert_eq!(f.noise_scale(), max);
        let mut held = shipped.ekf.clone();
        held.noise_adaptation = None;
        let f =
            crate::Filter::new(FilterKind::Ekf, &wec, &HydroTable::default(), &held, 1e-3).unwrap();
        assert_eq!(f.noise_scale(), 1.0);
    }
}
