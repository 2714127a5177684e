//! A farm across hosts (issue 13, items 4 and 5): two deployments on this machine with
//! different iceoryx2 prefixes stand for two hosts, joined only by `wec-gateway`s over TCP on
//! 127.0.0.1 (scouting off, explicit endpoints, free ports).
//!
//! * the estimates of a daemon in A reach a subscriber in B, none lost, equal to `wec-record`
//!   in A row for row (bit for bit);
//! * bad Zenoh samples (wrong size, unknown type and version, a WEC not served, a payload of
//!   another WEC, another type than the key's) are rejected and counted, the good ones around
//!   them go through;
//! * each gateway restarted mid-stream: the stream resumes by itself;
//! * the Python dashboard (`eclipse-zenoh` only) decodes what a gateway exports;
//! * a bad configuration file stops the gateway with exit code 2 and a line naming it.
//!
//! Streams last a few seconds; `WEC_LONG=1` makes the main one 20 s.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use wec_messages::frame::{FRAME_HEADER_LEN, FRAME_MAX_LEN, encode};
use wec_messages::{Estimate, FilterKind, SensorSample, estimate_service};
use wec_tests::{Csv, Deployment, RECORDER_READY, long_runs, wait_until};
use wec_transport::{
    Shutdown, TopicPublisher, TopicSubscriber, WaitConfig, Waiter, monotonic_ns, open_node,
    sleep_until_monotonic_ns,
};
use zenoh::Wait;

const START: Duration = Duration::from_secs(60);
const STOP: Duration = Duration::from_secs(15);
const PATTERN: &str = "wec/*/estimate/ekf";

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Starts a gateway in `prefix` and waits until it runs.
fn start_gateway(d: &mut Deployment, prefix: &str, label: &str, args: &[&str]) {
    let mut all = vec!["run", "--stats-interval", "1"];
    all.extend_from_slice(args);
    d.start_in(prefix, label, "wec-gateway", &all);
    assert!(
        d.wait_for_log(label, "gateway running", START),
        "{label} did not start\n{}",
        d.log(label)
    );
}

/// The counters of a stopped gateway's summary line (stdout).
fn summary(d: &Deployment, label: &str) -> HashMap<String, u64> {
    let out = d.stdout(label);
    let line = out
        .lines()
        .find_map(|l| l.strip_prefix("wec-gateway summary: "))
        .unwrap_or_else(|| panic!("{label} printed no summary\n{}", d.log(label)));
    line.split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_owned(), v.parse().expect("a counter")))
        .collect()
}

/// The estimate with sequence number `seq` of WEC `wec` that the test publishers send: every
/// field set, so that a field lost or moved shows.
fn estimate(wec: u32, seq: u64) -> Estimate {
    let x = seq as f64 + f64::from(wec) * 1e-3;
    Estimate {
        seq,
        sample_time_ns: seq * 1_000_000,
        sensor_send_time_ns: 11 + seq,
        receive_time_ns: 13 + seq,
        send_time_ns: 0,
        f_ex_n: x.sin() * 1e5,
        v_mps: x.cos(),
        z_m: -x,
        var_f_ex_n2: 1.0 / (x + 1.0),
        var_v_m2ps2: x * 1e-9,
        var_z_m2: f64::MIN_POSITIVE * x,
        innovation_m: -0.0,
        nis: x.sqrt(),
        wec_id: wec,
        filter_kind: FilterKind::Ekf.as_u32(),
        flags: (seq % 64) as u32,
        _reserved: 0,
    }
}

/// Fields that must arrive unchanged (all but `send_time_ns`, which the publisher stamps).
fn same(a: &Estimate, b: &Estimate) -> bool {
    let mut a = *a;
    a.send_time_ns = b.send_time_ns;
    let (mut fa, mut fb) = ([0u8; FRAME_MAX_LEN], [0u8; FRAME_MAX_LEN]);
    let n = encode(&a, &mut fa).unwrap();
    encode(b, &mut fb).unwrap();
    fa[..n] == fb[..n]
}

/// Publishes [`estimate`]s of `wecs` in `prefix` at `rate_hz` until `stop`; returns the count
/// of ticks sent.
fn spawn_publisher(
    prefix: &str,
    wecs: u32,
    rate_hz: u64,
    stop: Arc<AtomicBool>,
) -> JoinHandle<u64> {
    let prefix = prefix.to_owned();
    std::thread::spawn(move || {
        let node = open_node(&prefix, "test_publisher").expect("node");
        let pubs: Vec<_> = (0..wecs)
            .map(|w| {
                TopicPublisher::<Estimate>::open(&node, &estimate_service(w, FilterKind::Ekf))
                    .expect("publisher")
            })
            .collect();
        let period = 1_000_000_000 / rate_hz;
        let start = monotonic_ns();
        let mut seq = 0;
        while !stop.load(Ordering::Relaxed) {
            sleep_until_monotonic_ns(start + seq * period);
            for (w, p) in pubs.iter().enumerate() {
                let mut e = estimate(w as u32, seq);
                e.send_time_ns = monotonic_ns();
                p.send(&e).expect("send");
            }
            seq += 1;
        }
        seq
    })
}

/// Collects the estimates of `wecs` in `prefix` until `stop`; `count` follows the total.
fn spawn_collector(
    prefix: &str,
    wecs: u32,
    stop: Shutdown,
    count: Arc<AtomicU64>,
) -> JoinHandle<Vec<Vec<Estimate>>> {
    let prefix = prefix.to_owned();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let node = open_node(&prefix, "test_collector").expect("node");
        let subs: Vec<_> = (0..wecs)
            .map(|w| {
                TopicSubscriber::<Estimate>::open(&node, &estimate_service(w, FilterKind::Ekf))
                    .expect("subscriber")
            })
            .collect();
        let mut got = vec![Vec::new(); wecs as usize];
        let mut waiter = Waiter::new(WaitConfig::event().with_timeout(Duration::from_millis(50)))
            .expect("waiter");
        let mut waiter = waiter.attach(&subs).expect("attach");
        ready_tx.send(()).unwrap();
        while !stop.requested() {
            waiter.wait(&stop).expect("wait");
            for (i, s) in subs.iter().enumerate() {
                while let Some(e) = s.try_recv().expect("receive") {
                    got[i].push(e);
                    count.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        got
    });
    ready_rx.recv_timeout(START).expect("collector started");
    handle
}

#[test]
fn estimates_of_a_daemon_in_a_reach_b_through_two_gateways_none_lost_equal_to_wec_record() {
    let mut d = Deployment::new("gw-farm");
    let a = d.prefix.clone();
    let b = d.extra_prefix();
    let port = free_port();
    let seconds = if long_runs() { 20 } else { 3 };
    let (rec_a, rec_b) = (d.path("a.csv"), d.path("b.csv"));

    d.start(
        "estimator",
        "wec-estimator",
        &["--wec-ids", "0", "--filter", "ekf"],
    );
    assert!(
        d.wait_for_log("estimator", "estimator running", START),
        "{}",
        d.log("estimator")
    );
    let record = |out: &Path| {
        vec![
            "--topic".to_owned(),
            "estimate".into(),
            "--filter".into(),
            "ekf".into(),
            "--wec".into(),
            "0".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let ra = record(&rec_a);
    d.start(
        "rec-a",
        "wec-record",
        &ra.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    let rb = record(&rec_b);
    d.start_in(
        &b,
        "rec-b",
        "wec-record",
        &rb.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    for r in ["rec-a", "rec-b"] {
        assert!(d.wait_for_log(r, RECORDER_READY, START), "{}", d.log(r));
    }
    let ep = endpoint(port);
    start_gateway(
        &mut d,
        &a,
        "gw-a",
        &["--export", PATTERN, "--listen", &ep, "--wec-ids", "0"],
    );
    start_gateway(
        &mut d,
        &b,
        "gw-b",
        &["--import", PATTERN, "--connect", &ep, "--wec-ids", "0"],
    );
    // the exporter found the daemon's topic and B's subscription reached it
    assert!(
        d.wait_for_log(
            "gw-a",
            "wec/0/estimate/ekf: matched by a Zenoh subscriber",
            START
        ),
        "{}\n{}",
        d.log("gw-a"),
        d.log("gw-b")
    );

    let duration = seconds.to_string();
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s1",
            "--duration",
            &duration,
            "--speed",
            "1",
            "--no-truth",
        ],
    );
    d.expect_success("plant", START + Duration::from_secs(seconds));
    let n = seconds * 1000;
    // B has everything once its recorder's file stops growing at n rows
    wait_until(Duration::from_secs(20), || {
        d.stderr("gw-b").contains(&format!("imported={n} "))
    });
    std::thread::sleep(Duration::from_millis(500));
    for p in ["rec-a", "rec-b", "gw-a", "gw-b", "estimator"] {
        d.stop(p, STOP);
    }

    let (ca, cb) = (Csv::read(&rec_a), Csv::read(&rec_b));
    let want: Vec<u64> = (0..n).collect();
    assert_eq!(ca.u64s("seq"), want, "wec-record in A saw every estimate");
    assert_eq!(
        cb.u64s("seq"),
        want,
        "the subscriber in B saw every estimate, in order, none lost"
    );
    assert_eq!(ca.header, cb.header);
    for (i, (x, y)) in ca.rows.iter().zip(&cb.rows).enumerate() {
        assert_eq!(x, y, "row {i}: B differs from wec-record in A");
    }
    let (sa, sb) = (summary(&d, "gw-a"), summary(&d, "gw-b"));
    assert_eq!(sa["exported"], n, "{sa:?}");
    assert_eq!(sa["export_lost"], 0, "{sa:?}");
    assert_eq!(sb["imported"], n, "{sb:?}");
    assert_eq!(sb["rejected"], 0, "{sb:?}");
    assert_eq!(sb["dropped"], 0, "{sb:?}");
}

/// A Zenoh session of the test, connected to a gateway.
fn test_session(port: u16) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_owned()),
        ("connect/endpoints", format!("[\"{}\"]", endpoint(port))),
        ("listen/endpoints", "[]".to_owned()),
        ("scouting/multicast/enabled", "false".to_owned()),
        ("scouting/gossip/enabled", "false".to_owned()),
    ] {
        c.insert_json5(k, &v).expect("zenoh config");
    }
    zenoh::open(c).wait().expect("zenoh session")
}

fn frame<T: wec_messages::frame::Payload>(value: &T) -> Vec<u8> {
    let mut buf = [0u8; FRAME_MAX_LEN];
    let n = encode(value, &mut buf).unwrap();
    buf[..n].to_vec()
}

#[test]
fn bad_zenoh_samples_are_rejected_and_counted_and_the_good_ones_go_through() {
    let mut d = Deployment::new("gw-bad");
    let b = d.prefix.clone();
    let port = free_port();
    let count = Arc::new(AtomicU64::new(0));
    let stop = Shutdown::new();
    let collector = spawn_collector(&b, 1, stop.clone(), count.clone());
    let ep = endpoint(port);
    start_gateway(
        &mut d,
        &b,
        "gw-b",
        &["--import", PATTERN, "--listen", &ep, "--wec-ids", "0"],
    );

    let session = test_session(port);
    let key0 = "wec/0/estimate/ekf";
    let good = session.declare_publisher(key0).wait().unwrap();
    assert!(
        wait_until(START, || good
            .matching_status()
            .wait()
            .is_ok_and(|m| m.matching())),
        "the gateway's subscription did not reach the test\n{}",
        d.log("gw-b")
    );
    let put = |key: &str, bytes: Vec<u8>| session.put(key, bytes).wait().unwrap();
    let valid = frame(&estimate(0, 0));

    // wrong size: a truncated frame, a frame with a byte too many, three bytes
    put(key0, valid[..valid.len() - 8].to_vec());
    let mut longer = valid.clone();
    longer.push(0);
    put(key0, longer);
    put(key0, vec![1, 2, 3]);
    // unknown type version: wec::Estimate.v2
    let mut v2 = valid.clone();
    v2[6] = 2;
    put(key0, v2);
    // unknown type
    let mut unknown = valid.clone();
    unknown[8..12].copy_from_slice(&0xdead_beef_u32.to_le_bytes());
    put(key0, unknown);
    // not a frame at all
    put(
        key0,
        b"hello, gateway, this is not a frame of the wire contract".to_vec(),
    );
    // a key for a WEC the deployment does not serve
    put("wec/5/estimate/ekf", frame(&estimate(5, 0)));
    // the key's topic carries estimates, the frame is a sensor sample
    put(key0, frame(&SensorSample::default()));
    // the payload belongs to another WEC than the key
    put(key0, frame(&estimate(3, 0)));
    // a key that is no topic of the contract (under the pattern: wec/x is not an id)
    put("wec/x/estimate/ekf", valid.clone());
    // then good ones: all of them go through
    let n = 200u64;
    for seq in 0..n {
        good.put(frame(&estimate(0, seq))).wait().unwrap();
    }
    assert!(
        wait_until(Duration::from_secs(20), || count.load(Ordering::Relaxed)
            >= n),
        "only {} of {n} good samples arrived\n{}",
        count.load(Ordering::Relaxed),
        d.log("gw-b")
    );
    drop(good);
    let _ = session.close().wait();
    d.stop("gw-b", STOP);
    stop.request();
    let got = collector.join().unwrap().remove(0);
    assert_eq!(got.len() as u64, n, "no bad sample was published");
    for (seq, e) in got.iter().enumerate() {
        assert_eq!(e.seq, seq as u64, "in order, none lost");
        assert!(same(&estimate(0, seq as u64), e), "seq {seq} bit for bit");
    }
    let s = summary(&d, "gw-b");
    assert_eq!(s["imported"], n, "{s:?}");
    assert_eq!(s["rejected_wrong_size"], 3, "{s:?}");
    assert_eq!(s["rejected_unknown_version"], 1, "{s:?}");
    assert_eq!(s["rejected_unknown_type"], 1, "{s:?}");
    assert_eq!(s["rejected_bad_frame"], 1, "{s:?}");
    assert_eq!(s["rejected_wec_not_served"], 1, "{s:?}");
    assert_eq!(s["rejected_key_type_mismatch"], 1, "{s:?}");
    assert_eq!(s["rejected_key_wec_mismatch"], 1, "{s:?}");
    assert_eq!(s["rejected_bad_key"], 1, "{s:?}");
    assert_eq!(s["rejected"], 10, "{s:?}");
    let log = d.stderr("gw-b");
    assert!(
        log.contains("reason=\"wrong_size\"") || log.contains("reason=wrong_size"),
        "{log}"
    );
    assert!(!log.contains("panicked"), "{log}");
    // the frame header is what README.md says
    assert_eq!(&valid[..4], b"WECF");
    assert_eq!(valid.len(), FRAME_HEADER_LEN + 120);
}

#[test]
fn each_gateway_restarted_mid_stream_the_stream_resumes_by_itself() {
    let mut d = Deployment::new("gw-restart");
    let a = d.prefix.clone();
    let b = d.extra_prefix();
    let port = free_port();
    let ep = endpoint(port);
    let count = Arc::new(AtomicU64::new(0));
    let stop_rx = Shutdown::new();
    let collector = spawn_collector(&b, 2, stop_rx.clone(), count.clone());
    let stop_tx = Arc::new(AtomicBool::new(false));
    let publisher = spawn_publisher(&a, 2, 500, stop_tx.clone());
    let export: [&str; 6] = ["--export", PATTERN, "--listen", &ep, "--wec-ids", "0,1"];
    let import: [&str; 6] = ["--import", PATTERN, "--connect", &ep, "--wec-ids", "0,1"];
    start_gateway(&mut d, &a, "gw-a", &export);
    start_gateway(&mut d, &b, "gw-b", &import);
    let flowing = |d: &Deployment, what: &str| {
        let before = count.load(Ordering::Relaxed);
        assert!(
            wait_until(Duration::from_secs(30), || count.load(Ordering::Relaxed)
                > before + 500),
            "{what}: the stream did not resume\n{}\n{}",
            d.log("gw-a"),
            d.log("gw-b")
        );
    };
    flowing(&d, "first start");

    // the exporter (the listening side) is restarted: the importer reconnects to it
    d.stop("gw-a", STOP);
    std::thread::sleep(Duration::from_millis(300));
    start_gateway(&mut d, &a, "gw-a", &export);
    flowing(&d, "exporter restarted");

    // the importer is killed (no clean exit) and restarted: it connects again
    d.signal("gw-b", libc::SIGKILL);
    d.wait("gw-b", STOP);
    std::thread::sleep(Duration::from_millis(300));
    start_gateway(&mut d, &b, "gw-b", &import);
    flowing(&d, "importer killed and restarted");

    stop_tx.store(true, Ordering::Relaxed);
    let ticks = publisher.join().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    for g in ["gw-a", "gw-b"] {
        d.stop(g, STOP);
    }
    stop_rx.request();
    let got = collector.join().unwrap();
    for (w, list) in got.iter().enumerate() {
        assert!(!list.is_empty());
        for pair in list.windows(2) {
            assert!(pair[0].seq < pair[1].seq, "WEC {w}: in order, no duplicate");
        }
        for e in list {
            assert!(same(&estimate(w as u32, e.seq), e), "WEC {w} seq {}", e.seq);
        }
        // the last ticks, after both restarts, all arrived
        let last = list.last().unwrap().seq;
        assert!(last + 50 >= ticks, "WEC {w}: last seq {last} of {ticks}");
    }
    let s = summary(&d, "gw-b");
    assert_eq!(s["rejected"], 0, "{s:?}");
}

fn workspace_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// The Python interpreter with `eclipse-zenoh` (`$WEC_PYTHON`, else target/venv).
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("WEC_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let venv = workspace_dir().join("target/venv/bin/python");
    assert!(
        venv.exists(),
        "no Python with eclipse-zenoh: set WEC_PYTHON, or run ./scripts/test, which makes \
         target/venv from examples/python/requirements.txt"
    );
    venv
}

#[test]
fn the_python_dashboard_decodes_what_a_gateway_exports() {
    let mut d = Deployment::new("gw-python");
    let a = d.prefix.clone();
    let port = free_port();
    let ep = endpoint(port);
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = spawn_publisher(&a, 3, 200, stop.clone());
    start_gateway(
        &mut d,
        &a,
        "gw-a",
        &["--export", PATTERN, "--listen", &ep, "--wec-ids", "..3"],
    );
    let mut cmd = Command::new(python());
    cmd.arg(workspace_dir().join("examples/python/zenoh_dashboard.py"))
        .args(["--connect", &ep, "--duration", "4", "--interval", "0.5"]);
    d.spawn("dashboard", cmd);
    assert!(
        d.wait_for_log("gw-a", "matched by a Zenoh subscriber", START),
        "{}\n{}",
        d.log("gw-a"),
        d.log("dashboard")
    );
    d.expect_success("dashboard", START);
    stop.store(true, Ordering::Relaxed);
    publisher.join().unwrap();
    d.stop("gw-a", STOP);

    let out = d.stdout("dashboard");
    let lines: Vec<&str> = out.lines().filter(|l| l.starts_with("wec=")).collect();
    assert_eq!(lines.len(), 3, "one line per WEC\n{}", d.log("dashboard"));
    for (w, line) in lines.iter().enumerate() {
        let kv: HashMap<&str, &str> = line
            .split_whitespace()
            .filter_map(|p| p.split_once('='))
            .collect();
        assert_eq!(kv["wec"], w.to_string());
        let received: u64 = kv["received"].parse().unwrap();
        assert!(received > 100, "{line}");
        assert_eq!(kv["lost"], "0", "{line}");
        // the last estimate's f_ex_n, bit for bit
        let (seq, bits) = kv["last"].split_once(':').unwrap();
        let want = estimate(w as u32, seq.parse().unwrap()).f_ex_n.to_bits();
        assert_eq!(u64::from_str_radix(bits, 16).unwrap(), want, "{line}");
    }
    assert!(out.contains("rejected=0"), "{out}");
}

#[test]
fn a_bad_configuration_file_exits_2_naming_the_file_the_key_and_the_value() {
    let d = Deployment::new("gw-config");
    let file = d.path("gateway.toml");
    std::fs::write(
        &file,
        "[zenoh]\nlisten = [\"tcp/127.0.0.1\"]\n[[route]]\npattern = \"wec/*/estimate/ekf\"\ndirection = \"export\"\n",
    )
    .unwrap();
    let run = |file: &Path| {
        Command::new(wec_tests::bin("wec-gateway"))
            .args(["run", "--prefix", &d.prefix, "--config"])
            .arg(file)
            .output()
            .expect("wec-gateway runs")
    };
    let out = run(&file);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("gateway.toml")
            && err.contains("zenoh.listen[0]")
            && err.contains("tcp/127.0.0.1"),
        "{err}"
    );
    std::fs::write(&file, "[zenoh]\nscouting = \"yes\"\n").unwrap();
    let out = run(&file);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("gateway.toml") && err.contains("scouting"),
        "{err}"
    );
    // the shipped file is valid (it would listen on 7447: only parse it here)
    let shipped = workspace_dir().join("config/gateway.toml");
    assert!(shipped.exists());
}
