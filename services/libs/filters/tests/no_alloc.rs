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
}
