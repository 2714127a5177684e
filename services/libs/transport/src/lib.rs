//! # wec-transport: the iceoryx2 plumbing every process shares
//!
//! The plant publisher, the estimator daemon, the controller, the bridge, the recorder and the
//! soak probe all talk through this crate, so that node setup, QoS, signal handling and waiting
//! are identical everywhere:
//!
//! * [`open_node`] creates an iceoryx2 node in a deployment *prefix* (isolation of deployments
//!   and tests), with iceoryx2's signal handling disabled, after removing the stale resources of
//!   dead nodes;
//! * [`TopicPublisher`] / [`TopicSubscriber`] pair a publish-subscribe service with an event
//!   service of the same name and open both with `open_or_create` and the payload's
//!   [`TopicSpec`], so processes can start in any order;
//! * [`Waiter`] waits on a set of subscribers in one of three [`WaitMode`]s;
//! * [`Shutdown`] (SIGINT/SIGTERM via `ctrlc`), [`monotonic_ns`] and
//!   [`set_iceoryx_log_level_from_env`].
//!
//! Logging, common flags, real-time setup and exit codes are not transport: they are in
//! `wec-process`, the library every binary shares.
//!
//! A complete subscriber:
//!
//! ```no_run
//! use wec_messages::{SensorSample, sensors_service};
//! use wec_transport::*;
//!
//! fn main() -> Result<()> {
//!     let shutdown = Shutdown::install()?;
//!     let node = open_node(DEFAULT_PREFIX, "example_subscriber")?;
//!     let subs = [TopicSubscriber::<SensorSample>::open(&node, &sensors_service(1))?];
//!     let mut waiter = Waiter::new(WaitConfig::event())?;
//!     while waiter.wait(&subs, &shutdown)? != WaitOutcome::Shutdown {
//!         for sub in &subs {
//!             while let Some(s) = sub.try_recv()? {
//!                 let latency_ns = monotonic_ns().saturating_sub(s.send_time_ns);
//!                 tracing::info!(seq = s.seq, latency_ns, z_m = s.z_m);
//!             }
//!         }
//!     }
//!     Ok(())
//! }
//! ```
//!
//! and its publisher:
//!
//! ```no_run
//! use wec_messages::{SENSOR_Z_VALID, SensorSample, sensors_service};
//! use wec_transport::*;
//!
//! fn main() -> Result<()> {
//!     let shutdown = Shutdown::install()?;
//!     let node = open_node(DEFAULT_PREFIX, "example_publisher")?;
//!     let publisher = TopicPublisher::<SensorSample>::open(&node, &sensors_service(1))?;
//!     let period_ns = 100_000; // 10 kHz
//!     let start_ns = monotonic_ns();
//!     let mut seq = 0;
//!     while !shutdown.requested() {
//!         sleep_until_monotonic_ns(start_ns + seq * period_ns);
//!         publisher.send_with(|s| {
//!             s.seq = seq;
//!             s.sample_time_ns = seq * period_ns;
//!             s.wec_id = 1;
//!             s.flags = SENSOR_Z_VALID;
//!             s.send_time_ns = monotonic_ns();
//!         })?;
//!         seq += 1;
//!     }
//!     Ok(())
//! }
//! ```

#![warn(missing_docs)]

mod batch;
mod clock;
mod error;
mod node;
mod shutdown;
mod topic;
mod wait;

pub use batch::{BATCH_QOS, BatchPublisher, BatchSubscriber};
pub use clock::{duration_ns, monotonic_ns, set_timer_slack_ns, sleep_until_monotonic_ns};
pub use error::{Result, TransportError};
pub use node::{
    CleanupReport, DEFAULT_PREFIX, IOX2_DEFAULT_PREFIX, SHM_DIR, cleanup_dead_nodes,
    iceoryx_config, iceoryx_root_dir, open_node, remove_prefix_files,
};
pub use shutdown::Shutdown;
pub use topic::{
    EventFactory, PubSubFactory, TICK_MAX_LISTENERS, TICK_MAX_NODES, TICK_MAX_NOTIFIERS, TickGroup,
    TickNotifier, Topic, TopicPublisher, TopicSpec, TopicSubscriber, Waitable, open_tick_listener,
    topic_services,
};
pub use wait::{
    AttachedWaiter, DEFAULT_PREDICTIVE_LATE, DEFAULT_PREDICTIVE_MARGIN, DEFAULT_WAIT_TIMEOUT,
    MAX_PROJECTED_PERIODS, MAX_WAIT_SUBSCRIBERS, WaitConfig, WaitMode, WaitOutcome, WaitStats,
    Waiter,
};

/// The iceoryx2 types callers need to name (node, service type), re-exported so that users
/// do not need iceoryx2 paths.
pub use iceoryx2::prelude::{Node, ipc};

/// The node type of every process: an iceoryx2 node for inter-process services.
pub type IpcNode = Node<ipc::Service>;

/// Sets iceoryx2's own log level (it logs to stderr through its console logger) from
/// `IOX2_LOG_LEVEL` (`trace`, `debug`, `info`, `warn`, `error`, `fatal`), default `warn`.
pub fn set_iceoryx_log_level_from_env() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
}
