//! Accuracy regression guard on the real plant: S1 and S3 over 120 s, scored after 30 s.
//!
//! The thresholds were set for the paper-era random walk (S1 EKF 95.59 / 99.76 / 2.71 over
//! 120 s). The harmonic default clears the NMSE ones by a wide margin (S3 over 120 s: EKF NMSE
//! f_ex 99.8, NMSE v 99.99, converged at 4-6 s on the tuning records). The S1 IED bound is wider
//! than S3's since the EKF estimates the friction's scale (docs/model.md section 9.9): over the
//! first two minutes of S1's long waves (about 14 reversals in the 90 s scored) that estimate
//! is still a few percent off, and each percent of friction is about a percent of S1's incident
//! energy. This record's S1 IED was -13.3 % with the scale estimated and the oscillators spaced
//! equally, -5.2 % with the law held (-5.5 % and -1.4 % over 630 s); with the geometric spacing
//! (the shipped tuning since) it is 0.3 % in S1 and 19.1 % in S3 (1.4 % and 8.3 % over 630 s):
//! the smaller excitation q that spacing came with lags more while the oscillators' amplitudes
//! settle, and S3's first two minutes here are its worst (IED per 30 s window 24, 19, 16 %,
//! then 5 to 14 %; on the tuning records' first 120 s, S3's IED is -3.1 to 5.1 %). IED over
//! 90 s is no accuracy target (docs/model.md section 6.1: a millisecond of lag is 0.3 points in
//! S3); the bounds sit a few points beyond what the default gives, so that a retuning that
//! keeps the targets passes and a broken filter, feed or metric (which gives tens of percent
//! and NMSE in the eighties) does not.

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
    for (run, min_nmse_fex, max_abs_ied) in [(&runs[0], 93.0, 16.0), (&runs[1], 93.5, 24.0)] {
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
