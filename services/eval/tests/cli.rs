//! The binary: exit codes, one-line errors, and the files an evaluation writes (figures render).

use std::path::Path;
use std::process::{Command, Output};

use wec_config::{Scenario, WecConfig};

use wec_model::HydroTable;

fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("wec-eval-cli-{name}-"))
        .tempdir()
        .unwrap()
}

fn wec_eval(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wec-eval"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_config_error_exits_2_with_one_line() {
    let o = wec_eval(&["--wec-config", "/nonexistent/wec.toml", "--duration", "40"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("ERROR") && err.contains("/nonexistent/wec.toml: cannot read"),
        "{err}"
    );

    let o = wec_eval(&["--scenario", "s9", "--duration", "40"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("unknown scenario `s9`"),
        "{}",
        stderr(&o)
    );

    let o = wec_eval(&["--duration", "20"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--duration 20: must be"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn evaluation_writes_summary_report_and_figure() {
    let out_tmp = temp_dir("eval");
    let out = out_tmp.path();
    let o = wec_eval(&[
        "--scenario",
        "s1",
        "--duration",
        "40",
        "--transient",
        "10",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("S1 ") && stdout.contains("(93.91)"),
        "{stdout}"
    );
    assert!(stdout.contains("checks pass"), "{stdout}");

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rows = json["scores"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, filter) in rows.iter().zip(["ekf", "kf"]) {
        assert_eq!(row["scenario"], "s1");
        assert_eq!(row["filter"], filter);
        for key in ["nmse_fex", "nmse_v", "ied", "duration_s", "transient_s"] {
            assert!(row[key].is_f64(), "{key}: {row}");
        }
        assert_eq!(row["transient_s"], 10.0);
    }
    assert_eq!(rows[0]["paper_nmse_fex"], 93.91);
    // The closed loop: the baselines, then every law, each with the power list's keys.
    let power = json["power"].as_array().unwrap();
    let names: Vec<&str> = power
        .iter()
        .map(|r| r["controller"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "resistive-40ohm",
            "passive-best",
            "passive",
            "velocity-tracking",
            "feedforward",
            "predictive"
        ]
    );
    for row in power {
        assert_eq!(row["scenario"], "s1");
        for key in [
            "absorbed_power_w",
            "electrical_power_w",
            "fraction_of_limit",
        ] {
            assert!(row[key].is_f64(), "{key}: {row}");
        }
        assert!(row["violations"].is_u64(), "{row}");
    }
    assert!(stdout.contains("| S1 | passive-best ("), "{stdout}");

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for part in [
        "## Results",
        "## Targets",
        "## Settings",
        "## How the numbers were made",
        "fig_s1.png",
        "power_s1.png",
        "## Power of the closed loop",
        "indicative",
    ] {
        assert!(report.contains(part), "{part}");
    }
    let fig = std::fs::metadata(out.join("fig_s1.png")).unwrap().len();
    assert!(fig > 30_000, "fig_s1.png: {fig} bytes");
}

fn record(dir: &Path, seconds: f64) {
    let (wec, hydro) = (WecConfig::default(), HydroTable::default());
    let mut plant = wec_plant::Plant::new(&wec, &Scenario::builtin("s3").unwrap(), &hydro).unwrap();
    wec_plant::record::record(&mut plant, seconds, dir).unwrap();
}

#[test]
fn batch_scores_against_a_truth_and_reports_a_bad_row() {
    let dir_tmp = temp_dir("batch");
    let dir = dir_tmp.path();
    record(dir, 10.0);
    let s = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let o = wec_eval(&[
        "batch",
        "--sensors",
        &s("sensors.csv"),
        "--filter",
        "kf",
        "--out",
        &s("est.csv"),
        "--truth",
        &s("truth.csv"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("Ts = 0.001 s"), "{stdout}");
    assert!(
        stdout.contains("KF against") && stdout.contains("after 0 s (10000 samples): NMSE f_ex"),
        "{stdout}"
    );
    let est = std::fs::read_to_string(dir.join("est.csv")).unwrap();
    assert_eq!(est.lines().count(), 10_001);
    assert_eq!(
        est.lines().next(),
        Some("t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq")
    );

    let mut text = std::fs::read_to_string(dir.join("sensors.csv")).unwrap();
    text = text.replacen("\n0.005,", "\n0.005,zz", 1);
    std::fs::write(dir.join("bad.csv"), text).unwrap();
    let o = wec_eval(&["batch", "--sensors", &s("bad.csv"), "--out", &s("est2.csv")]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("bad.csv:7: column 2 (`z_m`) = `zz"), "{err}");
}
