//! The harmonic excitation models (docs/model.md section 9): f_ex as the sum of C oscillators at
//! fixed frequencies w_i over the wave band (Davis & Fabien 2019; Ling & Batten 2015), each a
//! pair [c_i, s_i] with f_ex = sum c_i, so the filter carries no random walk's lag.
//!
//! State x = [z, v, q_r (4), c_1, s_1, ..., c_C, s_C], N = 6 + 2C. Over one step every pair
//! rotates exactly (zero damping: a pure rotation):
//!
//! ```text
//! [c, s]_k = e^(-zeta w Ts) [[cos w Ts, sin w Ts], [-sin w Ts, cos w Ts]] [c, s]_{k-1} + noise
//! ```
//!
//! With Capytaine's convention (`config/hydro/README.md`), a wave component a cos(theta) causes
//! the force Re(conj(F) a e^(i theta)); the phasor of component i's force is c_i - i s_i, so its
//! elevation phasor is (c_i - i s_i) / conj(F(w_i)) and its water heave velocity
//! v_f,i = Re(i w_i eta_i) = w_i (s_i Re F - c_i Im F) / |F|^2: linear in the pair. The EKF's drag
//! can therefore act on v - v_f, v_f = g . x, as the plant's does.
//!
//! - [`HarmonicEkfModel`]: the EKF's heave model (drag, smooth friction) by explicit Euler but
//!   for z, which takes the half-step acceleration (z_k+1 = z_k + Ts v_k + Ts^2/2 dv/dt, exact
//!   for a double integrator under a held acceleration: docs/model.md section 9.5), the
//!   oscillators exact. F = [[F_hh, F_ho], [0, R]] with F_hh = I + Ts J_hh but for row z, which
//!   is e_z + (Ts/2) e_v + (Ts/2) F_v; F_ho is Ts J_ho in row v (d(dv/dt)/dc_i =
//!   (1 - f_d' g_ci)/M, d(dv/dt)/ds_i = -f_d' g_si / M), Ts/2 times that in row z, zero below;
//!   R is block diagonal; in the turning frame of [`Oscillators`] R is the identity and only
//!   the heave rows propagate.
//! - [`HarmonicKfModel`]: the linear heave model and the oscillators together, discretised
//!   exactly by the matrix exponential of the whole continuous system at construction.

use nalgebra::{Const, DimMin, SMatrix, SVector};
use wec_config::estimator::{DragVelocity, Excitation, FrictionSign, HarmonicTuning};
use wec_config::{FilterKind, FilterTuning, WecConfig};
use wec_model::HydroTable;
use wec_model::physics::{HeaveModel, HeaveState};

use crate::kalman::{BuildError, TransitionModel};
use crate::kernels::{HeaveBlock, dot_slices, propagate_heave_rows};
use crate::model::{ekf_heave_model, heave_p0, heave_q, linear_heave_zoh};
use crate::{F_EX, QR, V, Z};

/// Index of the first oscillator state c_1.
pub const OSC: usize = 6;

/// Names of the harmonic models' states, by index (up to 16 oscillators).
const NAMES: [&str; 38] = [
    "z", "v", "q_r1", "q_r2", "q_r3", "q_r4", "c_1", "s_1", "c_2", "s_2", "c_3", "s_3", "c_4",
    "s_4", "c_5", "s_5", "c_6", "s_6", "c_7", "s_7", "c_8", "s_8", "c_9", "s_9", "c_10", "s_10",
    "c_11", "s_11", "c_12", "s_12", "c_13", "s_13", "c_14", "s_14", "c_15", "s_15", "c_16", "s_16",
];

/// Steps between exact re-computations of the turning frame's cos and sin (in between, one
/// rotation per step: the recurrence's rounding stays near 1e-13).
const FRAME_RESEED_STEPS: u32 = 1024;

/// What both harmonic models share: the oscillators, their noise, the surface velocity map, and
/// the frame the pairs are carried in.
///
/// **The turning frame** (docs/model.md section 9.8). With zero damping each pair only rotates,
/// by M(w Ts) per step, M(phi) = [[cos phi, sin phi], [-sin phi, cos phi]], and its noise is the
/// same on c and s, which a rotation leaves unchanged. So the filter carries pair i as
/// [c^, s^] with [c, s] = M(phi_i) [c^, s^], phi_i = w_i Ts k (k steps since the filter was
/// initialised): in that frame the pairs do not move, the pairs' block of F is the identity and
/// the covariance propagation touches only the heave rows, O(6 N) products per column instead of
/// the rotations' O(N) per entry. f_ex, v_f and the forecast read the physical pairs through
/// M(phi_i). With damping (zeta > 0) the pairs stay in the fixed frame (phi = 0) and rotate.
#[derive(Debug, Clone, PartialEq)]
pub struct Oscillators<const N: usize> {
    /// w_i, rad/s, in the pair's slot (index OSC + 2i).
    omega: SVector<f64, N>,
    /// e^(-zeta w Ts) cos(w Ts) and e^(-zeta w Ts) sin(w Ts), in the pair's slot.
    rot_cos: SVector<f64, N>,
    rot_sin: SVector<f64, N>,
    /// w_i Ts, rad, in the pair's slot.
    step_angle: SVector<f64, N>,
    /// v_f = sum of vf_gain[c] c_i + vf_gain[s] s_i over the physical pairs.
    vf_gain: SVector<f64, N>,
    /// eta, likewise.
    eta_gain: SVector<f64, N>,
    zeta: f64,
    q: SVector<f64, N>,
    p0: SVector<f64, N>,
    /// Whether the pairs are carried in the turning frame (zeta = 0).
    turning: bool,
    /// cos phi_i and sin phi_i, and phi_i in [0, 2 pi), in the slot of c_i.
    frame_cos: SVector<f64, N>,
    frame_sin: SVector<f64, N>,
    frame_phase: SVector<f64, N>,
    /// Steps since the last exact re-computation of the frame.
    frame_steps: u32,
}

impl<const N: usize> Oscillators<N> {
    /// The number of oscillators C = (N - 6) / 2.
    pub const COMPONENTS: usize = (N - OSC) / 2;

    fn build<'t>(
        hydro: &HydroTable,
        tuning: &'t FilterTuning,
        ts_s: f64,
    ) -> Result<(Self, &'t HarmonicTuning), BuildError> {
        let Excitation::Harmonic(h) = &tuning.excitation else {
            return Err(BuildError::Model(
                "excitation.model is \"random-walk\": this filter type is harmonic".into(),
            ));
        };
        let scale = tuning.nonlinear.as_ref().filter(|n| n.estimates_friction());
        if h.components != Self::COMPONENTS
            || N != OSC + 2 * h.components + usize::from(scale.is_some())
        {
            return Err(BuildError::Model(format!(
                "excitation.components = {} (friction {}): this filter type has {} oscillators \
                 and {} states",
                h.components,
                if scale.is_some() {
                    "estimated"
                } else {
                    "not estimated"
                },
                Self::COMPONENTS,
                N
            )));
        }
        let mut o = Self {
            omega: SVector::zeros(),
            rot_cos: SVector::zeros(),
            rot_sin: SVector::zeros(),
            step_angle: SVector::zeros(),
            vf_gain: SVector::zeros(),
            eta_gain: SVector::zeros(),
            zeta: h.damping_ratio,
            q: SVector::zeros(),
            p0: SVector::zeros(),
            turning: h.damping_ratio == 0.0,
            frame_cos: SVector::zeros(),
            frame_sin: SVector::zeros(),
            frame_phase: SVector::zeros(),
            frame_steps: 0,
        };
        for (i, (qi, pi)) in heave_q(tuning)
            .into_iter()
            .zip(heave_p0(tuning))
            .enumerate()
        {
            o.q[i] = qi * ts_s;
            o.p0[i] = pi;
        }
        for (i, w) in h.frequencies_rad_per_s().enumerate() {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let decay = (-h.damping_ratio * w * ts_s).exp();
            let (sin, cos) = (w * ts_s).sin_cos();
            let (fr, fi) = hydro.excitation(w);
            let f2 = fr * fr + fi * fi;
            for j in [c, s] {
                o.omega[j] = w;
                o.rot_cos[j] = decay * cos;
                o.rot_sin[j] = decay * sin;
                o.step_angle[j] = w * ts_s;
                o.q[j] = h.q_n2_per_s * ts_s;
                o.p0[j] = h.p0_n2;
            }
            // eta_i = Re((c - i s)(Fr + i Fi)) / |F|^2, v_f,i = w (s Fr - c Fi) / |F|^2.
            o.eta_gain[c] = fr / f2;
            o.eta_gain[s] = fi / f2;
            o.vf_gain[c] = -w * fi / f2;
            o.vf_gain[s] = w * fr / f2;
        }
        if let Some(n) = scale {
            // The friction scale, the last state: a random walk (validated as present).
            o.q[N - 1] = n.friction_scale_q_per_s.unwrap_or(0.0) * ts_s;
            o.p0[N - 1] = n.friction_scale_p0.unwrap_or(0.0);
        }
        o.reset_frame();
        Ok((o, h))
    }

    /// Pair i's physical [c_i, s_i] = M(phi_i) [c^_i, s^_i] from the state in the current frame.
    #[inline]
    fn pair(&self, x: &SVector<f64, N>, i: usize) -> (f64, f64) {
        let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
        let (a, b) = (self.frame_cos[c], self.frame_sin[c]);
        (a * x[c] + b * x[s], -b * x[c] + a * x[s])
    }

    /// f_ex = sum of the physical c_i.
    #[inline]
    pub fn excitation_force_n(&self, x: &SVector<f64, N>) -> f64 {
        (0..Self::COMPONENTS).map(|i| self.pair(x, i).0).sum()
    }

    /// The variance of f_ex: h^T P h, with h[c^_i] = cos phi_i, h[s^_i] = sin phi_i (in the
    /// fixed frame, the sum of the c-block of P).
    #[inline(always)]
    fn excitation_variance(&self, p: &SMatrix<f64, N, N>) -> f64 {
        // h^T D h over the pairs' block D (h is zero on the heave states): for each of the
        // pairs' columns j, h_j (D[:, j] * h) added into four running sums, element by element,
        // and the four summed once at the end (no sum across lanes per column).
        let (h, pd) = (self.excitation_row(), p.as_slice());
        let h = &h.as_slice()[OSC..];
        let (h4, h_rest) = h.as_chunks::<4>();
        let mut acc = [0.0; 4];
        let mut tail = 0.0;
        for (j, &hj) in h.iter().enumerate() {
            let col = &pd[(OSC + j) * N + OSC..(OSC + j) * N + N];
            let (c4, c_rest) = col.as_chunks::<4>();
            for (c, hc) in c4.iter().zip(h4) {
                for l in 0..4 {
                    acc[l] += hj * (c[l] * hc[l]);
                }
            }
            for (c, hc) in c_rest.iter().zip(h_rest) {
                tail += hj * (c * hc);
            }
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
    }

    /// The row that maps the state in the current frame to f_ex.
    #[inline(always)]
    fn excitation_row(&self) -> SVector<f64, N> {
        let mut h = SVector::<f64, N>::zeros();
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            h[c] = self.frame_cos[c];
            h[s] = self.frame_sin[c];
        }
        h
    }

    /// The water's heave velocity v_f rebuilt from the oscillators, m/s.
    #[inline]
    pub fn surface_velocity_mps(&self, x: &SVector<f64, N>) -> f64 {
        self.physical_dot(&self.vf_gain, x)
    }

    /// The wave elevation eta rebuilt from the oscillators, m.
    #[inline]
    pub fn elevation_m(&self, x: &SVector<f64, N>) -> f64 {
        self.physical_dot(&self.eta_gain, x)
    }

    #[inline]
    fn physical_dot(&self, gain: &SVector<f64, N>, x: &SVector<f64, N>) -> f64 {
        let mut v = 0.0;
        for i in 0..Self::COMPONENTS {
            let (c, s) = self.pair(x, i);
            v += gain[OSC + 2 * i] * c + gain[OSC + 2 * i + 1] * s;
        }
        v
    }

    /// The oscillator frequencies, rad/s.
    pub fn frequencies_rad_per_s(&self) -> impl Iterator<Item = f64> + '_ {
        (0..Self::COMPONENTS).map(|i| self.omega[OSC + 2 * i])
    }

    /// Whether the pairs are carried in the turning frame (zero damping).
    pub fn is_turning(&self) -> bool {
        self.turning
    }

    /// The pairs' next state: unchanged in the turning frame (F's pair blocks the identity), a
    /// rotation and decay in the fixed one (F's pair blocks R). Writes those blocks into `f`.
    #[inline]
    fn step_pairs(
        &self,
        x: &SVector<f64, N>,
        next: &mut SVector<f64, N>,
        f: &mut SMatrix<f64, N, N>,
    ) {
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let (a, b) = if self.turning {
                (1.0, 0.0)
            } else {
                (self.rot_cos[c], self.rot_sin[c])
            };
            next[c] = a * x[c] + b * x[s];
            next[s] = -b * x[c] + a * x[s];
            f[(c, c)] = a;
            f[(c, s)] = b;
            f[(s, c)] = -b;
            f[(s, s)] = a;
        }
    }

    /// Writes row `r` of F over the oscillators from its physical entries (d/dc_i, d/ds_i),
    /// given per pair: in the turning frame d/dc^ = d/dc cos phi - d/ds sin phi and
    /// d/ds^ = d/dc sin phi + d/ds cos phi.
    #[inline]
    fn write_pair_row(
        &self,
        f: &mut SMatrix<f64, N, N>,
        r: usize,
        mut physical: impl FnMut(usize) -> (f64, f64),
    ) {
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let (dc, ds) = physical(i);
            let (a, b) = (self.frame_cos[c], self.frame_sin[c]);
            f[(r, c)] = dc * a - ds * b;
            f[(r, s)] = dc * b + ds * a;
        }
    }

    /// P <- F P F^T in place for F = [[F_hh, F_ho], [0, B]], B the pairs' blocks of `f`:
    /// F = diag(I, B) F' with F' = [[F_hh, F_ho], [0, I]] ([`propagate_heave_rows`]). In the
    /// turning frame B = I and that is all; in the fixed frame B = R, which
    /// [`turn_covariance`](Self::turn_covariance) applies.
    #[inline(always)]
    fn propagate<const FUSED: bool>(
        &self,
        p: &mut SMatrix<f64, N, N>,
        f: &SMatrix<f64, N, N>,
        ho_rows: &[usize],
        heave: HeaveBlock,
    ) {
        propagate_heave_rows::<FUSED, N>(p, f, ho_rows, heave);
        if !self.turning {
            self.turn_covariance(p, &self.rot_cos, &self.rot_sin);
        }
    }

    /// P <- T P T^T in place, T = diag(I, M(phi_i) per pair) with cos and sin of each phi_i in
    /// the pair's slot of `cos` and `sin` (scaled by the decay for R).
    #[inline]
    fn turn_covariance(
        &self,
        p: &mut SMatrix<f64, N, N>,
        cos: &SVector<f64, N>,
        sin: &SVector<f64, N>,
    ) {
        let pd = p.as_mut_slice();
        // P M^T: the pairs' columns (contiguous).
        for q in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * q, OSC + 2 * q + 1);
            let (a, b) = (cos[c], sin[c]);
            let (left, right) = pd.split_at_mut(s * N);
            let (pc, ps) = (&mut left[c * N..c * N + N], &mut right[..N]);
            for (x, y) in pc.iter_mut().zip(ps.iter_mut()) {
                let (dc, ds) = (*x, *y);
                *x = a * dc + b * ds;
                *y = -b * dc + a * ds;
            }
        }
        // M (P M^T): the pairs' rows, column by column.
        for col in 0..N {
            let oc = &mut pd[col * N..col * N + N];
            for q in 0..Self::COMPONENTS {
                let (c, s) = (OSC + 2 * q, OSC + 2 * q + 1);
                let (a, b) = (cos[c], sin[c]);
                let (ec, es) = (oc[c], oc[s]);
                oc[c] = a * ec + b * es;
                oc[s] = -b * ec + a * es;
            }
        }
    }

    /// The frame one period on: phi_i += w_i Ts (cos and sin by one rotation, exactly again
    /// every [`FRAME_RESEED_STEPS`]).
    #[inline(always)]
    fn advance_frame(&mut self) {
        if !self.turning {
            return;
        }
        self.frame_steps += 1;
        let reseed = self.frame_steps >= FRAME_RESEED_STEPS;
        if reseed {
            self.frame_steps = 0;
        }
        for i in 0..Self::COMPONENTS {
            let c = OSC + 2 * i;
            let mut phase = self.frame_phase[c] + self.step_angle[c];
            if phase >= std::f64::consts::TAU {
                phase -= std::f64::consts::TAU;
            }
            self.frame_phase[c] = phase;
            if reseed {
                (self.frame_sin[c], self.frame_cos[c]) = phase.sin_cos();
            } else {
                let (a, b) = (self.rot_cos[c], self.rot_sin[c]);
                let (cp, sp) = (self.frame_cos[c], self.frame_sin[c]);
                self.frame_cos[c] = cp * a - sp * b;
                self.frame_sin[c] = sp * a + cp * b;
            }
        }
    }

    /// The fixed frame: phi_i = 0.
    fn reset_frame(&mut self) {
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            for j in [c, s] {
                self.frame_cos[j] = 1.0;
                self.frame_sin[j] = 0.0;
                self.frame_phase[j] = 0.0;
            }
        }
        self.frame_steps = 0;
    }

    /// x and P from the turning frame to the fixed one.
    fn to_physical(&self, x: &mut SVector<f64, N>, p: &mut SMatrix<f64, N, N>) {
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            (x[c], x[s]) = self.pair(x, i);
        }
        self.turn_covariance(p, &self.frame_cos, &self.frame_sin);
    }

    /// f_ex after `horizon_s` without measurements, with its variance: the forecast (the
    /// oscillators propagated alone; the heave states do not feed them). In the current frame,
    /// c_i(t + h) = e^(-zeta w h) (cos(phi_i + w h) c^_i + sin(phi_i + w h) s^_i).
    pub fn forecast(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        horizon_s: f64,
        ts_s: f64,
    ) -> (f64, f64) {
        let q_intensity_n2_per_s = self.q[OSC] / ts_s;
        let mut mean = 0.0;
        // a_i: the row that maps the pair at k to c_i at k + h.
        let mut row = SVector::<f64, N>::zeros();
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let w = self.omega[c];
            let decay = (-self.zeta * w * horizon_s).exp();
            let (sin, cos) = (self.frame_phase[c] + w * horizon_s).sin_cos();
            row[c] = decay * cos;
            row[s] = decay * sin;
            mean += row[c] * x[c] + row[s] * x[s];
        }
        let mut var = (row.transpose() * p * row)[0];
        // Process noise accumulated over the horizon: q * integral of e^(-2 zeta w t) dt per c_i.
        for i in 0..Self::COMPONENTS {
            let w = self.omega[OSC + 2 * i];
            let k = 2.0 * self.zeta * w;
            var += q_intensity_n2_per_s
                * if k > 0.0 {
                    (1.0 - (-k * horizon_s).exp()) / k
                } else {
                    horizon_s
                };
        }
        (mean, var)
    }

    /// [`forecast`](Self::forecast) at the horizons 0, `step_s`, 2 `step_s`, ... (one per
    /// element of `mean` and `var`): each pair's row turned on by w step_s from one horizon to
    /// the next (no sine per horizon), and the variance from the pairs' block of P alone.
    #[inline(always)]
    pub fn forecast_into(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        step_s: f64,
        ts_s: f64,
        mean: &mut [f64],
        var: &mut [f64],
    ) {
        let q_intensity_n2_per_s = self.q[OSC] / ts_s;
        let pd = p.as_slice();
        // The row at horizon 0 (the frame's cos and sin) and each pair's turn per horizon step.
        let mut row = [0.0; N];
        let (mut turn_cos, mut turn_sin) = ([0.0; N], [0.0; N]);
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            row[c] = self.frame_cos[c];
            row[s] = self.frame_sin[c];
            let decay = (-self.zeta * self.omega[c] * step_s).exp();
            let (sin, cos) = (self.omega[c] * step_s).sin_cos();
            turn_cos[c] = decay * cos;
            turn_sin[c] = decay * sin;
        }
        let x = &x.as_slice()[OSC..];
        for (j, (m, v)) in mean.iter_mut().zip(var.iter_mut()).enumerate() {
            let horizon_s = j as f64 * step_s;
            // The mean pair by pair, in the order of `excitation_force_n` (horizon 0 is the
            // estimate to the last bit).
            *m = (0..Self::COMPONENTS)
                .map(|i| row[OSC + 2 * i] * x[2 * i] + row[OSC + 2 * i + 1] * x[2 * i + 1])
                .sum();
            let r = &row[OSC..];
            // r^T D r: D r by columns, then a dot.
            let mut dr = [0.0; N];
            let dr = &mut dr[OSC..];
            for (col, &rc) in (OSC..N).zip(r) {
                for (y, pk) in dr.iter_mut().zip(&pd[col * N + OSC..col * N + N]) {
                    *y += rc * pk;
                }
            }
            let mut total = dot_slices(dr, r);
            // Process noise over the horizon: q * integral of e^(-2 zeta w t) dt per c_i.
            for i in 0..Self::COMPONENTS {
                let k = 2.0 * self.zeta * self.omega[OSC + 2 * i];
                total += q_intensity_n2_per_s
                    * if k > 0.0 {
                        (1.0 - (-k * horizon_s).exp()) / k
                    } else {
                        horizon_s
                    };
            }
            *v = total;
            for i in 0..Self::COMPONENTS {
                let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
                let (a, b) = (row[c], row[s]);
                row[c] = a * turn_cos[c] - b * turn_sin[c];
                row[s] = b * turn_cos[c] + a * turn_sin[c];
            }
        }
    }
}

/// The `TransitionModel` methods both harmonic models share, through their oscillator bank
/// (`osc`) and the heave rows that couple to it (`ho_rows[..ho_len]`): the covariance
/// propagation, the turning frame, the noise and initial variances, f_ex and its variance, the
/// state names, the forecast.
macro_rules! oscillator_methods {
    () => {
        #[inline(always)]
        fn propagate_covariance<const FUSED: bool>(
            &self,
            p: &mut SMatrix<f64, N, N>,
            f: &SMatrix<f64, N, N>,
        ) -> bool {
            self.osc
                .propagate::<FUSED>(p, f, &self.ho_rows[..self.ho_len], self.heave_block);
            true
        }

        #[inline(always)]
        fn advance_frame(&mut self) {
            self.osc.advance_frame();
        }

        fn reset_frame(&mut self) {
            self.osc.reset_frame();
        }

        fn to_physical(&self, x: &mut SVector<f64, N>, p: &mut SMatrix<f64, N, N>) {
            self.osc.to_physical(x, p);
        }

        fn process_noise(&self) -> SVector<f64, N> {
            self.osc.q
        }

        fn initial_variances(&self) -> SVector<f64, N> {
            self.osc.p0
        }

        #[inline(always)]
        fn excitation(&self, x: &SVector<f64, N>, p: &SMatrix<f64, N, N>) -> (f64, f64) {
            (
                self.osc.excitation_force_n(x),
                self.osc.excitation_variance(p),
            )
        }

        fn state_name(index: usize) -> &'static str {
            state_name::<N>(index)
        }

        fn forecast(
            &self,
            x: &SVector<f64, N>,
            p: &SMatrix<f64, N, N>,
            horizon_s: f64,
            ts_s: f64,
        ) -> (f64, f64) {
            self.osc.forecast(x, p, horizon_s, ts_s)
        }

        #[inline(always)]
        fn forecast_into(
            &self,
            x: &SVector<f64, N>,
            p: &SMatrix<f64, N, N>,
            step_s: f64,
            ts_s: f64,
            mean: &mut [f64],
            var: &mut [f64],
        ) {
            self.osc.forecast_into(x, p, step_s, ts_s, mean, var)
        }
    };
}

/// The EKF over the heave model and C oscillators (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicEkfModel<const N: usize> {
    heave: HeaveModel,
    osc: Oscillators<N>,
    relative_drag: bool,
    ts_s: f64,
    /// The heave rows where F_ho is not zero: v alone.
    ho_rows: [usize; OSC],
    ho_len: usize,
    /// F_hh = I + Ts J.
    heave_block: HeaveBlock,
    /// `friction_sign = "expected"`: the sign's sharpness follows P_vv each step.
    expected_sign: bool,
    /// k as configured (bounded for the Euler step of v: [`ekf_heave_model`]).
    base_sharpness: f64,
    /// The largest friction scale: where Ts times the scaled friction's slope at v = 0 over M
    /// reaches 1, beyond which the Euler step of v would overshoot ([`ekf_heave_model`]).
    max_friction_scale: f64,
}

impl<const N: usize> HarmonicEkfModel<N> {
    /// Whether this model estimates the friction scale: its last state, N = 6 + 2 C + 1.
    pub const ESTIMATES_FRICTION: bool = (N - OSC) % 2 == 1;

    /// The index of the friction scale, when it is estimated.
    pub const FRICTION_SCALE: usize = N - 1;

    /// The oscillators.
    pub fn oscillators(&self) -> &Oscillators<N> {
        &self.osc
    }

    /// The heave model in use.
    pub fn heave_model(&self) -> &HeaveModel {
        &self.heave
    }
}

/// The sharpness k_e of tanh(k_e v) that is the expectation of tanh(k v) for
/// v ~ N(v^, var_v): tanh(k v) is close to erf(a v) with a = k sqrt(pi)/2 (the same slope at 0),
/// whose expectation is erf(a v^ / sqrt(1 + 2 a^2 var_v)), so k_e = k / sqrt(1 + (pi/2) k^2 var_v)
/// (docs/model.md section 9.9). Never above k; a negative variance counts as 0.
#[inline(always)]
pub fn expected_sign_sharpness(k_s_per_m: f64, var_v_m2_per_s2: f64) -> f64 {
    k_s_per_m
        / (1.0 + std::f64::consts::FRAC_PI_2 * k_s_per_m * k_s_per_m * var_v_m2_per_s2.max(0.0))
            .sqrt()
}

#[inline]
fn heave_part<const N: usize>(x: &SVector<f64, N>) -> HeaveState {
    x.fixed_rows::<6>(0).into_owned()
}

fn state_name<const N: usize>(index: usize) -> &'static str {
    if (N - OSC) % 2 == 1 && index == N - 1 {
        return "friction_scale";
    }
    if index >= N {
        return "?";
    }
    NAMES.get(index).copied().unwrap_or("?")
}

impl<const N: usize> TransitionModel<N> for HarmonicEkfModel<N> {
    const KIND: FilterKind = FilterKind::Ekf;

    fn build(
        wec: &WecConfig,
        hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        let (osc, _) = Oscillators::build(hydro, tuning, ts_s)?;
        let relative_drag = tuning
            .nonlinear
            .as_ref()
            .is_some_and(|n| n.drag_velocity == DragVelocity::Relative);
        let heave = ekf_heave_model(wec, tuning, ts_s)?;
        let f = &heave.friction;
        let stick_slope = f.breakaway_n().abs() * f.sharpness_s_per_m;
        let max_friction_scale = if stick_slope > 0.0 {
            heave.total_mass_kg / (ts_s * stick_slope)
        } else {
            f64::INFINITY
        };
        Ok(Self {
            expected_sign: tuning
                .nonlinear
                .as_ref()
                .is_some_and(|n| n.friction_sign == FrictionSign::Expected),
            base_sharpness: heave.friction.sharpness_s_per_m,
            heave,
            max_friction_scale,
            osc,
            relative_drag,
            ts_s,
            ho_rows: [V, 0, 0, 0, 0, 0],
            ho_len: 1,
            heave_block: HeaveBlock::HalfStepZ { h: 0.5 * ts_s },
        })
    }

    /// Heave rows as the random-walk EKF's, row v over every oscillator, the pairs' 2x2 blocks.
    fn jacobian_pattern(&self) -> [[bool; N]; N] {
        let mut p = [[false; N]; N];
        p[Z] = [true; N]; // the half-step acceleration: row z is h e_v + h row v
        p[V] = [true; N];
        for row in &mut p[QR..QR + 4] {
            row[V] = true;
            row[QR..QR + 4].fill(true);
        }
        for i in 0..Oscillators::<N>::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            p[c][c] = true;
            p[c][s] = true;
            p[s][c] = true;
            p[s][s] = true;
        }
        if Self::ESTIMATES_FRICTION {
            p[N - 1][N - 1] = true;
        }
        p
    }

    fn device_state(&self) -> Option<usize> {
        Self::ESTIMATES_FRICTION.then_some(Self::FRICTION_SCALE)
    }

    /// With `friction_sign = "expected"`: the sign's sharpness for the next step from P_vv.
    #[inline(always)]
    fn observe_covariance(&mut self, p: &SMatrix<f64, N, N>) {
        if self.expected_sign {
            self.heave.friction.sharpness_s_per_m =
                expected_sign_sharpness(self.base_sharpness, p[(V, V)]);
        }
    }

    fn initial_state(&self) -> SVector<f64, N> {
        let mut x = SVector::zeros();
        if Self::ESTIMATES_FRICTION {
            x[Self::FRICTION_SCALE] = 1.0;
        }
        x
    }

    #[inline(always)]
    fn constrain(&self, x: &mut SVector<f64, N>) {
        if Self::ESTIMATES_FRICTION {
            // NaN-safe: max and min return the bound
            x[Self::FRICTION_SCALE] = x[Self::FRICTION_SCALE]
                .max(0.0)
                .min(self.max_friction_scale);
        }
    }

    #[inline]
    fn transition(
        &self,
        x: &SVector<f64, N>,
        u_n: f64,
        f: &mut SMatrix<f64, N, N>,
    ) -> SVector<f64, N> {
        let h = heave_part(x);
        // f_ex and v_f from the physical pairs, in one pass.
        let (mut f_ex, mut v_f_osc) = (0.0, 0.0);
        for i in 0..Oscillators::<N>::COMPONENTS {
            let (c, s) = self.osc.pair(x, i);
            f_ex += c;
            v_f_osc += self.osc.vf_gain[OSC + 2 * i] * c + self.osc.vf_gain[OSC + 2 * i + 1] * s;
        }
        let v_f = if self.relative_drag { v_f_osc } else { 0.0 };
        let scale = if Self::ESTIMATES_FRICTION {
            x[Self::FRICTION_SCALE]
        } else {
            1.0
        };
        let (d, j, friction_n) = self
            .heave
            .derivative_and_jacobian_scaled(&h, f_ex, u_n, v_f, scale);
        let ts = self.ts_s;
        let mut next = SVector::<f64, N>::zeros();
        for r in 0..6 {
            next[r] = x[r] + ts * d[r];
            for c in 0..6 {
                f[(r, c)] = if r == c { 1.0 } else { 0.0 } + ts * j[(r, c)];
            }
        }
        // Row v over the oscillators: f_ex = sum c_i, and the drag through v_f = g . x.
        let inv_m = 1.0 / self.heave.total_mass_kg;
        let drag_slope = if self.relative_drag {
            self.heave.drag.derivative(x[V] - v_f)
        } else {
            0.0
        };
        let g = &self.osc.vf_gain;
        self.osc.write_pair_row(f, V, |i| {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            (
                ts * inv_m * (1.0 - drag_slope * g[c]),
                -ts * inv_m * drag_slope * g[s],
            )
        });
        self.osc.step_pairs(x, &mut next, f);
        if Self::ESTIMATES_FRICTION {
            // The scale walks: d(v_k)/d(scale) = Ts f_f(v) / M, the scale's row the identity.
            let r = Self::FRICTION_SCALE;
            next[r] = x[r];
            f[(V, r)] = ts * inv_m * friction_n;
            f[(r, r)] = 1.0;
        }
        // z takes the half-step acceleration: z_k+1 = z_k + Ts v_k + Ts^2/2 dv/dt, exact for a
        // double integrator under an acceleration held over the step. Its row of F is
        // e_z + h e_v + h F_v, h = Ts / 2 (HeaveBlock::HalfStepZ).
        let h = 0.5 * ts;
        next[Z] += h * ts * d[V];
        for c in 0..N {
            f[(Z, c)] = h * f[(V, c)];
        }
        f[(Z, Z)] += 1.0;
        f[(Z, V)] += h;
        next
    }

    oscillator_methods!();
}

/// The KF over the linear heave model and C oscillators, discretised exactly (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicKfModel<const N: usize> {
    a_l: SMatrix<f64, N, N>,
    b_l: SVector<f64, N>,
    osc: Oscillators<N>,
    /// The heave rows where A_l's heave-oscillator block is not zero.
    ho_rows: [usize; OSC],
    ho_len: usize,
    /// A_l's heave block, e^(A Ts), is dense.
    heave_block: HeaveBlock,
}

impl<const N: usize> HarmonicKfModel<N> {
    /// The oscillators.
    pub fn oscillators(&self) -> &Oscillators<N> {
        &self.osc
    }

    /// The exact transition matrix A_l = exp(A_c Ts).
    pub fn transition_matrix(&self) -> &SMatrix<f64, N, N> {
        &self.a_l
    }

    /// The continuous matrix of the linear heave model driven by sum c_i, and the oscillators.
    pub fn continuous_matrix(wec: &WecConfig, h: &HarmonicTuning) -> SMatrix<f64, N, N> {
        let (a, b) = HeaveModel::linear(wec).linear_system();
        let mut m = SMatrix::<f64, N, N>::zeros();
        m.fixed_view_mut::<6, 6>(0, 0).copy_from(&a);
        for (i, w) in h.frequencies_rad_per_s().enumerate().take((N - OSC) / 2) {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            m[(V, c)] = b[V];
            m[(c, c)] = -h.damping_ratio * w;
            m[(c, s)] = w;
            m[(s, c)] = -w;
            m[(s, s)] = -h.damping_ratio * w;
        }
        m
    }
}

impl<const N: usize> TransitionModel<N> for HarmonicKfModel<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    const KIND: FilterKind = FilterKind::Kf;

    fn build(
        wec: &WecConfig,
        hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        let (osc, h) = Oscillators::build(hydro, tuning, ts_s)?;
        // nalgebra's matrix exponential (scaling and squaring, Pade 13)
        let mut a_l = (Self::continuous_matrix(wec, h) * ts_s).exp();
        // u is held over the step and enters the heave states alone: the heave-only zero-order
        // hold's B_d (the oscillators do not depend on the heave states).
        let zoh = linear_heave_zoh(wec, ts_s);
        let mut b_l = SVector::<f64, N>::zeros();
        for r in 0..6 {
            b_l[r] = zoh[(r, F_EX)];
        }
        let mut ho_rows = [0; OSC];
        let mut ho_len = 0;
        for r in 0..OSC {
            if (OSC..N).any(|c| a_l[(r, c)] != 0.0) {
                ho_rows[ho_len] = r;
                ho_len += 1;
            }
        }
        // The oscillator rows are the pairs' exact rotations alone (the exponential's are,
        // to rounding): the same numbers as the covariance propagation's.
        for r in OSC..N {
            for c in 0..N {
                a_l[(r, c)] = 0.0;
            }
        }
        for i in 0..Oscillators::<N>::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let (a, b) = (osc.rot_cos[c], osc.rot_sin[c]);
            a_l[(c, c)] = a;
            a_l[(c, s)] = b;
            a_l[(s, c)] = -b;
            a_l[(s, s)] = a;
        }
        Ok(Self {
            a_l,
            b_l,
            osc,
            ho_rows,
            ho_len,
            heave_block: HeaveBlock::Dense,
        })
    }

    /// A_l's exact zeros: the oscillator rows see only their own pair.
    fn jacobian_pattern(&self) -> [[bool; N]; N] {
        std::array::from_fn(|i| std::array::from_fn(|j| self.a_l[(i, j)] != 0.0))
    }

    #[inline]
    fn transition(
        &self,
        x: &SVector<f64, N>,
        u_n: f64,
        f: &mut SMatrix<f64, N, N>,
    ) -> SVector<f64, N> {
        // The heave rows: A_l's heave block, and its heave-oscillator block turned into the
        // current frame; the pairs' rows: their blocks (the identity in the turning frame).
        let mut next = SVector::<f64, N>::zeros();
        for r in 0..OSC {
            let mut v = self.b_l[r] * u_n;
            for k in 0..OSC {
                f[(r, k)] = self.a_l[(r, k)];
                v += self.a_l[(r, k)] * x[k];
            }
            next[r] = v;
        }
        for &r in &self.ho_rows[..self.ho_len] {
            let a = &self.a_l;
            self.osc
                .write_pair_row(f, r, |i| (a[(r, OSC + 2 * i)], a[(r, OSC + 2 * i + 1)]));
            let mut v = 0.0;
            for k in OSC..N {
                v += f[(r, k)] * x[k];
            }
            next[r] += v;
        }
        self.osc.step_pairs(x, &mut next, f);
        next
    }

    oscillator_methods!();
}

/// The models' tests, for 10 oscillators with the friction law as it is (N = 26) and with its
/// scale estimated (N = 27, the scale the last state).
#[cfg(test)]
macro_rules! harmonic_tests {
    ($module:ident, $n:expr) => {
        mod $module {
            use super::*;
            use crate::kalman::{Kalman, StateEstimator};
            use wec_config::EstimatorConfig;
            use wec_config::estimator::FrictionModel;

            const N: usize = $n;
            const SCALED: bool = (N - OSC) % 2 == 1;

            /// The shipped tuning of `kind`, with the oscillator count set to this module's N (10
            /// oscillators), whatever the shipped count is, and (EKF) the friction's scale estimated
            /// where N has a state for it, the law as it is otherwise.
            fn tuning(kind: FilterKind) -> FilterTuning {
                let mut t = EstimatorConfig::default().tuning(kind).clone();
                match &mut t.excitation {
                    Excitation::Harmonic(h) => h.components = (N - OSC) / 2,
                    other => panic!("the shipped {kind:?} excitation is not harmonic: {other:?}"),
                }
                if let Some(n) = &mut t.nonlinear {
                    if SCALED {
                        n.friction = FrictionModel::Estimated;
                        n.friction_scale_q_per_s = Some(1e-6);
                        n.friction_scale_p0 = Some(0.25);
                    } else {
                        n.friction = FrictionModel::Smooth;
                        n.friction_scale_q_per_s = None;
                        n.friction_scale_p0 = None;
                    }
                }
                t
            }

            fn spd() -> SMatrix<f64, N, N> {
                let m = SMatrix::<f64, N, N>::from_fn(|i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
                m * m.transpose() + SMatrix::identity()
            }

            fn x() -> SVector<f64, N> {
                SVector::from_fn(|i, _| {
                    if i < OSC {
                        0.1 * i as f64 - 0.2
                    } else if SCALED && i == N - 1 {
                        1.2
                    } else {
                        3e4 * (i as f64).cos()
                    }
                })
            }

            /// The models with the frame turned `steps` periods (a phase that is not zero), or in the
            /// fixed frame.
            /// (The KF has no friction: no KF where N has the friction scale's state.)
            fn models(
                turning: bool,
                steps: usize,
            ) -> (HarmonicEkfModel<N>, Option<HarmonicKfModel<N>>) {
                let (wec, hydro) = (WecConfig::default(), HydroTable::default());
                let mut ekf =
                    HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3)
                        .unwrap();
                let mut kf = (!SCALED).then(|| {
                    HarmonicKfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Kf), 1e-3)
                        .unwrap()
                });
                ekf.osc.turning = turning;
                for _ in 0..steps {
                    ekf.advance_frame();
                }
                if let Some(kf) = &mut kf {
                    kf.osc.turning = turning;
                    for _ in 0..steps {
                        kf.advance_frame();
                    }
                }
                (ekf, kf)
            }

            #[test]
            fn block_propagation_equals_the_dense_product() {
                for (turning, steps) in [(true, 0), (true, 1777), (false, 0)] {
                    let p = spd();
                    let (ekf, kf) = models(turning, steps);
                    assert!(turning || ekf.osc.frame_phase.iter().all(|&p| p == 0.0));
                    let mut f = SMatrix::<f64, N, N>::zeros();
                    ekf.transition(&x(), 2e3, &mut f);
                    let want = f * p * f.transpose();
                    let (mut got, mut fused) = (p, p);
                    assert!(ekf.propagate_covariance::<false>(&mut got, &f));
                    assert!(ekf.propagate_covariance::<true>(&mut fused, &f));
                    let tol = 1e-12 * want.abs().max();
                    assert!((got - want).abs().max() < tol, "EKF, turning {turning}");
                    assert!(
                        (fused - want).abs().max() < tol,
                        "EKF fused, turning {turning}"
                    );
                    let Some(kf) = kf else { continue };
                    let mut f = SMatrix::<f64, N, N>::zeros();
                    kf.transition(&x(), 2e3, &mut f);
                    let want = f * p * f.transpose();
                    let (mut got, mut fused) = (p, p);
                    assert!(kf.propagate_covariance::<false>(&mut got, &f));
                    assert!(kf.propagate_covariance::<true>(&mut fused, &f));
                    assert!((got - want).abs().max() < tol, "KF, turning {turning}");
                    assert!(
                        (fused - want).abs().max() < tol,
                        "KF fused, turning {turning}"
                    );
                    assert_eq!(
                        kf.ho_len, 6,
                        "the exact discretisation couples f_ex into every heave row"
                    );
                }
            }

            /// A filter in the turning frame gives the estimates of the same filter in the fixed frame
            /// (to rounding), and its state turned back is the fixed frame's state: over 5 s at 1 kHz,
            /// across the frame's exact re-computations.
            #[test]
            fn the_turning_frame_changes_nothing_but_the_cost() {
                let (wec, hydro) = (WecConfig::default(), HydroTable::default());
                macro_rules! compare {
                    ($ty:ty, $kind:expr) => {{
                        // at the configured noise: lambda would feed each frame's rounding
                        // of the innovations back into R, which is not the frames' doing
                        let mut t = tuning($kind);
                        t.noise_adaptation = None;
                        let mut turning = Kalman::<$ty, N>::new(&wec, &hydro, &t, 1e-3).unwrap();
                        let mut fixed = turning.clone();
                        assert!(turning.model().osc.turning);
                        fixed.model_mut().osc.turning = false;
                        let mut u_prev = 0.0;
                        for k in 0..5000 {
                            let t_s = k as f64 * 1e-3;
                            let z = 0.8 * (0.6 * t_s).sin() + 0.3 * (1.3 * t_s + 1.0).sin();
                            let v = 0.48 * (0.6 * t_s).cos() + 0.39 * (1.3 * t_s + 1.0).cos();
                            for f in [&mut turning, &mut fixed] {
                                f.predict(u_prev);
                                f.update(z, 25.0);
                            }
                            u_prev = -13_000.0 * v;
                            let (a, b) = (turning.estimate(), fixed.estimate());
                            let close = |x: f64, y: f64, scale: f64| (x - y).abs() <= 1e-8 * scale;
                            assert!(
                                close(a.excitation_force_n, b.excitation_force_n, 1e5),
                                "{k}: f_ex {a:?} {b:?}"
                            );
                            assert!(
                                close(
                                    a.excitation_force_var_n2,
                                    b.excitation_force_var_n2,
                                    b.excitation_force_var_n2
                                ),
                                "{k}: var {a:?} {b:?}"
                            );
                            assert!(
                                close(a.heave_velocity_mps, b.heave_velocity_mps, 1.0),
                                "{k}: v"
                            );
                            assert_eq!(a.converging, b.converging, "{k}");
                        }
                        let (x, p) = turning.physical_state();
                        let (xf, pf) = (fixed.state_vector(), fixed.covariance_matrix());
                        assert!((x - xf).abs().max() <= 1e-8 * xf.abs().max(), "state");
                        assert!((p - pf).abs().max() <= 1e-8 * pf.abs().max(), "covariance");
                        // and the frame is not the fixed one: the states differ before turning back
                        assert!((turning.state_vector() - xf).abs().max() > 1e-3 * xf.abs().max());
                        let (m, v) = turning.forecast(1.5);
                        let (mf, vf) = fixed.forecast(1.5);
                        assert!((m - mf).abs() <= 1e-8 * 1e5 && (v - vf).abs() <= 1e-8 * vf);
                    }};
                }
                compare!(HarmonicEkfModel<N>, FilterKind::Ekf);
                if !SCALED {
                    compare!(HarmonicKfModel<N>, FilterKind::Kf);
                }
            }

            #[test]
            fn expected_sign_is_the_signs_mean_under_the_velocity_uncertainty() {
                let k = 948.0;
                assert_eq!(expected_sign_sharpness(k, 0.0), k);
                assert_eq!(expected_sign_sharpness(k, -1.0), k);
                for sd in [1e-4, 1e-3, 4e-3, 8e-3] {
                    let ke = expected_sign_sharpness(k, sd * sd);
                    assert!(ke < k && ke > 0.0);
                    for m in [-3.0, -1.0, -0.3, 0.0, 0.5, 2.0, 4.0] {
                        let mean = m * sd;
                        // E[tanh(k v)], v ~ N(mean, sd^2), by the midpoint rule over +-8 sd
                        let n = 4000;
                        let (mut sum, mut weight) = (0.0, 0.0);
                        for i in 0..n {
                            let u = -8.0 + 16.0 * (i as f64 + 0.5) / n as f64;
                            let w = (-0.5 * u * u).exp();
                            sum += w * (k * (mean + u * sd)).tanh();
                            weight += w;
                        }
                        let want = sum / weight;
                        let got = (ke * mean).tanh();
                        assert!(
                            (got - want).abs() < 0.04,
                            "sd {sd} mean {mean}: {got} vs {want}"
                        );
                    }
                }
            }

            #[test]
            fn ekf_jacobian_equals_central_differences() {
                let (wec, hydro) = (WecConfig::default(), HydroTable::default());
                let m = HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3)
                    .unwrap();
                let x0 = x();
                let mut f = SMatrix::<f64, N, N>::zeros();
                m.transition(&x0, 1e3, &mut f);
                let mut scratch = SMatrix::<f64, N, N>::zeros();
                for j in 0..N {
                    let h = if j < OSC { 1e-6 } else { 1.0 };
                    let (mut xp, mut xm) = (x0, x0);
                    xp[j] += h;
                    xm[j] -= h;
                    let (np, nm) = (
                        m.transition(&xp, 1e3, &mut scratch),
                        m.transition(&xm, 1e3, &mut scratch),
                    );
                    let d = (np - nm) / (2.0 * h);
                    for i in 0..N {
                        // the difference's rounding: a few ulps of the next state over 2 h
                        let rounding = 4.0 * f64::EPSILON * np[i].abs().max(nm[i].abs()) / h;
                        assert!(
                            (d[i] - f[(i, j)]).abs() <= 1e-6 * f[(i, j)].abs().max(1e-9) + rounding,
                            "F[{i}][{j}]: {} vs {}",
                            f[(i, j)],
                            d[i]
                        );
                    }
                }
            }

            #[test]
            fn surface_velocity_and_elevation_follow_the_plants_convention() {
                // One wave component a cos(w t + phi) at an oscillator's frequency: the plant's force
                // is a (Re F cos + Im F sin) (wec-plant's waves), its v_f = -a w sin(w t + phi).
                let (wec, hydro) = (WecConfig::default(), HydroTable::default());
                let m = HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3)
                    .unwrap();
                let o = m.oscillators();
                let w = o.frequencies_rad_per_s().nth(3).unwrap();
                let (fr, fi) = hydro.excitation(w);
                let (a, phi) = (0.8, 0.7);
                for t in [0.0, 1.3, 4.2] {
                    let th = w * t + phi;
                    let f_ex = a * (fr * th.cos() + fi * th.sin());
                    // the pair's phasor c - i s = conj(F) a e^(i theta)
                    let (re, im) = (
                        a * (fr * th.cos() + fi * th.sin()),
                        a * (fr * th.sin() - fi * th.cos()),
                    );
                    let mut x = SVector::<f64, N>::zeros();
                    x[OSC + 6] = re;
                    x[OSC + 7] = -im;
                    assert!((o.excitation_force_n(&x) - f_ex).abs() < 1e-6);
                    assert!((o.elevation_m(&x) - a * th.cos()).abs() < 1e-12);
                    assert!((o.surface_velocity_mps(&x) + a * w * th.sin()).abs() < 1e-12);
                    // and the frame's turn advances the wave: one step later, the same wave
                    let mut later = o.clone();
                    later.advance_frame();
                    let th1 = th + w * 1e-3;
                    assert!((later.elevation_m(&x) - a * th1.cos()).abs() < 1e-9);
                }
            }

            #[test]
            fn forecast_into_equals_one_forecast_per_horizon() {
                for (turning, steps, zeta) in [(true, 1234, 0.0), (false, 0, 0.0), (false, 0, 0.05)]
                {
                    let (mut ekf, _) = models(turning, steps);
                    ekf.osc.zeta = zeta;
                    let (x, p) = (x(), spd());
                    let (mut mean, mut var) = ([0.0; 33], [0.0; 33]);
                    ekf.forecast_into(&x, &p, 0.25, 1e-3, &mut mean, &mut var);
                    for j in 0..33 {
                        let (m, v) = ekf.forecast(&x, &p, j as f64 * 0.25, 1e-3);
                        assert!(
                            (mean[j] - m).abs() <= 1e-9 * m.abs().max(1.0),
                            "{j}: {} {m}",
                            mean[j]
                        );
                        assert!((var[j] - v).abs() <= 1e-9 * v.abs(), "{j}: {} {v}", var[j]);
                    }
                }
            }

            #[test]
            fn forecast_of_an_undamped_pair_is_the_rotation() {
                let (wec, hydro) = (WecConfig::default(), HydroTable::default());
                let m = HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3)
                    .unwrap();
                let mut x = x();
                let p = spd();
                let (now, _) = m.forecast(&x, &p, 0.0, 1e-3);
                assert!((now - m.oscillators().excitation_force_n(&x)).abs() < 1e-9);
                let (ahead, var) = m.forecast(&x, &p, 0.5, 1e-3);
                let mut later = m.clone();
                for _ in 0..500 {
                    later.advance_frame();
                }
                assert!(
                    (ahead - later.oscillators().excitation_force_n(&x)).abs() < 1e-6 * ahead.abs()
                );
                assert!(
                    var > later.forecast(&x, &p, 0.0, 1e-3).1 - 1e-9,
                    "uncertainty grows"
                );
                // In the fixed frame the pairs rotate instead: the same forecast.
                let mut fixed = m.clone();
                fixed.osc.turning = false;
                let mut f = SMatrix::<f64, N, N>::zeros();
                for _ in 0..500 {
                    let mut next = x;
                    fixed.osc.step_pairs(&x, &mut next, &mut f);
                    x = next;
                }
                assert!(
                    (ahead - fixed.oscillators().excitation_force_n(&x)).abs() < 1e-6 * ahead.abs()
                );
            }
        }
    };
}

#[cfg(test)]
harmonic_tests!(tests, 26);
#[cfg(test)]
harmonic_tests!(tests_friction_scale, 27);
