//! A `wec-record` recording of a run with a duplicated and a late (out-of-order) sample replays
//! through `wec-eval batch` as the daemon ran it: the rows the daemon's channel drops are
//! dropped and counted, and the estimates are exactly what the channel publishes.

use std::process::Command;

use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_eval::batch::{self, BatchOptions};
use wec_eval::feed;
use wec_formats::{CsvWriter, ESTIMATES_HEADER, SENSORS_HEADER};
use wec_messages::SensorSample;

fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("wec-eval-{name}-"))
        .tempdir()
        .unwrap()
}

/// 3000 samples at 1 kHz as they arrived (3001 rows): seq 500 twice, 1001 before 1000.
fn arrivals() -> Vec<SensorSample> {
    let sample = |k: u64| {
        let t = k as f64 / 1000.0;
        feed::sensor_sample_ns(
            k,
            k * 1_000_000,
            0.1 * (t * 1.3).sin(),
            -500.0 * (t * 1.3).cos(),
        )
    };
    let mut order: Vec<u64> = (0..3000).collect();
    order.insert(501, 500);
    let i = order.iter().position(|&k| k == 1000).unwrap();
    order.swap(i, i + 1);
    order.into_iter().map(sample).collect()
}

#[test]
fn duplicate_and_late_rows_are_dropped_as_the_daemon_drops_them() {
    let dir_tmp = temp_dir("replay");
    let dir = dir_tmp.path();
    let sensors = dir.join("sensors.csv");
    let samples = arrivals();
    let mut w = CsvWriter::create(&sensors, SENSORS_HEADER).unwrap();
    for s in &samples {
        w.write_sensors(s).unwrap();
    }
    w.flush().unwrap();
    drop(w);

    // The binary: exit 0, the drops reported.
    let out = dir.join("cli.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_wec-eval"))
        .args(["batch", "--sensors"])
        .arg(&sensors)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("3001 rows, Ts = 0.001 s") && stdout.contains("2999 EKF estimates"),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 duplicate or late rows dropped"),
        "{stdout}"
    );

    // The library: the counters, and the estimates equal the channel's.
    let (wec, estimator) = (WecConfig::default(), EstimatorConfig::default());
    let out = dir.join("lib.csv");
    let o = batch::run(&BatchOptions {
        sensors: sensors.clone(),
        out: out.clone(),
        filter: FilterKind::Ekf,
        truth: None,
        transient_s: None,
        wec: wec.clone(),
        hydro: wec_model::HydroTable::default(),
        estimator: estimator.clone(),
    })
    .unwrap();
    assert_eq!((o.rows, o.estimates, o.period_s), (3001, 2999, 0.001));
    let c = o.counters;
    assert_eq!((c.received, c.dropped, c.gap_filled), (3001, 2, 1));
    assert!(c.add_up());

    let mut channel = feed::channel(
        FilterKind::Ekf,
        &wec,
        &wec_model::HydroTable::default(),
        &estimator,
    )
    .unwrap();
    let mut expected = CsvWriter::new(Vec::new(), ESTIMATES_HEADER).unwrap();
    for s in &samples {
        if let Some(e) = feed::step(&mut channel, s) {
            expected.write_estimate(&e).unwrap();
        }
    }
    let expected = String::from_utf8(expected.into_inner().unwrap()).unwrap();
    let got = std::fs::read_to_string(&out).unwrap();
    assert_eq!(got.lines().count(), 3000);
    assert!(got == expected, "the estimates differ from the channel's");
    assert_eq!(std::fs::read(dir.join("cli.csv")).unwrap(), got.as_bytes());
}
