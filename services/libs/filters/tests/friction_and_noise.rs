//! The shipped EKF's two online estimates of the device and its sensors, on the test-only
//! surrogate plant (tests/common/surrogate.rs): the friction scale follows a device whose
//! friction is not its data sheet's, and keeps that friction out of f_ex (and so out of the
//! incident energy); the sensor-noise scale follows sensors noisier than configured.

mod common;

use common::surrogate::{SeaOptions, run_and_score, simulate};
use wec_config::estimator::FrictionModel;
use wec_config::{EstimatorConfig, FilterKind, FilterTuning, WecConfig};
use wec_filters::{Filter, StateEstimator};
use wec_model::HydroTable;

fn ekf(wec: &WecConfig, tuning: &FilterTuning, ts_s: f64) -> Filter {
    Filter::new(FilterKind::Ekf, wec, &HydroTable::default(), tuning, ts_s).unwrap()
}

#[test]
fn the_friction_scale_follows_the_device_and_keeps_its_friction_out_of_f_ex() {
    let nominal = WecConfig::default();
    let shipped = EstimatorConfig::default().ekf;
    assert!(shipped.nonlinear.as_ref().unwrap().estimates_friction());
    // The device's law as it is, not estimated: the difference is booked to f_ex.
    let mut fixed = shipped.clone();
    let n = fixed.nonlinear.as_mut().unwrap();
    n.friction = FrictionModel::Smooth;
    n.friction_scale_q_per_s = None;
    n.friction_scale_p0 = None;
    for factor in [0.5, 1.5] {
        let mut device = nominal.clone();
        device.friction.normal_force_n *= factor;
        let o = SeaOptions::s3(240.0);
        let rec = simulate(&device, &o);
        let mut scaled = ekf(&nominal, &shipped, o.ts_s);
        let s = run_and_score(&mut scaled, &rec, 30.0);
        let (scale, var) = scaled
            .friction_scale()
            .expect("the shipped EKF estimates it");
        println!(
            "friction x{factor}: scale {scale:.3} (std {:.3}), {s:?}",
            var.sqrt()
        );
        assert!(
            (scale - factor).abs() < 0.15 * factor,
            "friction x{factor}: scale {scale}"
        );
        let mut held = ekf(&nominal, &fixed, o.ts_s);
        assert!(held.friction_scale().is_none());
        let h = run_and_score(&mut held, &rec, 30.0);
        println!("friction x{factor}, law held: {h:?}");
        assert!(s.ied.abs() < 10.0, "friction x{factor}: {s:?}");
        assert!(
            s.ied.abs() < 0.5 * h.ied.abs(),
            "friction x{factor}: estimated {s:?}, held {h:?}"
        );
        assert!(s.nmse_f_ex > h.nmse_f_ex, "{s:?} {h:?}");
        // A reset (a long gap in the data) keeps what was learnt of the device and its
        // sensors: the first sample after it starts from them.
        let lambda = scaled.noise_scale();
        scaled.reset();
        scaled.predict(0.0);
        scaled.update(rec.z_meas_m[0], f64::INFINITY);
        assert_eq!(scaled.friction_scale(), Some((scale, var)));
        assert_eq!(scaled.noise_scale(), lambda);
    }
}

#[test]
fn the_noise_scale_follows_the_sensors() {
    let nominal = WecConfig::default();
    let shipped = EstimatorConfig::default().ekf;
    for (factor, lo, hi) in [(1.0, 0.8, 1.25), (4.0, 12.0, 20.0)] {
        let mut device = nominal.clone();
        device.sensors.z_noise_std_m *= factor;
        device.sensors.f_em_noise_std_n *= factor;
        let o = SeaOptions::s1(150.0);
        let rec = simulate(&device, &o);
        let mut f = ekf(&nominal, &shipped, o.ts_s);
        let s = run_and_score(&mut f, &rec, 30.0);
        let scale = f.noise_scale();
        let (friction, _) = f.friction_scale().expect("the shipped EKF estimates it");
        println!(
            "sensor noise x{factor}: noise scale {scale:.2}, friction scale {friction:.3}, {s:?}"
        );
        assert!(
            (lo..=hi).contains(&scale),
            "sensor noise x{factor}: scale {scale} (variance x{})",
            factor * factor
        );
        assert!(s.nmse_f_ex > 97.0 && s.nmse_v > 99.0, "{s:?}");
        // the device is the data sheet's: its friction is not booked elsewhere
        assert!(
            (friction - 1.0).abs() < 0.15,
            "noise x{factor}: friction scale {friction}"
        );
    }
    // Without adaptation the scale stays 1.
    let mut held = shipped.clone();
    held.noise_adaptation = None;
    assert_eq!(ekf(&nominal, &held, 1e-3).noise_scale(), 1.0);
}
