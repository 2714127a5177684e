//! # wec-gateway: a farm across hosts over Zenoh
//!
//! Carries chosen topics of one iceoryx2 deployment (by pattern: `wec/*/estimate/ekf`,
//! `wec/*/status/*`, `wec/*/sensors`, ...) to Zenoh key expressions of the same names
//! (**export**) or from Zenoh into the deployment (**import**). Every sample travels as one
//! frame of [`wec_messages::frame`]: a 16-byte header naming the payload type, its version and
//! its length, then the payload bytes as in memory, so every field, sequence number and time
//! stamp arrives bit for bit, and a sample of the wrong size, an unknown type or version, a
//! key of a WEC the deployment does not serve or a key whose topic carries another type is
//! rejected and counted ([`Counters`], [`Reject`]).
//!
//! * [`config`]: `config/gateway.toml` (Zenoh mode, endpoints, scouting off by default, the
//!   routes), command-line overrides, the Zenoh session configuration;
//! * [`pattern`]: topic patterns and service-name parsing;
//! * [`export`]: periodic discovery of matching iceoryx2 services, WaitSet, put on Zenoh;
//! * [`import`]: Zenoh subscriber, checks, publish on iceoryx2;
//! * [`bench`]: the per-hop latency and throughput measurement (`wec-gateway bench`).

#![warn(missing_docs)]

pub mod bench;
pub mod config;
pub mod counters;
pub mod export;
pub mod import;
pub mod pattern;

use std::sync::Arc;
use std::time::{Duration, Instant};

pub use config::{ConfigError, Direction, GatewayConfig, GatewayFile, Overrides};
pub use counters::{Counters, Reject, Snapshot};
use wec_transport::Shutdown;
use zenoh::Wait;

/// What can go wrong while the gateway runs.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// The configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// iceoryx2, through wec-transport.
    #[error(transparent)]
    Transport(#[from] wec_transport::TransportError),
    /// An iceoryx2 port of one topic.
    #[error("{service}: {message}")]
    Port {
        /// The service.
        service: String,
        /// What failed.
        message: String,
    },
    /// Listing the deployment's services.
    #[error("listing the iceoryx2 services: {0}")]
    Discovery(String),
    /// Zenoh.
    #[error("zenoh: {what}: {message}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's error.
        message: String,
    },
    /// Encoding a frame.
    #[error("frame: {0}")]
    Frame(#[from] wec_messages::frame::FrameError),
    /// A worker thread.
    #[error("{0} thread: {1}")]
    Thread(&'static str, String),
}

/// The crate's result.
pub type Result<T, E = GatewayError> = core::result::Result<T, E>;

/// Opens the Zenoh session of `config`.
pub fn open_session(config: &GatewayConfig) -> Result<zenoh::Session> {
    let zc = config.zenoh_config()?;
    zenoh::open(zc).wait().map_err(|e| GatewayError::Zenoh {
        what: "opening the session".into(),
        message: e.to_string(),
    })
}

/// Runs a gateway until `shutdown` (or a worker fails): the Zenoh session, an export thread if
/// a route exports, an import thread if one imports; logs the counters every
/// `stats_interval` and returns them at the end.
pub fn run(config: &GatewayConfig, shutdown: &Shutdown) -> Result<Snapshot> {
    let session = open_session(config)?;
    let counters = Arc::new(Counters::default());
    let exports = config
        .routes
        .iter()
        .any(|r| r.direction == Direction::Export);
    let (subscribers, rx) = import::subscribe(config, &session, counters.clone())?;
    let imports = !subscribers.is_empty();
    tracing::info!(
        prefix = config.prefix,
        mode = ?config.zenoh.mode,
        listen = ?config.zenoh.listen,
        connect = ?config.zenoh.connect,
        scouting = config.zenoh.scouting,
        routes = ?config.routes.iter().map(|r| format!("{:?} {}", r.direction, r.pattern)).collect::<Vec<_>>(),
        "gateway running"
    );
    let result = std::thread::scope(|scope| -> Result<()> {
        let worker_stop = shutdown.clone();
        let export = exports.then(|| {
            let (session, counters, stop) = (&session, &*counters, worker_stop.clone());
            std::thread::Builder::new()
                .name("export".into())
                .spawn_scoped(scope, move || {
                    let r = export::run_export(config, session, counters, &stop);
                    if r.is_err() {
                        stop.request();
                    }
                    r
                })
        });
        let import = imports.then(|| {
            let (counters, stop) = (&*counters, worker_stop.clone());
            std::thread::Builder::new()
                .name("import".into())
                .spawn_scoped(scope, move || {
                    let r = import::run_import(config, rx, counters, &stop);
                    if r.is_err() {
                        stop.request();
                    }
                    r
                })
        });
        let mut next = Instant::now() + config.stats_interval;
        while !shutdown.requested() {
            std::thread::sleep(Duration::from_millis(50));
            if Instant::now() >= next {
                next += config.stats_interval;
                tracing::info!("counters: {}", counters.snapshot());
            }
        }
        let export = export
            .transpose()
            .map_err(|e| GatewayError::Thread("export", e.to_string()))?;
        let import = import
            .transpose()
            .map_err(|e| GatewayError::Thread("import", e.to_string()))?;
        // A put that waits for room on a congested link (congestion "block") does not see the
        // stop: after a grace period, closing the session makes it return.
        let grace = Instant::now() + Duration::from_secs(2);
        let busy = |h: &Option<std::thread::ScopedJoinHandle<'_, Result<()>>>| {
            h.as_ref().is_some_and(|h| !h.is_finished())
        };
        while (busy(&export) || busy(&import)) && Instant::now() < grace {
            std::thread::sleep(Duration::from_millis(20));
        }
        if busy(&export) || busy(&import) {
            tracing::warn!("a worker is still waiting on Zenoh after 2 s: closing the session");
            let _ = session.close().wait();
        }
        let mut first_error = None;
        for (name, handle) in [("export", export), ("import", import)] {
            let Some(handle) = handle else { continue };
            let r = handle
                .join()
                .unwrap_or_else(|_| Err(GatewayError::Thread(name, "panicked".into())));
            if let Err(e) = r {
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    });
    drop(subscribers);
    let _ = session.close().wait();
    let snapshot = counters.snapshot();
    tracing::info!("final counters: {snapshot}");
    result.map(|()| snapshot)
}
