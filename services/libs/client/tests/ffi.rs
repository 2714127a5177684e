//! The C ABI called as C calls it (raw pointers, NUL-terminated strings, result codes): the
//! bad-input paths (NULL pointers, bad prefixes, unknown filters and options, misaligned and
//! small buffers, a WEC that nobody serves) end in an error code and a message, never a crash
//! or a hang; and the good paths (FIFO, latest, status, publisher count, event wake-up, signal
//! interruption) against a Rust publisher of the project's transport.
//!
//! Each test has its own iceoryx2 prefix and removes its files at the end.

use std::ffi::{CStr, CString, c_char};
use std::ptr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use wec_client::WecClientResult::{self, *};
use wec_client::*;
use wec_messages::{Estimate, EstimatorStatus, FilterKind, estimate_service, status_service};
use wec_transport::{TopicPublisher, open_node, remove_prefix_files};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A unique prefix whose files are removed when the test ends (after its handles are closed).
struct Prefix(String);

impl Prefix {
    fn new() -> Self {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        Prefix(format!("wcl{}x{n}_", std::process::id()))
    }
    fn c(&self) -> CString {
        CString::new(self.0.as_str()).unwrap()
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        let _ = wec_transport::cleanup_dead_nodes(&self.0);
        let _ = remove_prefix_files(&self.0);
    }
}

fn last_error() -> String {
    let mut buf = vec![0 as c_char; wec_client_last_error_length() + 1];
    let rc = unsafe { wec_client_last_error_message(buf.as_mut_ptr(), buf.len()) };
    assert_eq!(rc, WEC_CLIENT_OK);
    unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_str()
        .unwrap()
        .to_owned()
}

fn name(rc: WecClientResult) -> &'static str {
    unsafe { CStr::from_ptr(wec_client_result_name(rc as i32)) }
        .to_str()
        .unwrap()
}

#[track_caller]
fn expect(rc: WecClientResult, want: WecClientResult, message_has: &str) {
    let msg = last_error();
    assert_eq!(rc, want, "got {} ({msg}), want {}", name(rc), name(want));
    assert!(
        msg.contains(message_has),
        "{}: message {msg:?} does not mention {message_has:?}",
        name(rc)
    );
}

fn open(prefix: &Prefix) -> *mut WecClient {
    let mut client = ptr::null_mut();
    let rc = unsafe { wec_client_open(prefix.c().as_ptr(), &mut client) };
    assert_eq!(rc, WEC_CLIENT_OK, "{}", last_error());
    assert!(!client.is_null());
    client
}

fn subscribe(client: *mut WecClient, wec: u32, filter: &str, options: u32) -> *mut WecSubscription {
    let mut sub = ptr::null_mut();
    let f = CString::new(filter).unwrap();
    let rc = unsafe { wec_client_subscribe(client, wec, f.as_ptr(), options, &mut sub) };
    assert_eq!(rc, WEC_CLIENT_OK, "{}", last_error());
    assert!(!sub.is_null());
    sub
}

#[test]
fn result_names_and_version() {
    for (code, text) in [
        (WEC_CLIENT_OK, "WEC_CLIENT_OK"),
        (WEC_CLIENT_TIMEOUT, "WEC_CLIENT_TIMEOUT"),
        (WEC_CLIENT_INTERRUPTED, "WEC_CLIENT_INTERRUPTED"),
        (WEC_CLIENT_NOT_FOUND, "WEC_CLIENT_NOT_FOUND"),
        (WEC_CLIENT_NULL_ARGUMENT, "WEC_CLIENT_NULL_ARGUMENT"),
        (WEC_CLIENT_INVALID_ARGUMENT, "WEC_CLIENT_INVALID_ARGUMENT"),
        (WEC_CLIENT_BUFFER_TOO_SMALL, "WEC_CLIENT_BUFFER_TOO_SMALL"),
        (WEC_CLIENT_IPC_ERROR, "WEC_CLIENT_IPC_ERROR"),
        (WEC_CLIENT_INTERNAL_ERROR, "WEC_CLIENT_INTERNAL_ERROR"),
    ] {
        assert_eq!(name(code), text);
    }
    for bad in [-1, 9, i32::MAX, i32::MIN] {
        let s = unsafe { CStr::from_ptr(wec_client_result_name(bad)) };
        assert_eq!(s.to_str().unwrap(), "WEC_CLIENT_UNKNOWN");
    }
    let v = unsafe { CStr::from_ptr(wec_client_version()) }
        .to_str()
        .unwrap();
    assert!(
        v.starts_with(env!("CARGO_PKG_VERSION")) && v.contains("iceoryx2 0.10.0"),
        "{v}"
    );
    let t0 = wec_client_monotonic_ns();
    assert!(wec_client_monotonic_ns() >= t0);
}

#[test]
fn open_rejects_null_and_invalid_prefixes() {
    let mut client = ptr::dangling_mut::<WecClient>(); // must be reset to NULL on failure
    let rc = unsafe { wec_client_open(ptr::null(), &mut client) };
    expect(rc, WEC_CLIENT_NULL_ARGUMENT, "`prefix` is NULL");
    assert!(client.is_null());

    let p = c"wec_";
    let rc = unsafe { wec_client_open(p.as_ptr(), ptr::null_mut()) };
    expect(rc, WEC_CLIENT_NULL_ARGUMENT, "`out` is NULL");

    let long = "x".repeat(300);
    for bad in ["", ".", "..", "bad/prefix", "a*b", "tab\there", "q?", &long] {
        let c = CString::new(bad).unwrap();
        client = ptr::dangling_mut::<WecClient>();
        let rc = unsafe { wec_client_open(c.as_ptr(), &mut client) };
        expect(rc, WEC_CLIENT_INVALID_ARGUMENT, "prefix");
        assert!(client.is_null(), "{bad:?}");
    }
    // not UTF-8
    let bytes = [0xffu8, 0xfe, b'x', 0];
    let rc = unsafe { wec_client_open(bytes.as_ptr().cast(), &mut client) };
    expect(rc, WEC_CLIENT_INVALID_ARGUMENT, "not valid UTF-8");
    // closing NULL is a no-op
    unsafe { wec_client_close(ptr::null_mut()) };
    unsafe { wec_client_unsubscribe(ptr::null_mut()) };
}

#[test]
fn subscribe_rejects_bad_arguments() {
    let prefix = Prefix::new();
    let client = open(&prefix);
    let mut sub = ptr::dangling_mut::<WecSubscription>();
    let ekf = c"ekf";
    let rc = unsafe { wec_client_subscribe(ptr::null_mut(), 0, ekf.as_ptr(), 0, &mut sub) };
    expect(rc, WEC_CLIENT_NULL_ARGUMENT, "`client` is NULL");
    assert!(sub.is_null());
    let rc = unsafe { wec_client_subscribe(client, 0, ptr::null(), 0, &mut sub) };
    expect(rc, WEC_CLIENT_NULL_ARGUMENT, "`filter` is NULL");
    let rc = unsafe { wec_client_subscribe(client, 0, ekf.as_ptr(), 0, ptr::null_mut()) };
    expect(rc, WEC_CLIENT_NULL_ARGUMENT, "`out` is NULL");
    for bad in ["ukf", "", "3", "0", "ekf2"] {
        let c = CString::new(bad).unwrap();
        sub = ptr::dangling_mut::<WecSubscription>();
        let rc = unsafe { wec_client_subscribe(client, 0, c.as_ptr(), 0, &mut sub) };
        expect(
            rc,
            WEC_CLIENT_INVALID_ARGUMENT,
            &format!("unknown filter `{bad}`"),
        );
        assert!(sub.is_null());
    }
    let rc = unsafe { wec_client_subscribe(client, 0, ekf.as_ptr(), 0x80, &mut sub) };
    expect(rc, WEC_CLIENT_INVALID_ARGUMENT, "unknown option bits 0x80");
    for kind in [0, 3, u32::MAX] {
        let rc = unsafe { wec_client_subscribe_kind(client, 0, kind, 0, &mut sub) };
        expect(
            rc,
            WEC_CLIENT_INVALID_ARGUMENT,
            &format!("unknown filter kind {kind}"),
        );
    }
    let rc = unsafe { wec_client_subscribe_kind(ptr::null_mut(), 0, 1, 0, &mut sub) };
    expect(rc, WEC_CLIENT_NULL_ARGUMENT, "`client` is NULL");
    // every spelling of the two filters works
    for good in ["ekf", "EKF", "kf", "Kf", "1", "2"] {
        let s = subscribe(client, 7, good, WEC_CLIENT_WITH_STATUS);
        unsafe { wec_client_unsubscribe(s) };
    }
    let mut s = ptr::null_mut();
    let rc = unsafe { wec_client_subscribe_kind(client, 7, 2, 0, &mut s) };
    assert_eq!(rc, WEC_CLIENT_OK, "{}", last_error());
    unsafe { wec_client_unsubscribe(s) };
    unsafe { wec_client_close(client) };
}

#[test]
fn error_message_buffers() {
    // provoke a known error on this thread
    let rc = unsafe { wec_client_open(ptr::null(), ptr::null_mut()) };
    assert_eq!(rc, WEC_CLIENT_NULL_ARGUMENT);
    let full = last_error();
    assert_eq!(full.len(), wec_client_last_error_length());
    assert!(full.starts_with("wec_client_open: "), "{full}");

    // NULL buffer
    let rc = unsafe { wec_client_last_error_message(ptr::null_mut(), 100) };
    assert_eq!(rc, WEC_CLIENT_NULL_ARGUMENT);
    // zero length: nothing written
    let mut buf = [0x55 as c_char; 16];
    let rc = unsafe { wec_client_last_error_message(buf.as_mut_ptr(), 0) };
    assert_eq!(rc, WEC_CLIENT_BUFFER_TOO_SMALL);
    assert!(buf.iter().all(|&b| b == 0x55));
    // a short buffer: the start of the message, NUL-terminated, nothing past `len`
    let rc = unsafe { wec_client_last_error_message(buf.as_mut_ptr(), 8) };
    assert_eq!(rc, WEC_CLIENT_BUFFER_TOO_SMALL);
    let got = unsafe { CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap();
    assert_eq!(got, &full[..7]);
    assert!(buf[8..].iter().all(|&b| b == 0x55));
    // exactly the length without room for the NUL: too small; one more: fits
    let mut big = vec![0 as c_char; full.len() + 1];
    let rc = unsafe { wec_client_last_error_message(big.as_mut_ptr(), full.len()) };
    assert_eq!(rc, WEC_CLIENT_BUFFER_TOO_SMALL);
    let rc = unsafe { wec_client_last_error_message(big.as_mut_ptr(), full.len() + 1) };
    assert_eq!(rc, WEC_CLIENT_OK);
    // reading the message does not change it
    assert_eq!(last_error(), full);

    // a multi-byte character is never cut in half
    let bad = CString::new("préfixé/x").unwrap();
    let mut client = ptr::null_mut();
    let rc = unsafe { wec_client_open(bad.as_ptr(), &mut client) };
    assert_eq!(rc, WEC_CLIENT_INVALID_ARGUMENT);
    let full = last_error();
    let cut = full.find('é').unwrap() + 1; // inside the 2-byte `é`
    let mut small = vec![0 as c_char; cut + 1];
    let rc = unsafe { wec_client_last_error_message(small.as_mut_ptr(), small.len()) };
    assert_eq!(rc, WEC_CLIENT_BUFFER_TOO_SMALL);
    let got = unsafe { CStr::from_ptr(small.as_ptr()) }
        .to_str()
        .expect("valid UTF-8");
    assert_eq!(got, &full[..cut - 1]);

    // the message is per thread
    std::thread::spawn(|| assert_eq!(wec_client_last_error_length(), 0))
        .join()
        .unwrap();
}

#[test]
fn a_wec_nobody_serves_times_out() {
    let prefix = Prefix::new();
    let client = open(&prefix);
    let sub = subscribe(client, 4242, "ekf", WEC_CLIENT_WITH_STATUS);
    let mut count = u32::MAX;
    assert_eq!(
        unsafe { wec_client_publishers(sub, &mut count) },
        WEC_CLIENT_OK
    );
    assert_eq!(count, 0);

    let start = Instant::now();
    let rc = unsafe { wec_client_wait(sub, 50) };
    expect(
        rc,
        WEC_CLIENT_TIMEOUT,
        "no estimate on `wec/4242/estimate/ekf` within 50 ms",
    );
    assert!(
        start.elapsed() >= Duration::from_millis(50),
        "returned before its timeout"
    );

    let mut e = Estimate {
        seq: 99,
        ..Estimate::default()
    };
    let rc = unsafe { wec_client_take_next(sub, 0, &mut e) };
    expect(rc, WEC_CLIENT_TIMEOUT, "within 0 ms");
    assert_eq!(e.seq, 99, "untouched on timeout");
    let mut taken = 5u64;
    let rc = unsafe { wec_client_take_latest(sub, 20, &mut e, &mut taken) };
    expect(rc, WEC_CLIENT_TIMEOUT, "within 20 ms");
    assert_eq!((e.seq, taken), (99, 0));
    let rc = unsafe { wec_client_take_latest(sub, 0, &mut e, ptr::null_mut()) };
    expect(rc, WEC_CLIENT_TIMEOUT, "within 0 ms");

    let mut st = EstimatorStatus::default();
    let rc = unsafe { wec_client_latest_status(sub, &mut st) };
    expect(
        rc,
        WEC_CLIENT_NOT_FOUND,
        "no heartbeat received on `wec/4242/status/ekf`",
    );

    unsafe { wec_client_unsubscribe(sub) };
    unsafe { wec_client_close(client) };
}

#[test]
fn receiving_calls_reject_null_and_misaligned_arguments() {
    let prefix = Prefix::new();
    let client = open(&prefix);
    let sub = subscribe(client, 1, "kf", 0);
    let mut e = Estimate::default();
    let mut st = EstimatorStatus::default();
    let mut n = 0u32;
    unsafe {
        expect(
            wec_client_wait(ptr::null_mut(), 10),
            WEC_CLIENT_NULL_ARGUMENT,
            "`sub` is NULL",
        );
        expect(
            wec_client_take_next(ptr::null_mut(), 0, &mut e),
            WEC_CLIENT_NULL_ARGUMENT,
            "`sub` is NULL",
        );
        expect(
            wec_client_take_next(sub, 0, ptr::null_mut()),
            WEC_CLIENT_NULL_ARGUMENT,
            "`out` is NULL",
        );
        expect(
            wec_client_take_latest(sub, 0, ptr::null_mut(), ptr::null_mut()),
            WEC_CLIENT_NULL_ARGUMENT,
            "`out` is NULL",
        );
        expect(
            wec_client_take_latest(ptr::null_mut(), 0, &mut e, ptr::null_mut()),
            WEC_CLIENT_NULL_ARGUMENT,
            "`sub` is NULL",
        );
        expect(
            wec_client_latest_status(ptr::null_mut(), &mut st),
            WEC_CLIENT_NULL_ARGUMENT,
            "`sub` is NULL",
        );
        expect(
            wec_client_latest_status(sub, ptr::null_mut()),
            WEC_CLIENT_NULL_ARGUMENT,
            "`out` is NULL",
        );
        expect(
            wec_client_latest_status(sub, &mut st),
            WEC_CLIENT_INVALID_ARGUMENT,
            "without WEC_CLIENT_WITH_STATUS",
        );
        expect(
            wec_client_publishers(ptr::null_mut(), &mut n),
            WEC_CLIENT_NULL_ARGUMENT,
            "`sub` is NULL",
        );
        expect(
            wec_client_publishers(sub, ptr::null_mut()),
            WEC_CLIENT_NULL_ARGUMENT,
            "`count` is NULL",
        );
        // a misaligned output struct
        let mut raw = [0u64; 32];
        let odd = raw.as_mut_ptr().cast::<u8>().add(4).cast::<Estimate>();
        expect(
            wec_client_take_next(sub, 0, odd),
            WEC_CLIENT_INVALID_ARGUMENT,
            "not aligned to 8 bytes",
        );
        let odd_taken = raw.as_mut_ptr().cast::<u8>().add(2).cast::<u64>();
        expect(
            wec_client_take_latest(sub, 0, &mut e, odd_taken),
            WEC_CLIENT_INVALID_ARGUMENT,
            "`taken`",
        );
        wec_client_unsubscribe(sub);
        wec_client_close(client);
    }
}

fn estimate(seq: u64) -> Estimate {
    Estimate {
        seq,
        sample_time_ns: seq * 1_000_000,
        f_ex_n: seq as f64 * 1.5,
        v_mps: -(seq as f64),
        wec_id: 3,
        filter_kind: FilterKind::Ekf.as_u32(),
        ..Estimate::default()
    }
}

#[test]
fn fifo_latest_status_and_publishers_against_a_rust_publisher() {
    let prefix = Prefix::new();
    let client = open(&prefix);
    let sub = subscribe(client, 3, "ekf", WEC_CLIENT_WITH_STATUS);
    // The client first: the publisher opens the services it created (QoS must be compatible).
    let node = open_node(&prefix.0, "test_publisher").unwrap();
    let estimates =
        TopicPublisher::<Estimate>::open(&node, &estimate_service(3, FilterKind::Ekf)).unwrap();
    let status =
        TopicPublisher::<EstimatorStatus>::open(&node, &status_service(3, FilterKind::Ekf))
            .unwrap();
    let mut n = 0;
    assert_eq!(unsafe { wec_client_publishers(sub, &mut n) }, WEC_CLIENT_OK);
    assert_eq!(n, 1);

    for seq in 0..10 {
        estimates.send(&estimate(seq)).unwrap();
    }
    let mut e = Estimate::default();
    unsafe {
        assert_eq!(wec_client_wait(sub, 1000), WEC_CLIENT_OK);
        for seq in 0..4 {
            assert_eq!(wec_client_take_next(sub, 1000, &mut e), WEC_CLIENT_OK);
            assert_eq!(e, estimate(seq), "FIFO");
        }
        let mut taken = 0;
        assert_eq!(
            wec_client_take_latest(sub, 1000, &mut e, &mut taken),
            WEC_CLIENT_OK
        );
        assert_eq!((e, taken), (estimate(9), 6), "latest drains the other 6");
        assert_eq!(wec_client_take_next(sub, 0, &mut e), WEC_CLIENT_TIMEOUT);

        let mut st = EstimatorStatus::default();
        assert_eq!(wec_client_latest_status(sub, &mut st), WEC_CLIENT_NOT_FOUND);
        for uptime in 1..=3 {
            status
                .send(&EstimatorStatus {
                    uptime_ns: uptime,
                    wec_id: 3,
                    ..EstimatorStatus::default()
                })
                .unwrap();
        }
        assert_eq!(wec_client_latest_status(sub, &mut st), WEC_CLIENT_OK);
        assert_eq!(st.uptime_ns, 3, "the newest heartbeat");
        assert_eq!(wec_client_latest_status(sub, &mut st), WEC_CLIENT_OK);
        assert_eq!(st.uptime_ns, 3, "kept until a newer one");

        // the client may close before its subscription: the subscription keeps working
        wec_client_close(client);
        estimates.send(&estimate(10)).unwrap();
        assert_eq!(wec_client_take_next(sub, 1000, &mut e), WEC_CLIENT_OK);
        assert_eq!(e, estimate(10));
        wec_client_unsubscribe(sub);
    }
}

#[test]
fn a_wait_wakes_on_the_event_and_a_signal_interrupts_it() {
    let prefix = Prefix::new();
    let client = open(&prefix);
    let sub = subscribe(client, 5, "kf", 0);
    // A publisher in another thread (its own node: iceoryx2 ports stay on their thread) sends
    // one estimate after a while; the wait (up to 30 s) returns when it arrives.
    let p = prefix.0.clone();
    let (taken, keep) = std::sync::mpsc::channel::<()>();
    let publisher = std::thread::spawn(move || {
        let node = open_node(&p, "test_late_publisher").unwrap();
        let publisher =
            TopicPublisher::<Estimate>::open(&node, &estimate_service(5, FilterKind::Kf)).unwrap();
        std::thread::sleep(Duration::from_millis(200));
        publisher.send(&estimate(42)).unwrap();
        // Keep the publisher until the sample was taken: a subscriber connects at its first
        // receive after the publisher appeared, and a dropped publisher's samples are gone.
        // (Disconnected at once if the test failed first.)
        let _ = keep.recv_timeout(Duration::from_secs(60));
    });
    let mut e = Estimate::default();
    let rc = unsafe { wec_client_take_next(sub, 30_000, &mut e) };
    assert_eq!(rc, WEC_CLIENT_OK, "{}", last_error());
    assert_eq!(e.seq, 42);
    let _ = taken.send(());
    publisher.join().unwrap();

    // SIGUSR2 to this thread during a wait: WEC_CLIENT_INTERRUPTED, not a hang or a crash.
    extern "C" fn on_signal(_: libc::c_int) {}
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as *const () as libc::sighandler_t;
        sa.sa_flags = 0; // no SA_RESTART
        libc::sigemptyset(&mut sa.sa_mask);
        assert_eq!(libc::sigaction(libc::SIGUSR2, &sa, ptr::null_mut()), 0);
    }
    let me = unsafe { libc::pthread_self() } as usize;
    // Signalled again every 200 ms until the wait returns: a signal that comes before this
    // thread has entered the wait (it may be off the CPU that long on a loaded machine) is
    // handled and gone, and the wait would run to its timeout.
    let (returned, until_returned) = std::sync::mpsc::channel::<()>();
    let signaller = std::thread::spawn(move || {
        while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
            until_returned.recv_timeout(Duration::from_millis(200))
        {
            unsafe { libc::pthread_kill(me as libc::pthread_t, libc::SIGUSR2) };
        }
    });
    let rc = unsafe { wec_client_wait(sub, 30_000) };
    let _ = returned.send(());
    signaller.join().unwrap();
    expect(rc, WEC_CLIENT_INTERRUPTED, "a signal interrupted the wait");

    unsafe {
        wec_client_unsubscribe(sub);
        wec_client_close(client);
    }
}

#[test]
fn a_topic_without_notifier_is_followed_on_the_estimates_tick() {
    // A daemon of more than 256 WECs (`daemon.topic_events` auto or off) does not notify each
    // estimate topic, only `wec/tick/estimates`: a one-WEC client must wake on that tick.
    let prefix = Prefix::new();
    let client = open(&prefix);
    let sub = subscribe(client, 7, "ekf", 0);
    let p = prefix.0.clone();
    let (taken, keep) = std::sync::mpsc::channel::<()>();
    let sender = std::thread::spawn(move || {
        let node = open_node(&p, "test-daemon-without-topic-events").unwrap();
        let publisher = TopicPublisher::<Estimate>::open_without_notifier(
            &node,
            &estimate_service(7, FilterKind::Ekf),
        )
        .unwrap();
        let tick =
            wec_transport::TickNotifier::open(&node, wec_messages::ESTIMATES_TICK_SERVICE).unwrap();
        std::thread::sleep(Duration::from_millis(200));
        publisher
            .send(&Estimate {
                seq: 41,
                wec_id: 7,
                filter_kind: FilterKind::Ekf.as_u32(),
                ..Estimate::default()
            })
            .unwrap();
        tick.notify().unwrap();
        // Keep the publisher until the client has taken the sample (see the test above).
        let _ = keep.recv_timeout(Duration::from_secs(60));
    });
    let start = Instant::now();
    let mut e = Estimate::default();
    let rc = unsafe { wec_client_take_next(sub, 10_000, &mut e) };
    assert_eq!(rc, WEC_CLIENT_OK, "{}", last_error());
    assert_eq!((e.seq, e.wec_id), (41, 7));
    // Woken by the tick, not by the end of the 10 s timeout (generous: a loaded machine).
    assert!(
        start.elapsed() < Duration::from_secs(8),
        "{:?}",
        start.elapsed()
    );
    let _ = taken.send(());
    sender.join().unwrap();
    unsafe { wec_client_unsubscribe(sub) };
    unsafe { wec_client_close(client) };
}
