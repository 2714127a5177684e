//! The synthesised sea over 20-minute records (docs/model.md section 4): 4 sqrt(m0) within 5 % of Hs and
//! the spectral peak within 10 % of 1/Tp.

use wec_config::{Scenario, WecConfig};

use wec_model::HydroTable;
use wec_plant::spectrum::sea_statistics;
use wec_plant::{Plant, WaveField, WaveSynthesizer};

const RECORD_S: f64 = 1200.0;

fn check(name: &str, hs: f64, tp: f64, st: &wec_plant::spectrum::SeaStatistics) {
    let hs_var = 4.0 * st.variance_m2.sqrt();
    println!(
        "{name}: Hs {hs} m -> {:.3} m ({:+.2} %; from the variance {hs_var:.3} m), Tp {tp} s -> {:.3} s ({:+.2} %)",
        st.hs_m,
        100.0 * (st.hs_m / hs - 1.0),
        st.tp_s,
        100.0 * (st.tp_s / tp - 1.0)
    );
    assert!(
        (st.hs_m / hs - 1.0).abs() < 0.05,
        "{name}: 4 sqrt(m0) = {} m, Hs = {hs} m",
        st.hs_m
    );
    assert!(
        (st.tp_s / tp - 1.0).abs() < 0.10,
        "{name}: 1/f_peak = {} s, Tp = {tp} s",
        st.tp_s
    );
    // m0 as the variance of the whole record (the Welch estimate weights the record's ends less).
    assert!(
        (hs_var / hs - 1.0).abs() < 0.05,
        "{name}: 4 sqrt(variance) = {hs_var} m, Hs = {hs} m"
    );
}

/// The plant's own recorded elevation for S1 and S3.
#[test]
fn plant_records_of_s1_and_s3_have_their_hs_and_tp() {
    let (wec, hydro) = (WecConfig::default(), HydroTable::default());
    for name in ["s1", "s3"] {
        let s = Scenario::builtin(name).unwrap();
        let mut plant = Plant::new(&wec, &s, &hydro).unwrap();
        let n = (RECORD_S / plant.sensor_period_s()).round() as usize;
        let eta: Vec<f64> = (0..n).map(|_| plant.step().truth.eta_m).collect();
        let st = sea_statistics(&eta, plant.sensor_period_s());
        check(name, s.sea.hs_m, s.sea.tp_s, &st);
        // `wec-sim check-sea` runs only the wave synthesizer: the same elevation, bit for bit.
        let mut synth = WaveSynthesizer::new(&WaveField::jonswap(&s.sea), &hydro, 1e-3);
        assert_eq!(synth.current().eta_m, eta[0]);
        for (k, e) in eta.iter().enumerate().skip(1).take(200_000) {
            assert_eq!(synth.advance().eta_m, *e, "sample {k}");
        }
    }
}

/// Every shipped scenario (the elevation of the plant's synthesizer, as `wec-sim check-sea`).
#[test]
fn every_shipped_scenario_has_its_hs_and_tp() {
    let hydro = HydroTable::default();
    for s in Scenario::all_builtin() {
        let mut synth = WaveSynthesizer::new(&WaveField::jonswap(&s.sea), &hydro, 1e-3);
        let n = (RECORD_S / 1e-3) as usize;
        let mut eta = vec![synth.current().eta_m];
        eta.extend((1..n).map(|_| synth.advance().eta_m));
        check(&s.name, s.sea.hs_m, s.sea.tp_s, &sea_statistics(&eta, 1e-3));
    }
}

/// Another seed gives other waves with the same statistics.
#[test]
fn other_seeds_give_other_waves() {
    let s = Scenario::builtin("s3").unwrap();
    let a = WaveField::jonswap(&s.sea);
    let b = WaveField::jonswap(&s.for_wec(1).sea);
    let diff: f64 = (0..1000)
        .map(|k| (a.elevation_m(k as f64 * 0.5) - b.elevation_m(k as f64 * 0.5)).powi(2))
        .sum::<f64>();
    let var: f64 = (0..1000)
        .map(|k| a.elevation_m(k as f64 * 0.5).powi(2))
        .sum::<f64>();
    assert!(diff > var, "waves of buoy 1 too close to buoy 0's");
    assert!((a.variance_m2() / b.variance_m2() - 1.0).abs() < 0.01);
}
