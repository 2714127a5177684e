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

#[path = "../benches/common/heave_record.rs"]
mod heave_record;
use wec_filters::{Filter, StateEstimator};
use wec_model::HydroTable;

/// The thread's time on a CPU, s (Linux: the first field of its schedstat).
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|t| t.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

/// `n` steps; returns how many updates were applied (not gated).
#[inline(never)]
fn steps(f: &mut Filter, data: &[(f64, f64)], n: usize, u: &mut f64) -> usize {
    let mut applied = 0;
    for k in 0..n {
        let (z, uu) = data[k % data.len()];
        f.predict(std::hint::black_box(*u));
        applied += usize::from(std::hint::black_box(f.update(z, 25.0)).applied);
        std::hint::black_box(f.estimate());
        *u = uu;
    }
    applied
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
    let data = heave_record::heave_record();
    let mut u = 0.0;
    for &(z, uu) in &data {
        f.predict(u);
        f.update(z, f64::INFINITY);
        u = uu;
    }
    let t0 = cpu_s();
    let applied = steps(&mut f, &data, n, &mut u);
    println!(
        "{name:20} {:8.1} ns of CPU per step ({:.0} % of the updates applied)",
        (cpu_s() - t0) / n as f64 * 1e9,
        100.0 * applied as f64 / n as f64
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
