//! Batches: one sample carrying a slice of payloads, for a farm's many WECs per period.
//!
//! A publisher of 1,000 WECs that sends one sample per WEC pays a loan, a send and a
//! delivery per WEC and period (about a microsecond each on our machines: a whole core at
//! 1 kHz); its readers pay a receive each. A batch service (`wec/farm/sensors`,
//! `wec/farm/estimate/{filter}`, `messages/README.md`, "Farm batches") carries them all in one
//! sample of a slice: one loan, one send, one receive per period. A batch service has no event
//! service of its own: its readers follow a tick (`wec/tick/sensors`, `wec/tick/estimates`),
//! which the batch publisher notifies after each send.

use core::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{AllocationStrategy, Node, ipc};

use crate::error::{Result, TransportError};
use crate::topic::{
    Topic, TopicSpec, Waitable, create_listener, drain_listener, open_tick, service_name,
};

/// Quality of service of every batch service. A batch is a whole period of a farm, so a
/// subscriber's queue of 256 holds 256 periods (a quarter of a second at 1 kHz: a reader
/// descheduled for 100 ms on a loaded machine loses nothing); shared memory per publisher is
/// `max_subscribers x (256 + 2)` batches (at 1,000 WECs of 120-byte estimates, 124 MB of
/// virtual memory, touched only as used). Four subscribers: the daemon, or a farm controller,
/// a recorder and a gateway.
pub const BATCH_QOS: TopicSpec = TopicSpec {
    max_publishers: 16,
    max_subscribers: 4,
    max_nodes: 32,
    subscriber_max_buffer_size: 256,
    subscriber_max_borrowed_samples: 2,
    history_size: 0,
    safe_overflow: true,
};

type SliceFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [T], ()>;

fn open_batch_service<T: Topic>(node: &Node<ipc::Service>, name: &str) -> Result<SliceFactory<T>> {
    let spec = &BATCH_QOS;
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[T]>()
        .max_publishers(spec.max_publishers)
        .max_subscribers(spec.max_subscribers)
        .max_nodes(spec.max_nodes)
        .subscriber_max_buffer_size(spec.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(spec.subscriber_max_borrowed_samples)
        .history_size(spec.history_size)
        .enable_safe_overflow(spec.safe_overflow)
        .open_or_create()
        .map_err(|source| TransportError::OpenPubSub {
            service: name.to_owned(),
            source,
        })
}

/// Sending side of a batch service. Not `Send` (iceoryx2 `ipc::Service` ports are
/// single-threaded).
pub struct BatchPublisher<T: Topic> {
    service: String,
    factory: SliceFactory<T>,
    publisher: Publisher<ipc::Service, [T], ()>,
    max_len: usize,
}

impl<T: Topic> Debug for BatchPublisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BatchPublisher")
            .field("service", &self.service)
            .field("max_len", &self.max_len)
            .finish_non_exhaustive()
    }
}

impl<T: Topic> BatchPublisher<T> {
    /// Opens (or creates) batch service `service` for batches of up to `max_len` payloads (the
    /// shared memory is sized for it once, at start: a longer batch is an error, never an
    /// allocation on the way).
    pub fn open(node: &Node<ipc::Service>, service: &str, max_len: usize) -> Result<Self> {
        let factory = open_batch_service::<T>(node, service)?;
        let publisher = factory
            .publisher_builder()
            .initial_max_slice_len(max_len.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|source| TransportError::CreatePublisher {
                service: service.to_owned(),
                source,
            })?;
        Ok(Self {
            service: service.to_owned(),
            factory,
            publisher,
            max_len: max_len.max(1),
        })
    }

    /// The service name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// The longest batch this publisher sends.
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// Subscribers connected now, in every process of the deployment.
    pub fn subscriber_count(&self) -> usize {
        use iceoryx2::prelude::PortFactory;
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Sends `values` as one sample (at most [`max_len`](Self::max_len) of them). Wakes nobody:
    /// the caller notifies the tick its readers follow. Does not allocate (except to build an
    /// error).
    #[inline]
    pub fn send(&self, values: &[T]) -> Result<()> {
        let sample = self
            .publisher
            .loan_slice_uninit(values.len())
            .map_err(|source| TransportError::loan(&self.service, source))?;
        let sample = sample.write_from_slice(values);
        sample
            .send()
            .map_err(|source| TransportError::send(&self.service, source))?;
        Ok(())
    }

    /// Loans a batch of `len` payloads, lets `fill(i)` make each in place, then sends it. `fill`
    /// runs after the loan, so it is the place to stamp send times.
    #[inline]
    pub fn send_with(&self, len: usize, fill: impl FnMut(usize) -> T) -> Result<()> {
        let sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|source| TransportError::loan(&self.service, source))?;
        let sample = sample.write_from_fn(fill);
        sample
            .send()
            .map_err(|source| TransportError::send(&self.service, source))?;
        Ok(())
    }
}

/// Receiving side of a batch service, with a listener of the tick its publishers notify: a
/// [`Waitable`] for the [`Waiter`](crate::Waiter).
pub struct BatchSubscriber<T: Topic> {
    service: String,
    tick: String,
    subscriber: Subscriber<ipc::Service, [T], ()>,
    listener: Listener<ipc::Service>,
}

impl<T: Topic> Debug for BatchSubscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BatchSubscriber")
            .field("service", &self.service)
            .field("tick", &self.tick)
            .finish_non_exhaustive()
    }
}

impl<T: Topic> BatchSubscriber<T> {
    /// Opens (or creates) batch service `service` and a listener of `tick_service`.
    pub fn open(node: &Node<ipc::Service>, service: &str, tick_service: &str) -> Result<Self> {
        let factory = open_batch_service::<T>(node, service)?;
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(BATCH_QOS.subscriber_max_buffer_size)
            .create()
            .map_err(|source| TransportError::CreateSubscriber {
                service: service.to_owned(),
                source,
            })?;
        let listener = create_listener(&open_tick(node, tick_service)?, tick_service)?;
        Ok(Self {
            service: service.to_owned(),
            tick: tick_service.to_owned(),
            subscriber,
            listener,
        })
    }

    /// The batch service's name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Takes the oldest batch, if any, and hands its payloads to `each` in place (no copy out
    /// of shared memory); returns how many there were, `None` if no batch was queued.
    #[inline]
    pub fn recv_each(&self, mut each: impl FnMut(&T)) -> Result<Option<usize>> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                let batch = sample.payload();
                for value in batch {
                    each(value);
                }
                Ok(Some(batch.len()))
            }
            Ok(None) => Ok(None),
            Err(source) => Err(TransportError::Receive {
                service: self.service.clone(),
                source,
            }),
        }
    }
}

impl<T: Topic> Waitable for BatchSubscriber<T> {
    fn service_name(&self) -> &str {
        &self.service
    }
    #[inline]
    fn has_samples(&self) -> Result<bool> {
        self.subscriber
            .has_samples()
            .map_err(|source| TransportError::Connection {
                service: self.service.clone(),
                source,
            })
    }
    fn listener(&self) -> Option<&Listener<ipc::Service>> {
        Some(&self.listener)
    }
    fn drain_events(&self) -> Result<u64> {
        drain_listener(&self.listener, &self.tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{TickNotifier, open_node, remove_prefix_files};
    use wec_messages::SensorSample;

    #[test]
    fn a_batch_arrives_whole_and_in_order() {
        let prefix = format!("batch_unit_{}_", std::process::id());
        {
            let node = open_node(&prefix, "batch-test").unwrap();
            let sub =
                BatchSubscriber::<SensorSample>::open(&node, "wec/farm/sensors", "tick/t").unwrap();
            let publisher =
                BatchPublisher::<SensorSample>::open(&node, "wec/farm/sensors", 5).unwrap();
            let tick = TickNotifier::open(&node, "tick/t").unwrap();
            assert_eq!(publisher.subscriber_count(), 1);
            assert_eq!(sub.recv_each(|_| {}).unwrap(), None);
            publisher
                .send_with(5, |i| SensorSample {
                    wec_id: i as u32,
                    seq: 7,
                    ..SensorSample::default()
                })
                .unwrap();
            publisher.send(&[SensorSample::default(); 2]).unwrap();
            tick.notify().unwrap();
            assert!(sub.has_samples().unwrap());
            assert_eq!(sub.drain_events().unwrap(), 1);
            let mut ids = Vec::new();
            assert_eq!(
                sub.recv_each(|s| ids.push((s.wec_id, s.seq))).unwrap(),
                Some(5)
            );
            assert_eq!(ids, (0..5).map(|i| (i, 7)).collect::<Vec<_>>());
            assert_eq!(sub.recv_each(|_| {}).unwrap(), Some(2));
            assert_eq!(sub.recv_each(|_| {}).unwrap(), None);
            // Beyond the publisher's size: an error naming the service, nothing sent.
            let err = publisher.send(&[SensorSample::default(); 6]).unwrap_err();
            assert!(err.to_string().contains("wec/farm/sensors"), "{err}");
            assert_eq!(sub.recv_each(|_| {}).unwrap(), None);
        }
        remove_prefix_files(&prefix).unwrap();
    }

    #[test]
    fn a_batch_of_any_publisher_is_seen_waiting() {
        // The estimator's threads each publish their share's estimate batch from a node of
        // their own; a reader follows all of them.
        let prefix = format!("batch_unit2_{}_", std::process::id());
        {
            let node = open_node(&prefix, "batch-reader").unwrap();
            let sub =
                BatchSubscriber::<SensorSample>::open(&node, "wec/farm/estimate/ekf", "tick/e")
                    .unwrap();
            let nodes: Vec<_> = (0..2)
                .map(|k| open_node(&prefix, &format!("batch-thread-{k}")).unwrap())
                .collect();
            let pubs: Vec<_> = nodes
                .iter()
                .map(|n| {
                    BatchPublisher::<SensorSample>::open(n, "wec/farm/estimate/ekf", 3).unwrap()
                })
                .collect();
            for round in 0..4u64 {
                for (k, p) in pubs.iter().enumerate().rev() {
                    p.send_with(2, |i| SensorSample {
                        wec_id: (2 * k + i) as u32,
                        seq: round,
                        ..SensorSample::default()
                    })
                    .unwrap();
                    assert!(sub.has_samples().unwrap(), "round {round}, publisher {k}");
                    let mut got = Vec::new();
                    assert_eq!(
                        sub.recv_each(|s| got.push((s.wec_id, s.seq))).unwrap(),
                        Some(2)
                    );
                    assert_eq!(got, [((2 * k) as u32, round), ((2 * k + 1) as u32, round)]);
                    assert!(!sub.has_samples().unwrap());
                }
            }
        }
        remove_prefix_files(&prefix).unwrap();
    }

    #[test]
    fn a_reader_is_woken_by_the_tick_of_each_publisher() {
        // Two publishers on nodes of their own, each notifying the tick after its batch, as the
        // estimator's threads do: the reader blocks, and each notification wakes it. A lost
        // notification would end the wait at its (long) timeout instead.
        use crate::{Shutdown, WaitConfig, WaitOutcome, Waiter};
        let prefix = format!("batch_unit3_{}_", std::process::id());
        {
            let node = open_node(&prefix, "batch-reader").unwrap();
            let sub =
                [
                    BatchSubscriber::<SensorSample>::open(&node, "wec/farm/estimate/ekf", "tick/e")
                        .unwrap(),
                ];
            let (go, turns) = std::sync::mpsc::channel::<(usize, u64)>();
            let writer_prefix = prefix.clone();
            let writer = std::thread::spawn(move || {
                let nodes: Vec<_> = (0..2)
                    .map(|k| open_node(&writer_prefix, &format!("batch-thread-{k}")).unwrap())
                    .collect();
                let pubs: Vec<_> = nodes
                    .iter()
                    .map(|n| {
                        let p = BatchPublisher::<SensorSample>::open(n, "wec/farm/estimate/ekf", 3)
                            .unwrap();
                        (p, TickNotifier::open(n, "tick/e").unwrap())
                    })
                    .collect();
                for (k, round) in turns {
                    // after the reader has gone to sleep (most of the time)
                    std::thread::sleep(std::time::Duration::from_millis(2));
                    let (p, tick) = &pubs[k];
                    p.send(&[SensorSample {
                        seq: round,
                        wec_id: k as u32,
                        ..SensorSample::default()
                    }])
                    .unwrap();
                    tick.notify().unwrap();
                }
            });
            let mut config = WaitConfig::event();
            config.timeout = std::time::Duration::from_secs(30);
            let mut waiter = Waiter::new(config).unwrap();
            let mut waiter = waiter.attach(&sub).unwrap();
            let shutdown = Shutdown::new();
            // the writer's publishers are connected once the first batch arrives
            go.send((0, 0)).unwrap();
            assert_eq!(waiter.wait(&shutdown).unwrap(), WaitOutcome::Ready);
            while sub[0].recv_each(|_| {}).unwrap().is_some() {}
            for round in 1..40u64 {
                for k in 0..2 {
                    go.send((k, round)).unwrap();
                    assert_eq!(
                        waiter.wait(&shutdown).unwrap(),
                        WaitOutcome::Ready,
                        "round {round}, publisher {k}: {:?}",
                        waiter.stats()
                    );
                    let mut got = Vec::new();
                    while sub[0]
                        .recv_each(|s| got.push((s.wec_id, s.seq)))
                        .unwrap()
                        .is_some()
                    {}
                    assert_eq!(got, [(k as u32, round)]);
                }
            }
            assert_eq!(waiter.stats().timeouts, 0);
            drop(go);
            writer.join().unwrap();
        }
        remove_prefix_files(&prefix).unwrap();
    }
}
