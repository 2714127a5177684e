//! The two random-walk transition models over x = [z, v, q_r (4), f_ex] (the paper's), both
//! built from the one heave model of [`wec_model::physics::HeaveModel`], and what every model
//! shares: the heave part of the noise, the EKF's heave model from its options, the KF's
//! zero-order hold.

use wec_config::estimator::{Excitation, FrictionModel, RandomWalkTuning};
use wec_config::{FilterKind, FilterTuning, WecConfig};
use wec_model::HydroTable;
use wec_model::physics::{DragLaw, FrictionLaw, HeaveModel, HeaveState};

use crate::kalman::{BuildError, TransitionModel};
use crate::kernels::{HeaveBlock, propagate_heave_rows};
use crate::{F_EX, QR, STATE_DIM, StateMatrix, StateVector, V, Z};

/// Names of the random-walk models' states, by index.
pub const STATE_NAMES: [&str; STATE_DIM] = ["z", "v", "q_r1", "q_r2", "q_r3", "q_r4", "f_ex"];

/// The heave part [z, v, q_r (4)] of the process noise intensities.
pub(crate) fn heave_q(t: &FilterTuning) -> [f64; 6] {
    let r = t.q_qr_per_s;
    [t.q_z_m2_per_s, t.q_v_m2_per_s3, r, r, r, r]
}

/// The heave part of the initial variances.
pub(crate) fn heave_p0(t: &FilterTuning) -> [f64; 6] {
    let r = t.p0_qr;
    [t.p0_z_m2, t.p0_v_m2_per_s2, r, r, r, r]
}

/// The EKF's heave model at sensor period `ts_s`: the device's drag, and its friction as
/// `[ekf.nonlinear]` says.
///
/// The friction's sign is smoothed with the configured sharpness k, but never more sharply than
/// [`stable_friction_sharpness`] allows at this period: near v = 0 the friction's slope is
/// F_n mu_s k, and the explicit Euler step of v stays monotone only while Ts F_n mu_s k / M <= 1.
/// (At 1 kHz the limit is 2,446 s/m, above any shipped k; at 100 Hz it is 245 s/m.) With the
/// friction's scale estimated the limit is halved, so that the scale can reach 2 at any rate
/// (the filter keeps it where the step stays monotone).
pub(crate) fn ekf_heave_model(
    wec: &WecConfig,
    t: &FilterTuning,
    ts_s: f64,
) -> Result<HeaveModel, BuildError> {
    let n = t.nonlinear.as_ref().ok_or_else(|| {
        BuildError::Model("the EKF needs its nonlinear options ([ekf.nonlinear])".into())
    })?;
    let friction = match n.friction {
        FrictionModel::Smooth | FrictionModel::Estimated => {
            let headroom = if n.friction == FrictionModel::Estimated {
                2.0
            } else {
                1.0
            };
            let k = n
                .friction_sharpness_s_per_m
                .min(stable_friction_sharpness(wec, ts_s) / headroom);
            FrictionLaw::new(&wec.friction, k)
        }
        FrictionModel::None => FrictionLaw::none(),
    };
    Ok(HeaveModel::new(wec, DragLaw::new(wec), friction))
}

/// The sharpest smooth sign the EKF's Euler step of v takes at sensor period `ts_s`:
/// k = M / (Ts F_n mu_s), where the friction's slope at v = 0 times Ts / M is 1
/// ([`ekf_heave_model`]); infinite for a frictionless device.
pub fn stable_friction_sharpness(wec: &WecConfig, ts_s: f64) -> f64 {
    let stick_n = FrictionLaw::new(&wec.friction, 1.0).breakaway_n().abs();
    if stick_n > 0.0 {
        wec.floater.total_mass_kg() / (ts_s * stick_n)
    } else {
        f64::INFINITY
    }
}

/// The heave model without drag and friction discretised exactly by zero-order hold:
/// exp([[A, B], [0, 0]] Ts) = [[A_d, B_d], [0, 1]] with B = e_v / M, so that a force held over
/// the step (u, or a random-walk f_ex) enters through B_d.
pub(crate) fn linear_heave_zoh(wec: &WecConfig, ts_s: f64) -> StateMatrix {
    let (a, b) = HeaveModel::linear(wec).linear_system();
    let mut m = StateMatrix::zeros();
    m.fixed_view_mut::<6, 6>(0, 0).copy_from(&a);
    m.fixed_view_mut::<6, 1>(0, F_EX).copy_from(&b);
    // nalgebra's matrix exponential (scaling and squaring, Pade 13)
    (m * ts_s).exp()
}

fn random_walk(t: &FilterTuning) -> Result<&RandomWalkTuning, BuildError> {
    match &t.excitation {
        Excitation::RandomWalk(rw) => Ok(rw),
        Excitation::Harmonic(_) => Err(BuildError::Model(
            "excitation.model is \"harmonic\": this filter type models f_ex as a random walk"
                .into(),
        )),
    }
}

fn random_walk_noise(
    t: &FilterTuning,
    ts_s: f64,
) -> Result<(StateVector, StateVector), BuildError> {
    let rw = random_walk(t)?;
    let mut q = StateVector::zeros();
    let mut p0 = StateVector::zeros();
    for (i, (qi, pi)) in heave_q(t).into_iter().zip(heave_p0(t)).enumerate() {
        q[i] = qi * ts_s;
        p0[i] = pi;
    }
    q[F_EX] = rw.q_f_n2_per_s * ts_s;
    p0[F_EX] = rw.p0_f_n2;
    Ok((q, p0))
}

/// The KF's model (paper section 3.2): the linear heave model (no drag, no friction) discretised
/// exactly at Ts by zero-order hold, with f_ex a random walk entering like u:
///
/// ```text
/// exp([[A, B], [0, 0]] Ts) = [[A_d, B_d], [0, 1]] = A_l (7x7),   B_l = [B_d; 0]      (eq. 15)
/// x_k = A_l x_{k-1} + B_l u_{k-1}
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    a_l: StateMatrix,
    b_l: StateVector,
    q: StateVector,
    p0: StateVector,
}

impl LinearModel {
    /// A_l = [[A_d, B_d], [0, 1]].
    pub fn transition_matrix(&self) -> &StateMatrix {
        &self.a_l
    }

    /// B_l = [B_d; 0].
    pub fn input_vector(&self) -> &StateVector {
        &self.b_l
    }

    /// The continuous augmented matrix [[A, B], [0, 0]] (f_ex enters like u).
    pub fn continuous_matrix(wec: &WecConfig) -> StateMatrix {
        let (a, b) = HeaveModel::linear(wec).linear_system();
        let mut m = StateMatrix::zeros();
        m.fixed_view_mut::<6, 6>(0, 0).copy_from(&a);
        m.fixed_view_mut::<6, 1>(0, F_EX).copy_from(&b);
        m
    }
}

/// The `TransitionModel` methods both random-walk models share (their `q` and `p0`, f_ex the
/// state F_EX, the state names, the random walk's forecast: the present value held).
macro_rules! random_walk_methods {
    () => {
        fn process_noise(&self) -> StateVector {
            self.q
        }

        fn initial_variances(&self) -> StateVector {
            self.p0
        }

        #[inline]
        fn excitation(&self, x: &StateVector, p: &StateMatrix) -> (f64, f64) {
            (x[F_EX], p[(F_EX, F_EX)])
        }

        fn state_name(index: usize) -> &'static str {
            STATE_NAMES.get(index).copied().unwrap_or("?")
        }

        fn forecast(
            &self,
            x: &StateVector,
            p: &StateMatrix,
            horizon_s: f64,
            ts_s: f64,
        ) -> (f64, f64) {
            // The random walk's best prediction is its present value.
            (x[F_EX], p[(F_EX, F_EX)] + self.q[F_EX] / ts_s * horizon_s)
        }
    };
}

impl TransitionModel<STATE_DIM> for LinearModel {
    const KIND: FilterKind = FilterKind::Kf;

    fn build(
        wec: &WecConfig,
        _hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        let (q, p0) = random_walk_noise(tuning, ts_s)?;
        let a_l = linear_heave_zoh(wec, ts_s);
        let mut b_l = a_l.column(F_EX).into_owned();
        b_l[F_EX] = 0.0;
        Ok(Self { a_l, b_l, q, p0 })
    }

    /// F = A_l is constant: its exact zeros (the f_ex row) are structural.
    fn jacobian_pattern(&self) -> [[bool; STATE_DIM]; STATE_DIM] {
        std::array::from_fn(|i| std::array::from_fn(|j| self.a_l[(i, j)] != 0.0))
    }

    #[inline]
    fn transition(&self, x: &StateVector, u_n: f64, f: &mut StateMatrix) -> StateVector {
        f.copy_from(&self.a_l);
        self.a_l * x + self.b_l * u_n
    }

    /// A_l = [[A_d, B_d], [0, 1]]: f_ex enters every heave row.
    #[inline(always)]
    fn propagate_covariance<const FUSED: bool>(
        &self,
        p: &mut StateMatrix,
        f: &StateMatrix,
    ) -> bool {
        propagate_heave_rows::<FUSED, STATE_DIM>(
            p,
            f,
            &[Z, V, QR, QR + 1, QR + 2, QR + 3],
            HeaveBlock::Dense,
        );
        true
    }

    random_walk_methods!();
}

/// The EKF's model (paper section 3.3, eq. 14 and 21, corrected by docs/model.md section 8): the
/// heave model with the smooth tanh(k v) friction and the drag at v_f = 0, explicit Euler at Ts:
///
/// ```text
/// x_k = x_{k-1} + Ts g(x_{k-1}, u_{k-1}),  g = [dx6/dt(x6, f_ex, u, v_f = 0); 0]
/// F   = I + Ts J,  J = [[dg6/dx6, e_v / M], [0, 0]]
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearModel {
    heave: HeaveModel,
    ts_s: f64,
    q: StateVector,
    p0: StateVector,
    /// F = I + Ts J at any state but for F_vv, the one entry that depends on it (drag and
    /// friction slopes).
    f_fixed: StateMatrix,
}

impl NonlinearModel {
    /// The heave model in use.
    pub fn heave_model(&self) -> &HeaveModel {
        &self.heave
    }

    /// The continuous augmented dynamics g(x, u) = dx/dt at v_f = 0 (f_ex a random walk: 0).
    #[inline]
    pub fn continuous_derivative(&self, x: &StateVector, u_n: f64) -> StateVector {
        let d = self.heave.derivative(&heave_part(x), x[F_EX], u_n, 0.0);
        let mut g = StateVector::zeros();
        g.fixed_rows_mut::<6>(0).copy_from(&d);
        g
    }

    /// The analytic Jacobian J = dg/dx of the continuous augmented dynamics at v_f = 0.
    #[inline]
    pub fn continuous_jacobian(&self, x: &StateVector) -> StateMatrix {
        let mut j = StateMatrix::zeros();
        j.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&self.heave.jacobian(&heave_part(x), 0.0));
        // d(dv/dt)/d f_ex = 1/M (paper eq. 21, df2/dx4 = Ts / (m + m_inf) after Euler).
        j[(V, F_EX)] = 1.0 / self.heave.total_mass_kg;
        j
    }
}

#[inline]
fn heave_part(x: &StateVector) -> HeaveState {
    x.fixed_rows::<6>(0).into_owned()
}

impl TransitionModel<STATE_DIM> for NonlinearModel {
    const KIND: FilterKind = FilterKind::Ekf;

    fn build(
        wec: &WecConfig,
        _hydro: &HydroTable,
        tuning: &FilterTuning,
        ts_s: f64,
    ) -> Result<Self, BuildError> {
        let (q, p0) = random_walk_noise(tuning, ts_s)?;
        if tuning
            .nonlinear
            .as_ref()
            .is_some_and(|n| n.estimates_friction())
        {
            return Err(BuildError::Model(
                "nonlinear.friction = \"estimated\" needs the harmonic excitation model".into(),
            ));
        }
        let heave = ekf_heave_model(wec, tuning, ts_s)?;
        let j = heave.jacobian(&HeaveState::zeros(), 0.0);
        let mut f_fixed = StateMatrix::identity();
        for r in 0..6 {
            for c in 0..6 {
                f_fixed[(r, c)] = if r == c { 1.0 } else { 0.0 } + j[(r, c)] * ts_s;
            }
        }
        f_fixed[(V, F_EX)] = (1.0 / heave.total_mass_kg) * ts_s;
        Ok(Self {
            heave,
            ts_s,
            q,
            p0,
            f_fixed,
        })
    }

    /// F = I + Ts J: row z has z and v; row v has everything; the radiation rows have v and
    /// q_r; row f_ex has f_ex alone.
    fn jacobian_pattern(&self) -> [[bool; STATE_DIM]; STATE_DIM] {
        let mut p = [[false; STATE_DIM]; STATE_DIM];
        p[Z][Z] = true;
        p[Z][V] = true;
        p[V] = [true; STATE_DIM];
        for row in &mut p[QR..QR + 4] {
            row[V] = true;
            row[QR..QR + 4].fill(true);
        }
        p[F_EX][F_EX] = true;
        p
    }

    // Always inlined: into the filter step's AVX2 copy too (a call would run the baseline one).
    #[inline(always)]
    fn transition(&self, x: &StateVector, u_n: f64, f: &mut StateMatrix) -> StateVector {
        // The numbers of I + Ts J and x + Ts g (continuous_jacobian, continuous_derivative),
        // the friction law evaluated once; of J only d(dv/dt)/dv depends on the state.
        let (d, j_vv) = self
            .heave
            .derivative_and_velocity_slope(&heave_part(x), x[F_EX], u_n, 0.0);
        let ts = self.ts_s;
        let mut next = *x;
        for r in 0..6 {
            next[r] += d[r] * ts;
        }
        // F_ff = 1 once F is written: the fixed entries are copied on the first call (the
        // filter keeps F between steps), then only F_vv changes.
        if f[(F_EX, F_EX)] != 1.0 {
            f.copy_from(&self.f_fixed);
        }
        f[(V, V)] = 1.0 + j_vv * ts;
        next
    }

    /// F = [[F_hh, F_ho], [0, 1]] with F_ho in row v alone.
    #[inline(always)]
    fn propagate_covariance<const FUSED: bool>(
        &self,
        p: &mut StateMatrix,
        f: &StateMatrix,
    ) -> bool {
        propagate_heave_rows::<FUSED, STATE_DIM>(p, f, &[V], HeaveBlock::FirstOrder);
        true
    }

    random_walk_methods!();
}
