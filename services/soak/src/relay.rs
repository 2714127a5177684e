//! The bare relay (`wec-soak relay`, started by `wec-soak --baseline`): the estimator's place in
//! the pipeline with nothing of the estimator but its transport, to measure the floor the
//! pipeline's latency is compared with.
//!
//! It waits exactly as the daemon does (the same [`Waiter`], wait mode and tick), takes each
//! sensor sample and sends an `Estimate` (the same payload, size and topic) carrying the
//! sample's sequence number and time stamps and no estimate, then notifies the estimates' tick
//! once per wake-up. It publishes a heartbeat per WEC each second, so the harness sees it come
//! up and counts what it received and published. What the real run costs beyond this is the
//! estimator's own work: input checks, the filter step, the forecast, the bookkeeping.

use wec_messages::{
    ESTIMATES_TICK_SERVICE, Estimate, EstimatorStatus, FARM_SENSORS_SERVICE, FilterKind,
    SENSORS_TICK_SERVICE, STATUS_SHUTTING_DOWN, SensorSample, estimate_service,
    farm_estimate_service, sensors_service, status_service,
};
use wec_transport::{
    BatchPublisher, BatchSubscriber, Shutdown, TickGroup, TickNotifier, TopicPublisher,
    TopicSubscriber, WaitOutcome, Waiter, monotonic_ns, open_node,
};

use wec_config::TopicEvents;

use crate::apply_realtime;
use crate::probe::{MAX_SOAK_WECS, RoleArgs};

/// `wec-soak relay`: the bare relay (started by `wec-soak --baseline`, not by hand).
#[derive(Debug, Clone, clap::Args)]
pub struct RelayArgs {
    /// Where, how many, how fast, how it waits (as the estimator would).
    #[command(flatten)]
    pub role: RoleArgs,
    /// What wakes it, as the estimator: `tick` or `per-topic`.
    #[arg(long, default_value = "tick", value_parser = ["tick", "per-topic"])]
    pub wake: String,
}

/// Per WEC: its estimate and heartbeat publishers and counts.
struct Lane {
    id: u32,
    estimates: TopicPublisher<Estimate>,
    status: TopicPublisher<EstimatorStatus>,
    received: u64,
    last_seq: u64,
    /// Its estimate topic had a subscriber at the last look (farm mode).
    read: bool,
}

/// The estimate a bare relay sends for `s`: its sequence number and time stamps, no values.
#[inline]
fn relayed(s: &SensorSample, receive_ns: u64) -> Estimate {
    Estimate {
        seq: s.seq,
        sample_time_ns: s.sample_time_ns,
        sensor_send_time_ns: s.send_time_ns,
        receive_time_ns: receive_ns,
        wec_id: s.wec_id,
        filter_kind: FilterKind::Ekf.as_u32(),
        ..Estimate::default()
    }
}

/// Relays until `shutdown`.
pub fn run(relay: &RelayArgs, shutdown: &Shutdown) -> anyhow::Result<()> {
    let args = &relay.role;
    anyhow::ensure!(
        args.wecs > 0 && args.wecs <= MAX_SOAK_WECS,
        "--wec-count {}: must be within 1 ..= {MAX_SOAK_WECS}",
        args.wecs
    );
    let rt_degraded = apply_realtime("relay", args.cpu, args.fifo);
    if rt_degraded {
        tracing::warn!("relay runs without the real-time setup asked for");
    }
    if let Err(e) = wec_process::raise_open_file_limit() {
        tracing::warn!("keeping the open-file limit: {e}");
    }
    let node = open_node(&args.prefix, "wec-soak-relay")?;
    // The estimator's default `daemon.topic_events = "auto"`: the topics' own event services
    // only up to 256 WECs (beyond, their open files do not fit a 20,000 limit at 1,000 WECs).
    let topic_events = TopicEvents::Auto.enabled_for(args.wecs as usize);
    let open = |name: String| {
        if topic_events {
            TopicPublisher::open(&node, &name)
        } else {
            TopicPublisher::open_without_notifier(&node, &name)
        }
    };
    let open_status = |name: String| {
        if topic_events {
            TopicPublisher::open(&node, &name)
        } else {
            TopicPublisher::open_without_notifier(&node, &name)
        }
    };
    let mut lanes = (0..args.wecs)
        .map(|id| {
            Ok(Lane {
                id,
                estimates: open(estimate_service(id, FilterKind::Ekf))?,
                status: open_status(status_service(id, FilterKind::Ekf))?,
                received: 0,
                last_seq: 0,
                read: true,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let tick = TickNotifier::open(&node, ESTIMATES_TICK_SERVICE)?;
    let mut waiter = Waiter::new(crate::probe::wait_config(args.wait, args.rate))?;
    tracing::info!(
        wecs = args.wecs,
        wait = args.wait.as_str(),
        wake = %relay.wake,
        "bare relay running"
    );
    let start_ns = monotonic_ns();
    if args.farm {
        let batch = [BatchSubscriber::<SensorSample>::open(
            &node,
            FARM_SENSORS_SERVICE,
            SENSORS_TICK_SERVICE,
        )?];
        let out = BatchPublisher::<Estimate>::open(
            &node,
            &farm_estimate_service(FilterKind::Ekf),
            args.wecs as usize + 64,
        )?;
        let mut waiter = waiter.attach(&batch)?;
        farm_loop(
            &batch[0],
            &out,
            &mut lanes,
            &tick,
            shutdown,
            start_ns,
            || waiter.wait(shutdown),
        )?;
    } else if relay.wake == "per-topic" {
        let subs = (0..args.wecs)
            .map(|id| TopicSubscriber::<SensorSample>::open(&node, &sensors_service(id)))
            .collect::<Result<Vec<_>, _>>()?;
        let mut waiter = waiter.attach(&subs)?;
        relay_loop(&subs, &mut lanes, &tick, shutdown, start_ns, || {
            waiter.wait(shutdown)
        })?;
    } else {
        let names: Vec<String> = (0..args.wecs).map(sensors_service).collect();
        let group = [TickGroup::<SensorSample>::open(
            &node,
            SENSORS_TICK_SERVICE,
            &names,
        )?];
        let mut waiter = waiter.attach(&group)?;
        relay_loop(
            group[0].subscribers(),
            &mut lanes,
            &tick,
            shutdown,
            start_ns,
            || waiter.wait(shutdown),
        )?;
    }
    for lane in &lanes {
        heartbeat(lane, start_ns, STATUS_SHUTTING_DOWN)?;
    }
    tracing::info!("bare relay stopped");
    Ok(())
}

fn relay_loop(
    subs: &[TopicSubscriber<SensorSample>],
    lanes: &mut [Lane],
    tick: &TickNotifier,
    shutdown: &Shutdown,
    start_ns: u64,
    mut wait: impl FnMut() -> wec_transport::Result<WaitOutcome>,
) -> anyhow::Result<()> {
    let mut beats = heartbeats(lanes, start_ns);
    while !shutdown.requested() {
        if wait()? == WaitOutcome::Shutdown {
            break;
        }
        let mut any = false;
        for (sub, lane) in subs.iter().zip(lanes.iter_mut()) {
            while let Some(s) = sub.try_recv()? {
                let receive_ns = monotonic_ns();
                let e = relayed(&s, receive_ns);
                lane.estimates.send_with(|slot| {
                    *slot = e;
                    slot.send_time_ns = monotonic_ns();
                })?;
                lane.received += 1;
                lane.last_seq = s.seq;
                any = true;
            }
        }
        if any {
            tick.notify()?;
        }
        after_pass(any, lanes, tick, start_ns, &mut beats)?;
    }
    Ok(())
}

/// The relay of a farm: each sensor batch answered by one estimate batch, as the daemon with
/// `wake = "farm"` does (each WEC's own topic only while it has a subscriber, a tick after
/// each batch).
fn farm_loop(
    batch: &BatchSubscriber<SensorSample>,
    out: &BatchPublisher<Estimate>,
    lanes: &mut [Lane],
    tick: &TickNotifier,
    shutdown: &Shutdown,
    start_ns: u64,
    mut wait: impl FnMut() -> wec_transport::Result<WaitOutcome>,
) -> anyhow::Result<()> {
    let mut beats = heartbeats(lanes, start_ns);
    let mut relayed_now: Vec<Estimate> = Vec::with_capacity(out.max_len());
    let mut foreign = 0u64;
    let mut cursor = 0;
    while !shutdown.requested() {
        if wait()? == WaitOutcome::Shutdown {
            break;
        }
        let mut ticked = false;
        loop {
            relayed_now.clear();
            let taken = batch.recv_each(|s| {
                let receive_ns = monotonic_ns();
                let Some(lane) = lanes.get_mut(s.wec_id as usize) else {
                    foreign += 1;
                    return;
                };
                lane.received += 1;
                lane.last_seq = s.seq;
                if relayed_now.len() < relayed_now.capacity() {
                    relayed_now.push(relayed(s, receive_ns));
                }
            })?;
            if taken.is_none() {
                break;
            }
            // As the daemon: the per-WEC topics' readers looked up round robin, 32 per batch.
            for _ in 0..32.min(lanes.len()) {
                cursor = (cursor + 1) % lanes.len();
                lanes[cursor].read = lanes[cursor].estimates.subscriber_count() > 0;
            }
            for e in &relayed_now {
                let lane = &lanes[e.wec_id as usize];
                if lane.read {
                    lane.estimates.send_with(|slot| {
                        *slot = *e;
                        slot.send_time_ns = monotonic_ns();
                    })?;
                }
            }
            if !relayed_now.is_empty() {
                let send_ns = monotonic_ns();
                out.send_with(relayed_now.len(), |j| Estimate {
                    send_time_ns: send_ns,
                    ..relayed_now[j]
                })?;
                // As the daemon: each batch's tick at once, not at the pass's end.
                tick.notify()?;
                ticked = true;
            }
        }
        after_pass(ticked, lanes, tick, start_ns, &mut beats)?;
    }
    if foreign > 0 {
        tracing::warn!(foreign, "samples for WECs beyond the run's");
    }
    Ok(())
}

/// Each WEC's heartbeat once a second, the WECs' turns spread over the second (as the
/// daemon's).
fn heartbeats(lanes: &[Lane], start_ns: u64) -> wec_process::Stagger {
    const HEARTBEAT_NS: u64 = 1_000_000_000;
    wec_process::Stagger::new(lanes.len(), HEARTBEAT_NS, start_ns)
}

/// What both loops do after a pass (whose estimates were `announced` by a tick, or not): the
/// heartbeats whose turn has come, followed by a tick of their own when the pass sent none
/// (as the daemon: heartbeats wake the tick's readers).
fn after_pass(
    announced: bool,
    lanes: &[Lane],
    tick: &TickNotifier,
    start_ns: u64,
    beats: &mut wec_process::Stagger,
) -> anyhow::Result<()> {
    let (due, _) = beats.due(monotonic_ns());
    let beat = !due.is_empty();
    for lane in &lanes[due] {
        heartbeat(lane, start_ns, 0)?;
    }
    if beat && !announced {
        tick.notify()?;
    }
    Ok(())
}

fn heartbeat(lane: &Lane, start_ns: u64, flags: u32) -> anyhow::Result<()> {
    let now = monotonic_ns();
    lane.status.send_with(|s| {
        *s = EstimatorStatus {
            uptime_ns: now.saturating_sub(start_ns),
            received: lane.received,
            used: lane.received,
            published: lane.received,
            last_seq: lane.last_seq,
            wec_id: lane.id,
            filter_kind: FilterKind::Ekf.as_u32(),
            flags,
            ..EstimatorStatus::default()
        };
        s.send_time_ns = monotonic_ns();
    })?;
    Ok(())
}

/// `wec-soak relay`: runs until SIGTERM.
pub fn main(args: &RelayArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::install()?;
    run(args, &shutdown)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_relayed_estimate_keeps_the_samples_identity_and_stamps() {
        let s = SensorSample {
            seq: 42,
            sample_time_ns: 42_000_000,
            send_time_ns: 7,
            wec_id: 3,
            ..SensorSample::default()
        };
        let e = relayed(&s, 9);
        assert_eq!(
            (
                e.seq,
                e.sample_time_ns,
                e.sensor_send_time_ns,
                e.receive_time_ns
            ),
            (42, 42_000_000, 7, 9)
        );
        assert_eq!((e.wec_id, e.filter_kind), (3, FilterKind::Ekf.as_u32()));
    }
}
