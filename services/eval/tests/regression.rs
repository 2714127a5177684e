//! Accuracy regression guard on the real plant: S1 and S3 over 120 s, scored after 30 s.
//!
//! Measured at the current tuning (config/estimator.toml, q_f = 4e10), percent:
//!
//! | 120 s | EKF NMSE f_ex | EKF NMSE v | EKF IED | KF NMSE f_ex | KF IED |
//! |---|---|---|---|---|---|
//! | S1 | 95.59 | 99.76 | 2.71 | 91.94 | 78.85 |
//! | S3 | 96.39 | 99.94 | -9.20 | 92.20 | 65.16 |
//!
//! (The full 630 s runs give S1 97.38 / 99.85 / 1.87, S3 96.13 / 99.94 / -8.97.) The thresholds
//! sit a few points below, so that a retuning that keeps the targets passes and a broken filter,
//! feed or metric does not.

use wec_config::{FilterKind, Scenario};
use wec_eval::run::{EvalSettings, run_scenarios};

#[test]
fn s1_and_s3_over_120_s() {
    let settings = EvalSettings::default()
        .with_duration_s(120.0)
        .with_transient_s(30.0);
    let scenarios = [
        Scenario::builtin("s1").unwrap(),
        Scenario::builtin("s3").unwrap(),
    ];
    let runs = run_scenarios(&scenarios, &settings, 2).unwrap();
    // (scenario, min EKF NMSE f_ex, max |EKF IED|)
    for (run, min_nmse_fex, max_abs_ied) in [(&runs[0], 93.0, 6.0), (&runs[1], 93.5, 13.0)] {
        let name = &run.scenario.name;
        let ekf = run.filter(FilterKind::Ekf).unwrap().scores;
        let kf = run.filter(FilterKind::Kf).unwrap().scores;
        assert_eq!(ekf.samples, 90_000, "{name}");
        assert!(ekf.nmse_fex >= min_nmse_fex, "{name}: EKF {ekf:?}");
        assert!(ekf.nmse_v >= 99.0, "{name}: EKF {ekf:?}");
        assert!(ekf.ied.abs() <= max_abs_ied, "{name}: EKF {ekf:?}");
        assert!(kf.nmse_fex >= 88.0, "{name}: KF {kf:?}");
        assert!(kf.nmse_v >= 99.0, "{name}: KF {kf:?}");
        // With friction the EKF's model is the better one.
        assert!(ekf.nmse_fex > kf.nmse_fex, "{name}: EKF {ekf:?} KF {kf:?}");
        assert!(
            ekf.ied.abs() < kf.ied.abs(),
            "{name}: EKF {ekf:?} KF {kf:?}"
        );
        for f in &run.filters {
            let c = f.counters;
            assert_eq!(
                (c.rejected, c.resets, c.dropped),
                (0, 0, 0),
                "{name}: {c:?}"
            );
            assert!(f.converged_at_s.is_some_and(|t| t < 30.0), "{name}: {f:?}");
        }
    }
}
