//! The `wec-sim` binary: determinism of `record`, configuration errors, help.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn wec_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wec-sim"))
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("run wec-sim")
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wec-sim-cli-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn record(scenario: &str, duration_s: &str, dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "record",
        "--scenario",
        scenario,
        "--duration",
        duration_s,
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = wec_sim(&args);
    assert!(
        out.status.success(),
        "wec-sim {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn same_seeds_give_byte_identical_files_other_seeds_other_waves() {
    for scenario in ["s1", "s4"] {
        let (a, b, c) = (temp_dir("a"), temp_dir("b"), temp_dir("c"));
        let out = record(scenario, "5", &a, &[]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("x real time"), "{stdout}");
        record(scenario, "5", &b, &[]);
        record(scenario, "5", &c, &["--wec-index", "1"]);
        for f in ["sensors.csv", "truth.csv"] {
            let (fa, fb, fc) = (
                std::fs::read(a.join(f)).unwrap(),
                std::fs::read(b.join(f)).unwrap(),
                std::fs::read(c.join(f)).unwrap(),
            );
            assert_eq!(fa, fb, "{scenario}: {f} differs between identical runs");
            assert_ne!(fa, fc, "{scenario}: {f} is the same for another seed");
        }
        let truth = std::fs::read_to_string(a.join("truth.csv")).unwrap();
        let lines: Vec<&str> = truth.lines().collect();
        assert_eq!(lines.len(), 5001, "header + 5 s at 1 kHz");
        assert!(lines[0].starts_with("t_s,eta_m,f_ex_n,z_m,v_mps,f_em_n,power_w"));
        let other = std::fs::read_to_string(c.join("truth.csv")).unwrap();
        let eta = |text: &str| -> Vec<f64> {
            text.lines()
                .skip(1)
                .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
                .collect()
        };
        assert!(
            eta(&truth)
                .iter()
                .zip(eta(&other))
                .any(|(x, y)| (x - y).abs() > 0.05)
        );
        for d in [a, b, c] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}

#[test]
fn scenario_file_path_works_like_the_builtin() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios/s3.toml");
    let (a, b) = (temp_dir("file"), temp_dir("name"));
    record(path.to_str().unwrap(), "1", &a, &[]);
    record("s3", "1", &b, &[]);
    assert_eq!(
        std::fs::read(a.join("sensors.csv")).unwrap(),
        std::fs::read(b.join("sensors.csv")).unwrap()
    );
    let n = std::fs::read_to_string(a.join("sensors.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(n, 1001);
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// A configuration error: exit code 2 and exactly one line on stderr.
fn assert_config_error(out: &Output, want: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "not one line: {stderr}");
    assert!(lines[0].contains(want), "{stderr}");
}

#[test]
fn rejects_invalid_config_and_unknown_scenario_with_exit_code_2() {
    let dir = temp_dir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("wec.toml");
    let text = wec_config::wec::BUILTIN_WEC_TOML.replace("mass_kg = 30189.0", "mass_kg = -5.0");
    std::fs::write(&bad, text).unwrap();
    let out_dir = dir.join("out");
    let out = wec_sim(&[
        "record",
        "--scenario",
        "s1",
        "--wec-config",
        bad.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_config_error(
        &out,
        &format!(
            "{}: `floater.mass_kg` = -5: must be a finite number of kg > 0",
            bad.display()
        ),
    );
    assert!(!out_dir.exists(), "nothing is written on a config error");

    let out = wec_sim(&[
        "record",
        "--scenario",
        "s9",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_config_error(
        &out,
        "unknown scenario `s9`: not a built-in scenario (s0, s1, s2, s3, s4) and not a file",
    );

    let bad_scenario = dir.join("s.toml");
    let text = wec_config::scenario::BUILTIN_SCENARIOS[3]
        .1
        .replace("hs_m = 2.75", "hs_m = -1.0");
    std::fs::write(&bad_scenario, text).unwrap();
    let out = wec_sim(&[
        "record",
        "--scenario",
        bad_scenario.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_config_error(&out, "`sea.hs_m` = -1: must be a finite number of m > 0");

    let missing = dir.join("missing.toml");
    let out = wec_sim(&["check-sea", "--wec-config", missing.to_str().unwrap()]);
    assert_config_error(&out, "cannot read");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn help_explains_every_flag() {
    let out = wec_sim(&["record", "--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--scenario",
        "--duration",
        "--out",
        "--wec-config",
        "--hydro",
        "--wec-index",
    ] {
        assert!(help.contains(flag), "record --help lacks {flag}: {help}");
    }
    let out = wec_sim(&["--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("record") && help.contains("check-sea"),
        "{help}"
    );
}
