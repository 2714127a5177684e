//! A wave farm through one daemon (issue: a wave farm, "many WECs per wake-up"): the plant
//! serving many WECs notifies one tick per period, the daemon spread over threads wakes once per
//! tick, drains every WEC and notifies the estimates' tick; a reader of every WEC waits on that
//! tick alone, and a client of one WEC still listens on its own topic. A publisher that sends no
//! tick is served with `--wake per-topic`. With `--topic-events off` a client of one WEC
//! follows the estimates' tick instead.
//!
//! Nothing is timed: the tests count estimates per WEC and sequence number.

use std::time::{Duration, Instant};

use wec_messages::{
    ESTIMATES_TICK_SERVICE, Estimate, EstimatorStatus, FilterKind, SENSOR_F_EM_VALID,
    SENSOR_Z_VALID, SensorSample, estimate_service, sensors_service, status_service,
};
use wec_tests::{Deployment, start_estimator, wait_until};
use wec_transport::{
    Shutdown, TickGroup, TopicPublisher, TopicSubscriber, WaitConfig, Waitable, Waiter,
    monotonic_ns, open_node, sleep_until_monotonic_ns,
};

const LONG: Duration = Duration::from_secs(120);
const STOP: Duration = Duration::from_secs(10);

/// Per WEC, how often each sequence number was seen.
struct Tally(Vec<Vec<u32>>);

impl Tally {
    fn new(wecs: usize, seqs: usize) -> Self {
        Self(vec![vec![0; seqs]; wecs])
    }
    fn add(&mut self, w: usize, e: &Estimate) {
        assert_eq!(e.wec_id as usize, w, "an estimate on another WEC's topic");
        let slot = &mut self.0[w][e.seq as usize];
        *slot += 1;
    }
    fn total(&self) -> usize {
        self.0.iter().flatten().map(|&c| c as usize).sum()
    }
    /// (WEC, lost, duplicated) of the first WEC that lost or duplicated a sample of `0..n`.
    fn first_bad(&self, n: usize) -> Option<(usize, usize, usize)> {
        self.0.iter().enumerate().find_map(|(w, c)| {
            let lost = c[..n].iter().filter(|&&c| c == 0).count();
            let dup = c[..n].iter().filter(|&&c| c > 1).count();
            (lost + dup > 0).then_some((w, lost, dup))
        })
    }
}

#[test]
fn forty_wecs_on_two_threads_reach_a_tick_reader_and_a_one_wec_client_without_loss() {
    const WECS: usize = 40;
    const SECONDS: usize = 5;
    let n = SECONDS * 1000;
    let mut d = Deployment::new("farm40");
    start_estimator(&mut d, &["--wec-ids", "..40", "--threads", "2"]);
    let log = d.log("estimator");
    assert!(log.contains("threads=2"), "{log}");
    let node = open_node(&d.prefix, "test-farm-reader").unwrap();
    // the farm's reader: every WEC, woken by the estimates' tick
    let names: Vec<String> = (0..WECS as u32)
        .map(|id| estimate_service(id, FilterKind::Ekf))
        .collect();
    let group = TickGroup::<Estimate>::open(&node, ESTIMATES_TICK_SERVICE, &names).unwrap();
    // a controller of WEC 7 alone, on that topic's own notifications
    let one =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(7, FilterKind::Ekf)).unwrap();
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s3",
            "--wec-count",
            "40",
            "--duration",
            &SECONDS.to_string(),
            "--no-truth",
        ],
    );
    let mut farm = Tally::new(WECS, n + 10);
    let mut single = Tally::new(1, n + 10);
    let waitables: [&dyn Waitable; 2] = [&group, &one];
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let mut waiter = waiter.attach(&waitables).unwrap();
    let shutdown = Shutdown::new();
    let mut plant_done_at = None;
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline {
        waiter.wait(&shutdown).unwrap();
        for (w, sub) in group.subscribers().iter().enumerate() {
            while let Some(e) = sub.try_recv().unwrap() {
                farm.add(w, &e);
            }
        }
        while let Some(e) = one.try_recv().unwrap() {
            assert_eq!(e.wec_id, 7);
            single.0[0][e.seq as usize] += 1;
        }
        if plant_done_at.is_none() && !d.running("plant") {
            plant_done_at = Some(Instant::now());
        }
        if plant_done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(500)) {
            break;
        }
    }
    d.expect_success("plant", STOP);
    d.stop("estimator", STOP);
    assert_eq!(
        farm.first_bad(n),
        None,
        "(WEC, lost, duplicated) at the farm reader"
    );
    assert_eq!(farm.total(), WECS * n, "one estimate per sample");
    assert_eq!(
        single.first_bad(n),
        None,
        "(_, lost, duplicated) at WEC 7's client"
    );
    let log = d.log("estimator");
    assert!(
        log.matches("estimator thread stopped").count() == 2,
        "both threads stop cleanly\n{log}"
    );
}

/// A third-party publisher that sends no tick: 3 WECs, `n` samples each at 1 kHz.
fn publish_without_tick(prefix: &str, n: u64) {
    let node = open_node(prefix, "test-untick-pub").unwrap();
    let pubs: Vec<_> = (0..3)
        .map(|id| TopicPublisher::<SensorSample>::open(&node, &sensors_service(id)).unwrap())
        .collect();
    let start = monotonic_ns();
    for k in 0..n {
        sleep_until_monotonic_ns(start + k * 1_000_000);
        for (id, p) in (0u32..).zip(&pubs) {
            p.send_with(|s| {
                *s = SensorSample {
                    seq: k,
                    sample_time_ns: k * 1_000_000,
                    z_m: 0.01 * (k as f64 * 1e-3).sin(),
                    f_em_n: 0.0,
                    wec_id: id,
                    flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
                    ..SensorSample::default()
                };
                s.send_time_ns = monotonic_ns();
            })
            .unwrap();
        }
    }
    // keep the publishers until the daemon has taken the last samples
    std::thread::sleep(Duration::from_millis(500));
}

#[test]
fn a_publisher_without_the_tick_is_served_per_topic_and_still_read_at_the_timeout() {
    const N: u64 = 1000;
    for wake in ["per-topic", "tick"] {
        let mut d = Deployment::new("untick");
        start_estimator(&mut d, &["--wec-ids", "..3", "--wake", wake]);
        let node = open_node(&d.prefix, "test-untick-reader").unwrap();
        let subs: Vec<_> = (0..3)
            .map(|id| {
                TopicSubscriber::<Estimate>::open(&node, &estimate_service(id, FilterKind::Ekf))
                    .unwrap()
            })
            .collect();
        let prefix = d.prefix.clone();
        let publisher = std::thread::spawn(move || publish_without_tick(&prefix, N));
        let mut tally = Tally::new(3, N as usize);
        let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
        let shutdown = Shutdown::new();
        let complete = wait_until(LONG, || {
            waiter.wait(&subs, &shutdown).unwrap();
            for (w, sub) in subs.iter().enumerate() {
                while let Some(e) = sub.try_recv().unwrap() {
                    tally.add(w, &e);
                }
            }
            tally.total() >= 3 * N as usize
        });
        publisher.join().unwrap();
        d.stop("estimator", STOP);
        assert!(
            complete,
            "wake {wake}: {} of {} estimates",
            tally.total(),
            3 * N
        );
        assert_eq!(tally.first_bad(N as usize), None, "wake {wake}");
    }
}

#[test]
fn with_topic_events_off_a_one_wec_client_follows_the_estimates_tick_without_loss() {
    const SECONDS: usize = 4;
    let n = SECONDS * 1000;
    let mut d = Deployment::new("farmoff");
    start_estimator(&mut d, &["--wec-ids", "..3", "--topic-events", "off"]);
    let log = d.log("estimator");
    assert!(log.contains("topic_events=false"), "{log}");
    let node = open_node(&d.prefix, "test-farm-off-client").unwrap();
    // a controller of WEC 1 alone: its estimates and heartbeats, woken by the estimates' tick
    let estimates = TickGroup::<Estimate>::open(
        &node,
        ESTIMATES_TICK_SERVICE,
        &[estimate_service(1, FilterKind::Ekf)],
    )
    .unwrap();
    let status = TickGroup::<EstimatorStatus>::open(
        &node,
        ESTIMATES_TICK_SERVICE,
        &[status_service(1, FilterKind::Ekf)],
    )
    .unwrap();
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s3",
            "--wec-count",
            "3",
            "--duration",
            &SECONDS.to_string(),
            "--no-truth",
        ],
    );
    let mut single = Tally::new(1, n + 10);
    let mut heartbeats = 0;
    let waitables: [&dyn Waitable; 2] = [&estimates, &status];
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let mut waiter = waiter.attach(&waitables).unwrap();
    let shutdown = Shutdown::new();
    let mut plant_done_at = None;
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline {
        waiter.wait(&shutdown).unwrap();
        while let Some(e) = estimates.subscribers()[0].try_recv().unwrap() {
            assert_eq!(e.wec_id, 1);
            single.0[0][e.seq as usize] += 1;
        }
        while let Some(s) = status.subscribers()[0].try_recv().unwrap() {
            assert_eq!(s.wec_id, 1);
            heartbeats += 1;
        }
        if plant_done_at.is_none() && !d.running("plant") {
            plant_done_at = Some(Instant::now());
        }
        if plant_done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(1500)) {
            break;
        }
    }
    d.expect_success("plant", STOP);
    d.stop("estimator", STOP);
    assert_eq!(
        single.first_bad(n),
        None,
        "(_, lost, duplicated) at WEC 1's client"
    );
    assert!(
        heartbeats >= SECONDS - 1,
        "{heartbeats} heartbeats in {SECONDS} s"
    );
    let stats = waiter.stats();
    // Woken by the tick: at least one wake-up per 10 estimates (the timeouts alone would give
    // a few per second).
    assert!(
        stats.event_wakeups >= (n / 10) as u64,
        "woken by the tick: {stats:?}"
    );
}
