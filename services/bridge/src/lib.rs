//! # wec-bridge: real sensors onto `wec/{id}/sensors`
//!
//! The bridge is where measurements from outside enter the system. It publishes one
//! [`SensorSample`](wec_messages::SensorSample) per measurement on
//! [`sensors_service`](wec_messages::sensors_service)`(wec_id)`, exactly as the simulated plant
//! does, so the estimator cannot tell them apart:
//!
//! * [`udp`]: `wec-bridge udp` receives one datagram per sample from a data-acquisition box;
//!   the wire format is in [`datagram`] ([`encode_datagram`], [`decode_datagram`]). One WEC
//!   ([`run_udp`]), or many ([`run_udp_wecs`], a [`WecSet`]): then each wake-up's queued
//!   datagrams go out as one farm batch on
//!   [`FARM_SENSORS_SERVICE`](wec_messages::FARM_SENSORS_SERVICE) (or on each WEC's topic)
//!   followed by one sensors tick;
//! * [`replay`](mod@replay): `wec-bridge csv` replays a sensors CSV (the recorder's or `wec-sim record`'s
//!   format, read with [`wec_formats::SensorsCsvReader`]) at the file's pace or as fast as
//!   the subscribers can take it; with `--wec-file ID=FILE` per WEC ([`replay_wecs`]) it
//!   replays the files of many WECs row by row, each round as one farm batch (`--farm`) or on
//!   each WEC's topic, followed by one sensors tick.
//!
//! ## Validity flags
//!
//! Neither source carries flags. The bridge sets `SENSOR_Z_VALID` if `z_m` is finite and
//! `SENSOR_F_EM_VALID` if `f_em_n` is finite ([`validity_flags`]) and publishes the sample
//! *with its values as received*, NaN or infinite included. It does not drop them: the
//! estimator's input guard is the one place that decides what a sample with an invalid value
//! means (predict only, `ESTIMATE_SAMPLE_REJECTED`), counts it in its status, and keeps the
//! sequence numbers free of gaps the bridge would otherwise create. What the bridge drops
//! are inputs it cannot interpret at all: malformed CSV rows and malformed datagrams, each
//! counted by reason.
//!
//! ## Datagram (see [`datagram`])
//!
//! 40 bytes, little-endian: magic `u32` (`"WEC1"` = `0x31434557`), `wec_id` `u32`, `seq`
//! `u64`, `sample_time_ns` `u64`, `z_m` `f64`, `f_em_n` `f64`.
//!
//! ```
//! use wec_bridge::{Datagram, decode_datagram, encode_datagram};
//!
//! let d = Datagram { wec_id: 0, seq: 42, sample_time_ns: 42_000_000, z_m: 0.12, f_em_n: -3.4e3 };
//! let bytes: [u8; 40] = encode_datagram(&d);
//! assert_eq!(&bytes[..4], b"WEC1");
//! assert_eq!(decode_datagram(&bytes), Ok(d));
//! assert!(decode_datagram(&bytes[..39]).is_err());
//! ```

#![warn(missing_docs)]

use std::net::SocketAddr;

use wec_messages::{SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample};
use wec_transport::{TopicPublisher, monotonic_ns};

pub mod datagram;
pub mod replay;
pub mod udp;
pub mod wecs;

pub use datagram::{
    DATAGRAM_LEN, Datagram, DatagramError, MAGIC, decode_datagram, encode_datagram,
};
pub use replay::{
    Pace, ReplayConfig, ReplaySummary, SubscriberWait, replay, replay_wecs,
    sleep_until_or_shutdown, wait_for_subscribers,
};
pub use udp::{UdpConfig, UdpCounters, WecsOutput, run_udp, run_udp_wecs};
pub use wecs::{MAX_FARM_WECS, ManyWecs, WecSet, WecSetError};

/// The `SensorSample::flags` of a measurement: `SENSOR_Z_VALID` if `z_m` is finite,
/// `SENSOR_F_EM_VALID` if `f_em_n` is finite.
#[inline]
pub fn validity_flags(z_m: f64, f_em_n: f64) -> u32 {
    let mut flags = 0;
    if z_m.is_finite() {
        flags |= SENSOR_Z_VALID;
    }
    if f_em_n.is_finite() {
        flags |= SENSOR_F_EM_VALID;
    }
    flags
}

/// Publishes one measurement of WEC `wec_id`, as both sources do: the values as received, the
/// [`validity_flags`] of their finiteness, and `send_time_ns` = `CLOCK_MONOTONIC` right before
/// the send (where the end-to-end latency starts).
#[inline]
pub(crate) fn publish_measurement(
    publisher: &TopicPublisher<SensorSample>,
    wec_id: u32,
    seq: u64,
    sample_time_ns: u64,
    z_m: f64,
    f_em_n: f64,
) -> Result<(), wec_transport::TransportError> {
    let flags = validity_flags(z_m, f_em_n);
    publisher.send_with(|s| {
        s.seq = seq;
        s.sample_time_ns = sample_time_ns;
        s.z_m = z_m;
        s.f_em_n = f_em_n;
        s.wec_id = wec_id;
        s.flags = flags;
        s.send_time_ns = monotonic_ns();
    })
}

/// Why the bridge failed.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The CSV file could not be read (rows that do not parse are skipped, not errors).
    #[error(transparent)]
    Csv(#[from] wec_formats::CsvError),
    /// Publishing failed.
    #[error(transparent)]
    Transport(#[from] wec_transport::TransportError),
    /// The UDP socket could not be bound or configured.
    #[error("UDP socket {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
    /// The UDP socket could not be switched between blocking and non-blocking receives (the
    /// drain of a bridge of many WECs).
    #[error("UDP socket: switching non-blocking mode: {0}")]
    NonBlocking(std::io::Error),
    /// The outputs do not match the WECs served (a caller's mistake).
    #[error("bridge setup: {0}")]
    Setup(String),
}

/// What the in-process tests of [`replay`](mod@replay) and [`udp`] share.
#[cfg(test)]
mod test_support {
    /// Removes the test's iceoryx2 files when dropped, also when the test panics.
    pub(crate) struct RemovePrefixFiles(pub(crate) String);

    impl Drop for RemovePrefixFiles {
        fn drop(&mut self) {
            let _ = wec_transport::remove_prefix_files(&self.0);
        }
    }

    /// Every farm batch `sub` holds now, in order.
    pub(crate) fn recv_batches(
        sub: &wec_transport::BatchSubscriber<wec_messages::SensorSample>,
    ) -> Vec<Vec<wec_messages::SensorSample>> {
        let mut batches = Vec::new();
        loop {
            let mut batch = Vec::new();
            if sub.recv_each(|s| batch.push(*s)).unwrap().is_none() {
                return batches;
            }
            batches.push(batch);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_follow_finiteness() {
        assert_eq!(
            validity_flags(0.0, -1e9),
            SENSOR_Z_VALID | SENSOR_F_EM_VALID
        );
        assert_eq!(validity_flags(f64::NAN, 1.0), SENSOR_F_EM_VALID);
        assert_eq!(validity_flags(1.0, f64::NEG_INFINITY), SENSOR_Z_VALID);
        assert_eq!(validity_flags(f64::INFINITY, f64::NAN), 0);
    }
}
