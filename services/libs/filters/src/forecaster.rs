//! The f_ex forecast, tuned for prediction rather than filtering (docs/model.md section 9.7).
//!
//! [`ArForecaster`] is an autoregressive model of the filter's f_ex estimates, decimated to
//! `ar_sample_period_s` (Fusco & Ringwood 2010, "Short-term wave forecasting for real-time
//! control of wave energy converters"):
//!
//! ```text
//! f(t) = sum_{i=1..p} a_i f(t - i dt) + e(t),   var e = s2
//! ```
//!
//! fitted online by exponentially weighted least squares: on every decimated sample the normal
//! equations R a = r are updated (R <- l R + phi phi^T, r <- l r + phi f, l = e^(-dt / memory)),
//! and every `ar_refit_period_s` they are solved by Cholesky (with a tiny ridge). A forecast
//! iterates the model from the newest estimate (the regressor is the estimates dt, 2 dt, ...
//! before the present sample, whatever its phase on the decimated grid) to every horizon; a
//! horizon between two AR steps is interpolated linearly. Its variance is the filter's variance
//! of the present estimate plus the AR's, s2 sum_{j<m} psi_j^2 with psi the model's impulse
//! response (the standard m-step prediction variance).
//!
//! Everything is allocated at construction: a sample, a fit and a forecast allocate nothing.
//!
//! **Refit phase.** A solve is O(p^3) (tens of microseconds at p = 64), once per refit period.
//! Channels started together would all solve on the same sample, so a daemon serving many
//! WECs would make one pass that long. [`ArForecaster::with_refit_phase`] delays each of a
//! channel's solves by a fraction of the refit period (in sensor samples, after the decimated
//! sample that calls for it); [`refit_phase`] spreads N channels evenly over the period. At
//! phase 0 (the default) a solve happens on the decimated sample itself, as before.
//!
//! [`ExcitationForecaster`] selects at run time between this model and the filter's own
//! (`[forecast] method`); until the AR has a fit (after `ar_order` decimated samples and a
//! solve), and after a reset, it answers with the filter's own forecast.

use thiserror::Error;
use wec_config::{ForecastConfig, ForecastMethod};

use crate::Filter;

/// A forecaster that cannot be built from its configuration.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ForecasterError {
    /// The AR sample period is not a whole multiple (>= 1) of the sensor period.
    #[error(
        "forecast.ar_sample_period_s = {ar_sample_period_s}: must be a whole multiple (>= 1) of the sensor period {sensor_period_s} s"
    )]
    Decimation {
        ar_sample_period_s: f64,
        sensor_period_s: f64,
    },
    /// A parameter outside its range.
    #[error("forecast.{key} = {value}: {rule}")]
    Parameter {
        key: &'static str,
        value: f64,
        rule: &'static str,
    },
}

/// The AR model's parameters (`[forecast] ar_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArParameters {
    /// Order p.
    pub order: usize,
    /// Sample period of the model, s.
    pub sample_period_s: f64,
    /// Time constant of the forgetting, s.
    pub memory_s: f64,
    /// Time between solves of the normal equations, s.
    pub refit_period_s: f64,
}

impl ArParameters {
    /// The `ar_*` keys of `config`.
    pub fn from_config(config: &ForecastConfig) -> Self {
        Self {
            order: config.ar_order,
            sample_period_s: config.ar_sample_period_s,
            memory_s: config.ar_memory_s,
            refit_period_s: config.ar_refit_period_s,
        }
    }
}

/// The ridge added to R's diagonal at a solve, relative to R's mean diagonal: keeps the solve
/// defined when the decimated estimates are nearly collinear, far below the data's own spread.
const RIDGE: f64 = 1e-12;

/// An autoregressive forecaster of f_ex fed by the filter's estimates (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ArForecaster {
    p: usize,
    /// Sensor periods per AR step.
    decimation: usize,
    dt_s: f64,
    lambda: f64,
    refit_every: u64,
    /// Sensor samples between the decimated sample that calls for a solve and the solve (the
    /// refit phase, below one refit period; 0: on that sample).
    refit_delay: u64,
    /// Sensor samples left until the pending solve (`None`: no solve pending).
    solve_in: Option<u64>,
    /// Solves done since construction (attempted, whether or not R was positive definite).
    refits: u64,
    /// The last `p * decimation + 1` estimates at the sensor rate, a ring; `head` is where the
    /// next goes.
    history: Vec<f64>,
    head: usize,
    filled: usize,
    last_seq: Option<u64>,
    /// The filter's variance of the newest estimate, N^2.
    estimate_var_n2: f64,
    /// Normal equations (row-major p x p, upper triangle kept) and right-hand side.
    r: Vec<f64>,
    rhs: Vec<f64>,
    /// Decimated samples accumulated since the last reset, and since the last solve.
    grid_samples: u64,
    since_solve: u64,
    /// Cholesky factor scratch (p x p).
    chol: Vec<f64>,
    /// The fitted coefficients a_1 .. a_p and whether they hold a fit.
    coef: Vec<f64>,
    fitted: bool,
    /// Exponentially weighted mean of the one-step residual^2 of the fitted model, N^2, and
    /// the weight accumulated (for the bias correction of its start).
    resid_var_n2: f64,
    resid_weight: f64,
    /// The regressor of the decimated sample being fitted (p values).
    phi: Vec<f64>,
    /// AR steps to the longest horizon, and one more.
    steps: usize,
}

impl ArForecaster {
    /// A forecaster for estimates every `sensor_period_s`, able to reach `horizon_max_s`.
    pub fn new(
        params: ArParameters,
        sensor_period_s: f64,
        horizon_max_s: f64,
    ) -> Result<Self, ForecasterError> {
        let ArParameters {
            order,
            sample_period_s,
            memory_s,
            refit_period_s,
        } = params;
        let bad = |key, value, rule| Err(ForecasterError::Parameter { key, value, rule });
        if !(1..=wec_config::estimator::AR_MAX_ORDER).contains(&order) {
            return bad("ar_order", order as f64, "must be within 1 ..= 128");
        }
        if !(sensor_period_s.is_finite() && sensor_period_s > 0.0) {
            return bad(
                "sensor_period_s",
                sensor_period_s,
                "must be a finite number > 0",
            );
        }
        let ratio = sample_period_s / sensor_period_s;
        let decimation = ratio.round();
        if !ratio.is_finite() || decimation < 1.0 || (ratio - decimation).abs() > 1e-6 * ratio {
            return Err(ForecasterError::Decimation {
                ar_sample_period_s: sample_period_s,
                sensor_period_s,
            });
        }
        if !(memory_s.is_finite() && memory_s > sample_period_s) {
            return bad(
                "ar_memory_s",
                memory_s,
                "must be a finite number of s above ar_sample_period_s",
            );
        }
        if !(refit_period_s.is_finite() && refit_period_s >= 0.0) {
            return bad(
                "ar_refit_period_s",
                refit_period_s,
                "must be a finite number of s >= 0",
            );
        }
        if !(horizon_max_s.is_finite() && horizon_max_s >= 0.0) {
            return bad(
                "horizon_max_s",
                horizon_max_s,
                "must be a finite number >= 0",
            );
        }
        let decimation = decimation as usize;
        let dt_s = decimation as f64 * sensor_period_s;
        let steps = (horizon_max_s / dt_s).ceil() as usize + 1;
        Ok(Self {
            p: order,
            decimation,
            dt_s,
            lambda: (-dt_s / memory_s).exp(),
            refit_every: ((refit_period_s / dt_s).round() as u64).max(1),
            refit_delay: 0,
            solve_in: None,
            refits: 0,
            history: vec![0.0; order * decimation + 1],
            head: 0,
            filled: 0,
            last_seq: None,
            estimate_var_n2: 0.0,
            r: vec![0.0; order * order],
            rhs: vec![0.0; order],
            grid_samples: 0,
            since_solve: 0,
            chol: vec![0.0; order * order],
            coef: vec![0.0; order],
            fitted: false,
            resid_var_n2: 0.0,
            resid_weight: 0.0,
            phi: vec![0.0; order],
            steps,
        })
    }

    /// The same forecaster with its solves delayed by `fraction` of the refit period (taken
    /// modulo 1, in whole sensor samples; a non-finite fraction is 0): channel i of N built
    /// with [`refit_phase`]`(i, N)` solves on a sample of its own. Phase 0 changes nothing.
    #[must_use]
    pub fn with_refit_phase(mut self, fraction: f64) -> Self {
        let period = self.refit_period_samples();
        let f = if fraction.is_finite() {
            fraction.rem_euclid(1.0)
        } else {
            0.0
        };
        // Rounded, so that channel i of N <= period gets exactly its share (i * period / N).
        self.refit_delay = (f * period as f64).round() as u64 % period;
        self.solve_in = None;
        self
    }

    /// The refit period in sensor samples (`ar_refit_period_s` rounded to whole AR steps).
    pub fn refit_period_samples(&self) -> u64 {
        self.refit_every * self.decimation as u64
    }

    /// Sensor samples between the decimated sample that calls for a solve and the solve.
    pub fn refit_delay_samples(&self) -> u64 {
        self.refit_delay
    }

    /// Solves of the normal equations since construction.
    pub fn refits(&self) -> u64 {
        self.refits
    }

    /// The model's order.
    pub fn order(&self) -> usize {
        self.p
    }

    /// The model's sample period, s.
    pub fn sample_period_s(&self) -> f64 {
        self.dt_s
    }

    /// The fitted coefficients a_1 .. a_p, once fitted.
    pub fn coefficients(&self) -> Option<&[f64]> {
        self.fitted.then_some(&self.coef[..])
    }

    /// The one-step residual variance of the fitted model, N^2 (0 before a fit).
    pub fn residual_variance_n2(&self) -> f64 {
        if self.resid_weight > 0.0 {
            self.resid_var_n2 / self.resid_weight
        } else {
            0.0
        }
    }

    /// Whether a forecast comes from the model (a fit and a full history).
    pub fn is_ready(&self) -> bool {
        self.fitted && self.filled == self.history.len()
    }

    /// Forgets the history and the fit (the filter was reset).
    pub fn reset(&mut self) {
        self.head = 0;
        self.filled = 0;
        self.last_seq = None;
        self.r.fill(0.0);
        self.rhs.fill(0.0);
        self.grid_samples = 0;
        self.since_solve = 0;
        self.solve_in = None;
        self.coef.fill(0.0);
        self.fitted = false;
        self.resid_var_n2 = 0.0;
        self.resid_weight = 0.0;
    }

    /// The estimate `lag` sensor periods before the newest (`lag < filled`).
    #[inline]
    fn past(&self, lag: usize) -> f64 {
        let n = self.history.len();
        self.history[(self.head + n - 1 - lag) % n]
    }

    #[inline]
    fn push_value(&mut self, f_ex_n: f64) {
        let n = self.history.len();
        self.history[self.head] = f_ex_n;
        self.head = (self.head + 1) % n;
        self.filled = (self.filled + 1).min(n);
    }

    /// Takes the estimate of sample `seq`: f_ex and the filter's variance of it. A missing
    /// sequence number is filled with the value held; a gap longer than the history, a
    /// sequence number that goes back or a non-finite value restarts the history (the fit
    /// is kept: the sea has not changed). O(1), plus O(p^2) on a decimated sample and
    /// O(p^3) on a solve; allocation-free.
    pub fn push(&mut self, seq: u64, f_ex_n: f64, var_f_ex_n2: f64) {
        if !f_ex_n.is_finite() {
            self.filled = 0;
            self.last_seq = None;
            return;
        }
        if var_f_ex_n2.is_finite() && var_f_ex_n2 >= 0.0 {
            self.estimate_var_n2 = var_f_ex_n2;
        }
        match self.last_seq {
            Some(last) if seq > last => {
                let missing = seq - last - 1;
                if missing as usize >= self.history.len() {
                    self.filled = 0;
                } else if missing > 0 {
                    let held = self.past(0);
                    for k in 0..missing {
                        self.push_value(held);
                        self.count_down();
                        self.on_grid(last + 1 + k);
                    }
                }
            }
            Some(_) => self.filled = 0,
            None => {}
        }
        self.last_seq = Some(seq);
        self.push_value(f_ex_n);
        self.count_down();
        self.on_grid(seq);
    }

    /// One sensor sample towards the pending solve (if any); solves when it is due.
    #[inline]
    fn count_down(&mut self) {
        match self.solve_in {
            Some(n) if n <= 1 => {
                self.solve_in = None;
                self.solve();
            }
            Some(n) => self.solve_in = Some(n - 1),
            None => {}
        }
    }

    /// The fit's step when `seq` lies on the decimated grid and the history is full.
    fn on_grid(&mut self, seq: u64) {
        if !seq.is_multiple_of(self.decimation as u64) || self.filled < self.history.len() {
            return;
        }
        let (p, d) = (self.p, self.decimation);
        let y = self.past(0);
        for i in 0..p {
            self.phi[i] = self.past((i + 1) * d);
        }
        // The one-step residual of the model in force (before this sample enters the fit).
        if self.fitted {
            let pred: f64 = self.coef.iter().zip(&self.phi).map(|(a, x)| a * x).sum();
            let e = y - pred;
            self.resid_var_n2 = self.lambda * self.resid_var_n2 + e * e;
            self.resid_weight = self.lambda * self.resid_weight + 1.0;
        }
        let l = self.lambda;
        for i in 0..p {
            let xi = self.phi[i];
            let row = &mut self.r[i * p..(i + 1) * p];
            for (rij, xj) in row[i..].iter_mut().zip(&self.phi[i..]) {
                *rij = l * *rij + xi * xj;
            }
            self.rhs[i] = l * self.rhs[i] + xi * y;
        }
        self.grid_samples += 1;
        self.since_solve += 1;
        if self.since_solve >= self.refit_every && self.grid_samples >= 2 * p as u64 {
            self.since_solve = 0;
            if self.refit_delay == 0 {
                self.solve();
            } else {
                self.solve_in = Some(self.refit_delay);
            }
        }
    }

    /// Solves (R + ridge I) a = r by Cholesky; keeps the previous fit if R is not positive
    /// definite.
    fn solve(&mut self) {
        self.refits += 1;
        let p = self.p;
        let trace: f64 = (0..p).map(|i| self.r[i * p + i]).sum();
        if !(trace.is_finite() && trace > 0.0) {
            return;
        }
        let ridge = RIDGE * trace / p as f64;
        let c = &mut self.chol;
        // Lower factor L (row-major) of the symmetric matrix whose upper triangle is in r.
        for i in 0..p {
            for j in 0..=i {
                let mut s = self.r[j * p + i] + if i == j { ridge } else { 0.0 };
                for k in 0..j {
                    s -= c[i * p + k] * c[j * p + k];
                }
                if i == j {
                    if !(s > 0.0 && s.is_finite()) {
                        return;
                    }
                    c[i * p + i] = s.sqrt();
                } else {
                    c[i * p + j] = s / c[j * p + j];
                }
            }
        }
        // Forward (L y = r) then back (L^T a = y) substitution, in coef.
        let a = &mut self.coef;
        for i in 0..p {
            let mut s = self.rhs[i];
            for k in 0..i {
                s -= c[i * p + k] * a[k];
            }
            a[i] = s / c[i * p + i];
        }
        for i in (0..p).rev() {
            let mut s = a[i];
            for k in i + 1..p {
                s -= c[k * p + i] * a[k];
            }
            a[i] = s / c[i * p + i];
        }
        self.fitted = a.iter().all(|x| x.is_finite());
        if !self.fitted {
            a.fill(0.0);
        }
    }

    /// The scratch a forecast needs, in values.
    pub fn scratch_len(&self) -> usize {
        self.p + 3 * self.steps
    }

    /// f_ex at the horizons `0, step_s, 2 step_s, ...` (one per element of `f_ex_n` and of
    /// `var_f_ex_n2`), from the newest estimate; `scratch` must hold at least
    /// [`ArForecaster::scratch_len`] values. Returns false (writing nothing) when the model is
    /// not ready. Horizons beyond the one given at construction are held at its value.
    /// O((p + horizons) x steps) at most; allocation-free.
    pub fn forecast_into(
        &self,
        step_s: f64,
        f_ex_n: &mut [f64],
        var_f_ex_n2: &mut [f64],
        scratch: &mut [f64],
    ) -> bool {
        let (p, d, steps) = (self.p, self.decimation, self.steps);
        if !self.is_ready() || scratch.len() < self.scratch_len() || step_s.is_nan() || step_s < 0.0
        {
            return false;
        }
        let (z, rest) = scratch.split_at_mut(p + steps);
        let (psi, rest) = rest.split_at_mut(steps);
        let cum = &mut rest[..steps];
        // z[p - 1 - i] = the estimate i AR steps back; z[p - 1 + m] = the m-step prediction.
        for i in 0..p {
            z[p - 1 - i] = self.past(i * d);
        }
        // The impulse response psi_0 = 1, psi_m = sum_i a_i psi_{m-i}, and
        // cum[m] = sum_{j<m} psi_j^2: the m-step prediction variance over s2.
        cum[0] = 0.0;
        for m in 0..steps {
            if m > 0 {
                let mut s = 0.0;
                for i in 0..p {
                    s += self.coef[i] * z[p - 2 + m - i];
                }
                z[p - 1 + m] = s;
            }
            psi[m] = if m == 0 {
                1.0
            } else {
                (1..=p.min(m)).map(|i| self.coef[i - 1] * psi[m - i]).sum()
            };
            if m + 1 < steps {
                cum[m + 1] = cum[m] + psi[m] * psi[m];
            }
        }
        let s2 = self.residual_variance_n2();
        let var0 = self.estimate_var_n2;
        let last = (steps - 1) as f64;
        for (j, (m_out, v_out)) in f_ex_n.iter_mut().zip(var_f_ex_n2.iter_mut()).enumerate() {
            let m = (j as f64 * step_s / self.dt_s).min(last);
            let lo = m.floor() as usize;
            let hi = (lo + 1).min(steps - 1);
            let w = m - lo as f64;
            *m_out = (1.0 - w) * z[p - 1 + lo] + w * z[p - 1 + hi];
            *v_out = var0 + s2 * ((1.0 - w) * cum[lo] + w * cum[hi]);
        }
        true
    }
}

/// The refit phase of channel `index` of `count` (a fraction of the refit period in [0, 1)):
/// `index / count`, so the channels of a daemon solve on samples spread evenly over the
/// period (with more channels than sensor samples per period, as few per sample as
/// possible). Channel 0, and a lone channel, have phase 0.
pub fn refit_phase(index: usize, count: usize) -> f64 {
    if count <= 1 {
        0.0
    } else {
        (index % count) as f64 / count as f64
    }
}

/// The forecaster `[forecast] method` selects, fed by one channel's estimates.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // one per channel, built once: no boxing on the hot path
pub enum ExcitationForecaster {
    /// The filter's own excitation model (`method = "filter"`).
    Filter,
    /// The autoregressive model of the estimates (`method = "autoregressive"`), with its
    /// forecast scratch.
    Autoregressive {
        model: ArForecaster,
        scratch: Vec<f64>,
    },
}

impl ExcitationForecaster {
    /// The forecaster of `config` for estimates every `sensor_period_s`.
    pub fn new(config: &ForecastConfig, sensor_period_s: f64) -> Result<Self, ForecasterError> {
        Ok(match config.method {
            ForecastMethod::Filter => ExcitationForecaster::Filter,
            ForecastMethod::Autoregressive => {
                let model = ArForecaster::new(
                    ArParameters::from_config(config),
                    sensor_period_s,
                    config.horizon_max_s,
                )?;
                let scratch = vec![0.0; model.scratch_len()];
                ExcitationForecaster::Autoregressive { model, scratch }
            }
        })
    }

    /// The same forecaster with the AR model's solves at `fraction` of the refit period
    /// ([`ArForecaster::with_refit_phase`]; nothing for the filter's own method).
    #[must_use]
    pub fn with_refit_phase(self, fraction: f64) -> Self {
        match self {
            ExcitationForecaster::Autoregressive { model, scratch } => {
                ExcitationForecaster::Autoregressive {
                    model: model.with_refit_phase(fraction),
                    scratch,
                }
            }
            filter => filter,
        }
    }

    /// The method.
    pub fn method(&self) -> ForecastMethod {
        match self {
            ExcitationForecaster::Filter => ForecastMethod::Filter,
            ExcitationForecaster::Autoregressive { .. } => ForecastMethod::Autoregressive,
        }
    }

    /// Takes one published estimate (every one, in order): its sequence number, f_ex and
    /// variance, and its flags (a filter reset restarts the model; estimates of a
    /// converging filter are not fitted). Allocation-free.
    #[inline]
    pub fn observe(&mut self, seq: u64, f_ex_n: f64, var_f_ex_n2: f64, flags: u32) {
        if let ExcitationForecaster::Autoregressive { model, .. } = self {
            if flags & wec_messages::ESTIMATE_FILTER_RESET != 0 {
                model.reset();
            }
            if flags & wec_messages::ESTIMATE_CONVERGING == 0 {
                model.push(seq, f_ex_n, var_f_ex_n2);
            }
        }
    }

    /// Forgets everything learnt.
    pub fn reset(&mut self) {
        if let ExcitationForecaster::Autoregressive { model, .. } = self {
            model.reset();
        }
    }

    /// The forecast at the horizons `0, step_s, ...` (one per element of the two slices): the
    /// AR model's when it is ready, else `filter`'s own. Allocation-free.
    pub fn forecast_into(
        &mut self,
        filter: &Filter,
        step_s: f64,
        f_ex_n: &mut [f64],
        var_f_ex_n2: &mut [f64],
    ) {
        if let ExcitationForecaster::Autoregressive { model, scratch } = self
            && model.forecast_into(step_s, f_ex_n, var_f_ex_n2, scratch)
        {
            return;
        }
        filter.forecast_into(step_s, f_ex_n, var_f_ex_n2);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    const TS: f64 = 1e-3;

    fn params(order: usize, dt: f64) -> ArParameters {
        ArParameters {
            order,
            sample_period_s: dt,
            memory_s: 300.0,
            refit_period_s: 1.0,
        }
    }

    /// A sea of three sinusoids, N.
    fn sea(t: f64) -> f64 {
        3e5 * (0.62 * t + 0.3).sin() + 1.5e5 * (0.81 * t + 1.1).cos() + 0.8e5 * (1.1 * t).sin()
    }

    /// Feeds `seconds` of `signal` (plus white noise of `noise_n` rms) at 1 kHz.
    fn feed(fc: &mut ArForecaster, seconds: f64, noise_n: f64, signal: impl Fn(f64) -> f64) -> u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, noise_n.max(1e-12)).unwrap();
        let n = (seconds / TS) as u64;
        for k in 0..n {
            let t = k as f64 * TS;
            fc.push(k, signal(t) + noise.sample(&mut rng), 1e6);
        }
        n
    }

    #[test]
    fn predicts_a_sum_of_sinusoids() {
        let mut fc = ArForecaster::new(params(32, 0.25), TS, 8.0).unwrap();
        let n = feed(&mut fc, 200.0, 100.0, sea);
        assert!(fc.is_ready());
        let horizons = 33;
        let (mut m, mut v) = (vec![0.0; horizons], vec![0.0; horizons]);
        let mut scratch = vec![0.0; fc.scratch_len()];
        assert!(fc.forecast_into(0.25, &mut m, &mut v, &mut scratch));
        let now = (n - 1) as f64 * TS;
        // The amplitude is 5.3e5 N at most: within 1 % of it up to 8 s ahead.
        for (j, f) in m.iter().enumerate() {
            let truth = sea(now + j as f64 * 0.25);
            assert!(
                (f - truth).abs() < 5e3,
                "{} s ahead: {f} against {truth}",
                j as f64 * 0.25
            );
        }
        // Horizon 0 is the newest estimate itself.
        assert!((m[0] - sea(now)).abs() < 1e3);
    }

    #[test]
    fn a_forecast_at_any_phase_of_the_grid_starts_from_the_newest_estimate() {
        let mut fc = ArForecaster::new(params(32, 0.25), TS, 4.0).unwrap();
        // 100 s and 37 samples: not on the 100-sample grid.
        let n = feed(&mut fc, 100.037, 0.0, sea);
        let (mut m, mut v) = (vec![0.0; 9], vec![0.0; 9]);
        let mut scratch = vec![0.0; fc.scratch_len()];
        assert!(fc.forecast_into(0.5, &mut m, &mut v, &mut scratch));
        let now = (n - 1) as f64 * TS;
        assert_eq!(m[0], sea(now));
        for (j, f) in m.iter().enumerate() {
            assert!((f - sea(now + j as f64 * 0.5)).abs() < 5e3, "{j}: {f}");
        }
    }

    #[test]
    fn variance_grows_with_horizon_from_the_estimates() {
        let mut fc = ArForecaster::new(params(8, 0.1), TS, 8.0).unwrap();
        // A narrow-band random sea: white noise through a resonance, so the AR has a real
        // residual.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let white = Normal::new(0.0, 1.0).unwrap();
        let (w0, zeta) = (0.7f64, 0.05);
        let (mut x, mut v) = (0.0f64, 0.0f64);
        for k in 0..300_000u64 {
            let a = -2.0 * zeta * w0 * v - w0 * w0 * x + 3e4 * white.sample(&mut rng) / TS.sqrt();
            v += a * TS;
            x += v * TS;
            fc.push(k, x, 2.5e7);
        }
        assert!(fc.residual_variance_n2() > 0.0);
        let (mut m, mut var) = (vec![0.0; 33], vec![0.0; 33]);
        let mut scratch = vec![0.0; fc.scratch_len()];
        assert!(fc.forecast_into(0.25, &mut m, &mut var, &mut scratch));
        assert_eq!(
            var[0], 2.5e7,
            "horizon 0: the filter's variance of the estimate"
        );
        for j in 1..var.len() {
            assert!(var[j] >= var[j - 1], "{j}: {} < {}", var[j], var[j - 1]);
        }
        assert!(var[32] > 10.0 * var[1], "{var:?}");
        assert!(var.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn gaps_resets_and_bad_values() {
        let mut fc = ArForecaster::new(params(6, 0.05), TS, 2.0).unwrap();
        feed(&mut fc, 30.0, 0.0, sea);
        assert!(fc.is_ready());
        // A short gap is filled; a long one restarts the history but keeps the fit.
        fc.push(30_010, sea(30.01), 1.0);
        assert!(fc.is_ready());
        fc.push(40_000, sea(40.0), 1.0);
        assert!(!fc.is_ready());
        assert!(fc.coefficients().is_some());
        for k in 40_001..40_400 {
            fc.push(k, sea(k as f64 * TS), 1.0);
        }
        assert!(fc.is_ready());
        fc.push(40_400, f64::NAN, 1.0);
        assert!(!fc.is_ready());
        let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
        let mut scratch = vec![0.0; fc.scratch_len()];
        assert!(!fc.forecast_into(0.5, &mut m, &mut v, &mut scratch));
        fc.reset();
        assert!(fc.coefficients().is_none());
        assert_eq!(fc.residual_variance_n2(), 0.0);
    }

    /// The sensor samples on which `fc` solved, over `seconds` of the sea at 1 kHz.
    fn refit_samples(mut fc: ArForecaster, seconds: f64) -> Vec<u64> {
        let mut at = Vec::new();
        for k in 0..(seconds / TS) as u64 {
            let before = fc.refits();
            fc.push(k, sea(k as f64 * TS), 1e6);
            if fc.refits() > before {
                at.push(k);
            }
        }
        at
    }

    #[test]
    fn channels_of_different_phases_refit_on_different_samples() {
        let base = ArForecaster::new(params(8, 0.25), TS, 2.0).unwrap();
        // 1 s of refit period = 4 AR steps of 250 samples.
        assert_eq!(base.refit_period_samples(), 1000);
        let a = refit_samples(base.clone(), 40.0);
        assert_eq!(
            refit_samples(base.clone().with_refit_phase(0.0), 40.0),
            a,
            "phase 0 is the default"
        );
        let b = refit_samples(base.clone().with_refit_phase(0.5), 40.0);
        assert!(a.len() >= 30, "{a:?}");
        assert!(b.len() + 1 >= a.len(), "{b:?}");
        assert!(a.windows(2).all(|w| w[1] - w[0] == 1000), "{a:?}");
        assert!(b.windows(2).all(|w| w[1] - w[0] == 1000), "{b:?}");
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(y - x, 500, "half a period later");
        }
        assert!(a.iter().all(|k| !b.contains(k)));
        // The phase is taken modulo the period; a non-finite one is 0.
        assert_eq!(
            base.clone().with_refit_phase(1.25).refit_delay_samples(),
            250
        );
        assert_eq!(base.with_refit_phase(f64::NAN).refit_delay_samples(), 0);
    }

    #[test]
    fn n_channels_spread_their_refits_over_the_period() {
        let base = ArForecaster::new(params(8, 0.25), TS, 2.0).unwrap();
        let period = base.refit_period_samples();
        let n = 16;
        let runs: Vec<Vec<u64>> = (0..n)
            .map(|i| refit_samples(base.clone().with_refit_phase(refit_phase(i, n)), 30.0))
            .collect();
        // Each channel's first solve, as an offset in the period from channel 0's.
        let mut offsets: Vec<u64> = runs.iter().map(|r| (r[0] - runs[0][0]) % period).collect();
        offsets.sort_unstable();
        offsets.dedup();
        assert_eq!(offsets.len(), n, "every channel on a sample of its own");
        // Evenly: consecutive offsets (round the period) period / n apart, give or take one.
        let mut gaps: Vec<u64> = offsets.windows(2).map(|w| w[1] - w[0]).collect();
        gaps.push(period + offsets[0] - offsets[n - 1]);
        let even = period / n as u64;
        assert!(gaps.iter().all(|&g| g == even || g == even + 1), "{gaps:?}");
        // Over a whole run no two channels solve on the same sample.
        let mut all: Vec<u64> = runs.iter().flatten().copied().collect();
        let count = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), count);
        // A daemon of as many channels as the period has samples: one solve per sample.
        let mut delays: Vec<u64> = (0..period as usize)
            .map(|i| {
                base.clone()
                    .with_refit_phase(refit_phase(i, period as usize))
                    .refit_delay_samples()
            })
            .collect();
        delays.sort_unstable();
        delays.dedup();
        assert_eq!(delays.len() as u64, period);
        assert_eq!(refit_phase(0, 1000), 0.0);
        assert_eq!(refit_phase(3, 1), 0.0);
    }

    #[test]
    fn bad_parameters_are_rejected_with_their_key() {
        let e = ArForecaster::new(params(8, 0.0105), TS, 8.0).unwrap_err();
        assert!(
            e.to_string()
                .contains("forecast.ar_sample_period_s = 0.0105: must be a whole multiple"),
            "{e}"
        );
        let e = ArForecaster::new(params(0, 0.1), TS, 8.0).unwrap_err();
        assert!(e.to_string().contains("forecast.ar_order = 0"), "{e}");
        let mut p = params(8, 0.1);
        p.memory_s = f64::NAN;
        let e = ArForecaster::new(p, TS, 8.0).unwrap_err();
        assert!(e.to_string().contains("forecast.ar_memory_s = NaN"), "{e}");
    }

    #[test]
    fn the_selector_falls_back_to_the_filter_until_ready_and_restarts_on_a_reset() {
        use wec_config::{EstimatorConfig, FilterKind, WecConfig};
        let est = EstimatorConfig::default();
        let filter = Filter::new(
            FilterKind::Ekf,
            &WecConfig::default(),
            &wec_model::HydroTable::default(),
            est.tuning(FilterKind::Ekf),
            TS,
        )
        .unwrap();
        let config = ForecastConfig {
            method: ForecastMethod::Autoregressive,
            ar_order: 32,
            ar_sample_period_s: 0.25,
            ..ForecastConfig::default()
        };
        let mut fc = ExcitationForecaster::new(&config, TS).unwrap();
        assert_eq!(fc.method(), ForecastMethod::Autoregressive);
        let n = config.horizon_count();
        let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
        let (mut fm, mut fv) = (vec![0.0; n], vec![0.0; n]);
        fc.forecast_into(&filter, 0.25, &mut m, &mut v);
        filter.forecast_into(0.25, &mut fm, &mut fv);
        assert_eq!((&m, &v), (&fm, &fv), "not ready: the filter's own forecast");
        // Converging estimates are not fitted.
        for k in 0..60_000u64 {
            fc.observe(
                k,
                sea(k as f64 * TS),
                1.0,
                wec_messages::ESTIMATE_CONVERGING,
            );
        }
        fc.forecast_into(&filter, 0.25, &mut m, &mut v);
        assert_eq!(m, fm);
        for k in 60_000..120_000u64 {
            fc.observe(k, sea(k as f64 * TS), 1.0, 0);
        }
        fc.forecast_into(&filter, 0.25, &mut m, &mut v);
        assert_ne!(m, fm);
        assert!(
            (m[8] - sea(119.999 + 2.0)).abs() < 5e3,
            "{}",
            m[8] - sea(121.999)
        );
        fc.observe(120_000, 0.0, 1.0, wec_messages::ESTIMATE_FILTER_RESET);
        fc.forecast_into(&filter, 0.25, &mut m, &mut v);
        assert_eq!(m, fm, "after a reset: the filter's own forecast again");
        let filter_only = ForecastConfig {
            method: ForecastMethod::Filter,
            ..config
        };
        assert_eq!(
            ExcitationForecaster::new(&filter_only, TS).unwrap(),
            ExcitationForecaster::Filter
        );
    }
}
