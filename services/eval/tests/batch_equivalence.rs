//! `wec-eval batch` on a `wec-sim record` output gives the same estimates as the in-process
//! evaluation of the same scenario and seeds, bit for bit, and the same scores.

use wec_config::Scenario;
use wec_eval::batch::{self, BatchOptions};
use wec_eval::run::{EvalSettings, FILTERS, run_scenario, simulate};
use wec_formats::read_estimates_csv as read_estimates;
use wec_messages::Estimate;
use wec_plant::Plant;
use wec_plant::record::{SENSORS_FILE, TRUTH_FILE};

fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("wec-eval-{name}-"))
        .tempdir()
        .unwrap()
}

#[test]
fn batch_on_a_record_equals_the_in_process_run() {
    let duration_s = 20.0;
    let settings = EvalSettings::default()
        .with_duration_s(duration_s)
        .with_transient_s(0.0);
    let s1 = Scenario::builtin("s1").unwrap();
    let dir_tmp = temp_dir("equivalence");
    let dir = dir_tmp.path();
    let mut plant = Plant::new(&settings.wec, &s1, &settings.hydro).unwrap();
    wec_plant::record::record(&mut plant, duration_s, dir).unwrap();

    let mut t_s = Vec::new();
    let mut in_process: [Vec<Estimate>; 2] = [Vec::new(), Vec::new()];
    simulate(&s1, &settings, |p, est, _| {
        t_s.push(p.t_s);
        in_process[0].push(est[0]);
        in_process[1].push(est[1]);
    })
    .unwrap();
    assert_eq!(t_s.len(), 20_000);
    let scored = run_scenario(&s1, &settings).unwrap();

    for (k, filter) in FILTERS.into_iter().enumerate() {
        let out = dir.join(format!("estimates_{k}.csv"));
        let outcome = batch::run(&BatchOptions {
            sensors: dir.join(SENSORS_FILE),
            out: out.clone(),
            filter,
            truth: Some(dir.join(TRUTH_FILE)),
            transient_s: None, // a record shorter than 60 s: scored from its start
            wec: settings.wec.clone(),
            hydro: wec_model::HydroTable::default(),
            estimator: settings.estimator.clone(),
        })
        .unwrap();
        assert_eq!(outcome.period_s, 0.001);
        assert_eq!(outcome.rows, 20_000);
        let rows = read_estimates(&out).unwrap();
        assert_eq!(rows.len(), in_process[k].len());
        for (i, (r, e)) in rows.iter().zip(&in_process[k]).enumerate() {
            let bits = |x: f64| x.to_bits();
            // Rows carry the sample time as the live pipeline records it (ns, as exact decimal s).
            let t_row = wec_formats::csv::t_s(e.sample_time_ns);
            assert_eq!(bits(r.t_s), bits(t_row), "{filter:?} row {i}");
            assert!((t_row - t_s[i]).abs() < 1e-12, "{filter:?} row {i}");
            assert_eq!(
                [r.f_ex_n, r.v_mps, r.z_m, r.var_f_ex, r.var_v, r.nis].map(bits),
                [
                    e.f_ex_n,
                    e.v_mps,
                    e.z_m,
                    e.var_f_ex_n2,
                    e.var_v_m2ps2,
                    e.nis
                ]
                .map(bits),
                "{filter:?} row {i}"
            );
            assert_eq!((r.flags, r.seq), (e.flags, e.seq), "{filter:?} row {i}");
        }
        let (transient, scores) = outcome.scores.unwrap();
        assert_eq!(transient, 0.0);
        assert_eq!(scores, scored.filter(filter).unwrap().scores, "{filter:?}");
    }
}
