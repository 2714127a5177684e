//! Configuration and command lines (issue: faults and bad input): one test per rule. Each bad
//! input gives one line naming the file, the key, the value and the rule, exit code 2, and
//! nothing started (no iceoryx2 resource created under the deployment's prefix).

use std::process::Command;

use wec_config::estimator::BUILTIN_ESTIMATOR_TOML;
use wec_config::wec::BUILTIN_WEC_TOML;
use wec_tests::{Deployment, bin};

/// Runs the estimator with a bad estimator file or WEC file; returns its stderr.
fn rejected(d: &Deployment, estimator_toml: Option<&str>, wec_toml: Option<&str>) -> String {
    let mut cmd = Command::new(bin("wec-estimator"));
    cmd.args(["--prefix", &d.prefix]);
    if let Some(text) = estimator_toml {
        let p = d.path("estimator.toml");
        std::fs::write(&p, text).unwrap();
        cmd.arg("--estimator-config").arg(p);
    }
    if let Some(text) = wec_toml {
        let p = d.path("wec.toml");
        std::fs::write(&p, text).unwrap();
        cmd.arg("--wec-config").arg(p);
    }
    let out = cmd.output().expect("wec-estimator runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(2),
        "exit code 2 expected; stderr:\n{stderr}"
    );
    assert_eq!(
        stderr.trim().lines().count(),
        1,
        "one line expected:\n{stderr}"
    );
    assert!(
        d.leftovers().is_empty(),
        "nothing may start: {:?}",
        d.leftovers()
    );
    stderr
}

fn contains_all(s: &str, parts: &[&str]) {
    for p in parts {
        assert!(s.contains(p), "{p:?} missing in: {s}");
    }
}

#[test]
fn syntax_error() {
    let d = Deployment::new("cfgsyntax");
    let e = rejected(
        &d,
        Some(&BUILTIN_ESTIMATOR_TOML.replace("[daemon]", "[daemon")),
        None,
    );
    contains_all(&e, &["estimator.toml", "line "]);
}

#[test]
fn unknown_key() {
    let d = Deployment::new("cfgunknown");
    let e = rejected(
        &d,
        Some(&BUILTIN_ESTIMATOR_TOML.replace("[input]\n", "[input]\nmax_speed = 3\n")),
        None,
    );
    contains_all(&e, &["estimator.toml", "unknown field `max_speed`"]);
}

#[test]
fn wrong_type() {
    let d = Deployment::new("cfgtype");
    let e = rejected(
        &d,
        Some(&BUILTIN_ESTIMATOR_TOML.replace("nis_gate = 25.0", "nis_gate = \"high\"")),
        None,
    );
    contains_all(&e, &["estimator.toml", "invalid type", "line "]);
}

#[test]
fn negative_mass() {
    let d = Deployment::new("cfgmass");
    let e = rejected(
        &d,
        None,
        Some(&BUILTIN_WEC_TOML.replace("mass_kg = 30189.0", "mass_kg = -30189.0")),
    );
    contains_all(&e, &["wec.toml", "`floater.mass_kg` = -30189", "> 0"]);
}

#[test]
fn non_positive_sensor_period() {
    let d = Deployment::new("cfgts");
    for bad in ["0.0", "-0.001"] {
        let e = rejected(
            &d,
            None,
            Some(&BUILTIN_WEC_TOML.replace("period_s = 0.001", &format!("period_s = {bad}"))),
        );
        contains_all(
            &e,
            &["wec.toml", "`sensors.period_s`", "within 0.0001 ..= 0.01"],
        );
    }
}

#[test]
fn unstable_radiation_matrix() {
    let d = Deployment::new("cfgrad");
    let text = BUILTIN_WEC_TOML.replace("[0.0, 0.0, 1.0, 0.0],\n]", "[0.0, 0.0, 0.0, 1.0],\n]");
    let e = rejected(&d, None, Some(&text));
    contains_all(&e, &["wec.toml", "`radiation.a`", "must be stable"]);
}

#[test]
fn q_not_positive_definite() {
    let d = Deployment::new("cfgq");
    let text = BUILTIN_ESTIMATOR_TOML.replacen("q_z_m2_per_s = 1.0e-10", "q_z_m2_per_s = -1.0", 1);
    let e = rejected(&d, Some(&text), None);
    contains_all(
        &e,
        &[
            "estimator.toml",
            "`ekf.q_z_m2_per_s` = -1",
            "Q must be positive definite",
        ],
    );
}

#[test]
fn r_not_positive_definite() {
    let d = Deployment::new("cfgr");
    let text = replace_value(BUILTIN_ESTIMATOR_TOML, "r_z_m2 = ", "0.0");
    let e = rejected(&d, Some(&text), None);
    contains_all(
        &e,
        &[
            "estimator.toml",
            "`ekf.r_z_m2` = 0",
            "R must be positive definite",
        ],
    );
}

#[test]
fn wec_id_out_of_range() {
    let d = Deployment::new("cfgwec");
    let e = rejected(
        &d,
        Some(&BUILTIN_ESTIMATOR_TOML.replace("wecs = [0]", "wecs = [0, 10000]")),
        None,
    );
    contains_all(
        &e,
        &["estimator.toml", "`daemon.wecs[1]` = 10000", "0 ..= 9999"],
    );
}

#[test]
fn missing_file() {
    let d = Deployment::new("cfgmissing");
    let out = Command::new(bin("wec-estimator"))
        .args([
            "--prefix",
            &d.prefix,
            "--estimator-config",
            "/nonexistent/estimator.toml",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    contains_all(&stderr, &["/nonexistent/estimator.toml", "cannot read"]);
    assert!(d.leftovers().is_empty());
}

#[test]
fn bad_command_line_values() {
    let d = Deployment::new("cfgcli");
    let p = d.prefix.as_str();
    let cases: [(&[&str], &str); 3] = [
        (&["--prefix", p, "--wec-ids", "0,x"], "--wec-ids"),
        (&["--prefix", p, "--wait", "spin"], "spin"),
        (&["--prefix", "a/b"], "`daemon.ipc_prefix` = \"a/b\""),
    ];
    for (args, needle) in cases {
        let out = Command::new(bin("wec-estimator"))
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    assert!(d.leftovers().is_empty());
}

/// Replaces the value after `key` (up to the end of its line) in its first occurrence.
fn replace_value(text: &str, key: &str, value: &str) -> String {
    let start = text.find(key).expect("key present") + key.len();
    let end = start + text[start..].find(['\n', ' ']).unwrap();
    format!("{}{}{}", &text[..start], value, &text[end..])
}

#[test]
fn old_flag_spellings_still_work_with_a_warning() {
    let d = Deployment::new("cfgold");
    let p = d.path("estimator.toml");
    std::fs::write(&p, BUILTIN_ESTIMATOR_TOML).unwrap();
    let out = Command::new(bin("wec-estimator"))
        .args([
            "--prefix", &d.prefix, "--wecs", "0,3", "--check", "--config",
        ])
        .arg(&p)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    contains_all(
        &stderr,
        &[
            "`--config` is now `--estimator-config`",
            "`--wecs` is now `--wec-ids`",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("wecs = [0, 3]"), "{stdout}");
}
