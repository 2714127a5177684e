//! The heave model of the floater (docs/model.md section 3, paper eq. 11 corrected): one definition of each
//! force law, used by the plant (with its sharp friction and the real surface velocity) and by the
//! estimators (with the smooth friction and v_f = 0) alike.
//!
//! State x = [z, v, q_r1, q_r2, q_r3, q_r4]:
//! ```text
//! dz/dt = v
//! M dv/dt = f_ex - C_r q_r - (S_b + S_rs) z + f_d + f_f + u        M = m + m_inf
//! dq_r/dt = A_r q_r + B_r v
//! ```

use nalgebra::{Matrix4, RowVector4, SMatrix, SVector, Vector4};

use wec_config::wec::{Friction, WecConfig};

/// The heave state [z, v, q_r (4)].
pub type HeaveState = SVector<f64, 6>;
/// A 6x6 matrix over the heave state.
pub type HeaveMatrix = SMatrix<f64, 6, 6>;

/// Index of z in [`HeaveState`].
pub const Z: usize = 0;
/// Index of v in [`HeaveState`].
pub const V: usize = 1;
/// Index of the first radiation state in [`HeaveState`].
pub const QR: usize = 2;

/// Morison drag, f_d = -0.5 rho A_w C_d |v - v_f| (v - v_f).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragLaw {
    /// 0.5 rho A_w C_d, N s^2/m^2.
    pub gain_n_s2_per_m2: f64,
}

impl DragLaw {
    /// From the floater and drag parameters.
    pub fn new(cfg: &WecConfig) -> Self {
        Self {
            gain_n_s2_per_m2: 0.5
                * cfg.floater.water_density_kg_per_m3
                * cfg.floater.water_plane_area_m2
                * cfg.drag.coefficient,
        }
    }

    /// No drag.
    pub fn none() -> Self {
        Self {
            gain_n_s2_per_m2: 0.0,
        }
    }

    /// The force for a relative velocity v_rel = v - v_f.
    #[inline]
    pub fn force_n(&self, v_rel_mps: f64) -> f64 {
        -self.gain_n_s2_per_m2 * v_rel_mps.abs() * v_rel_mps
    }

    /// d f_d / d v = -rho A_w C_d |v - v_f| (docs/model.md section 8 corrects the paper's missing |.|).
    #[inline]
    pub fn derivative(&self, v_rel_mps: f64) -> f64 {
        -2.0 * self.gain_n_s2_per_m2 * v_rel_mps.abs()
    }
}

/// Coulomb + Stribeck + viscous friction,
/// f_f = -F_n mu_d s(v) - mu_v v - F_n (mu_s - mu_d) exp(-(v/v_s)^2) s(v), with s(v) = tanh(k v).
///
/// The EKF uses its own k (paper eq. 9's alpha, `[ekf.nonlinear]`); the plant uses a sharp k, regularised only as much
/// as its integrator needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionLaw {
    /// F_n mu_d.
    pub coulomb_n: f64,
    /// F_n (mu_s - mu_d).
    pub stribeck_n: f64,
    /// mu_v.
    pub viscous_n_s_per_m: f64,
    /// v_s.
    pub stribeck_velocity_mps: f64,
    /// k of tanh(k v).
    pub sharpness_s_per_m: f64,
}

impl FrictionLaw {
    /// The law with a given sign sharpness.
    pub fn new(fr: &Friction, sharpness_s_per_m: f64) -> Self {
        Self {
            coulomb_n: fr.normal_force_n * fr.mu_dynamic,
            stribeck_n: fr.normal_force_n * (fr.mu_static - fr.mu_dynamic),
            viscous_n_s_per_m: fr.viscous_n_s_per_m,
            stribeck_velocity_mps: fr.stribeck_velocity_mps,
            sharpness_s_per_m,
        }
    }

    /// The plant's sharp law.
    pub fn plant(cfg: &WecConfig) -> Self {
        Self::new(&cfg.friction, cfg.friction.plant_sharpness_s_per_m)
    }

    /// No friction (scenario S2).
    pub fn none() -> Self {
        Self {
            coulomb_n: 0.0,
            stribeck_n: 0.0,
            viscous_n_s_per_m: 0.0,
            stribeck_velocity_mps: 1.0,
            sharpness_s_per_m: 1.0,
        }
    }

    /// The friction force's magnitude as v leaves 0 (Coulomb + Stribeck: F_n mu_s), so the
    /// slope of the smooth law at v = 0 is this times the sharpness.
    #[inline]
    pub fn breakaway_n(&self) -> f64 {
        self.coulomb_n + self.stribeck_n
    }

    /// s(v) = tanh(k v), as (1 - e^(-2|kv|)) / (1 + e^(-2|kv|)) with the sign of v: one `exp`
    /// (the same one the Stribeck term calls) instead of libm's `tanh`, which calls `expm1`
    /// and costs more than twice as much in the EKF's step. Near v = 0 the subtraction leaves
    /// an absolute error of an ulp of 1 (1e-16, against 1e-16 relative), which is nothing
    /// beside the friction forces it scales. Beyond |kv| = 20, e^(-2|kv|) < 2^-54 and the
    /// quotient is 1 to the last bit, so no `exp` is called (a sharp sign is mostly there).
    /// Never NaN but for a NaN v.
    #[inline]
    fn smooth_sign(&self, v_mps: f64) -> f64 {
        let a = (self.sharpness_s_per_m * v_mps).abs();
        if a > 20.0 {
            return 1.0f64.copysign(v_mps);
        }
        let t = (-2.0 * a).exp();
        ((1.0 - t) / (1.0 + t)).copysign(v_mps)
    }

    /// The friction force at velocity v.
    #[inline]
    pub fn force_n(&self, v_mps: f64) -> f64 {
        let s = self.smooth_sign(v_mps);
        let r = v_mps / self.stribeck_velocity_mps;
        -(self.coulomb_n + self.stribeck_n * (-r * r).exp()) * s - self.viscous_n_s_per_m * v_mps
    }

    /// d f_f / d v.
    #[inline]
    pub fn derivative(&self, v_mps: f64) -> f64 {
        self.force_and_derivative(v_mps).1
    }

    /// The friction force at velocity v and d f_f / d v, with one s(v) and one exp (the same
    /// numbers as [`force_n`](Self::force_n) and [`derivative`](Self::derivative)).
    #[inline]
    pub fn force_and_derivative(&self, v_mps: f64) -> (f64, f64) {
        let k = self.sharpness_s_per_m;
        let s = self.smooth_sign(v_mps);
        let ds = k * (1.0 - s * s);
        let r = v_mps / self.stribeck_velocity_mps;
        let e = (-r * r).exp();
        let de = -2.0 * r / self.stribeck_velocity_mps * e;
        let force = -(self.coulomb_n + self.stribeck_n * e) * s - self.viscous_n_s_per_m * v_mps;
        let slope = -(self.coulomb_n + self.stribeck_n * e) * ds
            - self.stribeck_n * de * s
            - self.viscous_n_s_per_m;
        (force, slope)
    }
}

/// The heave equations of motion with a chosen drag and friction law.
#[derive(Debug, Clone, PartialEq)]
pub struct HeaveModel {
    /// M = m + m_inf.
    pub total_mass_kg: f64,
    /// S_b + S_rs.
    pub stiffness_n_per_m: f64,
    /// A_r.
    pub a_r: Matrix4<f64>,
    /// B_r.
    pub b_r: Vector4<f64>,
    /// C_r.
    pub c_r: RowVector4<f64>,
    /// The drag law in use.
    pub drag: DragLaw,
    /// The friction law in use.
    pub friction: FrictionLaw,
}

impl HeaveModel {
    /// The model of a WEC with the given drag and friction laws.
    pub fn new(cfg: &WecConfig, drag: DragLaw, friction: FrictionLaw) -> Self {
        Self {
            total_mass_kg: cfg.floater.total_mass_kg(),
            stiffness_n_per_m: cfg.floater.total_stiffness_n_per_m(),
            a_r: cfg.radiation.a_matrix(),
            b_r: cfg.radiation.b_vector(),
            c_r: cfg.radiation.c_row(),
            drag,
            friction,
        }
    }

    /// The EKF's model: the device's drag and its friction with the smooth sign tanh(k v) of
    /// the given sharpness (paper eq. 9 and 11; k is the filter's own option).
    pub fn estimator(cfg: &WecConfig, friction_sharpness_s_per_m: f64) -> Self {
        Self::new(
            cfg,
            DragLaw::new(cfg),
            FrictionLaw::new(&cfg.friction, friction_sharpness_s_per_m),
        )
    }

    /// The linear model (no drag, no friction): the KF's model.
    pub fn linear(cfg: &WecConfig) -> Self {
        Self::new(cfg, DragLaw::none(), FrictionLaw::none())
    }

    /// The radiation force's state part, C_r q_r.
    #[inline]
    pub fn radiation_force_n(&self, x: &HeaveState) -> f64 {
        (self.c_r * x.fixed_rows::<4>(QR))[0]
    }

    /// dx/dt for excitation force f_ex, PTO (generator) force u and water surface velocity v_f.
    #[inline]
    pub fn derivative(&self, x: &HeaveState, f_ex_n: f64, u_n: f64, v_f_mps: f64) -> HeaveState {
        self.derivative_with(x, f_ex_n, u_n, v_f_mps, self.friction.force_n(x[V]))
    }

    /// The Jacobian d(dx/dt)/dx at x (continuous time).
    pub fn jacobian(&self, x: &HeaveState, v_f_mps: f64) -> HeaveMatrix {
        self.jacobian_with(x, v_f_mps, self.friction.derivative(x[V]))
    }

    /// [`derivative`](Self::derivative) and [`jacobian`](Self::jacobian) together, the friction
    /// law evaluated once (the EKF's step).
    #[inline]
    pub fn derivative_and_jacobian(
        &self,
        x: &HeaveState,
        f_ex_n: f64,
        u_n: f64,
        v_f_mps: f64,
    ) -> (HeaveState, HeaveMatrix) {
        let (d, j, _) = self.derivative_and_jacobian_scaled(x, f_ex_n, u_n, v_f_mps, 1.0);
        (d, j)
    }

    /// [`derivative_and_jacobian`](Self::derivative_and_jacobian) with the friction law scaled
    /// by `friction_scale` (an EKF that estimates the scale), and the unscaled friction force,
    /// which is d(M dv/dt)/d(scale). A scale of 1 gives the unscaled numbers to the last bit.
    #[inline]
    pub fn derivative_and_jacobian_scaled(
        &self,
        x: &HeaveState,
        f_ex_n: f64,
        u_n: f64,
        v_f_mps: f64,
        friction_scale: f64,
    ) -> (HeaveState, HeaveMatrix, f64) {
        let (friction_n, friction_slope) = self.friction.force_and_derivative(x[V]);
        (
            self.derivative_with(x, f_ex_n, u_n, v_f_mps, friction_scale * friction_n),
            self.jacobian_with(x, v_f_mps, friction_scale * friction_slope),
            friction_n,
        )
    }

    /// [`derivative`](Self::derivative) and the one entry of the [`jacobian`](Self::jacobian)
    /// that depends on the state for a given v_f, d(dv/dt)/dv (drag and friction slopes over
    /// the mass); every other entry is the same at every state (the random-walk EKF's step).
    #[inline]
    pub fn derivative_and_velocity_slope(
        &self,
        x: &HeaveState,
        f_ex_n: f64,
        u_n: f64,
        v_f_mps: f64,
    ) -> (HeaveState, f64) {
        let (friction_n, friction_slope) = self.friction.force_and_derivative(x[V]);
        (
            self.derivative_with(x, f_ex_n, u_n, v_f_mps, friction_n),
            self.velocity_slope(x[V], v_f_mps, friction_slope),
        )
    }

    /// d(dv/dt)/dv at heave velocity v: (drag slope at v - v_f + friction slope) / M.
    #[inline(always)]
    fn velocity_slope(&self, v_mps: f64, v_f_mps: f64, friction_slope: f64) -> f64 {
        (self.drag.derivative(v_mps - v_f_mps) + friction_slope) * (1.0 / self.total_mass_kg)
    }

    #[inline]
    fn derivative_with(
        &self,
        x: &HeaveState,
        f_ex_n: f64,
        u_n: f64,
        v_f_mps: f64,
        friction_n: f64,
    ) -> HeaveState {
        let v = x[V];
        let force = f_ex_n - self.radiation_force_n(x) - self.stiffness_n_per_m * x[Z]
            + self.drag.force_n(v - v_f_mps)
            + friction_n
            + u_n;
        let dq = self.a_r * x.fixed_rows::<4>(QR) + self.b_r * v;
        HeaveState::new(v, force / self.total_mass_kg, dq[0], dq[1], dq[2], dq[3])
    }

    #[inline]
    fn jacobian_with(&self, x: &HeaveState, v_f_mps: f64, friction_slope: f64) -> HeaveMatrix {
        let mut j = HeaveMatrix::zeros();
        let inv_m = 1.0 / self.total_mass_kg;
        let v = x[V];
        j[(Z, V)] = 1.0;
        j[(V, Z)] = -self.stiffness_n_per_m * inv_m;
        j[(V, V)] = self.velocity_slope(v, v_f_mps, friction_slope);
        for k in 0..4 {
            j[(V, QR + k)] = -self.c_r[k] * inv_m;
            j[(QR + k, V)] = self.b_r[k];
            for l in 0..4 {
                j[(QR + k, QR + l)] = self.a_r[(k, l)];
            }
        }
        j
    }

    /// The continuous linear system (A, B) of the model without drag and friction, input u
    /// (the KF's A and B of docs/model.md section 5; f_ex enters like u).
    pub fn linear_system(&self) -> (HeaveMatrix, HeaveState) {
        let a = Self {
            drag: DragLaw::none(),
            friction: FrictionLaw::none(),
            ..self.clone()
        }
        .jacobian(&HeaveState::zeros(), 0.0);
        let mut b = HeaveState::zeros();
        b[V] = 1.0 / self.total_mass_kg;
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_derivative_matches_finite_difference() {
        let cfg = WecConfig::default();
        let law = FrictionLaw::new(&cfg.friction, 10.0);
        for v in [-1.3, -0.2, -0.01, 0.0, 0.03, 0.4, 2.0] {
            let h = 1e-6;
            let fd = (law.force_n(v + h) - law.force_n(v - h)) / (2.0 * h);
            let an = law.derivative(v);
            assert!(
                (fd - an).abs() <= 1e-5 * an.abs().max(1.0),
                "v={v}: {fd} vs {an}"
            );
        }
    }

    #[test]
    fn the_smooth_sign_is_tanh_to_an_ulp_of_one() {
        let cfg = WecConfig::default();
        for k in [1.0, 10.0, 100.0, 5000.0] {
            let law = FrictionLaw::new(&cfg.friction, k);
            for i in -4000..=4000 {
                let v = f64::from(i) * 1e-3 * (f64::from(i) * 0.37).cos().abs().max(1e-9);
                let (got, want) = (law.smooth_sign(v), (k * v).tanh());
                assert!((got - want).abs() <= 3e-16, "k {k} v {v}: {got} vs {want}");
                assert!(got.abs() <= 1.0 && (got == 0.0 || got.signum() == v.signum()));
            }
            assert_eq!(law.smooth_sign(f64::INFINITY), 1.0);
            assert_eq!(law.smooth_sign(f64::NEG_INFINITY), -1.0);
            assert_eq!(law.smooth_sign(1e300), 1.0);
            assert!(law.smooth_sign(f64::NAN).is_nan());
        }
    }

    #[test]
    fn drag_opposes_relative_motion() {
        let d = DragLaw::new(&WecConfig::default());
        assert!(d.force_n(1.0) < 0.0 && d.force_n(-1.0) > 0.0);
        assert!((d.force_n(2.0) + 0.5 * 1025.0 * 19.64 * 4.0).abs() < 1e-9);
    }

    #[test]
    fn linear_model_natural_period_is_about_three_seconds() {
        let cfg = WecConfig::default();
        let m = HeaveModel::linear(&cfg);
        let t = 2.0 * std::f64::consts::PI * (m.total_mass_kg / m.stiffness_n_per_m).sqrt();
        assert!((t - 3.0).abs() < 0.05, "{t}");
        let (a, _) = m.linear_system();
        assert!(a.complex_eigenvalues().iter().all(|l| l.re < 0.0));
    }
}
