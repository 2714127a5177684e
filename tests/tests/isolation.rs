//! Two deployments with different iceoryx2 prefixes on one machine do not see each other
//! (issue: faults and bad input, "Trust").

use std::time::Duration;

use wec_messages::{Estimate, EstimatorStatus, FilterKind, estimate_service, status_service};
use wec_tests::Deployment;
use wec_transport::{Shutdown, TopicSubscriber, WaitConfig, Waiter, open_node};

const LONG: Duration = Duration::from_secs(60);
const STOP: Duration = Duration::from_secs(10);

#[test]
fn deployments_with_different_prefixes_are_isolated() {
    // Deployment A runs a plant and an estimator; deployment B only an estimator, for the same
    // WEC id. B must receive nothing from A's plant; A works as usual.
    let mut a = Deployment::new("isoa");
    a.start("estimator", "wec-estimator", &["--wec-ids", "0"]);
    assert!(a.wait_for_log("estimator", "estimator running", LONG));
    let prefix_b = format!("{}b_", a.prefix.trim_end_matches('_'));
    a.start_with(
        "estimator-b",
        "wec-estimator",
        &["--wec-ids", "0", "--prefix", &prefix_b],
        false,
    );
    assert!(a.wait_for_log("estimator-b", "estimator running", LONG));

    let node_a = open_node(&a.prefix, "probe-a").unwrap();
    let node_b = open_node(&prefix_b, "probe-b").unwrap();
    let est_a =
        TopicSubscriber::<Estimate>::open(&node_a, &estimate_service(0, FilterKind::Ekf)).unwrap();
    let est_b =
        TopicSubscriber::<Estimate>::open(&node_b, &estimate_service(0, FilterKind::Ekf)).unwrap();
    let status_b =
        TopicSubscriber::<EstimatorStatus>::open(&node_b, &status_service(0, FilterKind::Ekf))
            .unwrap();
    a.start(
        "plant",
        "wec-sim",
        &["run", "--duration", "3", "--no-truth"],
    );
    a.expect_success("plant", LONG);

    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let mut got_a = 0;
    for _ in 0..20 {
        waiter
            .wait(std::slice::from_ref(&est_a), &shutdown)
            .unwrap();
        while est_a.try_recv().unwrap().is_some() {
            got_a += 1;
        }
    }
    assert!(got_a > 1000, "deployment A works: {got_a} estimates");
    assert!(
        est_b.try_recv().unwrap().is_none(),
        "deployment B saw A's samples"
    );
    // B's own heartbeat says it received nothing.
    std::thread::sleep(Duration::from_millis(1200));
    let mut last = None;
    while let Some(s) = status_b.try_recv().unwrap() {
        last = Some(s);
    }
    let s = last.expect("B's heartbeat");
    assert_eq!(s.received, 0, "{s:?}");
    a.stop("estimator-b", STOP);
    a.stop("estimator", STOP);
    drop((est_b, status_b, node_b));
    let _ = wec_transport::remove_prefix_files(&prefix_b);
}
