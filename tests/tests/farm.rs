//! A wave farm through one daemon (issue: a wave farm, "many WECs per wake-up"): the plant
//! serving many WECs notifies one tick per period, the daemon spread over threads wakes once per
//! tick, drains every WEC and notifies the estimates' tick; a reader of every WEC waits on that
//! tick alone, and a client of one WEC still listens on its own topic. A publisher that sends no
//! tick is served with `--wake per-topic`. With `--topic-events off` a client of one WEC
//! follows the estimates' tick instead. With `--wake farm` the samples come as one batch per
//! period on `wec/farm/sensors` and the estimates go out as batches too. `wec-bridge udp
//! --wec-ids` takes several WECs' datagrams over UDP to such a daemon, as farm batches
//! (`--farm`) or on each WEC's topic with one tick per wake-up, and `wec-bridge csv --farm
//! --wec-file ID=FILE ...` replays several WECs' files row by row as farm batches.
//!
//! Nothing is timed: the tests count estimates per WEC and sequence number.

use std::time::{Duration, Instant};

use wec_messages::{
    ESTIMATES_TICK_SERVICE, Estimate, EstimatorStatus, FARM_SENSORS_SERVICE, FilterKind,
    SENSOR_F_EM_VALID, SENSOR_Z_VALID, SENSORS_TICK_SERVICE, SensorSample, estimate_service,
    farm_estimate_service, sensors_service, status_service,
};
use wec_tests::{Deployment, start_estimator, wait_until};
use wec_transport::{
    BatchPublisher, BatchSubscriber, IpcNode, Shutdown, TickGroup, TickNotifier, TopicPublisher,
    TopicSubscriber, WaitConfig, Waitable, Waiter, monotonic_ns, open_node,
    sleep_until_monotonic_ns,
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
    // `daemon.pin_threads = "auto"`: two threads are pinned only if a CPU is left over
    let said = if wec_process::available_cpus() > 2 {
        "pinning the thread"
    } else {
        "thread unpinned"
    };
    assert_eq!(log.matches(said).count(), 2, "{log}");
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
/// A daemon asked for more WECs than its open-file limit allows stops at start-up with an error
/// that names the limit and what to do (iceoryx2 itself reports only an internal failure).
#[test]
fn a_daemon_out_of_open_files_stops_and_names_the_limit() {
    let mut d = Deployment::new("nofile");
    let mut cmd = std::process::Command::new("bash");
    // `ulimit -n` sets both the soft and the hard limit: the daemon cannot raise it.
    cmd.arg("-c")
        .arg("ulimit -n 300 && exec \"$0\" \"$@\"")
        .arg(wec_tests::bin("wec-estimator"))
        .args([
            "--wec-ids",
            "..100",
            "--wake",
            "farm",
            "--prefix",
            &d.prefix,
        ]);
    d.spawn("estimator", cmd);
    let status = d.wait("estimator", LONG);
    let log = d.log("estimator");
    assert!(status.is_some_and(|s| !s.success()), "{status:?}\n{log}");
    assert!(
        log.contains("of this process's limit of 300 (RLIMIT_NOFILE")
            && log.contains("opening WEC ")
            && log.contains("ulimit -Hn"),
        "{log}"
    );
}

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

/// A valid sample of WEC `id`, period `k` at 1 kHz.
/// The daemon's EKF estimate batches, on a node of the test's own in deployment `d`.
fn farm_reader(d: &Deployment, node_name: &str) -> (IpcNode, BatchSubscriber<Estimate>) {
    let node = open_node(&d.prefix, node_name).unwrap();
    let batches = BatchSubscriber::<Estimate>::open(
        &node,
        &farm_estimate_service(FilterKind::Ekf),
        ESTIMATES_TICK_SERVICE,
    )
    .unwrap();
    (node, batches)
}

/// Every estimate of the batches that come, each to `take`, until `want` have come or `LONG`
/// has passed; waits on the estimates tick, never polls.
fn read_farm(batches: &BatchSubscriber<Estimate>, want: usize, mut take: impl FnMut(&Estimate)) {
    let waitables = [batches];
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let mut waiter = waiter.attach(&waitables).unwrap();
    let shutdown = Shutdown::new();
    let deadline = Instant::now() + LONG;
    let mut got = 0;
    while Instant::now() < deadline && got < want {
        waiter.wait(&shutdown).unwrap();
        while batches
            .recv_each(|e| {
                got += 1;
                take(e)
            })
            .unwrap()
            .is_some()
        {}
    }
}

fn sample(id: u32, k: u64) -> SensorSample {
    SensorSample {
        seq: k,
        sample_time_ns: k * 1_000_000,
        z_m: 0.01 * (k as f64 * 1e-3).sin(),
        f_em_n: 0.0,
        wec_id: id,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        ..SensorSample::default()
    }
}

#[test]
fn farm_batches_reach_a_batch_reader_and_a_one_wec_client_and_an_unknown_wec_is_counted() {
    // Sparse ids, over two threads.
    const IDS: [u32; 4] = [3, 7, 12, 9_000];
    const UNKNOWN: u32 = 99;
    const N: u64 = 2000;
    let mut d = Deployment::new("farmbatch");
    start_estimator(
        &mut d,
        &[
            "--wec-ids",
            "3,7,12,9000",
            "--threads",
            "2",
            "--wake",
            "farm",
        ],
    );
    let node = open_node(&d.prefix, "test-farm-batches").unwrap();
    let batches = BatchSubscriber::<Estimate>::open(
        &node,
        &farm_estimate_service(FilterKind::Ekf),
        ESTIMATES_TICK_SERVICE,
    )
    .unwrap();
    let one =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(7, FilterKind::Ekf)).unwrap();
    // A WEC of each thread: their heartbeats' processing percentiles come from the thread's
    // batches.
    let heartbeats: Vec<_> = [3, 12]
        .map(|id| {
            TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(id, FilterKind::Ekf))
                .unwrap()
        })
        .into();
    let mut timed = [0u32; 2];
    let check_heartbeats = |timed: &mut [u32; 2]| {
        for (w, sub) in heartbeats.iter().enumerate() {
            while let Some(s) = sub.try_recv().unwrap() {
                if s.proc_p50_ns > 0 {
                    assert!(
                        s.proc_p50_ns <= s.proc_p99_ns && s.proc_p99_ns <= s.proc_max_ns,
                        "{s:?}"
                    );
                    timed[w] += 1;
                }
            }
        }
    };
    // The publisher of the farm: one batch per period, the unknown WEC's sample among them.
    let prefix = d.prefix.clone();
    let publisher = std::thread::spawn(move || {
        let node = open_node(&prefix, "test-farm-pub").unwrap();
        let out = BatchPublisher::<SensorSample>::open(&node, FARM_SENSORS_SERVICE, 8).unwrap();
        let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
        let start = monotonic_ns();
        for k in 0..N {
            sleep_until_monotonic_ns(start + k * 1_000_000);
            let send_ns = monotonic_ns();
            out.send_with(IDS.len() + 1, |i| SensorSample {
                send_time_ns: send_ns,
                ..sample(IDS.get(i).copied().unwrap_or(UNKNOWN), k)
            })
            .unwrap();
            tick.notify().unwrap();
        }
        std::thread::sleep(Duration::from_millis(500));
    });
    let mut farm = Tally::new(IDS.len(), N as usize + 10);
    let mut single = Tally::new(1, N as usize + 10);
    let mut foreign = 0;
    let waitables: [&dyn Waitable; 2] = [&batches, &one];
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let mut waiter = waiter.attach(&waitables).unwrap();
    let shutdown = Shutdown::new();
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline && farm.total() < IDS.len() * N as usize {
        waiter.wait(&shutdown).unwrap();
        while batches
            .recv_each(|e| match IDS.iter().position(|&id| id == e.wec_id) {
                Some(w) => farm.0[w][e.seq as usize] += 1,
                None => foreign += 1,
            })
            .unwrap()
            .is_some()
        {}
        while let Some(e) = one.try_recv().unwrap() {
            assert_eq!(e.wec_id, 7);
            single.0[0][e.seq as usize] += 1;
        }
        check_heartbeats(&mut timed);
    }
    publisher.join().unwrap();
    d.stop("estimator", STOP);
    check_heartbeats(&mut timed);
    assert!(
        timed.iter().all(|&n| n >= 1),
        "a heartbeat with processing percentiles from each thread: {timed:?}"
    );
    assert_eq!(
        farm.first_bad(N as usize),
        None,
        "(WEC, lost, duplicated) at the batch reader"
    );
    assert_eq!(farm.total(), IDS.len() * N as usize);
    assert_eq!(
        foreign, 0,
        "no estimate for a WEC the daemon does not serve"
    );
    assert_eq!(
        single.first_bad(N as usize),
        None,
        "(_, lost, duplicated) at WEC 7's client"
    );
    let log = d.log("estimator");
    assert!(
        log.contains(&format!("unknown_wec={N}")),
        "the unknown WEC's samples are counted once (thread 0)\n{log}"
    );
    assert_eq!(log.matches("estimator thread stopped").count(), 2, "{log}");
}

#[test]
fn the_soak_with_farm_batches_and_its_floor_loses_nothing() {
    let mut d = Deployment::new("farmsoak");
    let out = d.path("report");
    let out_arg = out.display().to_string();
    d.start(
        "soak",
        "wec-soak",
        &[
            "--duration",
            "3",
            "--wec-count",
            "30",
            "--threads",
            "2",
            "--wake",
            "farm",
            "--baseline",
            "--out",
            &out_arg,
        ],
    );
    d.expect_success("soak", Duration::from_secs(240));
    let stdout = d.stdout("soak");
    for json in [
        out.join("soak.json"),
        out.join("baseline").join("soak.json"),
    ] {
        let text = std::fs::read_to_string(&json).expect("soak.json");
        assert!(
            text.contains("\"lost\": 0,"),
            "{}:\n{stdout}",
            json.display()
        );
    }
    assert!(stdout.contains("wake farm"), "{stdout}");
    assert!(
        stdout.contains("sent 90000, received 90000, lost 0"),
        "{stdout}"
    );
}

#[test]
fn the_plant_sends_farm_batches_and_the_daemon_answers_every_sample() {
    const WECS: usize = 3;
    const SECONDS: usize = 2;
    let n = SECONDS * 1000;
    let mut d = Deployment::new("farmplant");
    start_estimator(&mut d, &["--wec-ids", "..3", "--wake", "farm"]);
    let (_node, batches) = farm_reader(&d, "test-farm-plant-reader");
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s1",
            "--wec-count",
            "3",
            "--duration",
            &SECONDS.to_string(),
            "--no-truth",
            "--farm",
        ],
    );
    let mut farm = Tally::new(WECS, n + 10);
    read_farm(&batches, WECS * n, |e| farm.add(e.wec_id as usize, e));
    d.expect_success("plant", STOP);
    d.stop("estimator", STOP);
    assert_eq!(farm.first_bad(n), None, "(WEC, lost, duplicated)");
    assert_eq!(farm.total(), WECS * n);
}

/// The bridge's 40-byte datagram (`services/bridge/README.md`), as a box would write it.
fn datagram(wec: u32, seq: u64, t_ns: u64, z: f64, f: f64) -> Vec<u8> {
    let mut b = Vec::with_capacity(40);
    b.extend_from_slice(b"WEC1");
    b.extend_from_slice(&wec.to_le_bytes());
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&t_ns.to_le_bytes());
    b.extend_from_slice(&z.to_le_bytes());
    b.extend_from_slice(&f.to_le_bytes());
    b
}

/// The port `wec-bridge udp --listen 127.0.0.1:0` was given by the OS, from its log
/// (`local=127.0.0.1:PORT`), once it listens.
fn bridge_address(d: &Deployment, label: &str) -> String {
    assert!(
        d.wait_for_log(label, "receiving 40-byte datagrams", LONG),
        "the bridge does not listen\n{}",
        d.log(label)
    );
    let log = d.stderr(label);
    let at = log.find("local=").expect("the bridge logs its address") + "local=".len();
    log[at..]
        .split_whitespace()
        .next()
        .expect("an address after local=")
        .to_string()
}

/// The WECs of the bridge tests, and one the bridge does not serve.
const BRIDGE_IDS: [u32; 3] = [2, 5, 11];
const NOT_SERVED: u32 = 4;
const BRIDGE_N: u64 = 2000;

/// Starts `wec-bridge udp --wec-ids 2,5,11` with `extra` and, on a thread, the acquisition box:
/// each millisecond a datagram of every WEC and one of a WEC the bridge does not serve.
fn start_bridge_and_box(d: &mut Deployment, extra: &[&str]) -> std::thread::JoinHandle<()> {
    let mut args = vec!["udp", "--listen", "127.0.0.1:0", "--wec-ids", "2,5,11"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&[
        "--period",
        "0.001",
        // room for 40 ms of datagrams should the bridge be descheduled (capped by the
        // kernel's rmem_max: a warning, not an error)
        "--recv-buffer",
        "1000000",
    ]);
    d.start("bridge", "wec-bridge", &args);
    let addr = bridge_address(d, "bridge");
    std::thread::spawn(move || {
        let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let start = monotonic_ns();
        for k in 0..BRIDGE_N {
            sleep_until_monotonic_ns(start + k * 1_000_000);
            for id in BRIDGE_IDS.into_iter().chain([NOT_SERVED]) {
                let z_m = 0.01 * (k as f64 * 0.01 + f64::from(id)).sin();
                tx.send_to(&datagram(id, k, k * 1_000_000, z_m, -100.0), &addr)
                    .unwrap();
            }
        }
    })
}

/// Stops the bridge and the daemon and checks the bridge's counters: every datagram of a WEC
/// served published once, the others counted, no sequence trouble.
fn stop_and_check_bridge(d: &mut Deployment, farm: bool) {
    d.stop("bridge", STOP);
    d.stop("estimator", STOP);
    let log = d.log("bridge");
    let stdout = d.stdout("bridge");
    let n = BRIDGE_N;
    let mut expected = vec![
        format!("{} datagrams, {} published", 4 * n, 3 * n),
        format!("wrong wec {n}"),
        "sequence: 0 lost in 0 gap(s), 0 late, 0 duplicate(s)".to_string(),
        "3 of 3 WECs heard".to_string(),
    ];
    if farm {
        expected.push("farm batches".to_string());
    }
    for counted in expected {
        assert!(stdout.contains(&counted), "`{counted}` in\n{log}");
    }
    assert_eq!(stdout.contains("farm batches"), farm, "{log}");
}

#[test]
fn the_bridge_sends_farm_batches_of_udp_datagrams_and_the_daemon_answers_every_sample() {
    let n = BRIDGE_N as usize;
    let mut d = Deployment::new("farmbridge");
    start_estimator(&mut d, &["--wec-ids", "2,5,11", "--wake", "farm"]);
    let (_node, batches) = farm_reader(&d, "test-farm-bridge-reader");
    let sender = start_bridge_and_box(&mut d, &["--farm"]);
    let mut farm = Tally::new(BRIDGE_IDS.len(), n + 10);
    let mut foreign = 0;
    read_farm(&batches, BRIDGE_IDS.len() * n, |e| {
        match BRIDGE_IDS.iter().position(|&id| id == e.wec_id) {
            Some(w) => farm.0[w][e.seq as usize] += 1,
            None => foreign += 1,
        }
    });
    sender.join().unwrap();
    assert_eq!(
        farm.first_bad(n),
        None,
        "(WEC, lost, duplicated) at the batch reader\n{}",
        d.log("bridge")
    );
    assert_eq!(farm.total(), BRIDGE_IDS.len() * n);
    assert_eq!(foreign, 0, "no estimate of a WEC nobody serves");
    stop_and_check_bridge(&mut d, true);
}

#[test]
fn the_bridge_of_many_wecs_without_farm_feeds_a_tick_daemon_on_each_wecs_topic() {
    let n = BRIDGE_N as usize;
    let mut d = Deployment::new("tickbridge");
    // the default wake mode: the daemon follows wec/tick/sensors and reads wec/{id}/sensors
    start_estimator(&mut d, &["--wec-ids", "2,5,11"]);
    let node = open_node(&d.prefix, "test-tick-bridge-reader").unwrap();
    let names: Vec<String> = BRIDGE_IDS
        .iter()
        .map(|&id| estimate_service(id, FilterKind::Ekf))
        .collect();
    let group = TickGroup::<Estimate>::open(&node, ESTIMATES_TICK_SERVICE, &names).unwrap();
    let sender = start_bridge_and_box(&mut d, &[]);
    let mut tally = Tally::new(BRIDGE_IDS.len(), n + 10);
    let groups = [&group];
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let mut waiter = waiter.attach(&groups).unwrap();
    let shutdown = Shutdown::new();
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline && tally.total() < BRIDGE_IDS.len() * n {
        waiter.wait(&shutdown).unwrap();
        for (w, sub) in group.subscribers().iter().enumerate() {
            while let Some(e) = sub.try_recv().unwrap() {
                assert_eq!(
                    e.wec_id, BRIDGE_IDS[w],
                    "an estimate on another WEC's topic"
                );
                tally.0[w][e.seq as usize] += 1;
            }
        }
    }
    sender.join().unwrap();
    assert_eq!(
        tally.first_bad(n),
        None,
        "(WEC, lost, duplicated)\n{}",
        d.log("bridge")
    );
    assert_eq!(tally.total(), BRIDGE_IDS.len() * n);
    stop_and_check_bridge(&mut d, false);
}

/// `wec-bridge csv --farm --wec-file ID=FILE ...`: the files of two WECs (one with a malformed
/// row) replayed row by row as farm batches to `wec-estimator --wake farm`, which answers every
/// valid row of each; the bridge counts what it published and skipped.
#[test]
fn the_bridge_replays_the_files_of_many_wecs_as_farm_batches_and_the_daemon_answers_every_row() {
    let n = BRIDGE_N as usize;
    let mut d = Deployment::new("farmcsv");
    let mut files = Vec::new();
    for (w, id) in [2u32, 5].into_iter().enumerate() {
        let mut text = String::from("t_s,z_m,f_em_n\n");
        for k in 0..n {
            let z_m = 0.01 * (k as f64 * 0.01 + f64::from(id)).sin();
            if w == 1 && k == 700 {
                text.push_str("0.700,not-a-number,1\n"); // row 700 of WEC 5: skipped
            } else {
                text.push_str(&format!("{:.3},{z_m},-100\n", k as f64 * 1e-3));
            }
        }
        let path = d.path(&format!("wec{id}.csv"));
        std::fs::write(&path, text).unwrap();
        files.push(format!("{id}={}", path.display()));
    }
    start_estimator(&mut d, &["--wec-ids", "2,5", "--wake", "farm"]);
    let (_node, batches) = farm_reader(&d, "test-farm-csv-reader");
    d.start(
        "bridge",
        "wec-bridge",
        &[
            "csv",
            "--farm",
            "--wec-file",
            &files[0],
            "--wec-file",
            &files[1],
            "--pace",
            "max",
            "--max-rate",
            "2000",
            "--wait-subscribers",
            "1",
            "--wait-timeout",
            "60",
        ],
    );
    let ids = [2u32, 5];
    let mut farm = Tally::new(ids.len(), n + 10);
    let want = 2 * n - 1;
    read_farm(&batches, want, |e| {
        let w = ids
            .iter()
            .position(|&id| id == e.wec_id)
            .expect("a WEC served");
        farm.0[w][e.seq as usize] += 1;
    });
    d.expect_success("bridge", LONG);
    d.stop("estimator", STOP);
    // WEC 5's malformed row 700 was never published: its estimate is the only one missing.
    farm.0[1][700] += 1;
    assert_eq!(
        farm.first_bad(n),
        None,
        "(WEC, lost, duplicated)\n{}",
        d.log("bridge")
    );
    let stdout = d.stdout("bridge");
    for counted in [
        format!(
            "{} of {} rows of 2 WECs published in {n} rounds ({n} farm batches)",
            want,
            2 * n
        ),
        "1 malformed skipped (lines 702)".to_string(),
    ] {
        assert!(stdout.contains(&counted), "`{counted}` in\n{stdout}");
    }
}

#[test]
fn a_backlog_of_farm_batches_is_answered_with_a_tick_for_each_batch() {
    // Fifty periods queued before the daemon hears of them (one sensors tick after the last):
    // its pass takes all fifty, and each batch of estimates is announced as soon as it is
    // sent, not once at the pass's end (messages/README.md, "Farm batches").
    const IDS: [u32; 3] = [0, 1, 2];
    const N: u64 = 50;
    let mut d = Deployment::new("farmbacklog");
    start_estimator(&mut d, &["--wec-ids", "0,1,2", "--wake", "farm"]);
    let (node, batches) = farm_reader(&d, "test-farm-backlog");
    let out = BatchPublisher::<SensorSample>::open(&node, FARM_SENSORS_SERVICE, 8).unwrap();
    let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
    for k in 0..N {
        let send_ns = monotonic_ns();
        out.send_with(IDS.len(), |i| SensorSample {
            send_time_ns: send_ns,
            ..sample(IDS[i], k)
        })
        .unwrap();
    }
    tick.notify().unwrap();
    let mut farm = Tally::new(IDS.len(), N as usize);
    read_farm(&batches, IDS.len() * N as usize, |e| {
        farm.0[e.wec_id as usize][e.seq as usize] += 1
    });
    d.stop("estimator", STOP);
    assert_eq!(
        farm.first_bad(N as usize),
        None,
        "(WEC, lost, duplicated) at the batch reader"
    );
    let log = d.log("estimator");
    assert!(
        log.contains(&format!("batches={N} ticks={N}")),
        "one estimates tick per batch answered\n{log}"
    );
}
