//! The error type of every fallible transport operation.
//!
//! Each variant names the operation, the object it was applied to (node, service, prefix) and
//! carries the iceoryx2 or OS cause, so a caller can act on it or print it as is.

use std::path::PathBuf;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError, WaitSetRunError};

/// Result alias of this crate.
pub type Result<T, E = TransportError> = core::result::Result<T, E>;

/// Everything that can go wrong in the transport layer.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The iceoryx2 prefix is not a valid file name (it prefixes every file iceoryx2 creates).
    #[error("iceoryx2 prefix `{prefix}`: {reason}")]
    InvalidPrefix {
        /// The rejected prefix.
        prefix: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The node name is not a valid iceoryx2 node name.
    #[error("iceoryx2 node name `{name}`: {reason}")]
    InvalidNodeName {
        /// The rejected name.
        name: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The service name is not a valid iceoryx2 service name.
    #[error("iceoryx2 service name `{name}`: {reason}")]
    InvalidServiceName {
        /// The rejected name.
        name: String,
        /// Why it was rejected.
        reason: String,
    },
    /// iceoryx2 could not create the node.
    #[error("creating iceoryx2 node `{name}` with prefix `{prefix}`: {source}")]
    NodeCreate {
        /// The prefix of the node's config.
        prefix: String,
        /// The node name.
        name: String,
        /// The iceoryx2 cause.
        source: NodeCreationFailure,
    },
    /// iceoryx2 could not list the nodes of a prefix (for the dead-node cleanup).
    #[error("listing iceoryx2 nodes with prefix `{prefix}`: {source}")]
    NodeList {
        /// The prefix.
        prefix: String,
        /// The iceoryx2 cause.
        source: NodeListFailure,
    },
    /// The publish-subscribe service could not be opened or created. An
    /// `IncompatibleTypes` cause means the other side uses a different payload type name, size
    /// or alignment; a `DoesNotSupportRequested...` cause means the service was created by a
    /// client with smaller QoS settings than [`TopicSpec`](crate::TopicSpec).
    #[error("opening publish-subscribe service `{service}`: {source}")]
    OpenPubSub {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The event service (same name as the publish-subscribe service) could not be opened or
    /// created.
    #[error("opening event service `{service}`: {source}")]
    OpenEvent {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: EventOpenOrCreateError,
    },
    /// The publisher port could not be created (e.g. the service's max publishers reached).
    #[error("creating publisher on `{service}`: {source}")]
    CreatePublisher {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: PublisherCreateError,
    },
    /// The subscriber port could not be created (e.g. the service's max subscribers reached).
    #[error("creating subscriber on `{service}`: {source}")]
    CreateSubscriber {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: SubscriberCreateError,
    },
    /// The notifier port could not be created.
    #[error("creating notifier on `{service}`: {source}")]
    CreateNotifier {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: NotifierCreateError,
    },
    /// The listener port could not be created.
    #[error("creating listener on `{service}`: {source}")]
    CreateListener {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: ListenerCreateError,
    },
    /// No sample could be loaned from the publisher's shared memory.
    #[error("loaning a sample on `{service}`: {source}")]
    Loan {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: LoanError,
    },
    /// The sample could not be delivered.
    #[error("sending a sample on `{service}`: {source}")]
    Send {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: SendError,
    },
    /// The listeners could not be notified after a send.
    #[error("notifying listeners of `{service}`: {source}")]
    Notify {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: NotifierNotifyError,
    },
    /// A sample could not be received.
    #[error("receiving a sample on `{service}`: {source}")]
    Receive {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: ReceiveError,
    },
    /// The subscriber could not (re)connect to a publisher.
    #[error("connecting subscriber of `{service}` to its publishers: {source:?}")]
    Connection {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: ConnectionFailure,
    },
    /// Pending notifications could not be collected from a listener.
    #[error("collecting notifications on `{service}`: {source}")]
    ListenerWait {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: ListenerWaitError,
    },
    /// The iceoryx2 WaitSet could not be created.
    #[error("creating iceoryx2 WaitSet: {0}")]
    WaitSetCreate(WaitSetCreateError),
    /// A listener could not be attached to the WaitSet.
    #[error("attaching listener of `{service}` to the WaitSet: {source}")]
    WaitSetAttach {
        /// The service name.
        service: String,
        /// The iceoryx2 cause.
        source: WaitSetAttachmentError,
    },
    /// A subscriber without a listener was given to a blocking wait.
    #[error(
        "`{service}` has no listener (opened without one): only a busy-polling wait can wait on it; wait on its tick group instead"
    )]
    NoListener {
        /// The service name.
        service: String,
    },
    /// Waiting on the WaitSet failed.
    #[error("waiting on the iceoryx2 WaitSet: {0}")]
    WaitSetRun(WaitSetRunError),
    /// More subscribers were given to one wait than the waiter supports.
    #[error("waiting on {given} subscribers: at most {max} are supported per wait")]
    TooManySubscribers {
        /// Subscribers given.
        given: usize,
        /// The supported maximum, [`MAX_WAIT_SUBSCRIBERS`](crate::MAX_WAIT_SUBSCRIBERS).
        max: usize,
    },
    /// The wait configuration is inconsistent.
    #[error("wait configuration: `{field}` = {value}: {rule}")]
    InvalidWaitConfig {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: String,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// The SIGINT/SIGTERM handler could not be installed.
    #[error("installing the SIGINT/SIGTERM handler: {0}")]
    SignalHandler(#[from] ctrlc::Error),
    /// An OS call (clock, scheduling, affinity, memory locking) failed.
    #[error("{op}: {source}")]
    Os {
        /// The failing call and its arguments.
        op: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file or directory could not be read or removed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

impl TransportError {
    /// A loan from `service`'s publisher failed (built off the hot path: `#[cold]`).
    #[cold]
    pub(crate) fn loan(service: &str, source: LoanError) -> Self {
        TransportError::Loan {
            service: service.to_owned(),
            source,
        }
    }

    /// A send on `service` failed.
    #[cold]
    pub(crate) fn send(service: &str, source: SendError) -> Self {
        TransportError::Send {
            service: service.to_owned(),
            source,
        }
    }
}
