//! The predictive law (docs/model.md section 9.6): a receding-horizon controller on the f_ex
//! forecast, with the force and stroke limits in its problem.
//!
//! At each forecast (the estimator publishes one every 10 estimates by default, f_ex at 0 to
//! 8 s) it plans the PTO force over the next `horizon_steps` intervals of `step_s` (zero-order
//! hold) on the linear heave model of the floater (mass and added mass at infinity, hydrostatic
//! and PTO spring, the fourth-order radiation state space of `config/wec.toml`; no drag, no
//! friction), started from the estimate's z and v and the law's own radiation states (the state
//! space driven by the estimated velocity). With a zero-order hold the mean velocity over an
//! interval is exactly `(z_{i+1} - z_i) / dt`, so the problem is
//!
//! ```text
//! minimise  J(f) = sum_i [ f_i (z_{i+1} - z_i) + k dt f_i^2 ] + rho sum_j h(z_j)
//!           over |f_i| <= a F_max,     h(z) = max(0, |z| - b z_max)^2,
//!           z_j = p_j x0 + sum_{i<j} g_{j-1-i} (f_i + w_i)
//! ```
//!
//! the electrical energy lost (the absorbed energy's opposite plus the copper loss `k f^2`) plus
//! a penalty on heave beyond a soft stroke, `w_i` the forecast's mean over interval i (zero past
//! its last horizon: the mean of an unknown future wave). The plant's response to its own force
//! is passive, so the energy term is convex and, with the copper loss, strictly so: the problem
//! is a small convex QP with a box. It is solved by `iterations` steps of accelerated projected
//! gradient (FISTA, step 1/L with L the Hessian's largest eigenvalue, found once at
//! construction), warm-started from the previous plan, on fixed-size arrays (at most
//! [`MAX_STEPS`] intervals: nothing allocates after construction). The force of the plan's
//! current interval is sent (as the command's feed-forward, no damping) until the next forecast;
//! the feed-forward law's stroke guard and force limit finish it, as for the other laws.
//!
//! Without a usable forecast (none yet, older than `max_forecast_age_s`, from a converging or
//! reset filter, non-finite) or a usable estimate, the law is the excitation feed-forward
//! ([`ExcitationFeedforward`]), which it runs on every estimate so that its design is current.

// The solver's loops index several fixed arrays in step (convolutions over the plan): indices
// read as the formulas in the module docs.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix4, SMatrix, Vector4};
use serde::Serialize;
use wec_config::WecConfig;
use wec_messages::{
    ESTIMATE_CONVERGING, ESTIMATE_FILTER_RESET, Estimate, ExcitationForecast, FORECAST_MAX_HORIZONS,
};
use wec_model::HydroTable;
use wec_model::physics::{HeaveMatrix, HeaveModel, HeaveState, QR, V, Z};
use wec_model::pto::CopperLoss;

use crate::laws::{ExcitationFeedforward, LawStatus, Tuning};
use crate::{Controller, Forecast, Setpoint};

/// The longest horizon the law plans over, in intervals.
pub const MAX_STEPS: usize = 32;

/// The predictive law's tuning. The defaults were chosen on the tuning seeds of the other laws
/// (buoys 1001 to 1003 of S1 and S3, never the scored records), with
/// `cargo run --release -p wec-eval --example controller_tuning -- laws=predictive ...`
/// (docs/model.md section 9.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PredictiveTuning {
    /// The plan's interval, s (the forecast's spacing by default).
    pub step_s: f64,
    /// The plan's length in intervals (at most [`MAX_STEPS`]).
    pub horizon_steps: usize,
    /// The force the plan may use, as a fraction of the force limit.
    pub force_fraction: f64,
    /// The stroke penalty starts at this fraction of the stroke limit.
    pub soft_stroke: f64,
    /// Weight of the stroke penalty, J/m^2 (per interval and metre beyond the soft stroke).
    pub stroke_weight_j_per_m2: f64,
    /// The copper loss's weight in the objective, as a multiple of the generator's (above 1:
    /// force is dearer than its loss alone, which keeps the plan from reactive power that a
    /// forecast error or the model's missing drag and friction turn into loss).
    pub loss_weight: f64,
    /// The weight (0 to 1) of the floater's stored energy at the plan's end, counted as if
    /// absorbed (without it a finite plan profits from emptying the buoy's spring into the PTO
    /// at its end, a third of a period ahead in these seas).
    pub terminal_weight: f64,
    /// The forecast is trusted less with its horizon: its mean over an interval starting t
    /// after now is scaled by `max(0, 1 - t / forecast_fade_s)` (the forecast's skill falls to
    /// nothing a couple of seconds ahead in S1, docs/model.md 9.7: a plan on a forecast worse
    /// than none loses power). `f64::INFINITY`: no fade.
    pub forecast_fade_s: f64,
    /// Also scale by the forecast's own confidence, `max(0, 1 - var(h) / var(f_ex))` (the
    /// variance of the estimated f_ex over the last minutes as var(f_ex)): a better-calibrated
    /// forecaster is then used further ahead without retuning.
    pub variance_shrink: bool,
    /// Projected-gradient iterations per forecast.
    pub iterations: usize,
    /// A plan older than this is not used (the feed-forward takes over), s.
    pub max_forecast_age_s: f64,
}

impl Default for PredictiveTuning {
    fn default() -> Self {
        Self {
            step_s: 0.125,
            horizon_steps: 32,
            force_fraction: 1.0,
            soft_stroke: 0.75,
            stroke_weight_j_per_m2: 1e6,
            loss_weight: 2.0,
            terminal_weight: 0.9,
            forecast_fade_s: f64::INFINITY,
            variance_shrink: false,
            iterations: 20,
            max_forecast_age_s: 0.1,
        }
    }
}

/// A forecast held by value (fixed arrays), as a process keeps the newest one it received: from
/// an [`ExcitationForecast`] message, or filled by a filter in-process.
#[derive(Debug, Clone, PartialEq)]
pub struct ForecastSnapshot {
    origin_seq: u64,
    len: usize,
    horizons_s: [f64; FORECAST_MAX_HORIZONS],
    f_ex_n: [f64; FORECAST_MAX_HORIZONS],
    var_f_ex_n2: [f64; FORECAST_MAX_HORIZONS],
}

impl Default for ForecastSnapshot {
    fn default() -> Self {
        Self {
            origin_seq: 0,
            len: 0,
            horizons_s: [0.0; FORECAST_MAX_HORIZONS],
            f_ex_n: [0.0; FORECAST_MAX_HORIZONS],
            var_f_ex_n2: [0.0; FORECAST_MAX_HORIZONS],
        }
    }
}

impl ForecastSnapshot {
    /// Copies a received forecast; false (and the snapshot left empty) for one a law must not
    /// use: from a converging or reset filter, with no horizons, a spacing that is not a
    /// positive number, or a non-finite prediction.
    pub fn set_from_message(&mut self, m: &ExcitationForecast) -> bool {
        let n = (m.horizon_count as usize).min(FORECAST_MAX_HORIZONS);
        let step = m.horizon_step_s;
        let bad_flags = m.flags & (ESTIMATE_CONVERGING | ESTIMATE_FILTER_RESET) != 0;
        if bad_flags || n == 0 || !(step.is_finite() && step > 0.0) {
            self.len = 0;
            return false;
        }
        self.fill(m.seq, step, n, |f, v| {
            f.copy_from_slice(&m.f_ex_n[..n]);
            v.copy_from_slice(&m.var_f_ex_n2[..n]);
        })
    }

    /// Fills the snapshot with `n` horizons `step_s` apart from sample `origin_seq`, `write`
    /// writing the predictions and their variances (e.g. `wec_filters::Filter::forecast_into`);
    /// false (and the snapshot left empty) if a prediction is not finite.
    pub fn fill(
        &mut self,
        origin_seq: u64,
        step_s: f64,
        n: usize,
        write: impl FnOnce(&mut [f64], &mut [f64]),
    ) -> bool {
        let n = n.min(FORECAST_MAX_HORIZONS);
        write(&mut self.f_ex_n[..n], &mut self.var_f_ex_n2[..n]);
        for (j, h) in self.horizons_s[..n].iter_mut().enumerate() {
            *h = j as f64 * step_s;
        }
        self.origin_seq = origin_seq;
        let ok = self.f_ex_n[..n].iter().all(|f| f.is_finite());
        self.len = if ok { n } else { 0 };
        ok
    }

    /// Whether it holds a forecast.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Forecast for ForecastSnapshot {
    fn origin_seq(&self) -> u64 {
        self.origin_seq
    }
    fn horizons_s(&self) -> &[f64] {
        &self.horizons_s[..self.len]
    }
    fn f_ex_n(&self) -> &[f64] {
        &self.f_ex_n[..self.len]
    }
    fn var_f_ex_n2(&self) -> &[f64] {
        &self.var_f_ex_n2[..self.len]
    }
}

/// The horizon problem: the model's responses over the plan and the solver's state.
#[derive(Debug, Clone)]
pub struct HorizonPlanner {
    n: usize,
    dt_s: f64,
    /// Row z of Phi^j, j = 1..=n (at index j - 1).
    free: [[f64; 6]; MAX_STEPS],
    /// Markov parameters: z after m + 1 intervals per newton held over the first, m = 0..n-1.
    markov: [f64; MAX_STEPS],
    /// Row v of Phi^n and the Markov parameters of v (the plan's end velocity).
    free_v_end: [f64; 6],
    markov_v: [f64; MAX_STEPS],
    /// gamma S / 2 and gamma M / 2: the stored energy's weight at the plan's end.
    terminal_spring: f64,
    terminal_mass: f64,
    v_free_end: f64,
    v_end: f64,
    copper_dt: f64,
    force_max_n: f64,
    soft_stroke_m: f64,
    stroke_weight: f64,
    fade_s: f64,
    variance_shrink: bool,
    iterations: usize,
    inv_lipschitz: f64,
    /// The forecast's mean over each interval, N.
    w: [f64; MAX_STEPS],
    /// The free response (x0 and the forecast, no PTO force), z_j at index j - 1.
    z_free: [f64; MAX_STEPS],
    z0: f64,
    /// The plan, N.
    plan: [f64; MAX_STEPS],
    // Solver scratch.
    grad: [f64; MAX_STEPS],
    z: [f64; MAX_STEPS + 1],
    adj: [f64; MAX_STEPS + 1],
}

impl HorizonPlanner {
    /// The planner for the device of `wec` with `tuning`.
    pub fn new(wec: &WecConfig, tuning: &PredictiveTuning) -> Self {
        let n = tuning.horizon_steps.clamp(1, MAX_STEPS);
        let dt = if tuning.step_s.is_finite() && tuning.step_s > 0.0 {
            tuning.step_s
        } else {
            PredictiveTuning::default().step_s
        };
        let (phi, gamma) = zoh(wec, dt);
        let mut free = [[0.0; 6]; MAX_STEPS];
        let mut markov = [0.0; MAX_STEPS];
        let mut markov_v = [0.0; MAX_STEPS];
        let mut pow = HeaveMatrix::identity();
        for j in 0..n {
            markov[j] = (pow * gamma)[Z];
            markov_v[j] = (pow * gamma)[V];
            pow = phi * pow;
            for (c, x) in free[j].iter_mut().enumerate() {
                *x = pow[(Z, c)];
            }
        }
        let mut free_v_end = [0.0; 6];
        for (c, x) in free_v_end.iter_mut().enumerate() {
            *x = pow[(V, c)];
        }
        let gamma_t = tuning.terminal_weight.clamp(0.0, 1.0);
        let mut p = Self {
            n,
            dt_s: dt,
            free,
            markov,
            free_v_end,
            markov_v,
            terminal_spring: 0.5 * gamma_t * wec.floater.total_stiffness_n_per_m(),
            terminal_mass: 0.5 * gamma_t * wec.floater.total_mass_kg(),
            v_free_end: 0.0,
            v_end: 0.0,
            copper_dt: CopperLoss::new(&wec.generator).coefficient_w_per_n2
                * tuning.loss_weight.max(0.0)
                * dt,
            force_max_n: tuning.force_fraction.clamp(0.0, 1.0) * wec.converter.force_limit_n,
            soft_stroke_m: tuning.soft_stroke.max(0.0) * wec.stroke.limit_m,
            stroke_weight: tuning.stroke_weight_j_per_m2.max(0.0),
            fade_s: if tuning.forecast_fade_s > 0.0 {
                tuning.forecast_fade_s
            } else {
                f64::INFINITY
            },
            variance_shrink: tuning.variance_shrink,
            iterations: tuning.iterations,
            inv_lipschitz: 0.0,
            w: [0.0; MAX_STEPS],
            z_free: [0.0; MAX_STEPS],
            z0: 0.0,
            plan: [0.0; MAX_STEPS],
            grad: [0.0; MAX_STEPS],
            z: [0.0; MAX_STEPS + 1],
            adj: [0.0; MAX_STEPS + 1],
        };
        p.inv_lipschitz = 1.0 / p.lipschitz();
        p
    }

    /// The plan's interval, s.
    pub fn step_s(&self) -> f64 {
        self.dt_s
    }

    /// The plan's length in intervals.
    pub fn steps(&self) -> usize {
        self.n
    }

    /// The plan, N (the force of each interval).
    pub fn plan(&self) -> &[f64] {
        &self.plan[..self.n]
    }

    /// Forgets the plan (the next solve starts from zero force).
    pub fn reset(&mut self) {
        self.plan = [0.0; MAX_STEPS];
    }

    /// Sets the forecast's mean over each interval, from `forecast` starting `offset_s` after
    /// its origin (Simpson's rule on the forecast linearly interpolated; zero beyond its last
    /// horizon), each faded with its horizon (`PredictiveTuning::forecast_fade_s`,
    /// `variance_shrink` with `signal_var_n2` the variance of f_ex). False if the forecast has
    /// no horizons.
    pub fn set_forecast(
        &mut self,
        forecast: &dyn Forecast,
        offset_s: f64,
        signal_var_n2: f64,
    ) -> bool {
        let (h, f, var) = (
            forecast.horizons_s(),
            forecast.f_ex_n(),
            forecast.var_f_ex_n2(),
        );
        let len = h.len().min(f.len());
        if len == 0 {
            return false;
        }
        let (h, f) = (&h[..len], &f[..len]);
        let use_var = self.variance_shrink && var.len() >= len && signal_var_n2 > 0.0;
        let mut cursor_v = 0usize;
        let mut confidence = |t: f64| -> f64 {
            if !use_var {
                return 1.0;
            }
            while cursor_v + 1 < len && h[cursor_v + 1] <= t {
                cursor_v += 1;
            }
            let v = var[cursor_v];
            if v.is_finite() {
                (1.0 - v / signal_var_n2).clamp(0.0, 1.0)
            } else {
                0.0
            }
        };
        let mut cursor = 0usize;
        let mut at = |t: f64| -> f64 {
            if t <= h[0] {
                return f[0];
            }
            if t > h[len - 1] {
                return 0.0;
            }
            while cursor + 1 < len && h[cursor + 1] < t {
                cursor += 1;
            }
            let (a, b) = (cursor, (cursor + 1).min(len - 1));
            let span = h[b] - h[a];
            if span <= 0.0 {
                return f[a];
            }
            f[a] + (f[b] - f[a]) * (t - h[a]) / span
        };
        let dt = self.dt_s;
        for i in 0..self.n {
            let t0 = offset_s + i as f64 * dt;
            let (fa, fm, fb) = (at(t0), at(t0 + 0.5 * dt), at(t0 + dt));
            // The fade from now, not from the forecast's origin.
            let ahead = i as f64 * dt;
            let fade = (1.0 - ahead / self.fade_s).max(0.0) * confidence(t0 + 0.5 * dt);
            self.w[i] = fade * (fa + 4.0 * fm + fb) / 6.0;
        }
        true
    }

    /// The predicted heave after each interval for the plan in use and the forecast set, from
    /// state `x0` (z_j at index j - 1).
    pub fn predicted_heave(&mut self, x0: &HeaveState) -> &[f64] {
        self.free_response(x0);
        let plan = self.plan;
        self.heave(&plan);
        &self.z[1..=self.n]
    }

    /// Plans from state `x0` ([z, v, radiation states]) with the forecast set: the plan's
    /// first force, N.
    pub fn solve(&mut self, x0: &HeaveState) -> f64 {
        self.free_response(x0);
        let n = self.n;
        let lim = self.force_max_n;
        let mut x = self.plan;
        for v in x[..n].iter_mut() {
            *v = v.clamp(-lim, lim);
        }
        let mut y = x;
        let mut t = 1.0f64;
        for _ in 0..self.iterations {
            self.gradient(&y, self.soft_stroke_m, true);
            let mut next = [0.0; MAX_STEPS];
            for i in 0..n {
                next[i] = (y[i] - self.inv_lipschitz * self.grad[i]).clamp(-lim, lim);
            }
            let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
            let beta = (t - 1.0) / t_next;
            for i in 0..n {
                y[i] = next[i] + beta * (next[i] - x[i]);
            }
            x = next;
            t = t_next;
        }
        if x[..n].iter().all(|v| v.is_finite()) {
            self.plan = x;
        } else {
            self.plan = [0.0; MAX_STEPS];
        }
        self.plan[0]
    }

    /// The objective J of `f` (with the free response of the last solve), J.
    pub fn objective(&mut self, f: &[f64]) -> f64 {
        let mut x = [0.0; MAX_STEPS];
        x[..self.n].copy_from_slice(&f[..self.n]);
        self.heave(&x);
        let mut j = 0.0;
        for i in 0..self.n {
            j += x[i] * (self.z[i + 1] - self.z[i]) + self.copper_dt * x[i] * x[i];
            let e = (self.z[i + 1].abs() - self.soft_stroke_m).max(0.0);
            j += self.stroke_weight * e * e;
        }
        let zn = self.z[self.n];
        j - self.terminal_spring * zn * zn - self.terminal_mass * self.v_end * self.v_end
    }

    fn free_response(&mut self, x0: &HeaveState) {
        self.z0 = x0[Z];
        for j in 0..self.n {
            let mut z: f64 = self.free[j].iter().zip(x0.iter()).map(|(a, b)| a * b).sum();
            for i in 0..=j {
                z += self.markov[j - i] * self.w[i];
            }
            self.z_free[j] = z;
        }
        let n = self.n;
        let mut v: f64 = self
            .free_v_end
            .iter()
            .zip(x0.iter())
            .map(|(a, b)| a * b)
            .sum();
        for i in 0..n {
            v += self.markov_v[n - 1 - i] * self.w[i];
        }
        self.v_free_end = v;
    }

    /// z[0] = z0, z[j] for the forces `f` (free response included).
    fn heave(&mut self, f: &[f64; MAX_STEPS]) {
        self.z[0] = self.z0;
        for j in 0..self.n {
            let mut z = self.z_free[j];
            for i in 0..=j {
                z += self.markov[j - i] * f[i];
            }
            self.z[j + 1] = z;
        }
        let n = self.n;
        let mut v = self.v_free_end;
        for i in 0..n {
            v += self.markov_v[n - 1 - i] * f[i];
        }
        self.v_end = v;
    }

    /// The gradient of J at `f` into `self.grad`; `affine` false drops the free response (the
    /// Hessian's product with `f`, the penalty taken as active from `soft` on).
    fn gradient(&mut self, f: &[f64; MAX_STEPS], soft: f64, affine: bool) {
        let n = self.n;
        let (zf, vf, z0) = (self.z_free, self.v_free_end, self.z0);
        if !affine {
            self.z_free = [0.0; MAX_STEPS];
            self.v_free_end = 0.0;
            self.z0 = 0.0;
        }
        self.heave(f);
        if !affine {
            (self.z_free, self.v_free_end, self.z0) = (zf, vf, z0);
        }
        let (tz, tv) = (
            2.0 * self.terminal_spring * self.z[n],
            2.0 * self.terminal_mass * self.v_end,
        );
        // adj[j] = dJ/dz_j for j = 1..=n.
        for j in 1..=n {
            let next = if j < n { f[j] } else { 0.0 };
            let z = self.z[j];
            let e = (z.abs() - soft).max(0.0);
            self.adj[j] = f[j - 1] - next + 2.0 * self.stroke_weight * e * z.signum();
        }
        for m in 0..n {
            let mut g = self.z[m + 1] - self.z[m] + 2.0 * self.copper_dt * f[m];
            for j in (m + 1)..=n {
                g += self.markov[j - 1 - m] * self.adj[j];
            }
            if affine {
                g -= tz * self.markov[n - 1 - m] + tv * self.markov_v[n - 1 - m];
            }
            self.grad[m] = g;
        }
    }

    /// The largest eigenvalue of J's Hessian with the stroke penalty active everywhere (power
    /// iteration; deterministic).
    fn lipschitz(&mut self) -> f64 {
        let n = self.n;
        let mut v = [0.0; MAX_STEPS];
        for (i, x) in v[..n].iter_mut().enumerate() {
            *x = 1.0 + 0.1 * i as f64;
        }
        let mut lambda = 0.0;
        for _ in 0..200 {
            let norm = v[..n].iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm.is_nan() || norm <= 0.0 {
                break;
            }
            for x in v[..n].iter_mut() {
                *x /= norm;
            }
            self.gradient(&v, 0.0, false);
            lambda = (0..n).map(|i| v[i] * self.grad[i]).sum::<f64>();
            v[..n].copy_from_slice(&self.grad[..n]);
        }
        // A margin for the power iteration's underestimate.
        (1.05 * lambda)
            .max(2.0 * self.copper_dt)
            .max(f64::MIN_POSITIVE)
    }
}

/// The linear heave model's zero-order-hold discretisation over `dt_s`: (Phi, Gamma), the
/// input a force on the floater (the PTO's or the excitation).
fn zoh(wec: &WecConfig, dt_s: f64) -> (HeaveMatrix, HeaveState) {
    let (a, b) = HeaveModel::linear(wec).linear_system();
    let mut aug = SMatrix::<f64, 7, 7>::zeros();
    aug.fixed_view_mut::<6, 6>(0, 0).copy_from(&(a * dt_s));
    aug.fixed_view_mut::<6, 1>(0, 6).copy_from(&(b * dt_s));
    let e = aug.exp();
    (
        e.fixed_view::<6, 6>(0, 0).into_owned(),
        e.fixed_view::<6, 1>(0, 6).into_owned(),
    )
}

/// The radiation states driven by the estimated velocity (zero-order hold per sample).
#[derive(Debug, Clone, Copy, PartialEq)]
struct RadiationObserver {
    phi: Matrix4<f64>,
    gamma: Vector4<f64>,
    q: Vector4<f64>,
}

impl RadiationObserver {
    fn new(wec: &WecConfig, dt_s: f64) -> Self {
        let (a, _) = HeaveModel::linear(wec).linear_system();
        let mut aug = SMatrix::<f64, 5, 5>::zeros();
        aug.fixed_view_mut::<4, 4>(0, 0)
            .copy_from(&(a.fixed_view::<4, 4>(QR, QR) * dt_s));
        aug.fixed_view_mut::<4, 1>(0, 4)
            .copy_from(&(a.fixed_view::<4, 1>(QR, V) * dt_s));
        let e = aug.exp();
        Self {
            phi: e.fixed_view::<4, 4>(0, 0).into_owned(),
            gamma: e.fixed_view::<4, 1>(0, 4).into_owned(),
            q: Vector4::zeros(),
        }
    }

    fn step(&mut self, v_mps: f64) {
        self.q = self.phi * self.q + self.gamma * v_mps;
        if !self.q.iter().all(|x| x.is_finite()) {
            self.q = Vector4::zeros();
        }
    }
}

/// The predictive law: the receding-horizon plan on the forecast (module docs), the excitation
/// feed-forward without a usable forecast.
#[derive(Debug, Clone)]
pub struct Predictive {
    ff: ExcitationFeedforward,
    planner: HorizonPlanner,
    radiation: RadiationObserver,
    period_s: f64,
    max_age_samples: u64,
    /// The origin of the last forecast planned on.
    last_origin: Option<u64>,
    /// The estimate the plan was made at.
    planned_at: Option<u64>,
    /// Running mean square of the estimated f_ex (2 min time constant), N^2.
    f_ex_ms_n2: f64,
    ms_gain: f64,
}

impl Predictive {
    /// The law for the device of `wec` and `hydro`.
    pub fn new(wec: &WecConfig, hydro: &HydroTable, tuning: &Tuning) -> Self {
        let period_s = wec.sensors.period_s;
        let age = tuning.predictive.max_forecast_age_s;
        let age = if age.is_finite() && age >= 0.0 {
            age
        } else {
            0.0
        };
        Self {
            ff: ExcitationFeedforward::new(wec, hydro, tuning),
            planner: HorizonPlanner::new(wec, &tuning.predictive),
            radiation: RadiationObserver::new(wec, period_s),
            period_s,
            max_age_samples: (age / period_s).round() as u64,
            last_origin: None,
            planned_at: None,
            f_ex_ms_n2: 0.0,
            ms_gain: (period_s / 120.0).min(1.0),
        }
    }

    /// The planner (its plan and model), for tests and reports.
    pub fn planner(&self) -> &HorizonPlanner {
        &self.planner
    }

    fn forget(&mut self) {
        self.radiation.q = Vector4::zeros();
        self.planner.reset();
        self.last_origin = None;
        self.planned_at = None;
    }

    /// Plans on `forecast` if it is new and usable at estimate `e`.
    fn plan_on(&mut self, e: &Estimate, forecast: &dyn Forecast) {
        let origin = forecast.origin_seq();
        if self.last_origin == Some(origin) || e.seq < origin {
            return;
        }
        let age = e.seq - origin;
        if age > self.max_age_samples || !forecast.f_ex_n().iter().all(|f| f.is_finite()) {
            return;
        }
        if !self
            .planner
            .set_forecast(forecast, age as f64 * self.period_s, self.f_ex_ms_n2)
        {
            return;
        }
        self.last_origin = Some(origin);
        let mut x0 = HeaveState::zeros();
        x0[Z] = e.z_m;
        x0[V] = e.v_mps;
        x0.fixed_rows_mut::<4>(QR).copy_from(&self.radiation.q);
        self.planner.solve(&x0);
        self.planned_at = Some(e.seq);
        self.ff.status_mut().solves += 1;
    }

    /// The plan's force now, if the plan is fresh.
    fn planned_force(&self, e: &Estimate) -> Option<f64> {
        let at = self.planned_at?;
        let age = e.seq.checked_sub(at)?;
        if age > self.max_age_samples {
            return None;
        }
        let i = (age as f64 * self.period_s / self.planner.step_s()) as usize;
        self.planner.plan().get(i).copied()
    }
}

impl Controller for Predictive {
    fn name(&self) -> &'static str {
        crate::ControllerKind::Predictive.as_str()
    }

    fn wants_forecast(&self) -> bool {
        true
    }

    fn status(&self) -> LawStatus {
        self.ff.status()
    }

    fn update(&mut self, e: &Estimate, forecast: Option<&dyn Forecast>) -> Setpoint {
        let raw = match self.ff.unfinished(e) {
            Ok(sp) => sp,
            Err(fallback) => {
                self.forget();
                return fallback;
            }
        };
        self.radiation.step(e.v_mps);
        self.f_ex_ms_n2 += self.ms_gain * (e.f_ex_n * e.f_ex_n - self.f_ex_ms_n2);
        if let Some(f) = forecast {
            self.plan_on(e, f);
        }
        let sp = match self.planned_force(e) {
            Some(force_n) => Setpoint {
                force_n,
                damping_n_s_per_m: 0.0,
                stiffness_n_per_m: 0.0,
            },
            None => {
                self.ff.status_mut().forecast_fallbacks += 1;
                raw
            }
        };
        self.ff.finish(e, sp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate(seq: u64, f_ex_n: f64, z_m: f64, v_mps: f64) -> Estimate {
        Estimate {
            seq,
            f_ex_n,
            z_m,
            v_mps,
            ..Estimate::default()
        }
    }

    /// A forecast of `f(t)` from sample `origin`, at the estimator's default horizons.
    fn forecast(origin: u64, f: impl Fn(f64) -> f64) -> ForecastSnapshot {
        let mut s = ForecastSnapshot::default();
        assert!(s.fill(origin, 0.25, 33, |m, v| {
            for (j, (m, v)) in m.iter_mut().zip(v.iter_mut()).enumerate() {
                *m = f(j as f64 * 0.25);
                *v = 1e8;
            }
        }));
        s
    }

    #[test]
    fn the_gradient_is_the_objectives() {
        let wec = WecConfig::default();
        let mut p = HorizonPlanner::new(
            &wec,
            &PredictiveTuning {
                terminal_weight: 0.7,
                ..PredictiveTuning::default()
            },
        );
        let fc = forecast(0, |t| 3e5 * (0.6 * t).cos());
        assert!(p.set_forecast(&fc, 0.0, 0.0));
        let mut x0 = HeaveState::zeros();
        x0[Z] = 1.0;
        x0[V] = -0.3;
        p.free_response(&x0);
        let mut f = [0.0; MAX_STEPS];
        for (i, x) in f.iter_mut().enumerate() {
            *x = 1e5 * (0.3 * i as f64).sin();
        }
        p.gradient(&f, p.soft_stroke_m, true);
        let g = p.grad;
        for m in [0, 3, 9, 15] {
            let h = 1.0;
            let (mut a, mut b) = (f, f);
            a[m] += h;
            b[m] -= h;
            let fd = (p.objective(&a) - p.objective(&b)) / (2.0 * h);
            assert!(
                (fd - g[m]).abs() <= 1e-5 * g[m].abs().max(1e-3),
                "{m}: {fd} vs {}",
                g[m]
            );
        }
    }

    #[test]
    fn the_model_is_the_linear_floater() {
        // The Markov parameters against RK4 on the heave model: 1 N over the first interval.
        let wec = WecConfig::default();
        let p = HorizonPlanner::new(&wec, &PredictiveTuning::default());
        let m = HeaveModel::linear(&wec);
        let sub = 1000;
        let h = p.step_s() / sub as f64;
        let mut x = HeaveState::zeros();
        for j in 0..p.steps() {
            let u = if j == 0 { 1.0 } else { 0.0 };
            for _ in 0..sub {
                let k1 = m.derivative(&x, 0.0, u, 0.0);
                let k2 = m.derivative(&(x + k1 * (0.5 * h)), 0.0, u, 0.0);
                let k3 = m.derivative(&(x + k2 * (0.5 * h)), 0.0, u, 0.0);
                let k4 = m.derivative(&(x + k3 * h), 0.0, u, 0.0);
                x += (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (h / 6.0);
            }
            let scale = p.markov[0].abs();
            assert!(
                (x[Z] - p.markov[j]).abs() < 1e-6 * scale.max(x[Z].abs()) + 1e-15,
                "{j}: {} vs {}",
                x[Z],
                p.markov[j]
            );
        }
        assert!(p.markov[0] > 0.0);
    }

    #[test]
    fn never_commands_beyond_the_force_limit_and_plans_within_the_stroke() {
        let wec = WecConfig::default();
        let lim = wec.converter.force_limit_n;
        let zmax = wec.stroke.limit_m;
        let mut p = HorizonPlanner::new(
            &wec,
            &PredictiveTuning {
                iterations: 200,
                ..PredictiveTuning::default()
            },
        );
        // A wave that would carry the floater 2.3 m out with no PTO force.
        let fc = forecast(0, |t| 4.5e5 * (0.5 * t).sin());
        assert!(p.set_forecast(&fc, 0.0, 0.0));
        let x0 = HeaveState::zeros();
        p.reset();
        let free_max = p
            .predicted_heave(&x0)
            .iter()
            .fold(0.0f64, |m, z| m.max(z.abs()));
        assert!(free_max > zmax * 1.3, "{free_max}");
        p.solve(&x0);
        assert!(p.plan().iter().all(|f| f.abs() <= lim));
        let planned_max = p
            .predicted_heave(&x0)
            .iter()
            .fold(0.0f64, |m, z| m.max(z.abs()));
        assert!(planned_max < zmax, "planned {planned_max} m");
        // Without the penalty the plan would go past the stroke.
        let mut loose = HorizonPlanner::new(
            &wec,
            &PredictiveTuning {
                iterations: 200,
                stroke_weight_j_per_m2: 0.0,
                ..PredictiveTuning::default()
            },
        );
        loose.set_forecast(&fc, 0.0, 0.0);
        loose.solve(&x0);
        let loose_max = loose
            .predicted_heave(&x0)
            .iter()
            .fold(0.0f64, |m, z| m.max(z.abs()));
        assert!(loose_max > planned_max, "{loose_max} vs {planned_max}");

        // The law: every setpoint within the limit, on estimates and forecasts of that sea.
        let hydro = HydroTable::default();
        let mut law = Predictive::new(&wec, &hydro, &Tuning::default());
        let mut solves = 0;
        for k in 0..20_000u64 {
            let t = k as f64 * 1e-3;
            let e = estimate(
                k,
                4.5e5 * (0.5 * t).sin(),
                1.4 * (0.5 * t).sin(),
                0.7 * (0.5 * t).cos(),
            );
            let fc = forecast(k, |h| 4.5e5 * (0.5 * (t + h)).sin());
            let sp = law.update(&e, (k % 10 == 0).then_some(&fc as &dyn Forecast));
            assert!(sp.force_n.abs() <= lim && sp.force_n.is_finite(), "{sp:?}");
            assert!(sp.damping_n_s_per_m >= 0.0);
            solves += 1;
        }
        assert_eq!(law.status().solves, solves / 10);
    }

    #[test]
    fn falls_back_to_the_feedforward_without_a_usable_forecast() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let tuning = Tuning::default();
        let mut law = Predictive::new(&wec, &hydro, &tuning);
        let mut ff = ExcitationFeedforward::new(&wec, &hydro, &tuning);
        let sea = |t: f64| 1.5e5 * (0.7 * t).cos();
        let mut stale = forecast(0, sea);
        for k in 0..90_000u64 {
            let t = k as f64 * 1e-3;
            let e = estimate(k, sea(t), 0.3 * (0.7 * t).sin(), 0.2 * (0.7 * t).cos());
            let want = ff.update(&e, None);
            let fc = if k < 30_000 {
                None // no forecast yet
            } else if k < 60_000 {
                Some(stale.clone()) // the same old forecast, never renewed
            } else {
                let mut bad = forecast(k, sea);
                bad.f_ex_n[3] = f64::NAN; // not finite (after the snapshot's own check)
                Some(bad)
            };
            let got = law.update(&e, fc.as_ref().map(|f| f as &dyn Forecast));
            assert_eq!(got, want, "sample {k}");
        }
        assert_eq!(law.status().solves, 0);
        assert_eq!(law.status().forecast_fallbacks, 90_000);
        // A fresh forecast is planned on; once it is older than the limit, the feed-forward.
        stale = forecast(90_000, sea);
        let e = estimate(90_000, sea(90.0), 0.0, 0.2);
        let want = ff.update(&e, None);
        let got = law.update(&e, Some(&stale));
        assert_eq!(law.status().solves, 1);
        assert_ne!(got, want);
        for k in 90_001..90_500u64 {
            let t = k as f64 * 1e-3;
            let e = estimate(k, sea(t), 0.0, 0.2);
            let want = ff.update(&e, None);
            let got = law.update(&e, Some(&stale));
            if k - 90_000 > 100 {
                assert_eq!(got, want, "stale at {k}");
            }
        }
    }

    #[test]
    fn non_finite_inputs_give_a_safe_command() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let fb = Setpoint::damping(wec.converter.fallback_damping_n_s_per_m);
        let mut law = Predictive::new(&wec, &hydro, &Tuning::default());
        let fc = forecast(0, |t| 1e5 * t.cos());
        for (k, e) in [
            estimate(0, f64::NAN, 0.0, 0.0),
            estimate(1, 1e5, f64::INFINITY, 0.0),
            estimate(2, 1e5, 0.0, f64::NAN),
        ]
        .into_iter()
        .enumerate()
        {
            assert_eq!(law.update(&e, Some(&fc)), fb, "{k}");
        }
        // A forecast message from a converging filter, or with a bad spacing, is refused.
        let mut m = ExcitationForecast {
            horizon_count: 33,
            horizon_step_s: 0.25,
            flags: ESTIMATE_CONVERGING,
            ..ExcitationForecast::default()
        };
        let mut s = ForecastSnapshot::default();
        assert!(!s.set_from_message(&m) && s.is_empty());
        m.flags = 0;
        m.horizon_step_s = f64::NAN;
        assert!(!s.set_from_message(&m));
        m.horizon_step_s = 0.25;
        m.f_ex_n[2] = f64::INFINITY;
        assert!(!s.set_from_message(&m));
        m.f_ex_n[2] = 5.0;
        assert!(s.set_from_message(&m));
        assert_eq!(s.horizons_s().len(), 33);
        assert_eq!((s.horizons_s()[2], s.f_ex_n()[2]), (0.5, 5.0));
    }
}
