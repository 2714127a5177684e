//! The controller's event loop: wait for estimates, compute the reference velocity (and, with a
//! control law, the power take-off's setpoint, published as a `PtoCommand`), measure the latency,
//! report once a second.

use std::io::{self, Write};
use std::time::Duration;

use serde::Serialize;
use wec_config::WecConfig;
use wec_control::{
    Controller, ControllerKind, Forecast, ForecastSnapshot, LawStatus, Setpoint, command,
};
use wec_formats::CsvWriter;
use wec_messages::SeqTracker;
use wec_messages::{
    Estimate, ExcitationForecast, FilterKind, PtoCommand, estimate_service, forecast_service,
    pto_command_service,
};
use wec_model::HydroTable;
use wec_transport::{
    IpcNode, Shutdown, TopicPublisher, TopicSubscriber, TransportError, WaitConfig, WaitOutcome,
    Waiter, duration_ns, monotonic_ns,
};

use crate::control::ImpedanceMatching;
use wec_process::latency::{LatencyStats, LatencySummary};

/// Header of the `--record` CSV: the estimate columns, then the controller's own.
pub const RECORD_HEADER: &str =
    "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq,v_ref_mps,latency_ns";

/// Header of the `--record` CSV with a control law: [`RECORD_HEADER`], then the setpoint.
pub const CONTROL_RECORD_HEADER: &str = "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq,v_ref_mps,latency_ns,force_n,damping_n_s_per_m,stiffness_n_per_m";

/// A control law driving the WEC's power take-off.
#[derive(Debug, Clone, PartialEq)]
pub struct PtoControl {
    /// Which law.
    pub kind: ControllerKind,
    /// The device (its converter's force limit, its stroke, its generator).
    pub wec: WecConfig,
    /// Its hydrodynamic table.
    pub hydro: HydroTable,
}

/// What the controller subscribes to and how.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// The WEC.
    pub wec_id: u32,
    /// Whose estimates: the EKF's or the KF's.
    pub filter: FilterKind,
    /// The control law.
    pub law: ImpedanceMatching,
    /// How to wait for estimates.
    pub wait: WaitConfig,
    /// Stop after this long (`None`: until shutdown).
    pub duration: Option<Duration>,
    /// The law driving the power take-off, publishing on `wec/{id}/pto/command` (`None`: only
    /// compute and report v_ref).
    pub pto: Option<PtoControl>,
}

/// Why the controller stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// Subscribing, waiting or receiving failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Writing the `--record` file failed.
    #[error("writing the record file: {0}")]
    Record(io::Error),
}

/// The last estimate received and the reference computed from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LastEstimate {
    /// Its sequence number.
    pub seq: u64,
    /// Estimated excitation force, N.
    pub f_ex_n: f64,
    /// Estimated heave velocity, m/s.
    pub v_mps: f64,
    /// Reference velocity, m/s.
    pub v_ref_mps: f64,
}

/// The final summary, also written as JSON by `--json-summary`.
///
/// JSON keys: `service`, `wec_id`, `filter` (`"ekf"`/`"kf"`), `wait`, `peak_period_s`,
/// `radiation_damping_n_s_per_m`, `duration_s`, `estimates`, `rate_hz`, `lost` (missing
/// sequence numbers), `gaps`, `late`, `duplicates`, `restarts`, `latency_ns` (`null` if no estimate arrived, else
/// `count`, `min`, `mean`, `p50`, `p90`, `p99`, `p99_9`, `max`, all in ns), `last`
/// (`null` or `seq`, `f_ex_n`, `v_mps`, `v_ref_mps`; a non-finite value is `null`),
/// `controller` (the law's name or `null`), `commands` and `law` (`null` or its last design:
/// `designs`, `peak_omega_rad_s`, `damping_n_s_per_m`, `rate_gain_s`,
/// `velocity_gain_m_per_s_per_n`, `predicted`, `unusable_estimates`, `guarded_estimates`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The estimate service.
    pub service: String,
    /// The WEC.
    pub wec_id: u32,
    /// The filter.
    pub filter: &'static str,
    /// The wait mode.
    pub wait: &'static str,
    /// Tp of the control law, s.
    pub peak_period_s: f64,
    /// B(omega_p) of the control law, N s/m.
    pub radiation_damping_n_s_per_m: f64,
    /// Run time, s.
    pub duration_s: f64,
    /// Estimates received.
    pub estimates: u64,
    /// Estimates per second over the run.
    pub rate_hz: f64,
    /// Sequence numbers missing between received estimates (lost samples or estimates).
    pub lost: u64,
    /// Runs of missing sequence numbers.
    pub gaps: u64,
    /// Estimates that arrived after a later one (reordered; not lost).
    pub late: u64,
    /// Estimates of a sequence number already received.
    pub duplicates: u64,
    /// Restarts of the sequence (estimator or plant restarted).
    pub restarts: u64,
    /// End-to-end latency, sensor send to controller receipt.
    pub latency_ns: Option<LatencySummary>,
    /// The last estimate.
    pub last: Option<LastEstimate>,
    /// The law driving the PTO (`null`: none, v_ref only).
    pub controller: Option<&'static str>,
    /// PTO commands published (one per wake-up, for the newest estimate).
    pub commands: u64,
    /// The law's last design and counters (`null` without a law).
    pub law: Option<LawStatus>,
}

impl Summary {
    /// Prints the human-readable summary (two lines).
    pub fn print(&self, out: &mut impl Write) -> io::Result<()> {
        writeln!(
            out,
            "summary: {} estimates from `{}` in {:.3} s ({:.1}/s), lost {} ({} gaps, {} late, {} duplicates, {} restarts)",
            self.estimates,
            self.service,
            self.duration_s,
            self.rate_hz,
            self.lost,
            self.gaps,
            self.late,
            self.duplicates,
            self.restarts
        )?;
        if let (Some(name), Some(l)) = (self.controller, &self.law) {
            writeln!(
                out,
                "controller {name}: {} PTO commands; {} designs, peak {:.3} rad/s, damping {:.0} kN s/m, rate gain {:.2} s, velocity gain {:.3e} m/s/N; guard acted on {} estimates, {} unusable",
                self.commands,
                l.designs,
                l.peak_omega_rad_s,
                l.damping_n_s_per_m / 1e3,
                l.rate_gain_s,
                l.velocity_gain_m_per_s_per_n,
                l.guarded_estimates,
                l.unusable_estimates
            )?;
        }
        match &self.latency_ns {
            None => writeln!(out, "latency: no estimates received"),
            Some(l) => writeln!(
                out,
                "latency (sensor send -> controller receipt), us: p50 {:.1}  p90 {:.1}  \
                 p99 {:.1}  p99.9 {:.1}  max {:.1}  (min {:.1}, mean {:.1}, n = {})",
                us(l.p50),
                us(l.p90),
                us(l.p99),
                us(l.p99_9),
                us(l.max),
                us(l.min),
                l.mean * 1e-3,
                l.count
            ),
        }
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 * 1e-3
}

/// Runs the controller until `config.duration` has passed or `shutdown` is requested.
///
/// Writes one CSV row per estimate to `record` (header [`RECORD_HEADER`]) and one report
/// line per second to `report`:
///
/// ```text
/// t_s=3 est_per_s=1000 f_ex_n=151234.5 v_mps=0.4123 v_ref_mps=36.2011 lat_p50_us=41.2 lat_p99_us=97.0 lat_max_us=180.3 lost=0
/// ```
///
/// Report write errors are ignored (nobody reading stdout must not stop a controller).
pub fn run(
    node: &IpcNode,
    config: &ControllerConfig,
    shutdown: &Shutdown,
    record: Option<&mut dyn Write>,
    report: &mut dyn Write,
) -> Result<Summary, ControllerError> {
    // 1. Subscribe to the estimates of one WEC. The service is created if the estimator is
    //    not running yet, so the controller may start first.
    let service = estimate_service(config.wec_id, config.filter);
    let estimates = [TopicSubscriber::<Estimate>::open(node, &service)?];
    let mut waiter = Waiter::new(config.wait)?;
    // With a law: its commands go to the plant's converter.
    let mut law: Option<Box<dyn Controller>> = config
        .pto
        .as_ref()
        .map(|p| p.kind.build(&p.wec, &p.hydro, config.wec_id));
    // A law that plans on the f_ex forecast subscribes to the estimator's forecasts of the same
    // filter (`wec/{id}/forecast/{filter}`) and is handed the newest with every estimate.
    let forecasts = match &law {
        Some(l) if l.wants_forecast() => Some(TopicSubscriber::<ExcitationForecast>::open(
            node,
            &forecast_service(config.wec_id, config.filter),
        )?),
        _ => None,
    };
    let mut forecast = ForecastSnapshot::default();
    let commands = match &config.pto {
        Some(_) => Some(TopicPublisher::<PtoCommand>::open(
            node,
            &pto_command_service(config.wec_id),
        )?),
        None => None,
    };
    let mut sent = 0u64;
    // The estimates format of wec-formats, with the controller's columns appended.
    let header = if law.is_some() {
        CONTROL_RECORD_HEADER
    } else {
        RECORD_HEADER
    };
    let mut record = match record {
        Some(w) => Some(CsvWriter::new(w, header).map_err(ControllerError::Record)?),
        None => None,
    };

    let start_ns = monotonic_ns();
    let stop_ns = config
        .duration
        .map(|d| start_ns.saturating_add(duration_ns(d)));
    let mut next_report_ns = start_ns + 1_000_000_000;
    let mut latency = LatencyStats::new(); // fixed buckets: no allocation per estimate
    let mut seq = SeqTracker::new();
    let mut last: Option<LastEstimate> = None;
    let mut count = 0u64;
    let mut count_at_last_report = 0u64;

    loop {
        // 2. Sleep until the estimator publishes (or poll, per --wait); at least every 100 ms
        //    the wait returns so the loop sees shutdown and the report timer.
        let outcome = waiter.wait(&estimates, shutdown)?;

        // 3. The newest forecast first (it follows its estimate, so it is there by the time the
        //    next estimate is), then every queued estimate, not just one per wake-up.
        if let Some(sub) = &forecasts {
            while let Some(m) = sub.try_recv()? {
                if m.wec_id == config.wec_id {
                    // A refused one (converging filter, bad values) leaves none: the law then
                    // falls back to its feed-forward.
                    forecast.set_from_message(&m);
                }
            }
        }
        let mut newest: Option<(Estimate, Setpoint)> = None;
        while let Some(e) = estimates[0].try_recv()? {
            // End-to-end latency: the sensor publisher stamped `send_time_ns` with the same
            // CLOCK_MONOTONIC, and the estimator passed it on as `sensor_send_time_ns`.
            let latency_ns = monotonic_ns().saturating_sub(e.sensor_send_time_ns);
            latency.record(latency_ns);
            seq.observe(e.seq);
            count += 1;

            // 4. The control law: every estimate goes through it (its filters see them all);
            //    the laws check `e.flags` themselves and hold a safe damping while the estimate
            //    is converging or reset.
            let v_ref_mps = config.law.reference_velocity_mps(e.f_ex_n);
            let fc = (!forecast.is_empty()).then_some(&forecast as &dyn Forecast);
            let setpoint = law.as_mut().map(|l| l.update(&e, fc));
            if let Some(sp) = setpoint {
                newest = Some((e, sp));
            }
            last = Some(LastEstimate {
                seq: e.seq,
                f_ex_n: e.f_ex_n,
                v_mps: e.v_mps,
                v_ref_mps,
            });

            if let Some(w) = record.as_mut() {
                w.estimate_fields(&e)
                    .and_then(|()| w.f64(v_ref_mps))
                    .and_then(|()| w.u64(latency_ns))
                    .and_then(|()| match setpoint {
                        Some(sp) => w
                            .f64(sp.force_n)
                            .and_then(|()| w.f64(sp.damping_n_s_per_m))
                            .and_then(|()| w.f64(sp.stiffness_n_per_m)),
                        None => Ok(()),
                    })
                    .and_then(|()| w.end_row())
                    .map_err(ControllerError::Record)?;
            }
        }
        // 5. One command per wake-up, for the newest estimate: older ones queued behind it
        //    would only arrive later than it at the plant.
        if let (Some(publisher), Some((e, sp))) = (&commands, newest) {
            sent += 1;
            let cmd = command(&e, &sp, sent);
            publisher.send_with(|m| {
                *m = cmd;
                m.send_time_ns = monotonic_ns();
            })?;
        }

        // 6. Once a second: one line, then a fresh latency window.
        let now = monotonic_ns();
        if now >= next_report_ns {
            let _ = write_report_line(
                report,
                (now - start_ns) / 1_000_000_000,
                count - count_at_last_report,
                &last,
                &latency,
                seq.lost,
            );
            latency.reset_window();
            count_at_last_report = count;
            while next_report_ns <= now {
                next_report_ns += 1_000_000_000;
            }
        }

        if outcome == WaitOutcome::Shutdown || stop_ns.is_some_and(|stop| now >= stop) {
            break;
        }
    }

    if let Some(mut w) = record {
        w.flush().map_err(ControllerError::Record)?;
    }
    let duration_s = (monotonic_ns() - start_ns) as f64 * 1e-9;
    Ok(Summary {
        service,
        wec_id: config.wec_id,
        filter: config.filter.as_str(),
        wait: config.wait.mode.as_str(),
        peak_period_s: config.law.peak_period_s,
        radiation_damping_n_s_per_m: config.law.radiation_damping_n_s_per_m,
        duration_s,
        estimates: count,
        rate_hz: count as f64 / duration_s.max(1e-9),
        lost: seq.lost,
        gaps: seq.gaps,
        late: seq.late,
        duplicates: seq.duplicates,
        restarts: seq.restarts,
        latency_ns: latency.summary(),
        last,
        controller: law.as_ref().map(|l| l.name()),
        commands: sent,
        law: law.as_ref().map(|l| l.status()),
    })
}

fn write_report_line(
    out: &mut dyn Write,
    t_s: u64,
    estimates: u64,
    last: &Option<LastEstimate>,
    latency: &LatencyStats,
    lost: u64,
) -> io::Result<()> {
    write!(out, "t_s={t_s} est_per_s={estimates}")?;
    match last {
        Some(l) => write!(
            out,
            " f_ex_n={:.1} v_mps={:.4} v_ref_mps={:.4}",
            l.f_ex_n, l.v_mps, l.v_ref_mps
        )?,
        None => write!(out, " f_ex_n=- v_mps=- v_ref_mps=-")?,
    }
    match latency.window() {
        Some(w) => write!(
            out,
            " lat_p50_us={:.1} lat_p99_us={:.1} lat_max_us={:.1}",
            us(w.p50_ns),
            us(w.p99_ns),
            us(w.max_ns)
        )?,
        None => write!(out, " lat_p50_us=- lat_p99_us=- lat_max_us=-")?,
    }
    writeln!(out, " lost={lost}")?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_messages::ESTIMATE_CONVERGING;
    use wec_transport::{open_node, remove_prefix_files};

    /// Removes the test's iceoryx2 files when dropped, also when the test panics.
    struct RemovePrefixFiles(String);

    impl Drop for RemovePrefixFiles {
        fn drop(&mut self) {
            let _ = remove_prefix_files(&self.0);
        }
    }

    #[test]
    fn record_header_extends_the_estimates_header() {
        assert_eq!(
            RECORD_HEADER,
            format!("{},v_ref_mps,latency_ns", wec_formats::ESTIMATES_HEADER)
        );
    }

    /// In-process: estimates queued before the run, a gap among them; the run must see them
    /// all, compute v_ref, measure the latency and write the record.
    #[test]
    fn processes_queued_estimates() {
        let prefix = format!("wecctl{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "controller_test").unwrap();
        let law = ImpedanceMatching::new(13.0, &HydroTable::default()).unwrap();
        let config = ControllerConfig {
            wec_id: 2,
            filter: FilterKind::Kf,
            law,
            wait: WaitConfig::event(),
            duration: Some(Duration::from_millis(1200)),
            pto: None,
        };
        let service = estimate_service(2, FilterKind::Kf);
        // run() opens its own subscriber (history 0: it sees only later samples), so the
        // estimates come from a thread that starts publishing once run() is subscribed.
        let publisher_prefix = prefix.clone();
        let publisher = std::thread::spawn(move || {
            let node = open_node(&publisher_prefix, "controller_test_pub").unwrap();
            let publisher = TopicPublisher::<Estimate>::open(&node, &service).unwrap();
            std::thread::sleep(Duration::from_millis(300));
            for seq in (0..50).chain(53..100) {
                publisher
                    .send_with(|e| {
                        e.seq = seq;
                        e.sample_time_ns = seq * 1_000_000;
                        e.f_ex_n = 2.0 * law.radiation_damping_n_s_per_m;
                        e.flags = ESTIMATE_CONVERGING;
                        e.sensor_send_time_ns = monotonic_ns() - 50_000;
                    })
                    .unwrap();
            }
        });
        let mut record = Vec::new();
        let mut report = Vec::new();
        let summary = run(
            &node,
            &config,
            &Shutdown::new(),
            Some(&mut record),
            &mut report,
        )
        .unwrap();
        publisher.join().unwrap();
        assert_eq!(summary.estimates, 97);
        assert_eq!((summary.lost, summary.gaps), (3, 1));
        assert_eq!(summary.last.unwrap().v_ref_mps, 1.0);
        let l = summary.latency_ns.unwrap();
        assert!(l.min >= 50_000 && l.count == 97, "{l:?}");
        let text = String::from_utf8(record).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 98);
        assert_eq!(lines[0], RECORD_HEADER);
        assert!(lines[1].starts_with("0,"), "{}", lines[1]);
        assert!(
            lines[1].contains(",1,0,1,"),
            "flags 1, seq 0, v_ref 1: {}",
            lines[1]
        );
        let report = String::from_utf8(report).unwrap();
        assert!(report.starts_with("t_s=1 est_per_s=97 "), "{report}");
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json["latency_ns"]["count"], 97);
        assert_eq!(json["filter"], "kf");
    }

    /// The predictive law subscribes to the forecasts of its filter and plans on them: every
    /// forecast received before its estimate is solved on; none beyond the force limit.
    #[test]
    fn the_predictive_law_plans_on_the_forecasts() {
        let prefix = format!("wecctlmpc{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "controller_mpc_test").unwrap();
        let wec = WecConfig::default();
        let lim = wec.converter.force_limit_n;
        let config = ControllerConfig {
            wec_id: 3,
            filter: FilterKind::Ekf,
            law: ImpedanceMatching::new(13.0, &HydroTable::default()).unwrap(),
            wait: WaitConfig::event(),
            duration: Some(Duration::from_millis(1500)),
            pto: Some(PtoControl {
                kind: ControllerKind::Predictive,
                wec,
                hydro: HydroTable::default(),
            }),
        };
        let publisher_prefix = prefix.clone();
        let publisher = std::thread::spawn(move || {
            let node = open_node(&publisher_prefix, "controller_mpc_test_pub").unwrap();
            let commands =
                TopicSubscriber::<PtoCommand>::open(&node, &pto_command_service(3)).unwrap();
            let estimates =
                TopicPublisher::<Estimate>::open(&node, &estimate_service(3, FilterKind::Ekf))
                    .unwrap();
            let forecasts = TopicPublisher::<ExcitationForecast>::open(
                &node,
                &forecast_service(3, FilterKind::Ekf),
            )
            .unwrap();
            let mut received = Vec::new();
            let poll = |received: &mut Vec<PtoCommand>| {
                while let Some(c) = commands.try_recv().unwrap() {
                    received.push(c);
                }
            };
            for _ in 0..30 {
                poll(&mut received);
                std::thread::sleep(Duration::from_millis(10));
            }
            for seq in 0..20u64 {
                // A forecast first, then the next estimate: the law has it when that arrives.
                forecasts
                    .send_with(|m| {
                        *m = ExcitationForecast {
                            seq,
                            wec_id: 3,
                            horizon_step_s: 0.25,
                            horizon_count: 33,
                            ..ExcitationForecast::default()
                        };
                        for j in 0..33 {
                            m.f_ex_n[j] = 4e5 * (0.5 * (seq as f64 * 1e-3 + j as f64 * 0.25)).sin();
                        }
                    })
                    .unwrap();
                estimates
                    .send_with(|e| {
                        e.seq = seq;
                        e.wec_id = 3;
                        e.z_m = 0.5;
                        e.sensor_send_time_ns = 1000 + seq;
                    })
                    .unwrap();
                std::thread::sleep(Duration::from_millis(5));
                poll(&mut received);
            }
            for _ in 0..50 {
                std::thread::sleep(Duration::from_millis(10));
                poll(&mut received);
            }
            received
        });
        let mut report = Vec::new();
        let summary = run(&node, &config, &Shutdown::new(), None, &mut report).unwrap();
        let received = publisher.join().unwrap();
        assert_eq!(summary.estimates, 20);
        assert_eq!(summary.controller, Some("predictive"));
        let law = summary.law.unwrap();
        assert!(law.solves >= 10, "{law:?}");
        assert_eq!(received.len() as u64, summary.commands);
        assert!(received.iter().all(|c| c.force_n.abs() <= lim));
        assert!(received.iter().any(|c| c.force_n != 0.0));
    }

    /// With a law: a PTO command per wake-up, for the newest estimate, carrying its identity;
    /// the fallback damping while the estimates are flagged converging.
    #[test]
    fn a_law_publishes_pto_commands() {
        let prefix = format!("wecctlpto{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "controller_pto_test").unwrap();
        let wec = WecConfig::default();
        let config = ControllerConfig {
            wec_id: 1,
            filter: FilterKind::Ekf,
            law: ImpedanceMatching::new(13.0, &HydroTable::default()).unwrap(),
            wait: WaitConfig::event(),
            duration: Some(Duration::from_millis(1500)),
            pto: Some(PtoControl {
                kind: ControllerKind::Passive,
                wec: wec.clone(),
                hydro: HydroTable::default(),
            }),
        };
        // The commands are read where they are awaited: a subscriber connects to a publisher
        // when it polls.
        let publisher_prefix = prefix.clone();
        let publisher = std::thread::spawn(move || {
            let node = open_node(&publisher_prefix, "controller_pto_test_pub").unwrap();
            let commands =
                TopicSubscriber::<PtoCommand>::open(&node, &pto_command_service(1)).unwrap();
            let publisher =
                TopicPublisher::<Estimate>::open(&node, &estimate_service(1, FilterKind::Ekf))
                    .unwrap();
            let mut received = Vec::new();
            let poll = |received: &mut Vec<PtoCommand>| {
                while let Some(c) = commands.try_recv().unwrap() {
                    received.push(c);
                }
            };
            for _ in 0..30 {
                poll(&mut received);
                std::thread::sleep(Duration::from_millis(10));
            }
            for seq in 0..20 {
                publisher
                    .send_with(|e| {
                        e.seq = seq;
                        e.wec_id = 1;
                        e.flags = ESTIMATE_CONVERGING;
                        e.sensor_send_time_ns = 1000 + seq;
                    })
                    .unwrap();
                std::thread::sleep(Duration::from_millis(5));
                poll(&mut received);
            }
            for _ in 0..50 {
                std::thread::sleep(Duration::from_millis(10));
                poll(&mut received);
            }
            received
        });
        let mut report = Vec::new();
        let summary = run(&node, &config, &Shutdown::new(), None, &mut report).unwrap();
        let received = publisher.join().unwrap();
        assert_eq!(summary.estimates, 20);
        assert_eq!(summary.controller, Some("passive"));
        assert!(
            summary.commands >= 1 && summary.commands <= 20,
            "{}",
            summary.commands
        );
        assert_eq!(received.len() as u64, summary.commands);
        let last = received.last().unwrap();
        assert_eq!((last.wec_id, last.source_seq), (1, 19));
        assert_eq!(last.sensor_send_time_ns, 1019);
        assert!(last.send_time_ns > 0);
        // Converging estimates: the converter's safe damping.
        assert_eq!(
            last.damping_n_s_per_m,
            wec.converter.fallback_damping_n_s_per_m
        );
        assert_eq!(summary.law.unwrap().unusable_estimates, 20);
    }
}
