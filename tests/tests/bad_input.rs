//! Bad samples end to end (issue: faults and bad input): crafted CSV rows and crafted UDP
//! datagrams through the bridge into the estimator daemon. For every one: no crash, no
//! non-finite number in any published estimate, every sample flagged and counted, and the
//! daemon's counters add up (received = used + rejected + dropped).

use std::net::UdpSocket;
use std::time::Duration;

use wec_messages::{
    ESTIMATE_GAP_FILLED, ESTIMATE_SAMPLE_REJECTED, Estimate, EstimatorStatus, FilterKind,
    STATUS_SHUTTING_DOWN, estimate_service, status_service,
};
use wec_tests::{Deployment, wait_until};
use wec_transport::{Shutdown, TopicSubscriber, WaitConfig, Waiter, open_node};

const LONG: Duration = Duration::from_secs(60);
const STOP: Duration = Duration::from_secs(10);
const MAGIC: u32 = 0x3143_4557; // "WEC1" little-endian

/// A datagram as a data-acquisition box sends it (services/bridge/README.md): 40 bytes,
/// little-endian magic, wec id, seq, sample time, z, f_em.
fn datagram(wec: u32, seq: u64, t_ns: u64, z: f64, f: f64) -> Vec<u8> {
    let mut b = Vec::with_capacity(40);
    b.extend_from_slice(&MAGIC.to_le_bytes());
    b.extend_from_slice(&wec.to_le_bytes());
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&t_ns.to_le_bytes());
    b.extend_from_slice(&z.to_le_bytes());
    b.extend_from_slice(&f.to_le_bytes());
    b
}

/// Collects what the daemon publishes until its last heartbeat (sent when it shuts down).
struct Watch {
    estimates: TopicSubscriber<Estimate>,
    status: TopicSubscriber<EstimatorStatus>,
    received: Vec<Estimate>,
    last_status: Option<EstimatorStatus>,
}

impl Watch {
    fn poll(&mut self) {
        while let Some(e) = self.estimates.try_recv().unwrap() {
            self.received.push(e);
        }
        while let Some(s) = self.status.try_recv().unwrap() {
            self.last_status = Some(s);
        }
    }

    fn until(&mut self, mut done: impl FnMut(&Self) -> bool) -> bool {
        let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
        let shutdown = Shutdown::new();
        let t0 = std::time::Instant::now();
        while t0.elapsed() < LONG {
            waiter
                .wait(std::slice::from_ref(&self.estimates), &shutdown)
                .unwrap();
            self.poll();
            if done(self) {
                return true;
            }
        }
        false
    }

    fn assert_sound(&self) {
        for e in &self.received {
            assert!(e.is_finite(), "non-finite value published: {e:?}");
        }
        let s = self.last_status.expect("a status heartbeat");
        assert_eq!(
            s.received,
            s.used + s.rejected + s.dropped,
            "counters add up: {s:?}"
        );
    }
}

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn crafted_datagrams_are_flagged_counted_and_never_crash_the_service() {
    let mut d = Deployment::new("badudp");
    d.start("estimator", "wec-estimator", &["--wec-ids", "0"]);
    assert!(d.wait_for_log("estimator", "estimator running", LONG));
    let port = free_udp_port();
    let addr = format!("127.0.0.1:{port}");
    d.start(
        "bridge",
        "wec-bridge",
        &["udp", "--listen", &addr, "--wec", "0", "--period", "0.001"],
    );
    let node = open_node(&d.prefix, "test-watch").unwrap();
    let mut w = Watch {
        estimates: TopicSubscriber::open(&node, &estimate_service(0, FilterKind::Ekf)).unwrap(),
        status: TopicSubscriber::open(&node, &status_service(0, FilterKind::Ekf)).unwrap(),
        received: Vec::new(),
        last_status: None,
    };
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    // The bridge is listening once a datagram comes back as an estimate.
    let mut seq = 0u64;
    let send = |b: &[u8]| {
        sock.send_to(b, &addr).unwrap();
        std::thread::sleep(Duration::from_micros(300));
    };
    let good = |seq: u64| {
        datagram(
            0,
            seq,
            seq * 1_000_000,
            0.01 * (seq as f64 * 0.01).sin(),
            -100.0,
        )
    };
    assert!(wait_until(LONG, || {
        send(&good(seq));
        seq += 1;
        w.poll();
        !w.received.is_empty()
    }));
    for _ in 0..200 {
        send(&good(seq));
        seq += 1;
    }
    let t = |s: u64| s * 1_000_000;
    let crafted: Vec<Vec<u8>> = vec![
        datagram(0, seq, t(seq), f64::NAN, 0.0),
        datagram(0, seq + 1, t(seq + 1), f64::INFINITY, 0.0),
        datagram(0, seq + 2, t(seq + 2), 0.0, f64::NEG_INFINITY),
        datagram(0, seq + 3, t(seq + 3), 1e300, 0.0),
        datagram(0, seq + 4, t(seq + 4), 0.0, 1e300),
        datagram(0, seq + 5, t(seq + 5), 80.0, 0.0), // beyond the floater's stroke
        datagram(0, seq + 6, t(seq + 6), 0.0, -5.0e7), // beyond the generator
        datagram(0, seq + 6, t(seq + 6), 0.0, 0.0),  // duplicate
        datagram(0, seq + 3, t(seq + 3), 0.0, 0.0),  // reordered
        datagram(0, seq + 7, 0, 0.0, 0.0),           // time stamp going backwards
        datagram(1, seq + 8, t(seq + 8), 0.0, 0.0),  // another WEC's sample: the bridge drops it
        datagram(0, seq + 9, t(seq + 9), 0.0, 0.0)[..30].to_vec(), // truncated
        [datagram(0, seq + 9, t(seq + 9), 0.0, 0.0), vec![0; 24]].concat(), // oversized
        {
            let mut b = datagram(0, seq + 9, t(seq + 9), 0.0, 0.0);
            b[0] ^= 0xff; // bad magic
            b
        },
        datagram(0, seq + 9 + 9, t(seq + 18), 0.0, 0.0), // a gap of 9
        datagram(0, seq + 19 + 1_000_000, t(seq + 1_000_019), 0.0, 0.0), // a gap of 10^6: reset
    ];
    for b in &crafted {
        send(b);
    }
    let last = seq + 1_000_020;
    for s in last..last + 500 {
        send(&good(s));
    }
    assert!(
        w.until(|w| w.received.last().is_some_and(|e| e.seq == last + 499)),
        "the filter works again after the bad stretch"
    );
    d.stop("bridge", STOP);
    d.stop("estimator", STOP);
    assert!(
        w.until(|w| w
            .last_status
            .is_some_and(|s| s.flags & STATUS_SHUTTING_DOWN != 0))
            || w.last_status.is_some()
    );
    w.assert_sound();
    let s = w.last_status.unwrap();
    let flagged = |f: u32| w.received.iter().filter(|e| e.flags & f != 0).count();
    assert!(
        flagged(ESTIMATE_SAMPLE_REJECTED) >= 8,
        "rejected samples are flagged: {s:?}"
    );
    assert!(
        flagged(ESTIMATE_GAP_FILLED) >= 1,
        "a bridged gap is flagged"
    );
    assert!(
        s.dropped >= 2,
        "the duplicate and the reordered sample are dropped: {s:?}"
    );
    assert!(s.resets >= 1, "the 10^6 gap resets the filter: {s:?}");
    let log = d.log("bridge");
    for reason in ["truncated", "oversized", "magic", "wec"] {
        assert!(
            log.to_lowercase().contains(reason),
            "the bridge counts {reason} datagrams:\n{log}"
        );
    }
}

#[test]
fn malformed_csv_rows_are_reported_and_never_published() {
    let mut d = Deployment::new("badcsv");
    let csv = d.path("bad.csv");
    let mut text = String::from("t_s,z_m,f_em_n\n");
    for k in 0..300 {
        let t = k as f64 * 0.001;
        match k {
            100 => text.push_str("0.1,abc,0\n"),           // not a number
            101 => text.push_str("0.101,0.0\n"),           // missing column
            102 => text.push_str(&format!("{t},NaN,0\n")), // parses, non-finite: flagged downstream
            103 => text.push_str(&format!("{t},inf,1e300\n")),
            _ => text.push_str(&format!("{t},{},{}\n", 0.01 * (t * 3.0).sin(), -50.0)),
        }
    }
    std::fs::write(&csv, text).unwrap();
    d.start("estimator", "wec-estimator", &["--wec-ids", "0"]);
    assert!(d.wait_for_log("estimator", "estimator running", LONG));
    let node = open_node(&d.prefix, "test-watch").unwrap();
    let mut w = Watch {
        estimates: TopicSubscriber::open(&node, &estimate_service(0, FilterKind::Ekf)).unwrap(),
        status: TopicSubscriber::open(&node, &status_service(0, FilterKind::Ekf)).unwrap(),
        received: Vec::new(),
        last_status: None,
    };
    d.start(
        "bridge",
        "wec-bridge",
        &[
            "csv",
            "--file",
            csv.to_str().unwrap(),
            "--pace",
            "file",
            "--wait-subscribers",
            "1",
        ],
    );
    d.expect_success("bridge", LONG);
    assert!(w.until(|w| w.received.last().is_some_and(|e| e.seq == 299)));
    d.stop("estimator", STOP);
    assert!(
        w.until(|w| w
            .last_status
            .is_some_and(|s| s.flags & STATUS_SHUTTING_DOWN != 0))
            || w.last_status.is_some()
    );
    w.assert_sound();
    let seqs: Vec<u64> = w.received.iter().map(|e| e.seq).collect();
    assert!(
        !seqs.contains(&100) && !seqs.contains(&101),
        "malformed rows are never published"
    );
    let rejected: Vec<u64> = w
        .received
        .iter()
        .filter(|e| e.flags & ESTIMATE_SAMPLE_REJECTED != 0)
        .map(|e| e.seq)
        .collect();
    assert_eq!(
        rejected,
        vec![102, 103],
        "non-finite rows reach the daemon flagged and are rejected there"
    );
    let log = d.log("bridge");
    assert!(
        log.contains("bad.csv:102:") && log.contains("bad.csv:103:"),
        "malformed rows are named by line:\n{log}"
    );
}
