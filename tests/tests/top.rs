//! `wec-top --snapshot` against a running deployment: it discovers the estimators, shows one
//! row per WEC and filter with the heartbeat's counters, and prints the frame as plain text.

use std::process::Command;
use std::time::Duration;

use wec_tests::{Deployment, bin};

const LONG: Duration = Duration::from_secs(60);
const STOP: Duration = Duration::from_secs(10);

/// The `RECEIVED` column of the row of WEC `id` and filter `kind` in a snapshot, if present.
fn received(snapshot: &str, id: u32, kind: &str) -> Option<u64> {
    snapshot.lines().find_map(|line| {
        let cols: Vec<&str> = line
            .trim_start_matches('│')
            .trim_start_matches(['>', '!', ' '])
            .split_whitespace()
            .collect();
        // WEC FILT RATE RECEIVED ...
        if cols.len() > 4 && cols[0] == id.to_string() && cols[1] == kind {
            cols[3].parse().ok()
        } else {
            None
        }
    })
}

#[test]
fn snapshot_shows_the_estimators_of_a_deployment() {
    let mut d = Deployment::new("top");

    // an empty deployment: a frame that says so, exit 0
    d.start("top-empty", "wec-top", &["--snapshot", "--for-s", "1"]);
    d.expect_success("top-empty", LONG);
    let empty = d.stdout("top-empty");
    assert!(
        empty.contains("No estimator heartbeat yet"),
        "{}",
        d.log("top-empty")
    );

    d.start(
        "estimator",
        "wec-estimator",
        &["--wec-ids", "0,1", "--filter", "ekf"],
    );
    assert!(
        d.wait_for_log("estimator", "estimator running", LONG),
        "{}",
        d.log("estimator")
    );
    d.start(
        "plant",
        "wec-sim",
        &["run", "--wec-count", "2", "--duration", "10"],
    );
    assert!(
        d.wait_for_log("plant", "plant running", LONG),
        "{}",
        d.log("plant")
    );

    // a snapshot after 3 s; again (a few times, generously) if the heartbeats had not yet
    // counted a sample, e.g. on a loaded machine
    let mut last = String::new();
    let mut ok = false;
    for attempt in 0..5 {
        let label = format!("top{attempt}");
        d.start(&label, "wec-top", &["--snapshot", "--for-s", "3"]);
        d.expect_success(&label, LONG);
        last = d.stdout(&label);
        let counts = [received(&last, 0, "ekf"), received(&last, 1, "ekf")];
        if counts.iter().all(|c| c.is_some_and(|n| n > 0)) {
            ok = true;
            break;
        }
    }
    assert!(ok, "rows for WEC 0 and 1 with samples received:\n{last}");
    assert!(last.contains("2 WECs, 2 estimators"), "{last}");
    assert_eq!(received(&last, 0, "kf"), None, "no KF runs:\n{last}");
    assert_eq!(received(&last, 2, "ekf"), None, "no WEC 2:\n{last}");
    assert!(last.contains("WEC 0: f_ex [kN]"), "chart of WEC 0:\n{last}");
    d.expect_success("plant", LONG);
    d.stop("estimator", STOP);
}

#[test]
fn bad_arguments_exit_2_with_one_line() {
    for args in [
        &["--snapshot", "--prefix", "bad/prefix"][..],
        &["--snapshot", "--prefix", ""],
        &["--refresh-ms", "0"],
        &["--wec-ids", "zero"],
        &["--filter", "ukf"],
    ] {
        let out = Command::new(bin("wec-top"))
            .args(args)
            .output()
            .expect("wec-top runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
        let first = stderr.lines().next().unwrap_or_default();
        assert!(first.to_lowercase().contains("error"), "{args:?}: {stderr}");
    }
    // the prefix error is one line, naming the prefix
    let out = Command::new(bin("wec-top"))
        .args(["--snapshot", "--prefix", "bad/prefix"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("bad/prefix"), "{stderr}");
    // and without --snapshot too (no terminal is touched before the check)
    let out = Command::new(bin("wec-top"))
        .args(["--prefix", "bad/prefix"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}
