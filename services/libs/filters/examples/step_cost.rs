//! The per-step cost of each shipped model where criterion's wall-clock figures cannot be
//! trusted (a shared, loaded machine): the thread's CPU time per step (predict, update,
//! estimate), and, under callgrind, the instructions per step, which no other load changes.
//!
//! ```text
//! cargo run --release -p wec-filters --example step_cost [model-substring] [steps]
//! valgrind --tool=callgrind --toggle-collect='*::steps' \
//!     target/release/examples/step_cost "ekf default" 20000     # Ir / 20000 = per step
//! valgrind --tool=callgrind --toggle-collect='*forecasts*' \
//!     target/release/examples/step_cost "ekf default" 20000     # Ir / 200 = per forecast
//! ```
use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_filters::{Filter, StateEstimator};
use wec_model::HydroTable;

/// The thread's time on a CPU, s (Linux: the first field of its schedstat).
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|t| t.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

#[inline(never)]
fn steps(f: &mut Filter, data: &[(f64, f64)], n: usize, u: &mut f64) {
    for k in 0..n {
        let (z, uu) = data[k % data.len()];
        f.predict(std::hint::black_box(*u));
        std::hint::black_box(f.update(z, 25.0));
        std::hint::black_box(f.estimate());
        *u = uu;
    }
}

/// One `ExcitationForecast`'s predictions (33 horizons, 0 to 8 s), `n` times.
#[inline(never)]
fn forecasts(f: &Filter, n: usize, mean: &mut [f64], var: &mut [f64]) {
    for _ in 0..n {
        f.forecast_into(std::hint::black_box(0.25), mean, var);
        std::hint::black_box(&mean);
    }
}

fn run(name: &str, mut f: Filter) {
    let mut args = std::env::args().skip(1);
    if let Some(a) = args.next()
        && !name.contains(&a)
    {
        return;
    }
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(400_000);
    let data: Vec<(f64, f64)> = (0..8192)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let z = 0.8 * (0.6 * t).sin() + 0.3 * (1.3 * t + 1.0).sin();
            let v = 0.48 * (0.6 * t).cos() + 0.39 * (1.3 * t + 1.0).cos();
            (z, -13_000.0 * v)
        })
        .collect();
    let mut u = 0.0;
    for &(z, uu) in &data {
        f.predict(u);
        f.update(z, f64::INFINITY);
        u = uu;
    }
    let t0 = cpu_s();
    steps(&mut f, &data, n, &mut u);
    println!(
        "{name:20} {:8.1} ns of CPU per step",
        (cpu_s() - t0) / n as f64 * 1e9
    );
    let (mut mean, mut var) = ([0.0; 33], [0.0; 33]);
    let m = (n / 100).max(1);
    let t0 = cpu_s();
    forecasts(&f, m, &mut mean, &mut var);
    println!(
        "{name:20} {:8.1} ns of CPU per forecast (33 horizons)",
        (cpu_s() - t0) / m as f64 * 1e9
    );
}

fn main() {
    let wec = WecConfig::default();
    let hydro = HydroTable::default();
    let rw = EstimatorConfig::random_walk();
    let est = EstimatorConfig::default();
    run(
        "ekf random-walk",
        Filter::new(FilterKind::Ekf, &wec, &hydro, &rw.ekf, 1e-3).unwrap(),
    );
    run(
        "kf random-walk",
        Filter::new(FilterKind::Kf, &wec, &hydro, &rw.kf, 1e-3).unwrap(),
    );
    run(
        "ekf default",
        Filter::new(FilterKind::Ekf, &wec, &hydro, &est.ekf, 1e-3).unwrap(),
    );
    run(
        "kf default",
        Filter::new(FilterKind::Kf, &wec, &hydro, &est.kf, 1e-3).unwrap(),
    );
}
