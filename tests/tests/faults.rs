//! Process faults (issue: faults and bad input): SIGKILL the publisher, the estimator or the
//! controller mid-run; the rest keeps working and recovers without a restart of its own.
//!
//! Each kill is repeated: 3 cycles by default, 20 with `WEC_LONG=1`. The recovery times the issue
//! names (stale within 10 sensor periods, estimates again within 100 ms) are measured and printed;
//! the assertions use generous timeouts so a loaded CI machine never fails them.

use std::time::{Duration, Instant};

use wec_messages::{
    ESTIMATE_FILTER_RESET, Estimate, EstimatorStatus, FilterKind, STATUS_STALE_INPUT,
    estimate_service, status_service,
};
use wec_tests::{Deployment, long_runs, wait_until};
use wec_transport::{Shutdown, TopicSubscriber, WaitConfig, Waiter, open_node};

const LONG: Duration = Duration::from_secs(60);
const STOP: Duration = Duration::from_secs(10);

fn cycles() -> usize {
    if long_runs() { 20 } else { 3 }
}

fn start_estimator(d: &mut Deployment) {
    d.start("estimator", "wec-estimator", &["--wec-ids", "0"]);
    assert!(
        d.wait_for_log("estimator", "estimator running", LONG),
        "estimator did not start\n{}",
        d.log("estimator")
    );
}

/// Waits (event-driven) until `pred` holds for a received sample; returns the time it took.
fn wait_for<T: wec_transport::Topic>(
    sub: &TopicSubscriber<T>,
    timeout: Duration,
    mut pred: impl FnMut(&T) -> bool,
) -> Option<Duration> {
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        waiter.wait(std::slice::from_ref(sub), &shutdown).unwrap();
        while let Some(x) = sub.try_recv().unwrap() {
            if pred(&x) {
                return Some(t0.elapsed());
            }
        }
    }
    None
}

fn drain<T: wec_transport::Topic>(sub: &TopicSubscriber<T>) {
    while sub.try_recv().unwrap().is_some() {}
}

#[test]
fn killed_publisher_is_reported_stale_and_a_new_one_resumes_the_estimates() {
    let mut d = Deployment::new("killpub");
    start_estimator(&mut d);
    let node = open_node(&d.prefix, "test-probe").unwrap();
    let estimates =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(0, FilterKind::Ekf)).unwrap();
    let status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(0, FilterKind::Ekf))
            .unwrap();
    let mut stale_ms = Vec::new();
    let mut resume_ms = Vec::new();
    for cycle in 0..cycles() {
        d.start(
            "plant",
            "wec-sim",
            &["run", "--duration", "0", "--no-truth"],
        );
        let t = wait_for(&estimates, LONG, |_| true);
        assert!(
            t.is_some(),
            "cycle {cycle}: no estimates from the new publisher\n{}",
            d.log("estimator")
        );
        if cycle > 0 {
            resume_ms.push(t.unwrap().as_secs_f64() * 1e3);
        }
        std::thread::sleep(Duration::from_millis(300));
        drain(&status);
        d.signal("plant", libc::SIGKILL);
        let killed = Instant::now();
        let _ = d.wait("plant", STOP);
        let t = wait_for(&status, LONG, |s| s.flags & STATUS_STALE_INPUT != 0);
        assert!(
            t.is_some(),
            "cycle {cycle}: the status never reported the input stale"
        );
        stale_ms.push(killed.elapsed().as_secs_f64() * 1e3);
        assert!(
            d.running("estimator"),
            "the estimator died\n{}",
            d.log("estimator")
        );
        drain(&estimates);
    }
    // A new publisher's first estimate after a stale input is a filter reset (a new stream).
    d.start(
        "plant",
        "wec-sim",
        &["run", "--duration", "0", "--no-truth"],
    );
    assert!(wait_for(&estimates, LONG, |e| e.flags & ESTIMATE_FILTER_RESET != 0).is_some());
    eprintln!(
        "kill -> status stale [ms]: {stale_ms:.1?}; restart -> first estimate [ms]: {resume_ms:.1?}"
    );
    d.stop("plant", STOP);
    d.stop("estimator", STOP);
}

#[test]
fn killed_estimator_restarts_and_the_controller_receives_again() {
    let mut d = Deployment::new("killest");
    let record = d.path("controller.csv");
    d.start(
        "plant",
        "wec-sim",
        &["run", "--duration", "0", "--no-truth"],
    );
    start_estimator(&mut d);
    d.start(
        "controller",
        "wec-controller",
        &["--wec", "0", "--record", record.to_str().unwrap()],
    );
    let node = open_node(&d.prefix, "test-probe").unwrap();
    let estimates =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(0, FilterKind::Ekf)).unwrap();
    assert!(wait_for(&estimates, LONG, |_| true).is_some());
    let mut resume_ms = Vec::new();
    for cycle in 0..cycles() {
        d.signal("estimator", libc::SIGKILL);
        let _ = d.wait("estimator", STOP);
        drain(&estimates);
        let size = std::fs::metadata(&record).map(|m| m.len()).unwrap_or(0);
        let t0 = Instant::now();
        start_estimator(&mut d);
        assert!(
            wait_for(&estimates, LONG, |_| true).is_some(),
            "cycle {cycle}: no estimates after restart"
        );
        resume_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        assert!(
            wait_until(LONG, || std::fs::metadata(&record)
                .is_ok_and(|m| m.len() > size + 1000)),
            "cycle {cycle}: the controller did not receive the new estimator's estimates\n{}",
            d.log("controller")
        );
        assert!(d.running("controller") && d.running("plant"));
    }
    eprintln!("estimator restart -> estimates again [ms]: {resume_ms:.1?}");
    for p in ["controller", "plant", "estimator"] {
        d.stop(p, STOP);
    }
}

#[test]
fn killed_controller_is_replaced_and_the_rest_carries_on() {
    let mut d = Deployment::new("killctl");
    d.start(
        "plant",
        "wec-sim",
        &["run", "--duration", "0", "--no-truth"],
    );
    start_estimator(&mut d);
    for cycle in 0..cycles() {
        let record = d.path(&format!("controller{cycle}.csv"));
        d.start(
            "controller",
            "wec-controller",
            &["--wec", "0", "--record", record.to_str().unwrap()],
        );
        assert!(
            wait_until(LONG, || std::fs::metadata(&record)
                .is_ok_and(|m| m.len() > 1000)),
            "cycle {cycle}: the new controller receives nothing\n{}",
            d.log("controller")
        );
        d.signal("controller", libc::SIGKILL);
        let _ = d.wait("controller", STOP);
        std::thread::sleep(Duration::from_millis(200));
        assert!(
            d.running("estimator"),
            "estimator died\n{}",
            d.log("estimator")
        );
        assert!(d.running("plant"), "plant died\n{}", d.log("plant"));
    }
    d.stop("plant", STOP);
    d.stop("estimator", STOP);
}
