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
//! - [`HarmonicEkfModel`]: the EKF's heave model (drag, smooth friction) by explicit Euler, the
//!   oscillators exact. F = [[I + Ts J_hh, Ts J_ho], [0, R]]: J_ho is non-zero in row v only
//!   (d(dv/dt)/dc_i = (1 - f_d' g_ci)/M, d(dv/dt)/ds_i = -f_d' g_si / M) and R is block
//!   diagonal, which the covariance propagation exploits.
//! - [`HarmonicKfModel`]: the linear heave model and the oscillators together, discretised
//!   exactly by the matrix exponential of the whole continuous system at construction.

use nalgebra::{Const, DimMin, SMatrix, SVector};
use wec_config::estimator::{DragVelocity, Excitation, HarmonicTuning};
use wec_config::{FilterKind, FilterTuning, WecConfig};
use wec_model::HydroTable;
use wec_model::physics::{HeaveModel, HeaveState};

use crate::kalman::{BuildError, TransitionModel};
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

/// What both harmonic models share: the oscillators, their noise, and the surface velocity map.
#[derive(Debug, Clone, PartialEq)]
pub struct Oscillators<const N: usize> {
    /// w_i, rad/s, in the pair's slot (index OSC + 2i).
    omega: SVector<f64, N>,
    /// e^(-zeta w Ts) cos(w Ts) and e^(-zeta w Ts) sin(w Ts), in the pair's slot.
    rot_cos: SVector<f64, N>,
    rot_sin: SVector<f64, N>,
    /// v_f = vf_gain . x (zero outside the oscillators).
    vf_gain: SVector<f64, N>,
    /// eta = eta_gain . x (zero outside the oscillators).
    eta_gain: SVector<f64, N>,
    zeta: f64,
    q: SVector<f64, N>,
    p0: SVector<f64, N>,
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
        if h.components != Self::COMPONENTS || N != OSC + 2 * h.components {
            return Err(BuildError::Model(format!(
                "excitation.components = {}: this filter type has {} oscillators",
                h.components,
                Self::COMPONENTS
            )));
        }
        let mut o = Self {
            omega: SVector::zeros(),
            rot_cos: SVector::zeros(),
            rot_sin: SVector::zeros(),
            vf_gain: SVector::zeros(),
            eta_gain: SVector::zeros(),
            zeta: h.damping_ratio,
            q: SVector::zeros(),
            p0: SVector::zeros(),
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
                o.q[j] = h.q_n2_per_s * ts_s;
                o.p0[j] = h.p0_n2;
            }
            // eta_i = Re((c - i s)(Fr + i Fi)) / |F|^2, v_f,i = w (s Fr - c Fi) / |F|^2.
            o.eta_gain[c] = fr / f2;
            o.eta_gain[s] = fi / f2;
            o.vf_gain[c] = -w * fi / f2;
            o.vf_gain[s] = w * fr / f2;
        }
        Ok((o, h))
    }

    /// f_ex = sum of c_i.
    #[inline]
    pub fn excitation_force_n(&self, x: &SVector<f64, N>) -> f64 {
        (0..Self::COMPONENTS).map(|i| x[OSC + 2 * i]).sum()
    }

    /// The variance of f_ex: the sum of the c-block of P.
    #[inline]
    fn excitation_variance(&self, p: &SMatrix<f64, N, N>) -> f64 {
        let mut v = 0.0;
        for j in 0..Self::COMPONENTS {
            for i in 0..Self::COMPONENTS {
                v += p[(OSC + 2 * i, OSC + 2 * j)];
            }
        }
        v
    }

    /// The water's heave velocity v_f rebuilt from the oscillators, m/s.
    #[inline]
    pub fn surface_velocity_mps(&self, x: &SVector<f64, N>) -> f64 {
        self.vf_gain.dot(x)
    }

    /// The wave elevation eta rebuilt from the oscillators, m.
    #[inline]
    pub fn elevation_m(&self, x: &SVector<f64, N>) -> f64 {
        self.eta_gain.dot(x)
    }

    /// The oscillator frequencies, rad/s.
    pub fn frequencies_rad_per_s(&self) -> impl Iterator<Item = f64> + '_ {
        (0..Self::COMPONENTS).map(|i| self.omega[OSC + 2 * i])
    }

    /// F P F^T for F = [[F_hh, F_ho], [0, R]] (heave rows first, R the pairs' rotations) and a
    /// symmetric P = [[A, B], [B^T, D]]: with G = F_hh B + F_ho D and H = F_hh A + F_ho B^T,
    ///
    /// ```text
    /// F P F^T = [[H F_hh^T + G F_ho^T, G R^T], [R G^T, R D R^T]]
    /// ```
    ///
    /// R D R^T costs four products per entry of D instead of the dense product's 2N, and
    /// `ho_rows` (the heave rows with a non-zero F_ho) skips the rest of F_ho.
    #[inline]
    fn propagate(
        &self,
        p: &SMatrix<f64, N, N>,
        f: &SMatrix<f64, N, N>,
        ho_rows: &[usize],
    ) -> SMatrix<f64, N, N> {
        const H: usize = OSC;
        let pd = p.as_slice(); // column-major: P[r][c] = pd[r + c N]
        // The heave rows of F: F_hh, and the rows of F_ho that are not zero (contiguous).
        let mut fhh = [[0.0; H]; H];
        for (r, row) in fhh.iter_mut().enumerate() {
            for (k, x) in row.iter_mut().enumerate() {
                *x = f[(r, k)];
            }
        }
        let mut fho = [[0.0; N]; H];
        for &r in ho_rows {
            for k in H..N {
                fho[r][k] = f[(r, k)];
            }
        }
        // T = the heave rows of F P (6 x N): [Hm, G].
        let mut t = [[0.0; N]; H];
        for col in 0..N {
            let pc = &pd[col * N..col * N + N];
            for r in 0..H {
                let mut v = 0.0;
                for k in 0..H {
                    v += fhh[r][k] * pc[k];
                }
                t[r][col] = v;
            }
            for &r in ho_rows {
                let mut v = 0.0;
                for k in H..N {
                    v += fho[r][k] * pc[k];
                }
                t[r][col] += v;
            }
        }
        let mut out = SMatrix::<f64, N, N>::zeros();
        // Top-left: T F_h^T = Hm F_hh^T + G F_ho^T.
        for i in 0..H {
            for j in 0..H {
                let mut v = 0.0;
                for k in 0..H {
                    v += t[i][k] * fhh[j][k];
                }
                if ho_rows.contains(&j) {
                    for k in H..N {
                        v += t[i][k] * fho[j][k];
                    }
                }
                out[(i, j)] = v;
            }
        }
        // Top-right: G R^T, pair by pair, and its mirror.
        for q in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * q, OSC + 2 * q + 1);
            let (a, b) = (self.rot_cos[c], self.rot_sin[c]);
            for (r, tr) in t.iter().enumerate() {
                let (gc, gs) = (tr[c], tr[s]);
                let (oc, os) = (a * gc + b * gs, -b * gc + a * gs);
                out[(r, c)] = oc;
                out[(r, s)] = os;
                out[(c, r)] = oc;
                out[(s, r)] = os;
            }
        }
        // Bottom-right: R D R^T. E = D R^T by column pairs, then R E by row pairs.
        let od = out.as_mut_slice();
        for q in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * q, OSC + 2 * q + 1);
            let (a, b) = (self.rot_cos[c], self.rot_sin[c]);
            for r in H..N {
                let (dc, ds) = (pd[r + c * N], pd[r + s * N]);
                od[r + c * N] = a * dc + b * ds;
                od[r + s * N] = -b * dc + a * ds;
            }
        }
        for col in H..N {
            let oc = &mut od[col * N..col * N + N];
            for q in 0..Self::COMPONENTS {
                let (c, s) = (OSC + 2 * q, OSC + 2 * q + 1);
                let (a, b) = (self.rot_cos[c], self.rot_sin[c]);
                let (ec, es) = (oc[c], oc[s]);
                oc[c] = a * ec + b * es;
                oc[s] = -b * ec + a * es;
            }
        }
        out
    }

    /// The oscillators' exact step: rotate and decay each pair, writing R into `f`.
    #[inline]
    fn rotate(&self, x: &SVector<f64, N>, next: &mut SVector<f64, N>, f: &mut SMatrix<f64, N, N>) {
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let (a, b) = (self.rot_cos[c], self.rot_sin[c]);
            next[c] = a * x[c] + b * x[s];
            next[s] = -b * x[c] + a * x[s];
            f[(c, c)] = a;
            f[(c, s)] = b;
            f[(s, c)] = -b;
            f[(s, s)] = a;
        }
    }

    /// f_ex and v_f after `horizon_s` without measurements, with the variance of f_ex: the
    /// forecast (the oscillators propagated alone; the heave states do not feed them).
    pub fn forecast(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        horizon_s: f64,
        ts_s: f64,
    ) -> (f64, f64) {
        let q_intensity_n2_per_s = self.q[N - 1] / ts_s;
        let mut mean = 0.0;
        // a_i: the row that maps the pair at k to c_i at k + h.
        let mut row = SVector::<f64, N>::zeros();
        for i in 0..Self::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            let w = self.omega[c];
            let decay = (-self.zeta * w * horizon_s).exp();
            let (sin, cos) = (w * horizon_s).sin_cos();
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
}

/// The `TransitionModel` methods both harmonic models share, through their oscillator bank
/// (`osc`) and the heave rows that couple to it (`ho_rows[..ho_len]`): the block covariance
/// propagation, the noise and initial variances, f_ex and its variance, the state names, the
/// forecast.
macro_rules! oscillator_methods {
    () => {
        #[inline]
        fn propagate_covariance(
            &self,
            p: &SMatrix<f64, N, N>,
            f: &SMatrix<f64, N, N>,
        ) -> Option<SMatrix<f64, N, N>> {
            Some(self.osc.propagate(p, f, &self.ho_rows[..self.ho_len]))
        }

        fn process_noise(&self) -> SVector<f64, N> {
            self.osc.q
        }

        fn initial_variances(&self) -> SVector<f64, N> {
            self.osc.p0
        }

        #[inline]
        fn excitation(&self, x: &SVector<f64, N>, p: &SMatrix<f64, N, N>) -> (f64, f64) {
            (
                self.osc.excitation_force_n(x),
                self.osc.excitation_variance(p),
            )
        }

        fn state_name(index: usize) -> &'static str {
            state_name(index)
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
}

impl<const N: usize> HarmonicEkfModel<N> {
    /// The oscillators.
    pub fn oscillators(&self) -> &Oscillators<N> {
        &self.osc
    }

    /// The heave model in use.
    pub fn heave_model(&self) -> &HeaveModel {
        &self.heave
    }

    /// The velocity the drag sees as the water's: v_f from the oscillators, or 0.
    #[inline]
    fn drag_water_velocity(&self, x: &SVector<f64, N>) -> f64 {
        if self.relative_drag {
            self.osc.surface_velocity_mps(x)
        } else {
            0.0
        }
    }
}

#[inline]
fn heave_part<const N: usize>(x: &SVector<f64, N>) -> HeaveState {
    x.fixed_rows::<6>(0).into_owned()
}

fn state_name(index: usize) -> &'static str {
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
        Ok(Self {
            heave: ekf_heave_model(wec, tuning)?,
            osc,
            relative_drag,
            ts_s,
            ho_rows: [V, 0, 0, 0, 0, 0],
            ho_len: 1,
        })
    }

    /// Heave rows as the random-walk EKF's, row v over every oscillator, the pairs' 2x2 blocks.
    fn jacobian_pattern(&self) -> [[bool; N]; N] {
        let mut p = [[false; N]; N];
        p[Z][Z] = true;
        p[Z][V] = true;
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
        p
    }

    #[inline]
    fn transition(
        &self,
        x: &SVector<f64, N>,
        u_n: f64,
        f: &mut SMatrix<f64, N, N>,
    ) -> SVector<f64, N> {
        let h = heave_part(x);
        let v_f = self.drag_water_velocity(x);
        let f_ex = self.osc.excitation_force_n(x);
        let d = self.heave.derivative(&h, f_ex, u_n, v_f);
        let j = self.heave.jacobian(&h, v_f);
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
        for i in 0..Oscillators::<N>::COMPONENTS {
            let (c, s) = (OSC + 2 * i, OSC + 2 * i + 1);
            f[(V, c)] = ts * inv_m * (1.0 - drag_slope * self.osc.vf_gain[c]);
            f[(V, s)] = -ts * inv_m * drag_slope * self.osc.vf_gain[s];
        }
        self.osc.rotate(x, &mut next, f);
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
        f.copy_from(&self.a_l);
        self.a_l * x + self.b_l * u_n
    }

    oscillator_methods!();
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_config::EstimatorConfig;

    const N: usize = 26;

    /// The shipped tuning of `kind`, with the oscillator count set to this module's N (10
    /// oscillators), whatever the shipped count is.
    fn tuning(kind: FilterKind) -> FilterTuning {
        let mut t = EstimatorConfig::default().tuning(kind).clone();
        match &mut t.excitation {
            Excitation::Harmonic(h) => h.components = (N - OSC) / 2,
            other => panic!("the shipped {kind:?} excitation is not harmonic: {other:?}"),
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
            } else {
                3e4 * (i as f64).cos()
            }
        })
    }

    #[test]
    fn block_propagation_equals_the_dense_product() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let p = spd();
        let ekf =
            HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3).unwrap();
        let kf = HarmonicKfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Kf), 1e-3).unwrap();
        let mut f = SMatrix::<f64, N, N>::zeros();
        ekf.transition(&x(), 2e3, &mut f);
        let want = f * p * f.transpose();
        let got = ekf.propagate_covariance(&p, &f).unwrap();
        assert!((got - want).abs().max() < 1e-12 * want.abs().max(), "EKF");
        let mut f = SMatrix::<f64, N, N>::zeros();
        kf.transition(&x(), 2e3, &mut f);
        let want = f * p * f.transpose();
        let got = kf.propagate_covariance(&p, &f).unwrap();
        assert!((got - want).abs().max() < 1e-12 * want.abs().max(), "KF");
        assert_eq!(
            kf.ho_len, 6,
            "the exact discretisation couples f_ex into every heave row"
        );
    }

    #[test]
    fn ekf_jacobian_equals_central_differences() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let m = HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3).unwrap();
        let x0 = x();
        let mut f = SMatrix::<f64, N, N>::zeros();
        m.transition(&x0, 1e3, &mut f);
        let mut scratch = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let h = if j < OSC { 1e-6 } else { 1.0 };
            let (mut xp, mut xm) = (x0, x0);
            xp[j] += h;
            xm[j] -= h;
            let d = (m.transition(&xp, 1e3, &mut scratch) - m.transition(&xm, 1e3, &mut scratch))
                / (2.0 * h);
            for i in 0..N {
                assert!(
                    (d[i] - f[(i, j)]).abs() <= 1e-6 * f[(i, j)].abs().max(1e-9),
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
        let m = HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3).unwrap();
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
            // and the pair's rotation advances the wave: one step later, the same wave
            let mut next = SVector::<f64, N>::zeros();
            let mut f = SMatrix::<f64, N, N>::zeros();
            o.rotate(&x, &mut next, &mut f);
            let th1 = th + w * 1e-3;
            assert!((o.elevation_m(&next) - a * th1.cos()).abs() < 1e-9);
        }
    }

    #[test]
    fn forecast_of_an_undamped_pair_is_the_rotation() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let m = HarmonicEkfModel::<N>::build(&wec, &hydro, &tuning(FilterKind::Ekf), 1e-3).unwrap();
        let mut x = x();
        let p = spd();
        let (now, _) = m.forecast(&x, &p, 0.0, 1e-3);
        assert!((now - m.oscillators().excitation_force_n(&x)).abs() < 1e-9);
        let (ahead, var) = m.forecast(&x, &p, 0.5, 1e-3);
        let mut f = SMatrix::<f64, N, N>::zeros();
        for _ in 0..500 {
            let mut next = x;
            m.osc.rotate(&x, &mut next, &mut f);
            x = next;
        }
        assert!((ahead - m.oscillators().excitation_force_n(&x)).abs() < 1e-6 * ahead.abs());
        assert!(
            var > m.forecast(&x, &p, 0.0, 1e-3).1 - 1e-9,
            "uncertainty grows"
        );
    }
}
