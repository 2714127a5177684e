//! The EKF's analytic Jacobian against central finite differences of its own dynamics.

use proptest::prelude::*;
use wec_config::WecConfig;
use wec_filters::{NonlinearModel, STATE_DIM, StateMatrix, StateVector, TransitionModel};

/// Typical magnitude of each state, for the difference step.
const SCALE: [f64; STATE_DIM] = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1e5];

fn model() -> NonlinearModel {
    NonlinearModel::build(
        &WecConfig::default(),
        &wec_model::HydroTable::default(),
        &wec_config::EstimatorConfig::random_walk().ekf,
        1e-3,
    )
    .unwrap()
}

fn check(x: StateVector, u: f64) -> Result<(), TestCaseError> {
    let m = model();
    let an = m.continuous_jacobian(&x);
    for j in 0..STATE_DIM {
        let h = 1e-6 * x[j].abs().max(SCALE[j]);
        let mut xp = x;
        let mut xm = x;
        xp[j] += h;
        xm[j] -= h;
        let fd = (m.continuous_derivative(&xp, u) - m.continuous_derivative(&xm, u)) / (2.0 * h);
        for i in 0..STATE_DIM {
            let (a, d) = (an[(i, j)], fd[i]);
            let tol = 1e-6 * a.abs() + 1e-8 / SCALE[j];
            prop_assert!(
                (a - d).abs() <= tol,
                "J[{i}][{j}] at x = {x:?}: analytic {a:e}, central difference {d:e}"
            );
        }
    }
    Ok(())
}

fn velocity() -> impl Strategy<Value = f64> {
    // Friction changes fastest near v = 0 (tanh(alpha v), alpha = 10 s/m): sample it densely.
    prop_oneof![-3.0..3.0f64, -0.3..0.3f64, -0.02..0.02f64]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn analytic_jacobian_equals_central_differences(
        z in -3.0..3.0f64,
        v in velocity(),
        q in prop::array::uniform4(-2.0..2.0f64),
        f_ex in -6e5..6e5f64,
        u in -1e5..1e5f64,
    ) {
        check(StateVector::from([z, v, q[0], q[1], q[2], q[3], f_ex]), u)?;
    }

    #[test]
    fn transition_is_explicit_euler_with_f_equal_i_plus_ts_j(
        z in -3.0..3.0f64,
        v in velocity(),
        q in prop::array::uniform4(-2.0..2.0f64),
        f_ex in -6e5..6e5f64,
        u in -1e5..1e5f64,
    ) {
        let m = model();
        let x = StateVector::from([z, v, q[0], q[1], q[2], q[3], f_ex]);
        let mut f = StateMatrix::zeros();
        let xn = m.transition(&x, u, &mut f);
        let want_x = x + m.continuous_derivative(&x, u) * 1e-3;
        let want_f = StateMatrix::identity() + m.continuous_jacobian(&x) * 1e-3;
        prop_assert_eq!(xn, want_x);
        prop_assert_eq!(f, want_f);
        // The filter keeps F between steps (the model then writes only what depends on the
        // state): a second step from another state writes that state's F.
        let other = StateVector::from([-z, 0.5 - v, q[1], q[0], q[3], q[2], -f_ex]);
        m.transition(&other, -u, &mut f);
        prop_assert_eq!(f, StateMatrix::identity() + m.continuous_jacobian(&other) * 1e-3);
        m.transition(&x, u, &mut f);
        prop_assert_eq!(f, want_f);
        // Every non-zero of F is inside the declared pattern the covariance propagation uses.
        let pattern = m.jacobian_pattern();
        for i in 0..STATE_DIM {
            for j in 0..STATE_DIM {
                prop_assert!(pattern[i][j] || f[(i, j)] == 0.0, "F[{}][{}] outside the pattern", i, j);
            }
        }
    }
}

#[test]
fn jacobian_has_the_papers_corrected_entries() {
    // docs/model.md section 8: df2/dx1 = -Ts (S_b + S_rs) / M; the drag term -rho A_w C_d |v|.
    let cfg = WecConfig::default();
    let m = model();
    let mass = cfg.floater.mass_kg + cfg.floater.added_mass_inf_kg;
    let x = StateVector::from([0.1, -1.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let j = m.continuous_jacobian(&x);
    assert!((j[(1, 0)] + (197_370.0 + 60_000.0) / mass).abs() < 1e-12);
    assert!((j[(1, 6)] - 1.0 / mass).abs() < 1e-18);
    // At |v| = 1.5 m/s the friction slope is dominated by the viscous and Stribeck terms; the
    // drag slope is -rho A_w C_d |v| = -1025 * 19.64 * 1.5 whatever the sign of v.
    let jp = m.continuous_jacobian(&StateVector::from([0.1, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert!(
        (j[(1, 1)] - jp[(1, 1)]).abs() < 1e-12,
        "d(dv/dt)/dv must be even in v"
    );
    let h = m.heave_model();
    let drag_only = h.drag.derivative(-1.5) / mass;
    assert!((drag_only + 1025.0 * 19.64 * 1.5 / mass).abs() < 1e-12);
}
