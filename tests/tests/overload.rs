//! Back-pressure and overload (issue: a wave farm, item 3): a controller that stops reading
//! (SIGSTOP for 10 s), a subscriber 100x too slow, a publisher that bursts at 10x the rate, a
//! clock jump in the publisher's sample times. Every other WEC and client keeps all of its
//! estimates, what was dropped is counted (by the client that dropped it: the daemon never
//! blocks on a reader), and everything resumes by itself.
//!
//! Nothing is timed: the tests count estimates and sequence numbers. They also print (not
//! assert) the daemon's processing p99 for the undisturbed WEC from its heartbeats, before,
//! during and after the disturbance (`-- --nocapture` shows it): the "within 2x".

use std::time::{Duration, Instant};

use wec_messages::{
    Estimate, EstimatorStatus, FilterKind, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SENSORS_TICK_SERVICE,
    SensorSample, estimate_service, sensors_service, status_service,
};
use wec_tests::{Deployment, start_estimator, wait_until};
use wec_transport::{
    Shutdown, TickNotifier, TopicPublisher, TopicSubscriber, WaitConfig, Waiter, monotonic_ns,
    open_node, sleep_until_monotonic_ns,
};

const LONG: Duration = Duration::from_secs(120);
const STOP: Duration = Duration::from_secs(10);

/// Distinct sequence numbers seen, and how many were skipped between them.
#[derive(Debug, Default, Clone, Copy)]
struct Seqs {
    count: u64,
    skipped: u64,
    last: Option<u64>,
}

impl Seqs {
    fn add(&mut self, seq: u64) {
        if let Some(last) = self.last {
            assert!(seq > last, "seq {seq} after {last}");
            self.skipped += seq - last - 1;
        }
        self.last = Some(seq);
        self.count += 1;
    }
}

/// The largest heartbeat `proc_p99_ns` of one WEC in each phase of a test, for the report.
#[derive(Debug, Default)]
struct PhaseP99 {
    /// (phase name, heartbeats, largest p99 in ns)
    phases: Vec<(&'static str, u32, u64)>,
}

impl PhaseP99 {
    fn add(&mut self, phase: &'static str, s: &EstimatorStatus) {
        // A heartbeat with no sample in its interval reports no percentile.
        if s.proc_p99_ns == 0 || s.proc_p99_ns == u64::MAX {
            return;
        }
        match self.phases.iter_mut().find(|(p, ..)| *p == phase) {
            Some((_, n, max)) => {
                *n += 1;
                *max = (*max).max(s.proc_p99_ns);
            }
            None => self.phases.push((phase, 1, s.proc_p99_ns)),
        }
    }

    fn report(&self, what: &str) {
        let parts: Vec<String> = self
            .phases
            .iter()
            .map(|(p, n, max)| format!("{p}: {:.0} us ({n} heartbeats)", *max as f64 / 1e3))
            .collect();
        eprintln!(
            "{what}, largest heartbeat processing p99 -- {}",
            parts.join("; ")
        );
    }
}

/// `key=value` from the controller's summary line.
fn summary_value(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().rev().find(|l| l.contains("summary"))?;
    let at = line.find(&format!("{key} "))? + key.len() + 1;
    line[at..]
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

#[test]
fn a_stopped_controller_and_a_slow_subscriber_lose_only_their_own_estimates_and_resume() {
    const SECONDS: u64 = 20;
    let mut d = Deployment::new("overload");
    start_estimator(&mut d, &["--wec-ids", "..3"]);
    let node = open_node(&d.prefix, "test-overload").unwrap();
    let fast =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(1, FilterKind::Ekf)).unwrap();
    let slow =
        TopicSubscriber::<Estimate>::open(&node, &estimate_service(2, FilterKind::Ekf)).unwrap();
    let status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(0, FilterKind::Ekf))
            .unwrap();
    let other_status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(1, FilterKind::Ekf))
            .unwrap();
    let mut other_p99 = PhaseP99::default();
    let controller = d.start("controller", "wec-controller", &["--wec", "0"]);
    assert!(
        d.wait_for_log("controller", "controller started", LONG),
        "{}",
        d.log("controller")
    );
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s1",
            "--wec-count",
            "3",
            "--duration",
            &SECONDS.to_string(),
            "--no-truth",
        ],
    );
    let start = Instant::now();
    let (mut fast_seqs, mut slow_seqs) = (Seqs::default(), Seqs::default());
    let mut last_status = None;
    let mut stopped_at = None;
    let mut resumed = false;
    let mut next_slow = Instant::now();
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let mut plant_done_at = None;
    while start.elapsed() < LONG {
        waiter.wait(&[&fast], &shutdown).unwrap();
        while let Some(e) = fast.try_recv().unwrap() {
            fast_seqs.add(e.seq);
        }
        // 100x too slow: one estimate every 100 ms
        if Instant::now() >= next_slow {
            if let Some(e) = slow.try_recv().unwrap() {
                slow_seqs.add(e.seq);
            }
            next_slow += Duration::from_millis(100);
        }
        while let Some(s) = status.try_recv().unwrap() {
            last_status = Some(s);
        }
        let phase = match (stopped_at.is_some(), resumed) {
            (false, _) => "before",
            (true, false) => "WEC 0's controller stopped",
            (true, true) => "after",
        };
        while let Some(s) = other_status.try_recv().unwrap() {
            other_p99.add(phase, &s);
        }
        let t = start.elapsed();
        if stopped_at.is_none() && t > Duration::from_secs(3) {
            // SAFETY: a signal to our own child.
            unsafe { libc::kill(controller as i32, libc::SIGSTOP) };
            stopped_at = Some(Instant::now());
        }
        if !resumed && stopped_at.is_some_and(|s| s.elapsed() >= Duration::from_secs(10)) {
            // SAFETY: as above.
            unsafe { libc::kill(controller as i32, libc::SIGCONT) };
            resumed = true;
        }
        if plant_done_at.is_none() && !d.running("plant") {
            plant_done_at = Some(Instant::now());
        }
        if resumed && plant_done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(500)) {
            break;
        }
    }
    other_p99
        .report("WEC 1 (its client fast) while WEC 0's controller is stopped and WEC 2's is slow");
    assert!(resumed, "the run ended before the controller was resumed");
    d.expect_success("plant", STOP);
    // the controller takes what is queued, then stops on SIGTERM and prints its summary
    std::thread::sleep(Duration::from_millis(500));
    d.stop("controller", STOP);
    d.stop("estimator", STOP);
    let n = SECONDS * 1000;
    // the other WEC's client lost nothing while WEC 0's controller was stopped
    assert_eq!(
        (fast_seqs.count, fast_seqs.skipped),
        (n, 0),
        "WEC 1's client"
    );
    // the slow subscriber's queue overflowed: it skipped most, counted by its sequence numbers,
    // and kept receiving to the end
    assert!(slow_seqs.count >= 50, "{slow_seqs:?}");
    assert!(slow_seqs.skipped > n / 2, "{slow_seqs:?}");
    // the daemon served WEC 0 throughout: every sample received and published
    let s = last_status.expect("WEC 0's heartbeats");
    assert_eq!((s.received, s.published), (n, n), "{s:?}");
    // the stopped controller counted what its full queue dropped, and resumed
    let out = d.stdout("controller");
    let lost = summary_value(&out, "lost").unwrap_or_else(|| panic!("no summary\n{out}"));
    let estimates = summary_value(&out, "summary:").unwrap_or(0);
    assert!(lost >= 3_000, "lost {lost} while stopped for 10 s\n{out}");
    assert!(estimates + lost >= n - 1_000, "{estimates} + {lost}\n{out}");
}

/// One sensor sample of WEC `id`.
fn sample(id: u32, seq: u64, sample_time_ns: u64) -> SensorSample {
    let t = sample_time_ns as f64 * 1e-9;
    SensorSample {
        seq,
        sample_time_ns,
        z_m: 0.3 * (0.8 * t).sin(),
        f_em_n: -2_000.0 * (0.8 * t).cos(),
        wec_id: id,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        ..SensorSample::default()
    }
}

#[test]
fn a_burst_at_ten_times_the_rate_and_a_clock_jump_are_served_and_counted() {
    // WEC 0: 1 s at 1 kHz, 2 s at 10 kHz (the burst), then its sample times jump by an hour
    // and 1 s more at 1 kHz; WEC 1: 1 kHz throughout.
    let mut d = Deployment::new("burst");
    start_estimator(&mut d, &["--wec-ids", "..2"]);
    let node = open_node(&d.prefix, "test-burst").unwrap();
    let subs: Vec<_> = (0..2)
        .map(|id| {
            TopicSubscriber::<Estimate>::open(&node, &estimate_service(id, FilterKind::Ekf))
                .unwrap()
        })
        .collect();
    let status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(0, FilterKind::Ekf))
            .unwrap();
    let other_status =
        TopicSubscriber::<EstimatorStatus>::open(&node, &status_service(1, FilterKind::Ekf))
            .unwrap();
    let mut other_p99 = PhaseP99::default();
    let prefix = d.prefix.clone();
    let publisher = std::thread::spawn(move || {
        let node = open_node(&prefix, "test-burst-pub").unwrap();
        let pubs: Vec<_> = (0..2)
            .map(|id| TopicPublisher::<SensorSample>::open(&node, &sensors_service(id)).unwrap())
            .collect();
        let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
        let send = |p: &TopicPublisher<SensorSample>, s: SensorSample| {
            p.send_with(|slot| {
                *slot = s;
                slot.send_time_ns = monotonic_ns();
            })
            .unwrap();
        };
        let (mut seq0, mut seq1) = (0u64, 0u64);
        let start = monotonic_ns();
        const HOUR_NS: u64 = 3_600_000_000_000;
        for ms in 0..4_000u64 {
            sleep_until_monotonic_ns(start + ms * 1_000_000);
            let per_ms = if (1_000..3_000).contains(&ms) { 10 } else { 1 };
            for _ in 0..per_ms {
                let jump = if ms >= 3_000 { HOUR_NS } else { 0 };
                send(&pubs[0], sample(0, seq0, seq0 * 1_000_000 + jump));
                seq0 += 1;
            }
            send(&pubs[1], sample(1, seq1, seq1 * 1_000_000));
            seq1 += 1;
            tick.notify().unwrap();
        }
        std::thread::sleep(Duration::from_millis(500));
        (seq0, seq1)
    });
    let mut seqs = [Seqs::default(), Seqs::default()];
    let mut nonfinite = 0;
    let mut last_status = None;
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let expected = (1_000 + 20_000 + 1_000, 4_000);
    let start = Instant::now();
    let complete = wait_until(LONG, || {
        waiter.wait(&subs, &shutdown).unwrap();
        for (w, sub) in subs.iter().enumerate() {
            while let Some(e) = sub.try_recv().unwrap() {
                seqs[w].add(e.seq);
                nonfinite += usize::from(!(e.f_ex_n.is_finite() && e.v_mps.is_finite()));
            }
        }
        while let Some(s) = status.try_recv().unwrap() {
            last_status = Some(s);
        }
        // The publisher's phases by the clock (a heartbeat covers the second before it).
        let phase = match start.elapsed().as_millis() {
            0..1_000 => "before",
            1_000..3_300 => "WEC 0's burst",
            _ => "after",
        };
        while let Some(s) = other_status.try_recv().unwrap() {
            other_p99.add(phase, &s);
        }
        seqs[0].count >= expected.0 && seqs[1].count >= expected.1
    });
    other_p99.report("WEC 1 while WEC 0 bursts at 10x and its clock jumps");
    let sent = publisher.join().unwrap();
    // the heartbeat after the last sample
    wait_until(Duration::from_secs(5), || {
        while let Some(s) = status.try_recv().unwrap() {
            last_status = Some(s);
        }
        last_status.is_some_and(|s| s.received >= sent.0)
    });
    d.stop("estimator", STOP);
    assert_eq!(sent, expected);
    assert!(complete, "{seqs:?}");
    assert_eq!(
        (seqs[0].count, seqs[0].skipped),
        (expected.0, 0),
        "WEC 0: every sample of the burst and after the jump has its estimate"
    );
    assert_eq!(
        (seqs[1].count, seqs[1].skipped),
        (expected.1, 0),
        "WEC 1 is unaffected by WEC 0's burst"
    );
    assert_eq!(nonfinite, 0);
    let s = last_status.expect("WEC 0's heartbeat");
    assert_eq!(s.received, expected.0, "{s:?}");
    assert_eq!(
        s.received,
        s.used + s.rejected + s.dropped,
        "the daemon's counters add up: {s:?}"
    );
}
