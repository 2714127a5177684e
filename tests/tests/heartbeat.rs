//! The heartbeat says what a client can check: `proc_p50_ns`/`proc_p99_ns` of each status
//! message are percentiles of exactly `send_time_ns - receive_time_ns` of the estimates the
//! daemon sent since the previous heartbeat; `sample_period_ns` states the deployment's rate.

use std::time::{Duration, Instant};

use wec_messages::{Estimate, EstimatorStatus, FilterKind, estimate_service, status_service};
use wec_tests::Deployment;
use wec_transport::{Shutdown, TopicSubscriber, WaitConfig, Waitable, Waiter, open_node};

const LONG: Duration = Duration::from_secs(60);

/// The value at quantile `q` of `sorted` (nearest rank).
fn at(sorted: &[u64], q: f64) -> u64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

#[test]
fn heartbeat_processing_percentiles_are_those_of_the_estimates() {
    let mut d = Deployment::new("heartbeat");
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
    let node = open_node(&d.prefix, "heartbeat-check").unwrap();
    let estimates =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(0, FilterKind::Ekf)).unwrap();
    let status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(0, FilterKind::Ekf))
            .unwrap();
    d.start(
        "plant",
        "wec-sim",
        &["run", "--duration", "6", "--no-truth"],
    );

    let mut est: Vec<(u64, u64)> = Vec::new(); // (send_time_ns, send - receive)
    let mut beats: Vec<EstimatorStatus> = Vec::new();
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline && d.running("plant") {
        let subs: [&dyn Waitable; 2] = [&estimates, &status];
        waiter.wait(&subs, &shutdown).unwrap();
        while let Some(e) = estimates.try_recv().unwrap() {
            est.push((
                e.send_time_ns,
                e.send_time_ns.saturating_sub(e.receive_time_ns),
            ));
        }
        while let Some(s) = status.try_recv().unwrap() {
            beats.push(s);
        }
    }
    d.expect_success("plant", LONG);
    d.stop("estimator", Duration::from_secs(30));
    while let Some(s) = status.try_recv().unwrap() {
        beats.push(s);
    }
    while let Some(e) = estimates.try_recv().unwrap() {
        est.push((
            e.send_time_ns,
            e.send_time_ns.saturating_sub(e.receive_time_ns),
        ));
    }
    assert!(est.len() > 3000, "{} estimates", est.len());
    // The heartbeat states the deployment's sample rate (the shipped wec.toml: 1 kHz).
    assert!(
        beats.iter().all(|b| b.sample_period_ns == 1_000_000),
        "{:?}",
        beats.iter().map(|b| b.sample_period_ns).collect::<Vec<_>>()
    );

    // Every heartbeat covers the estimates sent after the previous one and before its own send.
    let mut checked = 0;
    for pair in beats.windows(2) {
        let (from, to) = (pair[0].send_time_ns, pair[1].send_time_ns);
        let mut window: Vec<u64> = est
            .iter()
            .filter(|(t, _)| *t > from && *t <= to)
            .map(|(_, p)| *p)
            .collect();
        if window.len() < 100 {
            continue;
        }
        window.sort_unstable();
        let hb = &pair[1];
        // The heartbeat's histogram keeps 2 significant digits
        // (`wec_process::latency::heartbeat_histogram`: a bucket is at most 1/128 of its
        // values, and a percentile is reported at its bucket's top): allow 1/64 and 2 ns, and
        // the ranks around.
        let tol = |x: u64| x / 64 + 2;
        for (name, value, q) in [("p50", hb.proc_p50_ns, 0.5), ("p99", hb.proc_p99_ns, 0.99)] {
            let lo = at(&window, q - 0.02);
            let hi = at(&window, (q + 0.02).min(1.0));
            assert!(
                value + tol(lo) >= lo && value <= hi + tol(hi),
                "heartbeat {name} {value} ns, the estimates' {name} between {lo} and {hi} ns \
                 ({} estimates)",
                window.len()
            );
        }
        assert!(hb.proc_max_ns + tol(window[window.len() - 1]) >= window[window.len() - 1]);
        checked += 1;
    }
    assert!(
        checked >= 3,
        "only {checked} heartbeat periods had estimates"
    );
}
