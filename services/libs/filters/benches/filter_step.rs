//! One filter step (predict + update) of the EKF and of the KF, in steady state on a
//! pseudo-random heave signal, and one forecast of f_ex at the shipped `[forecast]` horizons
//! (33: 0 to 8 s every 0.25 s), by the filter's own model and by the autoregressive forecaster
//! (with its update per estimate). `cargo bench -p wec-filters --bench filter_step`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use wec_config::estimator::{Excitation, HARMONIC_COMPONENTS};
use wec_config::{EstimatorConfig, WecConfig};
use wec_filters::{ArForecaster, ArParameters, Ekf, Filter, FilterKind, Kf, StateEstimator};
use wec_model::HydroTable;

#[path = "common/heave_record.rs"]
mod heave_record;

/// The heave record of [`heave_record`]: (z, f_em) at 1 kHz, every update applied.
fn samples() -> Vec<(f64, f64)> {
    heave_record::heave_record()
}

fn bench_step<F: StateEstimator>(c: &mut Criterion, name: &str, mut filter: F) {
    let data = samples();
    // Past the transient, so the step measured is the steady-state one.
    let mut u_prev = 0.0;
    for &(z, u) in &data {
        filter.predict(u_prev);
        filter.update(z, f64::INFINITY);
        u_prev = u;
    }
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (z, u) = data[k];
            k = (k + 1) % data.len();
            filter.predict(black_box(u_prev));
            let upd = filter.update(black_box(z), black_box(25.0));
            u_prev = u;
            black_box(upd)
        })
    });
}

fn filter_step(c: &mut Criterion) {
    let wec = WecConfig::default();
    let hydro = HydroTable::default();
    let ts = wec.sensors.period_s;
    let rw = EstimatorConfig::random_walk();
    bench_step(
        c,
        "ekf_step random-walk (predict+update)",
        Ekf::new(&wec, &hydro, &rw.ekf, ts).unwrap(),
    );
    bench_step(
        c,
        "kf_step random-walk (predict+update)",
        Kf::new(&wec, &hydro, &rw.kf, ts).unwrap(),
    );
    bench_step(
        c,
        "filter_enum ekf_step random-walk (predict+update)",
        Filter::new(FilterKind::Ekf, &wec, &hydro, &rw.ekf, ts).unwrap(),
    );
    // The shipped default (config/estimator.toml) and the harmonic model at each size.
    let est = EstimatorConfig::default();
    for kind in [FilterKind::Ekf, FilterKind::Kf] {
        let name = kind.as_str();
        bench_step(
            c,
            &format!("filter_enum {name}_step default (predict+update)"),
            Filter::new(kind, &wec, &hydro, est.tuning(kind), ts).unwrap(),
        );
        for n in HARMONIC_COMPONENTS {
            let mut t = est.tuning(kind).clone();
            if let Excitation::Harmonic(h) = &mut t.excitation {
                h.components = n;
            }
            bench_step(
                c,
                &format!("filter_enum {name}_step harmonic-{n} (predict+update)"),
                Filter::new(kind, &wec, &hydro, &t, ts).unwrap(),
            );
        }
    }
    // The default EKF with the friction law held (friction = "smooth": no friction scale state)
    // and with the configured noise held (no noise adaptation): what each costs.
    let mut held = est.ekf.clone();
    if let Some(n) = &mut held.nonlinear {
        n.friction = wec_config::estimator::FrictionModel::Smooth;
        (n.friction_scale_q_per_s, n.friction_scale_p0) = (None, None);
    }
    bench_step(
        c,
        "filter_enum ekf_step default, friction law held (predict+update)",
        Filter::new(FilterKind::Ekf, &wec, &hydro, &held, ts).unwrap(),
    );
    held.noise_adaptation = None;
    bench_step(
        c,
        "filter_enum ekf_step default, friction law and noise held (predict+update)",
        Filter::new(FilterKind::Ekf, &wec, &hydro, &held, ts).unwrap(),
    );
}

/// One `ExcitationForecast`'s worth of predictions from a filter in steady state.
fn forecast(c: &mut Criterion) {
    let wec = WecConfig::default();
    let hydro = HydroTable::default();
    let ts = wec.sensors.period_s;
    let est = EstimatorConfig::default();
    let n = est.forecast.horizon_count();
    let step = est.forecast.horizon_step_s;
    for kind in [FilterKind::Ekf, FilterKind::Kf] {
        let mut filter = Filter::new(kind, &wec, &hydro, est.tuning(kind), ts).unwrap();
        let mut u_prev = 0.0;
        for &(z, u) in &samples() {
            filter.predict(u_prev);
            filter.update(z, f64::INFINITY);
            u_prev = u;
        }
        let (mut mean, mut var) = (vec![0.0; n], vec![0.0; n]);
        c.bench_function(
            &format!("forecast {} default, {n} horizons", kind.as_str()),
            |b| {
                b.iter(|| {
                    filter.forecast_into(black_box(step), &mut mean, &mut var);
                    black_box(mean[n - 1])
                })
            },
        );
    }
}

/// The autoregressive forecaster (`[forecast] method = "autoregressive"`, the shipped
/// parameters): its update per estimate (amortised over the decimated fits and the solves,
/// which every run of consecutive samples includes), one decimated sample's fit, one solve,
/// and one forecast at the shipped horizons.
fn forecast_autoregressive(c: &mut Criterion) {
    let est = EstimatorConfig::default();
    let config = &est.forecast;
    let ts = WecConfig::default().sensors.period_s;
    let params = ArParameters::from_config(config);
    let sea = |k: u64| {
        let t = k as f64 * ts;
        3e5 * (0.62 * t).sin() + 1.5e5 * (0.81 * t + 1.1).cos() + 0.8e5 * (1.1 * t).sin()
    };
    let mut fc = ArForecaster::new(params, ts, config.horizon_max_s).unwrap();
    let warm = 120_000u64;
    for k in 0..warm {
        fc.push(k, sea(k), 1e8);
    }
    assert!(fc.is_ready());
    let mut k = warm;
    c.bench_function(
        &format!(
            "forecast autoregressive update per estimate (order {}, {} s, amortised)",
            params.order, params.sample_period_s
        ),
        |b| {
            b.iter(|| {
                fc.push(black_box(k), black_box(sea(k)), 1e8);
                k += 1;
            })
        },
    );
    // Every sample on the grid and a solve at each: the worst single update.
    let mut worst = ArForecaster::new(
        ArParameters {
            sample_period_s: ts,
            refit_period_s: 0.0,
            memory_s: params.memory_s.max(10.0 * params.order as f64 * ts),
            ..params
        },
        ts,
        config.horizon_max_s,
    )
    .unwrap();
    for k in 0..20_000u64 {
        worst.push(k, sea(k), 1e8);
    }
    let mut k = 20_000u64;
    c.bench_function(
        &format!(
            "forecast autoregressive update with fit and solve (order {}, worst sample)",
            params.order
        ),
        |b| {
            b.iter(|| {
                worst.push(black_box(k), black_box(sea(k)), 1e8);
                k += 1;
            })
        },
    );
    let n = config.horizon_count();
    let (mut mean, mut var) = (vec![0.0; n], vec![0.0; n]);
    let mut scratch = vec![0.0; fc.scratch_len()];
    c.bench_function(
        &format!(
            "forecast autoregressive (order {}), {n} horizons",
            params.order
        ),
        |b| {
            b.iter(|| {
                fc.forecast_into(
                    black_box(config.horizon_step_s),
                    &mut mean,
                    &mut var,
                    &mut scratch,
                );
                black_box(mean[n - 1])
            })
        },
    );
}

criterion_group!(benches, filter_step, forecast, forecast_autoregressive);

fn main() {
    println!(
        "filter_step: time per filter step (one predict + one update), on {}",
        wec_process::machine::describe()
    );
    benches();
    Criterion::default().configure_from_args().final_summary();
}
