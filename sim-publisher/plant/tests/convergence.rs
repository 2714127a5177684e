//! Numerical convergence of the plant: halving the RK4 step, and sensor rates 100 Hz .. 10 kHz.

use wec_config::{Scenario, WecConfig};

use wec_model::HydroTable;
use wec_plant::Plant;

fn displacement(wec: &WecConfig, s: &Scenario, substeps: Option<u32>, duration_s: f64) -> Vec<f64> {
    let hydro = HydroTable::default();
    let mut b = Plant::builder(wec, s, &hydro);
    if let Some(n) = substeps {
        b = b.substeps(n);
    }
    let mut p = b.build().unwrap();
    let n = (duration_s / p.sensor_period_s()).round() as usize;
    (0..=n).map(|_| p.step().truth.z_m).collect()
}

fn rms_relative(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let r: f64 = b.iter().map(|y| y * y).sum();
    (d / r).sqrt()
}

/// S3 (linear load) and S4 (the same sea with the diode bridge), 60 s.
#[test]
fn halving_the_step_changes_the_displacement_by_less_than_0_1_percent() {
    let wec = WecConfig::default();
    for name in ["s3", "s4"] {
        let s = Scenario::builtin(name).unwrap();
        let hydro = HydroTable::default();
        let n = Plant::new(&wec, &s, &hydro).unwrap().substeps();
        let coarse = displacement(&wec, &s, Some(n), 60.0);
        let fine = displacement(&wec, &s, Some(2 * n), 60.0);
        let e = rms_relative(&coarse, &fine);
        println!(
            "{name}: {n} -> {} substeps: RMS relative change of z {e:.3e}",
            2 * n
        );
        assert!(e < 1e-3, "{name}: {e}");
    }
}

/// The same run sampled at 100 Hz, 1 kHz and 10 kHz gives the same motion (the substep rule
/// keeps the electrical and friction time constants resolved at every rate).
#[test]
fn sensor_rates_from_100_hz_to_10_khz_give_the_same_motion() {
    for name in ["s3", "s4"] {
        let s = Scenario::builtin(name).unwrap();
        let at = |period_s: f64| {
            let mut wec = WecConfig::default();
            wec.sensors.period_s = period_s;
            let z = displacement(&wec, &s, None, 30.0);
            // every 10 ms
            let stride = (0.01 / period_s).round() as usize;
            z.into_iter().step_by(stride).collect::<Vec<_>>()
        };
        let reference = at(1e-4);
        for period in [1e-3, 1e-2] {
            let e = rms_relative(&at(period), &reference);
            println!("{name}: Ts = {period} s vs 0.1 ms: RMS relative difference of z {e:.3e}");
            assert!(e < 1e-3, "{name} at Ts = {period}: {e}");
        }
    }
}
