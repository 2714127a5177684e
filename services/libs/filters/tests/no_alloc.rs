//! One filter step allocates nothing: a counting global allocator around predict + update +
//! estimate + health of both filters (and the run-time `Filter` enum).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_filters::{Ekf, Filter, Kf, StateEstimator};

/// Counts the allocations of the current thread (the test harness's own threads do not count).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the thread-local may already be gone while a thread exits.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

fn steps_allocate<F: StateEstimator>(filter: &mut F) -> u64 {
    let before = allocations();
    let mut sink = 0.0;
    for k in 0..20_000 {
        let t = k as f64 * 1e-3;
        filter.predict(-13_000.0 * 0.4 * (0.6 * t).cos());
        let upd = filter.update(0.7 * (0.6 * t).sin(), 25.0);
        let e = filter.estimate();
        sink += e.excitation_force_n + upd.nis;
        if filter.health().is_err() {
            filter.reset();
        }
    }
    // A NaN input, the health check's error and a reset take no allocation either.
    filter.predict(f64::NAN);
    let err = filter.health();
    filter.reset();
    let _ = std::hint::black_box((sink, err));
    allocations() - before
}

#[test]
fn a_filter_step_allocates_nothing() {
    let wec = WecConfig::default();
    let est = EstimatorConfig::random_walk();
    let ts = wec.sensors.period_s;
    let mut ekf = Ekf::new(&wec, &wec_model::HydroTable::default(), &est.ekf, ts).unwrap();
    let mut kf = Kf::new(&wec, &wec_model::HydroTable::default(), &est.kf, ts).unwrap();
    let mut chosen = Filter::new(
        FilterKind::Ekf,
        &wec,
        &wec_model::HydroTable::default(),
        &est.ekf,
        ts,
    )
    .unwrap();
    // The counter itself works: a Vec allocates.
    let before = allocations();
    std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before);

    assert_eq!(steps_allocate(&mut ekf), 0, "EKF");
    assert_eq!(steps_allocate(&mut kf), 0, "KF");
    assert_eq!(steps_allocate(&mut chosen), 0, "Filter::Ekf");
    // The shipped filters: harmonic, the EKF with its friction scale, both adapting the noise.
    let shipped = EstimatorConfig::default();
    for kind in [FilterKind::Ekf, FilterKind::Kf] {
        let mut f = Filter::new(
            kind,
            &wec,
            &wec_model::HydroTable::default(),
            shipped.tuning(kind),
            ts,
        )
        .unwrap();
        assert!(shipped.tuning(kind).noise_adaptation.is_some());
        assert_eq!(steps_allocate(&mut f), 0, "shipped {kind:?}");
    }
    assert!(
        Filter::new(
            FilterKind::Ekf,
            &wec,
            &wec_model::HydroTable::default(),
            shipped.tuning(FilterKind::Ekf),
            ts,
        )
        .unwrap()
        .friction_scale()
        .is_some()
    );
}

/// The AR forecaster's per-sample update (decimated fits and solves included) and its forecast
/// written into an `ExcitationForecast` allocate nothing after construction.
#[test]
fn the_forecaster_allocates_nothing_per_sample_or_forecast() {
    use wec_config::ForecastMethod;
    use wec_filters::ExcitationForecaster;
    use wec_filters::channel::Channel;
    use wec_messages::{ExcitationForecast, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample};

    let wec = WecConfig::default();
    let est = EstimatorConfig::default();
    let ts = wec.sensors.period_s;
    let config = est.forecast.clone();
    assert_eq!(config.method, ForecastMethod::Autoregressive);
    let filter = Filter::new(
        FilterKind::Ekf,
        &wec,
        &wec_model::HydroTable::default(),
        est.tuning(FilterKind::Ekf),
        ts,
    )
    .unwrap();
    let mut channel = Channel::new(0, filter, est.input.clone());
    let mut forecaster = ExcitationForecaster::new(&config, ts).unwrap();
    let mut slot = ExcitationForecast::default();
    let n = config.horizon_count();
    let step = config.horizon_step_s;
    let before = allocations();
    let mut sink = 0.0;
    // The channel's estimates for 1 s (the filter step is slow in a debug build), then a
    // synthetic sea of estimates long enough for the AR model's fit (history and 2 p samples).
    for k in 0..1_000u64 {
        let t = k as f64 * ts;
        let w = 0.6;
        let s = SensorSample {
            seq: k,
            sample_time_ns: k * 1_000_000,
            send_time_ns: 0,
            z_m: 0.7 * (w * t).sin() + 0.2 * (1.1 * t).sin(),
            f_em_n: -13_000.0 * (0.7 * w * (w * t).cos() + 0.22 * (1.1 * t).cos()),
            wec_id: 0,
            flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        };
        if let Some(e) = channel.on_sample(&s, s.sample_time_ns) {
            forecaster.observe(e.seq, e.f_ex_n, e.var_f_ex_n2, e.flags);
            if k % 100 == 0 {
                channel.write_forecast_with(&mut forecaster, &e, step, n, &mut slot);
                sink += slot.f_ex_n[n - 1];
            }
        }
    }
    let last = channel.on_sample(
        &SensorSample {
            seq: 1_000,
            sample_time_ns: 1_000 * 1_000_000,
            send_time_ns: 0,
            z_m: 0.0,
            f_em_n: 0.0,
            wec_id: 0,
            flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        },
        1_000 * 1_000_000,
    );
    let last = last.unwrap();
    for k in 1_001..60_000u64 {
        let t = k as f64 * ts;
        let f = 3e5 * (0.62 * t).sin() + 1e5 * (0.9 * t + 1.0).cos();
        forecaster.observe(k, f, 1e8, 0);
        if k % 100 == 0 {
            channel.write_forecast_with(&mut forecaster, &last, step, n, &mut slot);
            sink += slot.f_ex_n[n - 1];
        }
    }
    let allocated = allocations() - before;
    std::hint::black_box(sink);
    match &forecaster {
        ExcitationForecaster::Autoregressive { model, .. } => {
            assert!(model.is_ready(), "the AR model was fitted and used");
        }
        ExcitationForecaster::Filter => panic!("the shipped method is autoregressive"),
    }
    assert_eq!(allocated, 0);
}
