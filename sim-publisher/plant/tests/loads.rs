//! The two loads in the irregular sea of S3/S4 (the same waves): the diode bridge's current is
//! never negative, its force always opposes the motion, and it damps more than the linear load
//! (paper Fig. 7b).

use wec_config::{Scenario, WecConfig};

use wec_model::HydroTable;
use wec_plant::record::PowerStatistics;
use wec_plant::{GeneratorModel, Plant};

fn run(
    name: &str,
    duration_s: f64,
    mut each: impl FnMut(&Plant, &wec_plant::PlantSample),
) -> PowerStatistics {
    let (wec, hydro) = (WecConfig::default(), HydroTable::default());
    let s = Scenario::builtin(name).unwrap();
    let mut p = Plant::new(&wec, &s, &hydro).unwrap();
    let n = (duration_s / p.sensor_period_s()).round() as u64;
    let mut stats = PowerStatistics::default();
    for _ in 0..n {
        let smp = p.step();
        stats.push(&smp.truth);
        each(&p, &smp);
    }
    stats
}

#[test]
fn diode_bridge_damps_more_than_the_linear_load_and_opposes_motion() {
    let duration = 600.0;
    let linear = run("s3", duration, |_, _| {});
    let (mut min_i, mut worst_fv, mut conducting) = (f64::MAX, f64::MIN, 0u64);
    let bridge = run("s4", duration, |p, smp| {
        assert!(matches!(p.generator(), GeneratorModel::DiodeBridge(_)));
        let i = p.electrical_state()[0];
        min_i = min_i.min(i);
        if i > 0.0 {
            conducting += 1;
        }
        worst_fv = worst_fv.max(smp.truth.f_em_n * smp.truth.v_mps);
    });
    for (name, st) in [("s3 linear", &linear), ("s4 diode bridge", &bridge)] {
        println!(
            "{name}: mean absorbed power {:.2} kW, into the load {:.2} kW, RMS f_em / RMS v = {:.2} kN s/m",
            st.mean_absorbed_power_w() / 1e3,
            st.mean_load_power_w() / 1e3,
            st.effective_damping_n_s_per_m() / 1e3
        );
    }
    assert!(min_i >= 0.0, "bridge current {min_i} A");
    assert!(
        worst_fv <= 0.0,
        "f_em v = {worst_fv} W > 0: the bridge pushed the buoy"
    );
    // The bridge blocks for part of the time (the capacitor holds v_dc above the emf).
    let frac = conducting as f64 / bridge.samples as f64;
    assert!(frac > 0.2 && frac < 0.95, "conducting {frac}");
    assert!(
        bridge.effective_damping_n_s_per_m() > 1.3 * linear.effective_damping_n_s_per_m(),
        "bridge {} vs linear {}",
        bridge.effective_damping_n_s_per_m(),
        linear.effective_damping_n_s_per_m()
    );
    // The linear load's effective damping is its c = 13 kN s/m (inductance barely matters).
    let c = linear.effective_damping_n_s_per_m();
    assert!((c / 12_987.0 - 1.0).abs() < 0.02, "{c}");
    // Energy: the load gets what the generator absorbs less the copper (and capacitor) share.
    for st in [&linear, &bridge] {
        let (mech, load) = (st.mean_absorbed_power_w(), st.mean_load_power_w());
        assert!(load < mech && load > 0.9 * mech, "{load} vs {mech}");
    }
}
