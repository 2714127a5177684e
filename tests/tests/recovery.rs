//! After a bad stretch of input the filter recovers (issue: faults and bad input): over the
//! following minute its NMSE is within one point of a clean run's. The plant and the daemon's
//! channel (input guard + filter) run in-process, sample by sample, exactly as the daemon runs
//! them.

use wec_config::{EstimatorConfig, FilterKind, Scenario, WecConfig};

use wec_filters::channel::Channel;
use wec_filters::{Filter, metrics::nmse};
use wec_messages::{ESTIMATE_FILTER_RESET, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample};
use wec_model::HydroTable;
use wec_plant::Plant;

const TS_NS: u64 = 1_000_000;
const BAD_TO: u64 = 70_000; // 70 s: the bad stretch ends here
const SCORE_TO: u64 = 130_000; // the minute after the bad stretch

/// What happens to sample k in the bad stretch.
type Corrupt = fn(u64, &mut SensorSample) -> Option<()>;

/// Runs S1 through a channel; `corrupt` may alter or drop (None) the samples of the bad stretch.
/// Returns NMSE of f_ex and v over the minute after it, and whether a reset was flagged.
fn run(choice: FilterKind, bad_from: u64, corrupt: Option<Corrupt>) -> (f64, f64, bool) {
    let wec = WecConfig::default();
    let est = EstimatorConfig::default();
    let scenario = Scenario::builtin("s1").unwrap();
    let mut plant = Plant::new(&wec, &scenario, &HydroTable::default()).unwrap();
    let filter = Filter::new(
        choice,
        &wec,
        &wec_model::HydroTable::default(),
        est.tuning(choice),
        wec.sensors.period_s,
    )
    .unwrap();
    let mut ch = Channel::new(0, filter, est.input.clone());
    let (mut f, mut fh, mut v, mut vh) = (vec![], vec![], vec![], vec![]);
    let mut reset = false;
    for k in 0..SCORE_TO {
        let p = plant.step();
        let mut s = SensorSample {
            seq: p.seq,
            sample_time_ns: p.seq * TS_NS,
            send_time_ns: 0,
            z_m: p.sensors.z_m,
            f_em_n: p.sensors.f_em_n,
            wec_id: 0,
            flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        };
        if let Some(c) = corrupt
            && (bad_from..BAD_TO).contains(&k)
            && c(k, &mut s).is_none()
        {
            continue;
        }
        let Some(e) = ch.on_sample(&s, k * TS_NS) else {
            continue;
        };
        reset |= e.flags & ESTIMATE_FILTER_RESET != 0;
        assert!(e.is_finite(), "non-finite estimate at sample {k}");
        if k >= BAD_TO && e.seq == p.seq {
            f.push(p.truth.f_ex_n);
            fh.push(e.f_ex_n);
            v.push(p.truth.v_mps);
            vh.push(e.v_mps);
        }
    }
    assert!(ch.counters().add_up(), "{:?}", ch.counters());
    (nmse(&f, &fh), nmse(&v, &vh), reset)
}

/// The bad stretch runs from `bad_from_s` to 70 s; the score covers 70 s to 130 s.
fn check(name: &str, bad_from_s: u64, corrupt: Corrupt, expect_reset: bool) {
    let bad_from = bad_from_s * 1000;
    for choice in [FilterKind::Ekf, FilterKind::Kf] {
        let (clean_f, clean_v, _) = run(choice, bad_from, None);
        let (bad_f, bad_v, reset) = run(choice, bad_from, Some(corrupt));
        eprintln!(
            "{name} {choice:?}: NMSE f_ex {bad_f:.2} (clean {clean_f:.2}), v {bad_v:.2} (clean {clean_v:.2})"
        );
        assert!(
            bad_f >= clean_f - 1.0,
            "{name} {choice:?}: f_ex {bad_f:.2} vs clean {clean_f:.2}"
        );
        assert!(
            bad_v >= clean_v - 1.0,
            "{name} {choice:?}: v {bad_v:.2} vs clean {clean_v:.2}"
        );
        assert_eq!(reset, expect_reset, "{name} {choice:?}: reset flag");
    }
}

#[test]
fn recovers_after_non_finite_and_absurd_values() {
    check(
        "garbage values",
        60,
        |k, s| {
            match k % 5 {
                0 => s.z_m = f64::NAN,
                1 => s.f_em_n = f64::INFINITY,
                2 => s.z_m = 1e300,
                3 => s.f_em_n = -1e9,
                _ => s.z_m = -f64::INFINITY,
            }
            Some(())
        },
        false,
    );
}

#[test]
fn recovers_after_spikes_duplicates_and_reordering() {
    check(
        "spikes and reordering",
        60,
        |k, s| {
            match k % 7 {
                0 => s.z_m += 3.0,                    // a physically possible but wrong jump
                1 => s.seq = s.seq.saturating_sub(1), // duplicate
                2 => s.seq = s.seq.saturating_sub(5), // reordered
                3 => s.sample_time_ns = 0,            // time going backwards
                4 => s.wec_id = 9,                    // another WEC's sample
                _ => {}
            }
            Some(())
        },
        false,
    );
}

#[test]
fn recovers_after_a_short_gap_and_resets_after_a_long_one() {
    // 5 s missing (5,000 samples, within the configured limit of 10,000): predicted through.
    check("5 s gap", 65, |_, _| None, false);
    // 15 s missing, beyond the limit: the filter resets (flagged) and converges again.
    check("15 s gap", 55, |_, _| None, true);
}
