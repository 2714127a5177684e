//! `wec-bridge udp`: one datagram per sample from a data-acquisition box, published as a
//! [`SensorSample`].

use std::fmt;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use wec_messages::SensorSample;
use wec_messages::SeqTracker;
use wec_transport::{
    Shutdown, TopicPublisher, duration_ns, monotonic_ns, sleep_until_monotonic_ns,
};

use crate::datagram::{DatagramError, decode_datagram};
use crate::{BridgeError, publish_measurement};

/// Receive timeout of the socket: the longest the bridge takes to notice shutdown.
pub const READ_TIMEOUT: Duration = Duration::from_millis(100);

/// Receive buffer: larger than a datagram, so an oversized datagram is seen as such (the
/// kernel truncates it to the buffer and returns the buffer's length).
pub const RECV_BUFFER_LEN: usize = 64;

/// How often the counters are logged.
pub const LOG_INTERVAL: Duration = Duration::from_secs(10);

/// The first this many rejected datagrams are logged one by one (with the reason and the
/// sender); later ones are only counted, as in the CSV replay.
pub const LOGGED_REJECTS: u64 = 10;

/// Input silent for this many sample periods (and at least [`READ_TIMEOUT`]) counts as a
/// silence; its start and its end are logged once each.
pub const SILENCE_PERIODS: u32 = 10;

/// Settings of the UDP bridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpConfig {
    /// Only datagrams with this WEC id are published.
    pub wec_id: u32,
    /// Expected sample period of the acquisition box (for the rate and silence reports).
    pub period: Duration,
}

/// The UDP bridge's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UdpCounters {
    /// Datagrams received.
    pub datagrams: u64,
    /// Samples published.
    pub published: u64,
    /// Rejected: shorter than 40 bytes.
    pub truncated: u64,
    /// Rejected: longer than 40 bytes.
    pub oversized: u64,
    /// Rejected: wrong magic.
    pub bad_magic: u64,
    /// Rejected: another WEC's id.
    pub wrong_wec: u64,
    /// Published with `z_m` non-finite (`SENSOR_Z_VALID` cleared).
    pub z_invalid: u64,
    /// Published with `f_em_n` non-finite (`SENSOR_F_EM_VALID` cleared).
    pub f_em_invalid: u64,
    /// Silences (no datagram for [`SILENCE_PERIODS`] periods) after the first sample.
    pub silences: u64,
    /// Receive errors other than the timeout.
    pub socket_errors: u64,
    /// Sequence gaps and backward jumps of the published samples.
    pub seq: SeqTracker,
}

impl UdpCounters {
    /// Datagrams rejected for any reason.
    pub fn rejected(&self) -> u64 {
        self.truncated + self.oversized + self.bad_magic + self.wrong_wec
    }
}

impl fmt::Display for UdpCounters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} datagrams, {} published, {} rejected (truncated {}, oversized {}, bad magic {}, \
             wrong wec {}), invalid values z {} f_em {}, silences {}, socket errors {}; \
             sequence: {}",
            self.datagrams,
            self.published,
            self.rejected(),
            self.truncated,
            self.oversized,
            self.bad_magic,
            self.wrong_wec,
            self.z_invalid,
            self.f_em_invalid,
            self.silences,
            self.socket_errors,
            self.seq
        )
    }
}

/// Binds a blocking UDP socket on `addr` with the [`READ_TIMEOUT`].
pub fn bind(addr: SocketAddr) -> Result<UdpSocket, BridgeError> {
    let socket = UdpSocket::bind(addr).map_err(|source| BridgeError::Bind { addr, source })?;
    socket
        .set_read_timeout(Some(READ_TIMEOUT))
        .map_err(|source| BridgeError::Bind { addr, source })?;
    Ok(socket)
}

/// Receives datagrams on `socket` and publishes each valid one until shutdown.
///
/// A datagram that is truncated, oversized, has a bad magic or another WEC's id is counted by
/// reason and never published. A valid datagram is published as is (seq and sample time from
/// the box, `send_time_ns` = `CLOCK_MONOTONIC` at the send); its validity flags say which values
/// are finite ([`validity_flags`]), so the estimator's input guard rejects and counts the
/// others. Out-of-order and duplicate sequence numbers are published too (the estimator drops
/// them) and counted here. The loop allocates nothing per datagram; it logs the counters every
/// [`LOG_INTERVAL`] and when the input falls silent or resumes.
pub fn run_udp(
    socket: &UdpSocket,
    publisher: &TopicPublisher<SensorSample>,
    config: &UdpConfig,
    shutdown: &Shutdown,
) -> Result<UdpCounters, BridgeError> {
    let mut counters = UdpCounters::default();
    let mut buf = [0u8; RECV_BUFFER_LEN];
    let silence_ns = duration_ns(config.period)
        .saturating_mul(u64::from(SILENCE_PERIODS))
        .max(duration_ns(READ_TIMEOUT));
    let mut first_peer: Option<SocketAddr> = None;
    let mut last_sample_ns: Option<u64> = None;
    let mut silent = false;
    let start_ns = monotonic_ns();
    let mut next_log_ns = start_ns + duration_ns(LOG_INTERVAL);
    let mut published_at_last_log = 0u64;
    let mut last_log_ns = start_ns;

    while !shutdown.requested() {
        match socket.recv_from(&mut buf) {
            Ok((len, peer)) => {
                counters.datagrams += 1;
                if first_peer.is_none() {
                    first_peer = Some(peer);
                    // The rate counts from the first datagram, not from the bridge's start.
                    last_log_ns = monotonic_ns();
                    next_log_ns = last_log_ns + duration_ns(LOG_INTERVAL);
                    tracing::info!(%peer, "first datagram received");
                }
                let decoded = decode_datagram(&buf[..len.min(RECV_BUFFER_LEN)]);
                let rejected_before = counters.rejected();
                match &decoded {
                    Err(DatagramError::Truncated { .. }) => counters.truncated += 1,
                    Err(DatagramError::Oversized { .. }) => counters.oversized += 1,
                    Err(DatagramError::BadMagic { .. }) => counters.bad_magic += 1,
                    Ok(d) if d.wec_id != config.wec_id => counters.wrong_wec += 1,
                    Ok(_) => {}
                }
                if counters.rejected() > rejected_before && rejected_before < LOGGED_REJECTS {
                    let reason = match &decoded {
                        Err(e) => e.to_string(),
                        Ok(d) => {
                            format!("WEC id {} (this bridge serves {})", d.wec_id, config.wec_id)
                        }
                    };
                    tracing::warn!(
                        %peer,
                        len,
                        "datagram rejected: {reason}{}",
                        if rejected_before + 1 == LOGGED_REJECTS {
                            " (further rejected datagrams are counted, not logged)"
                        } else {
                            ""
                        }
                    );
                }
                match decoded {
                    Err(_) => {}
                    Ok(d) if d.wec_id != config.wec_id => {}
                    Ok(d) => {
                        counters.z_invalid += u64::from(!d.z_m.is_finite());
                        counters.f_em_invalid += u64::from(!d.f_em_n.is_finite());
                        publish_measurement(
                            publisher,
                            d.wec_id,
                            d.seq,
                            d.sample_time_ns,
                            d.z_m,
                            d.f_em_n,
                        )?;
                        counters.published += 1;
                        counters.seq.observe(d.seq);
                        let now = monotonic_ns();
                        if silent {
                            silent = false;
                            let silent_s = last_sample_ns.map_or(0.0, |t| (now - t) as f64 * 1e-9);
                            tracing::info!(silent_s, "input resumed");
                        }
                        last_sample_ns = Some(now);
                    }
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) => {}
            Err(e) => {
                counters.socket_errors += 1;
                if counters.socket_errors == 1 {
                    tracing::warn!("UDP receive error (further ones are counted): {e}");
                }
                // Do not spin on a persistent error.
                sleep_until_monotonic_ns(monotonic_ns() + 1_000_000);
            }
        }

        let now = monotonic_ns();
        if let Some(last) = last_sample_ns
            && !silent
            && now.saturating_sub(last) > silence_ns
        {
            silent = true;
            counters.silences += 1;
            tracing::warn!(
                "no valid datagram for {:.3} s ({SILENCE_PERIODS} periods of {:?})",
                (now - last) as f64 * 1e-9,
                config.period
            );
        }
        if now >= next_log_ns {
            let rate_hz = (counters.published - published_at_last_log) as f64
                / ((now - last_log_ns) as f64 * 1e-9);
            tracing::info!(
                rate_hz,
                expected_hz = 1.0 / config.period.as_secs_f64(),
                "{counters}"
            );
            published_at_last_log = counters.published;
            last_log_ns = now;
            next_log_ns = now + duration_ns(LOG_INTERVAL);
        }
    }
    Ok(counters)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::datagram::{Datagram, encode_datagram};
    use crate::test_support::RemovePrefixFiles;
    use wec_messages::{SENSOR_F_EM_VALID, SENSOR_Z_VALID, sensors_service};
    use wec_transport::{TopicSubscriber, open_node};

    /// In-process: datagrams over loopback, good and bad, then shutdown from another thread.
    #[test]
    fn publishes_valid_datagrams_and_counts_the_rest() {
        let prefix = format!("wecudp{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "udp_test").unwrap();
        let service = sensors_service(7);
        let subscriber = TopicSubscriber::<SensorSample>::open(&node, &service).unwrap();
        let publisher = TopicPublisher::<SensorSample>::open(&node, &service).unwrap();
        let socket = bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = socket.local_addr().unwrap();
        let shutdown = Shutdown::new();

        let sender_shutdown = shutdown.clone();
        let sender = std::thread::spawn(move || {
            let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
            let good = |seq: u64, z_m: f64| {
                encode_datagram(&Datagram {
                    wec_id: 7,
                    seq,
                    sample_time_ns: seq * 1000,
                    z_m,
                    f_em_n: 1.5,
                })
            };
            tx.send_to(&good(0, 0.1), addr).unwrap();
            tx.send_to(&good(1, 0.1)[..39], addr).unwrap();
            let mut long = [0u8; 100];
            long[..40].copy_from_slice(&good(1, 0.1));
            tx.send_to(&long, addr).unwrap();
            tx.send_to(&long[..41], addr).unwrap();
            let mut bad = good(1, 0.1);
            bad[0] = 0;
            tx.send_to(&bad, addr).unwrap();
            let mut other = good(1, 0.1);
            other[4] = 8;
            tx.send_to(&other, addr).unwrap();
            tx.send_to(&good(1, f64::NAN), addr).unwrap();
            tx.send_to(&good(3, f64::INFINITY), addr).unwrap();
            std::thread::sleep(Duration::from_millis(300));
            sender_shutdown.request();
        });
        let config = UdpConfig {
            wec_id: 7,
            period: Duration::from_millis(1),
        };
        let counters = run_udp(&socket, &publisher, &config, &shutdown).unwrap();
        sender.join().unwrap();

        assert_eq!(counters.datagrams, 8);
        assert_eq!(counters.published, 3);
        assert_eq!(
            (
                counters.truncated,
                counters.oversized,
                counters.bad_magic,
                counters.wrong_wec
            ),
            (1, 2, 1, 1)
        );
        assert_eq!((counters.z_invalid, counters.f_em_invalid), (2, 0));
        assert_eq!((counters.seq.gaps, counters.seq.lost), (1, 1));
        assert_eq!(
            counters.silences, 1,
            "300 ms without input after the last sample"
        );

        let mut got = Vec::new();
        while let Some(s) = subscriber.try_recv().unwrap() {
            got.push(s);
        }
        assert_eq!(got.iter().map(|s| s.seq).collect::<Vec<_>>(), [0, 1, 3]);
        assert_eq!(got[0].flags, SENSOR_Z_VALID | SENSOR_F_EM_VALID);
        assert_eq!(got[1].flags, SENSOR_F_EM_VALID);
        assert!(got[1].z_m.is_nan());
        assert_eq!(got[2].flags, SENSOR_F_EM_VALID);
        assert_eq!((got[2].wec_id, got[2].sample_time_ns), (7, 3000));
    }
}
