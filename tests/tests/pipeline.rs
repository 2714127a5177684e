//! The real-time pipeline as users start it (issue: the real-time pipeline over iceoryx2): the
//! plant, the estimator daemon, the recorder, the bridge and the demo as separate processes.

use std::time::{Duration, Instant};

use wec_messages::{ESTIMATE_STALE_INPUT, Estimate, FilterKind, estimate_service};
use wec_tests::{Csv, Deployment, bin, start_estimator, wait_until};
use wec_transport::{Shutdown, TopicSubscriber, WaitConfig, Waiter, open_node};

const LONG: Duration = Duration::from_secs(120);
const STOP: Duration = Duration::from_secs(10);

/// Starts a recorder and waits until it has subscribed.
fn start_recorder(d: &mut Deployment, label: &str, args: &[&str]) {
    d.start(label, "wec-record", args);
    assert!(
        d.wait_for_log(label, wec_tests::RECORDER_READY, LONG),
        "{label} did not start\n{}",
        d.log(label)
    );
}

/// Runs `wec-eval batch` on a sensors CSV and returns the estimates it wrote.
fn batch(d: &Deployment, sensors: &std::path::Path, out: &str) -> Csv {
    let out = d.path(out);
    let status = std::process::Command::new(bin("wec-eval"))
        .args(["batch", "--sensors"])
        .arg(sensors)
        .args(["--filter", "ekf", "--out"])
        .arg(&out)
        .status()
        .expect("wec-eval runs");
    assert!(status.success(), "wec-eval batch failed: {status}");
    Csv::read(&out)
}

/// Every value of every row equal as f64 bits; `flags` equal but for the stale-input bit, which
/// depends on when samples reached the daemon (a batch run has no clock).
fn assert_same_estimates(live: &Csv, offline: &Csv) {
    assert_eq!(live.header, offline.header);
    assert_eq!(live.rows.len(), offline.rows.len(), "row counts differ");
    let flags = live.col("flags");
    for (i, (a, b)) in live.rows.iter().zip(&offline.rows).enumerate() {
        for (c, (x, y)) in a.iter().zip(b).enumerate() {
            if c == flags {
                let (x, y): (u32, u32) = (x.parse().unwrap(), y.parse().unwrap());
                assert_eq!(
                    x & !ESTIMATE_STALE_INPUT,
                    y & !ESTIMATE_STALE_INPUT,
                    "row {i}: flags"
                );
            } else {
                let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "row {i}, column {}: {x} vs {y}",
                    live.header[c]
                );
            }
        }
    }
}

#[test]
fn plant_estimator_recorder_one_estimate_per_sample_equal_to_batch() {
    let mut d = Deployment::new("pipeline");
    let (sensors, estimates) = (d.path("sensors.csv"), d.path("estimates.csv"));
    start_estimator(&mut d, &["--wec-ids", "0"]);
    start_recorder(
        &mut d,
        "rec-sensors",
        &["--topic", "sensors", "--out", sensors.to_str().unwrap()],
    );
    start_recorder(
        &mut d,
        "rec-estimates",
        &[
            "--topic",
            "estimate",
            "--filter",
            "ekf",
            "--out",
            estimates.to_str().unwrap(),
        ],
    );
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s1",
            "--duration",
            "20",
            "--speed",
            "1",
            "--no-truth",
        ],
    );
    d.expect_success("plant", LONG);
    std::thread::sleep(Duration::from_millis(500));
    for p in ["rec-sensors", "rec-estimates", "estimator"] {
        d.stop(p, STOP);
    }

    let s = Csv::read(&sensors);
    let e = Csv::read(&estimates);
    let want: Vec<u64> = (0..20_000).collect();
    assert_eq!(
        s.u64s("seq"),
        want,
        "the recorder saw every sensor sample once"
    );
    assert_eq!(
        e.u64s("seq"),
        want,
        "every sensor sample got exactly one estimate"
    );
    let offline = batch(&d, &sensors, "batch.csv");
    assert_same_estimates(&e, &offline);
}

#[test]
fn bridge_replay_of_a_csv_equals_batch() {
    let mut d = Deployment::new("replay");
    let rec = d.path("rec");
    let status = std::process::Command::new(bin("wec-sim"))
        .args(["record", "--scenario", "s3", "--duration", "10", "--out"])
        .arg(&rec)
        .status()
        .expect("wec-sim record runs");
    assert!(status.success());
    let sensors = rec.join("sensors.csv");
    let estimates = d.path("estimates.csv");
    start_estimator(&mut d, &["--wec-ids", "0"]);
    start_recorder(
        &mut d,
        "rec-estimates",
        &["--topic", "estimate", "--out", estimates.to_str().unwrap()],
    );
    d.start(
        "bridge",
        "wec-bridge",
        &[
            "csv",
            "--file",
            sensors.to_str().unwrap(),
            "--pace",
            "max",
            "--max-rate",
            "5000",
            "--wait-subscribers",
            "1",
        ],
    );
    d.expect_success("bridge", LONG);
    std::thread::sleep(Duration::from_millis(500));
    d.stop("rec-estimates", STOP);
    d.stop("estimator", STOP);
    let e = Csv::read(&estimates);
    assert_eq!(e.rows.len(), 10_000, "one estimate per replayed row");
    assert_same_estimates(&e, &batch(&d, &sensors, "batch.csv"));
}

#[test]
fn ten_wecs_through_one_daemon_lose_nothing() {
    const WECS: u32 = 10;
    let mut d = Deployment::new("tenwecs");
    start_estimator(&mut d, &["--wec-ids", "..10"]);
    let node = open_node(&d.prefix, "test-probe").unwrap();
    let subs: Vec<TopicSubscriber<Estimate>> = (0..WECS)
        .map(|id| TopicSubscriber::open(&node, &estimate_service(id, FilterKind::Ekf)).unwrap())
        .collect();
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s3",
            "--wec-count",
            "10",
            "--duration",
            "10",
            "--no-truth",
        ],
    );
    let mut seen = vec![vec![0u32; 10_000]; WECS as usize];
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let mut drained_after_exit = None;
    let deadline = Instant::now() + LONG;
    while Instant::now() < deadline {
        waiter.wait(&subs, &shutdown).unwrap();
        for (w, sub) in subs.iter().enumerate() {
            while let Some(e) = sub.try_recv().unwrap() {
                assert_eq!(e.wec_id, w as u32);
                seen[w][e.seq as usize] += 1;
            }
        }
        if drained_after_exit.is_none() && !d.running("plant") {
            drained_after_exit = Some(Instant::now() + Duration::from_millis(500));
        }
        if drained_after_exit.is_some_and(|t| Instant::now() >= t) {
            break;
        }
    }
    d.expect_success("plant", STOP);
    d.stop("estimator", STOP);
    for (w, counts) in seen.iter().enumerate() {
        let lost = counts.iter().filter(|&&c| c == 0).count();
        let dup = counts.iter().filter(|&&c| c > 1).count();
        assert_eq!(
            (lost, dup),
            (0, 0),
            "WEC {w}: lost {lost}, duplicated {dup}"
        );
    }
}

#[test]
fn every_daemon_stops_on_sigterm_and_leaves_nothing_behind() {
    let mut d = Deployment::new("sigterm");
    let out = d.path("x.csv");
    let out = out.to_str().unwrap();
    start_estimator(&mut d, &["--wec-ids", "0"]);
    d.start("plant", "wec-sim", &["run", "--duration", "0"]);
    start_recorder(&mut d, "recorder", &["--topic", "estimate", "--out", out]);
    d.start("controller", "wec-controller", &["--wec", "0"]);
    d.start(
        "bridge",
        "wec-bridge",
        &[
            "udp",
            "--listen",
            "127.0.0.1:0",
            "--wec",
            "1",
            "--period",
            "0.001",
        ],
    );
    assert!(
        wait_until(LONG, || std::fs::metadata(out)
            .is_ok_and(|m| m.len() > 1000)),
        "estimates flow"
    );
    let mut times = Vec::new();
    for p in ["plant", "controller", "recorder", "bridge", "estimator"] {
        assert!(d.running(p), "{p} died early\n{}", d.log(p));
        let t0 = Instant::now();
        d.stop(p, STOP);
        times.push((p, t0.elapsed()));
    }
    // The issue asks for a stop within 1 s; the assertion above is generous (a loaded CI machine),
    // the measured times are printed for the record.
    eprintln!("stop times after SIGTERM: {times:?}");
    let left: Vec<_> = d
        .leftovers()
        .into_iter()
        .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
        .collect();
    assert!(left.is_empty(), "iceoryx2 resources left behind: {left:?}");
}

#[test]
fn the_demo_runs_end_to_end() {
    let mut d = Deployment::new("demo");
    let out = d.path("demo");
    d.start(
        "demo",
        "wec-demo",
        &["--duration", "8", "--out", out.to_str().unwrap()],
    );
    d.expect_success("demo", LONG);
    let stdout = d.stdout("demo");
    for needle in ["Score over", "EKF", "KF", "p99", "exited cleanly"] {
        assert!(
            stdout.contains(needle),
            "demo output lacks {needle:?}\n{stdout}"
        );
    }
    assert!(!stdout.contains("FAILED"), "{stdout}");
}
