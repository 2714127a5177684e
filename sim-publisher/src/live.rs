//! The plant live on iceoryx2: N buoys stepped in real time (or faster), each publishing its
//! sensor samples on `wec/{id}/sensors` and its true values on `wec/{id}/truth`.
//!
//! Pacing uses absolute deadlines (`start + k Ts / speed`, slept with an absolute
//! `clock_nanosleep`), so the period does not drift however long the run. Every send is
//! followed by a notification, so subscribers can sleep in a WaitSet. Per sample: no allocation,
//! no lock, no log; lateness is counted and logged periodically. After each period's last
//! sample the plant notifies the sensors' tick (`wec/tick/sensors`) once, for a reader of every
//! buoy (the estimator daemon) to wake once per period.
//!
//! With the active power take-off ([`LiveOptions::pto`]) each buoy's converter follows the
//! commands of `wec/{id}/pto/command`, received between the deadlines ([`crate::pto`]); the
//! converter's fallback and resumption are logged (at most once a second per buoy).

use wec_config::{Scenario, WecConfig};

use wec_messages::{
    FARM_SENSORS_SERVICE, PlantTruth, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SENSORS_TICK_SERVICE,
    SensorSample, sensors_service, truth_service,
};
use wec_model::HydroTable;
use wec_transport::{
    BatchPublisher, Shutdown, TickNotifier, TopicPublisher, monotonic_ns, open_node,
    sleep_until_monotonic_ns,
};

use wec_plant::{Plant, PlantError, PlantSample, PtoCounters, Transition};
use wec_transport::WaitMode;

use crate::pto::{CommandIntake, LoopSummary, add_counters};

/// How fast the plant runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// `factor` times real time (1 = real time).
    Factor(f64),
    /// As fast as the machine can (subscribers slower than that lose samples).
    Max,
}

impl std::str::FromStr for Speed {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "max" {
            return Ok(Speed::Max);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 && f <= 1e6 => Ok(Speed::Factor(f)),
            _ => Err(format!(
                "`{s}`: must be `max` or a factor of real time > 0 (1 = real time)"
            )),
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// The WEC model.
    pub wec: WecConfig,
    /// The scenario (buoy i gets `scenario.for_wec(i)`).
    pub scenario: Scenario,
    /// The hydrodynamic table.
    pub hydro: HydroTable,
    /// Number of buoys.
    pub wecs: u32,
    /// WEC id of the first buoy; buoy i is `first_id + i`.
    pub first_id: u32,
    /// Simulated seconds to run (None: until stopped).
    pub duration_s: Option<f64>,
    /// Pace.
    pub speed: Speed,
    /// The deployment's iceoryx2 prefix.
    pub prefix: String,
    /// Publish the truth topics too.
    pub truth: bool,
    /// The active power take-off: each buoy's converter follows the PTO commands, waited for
    /// in this mode (`None`: the scenario's passive load).
    pub pto: Option<WaitMode>,
    /// Send the sensors as one batch per period on `wec/farm/sensors` (`messages/README.md`,
    /// "Farm batches") instead of one sample per buoy on `wec/{id}/sensors`.
    pub farm: bool,
}

/// What a run did.
///
/// The one definition of `wec-sim run --json-summary`: what the plant writes
/// (`serde_json`, pretty) and what its readers read back ([`LiveSummary::read`]: `wec-demo`,
/// `wec-soak`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LiveSummary {
    /// Buoys.
    pub wecs: u32,
    /// Samples published per buoy.
    pub samples_per_wec: u64,
    /// Simulated seconds.
    pub simulated_s: f64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Periods whose samples were sent more than one period after their deadline.
    pub late_periods: u64,
    /// Largest lateness of a period's first send after its deadline, microseconds.
    pub max_late_us: f64,
    /// The closed loop (`null` without the active power take-off).
    pub pto: Option<LoopSummary>,
}

/// A `--json-summary` file that cannot be read back.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a plant's summary.
    #[error("{path}: not a wec-sim run summary: {source}")]
    Format {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: serde_json::Error,
    },
}

impl LiveSummary {
    /// Reads back the summary `wec-sim run --json-summary` wrote to `path`.
    pub fn read(path: &std::path::Path) -> Result<Self, SummaryError> {
        let text = std::fs::read_to_string(path).map_err(|source| SummaryError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text).map_err(|source| SummaryError::Format {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The summary in `text` (the file's contents).
    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }
}

/// Errors of a live run.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// A plant could not be built.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// iceoryx2 failed.
    #[error(transparent)]
    Transport(#[from] wec_transport::TransportError),
}

struct Buoy {
    id: u32,
    plant: Plant,
    /// Monotonic ns of the last logged fallback transition.
    last_transition_log_ns: u64,
    /// The newest transition not logged yet (held back by the once-a-second limit), and how
    /// many were held back.
    unlogged: Option<(Transition, u64)>,
    /// `None` with farm batches.
    sensors: Option<TopicPublisher<SensorSample>>,
    truth: Option<TopicPublisher<PlantTruth>>,
}

/// Runs the plant live until the duration is over or `shutdown` is requested.
pub fn run(opts: &LiveOptions, shutdown: &Shutdown) -> Result<LiveSummary, LiveError> {
    if let Err(e) = wec_process::raise_open_file_limit() {
        tracing::warn!("keeping the open-file limit: {e}");
    }
    let node = open_node(&opts.prefix, "wec-sim")?;
    // One notification per period for all buoys, after the period's last sample.
    let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE)?;
    let mut buoys = Vec::with_capacity(opts.wecs as usize);
    for i in 0..opts.wecs {
        let id = opts.first_id + i;
        let scenario = opts.scenario.for_wec(i);
        let builder = Plant::builder(&opts.wec, &scenario, &opts.hydro);
        let plant = match opts.pto {
            Some(_) => builder.active_pto(id).build()?,
            None => builder.build()?,
        };
        let sensors = if opts.farm {
            None
        } else {
            Some(TopicPublisher::open(&node, &sensors_service(id))?)
        };
        let truth = if opts.truth {
            Some(TopicPublisher::open(&node, &truth_service(id))?)
        } else {
            None
        };
        buoys.push(Buoy {
            id,
            plant,
            last_transition_log_ns: 0,
            unlogged: None,
            sensors,
            truth,
        });
    }
    // With farm batches: the publisher and the period's samples, written as the buoys step.
    let mut farm = if opts.farm {
        let publisher = BatchPublisher::open(&node, FARM_SENSORS_SERVICE, buoys.len())?;
        Some((publisher, Vec::with_capacity(buoys.len())))
    } else {
        None
    };
    let mut intake = match opts.pto {
        Some(mode) => {
            let ids: Vec<u32> = buoys.iter().map(|b| b.id).collect();
            Some(CommandIntake::open(&node, &ids, mode)?)
        }
        None => None,
    };
    let period_s = opts.wec.sensors.period_s;
    let total = opts.duration_s.map(|d| (d / period_s).round() as u64);
    let step_ns = match opts.speed {
        Speed::Factor(f) => Some(period_s * 1e9 / f),
        Speed::Max => None,
    };
    tracing::info!(
        scenario = %opts.scenario.name,
        wecs = opts.wecs,
        first_id = opts.first_id,
        period_s,
        speed = ?opts.speed,
        prefix = %opts.prefix,
        pto = opts.pto.map_or("scenario load", |m| m.as_str()),
        "plant running"
    );
    let start_ns = monotonic_ns();
    let mut summary = LiveSummary {
        wecs: opts.wecs,
        ..LiveSummary::default()
    };
    let mut next_log_ns = start_ns + 10_000_000_000;
    let mut k: u64 = 0;
    while total.is_none_or(|n| k < n) && !shutdown.requested() {
        if let Some(step) = step_ns {
            let deadline = start_ns + (k as f64 * step) as u64;
            match (&mut intake, k) {
                (Some(intake), 1..) => {
                    let begin = start_ns + ((k - 1) as f64 * step) as u64;
                    intake.receive_until(
                        k - 1,
                        begin,
                        deadline,
                        shutdown,
                        |i, cmd, fraction| {
                            buoys[i].plant.receive_command(cmd, fraction);
                        },
                    )?;
                }
                _ => sleep_until_monotonic_ns(deadline),
            }
            let late_ns = monotonic_ns().saturating_sub(deadline);
            if late_ns as f64 > step {
                summary.late_periods += 1;
            }
            summary.max_late_us = summary.max_late_us.max(late_ns as f64 * 1e-3);
        }
        if step_ns.is_none()
            && let Some(intake) = &mut intake
        {
            // As fast as possible: whatever arrived since the last step acts from the start.
            let now = monotonic_ns();
            intake.receive_until(k.saturating_sub(1), now, now, shutdown, |i, cmd, _| {
                buoys[i].plant.receive_command(cmd, 0.0);
            })?;
        }
        for b in &mut buoys {
            let s = b.plant.step();
            publish(b, &s, farm.as_mut().map(|(_, batch)| batch))?;
            log_transition(b);
        }
        if let Some((publisher, batch)) = &mut farm {
            let send_ns = monotonic_ns();
            publisher.send_with(batch.len(), |i| SensorSample {
                send_time_ns: send_ns,
                ..batch[i]
            })?;
            batch.clear();
        }
        tick.notify()?;
        k += 1;
        let now = monotonic_ns();
        if now >= next_log_ns {
            tracing::info!(
                samples_per_wec = k,
                simulated_s = k as f64 * period_s,
                late_periods = summary.late_periods,
                max_late_us = summary.max_late_us,
                "plant progress"
            );
            if let Some(intake) = &mut intake {
                let l = intake.summary(total_counters(&buoys));
                let w = intake.take_window();
                tracing::info!(
                    commands = l.commands,
                    accepted = l.counters.accepted,
                    clamped = l.counters.clamped,
                    rejected = l.counters.rejected(),
                    fallback_periods = l.counters.fallback_periods,
                    late_periods = l.late_periods,
                    loop_p50_us = w.map(|w| w.p50_ns as f64 * 1e-3),
                    loop_p99_us = w.map(|w| w.p99_ns as f64 * 1e-3),
                    "closed loop (sensor send to command receipt, last 10 s)"
                );
            }
            next_log_ns = now + 10_000_000_000;
        }
    }
    summary.pto = intake.map(|i| i.summary(total_counters(&buoys)));
    summary.samples_per_wec = k;
    summary.simulated_s = k as f64 * period_s;
    summary.wall_s = (monotonic_ns() - start_ns) as f64 * 1e-9;
    tracing::info!(?summary, "plant stopped");
    Ok(summary)
}

/// The converters' counters summed over the buoys.
fn total_counters(buoys: &[Buoy]) -> PtoCounters {
    let mut c = PtoCounters::default();
    for b in buoys {
        if let Some(p) = b.plant.pto() {
            add_counters(&mut c, p.counters());
        }
    }
    c
}

/// Logs a converter's fallback or resumption, at most once a second per buoy: a transition
/// within the second after a logged one is held back, and the newest held back is logged once
/// the second has passed (so the log always ends with the converter's state).
fn log_transition(b: &mut Buoy) {
    if let Some(t) = b.plant.pto_mut().and_then(|p| p.take_transition()) {
        let held = b.unlogged.map_or(0, |(_, n)| n);
        b.unlogged = Some((t, held + 1));
    }
    let Some((t, count)) = b.unlogged else {
        return;
    };
    let now = monotonic_ns();
    if now.saturating_sub(b.last_transition_log_ns) < 1_000_000_000 {
        return;
    }
    b.last_transition_log_ns = now;
    b.unlogged = None;
    let since_last_log = count;
    match t {
        Transition::FellBack {
            seq,
            last_command_seq,
        } => tracing::warn!(
            wec = b.id,
            seq,
            last_command_seq,
            since_last_log,
            "no valid PTO command within the timeout: the converter falls back to its passive damping"
        ),
        Transition::Resumed { seq } => tracing::info!(
            wec = b.id,
            seq,
            since_last_log,
            "PTO commands resumed: the converter follows them"
        ),
    }
}

#[inline]
/// Sends buoy `b`'s sample on its sensor topic, or (farm batches) appends it to `batch`, and
/// its truth.
fn publish(
    b: &Buoy,
    s: &PlantSample,
    batch: Option<&mut Vec<SensorSample>>,
) -> Result<(), LiveError> {
    let sample_time_ns = (s.t_s * 1e9).round() as u64;
    let sample = SensorSample {
        seq: s.seq,
        sample_time_ns,
        send_time_ns: 0,
        z_m: s.sensors.z_m,
        f_em_n: s.sensors.f_em_n,
        wec_id: b.id,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
    };
    match (&b.sensors, batch) {
        (Some(sensors), _) => sensors.send_with(|m| {
            *m = sample;
            m.send_time_ns = monotonic_ns();
        })?,
        (None, Some(batch)) => batch.push(sample),
        (None, None) => {}
    }
    if let Some(truth) = &b.truth {
        let t = &s.truth;
        truth.send_with(|m| {
            *m = PlantTruth {
                seq: s.seq,
                sample_time_ns,
                send_time_ns: 0,
                eta_m: t.eta_m,
                f_ex_n: t.f_ex_n,
                z_m: t.z_m,
                v_mps: t.v_mps,
                f_em_n: t.f_em_n,
                power_w: t.power_w,
                wec_id: b.id,
                flags: t.flags,
            };
            m.send_time_ns = monotonic_ns();
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_process::latency::LatencySummary;

    #[test]
    fn the_summary_reads_back_as_written() {
        let closed = LiveSummary {
            wecs: 1,
            samples_per_wec: 3000,
            simulated_s: 3.0,
            wall_s: 3.25,
            late_periods: 2,
            max_late_us: 812.5,
            pto: Some(LoopSummary {
                wait: WaitMode::BusyPoll,
                commands: 2990,
                periods: 2995,
                late_periods: 5,
                late_fraction: 0.25,
                latency_ns: Some(LatencySummary {
                    count: 2990,
                    min: 20_000,
                    mean: 41_000.5,
                    p50: 40_000,
                    p90: 45_000,
                    p99: 60_000,
                    p99_9: 90_000,
                    max: 120_000,
                }),
                counters: PtoCounters {
                    received: 2990,
                    accepted: 2980,
                    clamped: 10,
                    ..PtoCounters::default()
                },
            }),
        };
        for s in [closed, LiveSummary::default()] {
            let text = serde_json::to_string_pretty(&s).unwrap();
            assert_eq!(LiveSummary::from_json(&text).unwrap(), s, "{text}");
        }
        let bad = serde_json::to_string(&closed)
            .unwrap()
            .replace("busy-poll", "spin");
        let e = LiveSummary::from_json(&bad).unwrap_err().to_string();
        assert!(e.contains("unknown variant `spin`"), "{e}");
    }
}
