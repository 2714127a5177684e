//! The heave record the step benchmarks run on (`benches/filter_step.rs` and
//! `examples/step_cost.rs` include this file; in a folder, so cargo does not take it for a bench of its own): the device's own heave model (drag and friction)
//! driven by an excitation of two waves and a 13 kN s/m generator, so the filters' NIS gate lets
//! every update through and the step measured is the whole one (with data the model cannot
//! explain, a fifth to a half of the updates were gated and their cost left out). Both waves make
//! a whole number of cycles over the record, and the record is the third repetition of the
//! forced response, so it loops without a jump.

use wec_config::WecConfig;
use wec_model::physics::{V, Z};
use wec_model::{DragLaw, FrictionLaw, HeaveModel, HeaveState};

/// Samples in the record (8.192 s at 1 kHz).
pub const RECORD_LEN: usize = 8192;

/// (z measured in m, f_em in N) at 1 kHz, [`RECORD_LEN`] samples: z with a deterministic
/// 1 mm noise, f_em = -13 kN s/m x v.
pub fn heave_record() -> Vec<(f64, f64)> {
    let wec = WecConfig::default();
    let model = HeaveModel::new(&wec, DragLaw::new(&wec), FrictionLaw::plant(&wec));
    let ts = 1e-3;
    let sub = 10;
    let h = ts / sub as f64;
    let period = RECORD_LEN as f64 * ts;
    // one and two cycles over the record: 0.77 and 1.53 rad/s, 8.2 s and 4.1 s waves
    let w1 = 2.0 * std::f64::consts::PI / period;
    let w2 = 2.0 * w1;
    let f_ex = |t: f64| 2.0e5 * (w1 * t).sin() + 1.0e5 * (w2 * t + 1.0).sin();
    let mut x = HeaveState::zeros();
    let mut out = Vec::with_capacity(RECORD_LEN);
    // a linear congruential generator: the same noise on every machine
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut noise = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        // the sum of four uniforms, scaled to a standard deviation of 1 mm
        let u = |s: u64, k: u32| ((s >> (16 * k)) & 0xffff) as f64 / 65_536.0 - 0.5;
        (u(seed, 0) + u(seed, 1) + u(seed, 2) + u(seed, 3)) * 1e-3 / (4.0f64 / 12.0).sqrt()
    };
    for k in 0..3 * RECORD_LEN {
        let u = -13_000.0 * x[V];
        if k >= 2 * RECORD_LEN {
            out.push((x[Z] + noise(), u));
        }
        for j in 0..sub {
            let t = k as f64 * ts + j as f64 * h;
            x += model.derivative(&x, f_ex(t), u, 0.0) * h;
        }
    }
    out
}
