//! Export: iceoryx2 services of this deployment -> Zenoh keys.
//!
//! iceoryx2 has no wildcard subscription, so the exporter looks for services whose names match
//! an export pattern every `discovery_interval` (iceoryx2 `Service::list` in the deployment's
//! prefix) and opens a subscriber and a Zenoh publisher for each new one. The per-sample path,
//! between two discoveries, only waits (one iceoryx2 WaitSet over every listener), copies each
//! sample out of shared memory, encodes its frame into a stack buffer and puts it on Zenoh.

use std::cell::Cell;
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use iceoryx2::service::Service as _;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use wec_messages::SeqTracker;
use wec_messages::frame::{FRAME_MAX_LEN, Payload, PayloadKind, encode};
use wec_messages::{
    Estimate, EstimatorStatus, ExcitationForecast, PlantTruth, PtoCommand, SensorSample,
};
use wec_transport::{
    IpcNode, MAX_WAIT_SUBSCRIBERS, Shutdown, Topic, TopicSubscriber, WaitConfig, WaitOutcome,
    Waitable, Waiter, ipc, open_node,
};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use crate::config::{Congestion, Direction, GatewayConfig};
use crate::counters::Counters;
use crate::pattern::{TopicName, parse_service};
use crate::{GatewayError, Result};

/// Samples drained from one subscriber before the next gets its turn.
const MAX_DRAIN: usize = 1024;

/// One exported topic: its iceoryx2 subscriber and its Zenoh publisher.
trait ExportPort {
    fn service(&self) -> &str;
    fn waitable(&self) -> &dyn Waitable;
    /// Forwards what is queued (at most [`MAX_DRAIN`]); returns how many samples it took.
    fn drain(&self, buf: &mut [u8; FRAME_MAX_LEN], counters: &Counters) -> Result<usize>;
}

struct Port<T: Topic + Payload> {
    sub: TopicSubscriber<T>,
    publisher: zenoh::pubsub::Publisher<'static>,
    seq: Cell<SeqTracker>,
}

impl<T: Topic + Payload> ExportPort for Port<T> {
    fn service(&self) -> &str {
        self.sub.service_name()
    }

    fn waitable(&self) -> &dyn Waitable {
        &self.sub
    }

    #[inline]
    fn drain(&self, buf: &mut [u8; FRAME_MAX_LEN], counters: &Counters) -> Result<usize> {
        let mut n = 0;
        while n < MAX_DRAIN {
            let Some(value) = self.sub.try_recv()? else {
                break;
            };
            n += 1;
            if let Some(seq) = value.seq() {
                let mut tracker = self.seq.get();
                let before = tracker.lost;
                tracker.observe(seq);
                if tracker.lost > before {
                    Counters::add(&counters.export_lost, tracker.lost - before);
                } else if tracker.lost < before {
                    counters
                        .export_lost
                        .fetch_sub(before - tracker.lost, std::sync::atomic::Ordering::Relaxed);
                }
                self.seq.set(tracker);
            }
            // cannot fail: the buffer holds the largest frame
            let len = encode(&value, buf).map_err(GatewayError::Frame)?;
            // Zenoh copies the slice into a ZBytes (one buffer per put).
            match self.publisher.put(&buf[..len]).wait() {
                Ok(()) => Counters::add(&counters.exported, 1),
                Err(_) => Counters::add(&counters.export_dropped, 1),
            }
        }
        Ok(n)
    }
}

fn open_port<T: Topic + Payload>(
    node: &IpcNode,
    session: &zenoh::Session,
    config: &GatewayConfig,
    service: &str,
) -> Result<Box<dyn ExportPort>> {
    let sub = TopicSubscriber::<T>::open(node, service)?;
    let key = config.key_of(service);
    let congestion = match config.zenoh.congestion {
        Congestion::Block => CongestionControl::Block,
        Congestion::Drop => CongestionControl::Drop,
    };
    let publisher = session
        .declare_publisher(key.clone())
        .congestion_control(congestion)
        .express(config.zenoh.express)
        .wait()
        .map_err(|e| GatewayError::Zenoh {
            what: format!("declaring the publisher of `{key}`"),
            message: e.to_string(),
        })?;
    // Tells (once per change, off the sample path) whether a remote subscriber wants the key.
    let svc = service.to_owned();
    publisher
        .matching_listener()
        .callback(move |status| {
            if status.matching() {
                tracing::info!(service = svc, "{svc}: matched by a Zenoh subscriber");
            } else {
                tracing::info!(service = svc, "{svc}: no Zenoh subscriber any more");
            }
        })
        .background()
        .wait()
        .map_err(|e| GatewayError::Zenoh {
            what: format!("declaring the matching listener of `{key}`"),
            message: e.to_string(),
        })?;
    Ok(Box::new(Port {
        sub,
        publisher,
        seq: Cell::new(SeqTracker::default()),
    }))
}

fn open_any(
    node: &IpcNode,
    session: &zenoh::Session,
    config: &GatewayConfig,
    service: &str,
    kind: PayloadKind,
) -> Result<Box<dyn ExportPort>> {
    match kind {
        PayloadKind::SensorSample => open_port::<SensorSample>(node, session, config, service),
        PayloadKind::PlantTruth => open_port::<PlantTruth>(node, session, config, service),
        PayloadKind::Estimate => open_port::<Estimate>(node, session, config, service),
        PayloadKind::EstimatorStatus => {
            open_port::<EstimatorStatus>(node, session, config, service)
        }
        PayloadKind::PtoCommand => open_port::<PtoCommand>(node, session, config, service),
        PayloadKind::ExcitationForecast => {
            open_port::<ExcitationForecast>(node, session, config, service)
        }
    }
}

/// The publish-subscribe services of the deployment that an export route selects, with the
/// kind their name stands for; services whose payload type is not that kind's are left out.
pub fn discover(config: &GatewayConfig) -> Result<Vec<(String, TopicName)>> {
    let iox = wec_transport::iceoryx_config(&config.prefix)?;
    let mut found = Vec::new();
    let routes: Vec<_> = config
        .routes
        .iter()
        .filter(|r| r.direction == Direction::Export)
        .collect();
    ipc::Service::list(&iox, |details| {
        let s = &details.static_details;
        if let MessagingPattern::PublishSubscribe(ps) = s.messaging_pattern() {
            let name = s.name().as_str();
            if let Some(topic) = parse_service(name)
                && config.serves(topic.wec_id)
                && routes.iter().any(|r| r.pattern.matches(name))
                && *ps.message_type_details().payload.type_name() == topic.kind.type_name()
            {
                found.push((name.to_owned(), topic));
            }
        }
        iceoryx2::prelude::CallbackProgression::Continue
    })
    .map_err(|e| GatewayError::Discovery(format!("{e:?}")))?;
    found.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(found)
}

/// Runs the exporter on this thread until `shutdown`.
pub fn run_export(
    config: &GatewayConfig,
    session: &zenoh::Session,
    counters: &Counters,
    shutdown: &Shutdown,
) -> Result<()> {
    let node = open_node(&config.prefix, "wec-gateway-export")?;
    let mut ports: Vec<Box<dyn ExportPort>> = Vec::new();
    let mut known: BTreeSet<String> = BTreeSet::new();
    let mut failed: BTreeSet<String> = BTreeSet::new();
    let mut waiter = Waiter::new(WaitConfig::event().with_timeout(Duration::from_millis(100)))?;
    let mut buf = [0u8; FRAME_MAX_LEN];
    while !shutdown.requested() {
        // discovery: off the per-sample path
        for (service, topic) in discover(config)? {
            if known.contains(&service) || failed.contains(&service) {
                continue;
            }
            if known.len() >= config.max_topics {
                tracing::warn!(
                    service,
                    max_topics = config.max_topics,
                    "not exported: gateway.max_topics reached"
                );
                failed.insert(service);
                continue;
            }
            match open_any(&node, session, config, &service, topic.kind) {
                Ok(port) => {
                    tracing::info!(
                        service,
                        key = config.key_of(&service),
                        payload = topic.kind.type_name(),
                        "exporting {service}"
                    );
                    ports.push(port);
                    known.insert(service);
                    Counters::add(&counters.export_topics, 1);
                }
                Err(e) => {
                    tracing::warn!(service, "cannot export {service}: {e}");
                    failed.insert(service);
                }
            }
        }
        let until = Instant::now() + config.discovery_interval;
        if ports.is_empty() {
            sleep_until(until, shutdown);
            continue;
        }
        if ports.len() <= MAX_WAIT_SUBSCRIBERS {
            let subs: Vec<&dyn Waitable> = ports.iter().map(|p| p.waitable()).collect();
            let mut attached = waiter.attach(&subs)?;
            while Instant::now() < until {
                if attached.wait(shutdown)? == WaitOutcome::Shutdown {
                    break;
                }
                drain_all(&ports, &mut buf, counters)?;
            }
        } else {
            // more topics than a WaitSet takes here: poll every millisecond
            while Instant::now() < until && !shutdown.requested() {
                if drain_all(&ports, &mut buf, counters)? == 0 {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        }
    }
    // what arrived before the stop
    drain_all(&ports, &mut buf, counters)?;
    Ok(())
}

fn drain_all(
    ports: &[Box<dyn ExportPort>],
    buf: &mut [u8; FRAME_MAX_LEN],
    counters: &Counters,
) -> Result<usize> {
    let mut total = 0;
    loop {
        let mut again = false;
        for p in ports {
            let n = p.drain(buf, counters).map_err(|e| match e {
                GatewayError::Transport(t) => GatewayError::Port {
                    service: p.service().to_owned(),
                    message: t.to_string(),
                },
                other => other,
            })?;
            total += n;
            again |= n == MAX_DRAIN;
        }
        if !again {
            return Ok(total);
        }
    }
}

/// Sleeps until `until` or shutdown, in steps of 50 ms.
pub(crate) fn sleep_until(until: Instant, shutdown: &Shutdown) {
    while !shutdown.requested() {
        let now = Instant::now();
        if now >= until {
            return;
        }
        std::thread::sleep((until - now).min(Duration::from_millis(50)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Overrides;
    use wec_transport::TopicPublisher;

    #[test]
    fn discovery_finds_the_matching_topics_of_the_served_wecs_only() {
        struct Prefix(String);
        impl Drop for Prefix {
            fn drop(&mut self) {
                let _ = wec_transport::remove_prefix_files(&self.0);
            }
        }
        let p = Prefix(format!("wgu{}e_", std::process::id()));
        let node = open_node(&p.0, "unit_pub").unwrap();
        let _a = TopicPublisher::<Estimate>::open(&node, "wec/0/estimate/ekf").unwrap();
        let _b = TopicPublisher::<Estimate>::open(&node, "wec/0/estimate/kf").unwrap();
        let _c = TopicPublisher::<Estimate>::open(&node, "wec/5/estimate/ekf").unwrap();
        let _d = TopicPublisher::<SensorSample>::open(&node, "wec/0/sensors").unwrap();
        // a service named like an estimate topic but carrying another type is left out
        let _e = TopicPublisher::<SensorSample>::open(&node, "wec/1/estimate/ekf").unwrap();
        let config = GatewayConfig::build(
            None,
            &Overrides {
                prefix: p.0.clone(),
                wec_ids: Some("0,1".into()),
                export: vec!["wec/*/estimate/ekf".into()],
                ..Default::default()
            },
        )
        .unwrap();
        let found: Vec<String> = discover(&config)
            .unwrap()
            .into_iter()
            .map(|f| f.0)
            .collect();
        assert_eq!(found, vec!["wec/0/estimate/ekf".to_string()]);
    }
}
