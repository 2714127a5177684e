//! The predict/update core shared by both filters, generic over the transition model.
//!
//! Measurement: y_k = z_k + sigma_k, H = [1 0 0 0 0 0 0], R = `r_z_m2` (paper eq. 14-15, both
//! filters). Process noise: Q_k = Ts diag(q), q the intensities of continuous white
//! noise on each state (units^2 per second), so the tuning holds at any sensor rate. This is the
//! paper's W Q W^T with W = Ts I (eq. 22) and Q = diag(q) / Ts, the covariance of white
//! noise of that intensity sampled at Ts.

use wec_config::wec::SENSOR_PERIOD_RANGE_S;
use wec_config::{FilterKind, FilterTuning, WecConfig};

use crate::{F_EX, STATE_DIM, StateMatrix, StateVector, V, Z};

/// Names of the augmented states, by index.
pub const STATE_NAMES: [&str; STATE_DIM] = ["z", "v", "q_r1", "q_r2", "q_r3", "q_r4", "f_ex"];

/// The state transition of one sensor period: what distinguishes the KF from the EKF.
pub trait TransitionModel {
    /// Which filter this model makes.
    const KIND: FilterKind;

    /// The model of a WEC at sensor period `ts_s` (already checked to be in range).
    fn from_config(wec: &WecConfig, ts_s: f64) -> Self;

    /// x_k^- = f(x_{k-1}^+, u_{k-1}) with u the generator force f_em in N, and writes the
    /// transition Jacobian F_{k-1} = df/dx at x_{k-1}^+ into `f`.
    fn transition(&self, x: &StateVector, u_n: f64, f: &mut StateMatrix) -> StateVector;

    /// Where F may be non-zero (`pattern[i][j]`: F_ij). The covariance propagation skips the
    /// structural zeros; the default is a dense F.
    fn jacobian_pattern(&self) -> [[bool; STATE_DIM]; STATE_DIM] {
        [[true; STATE_DIM]; STATE_DIM]
    }
}

/// The non-zero columns of each row of F, for the covariance propagation.
#[derive(Debug, Clone, PartialEq)]
struct Sparsity {
    cols: [[u8; STATE_DIM]; STATE_DIM],
    len: [u8; STATE_DIM],
}

impl Sparsity {
    fn new(pattern: &[[bool; STATE_DIM]; STATE_DIM]) -> Self {
        let mut s = Self {
            cols: [[0; STATE_DIM]; STATE_DIM],
            len: [0; STATE_DIM],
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

    /// X F^T: column i is the sum over the non-zero F_ik of F_ik X[:, k] (contiguous columns).
    #[inline]
    fn times_f_transpose(&self, x: &StateMatrix, f: &StateMatrix) -> StateMatrix {
        let mut out = StateMatrix::zeros();
        for i in 0..STATE_DIM {
            let mut col = nalgebra::SVector::<f64, STATE_DIM>::zeros();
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
    fn propagate(&self, p: &StateMatrix, f: &StateMatrix) -> StateMatrix {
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
    /// The model's discretisation is not finite (a WEC configuration that was not validated).
    #[error("the discretised model of the WEC has a non-finite entry: check the WEC configuration")]
    NonFiniteModel,
}

/// A filter whose state or covariance can no longer be trusted: reset it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum HealthError {
    /// A state is NaN or infinite (a non-finite input, or a diverged filter).
    #[error("state {name} (x[{index}]) is not finite: {value}", name = STATE_NAMES[*index])]
    NonFiniteState { index: usize, value: f64 },
    /// A covariance entry is NaN or infinite.
    #[error("covariance P[{row}][{col}] is not finite: {value}")]
    NonFiniteCovariance { row: usize, col: usize, value: f64 },
    /// A variance is not positive: P has lost positive definiteness.
    #[error("variance of {name} (P[{index}][{index}]) is not positive: {value}", name = STATE_NAMES[*index])]
    NonPositiveVariance { index: usize, value: f64 },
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
    /// The state x = [z, v, q_r (4), f_ex].
    fn state(&self) -> &StateVector;
    /// The covariance P.
    fn covariance(&self) -> &StateMatrix;
    /// The gain K of the last update (zero before the first).
    fn gain(&self) -> &StateVector;
    /// Back to the state before the first sample: x = 0, P = P0, converging.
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

/// The Kalman filter over a transition model: state, covariance, tuning and the one
/// predict/update core of both filters.
#[derive(Debug, Clone, PartialEq)]
pub struct Kalman<M> {
    model: M,
    ts_s: f64,
    /// Diagonal of the discrete process noise Q_k = Ts diag(q).
    q: StateVector,
    r_m2: f64,
    p0: StateMatrix,
    x: StateVector,
    p: StateMatrix,
    f: StateMatrix,
    k: StateVector,
    initialised: bool,
    settling: Settling,
    sparsity: Sparsity,
}

fn check_tuning(t: &FilterTuning) -> Result<(), BuildError> {
    let bad = |key: String, value: f64, rule| Err(BuildError::Tuning { key, value, rule });
    const POSITIVE: &str = "must be a finite number > 0";
    for (i, q) in t.q_diag().into_iter().enumerate() {
        if !(q.is_finite() && q > 0.0) {
            return bad(FilterTuning::Q_KEYS[i].to_string(), q, POSITIVE);
        }
    }
    for (i, p) in t.p0_diag().into_iter().enumerate() {
        if !(p.is_finite() && p > 0.0) {
            return bad(FilterTuning::P0_KEYS[i].to_string(), p, POSITIVE);
        }
    }
    for (key, value) in [
        ("r_z_m2", t.r_z_m2),
        ("converged_std_f_ex_n", t.converged_std_f_ex_n),
        ("settle_window_s", t.settle_window_s),
        ("settle_relative_change", t.settle_relative_change),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return bad(key.to_string(), value, POSITIVE);
        }
    }
    Ok(())
}

impl<M: TransitionModel> Kalman<M> {
    /// A filter for one WEC at sensor period `ts_s`, tuned by `tuning`.
    pub fn new(wec: &WecConfig, tuning: &FilterTuning, ts_s: f64) -> Result<Self, BuildError> {
        let (lo, hi) = SENSOR_PERIOD_RANGE_S;
        if !(ts_s.is_finite() && (lo..=hi).contains(&ts_s)) {
            return Err(BuildError::SamplePeriod { ts_s });
        }
        check_tuning(tuning)?;
        let model = M::from_config(wec, ts_s);
        let mut f = StateMatrix::zeros();
        let probe = model.transition(&StateVector::zeros(), 0.0, &mut f);
        if !(probe.iter().all(|x| x.is_finite()) && f.iter().all(|x| x.is_finite())) {
            return Err(BuildError::NonFiniteModel);
        }
        let p0 = StateMatrix::from_diagonal(&StateVector::from(tuning.p0_diag()));
        Ok(Self {
            ts_s,
            q: StateVector::from(tuning.q_diag()) * ts_s,
            r_m2: tuning.r_z_m2,
            p0,
            x: StateVector::zeros(),
            p: p0,
            f,
            k: StateVector::zeros(),
            initialised: false,
            settling: Settling::new(tuning, ts_s),
            sparsity: Sparsity::new(&model.jacobian_pattern()),
            model,
        })
    }

    /// The transition model.
    pub fn model(&self) -> &M {
        &self.model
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

    /// The first measurement: z from it, the other states zero, P = P0 with the z variance
    /// replaced by R (the measurement is all that is known of z).
    fn initialise(&mut self, z_m: f64) -> Update {
        self.x = StateVector::zeros();
        self.x[Z] = z_m;
        self.p = self.p0;
        for j in 0..STATE_DIM {
            self.p[(Z, j)] = 0.0;
            self.p[(j, Z)] = 0.0;
        }
        self.p[(Z, Z)] = self.r_m2;
        self.k = StateVector::zeros();
        self.k[Z] = 1.0;
        self.initialised = true;
        self.settling.observe(self.p[(F_EX, F_EX)].sqrt());
        Update {
            innovation_m: 0.0,
            innovation_variance_m2: self.r_m2,
            nis: 0.0,
            applied: true,
        }
    }
}

impl<M: TransitionModel> StateEstimator for Kalman<M> {
    fn kind(&self) -> FilterKind {
        M::KIND
    }

    fn sample_period_s(&self) -> f64 {
        self.ts_s
    }

    #[inline]
    fn predict(&mut self, f_em_prev_n: f64) {
        if !self.initialised {
            return;
        }
        // x_k^- = f(x_{k-1}^+, u_{k-1}) (eq. 18, 23); P_k^- = F P F^T + Q (eq. 16, 22).
        self.x = self.model.transition(&self.x, f_em_prev_n, &mut self.f);
        self.p = self.sparsity.propagate(&self.p, &self.f);
        for i in 0..STATE_DIM {
            self.p[(i, i)] += self.q[i];
        }
    }

    #[inline]
    fn update(&mut self, z_m: f64, nis_gate: f64) -> Update {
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
        // H = e_z: H P^- H^T = P[z][z], P^- H^T = column z (eq. 17, 24).
        let innovation = z_m - self.x[Z];
        let s = self.p[(Z, Z)] + self.r_m2;
        let nis = innovation * innovation / s;
        let applied = nis.is_finite() && s > 0.0 && nis <= nis_gate;
        if applied {
            let ph = self.p.column(Z).into_owned();
            let k = ph / s;
            self.k = k;
            // x^+ = x^- + K (y - H x^-) (eq. 19, 25).
            self.x += k * innovation;
            // Joseph form P^+ = (I - K H) P^- (I - K H)^T + K R K^T (eq. 20, 26 in a stable
            // form). With H = e_z, I - K H is a rank-one correction of I: A P = P - K P[z,:],
            // (A P)[:, z] = P[:, z] - K P[z][z], and (A P) A^T = A P - (A P)[:, z] K^T, so
            //   P^+_ij = P_ij - K_i P_zj - (P_iz - K_i P_zz) K_j + R K_i K_j,
            // the dense form's products in O(n^2). The lower triangle is computed and mirrored,
            // which keeps P exactly symmetric.
            let p_zz = self.p[(Z, Z)];
            let ap_z = ph - k * p_zz;
            let mut p = self.p;
            for j in 0..STATE_DIM {
                let (kj, p_zj) = (k[j], self.p[(Z, j)]);
                for i in j..STATE_DIM {
                    let v = self.p[(i, j)] - k[i] * p_zj - ap_z[i] * kj + self.r_m2 * k[i] * kj;
                    p[(i, j)] = v;
                    p[(j, i)] = v;
                }
            }
            self.p = p;
        }
        self.settling.observe(self.p[(F_EX, F_EX)].sqrt());
        Update {
            innovation_m: innovation,
            innovation_variance_m2: s,
            nis,
            applied,
        }
    }

    fn estimate(&self) -> Estimate {
        Estimate {
            excitation_force_n: self.x[F_EX],
            excitation_force_var_n2: self.p[(F_EX, F_EX)],
            heave_velocity_mps: self.x[V],
            heave_velocity_var_m2ps2: self.p[(V, V)],
            heave_displacement_m: self.x[Z],
            heave_displacement_var_m2: self.p[(Z, Z)],
            converging: !self.settling.converged,
        }
    }

    fn state(&self) -> &StateVector {
        &self.x
    }

    fn covariance(&self) -> &StateMatrix {
        &self.p
    }

    fn gain(&self) -> &StateVector {
        &self.k
    }

    fn reset(&mut self) {
        self.x = StateVector::zeros();
        self.p = self.p0;
        self.k = StateVector::zeros();
        self.initialised = false;
        self.settling.reset();
    }

    fn health(&self) -> Result<(), HealthError> {
        if let Some((index, &value)) = self.x.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(HealthError::NonFiniteState { index, value });
        }
        for col in 0..STATE_DIM {
            for row in 0..STATE_DIM {
                let value = self.p[(row, col)];
                if !value.is_finite() {
                    return Err(HealthError::NonFiniteCovariance { row, col, value });
                }
            }
        }
        for index in 0..STATE_DIM {
            let value = self.p[(index, index)];
            if value <= 0.0 {
                return Err(HealthError::NonPositiveVariance { index, value });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
impl<M> Kalman<M> {
    /// Overwrites the state (tests of the health check).
    pub(crate) fn state_mut(&mut self) -> &mut StateVector {
        &mut self.x
    }

    /// Overwrites the covariance (tests of the health check).
    pub(crate) fn covariance_mut(&mut self) -> &mut StateMatrix {
        &mut self.p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ekf, Kf};
    use wec_config::EstimatorConfig;

    fn ekf() -> Ekf {
        let wec = WecConfig::default();
        Ekf::new(&wec, &EstimatorConfig::default().ekf, 1e-3).unwrap()
    }

    #[test]
    fn sparse_propagation_equals_dense() {
        let wec = WecConfig::default();
        let tuning = EstimatorConfig::default().ekf;
        let mut kf = Kf::new(&wec, &tuning, 1e-3).unwrap();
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
        assert_eq!(
            ekf.sparsity.len.iter().map(|&n| n as usize).sum::<usize>(),
            30
        );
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
            *f.state(),
            StateVector::zeros(),
            "no prediction before the first sample"
        );
        assert!(!f.is_initialised());
        let upd = f.update(0.42, 25.0);
        assert!(upd.applied && upd.nis == 0.0);
        assert!(f.is_initialised());
        assert_eq!(f.state()[Z], 0.42);
        assert_eq!(f.covariance()[(Z, Z)], f.r_m2);
        assert_eq!(f.covariance()[(F_EX, F_EX)], f.p0[(F_EX, F_EX)]);
        let x0 = *f.state();
        f.predict(5e4);
        let mut jac = StateMatrix::zeros();
        assert_eq!(*f.state(), f.model.transition(&x0, 5e4, &mut jac));
        assert!(f.state()[V] != 0.0);
    }

    #[test]
    fn settling_needs_a_low_and_steady_std() {
        let tuning = FilterTuning {
            converged_std_f_ex_n: 100.0,
            settle_window_s: 0.01,
            settle_relative_change: 0.01,
            ..EstimatorConfig::default().ekf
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
}
