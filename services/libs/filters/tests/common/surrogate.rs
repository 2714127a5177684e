//! A test-only stand-in for the wave-to-wire plant, for tuning and checking the filters before
//! the real plant (`wec-sim`) exists; the estimator never depends on it.
//!
//! What it has of the plant (docs/model.md section 4): JONSWAP waves (IEC form, jittered bins, seeded phases), the
//! excitation force from the Capytaine table, v_f from the elevation, the mechanics of
//! `wec_model::physics` with the plant's sharp friction and the drag on v - v_f, RK4 at Ts/10,
//! and the sensor noise (z 1 mm quantised to 0.1 mm, f_em 500 N). What it lacks: the generator's
//! electrical dynamics; the generator is an ideal damper f_em = -c v (c = 13 kN s/m matches the
//! 40 ohm linear load, whose L/R time constant is 0.7 ms).

#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wec_config::WecConfig;
use wec_model::HydroTable;
use wec_model::physics::{DragLaw, FrictionLaw, HeaveModel, HeaveState};

/// One run of the surrogate plant.
#[derive(Debug, Clone)]
pub struct SeaOptions {
    pub hs_m: f64,
    pub tp_s: f64,
    pub duration_s: f64,
    pub ts_s: f64,
    pub friction: bool,
    pub drag: bool,
    /// The generator as a damper, N s/m.
    pub damping_n_s_per_m: f64,
    pub components: usize,
    pub wave_seed: u64,
    pub noise_seed: u64,
    /// Sensor noise and quantisation on (the plant's levels, docs/model.md section 4) or off.
    pub noise: bool,
    pub substeps: usize,
}

impl SeaOptions {
    /// S1-like: Hs 3 m, Tp 13 s, friction.
    pub fn s1(duration_s: f64) -> Self {
        Self {
            hs_m: 3.0,
            tp_s: 13.0,
            duration_s,
            ts_s: 1e-3,
            friction: true,
            drag: true,
            damping_n_s_per_m: 13_000.0,
            components: 300,
            wave_seed: 2,
            noise_seed: 102,
            noise: true,
            substeps: 10,
        }
    }

    /// S2-like: S1 without friction.
    pub fn s2(duration_s: f64) -> Self {
        Self {
            friction: false,
            wave_seed: 3,
            noise_seed: 103,
            ..Self::s1(duration_s)
        }
    }

    /// S3-like: Hs 2.75 m, Tp 7 s, friction.
    pub fn s3(duration_s: f64) -> Self {
        Self {
            hs_m: 2.75,
            tp_s: 7.0,
            wave_seed: 4,
            noise_seed: 104,
            ..Self::s1(duration_s)
        }
    }

    /// S4-like stand-in: S3 with the stronger damping of the diode bridge.
    pub fn s4(duration_s: f64) -> Self {
        Self {
            damping_n_s_per_m: 25_000.0,
            wave_seed: 5,
            noise_seed: 105,
            ..Self::s3(duration_s)
        }
    }
}

/// Sensor samples and the truth at every sample instant.
#[derive(Debug, Clone, Default)]
pub struct SeaRecord {
    pub ts_s: f64,
    pub z_meas_m: Vec<f64>,
    pub f_em_meas_n: Vec<f64>,
    pub f_ex_n: Vec<f64>,
    pub z_m: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub eta_m: Vec<f64>,
}

/// JONSWAP, IEC TS 62600-2: S(f) in m^2/Hz.
pub fn jonswap(f: f64, hs: f64, tp: f64, gamma: f64) -> f64 {
    let fp = 1.0 / tp;
    let sigma = if f <= fp { 0.07 } else { 0.09 };
    let c = 1.0 - 0.287 * gamma.ln();
    let r = (-(f - fp).powi(2) / (2.0 * sigma * sigma * fp * fp)).exp();
    c * (hs * hs / 4.0)
        * 1.25
        * tp.powi(-4)
        * f.powi(-5)
        * (-1.25 * (tp * f).powi(-4)).exp()
        * gamma.powf(r)
}

/// The wave components: (omega, amplitude, phase, |F|, arg F).
fn components(o: &SeaOptions, hydro: &HydroTable) -> Vec<[f64; 5]> {
    let mut rng = ChaCha8Rng::seed_from_u64(o.wave_seed);
    let fp = 1.0 / o.tp_s;
    let (lo, hi) = (0.5 * fp, 5.0 * fp);
    let df = (hi - lo) / o.components as f64;
    (0..o.components)
        .map(|i| {
            let f = lo + (i as f64 + rng.random::<f64>()) * df;
            let a = (2.0 * jonswap(f, o.hs_m, o.tp_s, 3.3) * df).sqrt();
            let phase = rng.random::<f64>() * std::f64::consts::TAU;
            let omega = std::f64::consts::TAU * f;
            let (re, im) = hydro.excitation(omega);
            [omega, a, phase, re.hypot(im), im.atan2(re)]
        })
        .collect()
}

/// Runs the surrogate plant.
pub fn simulate(cfg: &WecConfig, o: &SeaOptions) -> SeaRecord {
    let hydro = HydroTable::default();
    let comps = components(o, &hydro);
    let n = (o.duration_s / o.ts_s).round() as usize;

    // Wave signals at the sample instants, by rotating phasors.
    let mut eta = vec![0.0; n + 1];
    let mut v_f = vec![0.0; n + 1];
    let mut f_ex = vec![0.0; n + 1];
    for c in &comps {
        let [omega, a, phase, fabs, farg] = *c;
        let (s, co) = (omega * o.ts_s).sin_cos();
        let (mut re, mut im) = (phase.cos(), phase.sin());
        let (mut fre, mut fim) = ((phase - farg).cos(), (phase - farg).sin());
        for k in 0..=n {
            eta[k] += a * re;
            v_f[k] -= a * omega * im;
            f_ex[k] += a * fabs * fre;
            (re, im) = (re * co - im * s, re * s + im * co);
            (fre, fim) = (fre * co - fim * s, fre * s + fim * co);
        }
    }

    let drag = if o.drag {
        DragLaw::new(cfg)
    } else {
        DragLaw::none()
    };
    let friction = if o.friction {
        FrictionLaw::plant(cfg)
    } else {
        FrictionLaw::none()
    };
    let model = HeaveModel::new(cfg, drag, friction);
    let c = o.damping_n_s_per_m;
    let h = o.ts_s / o.substeps as f64;
    let deriv = |x: &HeaveState, fex: f64, vf: f64| model.derivative(x, fex, -c * x[1], vf);

    let mut rng = ChaCha8Rng::seed_from_u64(o.noise_seed);
    let z_noise = Normal::new(0.0, cfg.sensors.z_noise_std_m).unwrap();
    let f_noise = Normal::new(0.0, cfg.sensors.f_em_noise_std_n).unwrap();
    let q = cfg.sensors.z_quantum_m;

    let mut rec = SeaRecord {
        ts_s: o.ts_s,
        ..Default::default()
    };
    let mut x = HeaveState::zeros();
    for k in 0..n {
        // Sample k.
        let (zn, fn_) = if o.noise {
            (z_noise.sample(&mut rng), f_noise.sample(&mut rng))
        } else {
            (0.0, 0.0)
        };
        let mut zm = x[0] + zn;
        if o.noise && q > 0.0 {
            zm = (zm / q).round() * q;
        }
        rec.z_meas_m.push(zm);
        rec.f_em_meas_n.push(-c * x[1] + fn_);
        rec.f_ex_n.push(f_ex[k]);
        rec.z_m.push(x[0]);
        rec.v_mps.push(x[1]);
        rec.eta_m.push(eta[k]);
        // Integrate to sample k + 1 (wave signals linear within the sample).
        let lerp = |sig: &[f64], t: f64| sig[k] + t * (sig[k + 1] - sig[k]);
        for s in 0..o.substeps {
            let t0 = s as f64 / o.substeps as f64;
            let tm = (s as f64 + 0.5) / o.substeps as f64;
            let t1 = (s as f64 + 1.0) / o.substeps as f64;
            let k1 = deriv(&x, lerp(&f_ex, t0), lerp(&v_f, t0));
            let k2 = deriv(&(x + k1 * (h / 2.0)), lerp(&f_ex, tm), lerp(&v_f, tm));
            let k3 = deriv(&(x + k2 * (h / 2.0)), lerp(&f_ex, tm), lerp(&v_f, tm));
            let k4 = deriv(&(x + k3 * h), lerp(&f_ex, t1), lerp(&v_f, t1));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
    }
    rec
}

/// Scores of one filter run, after the transient.
#[derive(Debug, Clone, Copy)]
pub struct Scores {
    pub nmse_f_ex: f64,
    pub nmse_v: f64,
    pub ied: f64,
}

/// Runs a filter over a record and scores it after `transient_s`.
pub fn run_and_score<F: wec_filters::StateEstimator>(
    filter: &mut F,
    rec: &SeaRecord,
    transient_s: f64,
) -> Scores {
    let n = rec.z_meas_m.len();
    let mut f_hat = Vec::with_capacity(n);
    let mut v_hat = Vec::with_capacity(n);
    let mut u_prev = 0.0;
    for k in 0..n {
        filter.predict(u_prev);
        filter.update(rec.z_meas_m[k], f64::INFINITY);
        let e = filter.estimate();
        f_hat.push(e.excitation_force_n);
        v_hat.push(e.heave_velocity_mps);
        u_prev = rec.f_em_meas_n[k];
    }
    let k0 = (transient_s / rec.ts_s).round() as usize;
    use wec_filters::metrics::{ied, nmse};
    Scores {
        nmse_f_ex: nmse(&rec.f_ex_n[k0..], &f_hat[k0..]),
        nmse_v: nmse(&rec.v_mps[k0..], &v_hat[k0..]),
        ied: ied(
            &rec.f_ex_n[k0..],
            &rec.v_mps[k0..],
            &f_hat[k0..],
            &v_hat[k0..],
            rec.ts_s,
        ),
    }
}
