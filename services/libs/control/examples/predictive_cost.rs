//! The predictive law's cost per estimate and per plan, on a synthetic 9 s sea with a forecast
//! every 10 estimates (the daemon's default): `cargo run --release -p wec-control --example
//! predictive_cost`. A plan is solved once per forecast; the other estimates only step the
//! feed-forward, the radiation states and the plan's lookup.

use std::time::Instant;

use wec_config::WecConfig;
use wec_control::{Controller, ForecastSnapshot, Predictive, Tuning};
use wec_messages::Estimate;
use wec_model::HydroTable;

fn main() {
    let (wec, hydro) = (WecConfig::default(), HydroTable::default());
    let tuning = Tuning::default();
    let mut law = Predictive::new(&wec, &hydro, &tuning);
    let sea = |t: f64| 1.5e5 * (0.7 * t).cos() + 5e4 * (1.1 * t + 0.3).sin();
    let mut fc = ForecastSnapshot::default();
    let n: u64 = 600_000;
    let mut sink = 0.0;
    let (mut plan_s, mut other_s) = (0.0f64, 0.0f64);
    for k in 0..n {
        let t = k as f64 * 1e-3;
        if k % 10 == 0 {
            fc.fill(k, 0.25, 33, |m, v| {
                for (j, (m, v)) in m.iter_mut().zip(v.iter_mut()).enumerate() {
                    *m = sea(t + j as f64 * 0.25);
                    *v = 1e8;
                }
            });
        }
        let e = Estimate {
            seq: k,
            f_ex_n: sea(t),
            z_m: 0.6 * (0.7 * t).sin(),
            v_mps: 0.42 * (0.7 * t).cos(),
            ..Estimate::default()
        };
        let start = Instant::now();
        sink += law.update(&e, Some(&fc)).force_n;
        let dt = start.elapsed().as_secs_f64();
        if k % 10 == 0 {
            plan_s += dt;
        } else {
            other_s += dt;
        }
    }
    let s = law.status();
    let plans = n / 10;
    println!(
        "{n} estimates, {} plans, {} fallbacks: {:.2} us per estimate with a plan, {:.3} us per other estimate, {:.2} us per estimate on average; checksum {sink:.3e}",
        s.solves,
        s.forecast_fallbacks,
        plan_s * 1e6 / plans as f64,
        other_s * 1e6 / (n - plans) as f64,
        (plan_s + other_s) * 1e6 / n as f64
    );
}
