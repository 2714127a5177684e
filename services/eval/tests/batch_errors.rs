//! The batch tool's input errors name the file, the line and (for a value) the column, and exit
//! with code 2.

use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_eval::batch::{self, BatchError, BatchOptions};

fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("wec-eval-{name}-"))
        .tempdir()
        .unwrap()
}

/// A sensors file of `n` rows at 1 kHz (optionally a 4th `seq` column), edited by `edit(row, line)`.
fn sensors(n: usize, edit: impl Fn(usize, String) -> String) -> String {
    let mut s = String::from("t_s,z_m,f_em_n\n");
    for k in 0..n {
        let t = k as f64 / 1000.0;
        s.push_str(&edit(
            k,
            format!("{t},{},{}", 0.1 * (t * 1.3).sin(), -500.0 * (t * 1.3).cos()),
        ));
        s.push('\n');
    }
    s
}

fn run_on(
    dir: &std::path::Path,
    text: &str,
    truth: Option<&str>,
) -> Result<batch::BatchOutcome, BatchError> {
    let path = dir.join("sensors.csv");
    std::fs::write(&path, text).unwrap();
    let truth_path = truth.map(|t| {
        let p = dir.join("truth.csv");
        std::fs::write(&p, t).unwrap();
        p
    });
    batch::run(&BatchOptions {
        sensors: path,
        out: dir.join("estimates.csv"),
        filter: FilterKind::Ekf,
        truth: truth_path,
        transient_s: None,
        wec: WecConfig::default(),
        hydro: wec_model::HydroTable::default(),
        estimator: EstimatorConfig::default(),
    })
}

#[test]
fn a_malformed_row_names_its_file_line_and_column() {
    let dir_tmp = temp_dir("malformed");
    let dir = dir_tmp.path();
    // Row 3 is line 5 (the header is line 1).
    let text = sensors(
        100,
        |k, row| if k == 3 { "0.003,1.0e,0".into() } else { row },
    );
    let e = run_on(dir, &text, None).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.ends_with(
            "sensors.csv:5: column 2 (`z_m`) = `1.0e`: must be a number (NaN, inf and -inf included)"
        ),
        "{msg}"
    );
    assert_eq!(e.exit_code(), 2);

    let text = sensors(100, |k, row| if k == 10 { "0.01,0.2".into() } else { row });
    let msg = run_on(dir, &text, None).unwrap_err().to_string();
    assert!(
        msg.contains("sensors.csv:12: 2 columns, expected 3 (`t_s,z_m,f_em_n`)"),
        "{msg}"
    );

    let text = sensors(
        100,
        |k, row| if k == 50 { row.replace(',', ";") } else { row },
    );
    let msg = run_on(dir, &text, None).unwrap_err().to_string();
    assert!(msg.contains("sensors.csv:52: 1 columns"), "{msg}");
}

#[test]
fn non_uniform_or_non_increasing_time_is_rejected() {
    let dir_tmp = temp_dir("time");
    let dir = dir_tmp.path();
    // A missing row (a jump of 2 ms) at row 40 = line 42.
    let text = sensors(100, |k, row| if k == 39 { String::new() } else { row });
    let e = run_on(dir, &text.replace("\n\n", "\n"), None).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("sensors.csv:41: column 1 (`t_s`) = `0.04`"),
        "{msg}"
    );
    assert!(msg.contains("the time column must be uniform"), "{msg}");
    assert_eq!(e.exit_code(), 2);

    // Jitter of 30 % at one row.
    let text = sensors(100, |k, row| {
        if k == 20 {
            row.replacen("0.02,", "0.0203,", 1)
        } else {
            row
        }
    });
    let msg = run_on(dir, &text, None).unwrap_err().to_string();
    assert!(
        msg.contains("sensors.csv:22: column 1 (`t_s`) = `0.0203`"),
        "{msg}"
    );

    // Time going backwards.
    let text = sensors(100, |k, row| {
        if k == 60 {
            row.replacen("0.06,", "0.058,", 1)
        } else {
            row
        }
    });
    let msg = run_on(dir, &text, None).unwrap_err().to_string();
    assert!(
        msg.contains(
            "sensors.csv:62: column 1 (`t_s`) = `0.058`: not after the previous row's t_s = 0.059 (line 61)"
        ),
        "{msg}"
    );

    // A period outside 100 us ..= 10 ms.
    let slow: String = std::iter::once("t_s,z_m,f_em_n".to_string())
        .chain((0..50).map(|k| format!("{},0,0", k as f64 * 0.05)))
        .collect::<Vec<_>>()
        .join("\n");
    let msg = run_on(dir, &slow, None).unwrap_err().to_string();
    assert!(
        msg.contains(
            "the sensor period (the median step of t_s) is 0.05 s: must be within 0.0001 ..= 0.01 s"
        ),
        "{msg}"
    );
}

#[test]
fn gaps_are_allowed_with_a_seq_column_and_a_truth_must_match() {
    let dir_tmp = temp_dir("gaps");
    let dir = dir_tmp.path();
    let mut text = String::from("t_s,z_m,f_em_n,seq\n");
    for k in (0..2000u64).filter(|k| !(500..505).contains(k)) {
        let t = k as f64 / 1000.0;
        text.push_str(&format!("{t},{},{},{k}\n", 0.1 * (t * 1.3).sin(), 0.0));
    }
    let o = run_on(dir, &text, None).unwrap();
    assert_eq!(
        (o.rows, o.period_s, o.counters.gap_filled),
        (1995, 0.001, 5)
    );

    let truth = "t_s,f_ex_n,v_mps\n0,1,1\n";
    let msg = run_on(dir, &text, Some(truth)).unwrap_err().to_string();
    assert!(
        msg.contains("truth.csv: 1 data rows: must have one row per row of"),
        "{msg}"
    );
}
