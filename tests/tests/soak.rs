//! The soak as a user runs it: `wec-soak` starts the synthetic publisher, the estimator daemon
//! and the latency probe as processes, runs them at 1 kHz for 10 s (600 s with `WEC_LONG=1`),
//! and must report no lost sample, exit 0 and write its figure.
//!
//! No latency is asserted: the figures depend on the machine and its load (the report says so);
//! they are for reading, not for failing a test.

use std::time::Duration;

use wec_tests::{Deployment, long_runs};

/// The integer value of top-level key `key` in the pretty-printed soak.json (top-level keys are
/// indented by two spaces).
fn top_level_u64(json: &str, key: &str) -> u64 {
    let needle = format!("  \"{key}\": ");
    let line = json
        .lines()
        .find(|l| l.starts_with(&needle))
        .unwrap_or_else(|| panic!("no top-level `{key}` in soak.json:\n{json}"));
    line[needle.len()..]
        .trim_end_matches(',')
        .parse()
        .unwrap_or_else(|e| panic!("`{line}`: {e}"))
}

#[test]
fn soak_at_1khz_loses_nothing() {
    let duration_s: u64 = if long_runs() { 600 } else { 10 };
    let rate_hz: u64 = 1000;
    let mut d = Deployment::new("soak");
    let out = d.path("report");
    let out_arg = out.display().to_string();
    let duration = duration_s.to_string();
    d.start(
        "soak",
        "wec-soak",
        &[
            "--duration",
            &duration,
            "--rate",
            "1000",
            "--wec-count",
            "1",
            "--out",
            &out_arg,
        ],
    );
    d.expect_success("soak", Duration::from_secs(duration_s + 90));
    let json = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    let lost = top_level_u64(&json, "lost");
    let samples = top_level_u64(&json, "samples");
    assert_eq!(lost, 0, "{}", d.stdout("soak"));
    assert!(
        samples >= duration_s * rate_hz * 9 / 10,
        "only {samples} samples measured\n{}",
        d.stdout("soak")
    );
    assert!(json.contains("\"e2e_us\""), "no e2e_us in soak.json");
    let png = std::fs::metadata(out.join("soak.png")).expect("soak.png");
    assert!(png.len() > 1000, "soak.png is only {} bytes", png.len());
    println!("{}", d.stdout("soak"));
}

/// `--baseline --rounds 2`: floor, run, floor, run, each pair in its own round-N directory,
/// and the report in `--out` with both rounds' ratios and their medians. (One round, the
/// floor in `--out`/baseline, is the farm test's.)
#[test]
fn soak_with_its_floor_reports_the_ratio_to_a_bare_relay() {
    let mut d = Deployment::new("soakfloor");
    let out = d.path("report");
    let out_arg = out.display().to_string();
    d.start(
        "soak",
        "wec-soak",
        &[
            "--duration",
            "2",
            "--wec-count",
            "4",
            "--threads",
            "2",
            "--baseline",
            "--rounds",
            "2",
            "--out",
            &out_arg,
        ],
    );
    d.expect_success("soak", Duration::from_secs(300));
    let stdout = d.stdout("soak");
    let json = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    assert_eq!(top_level_u64(&json, "lost"), 0, "{stdout}");
    for round in ["round-1", "round-2"] {
        let run = std::fs::read_to_string(out.join(round).join("soak.json"))
            .unwrap_or_else(|e| panic!("{round}/soak.json: {e}"));
        let floor = std::fs::read_to_string(out.join(round).join("baseline").join("soak.json"))
            .unwrap_or_else(|e| panic!("{round}/baseline/soak.json: {e}"));
        assert_eq!(top_level_u64(&run, "lost"), 0, "{stdout}");
        assert_eq!(top_level_u64(&floor, "lost"), 0, "{stdout}");
        assert!(
            floor.contains("bare relay"),
            "{round}: the floor ran the relay"
        );
        assert!(
            !run.contains("bare relay"),
            "{round}: the run ran the estimator"
        );
        assert!(run.contains("\"p50_ratio\""), "{round}: no ratio");
    }
    for key in [
        "\"baseline\": {",
        "\"p50_ratio\"",
        "\"p999_ratio\"",
        "\"rounds\": [",
        "\"p50_ratio_median\"",
        "\"p999_ratio_median\"",
    ] {
        assert!(json.contains(key), "no {key} in soak.json");
    }
    assert_eq!(
        json.matches("\"floor_p50_us\"").count(),
        2,
        "two rounds in soak.json"
    );
    assert!(stdout.contains("against the floor"), "{stdout}");
    assert!(stdout.contains("round 2: p50"), "{stdout}");
    assert!(stdout.contains("median of 2 rounds"), "{stdout}");
    assert!(stdout.contains("2 thread(s)"), "{stdout}");
}

#[test]
fn soak_rounds_need_the_floor() {
    let out = std::process::Command::new(wec_tests::bin("wec-soak"))
        .args(["--rounds", "3"])
        .output()
        .expect("wec-soak runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--baseline"), "{err}");
}

/// `--closed-loop`: the plant with its active power take-off as the source, `wec-controller`
/// driving it from the estimates. The report has the loop section (the plant's account of the
/// commands and their timing) and the controller's row; every process ends cleanly. No latency
/// is asserted, nor how many periods got their command in time (that is the load's): only that
/// the loop ran and its accounts add up.
#[test]
fn soak_runs_the_closed_loop() {
    let duration_s: u64 = 3;
    let mut d = Deployment::new("soakloop");
    let out = d.path("report");
    let out_arg = out.display().to_string();
    let duration = duration_s.to_string();
    d.start(
        "soak",
        "wec-soak",
        &[
            "--closed-loop",
            "feedforward",
            "--duration",
            &duration,
            "--out",
            &out_arg,
        ],
    );
    // The soak exits 0 only if no sample was lost and every process (plant, estimator, probe,
    // controller) ran to the end and stopped cleanly.
    d.expect_success("soak", Duration::from_secs(duration_s + 120));
    let stdout = d.stdout("soak");
    let text = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("soak.json parses");
    assert_eq!(json["passed"], true, "{stdout}");
    assert_eq!(
        json["failures"].as_array().map(Vec::len),
        Some(0),
        "{stdout}"
    );
    assert_eq!(json["config"]["source"], "plant", "{stdout}");
    let l = &json["closed_loop"];
    assert_eq!(l["law"], "feedforward", "{text}");
    assert_eq!(l["plant_wait"], "event", "{text}");
    // How many commands arrive within their period depends on the machine's load (on a loaded
    // 2-core host 1,172 of 3,000 did, and the plant reads the newest per period), so no share
    // of the periods is asserted: the loop ran, and its accounts add up.
    let received = l["commands_received"].as_u64().expect("commands_received");
    assert!(received > 0, "no command reached the plant\n{stdout}");
    let applied = l["commands_applied"].as_u64().expect("commands_applied");
    let rejected = l["commands_rejected"].as_u64().expect("commands_rejected");
    assert!(applied > 0, "{text}");
    assert_eq!(applied + rejected, received, "{text}");
    let late = l["late_periods"].as_u64().expect("late_periods");
    let loop_periods = l["periods"].as_u64().expect("periods");
    assert!(late <= loop_periods, "{text}");
    assert!(l["late_fraction"].as_f64().is_some(), "{text}");
    let lat = &l["latency_us"];
    for key in ["p50", "p90", "p99", "p999", "max"] {
        assert!(lat[key].as_f64().is_some(), "no loop latency {key}: {text}");
    }
    assert_eq!(lat["count"].as_u64(), Some(received), "{text}");
    let controller = &json["processes"]["controller"];
    assert!(controller["pid"].as_u64().is_some(), "{text}");
    assert!(
        controller["peak_rss_kb"].as_u64().unwrap_or(0) > 0,
        "{text}"
    );
    // The printed report: the loop's row and lines, the controller's row.
    for needle in [
        "closed loop, `feedforward`",
        "| loop ",
        "late periods",
        "commands: ",
        "| controller ",
        "result: PASS",
    ] {
        assert!(stdout.contains(needle), "no `{needle}` in:\n{stdout}");
    }
    println!("{stdout}");
}

/// Without `--closed-loop` the report has no loop section and no controller.
#[test]
fn soak_without_the_closed_loop_has_no_loop_section() {
    let mut d = Deployment::new("soaknoloop");
    let out = d.path("report");
    let out_arg = out.display().to_string();
    d.start(
        "soak",
        "wec-soak",
        &["--duration", "2", "--source", "plant", "--out", &out_arg],
    );
    d.expect_success("soak", Duration::from_secs(120));
    let text = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    assert!(!text.contains("\"closed_loop\""), "{text}");
    assert!(!text.contains("\"controller\""), "{text}");
    let stdout = d.stdout("soak");
    assert!(!stdout.contains("closed loop"), "{stdout}");
    assert!(!stdout.contains("| controller"), "{stdout}");
}

/// A soak whose estimator exits during start-up (here: two threads for one WEC, which the
/// daemon refuses) fails with the daemon's reason and leaves no file of its own iceoryx2 prefix
/// (`soak<pid>_`) behind: not the dead daemon's node, not the prefix's shared segment.
#[test]
fn a_soak_that_fails_at_start_up_says_why_and_leaves_nothing_behind() {
    let mut d = Deployment::new("soakfail");
    let out = d.path("report").display().to_string();
    let args = [
        "--wec-count",
        "1",
        "--threads",
        "2",
        "--duration",
        "2",
        "--out",
        &out,
    ];
    let pid = d.start_with("soak", "wec-soak", &args, false);
    let status = d.wait("soak", Duration::from_secs(120));
    let log = d.log("soak");
    assert!(status.is_some_and(|s| !s.success()), "{status:?}\n{log}");
    assert!(log.contains("must not exceed the number of WECs"), "{log}");
    let prefix = format!("soak{pid}_");
    let mut left = Vec::new();
    for dir in [
        "/dev/shm",
        "/tmp/iceoryx2",
        "/tmp/iceoryx2/services",
        "/tmp/iceoryx2/nodes",
    ] {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                left.push(e.path());
            }
        }
    }
    assert!(left.is_empty(), "left behind: {left:?}\n{log}");
}
