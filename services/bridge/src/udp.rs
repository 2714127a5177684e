//! `wec-bridge udp`: one datagram per sample from a data-acquisition box, published as a
//! [`SensorSample`]: for one WEC ([`run_udp`]), or for many ([`run_udp_wecs`]: the datagrams
//! queued at each wake-up drained into one farm batch, or onto each WEC's topic, and one tick).

use std::fmt;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

use wec_messages::SensorSample;
use wec_messages::SeqTracker;
use wec_transport::{
    Shutdown, TickNotifier, TopicPublisher, duration_ns, monotonic_ns, sleep_until_monotonic_ns,
};

use crate::datagram::{Datagram, DatagramError, decode_datagram};
pub use crate::wecs::WecsOutput;
use crate::wecs::{ManyWecs, WecSet};
use crate::{BridgeError, publish_measurement, validity_flags};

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
    /// Sequence gaps and backward jumps of the published samples (summed over the WECs: each
    /// WEC's numbers are tracked on their own).
    pub seq: SeqTracker,
    /// WECs served (1 with `--wec`).
    pub wecs: u64,
    /// WECs of which at least one sample was published.
    pub wecs_heard: u64,
    /// Farm batches sent (0 unless `--farm`).
    pub batches: u64,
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
        )?;
        if self.wecs > 1 {
            write!(f, "; {} of {} WECs heard", self.wecs_heard, self.wecs)?;
        }
        if self.batches > 0 {
            write!(f, "; {} farm batches", self.batches)?;
        }
        Ok(())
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

/// The socket's receive buffer now, bytes (`SO_RCVBUF`: what the kernel reserves, its own
/// bookkeeping included, so a 40-byte datagram takes several hundred bytes of it).
pub fn recv_buffer(socket: &UdpSocket) -> std::io::Result<usize> {
    let mut value: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: the fd is the socket's and open for the borrow; value and len are valid for
    // writes of the sizes passed.
    let rc = unsafe {
        libc::getsockopt(
            socket.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&raw mut value).cast(),
            &mut len,
        )
    };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(usize::try_from(value).unwrap_or(0))
}

/// Asks for a receive buffer of `bytes` (`SO_RCVBUF`) and returns what the socket got: Linux
/// caps the request at `net.core.rmem_max` and doubles it for its bookkeeping.
pub fn set_recv_buffer(socket: &UdpSocket, bytes: u32) -> std::io::Result<usize> {
    let value = libc::c_int::try_from(bytes).unwrap_or(libc::c_int::MAX);
    // SAFETY: the fd is the socket's and open for the borrow; value is a c_int of the size
    // passed.
    let rc = unsafe {
        libc::setsockopt(
            socket.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&raw const value).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    recv_buffer(socket)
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
    let mut sink = OneWec {
        wec_id: config.wec_id,
        publisher,
    };
    serve(socket, &mut sink, config.period, shutdown)
}

/// Receives datagrams of every WEC of `wecs` on `socket` until shutdown, and after each
/// wake-up drains the datagrams already queued (non-blocking) before it publishes.
///
/// The datagrams are classified and counted as [`run_udp`] does (`wrong_wec`: an id not in
/// `wecs`), the sequence numbers tracked per WEC. With [`WecsOutput::Farm`] the valid samples
/// of one wake-up go out as one batch, in arrival order, each with its [`validity_flags`] and
/// the batch's `send_time_ns` (`CLOCK_MONOTONIC` right before the send), then `tick` is notified
/// once. A batch that reaches the publisher's `max_len` is sent (and the tick notified) at once
/// and the next datagrams start another: nothing is dropped. With [`WecsOutput::Topics`] each
/// sample goes to its WEC's topic as it arrives (notifying that topic) and `tick` is notified
/// once after the drain. Nothing is allocated per datagram.
pub fn run_udp_wecs(
    socket: &UdpSocket,
    wecs: &WecSet,
    output: WecsOutput<'_>,
    tick: &TickNotifier,
    period: Duration,
    shutdown: &Shutdown,
) -> Result<UdpCounters, BridgeError> {
    let mut sink = ManyWecs::new(wecs, output, tick)?;
    let mut counters = serve(socket, &mut sink, period, shutdown)?;
    counters.batches = sink.batches();
    Ok(counters)
}

/// The longest a drain goes on when no batch fills (a flood of rejected datagrams): after
/// this many datagrams of one wake-up the bridge publishes what it has and looks at its
/// shutdown flag and its counters' log again.
pub const DRAIN_MAX_DATAGRAMS: u64 = 4096;

/// What the receive loop ([`serve`]) hands the valid samples to.
trait Sink {
    /// After each received datagram, drain the queued ones, then [`flush`](Self::flush).
    const DRAINS: bool;
    /// How many WECs (the length of the per-WEC sequence trackers).
    fn wecs(&self) -> usize;
    /// The index of WEC `wec_id` among those served; `None`: a `wrong_wec` datagram.
    fn index_of(&self, wec_id: u32) -> Option<usize>;
    /// What the bridge serves, for the log of a `wrong_wec` datagram.
    fn describe(&self) -> String;
    /// Publishes (or queues) the valid sample `d`; `Ok(true)`: a batch was sent full, so the
    /// drain ends here.
    fn push(&mut self, index: usize, d: &Datagram, flags: u32) -> Result<bool, BridgeError>;
    /// The end of a wake-up: sends what is queued and notifies the tick.
    fn flush(&mut self) -> Result<(), BridgeError>;
}

/// `--wec ID`: each sample on its topic at once, the tick with it (the publisher's
/// [`with_tick`](TopicPublisher::with_tick)).
struct OneWec<'a> {
    wec_id: u32,
    publisher: &'a TopicPublisher<SensorSample>,
}

impl Sink for OneWec<'_> {
    const DRAINS: bool = false;
    fn wecs(&self) -> usize {
        1
    }
    #[inline]
    fn index_of(&self, wec_id: u32) -> Option<usize> {
        (wec_id == self.wec_id).then_some(0)
    }
    fn describe(&self) -> String {
        self.wec_id.to_string()
    }
    #[inline]
    fn push(&mut self, _index: usize, d: &Datagram, _flags: u32) -> Result<bool, BridgeError> {
        publish_measurement(
            self.publisher,
            d.wec_id,
            d.seq,
            d.sample_time_ns,
            d.z_m,
            d.f_em_n,
        )?;
        Ok(false)
    }
    fn flush(&mut self) -> Result<(), BridgeError> {
        Ok(())
    }
}

impl Sink for ManyWecs<'_> {
    const DRAINS: bool = true;
    fn wecs(&self) -> usize {
        self.wecs().len()
    }
    #[inline]
    fn index_of(&self, wec_id: u32) -> Option<usize> {
        self.wecs().index_of(wec_id)
    }
    fn describe(&self) -> String {
        self.wecs().to_string()
    }
    #[inline]
    fn push(&mut self, index: usize, d: &Datagram, flags: u32) -> Result<bool, BridgeError> {
        self.publish(index, d, flags)
    }
    fn flush(&mut self) -> Result<(), BridgeError> {
        self.end_round()
    }
}

/// The receive loop's state besides the sink.
struct Receiver {
    counters: UdpCounters,
    /// One tracker per WEC served, in the sink's order.
    seqs: Vec<SeqTracker>,
    first_peer: Option<SocketAddr>,
    last_sample_ns: Option<u64>,
    silent: bool,
    next_log_ns: u64,
    last_log_ns: u64,
}

impl Receiver {
    /// Classifies, counts and (if valid) publishes one datagram; `Ok(true)` if the sink sent a
    /// full batch.
    #[inline]
    fn datagram(
        &mut self,
        bytes: &[u8],
        peer: SocketAddr,
        sink: &mut impl Sink,
    ) -> Result<bool, BridgeError> {
        let counters = &mut self.counters;
        counters.datagrams += 1;
        if self.first_peer.is_none() {
            self.first_peer = Some(peer);
            // The rate counts from the first datagram, not from the bridge's start.
            self.last_log_ns = monotonic_ns();
            self.next_log_ns = self.last_log_ns + duration_ns(LOG_INTERVAL);
            tracing::info!(%peer, "first datagram received");
        }
        let len = bytes.len();
        let decoded = decode_datagram(bytes);
        let rejected_before = counters.rejected();
        let index = match &decoded {
            Err(DatagramError::Truncated { .. }) => {
                counters.truncated += 1;
                None
            }
            Err(DatagramError::Oversized { .. }) => {
                counters.oversized += 1;
                None
            }
            Err(DatagramError::BadMagic { .. }) => {
                counters.bad_magic += 1;
                None
            }
            Ok(d) => {
                let index = sink.index_of(d.wec_id);
                counters.wrong_wec += u64::from(index.is_none());
                index
            }
        };
        if counters.rejected() > rejected_before && rejected_before < LOGGED_REJECTS {
            let reason = match &decoded {
                Err(e) => e.to_string(),
                Ok(d) => format!(
                    "WEC id {} (this bridge serves {})",
                    d.wec_id,
                    sink.describe()
                ),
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
        let (Ok(d), Some(index)) = (decoded, index) else {
            return Ok(false);
        };
        counters.z_invalid += u64::from(!d.z_m.is_finite());
        counters.f_em_invalid += u64::from(!d.f_em_n.is_finite());
        let full = sink.push(index, &d, validity_flags(d.z_m, d.f_em_n))?;
        counters.published += 1;
        if let Some(seq) = self.seqs.get_mut(index) {
            seq.observe(d.seq);
        }
        let now = monotonic_ns();
        if self.silent {
            self.silent = false;
            let silent_s = self
                .last_sample_ns
                .map_or(0.0, |t| now.saturating_sub(t) as f64 * 1e-9);
            tracing::info!(silent_s, "input resumed");
        }
        self.last_sample_ns = Some(now);
        Ok(full)
    }

    /// A receive error: counted, the first logged; a short sleep so a persistent error does
    /// not spin.
    fn socket_error(&mut self, e: &std::io::Error) {
        self.counters.socket_errors += 1;
        if self.counters.socket_errors == 1 {
            tracing::warn!("UDP receive error (further ones are counted): {e}");
        }
        sleep_until_monotonic_ns(monotonic_ns() + 1_000_000);
    }

    /// The counters with the sequence accounting summed over the WECs.
    fn counters(&self) -> UdpCounters {
        let mut c = self.counters;
        c.wecs = self.seqs.len() as u64;
        c.wecs_heard = self.seqs.iter().filter(|s| s.observed > 0).count() as u64;
        c.seq = match self.seqs.as_slice() {
            [one] => *one,
            all => {
                let mut sum = SeqTracker::new();
                for s in all {
                    sum.observed += s.observed;
                    sum.gaps += s.gaps;
                    sum.lost += s.lost;
                    sum.late += s.late;
                    sum.duplicates += s.duplicates;
                    sum.restarts += s.restarts;
                }
                sum
            }
        };
        c
    }
}

fn is_quiet(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
    )
}

/// The receive loop of both modes: blocking receive with [`READ_TIMEOUT`], then (a sink that
/// drains) the queued datagrams without blocking and a flush; silence and counter logs.
fn serve<S: Sink>(
    socket: &UdpSocket,
    sink: &mut S,
    period: Duration,
    shutdown: &Shutdown,
) -> Result<UdpCounters, BridgeError> {
    let mut buf = [0u8; RECV_BUFFER_LEN];
    let silence_ns = duration_ns(period)
        .saturating_mul(u64::from(SILENCE_PERIODS))
        .max(duration_ns(READ_TIMEOUT));
    let start_ns = monotonic_ns();
    let mut rx = Receiver {
        counters: UdpCounters::default(),
        seqs: vec![SeqTracker::new(); sink.wecs()],
        first_peer: None,
        last_sample_ns: None,
        silent: false,
        next_log_ns: start_ns + duration_ns(LOG_INTERVAL),
        last_log_ns: start_ns,
    };
    let mut published_at_last_log = 0u64;

    while !shutdown.requested() {
        match socket.recv_from(&mut buf) {
            Ok((len, peer)) => {
                let full = rx.datagram(&buf[..len.min(RECV_BUFFER_LEN)], peer, sink)?;
                if S::DRAINS {
                    if !full {
                        drain(socket, &mut buf, &mut rx, sink)?;
                    }
                    sink.flush()?;
                }
            }
            Err(e) if is_quiet(&e) => {}
            Err(e) => rx.socket_error(&e),
        }

        let now = monotonic_ns();
        if let Some(last) = rx.last_sample_ns
            && !rx.silent
            && now.saturating_sub(last) > silence_ns
        {
            rx.silent = true;
            rx.counters.silences += 1;
            tracing::warn!(
                "no valid datagram for {:.3} s ({SILENCE_PERIODS} periods of {period:?})",
                (now - last) as f64 * 1e-9,
            );
        }
        if now >= rx.next_log_ns {
            let counters = rx.counters();
            let rate_hz = (counters.published - published_at_last_log) as f64
                / (now.saturating_sub(rx.last_log_ns).max(1) as f64 * 1e-9);
            tracing::info!(
                rate_hz,
                expected_hz = sink.wecs() as f64 / period.as_secs_f64(),
                "{counters}"
            );
            published_at_last_log = counters.published;
            rx.last_log_ns = now;
            rx.next_log_ns = now + duration_ns(LOG_INTERVAL);
        }
    }
    Ok(rx.counters())
}

/// Receives the datagrams already queued on `socket` without blocking, until none is left, a
/// batch was sent full, or [`DRAIN_MAX_DATAGRAMS`] were read.
fn drain(
    socket: &UdpSocket,
    buf: &mut [u8; RECV_BUFFER_LEN],
    rx: &mut Receiver,
    sink: &mut impl Sink,
) -> Result<(), BridgeError> {
    socket
        .set_nonblocking(true)
        .map_err(BridgeError::NonBlocking)?;
    let mut result = Ok(());
    for _ in 0..DRAIN_MAX_DATAGRAMS {
        match socket.recv_from(buf) {
            Ok((len, peer)) => match rx.datagram(&buf[..len.min(RECV_BUFFER_LEN)], peer, sink) {
                Ok(false) => {}
                Ok(true) => break,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            },
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(e) => {
                rx.socket_error(&e);
                break;
            }
        }
    }
    // Back to the blocking receive with its timeout; if that fails the loop would spin.
    socket
        .set_nonblocking(false)
        .map_err(BridgeError::NonBlocking)?;
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::datagram::{Datagram, encode_datagram};
    use crate::test_support::{RemovePrefixFiles, recv_batches};
    use wec_messages::{
        FARM_SENSORS_SERVICE, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SENSORS_TICK_SERVICE,
        sensors_service,
    };
    use wec_transport::{
        BatchPublisher, BatchSubscriber, TickGroup, TopicSubscriber, Waitable, open_node,
    };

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

    fn datagram(wec_id: u32, seq: u64, z_m: f64) -> [u8; 40] {
        encode_datagram(&Datagram {
            wec_id,
            seq,
            sample_time_ns: seq * 1000,
            z_m,
            f_em_n: 1.5,
        })
    }

    /// Requests `shutdown` after `ms`, from another thread (the bridge runs on this one).
    fn stop_after(shutdown: &Shutdown, ms: u64) -> std::thread::JoinHandle<()> {
        let shutdown = shutdown.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(ms));
            shutdown.request();
        })
    }

    /// In-process: the datagrams queued when the bridge wakes up go out as one farm batch in
    /// arrival order; a batch that reaches the publisher's size goes out at once and the rest
    /// starts the next; sequence numbers are checked per WEC; rejects are counted as with one
    /// WEC.
    #[test]
    fn a_wake_up_drains_the_socket_into_one_farm_batch() {
        let prefix = format!("wecudpfarm{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "udp_farm_test").unwrap();
        let sub = BatchSubscriber::<SensorSample>::open(
            &node,
            FARM_SENSORS_SERVICE,
            SENSORS_TICK_SERVICE,
        )
        .unwrap();
        let wecs = WecSet::parse("0,3,7").unwrap();
        let publisher =
            BatchPublisher::<SensorSample>::open(&node, FARM_SENSORS_SERVICE, wecs.len()).unwrap();
        let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
        let socket = bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = socket.local_addr().unwrap();

        // Everything is queued on the socket before the bridge's first receive.
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut bad_magic = datagram(3, 1, 0.1);
        bad_magic[0] = 0;
        let queued: [&[u8]; 10] = [
            &datagram(0, 0, 0.1),
            &datagram(0, 9, 0.1)[..39],
            &datagram(3, 0, 0.1),
            &datagram(99, 0, 0.1), // not served
            &datagram(7, 0, 0.1),  // the batch is full: sent
            &datagram(0, 1, 0.1),
            &datagram(3, 2, 0.1), // WEC 3 lost its seq 1
            &bad_magic,
            &datagram(7, 1, f64::NAN), // full again
            &datagram(0, 2, 0.1),      // the rest, sent when the socket is empty
        ];
        for d in queued {
            tx.send_to(d, addr).unwrap();
        }
        let shutdown = Shutdown::new();
        let stopper = stop_after(&shutdown, 300);
        let counters = run_udp_wecs(
            &socket,
            &wecs,
            WecsOutput::Farm(&publisher),
            &tick,
            Duration::from_millis(1),
            &shutdown,
        )
        .unwrap();
        stopper.join().unwrap();

        assert!(
            sub.drain_events().unwrap() >= 1,
            "the sensors tick was notified"
        );
        let batches = recv_batches(&sub);
        let ids: Vec<Vec<(u32, u64)>> = batches
            .iter()
            .map(|b| b.iter().map(|s| (s.wec_id, s.seq)).collect())
            .collect();
        assert_eq!(
            ids,
            [
                vec![(0, 0), (3, 0), (7, 0)],
                vec![(0, 1), (3, 2), (7, 1)],
                vec![(0, 2)]
            ],
            "one batch per wake-up, none longer than the WEC count"
        );
        let both = SENSOR_Z_VALID | SENSOR_F_EM_VALID;
        let flags: Vec<u32> = batches.iter().flatten().map(|s| s.flags).collect();
        assert_eq!(
            flags,
            [both, both, both, both, both, SENSOR_F_EM_VALID, both]
        );
        assert!(
            batches[1][2].z_m.is_nan(),
            "values are published as received"
        );
        assert_eq!(batches[1][1].sample_time_ns, 2000);
        for b in &batches {
            assert!(b[0].send_time_ns > 0);
            assert!(b.iter().all(|s| s.send_time_ns == b[0].send_time_ns));
        }
        assert!(batches[0][0].send_time_ns <= batches[2][0].send_time_ns);

        assert_eq!((counters.datagrams, counters.published), (10, 7));
        assert_eq!(
            (
                counters.truncated,
                counters.oversized,
                counters.bad_magic,
                counters.wrong_wec
            ),
            (1, 0, 1, 1)
        );
        assert_eq!((counters.z_invalid, counters.f_em_invalid), (1, 0));
        // Per WEC: 0,1,2 / 0,2 / 0,1. One stream of all would be full of duplicates.
        assert_eq!(
            (
                counters.seq.gaps,
                counters.seq.lost,
                counters.seq.duplicates,
                counters.seq.late
            ),
            (1, 1, 0, 0)
        );
        assert_eq!(
            (counters.wecs, counters.wecs_heard, counters.batches),
            (3, 3, 3)
        );
        let text = counters.to_string();
        assert!(text.contains("3 of 3 WECs heard; 3 farm batches"), "{text}");
    }

    #[test]
    fn the_receive_buffer_can_be_raised() {
        let socket = bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let before = recv_buffer(&socket).unwrap();
        assert!(before > 0);
        // Linux doubles the request (bookkeeping); 64 kB is below every rmem_max we know.
        let got = set_recv_buffer(&socket, 64 * 1024).unwrap();
        assert!(got >= 64 * 1024, "{got}");
        assert_eq!(recv_buffer(&socket).unwrap(), got);
    }

    /// In-process: `--wec-ids` without `--farm`: each sample on its WEC's own topic, the tick
    /// after the drain.
    #[test]
    fn many_wecs_without_farm_publish_each_on_its_topic() {
        let prefix = format!("wecudptopics{}_", std::process::id());
        let _cleanup = RemovePrefixFiles(prefix.clone());
        let node = open_node(&prefix, "udp_topics_test").unwrap();
        let wecs = WecSet::parse("5..7").unwrap();
        let names: Vec<String> = wecs.ids().iter().map(|&id| sensors_service(id)).collect();
        // The daemon's way of reading many WECs: their topics, woken by the tick.
        let ticks = TickGroup::<SensorSample>::open(&node, SENSORS_TICK_SERVICE, &names).unwrap();
        let publishers: Vec<_> = wecs
            .ids()
            .iter()
            .map(|&id| TopicPublisher::<SensorSample>::open(&node, &sensors_service(id)).unwrap())
            .collect();
        let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
        let socket = bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = socket.local_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        for d in [
            datagram(6, 10, 0.1),
            datagram(5, 20, 0.1),
            datagram(7, 0, 0.1), // not served
            datagram(6, 11, 0.1),
        ] {
            tx.send_to(&d, addr).unwrap();
        }
        let shutdown = Shutdown::new();
        let stopper = stop_after(&shutdown, 300);
        let counters = run_udp_wecs(
            &socket,
            &wecs,
            WecsOutput::Topics(&publishers),
            &tick,
            Duration::from_millis(1),
            &shutdown,
        )
        .unwrap();
        stopper.join().unwrap();

        assert!(
            ticks.drain_events().unwrap() >= 1,
            "the sensors tick was notified"
        );
        let seqs: Vec<Vec<u64>> = ticks
            .subscribers()
            .iter()
            .map(|sub| {
                let mut seqs = Vec::new();
                while let Some(s) = sub.try_recv().unwrap() {
                    assert_eq!(sensors_service(s.wec_id), sub.service_name());
                    seqs.push(s.seq);
                }
                seqs
            })
            .collect();
        assert_eq!(seqs, [vec![20], vec![10, 11]]);
        assert_eq!(
            (counters.published, counters.wrong_wec, counters.batches),
            (3, 1, 0)
        );
        assert_eq!((counters.wecs, counters.wecs_heard), (2, 2));
        assert_eq!(counters.seq.lost, 0);
    }
}
