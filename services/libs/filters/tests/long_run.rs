//! Filter health over 10^7 steps (issue: faults and bad input, "Filter health"): through the
//! daemon's channel, P stays exactly symmetric and positive definite and nothing resets; and a
//! filter whose state has gone non-finite is reset and flagged by the channel, never published.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_filters::channel::Channel;
use wec_filters::{Filter, StateEstimator};
use wec_messages::{ESTIMATE_FILTER_RESET, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample};

const TS_NS: u64 = 1_000_000;

fn channel(choice: FilterKind) -> Channel {
    let (wec, est) = (WecConfig::default(), EstimatorConfig::default());
    let filter = Filter::new(
        choice,
        &wec,
        &wec_model::HydroTable::default(),
        est.tuning(choice),
        1e-3,
    )
    .unwrap();
    Channel::new(0, filter, est.input)
}

/// A heaving buoy of three wave components with the sensors' noise: z (1 mm) and f_em (500 N,
/// a 13 kN s/m damper).
fn sample(k: u64, noise_z: f64, noise_f: f64) -> SensorSample {
    let t = k as f64 * 1e-3;
    let comps = [(0.8, 0.48, 0.0), (0.4, 0.9, 1.0), (0.15, 1.6, 2.0)];
    let (mut z, mut v) = (0.0, 0.0);
    for (a, w, p) in comps {
        z += a * (w * t + p).sin();
        v += a * w * (w * t + p).cos();
    }
    SensorSample {
        seq: k,
        sample_time_ns: k * TS_NS,
        send_time_ns: 0,
        z_m: z + noise_z,
        f_em_n: -13_000.0 * v + noise_f,
        wec_id: 0,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
    }
}

#[test]
fn ten_million_steps_keep_the_covariance_symmetric_positive_definite() {
    const STEPS: u64 = 10_000_000;
    for choice in [FilterKind::Ekf, FilterKind::Kf] {
        let mut ch = channel(choice);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (nz, nf) = (
            Normal::new(0.0, 1e-3).unwrap(),
            Normal::new(0.0, 500.0).unwrap(),
        );
        for k in 0..STEPS {
            let s = sample(k, nz.sample(&mut rng), nf.sample(&mut rng));
            let e = ch.on_sample(&s, k * TS_NS).expect("an estimate per sample");
            if k % 100_000 == 0 || k == STEPS - 1 {
                let f = ch.filter();
                assert!(
                    f.covariance_is_symmetric(),
                    "{choice:?}: P not symmetric at step {k}"
                );
                assert!(
                    f.covariance_is_positive_definite(),
                    "{choice:?}: P not positive definite at step {k}"
                );
                assert!(
                    f.health().is_ok(),
                    "{choice:?} at step {k}: {:?}",
                    f.health()
                );
                assert!(e.f_ex_n.is_finite() && e.var_f_ex_n2 > 0.0);
            }
        }
        let c = ch.counters();
        assert_eq!(
            (c.used, c.resets, c.rejected, c.dropped),
            (STEPS, 0, 0, 0),
            "{choice:?}: {c:?}"
        );
    }
}

#[test]
fn a_non_finite_state_is_reset_flagged_and_never_published() {
    for choice in [FilterKind::Ekf, FilterKind::Kf] {
        let (wec, est) = (WecConfig::default(), EstimatorConfig::default());
        let mut filter = Filter::new(
            choice,
            &wec,
            &wec_model::HydroTable::default(),
            est.tuning(choice),
            1e-3,
        )
        .unwrap();
        // Corrupt the filter the only way its interface allows: a non-finite input.
        filter.update(0.0, f64::INFINITY);
        filter.predict(f64::NAN);
        assert!(filter.health().is_err());
        let mut ch = Channel::new(0, filter, est.input);
        let e = ch.on_sample(&sample(0, 0.0, 0.0), 0).unwrap();
        assert_ne!(
            e.flags & ESTIMATE_FILTER_RESET,
            0,
            "{choice:?}: reset flagged"
        );
        assert!(
            e.is_finite(),
            "{choice:?}: non-finite value published: {e:?}"
        );
        assert_eq!(ch.counters().resets, 1);
        assert!(ch.filter().health().is_ok());
        // And it works on from there.
        for k in 1..2000 {
            let e = ch.on_sample(&sample(k, 0.0, 0.0), k * TS_NS).unwrap();
            assert_eq!(e.flags & ESTIMATE_FILTER_RESET, 0);
        }
    }
}
