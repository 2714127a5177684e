//! In-process iceoryx2 tests. Each test uses its own prefix, so tests run in parallel and never
//! see each other's (or a deployment's) services; a guard removes the prefix's files at the end,
//! even when the test fails.
//!
//! No test asserts a latency, and every wait is bounded by a generous timeout.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::thread;
use std::time::{Duration, Instant};

use wec_messages::{
    Estimate, EstimatorStatus, FilterKind, SENSOR_Z_VALID, SensorSample, estimate_service,
    sensors_service, status_service,
};
use wec_transport::*;

/// Generous bound for anything that should happen within milliseconds.
const PATIENCE: Duration = Duration::from_secs(10);

fn test_prefix(name: &str) -> String {
    format!("wectest_{}_{}_", std::process::id(), name)
}

/// Removes the prefix's files when dropped (declare it first so it is dropped last).
struct PrefixGuard(String);

impl Drop for PrefixGuard {
    fn drop(&mut self) {
        if let Err(e) = remove_prefix_files(&self.0) {
            eprintln!("cleanup of prefix {} failed: {e}", self.0);
        }
    }
}

fn files_with_prefix(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                walk(&path, prefix, out);
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new(SHM_DIR), prefix, &mut out);
    walk(Path::new("/tmp/iceoryx2"), prefix, &mut out);
    out
}

fn sample(seq: u64) -> SensorSample {
    SensorSample {
        seq,
        sample_time_ns: seq * 100_000,
        send_time_ns: monotonic_ns(),
        z_m: 0.25 * seq as f64,
        f_em_n: -1000.0 + seq as f64,
        wec_id: 7,
        flags: SENSOR_Z_VALID,
    }
}

#[test]
fn pub_sub_round_trip_and_prefix_cleanup() {
    let prefix = test_prefix("roundtrip");
    let guard = PrefixGuard(prefix.clone());
    {
        let node = open_node(&prefix, "roundtrip").unwrap();
        let service = sensors_service(7);
        let sub = TopicSubscriber::<SensorSample>::open(&node, &service).unwrap();
        let publisher = TopicPublisher::<SensorSample>::open(&node, &service).unwrap();
        assert_eq!(publisher.service_name(), "wec/7/sensors");
        assert!(sub.try_recv().unwrap().is_none());

        let sent: Vec<SensorSample> = (0..100).map(sample).collect();
        for s in &sent {
            publisher.send(s).unwrap();
        }
        publisher
            .send_with(|s| {
                s.seq = 100;
                s.wec_id = 7;
                s.send_time_ns = monotonic_ns();
            })
            .unwrap();

        assert!(sub.has_samples().unwrap());
        let mut received = Vec::new();
        while let Some(s) = sub.try_recv().unwrap() {
            received.push(s);
        }
        assert_eq!(received.len(), 101);
        assert_eq!(&received[..100], &sent[..]);
        assert_eq!(received[100].seq, 100);
        assert_eq!(received[100].flags, 0, "send_with starts from Default");
        // one notification per send, coalesced by iceoryx2 while not consumed
        assert!(sub.drain_events().unwrap() >= 1);
        assert_eq!(sub.drain_events().unwrap(), 0);

        assert!(
            !files_with_prefix(&prefix).is_empty(),
            "iceoryx2 files carry the prefix"
        );
    }
    // all ports and the node are dropped: iceoryx2 removes its files; whatever is left goes
    let _ = remove_prefix_files(&prefix).unwrap();
    assert_eq!(files_with_prefix(&prefix), Vec::<PathBuf>::new());
    drop(guard);
}

#[test]
fn every_process_can_start_first_and_prefixes_isolate() {
    let prefix_a = test_prefix("order_a");
    let prefix_b = test_prefix("order_b");
    let _guard_a = PrefixGuard(prefix_a.clone());
    let _guard_b = PrefixGuard(prefix_b.clone());

    let node_a = open_node(&prefix_a, "a").unwrap();
    let node_b = open_node(&prefix_b, "b").unwrap();
    let service = estimate_service(1, FilterKind::Kf);

    // subscriber side creates the services, publisher side opens them
    let sub_a = TopicSubscriber::<Estimate>::open(&node_a, &service).unwrap();
    let pub_a = TopicPublisher::<Estimate>::open(&node_a, &service).unwrap();
    // publisher side creates them in the other prefix
    let pub_b = TopicPublisher::<Estimate>::open(&node_b, &service).unwrap();
    let sub_b = TopicSubscriber::<Estimate>::open(&node_b, &service).unwrap();

    let estimate = Estimate {
        seq: 5,
        filter_kind: FilterKind::Kf.as_u32(),
        ..Default::default()
    };
    pub_a.send(&estimate).unwrap();
    assert_eq!(sub_a.try_recv().unwrap(), Some(estimate));
    assert_eq!(
        sub_b.try_recv().unwrap(),
        None,
        "prefix b sees nothing of a"
    );

    pub_b.send(&Estimate { seq: 6, ..estimate }).unwrap();
    assert_eq!(sub_b.try_recv().unwrap().map(|e| e.seq), Some(6));
    assert_eq!(sub_a.try_recv().unwrap(), None);

    // the heartbeat topic has its own (smaller) QoS
    let status_pub =
        TopicPublisher::<EstimatorStatus>::open(&node_a, &status_service(1, FilterKind::Kf))
            .unwrap();
    let status_sub =
        TopicSubscriber::<EstimatorStatus>::open(&node_a, &status_service(1, FilterKind::Kf))
            .unwrap();
    status_pub
        .send(&EstimatorStatus {
            received: 3,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(status_sub.try_recv().unwrap().map(|s| s.received), Some(3));
}

#[test]
fn wrong_payload_type_is_refused() {
    let prefix = test_prefix("types");
    let _guard = PrefixGuard(prefix.clone());
    let node = open_node(&prefix, "types").unwrap();
    let service = sensors_service(2);
    let _sub = TopicSubscriber::<SensorSample>::open(&node, &service).unwrap();
    let err = TopicPublisher::<Estimate>::open(&node, &service).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, TransportError::OpenPubSub { .. }), "{text}");
    assert!(text.contains("IncompatibleTypes"), "{text}");
    assert!(text.contains("wec/2/sensors"), "{text}");
}

/// Publishes `count` samples on `sensors_service(wec_id)` from its own thread (own node: iceoryx2
/// ports are single-threaded), one every `period`, starting once `start` is raised, and keeps
/// the publisher until [`TestPublisher::finish`].
///
/// Keeping it matters: an iceoryx2 subscriber connects to a publisher lazily, at its first
/// receive after the publisher appeared, and a publisher that is dropped before then takes its
/// samples with it. On a loaded 2-core machine the receiving thread can be off the CPU for the
/// whole 25-60 ms a send loop takes (seen in CI: "only 0 of 5 samples arrived"); the bridge's
/// `--linger` is the same precaution for processes.
fn spawn_publisher(
    prefix: String,
    wec_id: u32,
    count: u64,
    period: Duration,
    start: Arc<AtomicBool>,
) -> TestPublisher {
    let (done, finished) = mpsc::channel::<()>();
    let handle = thread::spawn(move || {
        let node = open_node(&prefix, "test_publisher").unwrap();
        let publisher =
            TopicPublisher::<SensorSample>::open(&node, &sensors_service(wec_id)).unwrap();
        let t0 = Instant::now();
        while !start.load(Ordering::SeqCst) {
            assert!(t0.elapsed() < PATIENCE, "never told to start");
            thread::sleep(Duration::from_millis(1));
        }
        let t0 = monotonic_ns();
        for seq in 0..count {
            sleep_until_monotonic_ns(t0 + (seq + 1) * duration_ns(period));
            publisher
                .send(&SensorSample {
                    wec_id,
                    ..sample(seq)
                })
                .unwrap();
        }
        // Until the receiver has everything, or gave up (its `TestPublisher` dropped, which
        // disconnects the channel), or PATIENCE: whichever comes first.
        let _ = finished.recv_timeout(PATIENCE);
        drop(publisher);
    });
    TestPublisher { handle, done }
}

/// The thread of [`spawn_publisher`] and the means to let its publisher go.
struct TestPublisher {
    handle: thread::JoinHandle<()>,
    done: mpsc::Sender<()>,
}

impl TestPublisher {
    /// Lets the publisher go (the receiver has all it waited for) and joins its thread.
    fn finish(self) {
        let _ = self.done.send(());
        self.handle.join().unwrap();
    }
}

fn receive_all_with(config: WaitConfig, name: &str) -> WaitStats {
    const COUNT: u64 = 30;
    let prefix = test_prefix(name);
    let _guard = PrefixGuard(prefix.clone());
    let node = open_node(&prefix, "test_subscriber").unwrap();
    // subscriber first: with history 0, samples sent before it connects are not replayed
    let subs = [TopicSubscriber::<SensorSample>::open(&node, &sensors_service(7)).unwrap()];
    let start = Arc::new(AtomicBool::new(false));
    let publisher = spawn_publisher(
        prefix.clone(),
        7,
        COUNT,
        Duration::from_millis(2),
        start.clone(),
    );
    let shutdown = Shutdown::new();
    let mut waiter = Waiter::new(config.with_timeout(Duration::from_millis(50))).unwrap();

    let mut seqs = Vec::new();
    let t0 = Instant::now();
    // The subscriber exists, so the publisher connects to it at its creation; the subscriber
    // connects at its first receive below, while the publisher is kept (`spawn_publisher`).
    start.store(true, Ordering::SeqCst);
    while (seqs.len() as u64) < COUNT {
        assert!(
            t0.elapsed() < PATIENCE,
            "{name}: only {} of {COUNT} samples arrived",
            seqs.len()
        );
        match waiter.wait(&subs, &shutdown).unwrap() {
            WaitOutcome::Ready | WaitOutcome::Timeout => {}
            WaitOutcome::Shutdown => unreachable!("nobody requested shutdown"),
        }
        for sub in &subs {
            while let Some(s) = sub.try_recv().unwrap() {
                assert_eq!(s.wec_id, 7);
                seqs.push(s.seq);
            }
        }
    }
    publisher.finish();
    assert_eq!(
        seqs,
        (0..COUNT).collect::<Vec<_>>(),
        "{name}: in order, none lost"
    );
    // a further wait with nothing sent ends by timeout, and shutdown is observed
    assert_eq!(waiter.wait(&subs, &shutdown).unwrap(), WaitOutcome::Timeout);
    shutdown.request();
    assert_eq!(
        waiter.wait(&subs, &shutdown).unwrap(),
        WaitOutcome::Shutdown
    );
    let stats = waiter.stats();
    eprintln!("{name}: {stats:?}");
    stats
}

#[test]
fn event_mode_delivers_samples_from_another_thread() {
    let stats = receive_all_with(WaitConfig::event(), "wait_event");
    assert!(stats.event_wakeups > 0, "{stats:?}");
}

#[test]
fn busy_poll_mode_delivers_samples_from_another_thread() {
    let stats = receive_all_with(WaitConfig::busy_poll(), "wait_busy");
    assert!(stats.spin_hits > 0, "{stats:?}");
}

#[test]
fn predictive_mode_delivers_samples_from_another_thread() {
    let config = WaitConfig::predictive(Duration::from_millis(2))
        .with_window(Duration::from_micros(300), Duration::from_micros(500));
    let stats = receive_all_with(config, "wait_predictive");
    // Which phase detects a sample depends on the scheduling of this (possibly loaded) machine;
    // only that the predictive path ran is checked.
    assert!(
        stats.spin_hits + stats.early_arrivals + stats.event_wakeups + stats.ready_on_entry > 0,
        "{stats:?}"
    );
}

#[test]
fn event_wait_wakes_on_any_of_several_subscribers() {
    let prefix = test_prefix("wait_multi");
    let _guard = PrefixGuard(prefix.clone());
    let node = open_node(&prefix, "multi").unwrap();
    let subs: Vec<TopicSubscriber<SensorSample>> = (1..=3)
        .map(|id| TopicSubscriber::open(&node, &sensors_service(id)).unwrap())
        .collect();
    // mixed payload types work through `&dyn Waitable`
    let status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(1, FilterKind::Ekf))
            .unwrap();
    let set: Vec<&dyn Waitable> = subs
        .iter()
        .map(|s| s as &dyn Waitable)
        .chain([&status as &dyn Waitable])
        .collect();

    let start = Arc::new(AtomicBool::new(true));
    // only WEC 3 publishes
    let publisher = spawn_publisher(prefix.clone(), 3, 5, Duration::from_millis(5), start);
    let shutdown = Shutdown::new();
    let mut waiter =
        Waiter::new(WaitConfig::event().with_timeout(Duration::from_millis(50))).unwrap();
    let mut got = 0;
    let t0 = Instant::now();
    while got < 5 {
        assert!(t0.elapsed() < PATIENCE, "only {got} of 5 samples arrived");
        waiter.wait(&set, &shutdown).unwrap();
        assert!(subs[0].try_recv().unwrap().is_none());
        assert!(subs[1].try_recv().unwrap().is_none());
        while let Some(s) = subs[2].try_recv().unwrap() {
            assert_eq!(s.wec_id, 3);
            got += 1;
        }
    }
    publisher.finish();
    assert!(waiter.stats().event_wakeups > 0);
}

/// Helper run in a child process by `dead_node_resources_are_cleaned_up`: creates a node with a
/// publisher and dies without dropping anything, like a `kill -9`.
#[test]
#[ignore = "helper: only does something inside dead_node_resources_are_cleaned_up"]
fn crash_helper() {
    let Ok(prefix) = std::env::var("WEC_TRANSPORT_CRASH_PREFIX") else {
        return;
    };
    let node = open_node(&prefix, "doomed").unwrap();
    let publisher = TopicPublisher::<SensorSample>::open(&node, &sensors_service(9)).unwrap();
    publisher.send(&sample(0)).unwrap();
    // SAFETY: terminates the process at once, without running destructors.
    unsafe { libc::_exit(0) };
}

#[test]
fn dead_node_resources_are_cleaned_up() {
    let prefix = test_prefix("deadnode");
    let _guard = PrefixGuard(prefix.clone());
    let status = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "crash_helper", "--ignored", "--nocapture"])
        .env("WEC_TRANSPORT_CRASH_PREFIX", &prefix)
        .status()
        .unwrap();
    assert!(status.success(), "crash helper failed: {status}");
    assert!(
        !files_with_prefix(&prefix).is_empty(),
        "the dead process left its resources behind"
    );

    let report = cleanup_dead_nodes(&prefix).unwrap();
    assert_eq!(report.dead, 1, "{report:?}");
    assert_eq!(report.cleaned, 1, "{report:?}");
    assert_eq!(cleanup_dead_nodes(&prefix).unwrap().dead, 0);

    // a new process opens the same service again; the dead publisher's sample is gone
    let node = open_node(&prefix, "survivor").unwrap();
    let sub = TopicSubscriber::<SensorSample>::open(&node, &sensors_service(9)).unwrap();
    let publisher = TopicPublisher::<SensorSample>::open(&node, &sensors_service(9)).unwrap();
    publisher.send(&sample(1)).unwrap();
    assert_eq!(sub.try_recv().unwrap().map(|s| s.seq), Some(1));
    assert_eq!(sub.try_recv().unwrap(), None);
}
