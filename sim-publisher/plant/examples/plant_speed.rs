//! Where the time of `wec-sim record` goes: the plant's step (waves, mechanics and generator),
//! the wave synthesizer alone, and formatting the two CSV rows, per sample at the default 1 kHz.
//!
//! `cargo run --release -p wec-sim --example plant_speed`

use std::io::Write;
use std::time::Instant;

use wec_config::{Scenario, WecConfig};

use wec_model::HydroTable;
use wec_plant::{Plant, WaveField, WaveSynthesizer};

const SAMPLES: usize = 300_000;

fn main() {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("machine: {cpu}, {cores} logical cores; {SAMPLES} samples per measurement");
    let (wec, hydro) = (WecConfig::default(), HydroTable::default());
    for name in ["s3", "s4"] {
        let s = Scenario::builtin(name).unwrap();
        let mut p = Plant::new(&wec, &s, &hydro).unwrap();
        let t = Instant::now();
        let mut samples = Vec::with_capacity(SAMPLES);
        for _ in 0..SAMPLES {
            samples.push(p.step());
        }
        let step_us = t.elapsed().as_secs_f64() / SAMPLES as f64 * 1e6;

        let mut w = WaveSynthesizer::new(&WaveField::jonswap(&s.sea), &hydro, wec.sensors.period_s);
        let t = Instant::now();
        let mut sink = 0.0;
        for _ in 0..SAMPLES {
            sink += w.advance().f_ex_n;
        }
        let waves_us = t.elapsed().as_secs_f64() / SAMPLES as f64 * 1e6;

        let mut buf = Vec::with_capacity(256);
        let t = Instant::now();
        for smp in &samples {
            buf.clear();
            let (r, tr) = (&smp.sensors, &smp.truth);
            writeln!(buf, "{},{},{}", smp.t_s, r.z_m, r.f_em_n).unwrap();
            writeln!(
                buf,
                "{},{},{},{},{},{},{},{}",
                smp.t_s, tr.eta_m, tr.f_ex_n, tr.z_m, tr.v_mps, tr.f_em_n, tr.power_w, tr.v_f_mps
            )
            .unwrap();
        }
        let format_us = t.elapsed().as_secs_f64() / SAMPLES as f64 * 1e6;
        let real_time_us = wec.sensors.period_s * 1e6;
        println!(
            "{name} ({} components, {} RK4 steps per sample): plant step {step_us:.2} us/sample ({:.0}x real time), of which waves {waves_us:.2} us; CSV formatting {format_us:.2} us/sample (on the writer thread){}",
            s.sea.components,
            p.substeps(),
            real_time_us / step_us,
            if sink.is_nan() { " NaN" } else { "" }
        );
    }
}
