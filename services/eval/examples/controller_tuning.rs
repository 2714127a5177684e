//! How the controllers' shipped tuning (`wec_control::Tuning::default()`) was chosen: on wave and
//! noise seeds the evaluation never scores (buoys 1001 and 1002 of S1 and S3, through
//! `Scenario::for_wec`), each law's closed loop against the passive sweep of the same seed.
//!
//! `cargo run --release -p wec-eval --example controller_tuning [-- KEY=VALUE ...]` prints, per
//! seed, the best passive damping and each law's electrical power and violations; KEY=VALUE
//! overrides a field of the tuning (e.g. `force_budget=0.5 stroke_budget=0.35`; the predictive
//! law's as `mpc_step`, `mpc_horizon`, `mpc_force`, `mpc_soft`, `mpc_weight`, `mpc_loss`, `mpc_terminal`, `mpc_fade`, `mpc_var`, `mpc_iters`,
//! `mpc_age`, e.g. `laws=predictive mpc_horizon=24 seeds=1001,1002,1003`).

use wec_config::Scenario;
use wec_control::{ControllerKind, Tuning};
use wec_eval::closed_loop::{Driver, passive_sweep, simulate};
use wec_eval::run::EvalSettings;

fn main() {
    let mut tuning = Tuning::default();
    let mut seeds = vec![1001u32, 1002];
    let mut scenarios = vec!["s1".to_string(), "s3".to_string()];
    let mut laws: Vec<ControllerKind> = ControllerKind::ALL.to_vec();
    let mut passive = true;
    let mut settings = EvalSettings::default();
    for arg in std::env::args().skip(1) {
        let (k, v) = arg.split_once('=').expect("KEY=VALUE");
        let f = || v.parse::<f64>().expect("a number");
        match k {
            "force_budget" => tuning.force_budget = f(),
            "stroke_budget" => tuning.stroke_budget = f(),
            "guard_start" => tuning.guard_start = f(),
            "guard_damping" => tuning.guard_damping_n_s_per_m = f(),
            "guard_stiffness" => tuning.guard_stiffness_n_per_m = f(),
            "rate_cutoff" => tuning.rate_cutoff_rad_s = f(),
            "kp" => tuning.tracking_kp_n_s_per_m = f(),
            "warmup" => tuning.warmup_s = f(),
            "design_step" => tuning.design_step = f(),
            "ki" => tuning.tracking_ki_n_per_m = f(),
            "mpc_step" => tuning.predictive.step_s = f(),
            "mpc_horizon" => tuning.predictive.horizon_steps = f() as usize,
            "mpc_force" => tuning.predictive.force_fraction = f(),
            "mpc_soft" => tuning.predictive.soft_stroke = f(),
            "mpc_weight" => tuning.predictive.stroke_weight_j_per_m2 = f(),
            "mpc_loss" => tuning.predictive.loss_weight = f(),
            "mpc_terminal" => tuning.predictive.terminal_weight = f(),
            "mpc_fade" => tuning.predictive.forecast_fade_s = f(),
            "mpc_var" => tuning.predictive.variance_shrink = v == "1",
            "mpc_iters" => tuning.predictive.iterations = f() as usize,
            "mpc_age" => tuning.predictive.max_forecast_age_s = f(),
            "seeds" => seeds = v.split(',').map(|s| s.parse().unwrap()).collect(),
            "scenarios" => scenarios = v.split(',').map(str::to_string).collect(),
            "laws" => laws = v.split(',').map(|s| s.parse().unwrap()).collect(),
            "passive" => passive = v == "1",
            "duration" => settings = settings.clone().with_duration_s(f()),
            _ => panic!("unknown key {k}"),
        }
    }
    println!("tuning: {tuning:?}");
    let mut jobs = Vec::new();
    for name in &scenarios {
        for &seed in &seeds {
            let sc = Scenario::builtin(name).unwrap().for_wec(seed);
            if passive {
                for b in passive_sweep() {
                    jobs.push((name.clone(), seed, sc.clone(), Driver::Damping(b)));
                }
            }
            for &k in &laws {
                jobs.push((name.clone(), seed, sc.clone(), Driver::Law(k)));
            }
        }
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((name, seed, sc, d)) = jobs.get(i) else {
                        break;
                    };
                    let r = simulate(sc, &settings, *d, &tuning).unwrap();
                    out.lock().unwrap().push((i, name.clone(), *seed, *d, r));
                }
            });
        }
    });
    let mut out = out.into_inner().unwrap();
    out.sort_by_key(|r| r.0);
    let mut best: std::collections::BTreeMap<(String, u32), (f64, f64)> = Default::default();
    for (_, name, seed, d, r) in &out {
        if let Driver::Damping(b) = d {
            let e = best.entry((name.clone(), *seed)).or_insert((0.0, 0.0));
            if r.stroke_violations == 0 && r.electrical_w > e.1 {
                *e = (*b, r.electrical_w);
            }
        }
    }
    for ((name, seed), (b, p)) in &best {
        println!(
            "{name} seed {seed}: passive-best {:.0} kN s/m -> {:.2} kW",
            b / 1e3,
            p / 1e3
        );
    }
    for (_, name, seed, d, r) in &out {
        if let Driver::Law(k) = d {
            let reference = best.get(&(name.clone(), *seed)).map_or(f64::NAN, |x| x.1);
            println!(
                "{name} seed {seed} {:<18} el {:6.2} kW ({:.2}x) abs {:6.2} kW stroke viol {:5} force viol {:5} sat {:5.1} % zmax {:.2}",
                k.as_str(),
                r.electrical_w / 1e3,
                r.electrical_w / reference,
                r.absorbed_w / 1e3,
                r.stroke_violations,
                r.force_violations,
                100.0 * r.saturated as f64 / r.samples as f64,
                r.max_abs_z_m
            );
            if let Some(l) = &r.law {
                println!(
                    "    designs {} peak {:.3} rad/s damping {:.0} kN s/m rate gain {:.2} s velocity gain {:.2e}; predicted el {:.2} kW force rms {:.0} kN stroke rms {:.2} m; guarded {:.2} %",
                    l.designs,
                    l.peak_omega_rad_s,
                    l.damping_n_s_per_m / 1e3,
                    l.rate_gain_s,
                    l.velocity_gain_m_per_s_per_n,
                    l.predicted.electrical_w / 1e3,
                    l.predicted.force_rms_n / 1e3,
                    l.predicted.stroke_rms_m,
                    100.0 * l.guarded_estimates as f64 / r.samples as f64
                );
            }
        }
    }
}
