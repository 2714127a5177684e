//! Long runs keep P symmetric positive definite; non-finite inputs are caught; the gate,
//! initialisation, reset and converging flag behave as documented.

mod common;

use common::surrogate::{SeaOptions, simulate};
use wec_config::{EstimatorConfig, FilterKind, FilterTuning, WecConfig};
use wec_filters::{BuildError, Filter, HealthError, StateEstimator, Z};

/// Both filters with the shipped (harmonic) tuning and with the random walk.
fn filters() -> Vec<Filter> {
    tuned_filters().into_iter().map(|(f, _)| f).collect()
}

/// As [`filters`], each with the tuning it was built from (the two configurations' converging
/// thresholds differ).
fn tuned_filters() -> Vec<(Filter, FilterTuning)> {
    let wec = WecConfig::default();
    let mut out = Vec::new();
    for est in [EstimatorConfig::default(), EstimatorConfig::random_walk()] {
        for c in [FilterKind::Ekf, FilterKind::Kf] {
            let tuning = est.tuning(c).clone();
            let filter =
                Filter::new(c, &wec, &wec_model::HydroTable::default(), &tuning, 1e-3).unwrap();
            out.push((filter, tuning));
        }
    }
    out
}

#[test]
fn covariance_stays_symmetric_positive_definite_over_a_long_run() {
    let wec = WecConfig::default();
    let rec = simulate(&wec, &SeaOptions::s3(600.0));
    for mut f in filters() {
        let mut u_prev = 0.0;
        for (k, (&z, &u)) in rec.z_meas_m.iter().zip(&rec.f_em_meas_n).enumerate() {
            f.predict(u_prev);
            f.update(z, 25.0);
            u_prev = u;
            assert!(
                f.covariance_is_symmetric(),
                "{:?}: P not symmetric at k = {k}",
                f.kind()
            );
            if k % 1000 == 0 {
                assert!(
                    f.health().is_ok(),
                    "{:?} at k = {k}: {:?}",
                    f.kind(),
                    f.health()
                );
                assert!(
                    f.covariance_is_positive_definite(),
                    "{:?}: P not positive definite at k = {k}",
                    f.kind()
                );
            }
        }
        assert!(f.covariance_is_positive_definite());
        assert!(!f.estimate().converging);
    }
}

#[test]
fn health_check_catches_non_finite_input_and_reset_recovers() {
    for mut f in filters() {
        f.update(0.1, f64::INFINITY);
        f.predict(0.0);
        f.update(0.1, f64::INFINITY);
        assert!(f.health().is_ok());
        f.predict(f64::NAN);
        let e = f.health().unwrap_err();
        assert!(
            matches!(e, HealthError::NonFiniteState { .. }),
            "{:?}: {e}",
            f.kind()
        );
        assert!(e.to_string().contains("is not finite"), "{e}");
        f.reset();
        assert!(f.health().is_ok());
        assert_eq!(f.state().iter().copied().sum::<f64>(), 0.0);

        // An infinite force drives the EKF's Jacobian (drag slope) and so P to non-finite
        // values too; the KF's state alone goes. Either way the check fails.
        f.update(0.1, f64::INFINITY);
        f.predict(f64::INFINITY);
        f.predict(0.0);
        assert!(f.health().is_err(), "{:?}", f.kind());
        f.reset();
    }
}

#[test]
fn non_finite_measurement_is_not_applied() {
    for mut f in filters() {
        // Before initialisation: not used, still uninitialised.
        let u = f.update(f64::NAN, f64::INFINITY);
        assert!(!u.applied);
        f.predict(0.0);
        let u = f.update(0.2, f64::INFINITY);
        assert!(u.applied);
        assert_eq!(f.state()[Z], 0.2, "the first sample initialises z");
        f.predict(0.0);
        let before = f.state().to_vec();
        let u = f.update(f64::NAN, f64::INFINITY);
        assert!(!u.applied && u.nis.is_nan());
        assert_eq!(f.state(), &before[..]);
        assert!(f.health().is_ok());
    }
}

#[test]
fn gate_skips_outliers_and_reports_the_innovation() {
    let wec = WecConfig::default();
    let rec = simulate(&wec, &SeaOptions::s1(40.0));
    for mut f in filters() {
        let mut u_prev = 0.0;
        let mut rejected = 0;
        let mut nis_sum = 0.0;
        let mut n = 0;
        for (k, (&z, &u)) in rec.z_meas_m.iter().zip(&rec.f_em_meas_n).enumerate() {
            f.predict(u_prev);
            // A 0.5 m spike every 5 s.
            let spike = k > 0 && k % 5000 == 0;
            let upd = f.update(if spike { z + 0.5 } else { z }, 25.0);
            if spike {
                assert!(!upd.applied, "{:?}: spike at k = {k} applied", f.kind());
                assert!(upd.nis > 25.0 && upd.innovation_m > 0.4);
                rejected += 1;
            } else if k > 10_000 {
                nis_sum += upd.nis;
                n += 1;
            }
            u_prev = u;
        }
        assert_eq!(rejected, 7);
        // The NIS is of order one (chi-square 1 dof has mean 1): the filter is roughly consistent
        // for the z channel on this plant.
        let mean_nis = nis_sum / n as f64;
        assert!(
            (0.3..3.0).contains(&mean_nis),
            "{:?}: mean NIS {mean_nis}",
            f.kind()
        );
    }
}

#[test]
fn converging_flag_until_f_ex_variance_settles_and_again_after_reset() {
    let wec = WecConfig::default();
    let rec = simulate(&wec, &SeaOptions::s1(20.0));
    for (mut f, tuning) in tuned_filters() {
        let tuning = &tuning;
        assert!(f.estimate().converging);
        let mut u_prev = 0.0;
        let mut settled_at = None;
        for (k, (&z, &u)) in rec.z_meas_m.iter().zip(&rec.f_em_meas_n).enumerate() {
            f.predict(u_prev);
            f.update(z, f64::INFINITY);
            u_prev = u;
            let e = f.estimate();
            if !e.converging && settled_at.is_none() {
                settled_at = Some(k);
                assert!(e.excitation_force_var_n2.sqrt() < tuning.converged_std_f_ex_n);
            }
            if settled_at.is_some() {
                assert!(!e.converging, "the flag latches");
            }
        }
        let k = settled_at.expect("settles within 20 s");
        let t = k as f64 * 1e-3;
        assert!(
            t >= tuning.settle_window_s && t < 10.0,
            "{:?} settled at {t} s",
            f.kind()
        );
        f.reset();
        assert!(f.estimate().converging);
        let fresh = Filter::new(
            f.kind(),
            &WecConfig::default(),
            &wec_model::HydroTable::default(),
            tuning,
            1e-3,
        )
        .unwrap();
        assert_eq!(
            f.estimate().excitation_force_var_n2,
            fresh.estimate().excitation_force_var_n2
        );
    }
}

#[test]
fn construction_rejects_bad_period_and_tuning() {
    let wec = WecConfig::default();
    let mut t = EstimatorConfig::random_walk().ekf;
    for ts in [0.0, -1e-3, f64::NAN, 1.0, 1e-6] {
        let e = Filter::new(
            FilterKind::Ekf,
            &wec,
            &wec_model::HydroTable::default(),
            &t,
            ts,
        )
        .unwrap_err();
        assert!(matches!(e, BuildError::SamplePeriod { .. }), "{e}");
    }
    t.q_qr_per_s = -1.0;
    let e = Filter::new(
        FilterKind::Kf,
        &wec,
        &wec_model::HydroTable::default(),
        &t,
        1e-3,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "filter tuning: `q_qr_per_s` = -1: must be a finite number > 0"
    );
}
