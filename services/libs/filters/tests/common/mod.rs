//! Test support: signals and plants for the integration tests.

#![allow(dead_code)]

pub mod surrogate;

use wec_filters::{StateEstimator, StateMatrix, StateVector, TransitionModel, metrics};

/// A smooth excitation force: a few sinusoids around the wave periods of the scenarios, N.
pub fn excitation_force_n(t_s: f64) -> f64 {
    const PARTS: [(f64, f64, f64); 5] = [
        (90_000.0, 0.48, 0.3),
        (60_000.0, 0.70, 1.7),
        (45_000.0, 0.90, 4.0),
        (25_000.0, 1.30, 2.2),
        (10_000.0, 2.10, 5.1),
    ];
    PARTS.iter().map(|(a, w, p)| a * (w * t_s + p).cos()).sum()
}

/// Truth and noise-free measurements of a plant that is exactly a filter's own transition model
/// (the excitation force set to [`excitation_force_n`] at every sample), loaded by a damper.
pub struct OwnModelRecord {
    pub ts_s: f64,
    pub z_m: Vec<f64>,
    pub f_em_n: Vec<f64>,
    pub f_ex_n: Vec<f64>,
    pub v_mps: Vec<f64>,
}

pub fn simulate_own_model<M: TransitionModel<7>>(
    model: &M,
    ts_s: f64,
    duration_s: f64,
) -> OwnModelRecord {
    let n = (duration_s / ts_s).round() as usize;
    let mut rec = OwnModelRecord {
        ts_s,
        z_m: Vec::with_capacity(n),
        f_em_n: Vec::with_capacity(n),
        f_ex_n: Vec::with_capacity(n),
        v_mps: Vec::with_capacity(n),
    };
    let mut x = StateVector::zeros();
    let mut f = StateMatrix::zeros();
    for k in 0..n {
        x[wec_filters::F_EX] = excitation_force_n(k as f64 * ts_s);
        let u = -13_000.0 * x[wec_filters::V];
        rec.z_m.push(x[wec_filters::Z]);
        rec.f_em_n.push(u);
        rec.f_ex_n.push(x[wec_filters::F_EX]);
        rec.v_mps.push(x[wec_filters::V]);
        x = model.transition(&x, u, &mut f);
    }
    rec
}

/// Runs a filter over (z, f_em) and returns its (f_ex, v) estimates.
pub fn run<F: StateEstimator>(filter: &mut F, z_m: &[f64], f_em_n: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut f_hat = Vec::with_capacity(z_m.len());
    let mut v_hat = Vec::with_capacity(z_m.len());
    let mut u_prev = 0.0;
    for (&z, &u) in z_m.iter().zip(f_em_n) {
        filter.predict(u_prev);
        filter.update(z, f64::INFINITY);
        let e = filter.estimate();
        f_hat.push(e.excitation_force_n);
        v_hat.push(e.heave_velocity_mps);
        u_prev = u;
    }
    (f_hat, v_hat)
}

/// NMSE after the first `transient_s`.
pub fn nmse_after(truth: &[f64], est: &[f64], ts_s: f64, transient_s: f64) -> f64 {
    let k0 = (transient_s / ts_s).round() as usize;
    metrics::nmse(&truth[k0..], &est[k0..])
}
