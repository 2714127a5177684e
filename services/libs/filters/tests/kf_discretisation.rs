//! The KF's zero-order-hold discretisation against an independent integration, and its gain
//! against the steady-state Riccati solution iterated independently.

use nalgebra::{SMatrix, SVector};
use wec_config::{EstimatorConfig, WecConfig};
use wec_filters::{Kf, LinearModel, STATE_DIM, StateEstimator, StateMatrix, TransitionModel};

/// [[A, B], [0, 0]] built here from the raw parameters (not through `wec_model::physics`).
fn augmented_a(cfg: &WecConfig) -> StateMatrix {
    let m = cfg.floater.mass_kg + cfg.floater.added_mass_inf_kg;
    let s = cfg.floater.hydrostatic_stiffness_n_per_m + cfg.floater.pto_spring_n_per_m;
    let mut a = StateMatrix::zeros();
    a[(0, 1)] = 1.0;
    a[(1, 0)] = -s / m;
    for k in 0..4 {
        a[(1, 2 + k)] = -cfg.radiation.c[k] / m;
        a[(2 + k, 1)] = cfg.radiation.b[k];
        for l in 0..4 {
            a[(2 + k, 2 + l)] = cfg.radiation.a[k][l];
        }
    }
    a[(1, 6)] = 1.0 / m; // f_ex enters like u
    a
}

/// Phi(t) from dPhi/dt = A Phi, Phi(0) = I, by classical RK4 with `steps` steps.
fn rk4_flow(a: &StateMatrix, t: f64, steps: usize) -> StateMatrix {
    let h = t / steps as f64;
    let mut phi = StateMatrix::identity();
    for _ in 0..steps {
        let k1 = a * phi;
        let k2 = a * (phi + k1 * (h / 2.0));
        let k3 = a * (phi + k2 * (h / 2.0));
        let k4 = a * (phi + k3 * h);
        phi += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    phi
}

#[test]
fn zero_order_hold_matches_rk4_integration() {
    let cfg = WecConfig::default();
    let ac = augmented_a(&cfg);
    assert_eq!(ac, LinearModel::continuous_matrix(&cfg));
    for ts in [1e-4, 1e-3, 1e-2] {
        let model = LinearModel::build(
            &cfg,
            &wec_model::HydroTable::default(),
            &wec_config::EstimatorConfig::random_walk().kf,
            ts,
        )
        .unwrap();
        let want = rk4_flow(&ac, ts, 200);
        let err = (model.transition_matrix() - want).abs().max();
        assert!(
            err < 1e-9,
            "Ts = {ts}: A_l differs from the RK4 flow by {err:e}"
        );
        // B_l = [B_d; 0] is the integral of exp(A tau) B: the f_ex column without its 1.
        let mut b_want = want.column(6).into_owned();
        b_want[6] = 0.0;
        let berr = (model.input_vector() - b_want).abs().max();
        assert!(berr < 1e-12, "Ts = {ts}: B_l differs by {berr:e}");
        // The augmented f_ex row is [0 .. 0 1]: a random walk.
        for j in 0..STATE_DIM {
            assert_eq!(
                model.transition_matrix()[(6, j)],
                if j == 6 { 1.0 } else { 0.0 }
            );
        }
    }
}

#[test]
fn expm_scaling_and_squaring_matches_rk4_over_long_spans() {
    // Spans where ||A t|| >> 1 exercise the squarings (ZOH at 10 ms needs none).
    let ac = augmented_a(&WecConfig::default());
    for t in [0.5, 3.0, 20.0] {
        let got = (ac * t).exp();
        let want = rk4_flow(&ac, t, 20_000);
        let err = (got - want).abs().max() / want.abs().max();
        assert!(err < 1e-9, "t = {t}: relative difference {err:e}");
    }
}

#[test]
fn gain_converges_to_the_steady_state_riccati_solution() {
    let cfg = WecConfig::default();
    let tuning = EstimatorConfig::random_walk().kf;
    let ts = 1e-3;
    let model = LinearModel::build(
        &cfg,
        &wec_model::HydroTable::default(),
        &wec_config::EstimatorConfig::random_walk().kf,
        ts,
    )
    .unwrap();
    let a = *model.transition_matrix();
    let b = *model.input_vector();
    let q = StateMatrix::from_diagonal(&model.process_noise());
    let r = tuning.r_z_m2;

    // The DARE by plain iteration of the prior covariance (standard form, independent of the filter code):
    // P <- A (P - P c (c' P c + r)^-1 c' P) A' + Q, c = e_z.
    let mut p = StateMatrix::from_diagonal(&model.initial_variances());
    let c = SVector::<f64, STATE_DIM>::from([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    for _ in 0..200_000 {
        let pc = p * c;
        let s = (c.transpose() * pc)[0] + r;
        let post = p - pc * pc.transpose() / s;
        p = a * post * a.transpose() + q;
    }
    let k_ss = p * c / (p[(0, 0)] + r);
    // The iteration has converged: one more step changes nothing.
    let pc = p * c;
    let next = a * (p - pc * pc.transpose() / (pc[0] + r)) * a.transpose() + q;
    assert!((next - p).abs().max() <= 1e-9 * p.abs().max());

    // The filter on a purely linear plant (its own model, noisy z).
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 1e-3).unwrap();
    let mut kf = Kf::new(&cfg, &wec_model::HydroTable::default(), &tuning, ts).unwrap();
    let mut x = SMatrix::<f64, STATE_DIM, 1>::zeros();
    let mut u_prev = 0.0;
    for k in 0..60_000 {
        x[6] = 1e5 * (0.5 * k as f64 * ts).sin();
        let u = -13_000.0 * x[1];
        kf.predict(u_prev);
        kf.update(x[0] + noise.sample(&mut rng), f64::INFINITY);
        u_prev = u;
        x = a * x + b * u;
    }
    let k = kf.gain();
    for i in 0..STATE_DIM {
        assert!(
            (k[i] - k_ss[i]).abs() <= 1e-6 * k_ss[i].abs() + 1e-12,
            "K[{i}] = {:e}, steady-state Riccati gain {:e}",
            k[i],
            k_ss[i]
        );
    }
}
