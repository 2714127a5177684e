//! Typed topics: a publish-subscribe service plus an event service of the same name.
//!
//! Every topic of the system is a pair of iceoryx2 services with the same name (for example
//! `wec/1/sensors`): a publish-subscribe service carrying the payload and an event service the
//! publisher notifies after each send, so subscribers can sleep in a WaitSet instead of
//! spinning (docs/model.md section 7). [`TopicPublisher`] and [`TopicSubscriber`] open both with
//! `open_or_create` and the same [`TopicSpec`], so every process can start in any order.

use core::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{Node, ServiceName, ZeroCopySend, ipc};
use wec_messages::{
    Estimate, EstimatorStatus, ExcitationForecast, PlantTruth, PtoCommand, SensorSample,
};

use crate::error::{Result, TransportError};

/// Quality of service of a topic, used identically by the creating and the opening side.
///
/// iceoryx2 sizes the shared memory of each publisher for the worst case,
/// `max_subscribers * (subscriber_max_buffer_size + subscriber_max_borrowed_samples) +
/// history_size + loans` samples, so the buffer size is chosen per kind of topic.
///
/// When the service already exists (created by another process), iceoryx2 checks that it
/// offers at least these values; a C/Python client that creates a service must therefore use
/// at least these values too (or start after one of our processes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// Maximum number of publishers (and notifiers) of the topic.
    pub max_publishers: usize,
    /// Maximum number of subscribers (and listeners) of the topic.
    pub max_subscribers: usize,
    /// Maximum number of nodes (roughly: processes) that may open the topic at once.
    pub max_nodes: usize,
    /// Per-subscriber queue length in samples. When a queue is full the oldest sample is
    /// overwritten (`safe_overflow`), so a slow subscriber loses data but never blocks the
    /// publisher.
    pub subscriber_max_buffer_size: usize,
    /// Samples a subscriber may hold at once (we copy samples out at once, so 2 suffices).
    pub subscriber_max_borrowed_samples: usize,
    /// Samples replayed to a late-joining subscriber (0: none; a late estimator must not
    /// process stale samples).
    pub history_size: usize,
    /// Overwrite the oldest sample of a full subscriber queue instead of blocking the publisher.
    pub safe_overflow: bool,
}

impl TopicSpec {
    /// Sample-rate topics (sensors, truth, estimates; up to 10 kHz): 4096 samples per
    /// subscriber, i.e. 0.4 s at 10 kHz, enough for a subscriber that polls once per ms or a
    /// CSV recorder that stalls while flushing.
    pub const STREAM: TopicSpec = TopicSpec {
        max_publishers: 2,
        max_subscribers: 16,
        max_nodes: 32,
        subscriber_max_buffer_size: 4096,
        subscriber_max_borrowed_samples: 2,
        history_size: 0,
        safe_overflow: true,
    };

    /// Heartbeat topics (1 Hz estimator status): a minute of backlog per subscriber.
    pub const HEARTBEAT: TopicSpec = TopicSpec {
        max_publishers: 2,
        max_subscribers: 16,
        max_nodes: 32,
        subscriber_max_buffer_size: 64,
        subscriber_max_borrowed_samples: 2,
        history_size: 0,
        safe_overflow: true,
    };
}

/// A payload type with its topic QoS. Implemented for every message of `wec-messages`.
pub trait Topic: Debug + Copy + ZeroCopySend + 'static {
    /// The QoS used for every service carrying this payload.
    const QOS: TopicSpec;
}

impl Topic for SensorSample {
    const QOS: TopicSpec = TopicSpec::STREAM;
}
impl Topic for PlantTruth {
    const QOS: TopicSpec = TopicSpec::STREAM;
}
impl Topic for Estimate {
    const QOS: TopicSpec = TopicSpec::STREAM;
}
impl Topic for EstimatorStatus {
    const QOS: TopicSpec = TopicSpec::HEARTBEAT;
}
impl Topic for PtoCommand {
    const QOS: TopicSpec = TopicSpec::STREAM;
}
/// Forecasts come at a tenth of the sample rate by default and a subscriber wants the newest,
/// so the heartbeat's 64-sample queue: at 1,080 bytes a forecast, the stream's 4096 would be
/// 70 MB of shared memory per topic.
impl Topic for ExcitationForecast {
    const QOS: TopicSpec = TopicSpec::HEARTBEAT;
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| TransportError::InvalidServiceName {
        name: name.to_owned(),
        reason: format!("{e:?}"),
    })
}

/// A topic's publish-subscribe service.
pub type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
/// A topic's (or a tick's) event service.
pub type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn open_services<T: Topic>(
    node: &Node<ipc::Service>,
    name: &str,
    spec: &TopicSpec,
) -> Result<(PubSubFactory<T>, EventFactory)> {
    let pubsub = open_pubsub::<T>(node, name, spec)?;
    let event = open_event(
        node,
        name,
        spec.max_publishers,
        spec.max_subscribers,
        spec.max_nodes,
    )?;
    Ok((pubsub, event))
}

/// The publish-subscribe service and the event service of topic `name`, opened (or created)
/// with the payload's [`Topic::QOS`] as every port of ours does: for a reader of a topic's
/// dynamic state (its publishers and notifiers now), such as the C client.
pub fn topic_services<T: Topic>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<(PubSubFactory<T>, EventFactory)> {
    open_services::<T>(node, name, &T::QOS)
}

fn open_pubsub<T: Topic>(
    node: &Node<ipc::Service>,
    name: &str,
    spec: &TopicSpec,
) -> Result<PubSubFactory<T>> {
    let service = service_name(name)?;
    node.service_builder(&service)
        .publish_subscribe::<T>()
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

fn open_event(
    node: &Node<ipc::Service>,
    name: &str,
    max_notifiers: usize,
    max_listeners: usize,
    max_nodes: usize,
) -> Result<EventFactory> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(max_notifiers)
        .max_listeners(max_listeners)
        .max_nodes(max_nodes)
        .open_or_create()
        .map_err(|source| TransportError::OpenEvent {
            service: name.to_owned(),
            source,
        })
}

fn create_notifier(event: &EventFactory, service: &str) -> Result<Notifier<ipc::Service>> {
    event
        .notifier_builder()
        .create()
        .map_err(|source| TransportError::CreateNotifier {
            service: service.to_owned(),
            source,
        })
}

pub(crate) fn create_listener(
    event: &EventFactory,
    service: &str,
) -> Result<Listener<ipc::Service>> {
    event
        .listener_builder()
        .create()
        .map_err(|source| TransportError::CreateListener {
            service: service.to_owned(),
            source,
        })
}

/// Sending side of a topic: a publisher and a notifier on the service of the same name.
///
/// Not `Send`: create it on the thread that uses it (iceoryx2 `ipc::Service` ports are
/// single-threaded).
pub struct TopicPublisher<T: Topic> {
    service: String,
    factory: PubSubFactory<T>,
    publisher: Publisher<ipc::Service, T, ()>,
    /// The topic's own event service's notifier; `None` if opened
    /// [without one](Self::open_without_notifier).
    notifier: Option<Notifier<ipc::Service>>,
    /// Notified after each sample too ([`with_tick`](Self::with_tick)).
    tick: Option<TickNotifier>,
}

impl<T: Topic> Debug for TopicPublisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TopicPublisher")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl<T: Topic> TopicPublisher<T> {
    /// Opens (or creates) topic `service` with the payload's [`Topic::QOS`].
    pub fn open(node: &Node<ipc::Service>, service: &str) -> Result<Self> {
        Self::open_with_spec(node, service, &T::QOS)
    }

    /// Opens (or creates) topic `service` with an explicit QoS (all sides must agree).
    pub fn open_with_spec(
        node: &Node<ipc::Service>,
        service: &str,
        spec: &TopicSpec,
    ) -> Result<Self> {
        let (pubsub, event) = open_services::<T>(node, service, spec)?;
        let publisher = pubsub.publisher_builder().create().map_err(|source| {
            TransportError::CreatePublisher {
                service: service.to_owned(),
                source,
            }
        })?;
        let notifier = create_notifier(&event, service)?;
        Ok(Self {
            service: service.to_owned(),
            factory: pubsub,
            publisher,
            notifier: Some(notifier),
            tick: None,
        })
    }

    /// Opens (or creates) topic `service` with the payload's [`Topic::QOS`] but without the
    /// topic's event service: its samples wake nobody by themselves, so its readers follow a
    /// tick ([`TickNotifier`], [`TickGroup`]) or poll. The event service's static and dynamic
    /// config and the notifier's port tag are not opened: three open files less per topic,
    /// which is what lets one process serve 1,000 WECs under a 20,000 open-file limit
    /// (`messages/README.md`, "Ticks").
    pub fn open_without_notifier(node: &Node<ipc::Service>, service: &str) -> Result<Self> {
        let pubsub = open_pubsub::<T>(node, service, &T::QOS)?;
        let publisher = pubsub.publisher_builder().create().map_err(|source| {
            TransportError::CreatePublisher {
                service: service.to_owned(),
                source,
            }
        })?;
        Ok(Self {
            service: service.to_owned(),
            factory: pubsub,
            publisher,
            notifier: None,
            tick: None,
        })
    }

    /// True if the publisher notifies the topic's own event service after each sample.
    pub fn has_notifier(&self) -> bool {
        self.notifier.is_some()
    }

    /// The same publisher, notifying the tick `tick_service` after every sample as well: for a
    /// publisher of one WEC (a bridge) whose samples a tick reader (the estimator daemon) must
    /// see at once. It opens a notifier of the tick, of which a deployment has at most
    /// [`TICK_MAX_NOTIFIERS`]: a publisher of many WECs sends their samples and notifies one
    /// [`TickNotifier`] after the batch instead.
    pub fn with_tick(mut self, node: &Node<ipc::Service>, tick_service: &str) -> Result<Self> {
        self.tick = Some(TickNotifier::open(node, tick_service)?);
        Ok(self)
    }

    /// The service name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Subscribers connected to the topic now, in every process of the deployment (iceoryx2's
    /// dynamic service config).
    pub fn subscriber_count(&self) -> usize {
        use iceoryx2::prelude::PortFactory;
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Copies `value` into shared memory, delivers it to every connected subscriber and wakes
    /// their listeners. Does not allocate (except to build an error).
    ///
    /// Delivery to zero subscribers is not an error: samples sent before a subscriber connects
    /// are not replayed (history 0).
    #[inline]
    pub fn send(&self, value: &T) -> Result<()> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| TransportError::loan(&self.service, source))?;
        let sample = sample.write_payload(*value);
        sample
            .send()
            .map_err(|source| TransportError::send(&self.service, source))?;
        self.notify()
    }

    /// Loans a sample, lets `fill` write it in place (starting from `T::default()`), then sends
    /// and notifies. `fill` runs after the loan, right before the send, so it is the place to
    /// stamp `send_time_ns = monotonic_ns()`.
    #[inline]
    pub fn send_with(&self, fill: impl FnOnce(&mut T)) -> Result<()>
    where
        T: Default,
    {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| TransportError::loan(&self.service, source))?;
        fill(sample.payload_mut().write(T::default()));
        // SAFETY: the payload was fully initialized by `write` above.
        let sample = unsafe { sample.assume_init() };
        sample
            .send()
            .map_err(|source| TransportError::send(&self.service, source))?;
        self.notify()
    }

    /// As [`send`](Self::send), without waking the listeners: for a batch of samples, followed
    /// by one [`notify`](Self::notify) (a relay that forwards many samples per wake-up, like
    /// `wec-gateway`'s importer, saves a system call per sample and its subscribers a wake-up).
    #[inline]
    pub fn send_quiet(&self, value: &T) -> Result<()> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| TransportError::loan(&self.service, source))?;
        let sample = sample.write_payload(*value);
        sample
            .send()
            .map_err(|source| TransportError::send(&self.service, source))?;
        Ok(())
    }

    /// Wakes the topic's listeners (what [`send`](Self::send) does after each sample; nothing
    /// for a publisher [without notifier](Self::open_without_notifier)), and the tick of
    /// [`with_tick`](Self::with_tick).
    #[inline]
    pub fn notify(&self) -> Result<()> {
        if let Some(notifier) = &self.notifier {
            notifier
                .notify()
                .map(|_| ())
                .map_err(|source| TransportError::Notify {
                    service: self.service.clone(),
                    source,
                })?;
        }
        match &self.tick {
            Some(tick) => tick.notify(),
            None => Ok(()),
        }
    }
}

/// Receiving side of a topic: a subscriber and (unless opened
/// [`without_listener`](Self::open_without_listener)) a listener on the service of the same name.
///
/// Not `Send`: create it on the thread that uses it.
pub struct TopicSubscriber<T: Topic> {
    service: String,
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Option<Listener<ipc::Service>>,
}

impl<T: Topic> Debug for TopicSubscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TopicSubscriber")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl<T: Topic> TopicSubscriber<T> {
    /// Opens (or creates) topic `service` with the payload's [`Topic::QOS`]; the subscriber
    /// queue has the spec's full `subscriber_max_buffer_size`.
    pub fn open(node: &Node<ipc::Service>, service: &str) -> Result<Self> {
        Self::open_with_spec(node, service, &T::QOS)
    }

    /// Opens (or creates) topic `service` with an explicit QoS (all sides must agree).
    pub fn open_with_spec(
        node: &Node<ipc::Service>,
        service: &str,
        spec: &TopicSpec,
    ) -> Result<Self> {
        let (pubsub, event) = open_services::<T>(node, service, spec)?;
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(spec.subscriber_max_buffer_size)
            .create()
            .map_err(|source| TransportError::CreateSubscriber {
                service: service.to_owned(),
                source,
            })?;
        let listener = create_listener(&event, service)?;
        Ok(Self {
            service: service.to_owned(),
            subscriber,
            listener: Some(listener),
        })
    }

    /// Opens (or creates) topic `service` with the payload's [`Topic::QOS`] but no listener:
    /// for a reader woken by a tick ([`TickGroup`]) instead of the topic's own notifications.
    /// The publisher's per-sample notification then finds no listener of ours and costs no
    /// system call, and the reader holds one socket less per topic.
    pub fn open_without_listener(node: &Node<ipc::Service>, service: &str) -> Result<Self> {
        let spec = &T::QOS;
        let pubsub = open_pubsub::<T>(node, service, spec)?;
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(spec.subscriber_max_buffer_size)
            .create()
            .map_err(|source| TransportError::CreateSubscriber {
                service: service.to_owned(),
                source,
            })?;
        Ok(Self {
            service: service.to_owned(),
            subscriber,
            listener: None,
        })
    }

    /// The service name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Takes the oldest queued sample, copied out of shared memory (payloads are `Copy`, the
    /// shared-memory slot is released at once). `Ok(None)` if the queue is empty. Does not
    /// allocate and does not consume listener notifications.
    #[inline]
    pub fn try_recv(&self) -> Result<Option<T>> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(source) => Err(self.receive_error(source)),
        }
    }

    /// True if [`try_recv`](Self::try_recv) would return a sample. Cheap (shared-memory reads,
    /// no system call); this is what the busy-poll wait spins on.
    #[inline]
    pub fn has_samples(&self) -> Result<bool> {
        self.subscriber
            .has_samples()
            .map_err(|source| TransportError::Connection {
                service: self.service.clone(),
                source,
            })
    }

    /// The event listener of the topic, for attaching to a WaitSet of one's own (`None` if
    /// opened without one).
    pub fn listener(&self) -> Option<&Listener<ipc::Service>> {
        self.listener.as_ref()
    }

    /// Consumes the pending notifications of the listener without blocking (one non-blocking
    /// system call when notifications are pending). Returns how many notifications were
    /// pending (0 without a listener). Samples are not touched.
    pub fn drain_events(&self) -> Result<u64> {
        match &self.listener {
            Some(listener) => drain_listener(listener, &self.service),
            None => Ok(0),
        }
    }

    #[cold]
    fn receive_error(&self, source: iceoryx2::port::ReceiveError) -> TransportError {
        TransportError::Receive {
            service: self.service.clone(),
            source,
        }
    }
}

pub(crate) fn drain_listener(listener: &Listener<ipc::Service>, service: &str) -> Result<u64> {
    listener
        .try_wait(|_| {})
        .map_err(|source| TransportError::ListenerWait {
            service: service.to_owned(),
            source,
        })
}

/// What a [`Waiter`](crate::Waiter) needs from a subscriber: a non-consuming data check, the
/// listener to sleep on, and a way to consume its notifications.
///
/// Implemented for every [`TopicSubscriber`], so a waiter can mix payload types through
/// `&[&dyn Waitable]`.
pub trait Waitable {
    /// The service name (for error messages).
    fn service_name(&self) -> &str;
    /// True if at least one sample is queued.
    fn has_samples(&self) -> Result<bool>;
    /// The listener notified after each send (or each tick); `None` if there is none, which
    /// only a busy-polling waiter accepts.
    fn listener(&self) -> Option<&Listener<ipc::Service>>;
    /// Consumes pending notifications without blocking.
    fn drain_events(&self) -> Result<u64>;
}

impl<T: Topic> Waitable for TopicSubscriber<T> {
    fn service_name(&self) -> &str {
        TopicSubscriber::service_name(self)
    }
    #[inline]
    fn has_samples(&self) -> Result<bool> {
        TopicSubscriber::has_samples(self)
    }
    fn listener(&self) -> Option<&Listener<ipc::Service>> {
        TopicSubscriber::listener(self)
    }
    fn drain_events(&self) -> Result<u64> {
        TopicSubscriber::drain_events(self)
    }
}

impl<W: Waitable + ?Sized> Waitable for &W {
    fn service_name(&self) -> &str {
        (**self).service_name()
    }
    #[inline]
    fn has_samples(&self) -> Result<bool> {
        (**self).has_samples()
    }
    fn listener(&self) -> Option<&Listener<ipc::Service>> {
        (**self).listener()
    }
    fn drain_events(&self) -> Result<u64> {
        (**self).drain_events()
    }
}

/// Quality of service of a tick event service ([`TickNotifier`], [`TickGroup`]): several
/// publishers may serve parts of one farm (a plant per string of buoys), several readers may
/// wait on one tick (the daemon's threads, a probe, a recorder).
/// Every publisher process holds one notifier of each tick it sends (a one-WEC bridge each), so
/// a farm may have many.
pub const TICK_MAX_NOTIFIERS: usize = 256;
/// See [`TICK_MAX_NOTIFIERS`].
pub const TICK_MAX_LISTENERS: usize = 64;
/// See [`TICK_MAX_NOTIFIERS`].
pub const TICK_MAX_NODES: usize = 512;

/// A listener of tick `service` (for a reader that sleeps on it without a [`TickGroup`], such as
/// the C client of one WEC when its topic has no notifier).
pub fn open_tick_listener(
    node: &Node<ipc::Service>,
    service: &str,
) -> Result<Listener<ipc::Service>> {
    create_listener(&open_tick(node, service)?, service)
}

pub(crate) fn open_tick(node: &Node<ipc::Service>, service: &str) -> Result<EventFactory> {
    open_event(
        node,
        service,
        TICK_MAX_NOTIFIERS,
        TICK_MAX_LISTENERS,
        TICK_MAX_NODES,
    )
}

/// The sending side of a tick: one notification after a batch of samples on many topics (one
/// per WEC), so a reader of all of them wakes once per batch, not once per topic
/// (`messages/README.md`, "Ticks"). Pair it with [`TickGroup`] on the reading side.
pub struct TickNotifier {
    service: String,
    notifier: Notifier<ipc::Service>,
}

impl Debug for TickNotifier {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TickNotifier")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl TickNotifier {
    /// Opens (or creates) the tick event service `service`.
    pub fn open(node: &Node<ipc::Service>, service: &str) -> Result<Self> {
        let event = open_tick(node, service)?;
        let notifier = create_notifier(&event, service)?;
        Ok(Self {
            service: service.to_owned(),
            notifier,
        })
    }

    /// The service name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Wakes every listener of the tick (one unix-datagram send per listener whose previous
    /// notification was consumed; none without listeners). Call it after the batch's last
    /// send.
    #[inline]
    pub fn notify(&self) -> Result<()> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|source| TransportError::Notify {
                service: self.service.clone(),
                source,
            })
    }
}

/// Many topics of one payload read together, woken by one tick: the topics' subscribers are
/// opened [without listeners](TopicSubscriber::open_without_listener) and the group listens on
/// the tick event service instead. As a [`Waitable`] it is one entry of a wait, whatever the
/// number of topics, so a daemon serving 1,000 WECs sleeps on one listener and wakes once per
/// tick.
///
/// ```no_run
/// # use wec_transport::*;
/// # use wec_messages::*;
/// # fn run(node: &IpcNode, shutdown: &Shutdown) -> Result<()> {
/// let names: Vec<String> = (0..1000).map(sensors_service).collect();
/// let group = TickGroup::<SensorSample>::open(node, SENSORS_TICK_SERVICE, &names)?;
/// let groups = [group];
/// let mut waiter = Waiter::new(WaitConfig::event())?;
/// let mut waiter = waiter.attach(&groups)?;
/// while waiter.wait(shutdown)? != WaitOutcome::Shutdown {
///     for sub in groups[0].subscribers() {
///         while let Some(sample) = sub.try_recv()? {
///             # let _ = sample;
///         }
///     }
/// }
/// # Ok(())
/// # }
/// ```
pub struct TickGroup<T: Topic> {
    service: String,
    subscribers: Vec<TopicSubscriber<T>>,
    listener: Listener<ipc::Service>,
}

impl<T: Topic> Debug for TickGroup<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TickGroup")
            .field("tick", &self.service)
            .field("topics", &self.subscribers.len())
            .finish_non_exhaustive()
    }
}

impl<T: Topic> TickGroup<T> {
    /// Opens the tick `tick_service`'s listener and a listener-less subscriber per topic of
    /// `topics`, in that order.
    pub fn open<S: AsRef<str>>(
        node: &Node<ipc::Service>,
        tick_service: &str,
        topics: &[S],
    ) -> Result<Self> {
        let subscribers = topics
            .iter()
            .map(|name| TopicSubscriber::open_without_listener(node, name.as_ref()))
            .collect::<Result<Vec<_>>>()?;
        let event = open_tick(node, tick_service)?;
        let listener = create_listener(&event, tick_service)?;
        Ok(Self {
            service: tick_service.to_owned(),
            subscribers,
            listener,
        })
    }

    /// The topics' subscribers, in the order given to [`open`](Self::open).
    pub fn subscribers(&self) -> &[TopicSubscriber<T>] {
        &self.subscribers
    }
}

impl<T: Topic> Waitable for TickGroup<T> {
    fn service_name(&self) -> &str {
        &self.service
    }
    /// Any topic of the group has a sample (a scan of shared-memory reads, no system call).
    #[inline]
    fn has_samples(&self) -> Result<bool> {
        for sub in &self.subscribers {
            if sub.has_samples()? {
                return Ok(true);
            }
        }
        Ok(false)
    }
    fn listener(&self) -> Option<&Listener<ipc::Service>> {
        Some(&self.listener)
    }
    fn drain_events(&self) -> Result<u64> {
        drain_listener(&self.listener, &self.service)
    }
}
