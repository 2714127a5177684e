//! Accuracy on the test-only surrogate plant (tests/common/surrogate.rs: the plant's sharp
//! friction, drag on v - v_f, sensor noise), shortened records scored after 30 s. A regression
//! guard for the tuning; the acceptance figures come from the real plant (`wec-sim`).

mod common;

use common::surrogate::{Scores, SeaOptions, run_and_score, simulate};
use wec_config::{EstimatorConfig, WecConfig};
use wec_filters::{Ekf, Kf};

fn scores(o: &SeaOptions) -> (Scores, Scores) {
    let wec = WecConfig::default();
    let est = EstimatorConfig::random_walk();
    let rec = simulate(&wec, o);
    let mut ekf = Ekf::new(&wec, &wec_model::HydroTable::default(), &est.ekf, o.ts_s).unwrap();
    let mut kf = Kf::new(&wec, &wec_model::HydroTable::default(), &est.kf, o.ts_s).unwrap();
    (
        run_and_score(&mut ekf, &rec, 30.0),
        run_and_score(&mut kf, &rec, 30.0),
    )
}

#[test]
fn ekf_beats_kf_and_the_paper_with_friction() {
    // (scenario, paper's EKF NMSE of f_ex, paper's EKF IED)
    for (o, nmse_paper, ied_paper) in [
        (SeaOptions::s1(330.0), 93.91, 24.68),
        (SeaOptions::s3(330.0), 87.88, 18.59),
    ] {
        let (e, k) = scores(&o);
        let name = format!("Hs {} Tp {}", o.hs_m, o.tp_s);
        assert!(e.nmse_f_ex > nmse_paper, "{name}: EKF {e:?}");
        assert!(e.nmse_v > 99.0, "{name}: EKF {e:?}");
        assert!(e.ied.abs() < ied_paper, "{name}: EKF {e:?}");
        assert!(e.nmse_f_ex > k.nmse_f_ex, "{name}: EKF {e:?} KF {k:?}");
        assert!(e.ied.abs() < k.ied.abs(), "{name}: EKF {e:?} KF {k:?}");
    }
}
