//! On a noise-free plant that is exactly a filter's own model, both filters track f_ex closely.

mod common;

use common::{nmse_after, run, simulate_own_model};
use wec_config::{EstimatorConfig, WecConfig};
use wec_filters::{Ekf, Filter, FilterKind, Kf, StateEstimator};

#[test]
fn both_filters_track_f_ex_on_their_own_noise_free_model() {
    let cfg = WecConfig::default();
    let est = EstimatorConfig::random_walk();
    // At every supported rate: 1 kHz (default), 10 kHz and 100 Hz.
    for (ts, floor) in [(1e-3, 99.5), (1e-4, 99.5), (1e-2, 99.5)] {
        let duration = if ts < 1e-3 { 60.0 } else { 120.0 };

        let mut ekf = Ekf::new(&cfg, &wec_model::HydroTable::default(), &est.ekf, ts).unwrap();
        let rec = simulate_own_model(ekf.model(), ts, duration);
        let (f_hat, v_hat) = run(&mut ekf, &rec.z_m, &rec.f_em_n);
        let nf = nmse_after(&rec.f_ex_n, &f_hat, ts, 30.0);
        let nv = nmse_after(&rec.v_mps, &v_hat, ts, 30.0);
        println!("EKF at Ts = {ts}: NMSE of f_ex {nf:.3} %, of v {nv:.4} %");
        assert!(nf > floor, "EKF at Ts = {ts}: NMSE of f_ex {nf:.3} %");
        assert!(nv > 99.9, "EKF at Ts = {ts}: NMSE of v {nv:.3} %");
        assert!(!ekf.estimate().converging);

        let mut kf = Kf::new(&cfg, &wec_model::HydroTable::default(), &est.kf, ts).unwrap();
        let rec = simulate_own_model(kf.model(), ts, duration);
        let (f_hat, v_hat) = run(&mut kf, &rec.z_m, &rec.f_em_n);
        let nf = nmse_after(&rec.f_ex_n, &f_hat, ts, 30.0);
        let nv = nmse_after(&rec.v_mps, &v_hat, ts, 30.0);
        println!("KF at Ts = {ts}: NMSE of f_ex {nf:.3} %, of v {nv:.4} %");
        assert!(nf > floor, "KF at Ts = {ts}: NMSE of f_ex {nf:.3} %");
        assert!(nv > 99.9, "KF at Ts = {ts}: NMSE of v {nv:.3} %");
        assert!(!kf.estimate().converging);
    }
}

#[test]
fn filter_enum_runs_the_same_filter() {
    let cfg = WecConfig::default();
    let est = EstimatorConfig::random_walk();
    let ts = 1e-3;
    let mut ekf = Ekf::new(&cfg, &wec_model::HydroTable::default(), &est.ekf, ts).unwrap();
    let rec = simulate_own_model(ekf.model(), ts, 5.0);
    let (f_direct, _) = run(&mut ekf, &rec.z_m, &rec.f_em_n);
    let mut chosen = Filter::new(
        FilterKind::Ekf,
        &cfg,
        &wec_model::HydroTable::default(),
        &est.ekf,
        ts,
    )
    .unwrap();
    assert_eq!(chosen.kind(), FilterKind::Ekf);
    let (f_enum, _) = run(&mut chosen, &rec.z_m, &rec.f_em_n);
    assert_eq!(f_direct, f_enum);
    assert_eq!(chosen.state(), ekf.state());
    assert_eq!(chosen.covariance(), ekf.covariance());
    let kf = Filter::new(
        FilterKind::Kf,
        &cfg,
        &wec_model::HydroTable::default(),
        &est.kf,
        ts,
    )
    .unwrap();
    assert_eq!(kf.kind(), FilterKind::Kf);
    assert_eq!(kf.sample_period_s(), ts);
}
