//! Import: Zenoh keys -> iceoryx2 services of this deployment.
//!
//! One Zenoh subscriber per import pattern (remote samples only, so a gateway never imports
//! its own exports) hands each sample to the importer thread through a bounded queue. Each
//! sample is checked — key of the contract, WEC served, frame well formed, type and version
//! known, the key's payload type, the payload's WEC id — then published on the local topic of
//! the key's name, opened on its first valid sample. Rejected samples are counted by reason,
//! never logged one by one (the first of each reason is logged once).

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};

use wec_messages::frame::{Payload, PayloadKind, decode, frame_kind};
use wec_messages::{
    ESTIMATES_TICK_SERVICE, Estimate, EstimatorStatus, ExcitationForecast, PlantTruth, PtoCommand,
    SENSORS_TICK_SERVICE, SensorSample,
};
use wec_transport::{IpcNode, Shutdown, TickNotifier, Topic, TopicPublisher, open_node};
use zenoh::Wait;
use zenoh::sample::{Locality, Sample};

use crate::config::{Direction, GatewayConfig};
use crate::counters::{Counters, Reject};
use crate::pattern::parse_service;
use crate::{GatewayError, Result};

/// Why an accepted frame was not published.
enum Outcome {
    Published,
    Rejected(Reject),
    Dropped,
}

trait ImportPort {
    /// Decodes `frame` (its kind already checked), checks its WEC id, publishes it without
    /// waking the subscribers ([`notify`](Self::notify) does, once per batch).
    fn publish(&self, frame: &[u8], key_wec: u32) -> Outcome;
    /// Wakes the topic's subscribers.
    fn notify(&self);
}

struct Port<T: Topic + Payload> {
    publisher: TopicPublisher<T>,
}

impl<T: Topic + Payload> ImportPort for Port<T> {
    #[inline]
    fn publish(&self, frame: &[u8], key_wec: u32) -> Outcome {
        let value: T = match decode(frame) {
            Ok(v) => v,
            Err(e) => return Outcome::Rejected(e.into()),
        };
        if value.wec_id() != key_wec {
            return Outcome::Rejected(Reject::KeyWecMismatch);
        }
        match self.publisher.send_quiet(&value) {
            Ok(()) => Outcome::Published,
            Err(_) => Outcome::Dropped,
        }
    }

    #[inline]
    fn notify(&self) {
        // a failed notification loses no sample: the subscriber finds it at its next wake-up
        let _ = self.publisher.notify();
    }
}

/// One imported topic: its publisher, or when it could not be opened, when that was tried.
struct Slot {
    port: Option<Box<dyn ImportPort>>,
    failed_at: Instant,
    dirty: bool,
}

fn open_port<T: Topic + Payload>(node: &IpcNode, service: &str) -> Result<Box<dyn ImportPort>> {
    Ok(Box::new(Port {
        publisher: TopicPublisher::<T>::open(node, service)?,
    }))
}

fn open_any(node: &IpcNode, service: &str, kind: PayloadKind) -> Result<Box<dyn ImportPort>> {
    match kind {
        PayloadKind::SensorSample => open_port::<SensorSample>(node, service),
        PayloadKind::PlantTruth => open_port::<PlantTruth>(node, service),
        PayloadKind::Estimate => open_port::<Estimate>(node, service),
        PayloadKind::EstimatorStatus => open_port::<EstimatorStatus>(node, service),
        PayloadKind::PtoCommand => open_port::<PtoCommand>(node, service),
        PayloadKind::ExcitationForecast => open_port::<ExcitationForecast>(node, service),
    }
}

/// The tick a batch of `kind` notifies after its topics' own notifications (`messages/README.md`,
/// "Ticks"): index 0 the sensors', 1 the estimates'.
fn tick_of(kind: PayloadKind) -> Option<usize> {
    match kind {
        PayloadKind::SensorSample => Some(0),
        PayloadKind::Estimate => Some(1),
        _ => None,
    }
}

/// The checks and the local publishers of the import side, independent of Zenoh (the unit
/// tests feed it keys and byte slices).
pub struct Importer<'a> {
    config: &'a GatewayConfig,
    counters: &'a Counters,
    node: IpcNode,
    /// Topic name -> index in `slots`.
    index: HashMap<String, usize>,
    slots: Vec<Slot>,
    /// Slots published to since the last [`flush`](Self::flush).
    dirty: Vec<usize>,
    /// The sensors' and the estimates' ticks, one notifier each for the whole gateway, so that
    /// a reader of many WECs here (the estimator daemon, a farm controller) wakes once per
    /// batch as it would for a local publisher.
    ticks: [TickNotifier; 2],
    /// Which ticks the batch since the last flush owes.
    ticks_due: [bool; 2],
    logged: u32,
}

impl<'a> Importer<'a> {
    /// An importer publishing into `config.prefix`.
    pub fn new(config: &'a GatewayConfig, counters: &'a Counters) -> Result<Self> {
        let node = open_node(&config.prefix, "wec-gateway-import")?;
        let ticks = [
            TickNotifier::open(&node, SENSORS_TICK_SERVICE)?,
            TickNotifier::open(&node, ESTIMATES_TICK_SERVICE)?,
        ];
        Ok(Self {
            config,
            counters,
            node,
            index: HashMap::new(),
            slots: Vec::new(),
            dirty: Vec::with_capacity(256),
            ticks,
            ticks_due: [false; 2],
            logged: 0,
        })
    }

    /// Wakes the subscribers of every topic published to since the last flush: one
    /// notification per topic and batch instead of one per sample.
    pub fn flush(&mut self) {
        for &i in &self.dirty {
            let slot = &mut self.slots[i];
            slot.dirty = false;
            if let Some(port) = &slot.port {
                port.notify();
            }
        }
        self.dirty.clear();
        for (tick, due) in self.ticks.iter().zip(&mut self.ticks_due) {
            if std::mem::take(due) {
                // as a topic's: a failed notification loses no sample
                let _ = tick.notify();
            }
        }
    }

    fn open(&self, service: &str, key: &str, kind: PayloadKind) -> Option<Box<dyn ImportPort>> {
        match open_any(&self.node, service, kind) {
            Ok(p) => {
                tracing::info!(
                    service,
                    key,
                    payload = kind.type_name(),
                    "importing {service}"
                );
                Counters::add(&self.counters.import_topics, 1);
                Some(p)
            }
            Err(e) => {
                tracing::warn!(service, "cannot publish {service}: {e}");
                None
            }
        }
    }

    fn reject(&mut self, why: Reject, key: &str, detail: &dyn std::fmt::Display) {
        self.counters.reject(why);
        let bit = 1u32 << (why as u32);
        if self.logged & bit == 0 {
            self.logged |= bit;
            tracing::warn!(
                key,
                reason = why.name(),
                "rejected a Zenoh sample ({detail}); further `{}` rejections are only counted",
                why.name()
            );
        }
    }

    /// Handles one Zenoh sample of key `key` carrying `frame`. Never panics; allocates only
    /// for the first sample of a topic (its name and its publisher).
    pub fn handle(&mut self, key: &str, frame: &[u8]) {
        let Some(service) = self.config.service_of(key) else {
            return self.reject(Reject::BadKey, key, &"outside the key prefix");
        };
        let Some(topic) = parse_service(service) else {
            return self.reject(Reject::BadKey, key, &"not a topic of the wire contract");
        };
        if !self.config.serves(topic.wec_id) {
            return self.reject(
                Reject::WecNotServed,
                key,
                &format_args!("WEC {} is not in --wec-ids", topic.wec_id),
            );
        }
        let kind = match frame_kind(frame) {
            Ok(kind) => kind,
            Err(e) => return self.reject(e.into(), key, &e),
        };
        if kind != topic.kind {
            return self.reject(
                Reject::KeyTypeMismatch,
                key,
                &format_args!("the key's topic carries {}, the frame {kind}", topic.kind),
            );
        }
        let i = match self.index.get(service) {
            Some(&i) => i,
            None => {
                if self.slots.len() >= self.config.max_topics {
                    return self.reject(
                        Reject::TooManyTopics,
                        key,
                        &format_args!("gateway.max_topics = {}", self.config.max_topics),
                    );
                }
                let port = self.open(service, key, kind);
                self.slots.push(Slot {
                    port,
                    failed_at: Instant::now(),
                    dirty: false,
                });
                self.index.insert(service.to_owned(), self.slots.len() - 1);
                self.slots.len() - 1
            }
        };
        if self.slots[i].port.is_none()
            && self.slots[i].failed_at.elapsed() >= self.config.discovery_interval
        {
            // a topic that could not be opened is tried again, at most once per interval
            self.slots[i].port = self.open(service, key, kind);
            self.slots[i].failed_at = Instant::now();
        }
        let outcome = match &self.slots[i].port {
            Some(port) => port.publish(frame, topic.wec_id),
            None => Outcome::Dropped,
        };
        match outcome {
            Outcome::Published => {
                Counters::add(&self.counters.imported, 1);
                if let Some(t) = tick_of(kind) {
                    self.ticks_due[t] = true;
                }
                if !self.slots[i].dirty {
                    self.slots[i].dirty = true;
                    self.dirty.push(i);
                }
            }
            Outcome::Dropped => Counters::add(&self.counters.import_dropped, 1),
            Outcome::Rejected(why) => self.reject(
                why,
                key,
                &format_args!("payload wec_id differs from the key's {}", topic.wec_id),
            ),
        }
    }
}

/// Declares the Zenoh subscribers of the import routes; their samples go to the returned
/// queue. Keep the subscribers: dropping one undeclares it.
pub fn subscribe(
    config: &GatewayConfig,
    session: &zenoh::Session,
    counters: Arc<Counters>,
) -> Result<(Vec<zenoh::pubsub::Subscriber<()>>, Receiver<Sample>)> {
    let (tx, rx): (SyncSender<Sample>, Receiver<Sample>) = sync_channel(config.import_queue);
    let mut subs = Vec::new();
    for r in config
        .routes
        .iter()
        .filter(|r| r.direction == Direction::Import)
    {
        let key = config.key_of(r.pattern.as_str());
        let tx = tx.clone();
        let counters = counters.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .allowed_origin(Locality::Remote)
            .callback(move |sample| {
                // a full queue waits (back-pressure on the link) instead of dropping;
                // a closed one (shutting down) drops
                let delivered = match tx.try_send(sample) {
                    Ok(()) => true,
                    Err(TrySendError::Full(sample)) => tx.send(sample).is_ok(),
                    Err(TrySendError::Disconnected(_)) => false,
                };
                if !delivered {
                    Counters::add(&counters.import_dropped, 1);
                }
            })
            .wait()
            .map_err(|e| GatewayError::Zenoh {
                what: format!("declaring the subscriber of `{key}`"),
                message: e.to_string(),
            })?;
        tracing::info!(key, "subscribed to Zenoh key expression {key}");
        subs.push(sub);
    }
    Ok((subs, rx))
}

/// Samples taken from the queue before the subscribers are woken.
const MAX_BATCH: usize = 256;

/// Runs the importer on this thread until `shutdown`.
pub fn run_import(
    config: &GatewayConfig,
    rx: Receiver<Sample>,
    counters: &Counters,
    shutdown: &Shutdown,
) -> Result<()> {
    let mut importer = Importer::new(config, counters)?;
    while !shutdown.requested() {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(sample) => {
                handle_sample(&mut importer, &sample);
                // take what else is queued without blocking (a bounded batch, so that the
                // first samples' subscribers are not kept waiting), then wake each topic once
                for _ in 1..MAX_BATCH {
                    let Ok(sample) = rx.try_recv() else { break };
                    handle_sample(&mut importer, &sample);
                }
                importer.flush();
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    Ok(())
}

#[inline]
fn handle_sample(importer: &mut Importer<'_>, sample: &Sample) {
    // contiguous payloads are borrowed; a payload Zenoh received in fragments is copied
    let bytes = sample.payload().to_bytes();
    importer.handle(sample.key_expr().as_str(), &bytes);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Overrides;
    use wec_messages::frame::{FRAME_MAX_LEN, encode};
    use wec_transport::TopicSubscriber;

    fn frame<T: Payload>(v: &T) -> Vec<u8> {
        let mut buf = [0u8; FRAME_MAX_LEN];
        let n = encode(v, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    /// A deployment of its own for one test, removed afterwards.
    struct Prefix(String);
    impl Drop for Prefix {
        fn drop(&mut self) {
            let _ = wec_transport::remove_prefix_files(&self.0);
        }
    }

    fn config(prefix: &str) -> GatewayConfig {
        GatewayConfig::build(
            None,
            &Overrides {
                prefix: prefix.into(),
                wec_ids: Some("0,1".into()),
                import: vec!["wec/**".into()],
                ..Default::default()
            },
        )
        .unwrap()
    }

    #[test]
    fn forty_wecs_sensors_and_estimates_import_and_wake_a_tick_reader() {
        use wec_messages::sensors_service;
        use wec_transport::{TickGroup, WaitConfig, WaitOutcome, Waiter};
        const N: u32 = 40; // more topics than a tick has notifiers if each held its own
        let p = Prefix(format!("wgu{}t_", std::process::id()));
        let config = GatewayConfig::build(
            None,
            &Overrides {
                prefix: p.0.clone(),
                wec_ids: Some(format!("..{N}")),
                import: vec!["wec/**".into()],
                ..Default::default()
            },
        )
        .unwrap();
        let counters = Counters::default();
        let node = open_node(&p.0, "unit_tick_reader").unwrap();
        let names: Vec<String> = (0..N).map(sensors_service).collect();
        let group = [TickGroup::<SensorSample>::open(&node, SENSORS_TICK_SERVICE, &names).unwrap()];
        let mut imp = Importer::new(&config, &counters).unwrap();
        for id in 0..N {
            let s = SensorSample {
                seq: 7,
                wec_id: id,
                ..Default::default()
            };
            imp.handle(&sensors_service(id), &frame(&s));
            let e = Estimate {
                seq: 7,
                wec_id: id,
                ..Default::default()
            };
            imp.handle(&format!("wec/{id}/estimate/ekf"), &frame(&e));
        }
        imp.flush();
        let s = counters.snapshot();
        assert_eq!(
            (s.imported, s.import_topics),
            (2 * u64::from(N), 2 * u64::from(N)),
            "{s}"
        );
        assert_eq!(s.import_dropped, 0, "{s}");
        // the batch's one tick wakes a reader of every WEC's sensors
        let mut waiter =
            Waiter::new(WaitConfig::event().with_timeout(std::time::Duration::from_secs(5)))
                .unwrap();
        let mut waiter = waiter.attach(&group).unwrap();
        let shutdown = Shutdown::new();
        assert_eq!(waiter.wait(&shutdown).unwrap(), WaitOutcome::Ready);
        let got = group[0]
            .subscribers()
            .iter()
            .filter(|sub| sub.try_recv().unwrap().is_some_and(|s| s.seq == 7))
            .count();
        assert_eq!(got, N as usize);
    }

    #[test]
    fn every_bad_input_is_rejected_with_its_reason_and_good_ones_are_published() {
        let p = Prefix(format!("wgu{}i_", std::process::id()));
        let config = config(&p.0);
        let counters = Counters::default();
        let node = open_node(&p.0, "unit_sub").unwrap();
        let sub = TopicSubscriber::<Estimate>::open(&node, "wec/1/estimate/ekf").unwrap();
        let mut imp = Importer::new(&config, &counters).unwrap();
        let e = Estimate {
            seq: 42,
            wec_id: 1,
            f_ex_n: f64::from_bits(0x7ff8_dead_beef_0001), // a NaN payload survives
            ..Default::default()
        };
        let good = frame(&e);
        let key = "wec/1/estimate/ekf";
        imp.handle(key, &good[..good.len() - 1]);
        imp.handle(key, &[]);
        let mut v = good.clone();
        v[6] = 7;
        imp.handle(key, &v);
        let mut t = good.clone();
        t[8] ^= 0xff;
        imp.handle(key, &t);
        let mut m = good.clone();
        m[0] = 0;
        imp.handle(key, &m);
        imp.handle("wec/2/estimate/ekf", &frame(&Estimate { wec_id: 2, ..e }));
        imp.handle(
            key,
            &frame(&SensorSample {
                wec_id: 1,
                ..Default::default()
            }),
        );
        imp.handle(key, &frame(&Estimate { wec_id: 0, ..e }));
        imp.handle("wec/01/estimate/ekf", &good);
        imp.handle("elsewhere", &good);
        imp.handle(key, &good);
        imp.flush();
        let s = counters.snapshot();
        assert_eq!(s.rejected(Reject::WrongSize), 2, "{s}");
        assert_eq!(s.rejected(Reject::UnknownVersion), 1, "{s}");
        assert_eq!(s.rejected(Reject::UnknownType), 1, "{s}");
        assert_eq!(s.rejected(Reject::BadFrame), 1, "{s}");
        assert_eq!(s.rejected(Reject::WecNotServed), 1, "{s}");
        assert_eq!(s.rejected(Reject::KeyTypeMismatch), 1, "{s}");
        assert_eq!(s.rejected(Reject::KeyWecMismatch), 1, "{s}");
        assert_eq!(s.rejected(Reject::BadKey), 2, "{s}");
        assert_eq!(s.imported, 1, "{s}");
        assert_eq!(s.import_topics, 1, "{s}");
        let got = sub
            .try_recv()
            .unwrap()
            .expect("the good sample was published");
        assert_eq!(got.seq, 42);
        assert_eq!(got.f_ex_n.to_bits(), e.f_ex_n.to_bits());
        assert!(sub.try_recv().unwrap().is_none(), "nothing else was");
    }

    #[test]
    fn arbitrary_keys_and_bytes_never_panic() {
        use proptest::prelude::*;
        let p = Prefix(format!("wgu{}j_", std::process::id()));
        let config = config(&p.0);
        let counters = Counters::default();
        let imp = std::cell::RefCell::new(Importer::new(&config, &counters).unwrap());
        let good = frame(&Estimate {
            wec_id: 0,
            ..Default::default()
        });
        let mut runner = proptest::test_runner::TestRunner::default();
        runner
            .run(
                &(
                    prop_oneof![
                        Just("wec/0/estimate/ekf".to_owned()),
                        Just("wec/0/sensors".to_owned()),
                        "[a-z0-9/]{0,24}"
                    ],
                    proptest::collection::vec(any::<u8>(), 0..200),
                    any::<usize>(),
                ),
                |(key, noise, cut)| {
                    let mut imp = imp.borrow_mut();
                    imp.handle(&key, &noise);
                    // a valid header in front of noise, cut anywhere
                    let mut f = good.clone();
                    f.extend_from_slice(&noise);
                    imp.handle(&key, &f[..cut % (f.len() + 1)]);
                    Ok(())
                },
            )
            .unwrap();
        let s = counters.snapshot();
        assert!(s.rejected_total() > 0);
    }
}
