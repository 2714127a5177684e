//! The two transition models over x = [z, v, q_r (4), f_ex], both built from the one heave model
//! of [`wec_model::physics::HeaveModel`].

use nalgebra::SMatrix;
use wec_config::{FilterKind, WecConfig};
use wec_model::physics::{HeaveModel, HeaveState};

use crate::kalman::TransitionModel;
use crate::{F_EX, QR, STATE_DIM, StateMatrix, StateVector, V, Z};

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

impl TransitionModel for LinearModel {
    const KIND: FilterKind = FilterKind::Kf;

    fn from_config(wec: &WecConfig, ts_s: f64) -> Self {
        // nalgebra's matrix exponential (scaling and squaring, Pade 13)
        let a_l = (Self::continuous_matrix(wec) * ts_s).exp();
        let mut b_l = a_l.column(F_EX).into_owned();
        b_l[F_EX] = 0.0;
        Self { a_l, b_l }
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
}

/// The EKF's model (paper section 3.3, eq. 14 and 21, corrected by docs/model.md section 8): the heave
/// model with the smooth tanh(alpha v) friction and the drag at v_f = 0, explicit Euler at Ts:
///
/// ```text
/// x_k = x_{k-1} + Ts g(x_{k-1}, u_{k-1}),  g = [dx6/dt(x6, f_ex, u, v_f = 0); 0]
/// F   = I + Ts J,  J = [[dg6/dx6, e_v / M], [0, 0]]
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearModel {
    heave: HeaveModel,
    ts_s: f64,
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

impl TransitionModel for NonlinearModel {
    const KIND: FilterKind = FilterKind::Ekf;

    fn from_config(wec: &WecConfig, ts_s: f64) -> Self {
        Self {
            heave: HeaveModel::estimator(wec),
            ts_s,
        }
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

    #[inline]
    fn transition(&self, x: &StateVector, u_n: f64, f: &mut StateMatrix) -> StateVector {
        let j = self.continuous_jacobian(x);
        *f = SMatrix::<f64, STATE_DIM, STATE_DIM>::identity() + j * self.ts_s;
        x + self.continuous_derivative(x, u_n) * self.ts_s
    }
}
