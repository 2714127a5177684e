//! systemd readiness and watchdog: `wec-estimator` under a `NOTIFY_SOCKET` that the test opens
//! itself says READY=1 once its services are open, feeds the watchdog from its event loop
//! (WATCHDOG=1 at half of WATCHDOG_USEC) and says STOPPING=1 on SIGTERM, then exits 0.

use std::os::unix::net::UnixDatagram;
use std::process::Command;
use std::time::{Duration, Instant};

use wec_tests::{Deployment, bin};

/// Reads datagrams until `want` has arrived `times` times or `timeout` passed; every message
/// read, in order.
fn read_until(sock: &UnixDatagram, want: &str, times: usize, timeout: Duration) -> Vec<String> {
    let deadline = Instant::now() + timeout;
    let mut seen = Vec::new();
    let mut buf = [0u8; 4096];
    while Instant::now() < deadline
        && seen.iter().filter(|m: &&String| m.contains(want)).count() < times
    {
        if let Ok(n) = sock.recv(&mut buf) {
            seen.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
    }
    seen
}

#[test]
fn the_estimator_notifies_ready_feeds_the_watchdog_and_says_stopping() {
    let mut d = Deployment::new("sdnotify");
    let path = d.path("notify.sock");
    let sock = UnixDatagram::bind(&path).expect("bind the notify socket");
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut cmd = Command::new(bin("wec-estimator"));
    cmd.args(["--prefix", &d.prefix, "--wec-ids", "0", "--filter", "ekf"])
        .env("NOTIFY_SOCKET", &path)
        // WatchdogSec=1: a ping at least every 0.5 s.
        .env("WATCHDOG_USEC", "1000000");
    d.spawn("estimator", cmd);

    let first = read_until(&sock, "READY=1", 1, Duration::from_secs(30));
    let ready = first.iter().find(|m| m.contains("READY=1"));
    assert!(
        ready.is_some(),
        "no READY=1: {first:?}\n{}",
        d.log("estimator")
    );
    assert!(
        ready.unwrap().contains("STATUS=serving 1 WEC(s)"),
        "{first:?}"
    );
    let pings = read_until(&sock, "WATCHDOG=1", 3, Duration::from_secs(30));
    let n = pings.iter().filter(|m| m.contains("WATCHDOG=1")).count();
    assert!(
        n >= 3,
        "{n} watchdog pings: {pings:?}\n{}",
        d.log("estimator")
    );

    d.signal("estimator", libc::SIGTERM);
    let last = read_until(&sock, "STOPPING=1", 1, Duration::from_secs(30));
    assert!(
        last.iter().any(|m| m.contains("STOPPING=1")),
        "no STOPPING=1: {last:?}"
    );
    d.expect_success("estimator", Duration::from_secs(30));
}

#[test]
fn without_a_notify_socket_nothing_is_sent_and_the_daemon_runs() {
    let mut d = Deployment::new("sdnone");
    let mut cmd = Command::new(bin("wec-estimator"));
    cmd.args(["--prefix", &d.prefix, "--wec-ids", "0"])
        .env_remove("NOTIFY_SOCKET")
        .env("WATCHDOG_USEC", "1000000");
    d.spawn("estimator", cmd);
    assert!(
        d.wait_for_log("estimator", "estimator running", Duration::from_secs(30)),
        "{}",
        d.log("estimator")
    );
    d.stop("estimator", Duration::from_secs(30));
    assert!(!d.stderr("estimator").contains("notification failed"));
}
