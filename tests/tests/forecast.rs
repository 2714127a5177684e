//! The daemon publishes the f_ex forecast beside the estimates: one `ExcitationForecast` after
//! the first estimate and after every `[forecast] every_samples`-th (10) on
//! `wec/{id}/forecast/{filter}`, with the shipped horizons (0 to 8 s every 0.25 s), starting
//! from the estimate of the same sample (horizon 0 is that estimate's f_ex), the entries past
//! the count zero.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use wec_config::EstimatorConfig;
use wec_messages::{
    Estimate, ExcitationForecast, FORECAST_MAX_HORIZONS, FilterKind, estimate_service,
    forecast_service,
};
use wec_tests::Deployment;
use wec_transport::{Shutdown, TopicSubscriber, WaitConfig, Waitable, Waiter, open_node};

const LONG: Duration = Duration::from_secs(60);

#[test]
fn forecasts_follow_every_tenth_estimate_from_its_state() {
    let shipped = EstimatorConfig::default().forecast;
    let mut d = Deployment::new("forecast");
    d.start(
        "estimator",
        "wec-estimator",
        &["--wec-ids", "0", "--filter", "ekf"],
    );
    assert!(
        d.wait_for_log("estimator", "estimator running", LONG),
        "{}",
        d.log("estimator")
    );
    let node = open_node(&d.prefix, "forecast-check").unwrap();
    let estimates =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(0, FilterKind::Ekf)).unwrap();
    let forecasts =
        TopicSubscriber::<ExcitationForecast>::open(&node, &forecast_service(0, FilterKind::Ekf))
            .unwrap();
    d.start(
        "plant",
        "wec-sim",
        &["run", "--duration", "3", "--no-truth"],
    );
    let mut est: BTreeMap<u64, Estimate> = BTreeMap::new();
    let mut fc: Vec<ExcitationForecast> = Vec::new();
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let drain = |est: &mut BTreeMap<u64, Estimate>, fc: &mut Vec<ExcitationForecast>| {
        while let Some(e) = estimates.try_recv().unwrap() {
            est.insert(e.seq, e);
        }
        while let Some(f) = forecasts.try_recv().unwrap() {
            fc.push(f);
        }
    };
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline && d.running("plant") {
        let subs: [&dyn Waitable; 2] = [&estimates, &forecasts];
        waiter.wait(&subs, &shutdown).unwrap();
        drain(&mut est, &mut fc);
    }
    d.expect_success("plant", LONG);
    std::thread::sleep(Duration::from_millis(300));
    drain(&mut est, &mut fc);
    d.stop("estimator", Duration::from_secs(30));

    assert!(est.len() >= 2000, "{} estimates", est.len());
    let every = u64::from(shipped.every_samples);
    assert!(
        fc.len() as u64 >= est.len() as u64 / every - 1,
        "{} forecasts for {} estimates",
        fc.len(),
        est.len()
    );
    let first = *est.keys().next().unwrap();
    assert_eq!(fc[0].seq, first, "the first estimate has a forecast");
    for pair in fc.windows(2) {
        assert_eq!(
            pair[1].seq - pair[0].seq,
            every,
            "one per {every} estimates"
        );
    }
    let n = shipped.horizon_count();
    assert_eq!(n, 33);
    for f in &fc {
        assert_eq!(
            (f.wec_id, f.filter_kind(), f.horizon_count as usize),
            (0, Some(FilterKind::Ekf), n)
        );
        assert_eq!(f.horizon_step_s, shipped.horizon_step_s);
        let e = est
            .get(&f.seq)
            .unwrap_or_else(|| panic!("no estimate for the forecast of seq {}", f.seq));
        // Horizon 0 is the estimate itself; the forecast carries its sample and its flags.
        assert_eq!(f.f_ex_n[0], e.f_ex_n, "seq {}", f.seq);
        assert!(
            (f.var_f_ex_n2[0] - e.var_f_ex_n2).abs() <= 1e-9 * e.var_f_ex_n2,
            "seq {}: {} vs {}",
            f.seq,
            f.var_f_ex_n2[0],
            e.var_f_ex_n2
        );
        assert_eq!(
            (f.sample_time_ns, f.sensor_send_time_ns, f.flags),
            (e.sample_time_ns, e.sensor_send_time_ns, e.flags)
        );
        assert!(f.send_time_ns >= e.send_time_ns);
        assert!(f.f_ex_n[..n].iter().all(|x| x.is_finite()));
        assert!(
            f.var_f_ex_n2[..n]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
        );
        assert!(f.f_ex_n[n..FORECAST_MAX_HORIZONS].iter().all(|x| *x == 0.0));
        assert!(f.var_f_ex_n2[n..].iter().all(|x| *x == 0.0));
        // Uncertainty grows with the horizon: 8 s ahead is less certain than now.
        assert!(f.var_f_ex_n2[n - 1] > f.var_f_ex_n2[0], "seq {}", f.seq);
    }
}
