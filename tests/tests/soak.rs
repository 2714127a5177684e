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
            "3",
            "--wec-count",
            "4",
            "--threads",
            "2",
            "--baseline",
            "--out",
            &out_arg,
        ],
    );
    d.expect_success("soak", Duration::from_secs(180));
    let json = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    let floor = std::fs::read_to_string(out.join("baseline").join("soak.json"))
        .expect("the floor's own soak.json");
    assert_eq!(top_level_u64(&json, "lost"), 0, "{}", d.stdout("soak"));
    assert_eq!(top_level_u64(&floor, "lost"), 0, "{}", d.stdout("soak"));
    assert!(floor.contains("bare relay"), "the floor ran the relay");
    for key in ["\"baseline\": {", "\"p50_ratio\"", "\"p999_ratio\""] {
        assert!(json.contains(key), "no {key} in soak.json");
    }
    let stdout = d.stdout("soak");
    assert!(stdout.contains("against the floor"), "{stdout}");
    assert!(stdout.contains("2 thread(s)"), "{stdout}");
}
