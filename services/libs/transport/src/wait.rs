//! Waiting for input: event-driven, busy-polling or predictive; see [`Waiter`].

use core::fmt;
use core::time::Duration;

use iceoryx2::prelude::{
    CallbackProgression, SignalHandlingMode, WaitSet, WaitSetAttachmentId, WaitSetBuilder,
    WaitSetGuard, ipc,
};
use iceoryx2::waitset::WaitSetRunResult;

use crate::clock::set_timer_slack_ns;
use crate::clock::{duration_ns, monotonic_ns, sleep_until_monotonic_ns};
use crate::error::{Result, TransportError};
use crate::shutdown::Shutdown;
use crate::topic::Waitable;

/// How a process waits for its input: defined with the configuration (`daemon.wait` in
/// `config/estimator.toml`, `--wait` on the command lines); its wire values in
/// `EstimatorStatus::wait_mode` are `wec_messages::WAIT_MODE_*`.
pub use wec_messages::WaitMode;

/// Upper bound of one [`Waiter::wait`] call unless configured otherwise.
pub const DEFAULT_WAIT_TIMEOUT: Duration = Duration::from_millis(100);
/// Default time before a predicted sample at which [`WaitMode::Predictive`] starts spinning.
pub const DEFAULT_PREDICTIVE_MARGIN: Duration = Duration::from_micros(50);
/// Default time after a predicted sample's due time at which [`WaitMode::Predictive`] stops
/// spinning and falls back to the event wait.
pub const DEFAULT_PREDICTIVE_LATE: Duration = Duration::from_micros(250);
/// Most subscribers one [`Waiter::wait`] accepts.
pub const MAX_WAIT_SUBSCRIBERS: usize = 256;
/// A subscriber whose last sample is older than this many periods no longer steers the
/// predictive schedule (its publisher is paused or gone); the event wait covers it.
pub const MAX_PROJECTED_PERIODS: u64 = 16;

/// Configuration of a [`Waiter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitConfig {
    /// The waiting strategy.
    pub mode: WaitMode,
    /// Upper bound of one `wait` call (so shutdown and timers are observed), > 0.
    pub timeout: Duration,
    /// Expected input period; required (> 0) for [`WaitMode::Predictive`], ignored otherwise.
    pub sample_period: Option<Duration>,
    /// Predictive: start spinning this long before the predicted arrival.
    pub margin: Duration,
    /// Predictive: stop spinning this long after the predicted arrival.
    pub late: Duration,
}

impl WaitConfig {
    /// `mode` with the default timeout, margin and late window and no sample period.
    pub const fn new(mode: WaitMode) -> Self {
        Self {
            mode,
            timeout: DEFAULT_WAIT_TIMEOUT,
            sample_period: None,
            margin: DEFAULT_PREDICTIVE_MARGIN,
            late: DEFAULT_PREDICTIVE_LATE,
        }
    }

    /// Event-driven waiting with defaults.
    pub const fn event() -> Self {
        Self::new(WaitMode::Event)
    }

    /// Busy-polling with defaults.
    pub const fn busy_poll() -> Self {
        Self::new(WaitMode::BusyPoll)
    }

    /// Predictive waiting for input arriving every `sample_period`, default margin and late
    /// window.
    pub const fn predictive(sample_period: Duration) -> Self {
        let mut config = Self::new(WaitMode::Predictive);
        config.sample_period = Some(sample_period);
        config
    }

    /// Same configuration with another mode (the sample period is kept for Predictive).
    pub const fn with_mode(mut self, mode: WaitMode) -> Self {
        self.mode = mode;
        self
    }

    /// Same configuration with another timeout.
    pub const fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// Same configuration with another sample period.
    pub const fn with_sample_period(mut self, sample_period: Duration) -> Self {
        self.sample_period = Some(sample_period);
        self
    }

    /// Same configuration with another predictive margin and late window.
    pub const fn with_window(mut self, margin: Duration, late: Duration) -> Self {
        self.margin = margin;
        self.late = late;
        self
    }

    fn validate(&self) -> Result<()> {
        if self.timeout.is_zero() {
            return Err(TransportError::InvalidWaitConfig {
                field: "timeout",
                value: format!("{:?}", self.timeout),
                rule: "must be > 0",
            });
        }
        if self.mode == WaitMode::Predictive {
            match self.sample_period {
                Some(p) if !p.is_zero() => {}
                other => {
                    return Err(TransportError::InvalidWaitConfig {
                        field: "sample_period",
                        value: format!("{other:?}"),
                        rule: "the predictive wait mode needs a sample period > 0",
                    });
                }
            }
        }
        Ok(())
    }
}

impl Default for WaitConfig {
    fn default() -> Self {
        Self::event()
    }
}

/// Why [`Waiter::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// At least one subscriber has (or, after a wake-up, may have) a sample.
    Ready,
    /// The timeout passed without input.
    Timeout,
    /// Shutdown was requested.
    Shutdown,
}

/// Counters of how waits ended, for diagnostics and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WaitStats {
    /// `wait` calls.
    pub calls: u64,
    /// Calls that found a sample already queued on entry (no waiting).
    pub ready_on_entry: u64,
    /// Samples detected after a WaitSet wake-up.
    pub event_wakeups: u64,
    /// Samples detected while spinning (busy-poll, or inside the predictive window).
    pub spin_hits: u64,
    /// Predictive: samples found right after the sleep, i.e. they arrived before the window
    /// opened and waited for the sleep to end.
    pub early_arrivals: u64,
    /// Predictive: windows that closed without a sample (fell back to the event wait).
    pub fallbacks: u64,
    /// Calls that ended by timeout.
    pub timeouts: u64,
    /// Blocking waits that slept until the configured timeout and then found a sample queued:
    /// a sample whose notification never woke the WaitSet (a publisher that does not notify,
    /// or a listener left unarmed: `messages/README.md`, "Consume again"). 0 where samples come
    /// more often than the timeout and every publisher notifies.
    pub found_after_timeout: u64,
}

/// Waits for input: event-driven, busy-polling or predictive.
///
/// A `Waiter` blocks until at least one of a set of subscribers (typically one per WEC) may
/// have data, a timeout passes, or shutdown is requested. It never consumes samples; the
/// caller drains them afterwards:
///
/// ```no_run
/// # use wec_transport::*;
/// # use wec_messages::*;
/// # fn run(node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>) -> Result<()> {
/// let shutdown = Shutdown::install()?;
/// let subs = vec![TopicSubscriber::<SensorSample>::open(node, &sensors_service(1))?];
/// let mut waiter = Waiter::new(WaitConfig::event())?;
/// while !shutdown.requested() {
///     waiter.wait(&subs, &shutdown)?;
///     for sub in &subs {
///         while let Some(sample) = sub.try_recv()? {
///             // process(sample)
///             # let _ = sample;
///         }
///     }
/// }
/// # Ok(())
/// # }
/// ```
///
/// # Trade-offs of the modes
///
/// * [`WaitMode::Event`]: sleeps in an iceoryx2 WaitSet on the topics' listeners; the publisher's
///   notify wakes it. Uses no CPU while idle and shares a core well, but every sample pays a
///   kernel wake-up (a unix-datagram send in the publisher, an `epoll_wait` return and a context
///   switch here: typically 10–50 µs on an idle machine, more under load). [`Waiter::wait`]
///   attaches and detaches the listeners around each blocking wait, because the WaitSet's
///   attachment guards borrow the subscribers: about seven system calls per listener (iceoryx2
///   re-reads `/proc/sys/fs/epoll/max_user_watches` on every attach), which with 100 WECs
///   costs more than the wake-up itself. A loop over a fixed set of subscribers should use
///   [`Waiter::attach`], which attaches once. iceoryx2's WaitSet also allocates a small vector
///   per wake-up, so this path is not allocation-free.
/// * [`WaitMode::BusyPoll`]: spins on the subscribers' queues (shared-memory reads, no system
///   call) with `spin_loop` hints. Lowest and most stable latency (sub-microsecond detection),
///   but burns a whole core; use it only on a dedicated, isolated core. The publisher's
///   notifications are never consumed, which also spares the publisher its per-send system
///   call (iceoryx2 only signals a listener whose previous notification was consumed).
/// * [`WaitMode::Predictive`]: for periodic input. Sleeps (absolute `clock_nanosleep`) until
///   `margin` before the next sample is due, busy-polls until it arrives or `late` after its due
///   time, then falls back to the event wait. Near busy-poll latency for samples that arrive on
///   time at a fraction of the CPU (`(margin + detection) / period`), but a sample that arrives
///   more than `margin` early is only seen when the sleep ends, and the thread's timer slack
///   (50 µs for normal threads; the waiter lowers it to 1 µs) adds to the sleep. The due time is
///   projected per subscriber from its last seen arrival, so WECs with different phases are
///   handled; a subscriber silent for more than [`MAX_PROJECTED_PERIODS`] periods is left to
///   the event wait until it sends again.
///
/// Every mode returns at least every `timeout` (default 100 ms) so the caller observes
/// shutdown and can publish heartbeats; the event wait's timeout is rounded up to whole
/// milliseconds by epoll.
///
/// # State
///
/// Holds the WaitSet (created once, with iceoryx2 signal handling disabled) and, for the
/// predictive mode, the last arrival time per subscriber position. Pass the same subscriber
/// slice, in the same order, to every call. Use it on the thread that waits (the predictive
/// mode lowers that thread's timer slack on its first wait).
pub struct Waiter {
    waitset: WaitSet<ipc::Service>,
    core: WaitCore,
}

/// The waiter's state apart from the WaitSet, so that attachment guards (which borrow the
/// WaitSet) and this mutable state can be held at the same time.
struct WaitCore {
    config: WaitConfig,
    last_arrival_ns: [Option<u64>; MAX_WAIT_SUBSCRIBERS],
    last_len: usize,
    timer_slack_set: bool,
    stats: WaitStats,
    /// The listeners to drain until a drain counts no event before the next blocking wait:
    /// those that woke an earlier one, or all after a timeout ([`WaitCore::event_wait`]).
    rearm: Fired,
    /// This wait's deadline is the configured timeout (not an earlier `wait_until`).
    deadline_is_timeout: bool,
}

/// How a blocking wait reaches the listeners: attach them for this wait only, or use the
/// attachments of an [`AttachedWaiter`].
enum Blocker<'g, 'w> {
    Transient(&'w WaitSet<ipc::Service>),
    Attached(
        &'w WaitSet<ipc::Service>,
        &'g [WaitSetGuard<'w, 'w, ipc::Service>],
    ),
}

/// Bit set of subscriber positions (up to [`MAX_WAIT_SUBSCRIBERS`]).
type Fired = [u64; MAX_WAIT_SUBSCRIBERS / 64];

/// No listener fired.
const NONE_FIRED: Fired = [0; MAX_WAIT_SUBSCRIBERS / 64];

#[inline]
fn fired_has(fired: &Fired, i: usize) -> bool {
    fired[i / 64] & (1u64 << (i % 64)) != 0
}

impl fmt::Debug for Waiter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Waiter")
            .field("config", &self.core.config)
            .field("stats", &self.core.stats)
            .finish_non_exhaustive()
    }
}

/// A [`Waiter`] with its listeners attached to the WaitSet once, for a loop over a fixed set of
/// subscribers (see [`Waiter::attach`]). Waits exactly like [`Waiter::wait`] on those
/// subscribers, without the per-wait attach and detach.
pub struct AttachedWaiter<'a, W: Waitable> {
    waitset: &'a WaitSet<ipc::Service>,
    guards: Vec<WaitSetGuard<'a, 'a, ipc::Service>>,
    core: &'a mut WaitCore,
    subs: &'a [W],
}

impl<W: Waitable> fmt::Debug for AttachedWaiter<'_, W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("AttachedWaiter")
            .field("config", &self.core.config)
            .field("subscribers", &self.subs.len())
            .field("stats", &self.core.stats)
            .finish_non_exhaustive()
    }
}

impl<W: Waitable> AttachedWaiter<'_, W> {
    /// As [`Waiter::wait`] on the attached subscribers.
    pub fn wait(&mut self, shutdown: &Shutdown) -> Result<WaitOutcome> {
        let blocker = Blocker::Attached(self.waitset, &self.guards);
        self.core.wait(self.subs, shutdown, &blocker, None)
    }

    /// The subscribers waited on.
    pub fn subscribers(&self) -> &[W] {
        self.subs
    }

    /// The wait mode.
    pub fn mode(&self) -> WaitMode {
        self.core.config.mode
    }

    /// Counters since the waiter's creation (or its last reset).
    pub fn stats(&self) -> WaitStats {
        self.core.stats
    }
}

impl Waiter {
    /// Creates a waiter; fails if the configuration is inconsistent (e.g. predictive without a
    /// sample period) or the WaitSet cannot be created.
    pub fn new(config: WaitConfig) -> Result<Self> {
        config.validate()?;
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(TransportError::WaitSetCreate)?;
        Ok(Self {
            waitset,
            core: WaitCore {
                config,
                last_arrival_ns: [None; MAX_WAIT_SUBSCRIBERS],
                last_len: 0,
                timer_slack_set: false,
                stats: WaitStats::default(),
                rearm: NONE_FIRED,
                deadline_is_timeout: true,
            },
        })
    }

    /// The configuration.
    pub fn config(&self) -> &WaitConfig {
        &self.core.config
    }

    /// The wait mode.
    pub fn mode(&self) -> WaitMode {
        self.core.config.mode
    }

    /// Counters since creation (or the last [`reset_stats`](Self::reset_stats)).
    pub fn stats(&self) -> WaitStats {
        self.core.stats
    }

    /// Zeroes the counters.
    pub fn reset_stats(&mut self) {
        self.core.stats = WaitStats::default();
    }

    /// Waits until one of `subs` has a sample ([`WaitOutcome::Ready`]), `timeout` passes
    /// ([`WaitOutcome::Timeout`]) or `shutdown` is requested ([`WaitOutcome::Shutdown`]).
    ///
    /// `Ready` after an event wake-up may be spurious (the sample was already consumed); the
    /// caller's drain loop simply finds nothing. Samples are never consumed here. At most
    /// [`MAX_WAIT_SUBSCRIBERS`] subscribers; an empty slice just sleeps until the timeout.
    ///
    /// Each blocking wait attaches the listeners to the WaitSet and detaches them again; for a
    /// loop over the same subscribers, [`attach`](Self::attach) once instead.
    pub fn wait<W: Waitable>(&mut self, subs: &[W], shutdown: &Shutdown) -> Result<WaitOutcome> {
        self.core
            .wait(subs, shutdown, &Blocker::Transient(&self.waitset), None)
    }

    /// Like [`wait`](Self::wait), but returns [`WaitOutcome::Timeout`] at `deadline_ns`
    /// (`CLOCK_MONOTONIC`) if that comes before the configured timeout: for a loop that must
    /// also keep its own schedule (the plant, which receives commands between its periods).
    pub fn wait_until<W: Waitable>(
        &mut self,
        subs: &[W],
        shutdown: &Shutdown,
        deadline_ns: u64,
    ) -> Result<WaitOutcome> {
        self.core.wait(
            subs,
            shutdown,
            &Blocker::Transient(&self.waitset),
            Some(deadline_ns),
        )
    }

    /// Attaches the listeners of `subs` to the WaitSet once, for as long as the returned
    /// [`AttachedWaiter`] lives; its [`wait`](AttachedWaiter::wait) then blocks without
    /// attaching and detaching per call. The busy-poll mode never blocks, so it attaches
    /// nothing. At most [`MAX_WAIT_SUBSCRIBERS`] subscribers.
    ///
    /// ```no_run
    /// # use wec_transport::*;
    /// # use wec_messages::*;
    /// # fn run(node: &IpcNode, shutdown: &Shutdown) -> Result<()> {
    /// let subs = (0..100)
    ///     .map(|id| TopicSubscriber::<SensorSample>::open(node, &sensors_service(id)))
    ///     .collect::<Result<Vec<_>>>()?;
    /// let mut waiter = Waiter::new(WaitConfig::event())?;
    /// let mut waiter = waiter.attach(&subs)?;
    /// while waiter.wait(shutdown)? != WaitOutcome::Shutdown {
    ///     for sub in &subs {
    ///         while let Some(sample) = sub.try_recv()? {
    ///             # let _ = sample;
    ///         }
    ///     }
    /// }
    /// # Ok(())
    /// # }
    /// ```
    pub fn attach<'a, W: Waitable>(&'a mut self, subs: &'a [W]) -> Result<AttachedWaiter<'a, W>> {
        if subs.len() > MAX_WAIT_SUBSCRIBERS {
            return Err(TransportError::TooManySubscribers {
                given: subs.len(),
                max: MAX_WAIT_SUBSCRIBERS,
            });
        }
        let Waiter { waitset, core } = self;
        let mut guards = Vec::with_capacity(subs.len());
        if core.config.mode != WaitMode::BusyPoll {
            for sub in subs {
                guards.push(attach(waitset, sub)?);
            }
        }
        Ok(AttachedWaiter {
            waitset,
            guards,
            core,
            subs,
        })
    }
}

fn attach<'w, W: Waitable>(
    waitset: &'w WaitSet<ipc::Service>,
    sub: &'w W,
) -> Result<WaitSetGuard<'w, 'w, ipc::Service>> {
    let listener = sub.listener().ok_or_else(|| TransportError::NoListener {
        service: sub.service_name().to_owned(),
    })?;
    waitset
        .attach_notification(listener)
        .map_err(|source| TransportError::WaitSetAttach {
            service: sub.service_name().to_owned(),
            source,
        })
}

impl WaitCore {
    fn wait<W: Waitable>(
        &mut self,
        subs: &[W],
        shutdown: &Shutdown,
        blocker: &Blocker<'_, '_>,
        until_ns: Option<u64>,
    ) -> Result<WaitOutcome> {
        if subs.len() > MAX_WAIT_SUBSCRIBERS {
            return Err(TransportError::TooManySubscribers {
                given: subs.len(),
                max: MAX_WAIT_SUBSCRIBERS,
            });
        }
        if subs.len() != self.last_len {
            self.last_arrival_ns = [None; MAX_WAIT_SUBSCRIBERS];
            self.rearm = NONE_FIRED;
            self.last_len = subs.len();
        }
        self.stats.calls += 1;
        if shutdown.requested() {
            return Ok(WaitOutcome::Shutdown);
        }
        let start_ns = monotonic_ns();
        if self.scan(subs, start_ns)? {
            self.stats.ready_on_entry += 1;
            return Ok(WaitOutcome::Ready);
        }
        let timeout_ns = start_ns.saturating_add(duration_ns(self.config.timeout));
        let deadline_ns = timeout_ns.min(until_ns.unwrap_or(u64::MAX));
        self.deadline_is_timeout = deadline_ns == timeout_ns;
        let outcome = if subs.is_empty() {
            idle_until(deadline_ns, shutdown)
        } else {
            match self.config.mode {
                WaitMode::Event => self.event_wait(subs, shutdown, deadline_ns, blocker)?,
                WaitMode::BusyPoll => match self.spin(subs, shutdown, deadline_ns)? {
                    Some(outcome) => outcome,
                    None => WaitOutcome::Timeout,
                },
                WaitMode::Predictive => {
                    self.predictive_wait(subs, shutdown, deadline_ns, blocker)?
                }
            }
        };
        if outcome == WaitOutcome::Timeout {
            self.stats.timeouts += 1;
        }
        Ok(outcome)
    }

    /// Checks every subscriber (no short cut, so each arrival is time-stamped for the
    /// predictive schedule). True if any has a sample.
    #[inline]
    fn scan<W: Waitable>(&mut self, subs: &[W], now_ns: u64) -> Result<bool> {
        let mut any = false;
        for (i, sub) in subs.iter().enumerate() {
            if sub.has_samples()? {
                any = true;
                self.last_arrival_ns[i] = Some(now_ns);
            }
        }
        Ok(any)
    }

    /// Spins until a sample (`Some(Ready)`), shutdown (`Some(Shutdown)`) or `until_ns`
    /// (`None`).
    fn spin<W: Waitable>(
        &mut self,
        subs: &[W],
        shutdown: &Shutdown,
        until_ns: u64,
    ) -> Result<Option<WaitOutcome>> {
        loop {
            let now = monotonic_ns();
            if self.scan(subs, now)? {
                self.stats.spin_hits += 1;
                return Ok(Some(WaitOutcome::Ready));
            }
            if shutdown.requested() {
                return Ok(Some(WaitOutcome::Shutdown));
            }
            if now >= until_ns {
                return Ok(None);
            }
            core::hint::spin_loop();
        }
    }

    /// Blocks in the WaitSet on all listeners until a sample, shutdown or `deadline_ns`.
    fn event_wait<W: Waitable>(
        &mut self,
        subs: &[W],
        shutdown: &Shutdown,
        deadline_ns: u64,
        blocker: &Blocker<'_, '_>,
    ) -> Result<WaitOutcome> {
        let mut slept_to_deadline = false;
        loop {
            if shutdown.requested() {
                return Ok(WaitOutcome::Shutdown);
            }
            // Re-arm the listeners that woke an earlier wait before this one can block.
            // iceoryx2 0.10's event (`iceoryx2-cal` `event::common`) keeps a per-listener state,
            // idle or notified, and a notifier sends its datagram only when the state is not
            // "notified". A notification sent while the listener drains (after the listener set
            // the state to idle, before it emptied the socket) leaves the state "notified" with
            // its datagram already read: from then on no notifier sends, and the listener wakes
            // only by timeout. Seen with two estimator threads ticking one probe: 100 ms polling
            // from the 56th second of a 60 s soak to its end. Draining again here, long after
            // any such notifier has finished, returns the state to idle. The drain that re-arms
            // can race a notifier in the same way, but such a notifier activated its event id
            // before it touched the state, so that drain counts at least one event: a listener
            // counts as re-armed only when a drain counts none ([`drain_until_quiet`]).
            // Re-arming once and trusting it left a listener stuck in a 60 s soak of 1,000 WECs
            // on two threads: one second with an e2e p99 of 92 ms. The scan after the re-arm
            // finds the sample of a notification that raced it.
            if self.rearm != NONE_FIRED {
                for (i, sub) in subs.iter().enumerate() {
                    if fired_has(&self.rearm, i) && drain_until_quiet(sub)? {
                        self.rearm[i / 64] &= !(1u64 << (i % 64));
                    }
                }
            }
            let now = monotonic_ns();
            if self.scan(subs, now)? {
                self.stats.event_wakeups += 1;
                if slept_to_deadline && self.deadline_is_timeout {
                    self.stats.found_after_timeout += 1;
                }
                return Ok(WaitOutcome::Ready);
            }
            if now >= deadline_ns {
                return Ok(WaitOutcome::Timeout);
            }
            let fired = block_once(blocker, subs, Duration::from_nanos(deadline_ns - now))?;
            if fired == NONE_FIRED {
                slept_to_deadline = monotonic_ns() >= deadline_ns;
                // Woken by the timeout: drain every listener before the deadline check (at the
                // top of the loop), in case one was left notified without its datagram.
                for i in 0..subs.len() {
                    self.rearm[i / 64] |= 1u64 << (i % 64);
                }
                continue;
            }
            // Consume the notifications that woke us, so the listener is armed again. Doing it
            // before the caller drains the samples means a sample sent after this point
            // notifies anew: no wake-up is lost. The second drain that makes sure of it waits
            // for the next wait (above), off the path from the wake-up to the caller.
            for (i, sub) in subs.iter().enumerate() {
                if fired_has(&fired, i) {
                    sub.drain_events()?;
                }
            }
            for (word, bits) in self.rearm.iter_mut().zip(fired) {
                *word |= bits;
            }
            if self.scan(subs, monotonic_ns())? {
                self.stats.event_wakeups += 1;
                return Ok(WaitOutcome::Ready);
            }
            // A notification whose sample was taken before: re-arm, then block again.
        }
    }

    /// Sleep until the window of the next predicted sample, spin through the window, then fall
    /// back to the event wait.
    fn predictive_wait<W: Waitable>(
        &mut self,
        subs: &[W],
        shutdown: &Shutdown,
        deadline_ns: u64,
        blocker: &Blocker<'_, '_>,
    ) -> Result<WaitOutcome> {
        if !self.timer_slack_set {
            self.timer_slack_set = true;
            if let Err(e) = set_timer_slack_ns(1_000) {
                tracing::debug!("predictive wait keeps the default timer slack: {e}");
            }
        }
        let now = monotonic_ns();
        if let Some(due_ns) = self.next_due_ns(subs.len(), now) {
            let margin_ns = duration_ns(self.config.margin);
            let late_ns = duration_ns(self.config.late);
            let window_open_ns = due_ns.saturating_sub(margin_ns).min(deadline_ns);
            let window_close_ns = due_ns.saturating_add(late_ns).min(deadline_ns);
            if now < window_open_ns {
                sleep_until_monotonic_ns(window_open_ns);
                if shutdown.requested() {
                    return Ok(WaitOutcome::Shutdown);
                }
                // A sample found now arrived at some time before the sleep ended. Stamped with
                // the wake-up time, the schedule would move later by the wake-up latency every
                // period (under load more than the margin, so the window would never open before
                // the arrival again and every sample would wait for the sleep); stamped with the
                // window's opening, it moves earlier by the margin until the window opens before
                // the arrival.
                if self.scan(subs, window_open_ns)? {
                    self.stats.early_arrivals += 1;
                    return Ok(WaitOutcome::Ready);
                }
            }
            if let Some(outcome) = self.spin(subs, shutdown, window_close_ns)? {
                return Ok(outcome);
            }
            self.stats.fallbacks += 1;
        }
        self.event_wait(subs, shutdown, deadline_ns, blocker)
    }

    /// Earliest predicted arrival over all subscribers: for each, the first multiple of the
    /// period after its last arrival whose late window has not yet closed. Subscribers never
    /// seen, or silent for more than [`MAX_PROJECTED_PERIODS`], are skipped.
    fn next_due_ns(&self, len: usize, now_ns: u64) -> Option<u64> {
        let period_ns = self.config.sample_period.map(duration_ns)?.max(1);
        let late_ns = duration_ns(self.config.late);
        self.last_arrival_ns[..len]
            .iter()
            .flatten()
            .filter_map(|&last| {
                let overdue_ns = now_ns.saturating_sub(late_ns).saturating_sub(last);
                let k = overdue_ns / period_ns + 1;
                (k <= MAX_PROJECTED_PERIODS).then(|| last + k * period_ns)
            })
            .min()
    }
}

/// Drains at most this many times in a row before a listener is left for the next wait.
const MAX_QUIET_DRAINS: u32 = 4;

/// Drains `sub`'s listener until a drain counts no event (true), at most [`MAX_QUIET_DRAINS`]
/// times (false: notifications kept coming; the caller tries again at its next wait). A drain
/// that counts none cannot have raced a notifier, so the listener is armed: idle, or notified
/// with its datagram in the socket.
fn drain_until_quiet<W: Waitable>(sub: &W) -> Result<bool> {
    for _ in 0..MAX_QUIET_DRAINS {
        if sub.drain_events()? == 0 {
            return Ok(true);
        }
    }
    Ok(false)
}

/// One WaitSet wait on all listeners; returns the set of subscriber positions whose listener
/// fired (empty on timeout or interruption by a signal).
fn block_once<W: Waitable>(
    blocker: &Blocker<'_, '_>,
    subs: &[W],
    timeout: Duration,
) -> Result<Fired> {
    match *blocker {
        Blocker::Attached(waitset, guards) => wait_fired(waitset, timeout, |id, fired| {
            for (i, guard) in guards.iter().enumerate() {
                if id.has_event_from(guard) {
                    fired[i / 64] |= 1u64 << (i % 64);
                }
            }
        }),
        Blocker::Transient(waitset) => {
            let mut guards: [Option<WaitSetGuard<'_, '_, ipc::Service>>; MAX_WAIT_SUBSCRIBERS] =
                core::array::from_fn(|_| None);
            for (slot, sub) in guards.iter_mut().zip(subs) {
                *slot = Some(attach(waitset, sub)?);
            }
            wait_fired(waitset, timeout, |id, fired| {
                for (i, guard) in guards[..subs.len()].iter().enumerate() {
                    if let Some(guard) = guard
                        && id.has_event_from(guard)
                    {
                        fired[i / 64] |= 1u64 << (i % 64);
                    }
                }
            })
        }
    }
}

/// `wait_and_process_once_with_timeout`, `mark` setting the positions of each event's source.
fn wait_fired(
    waitset: &WaitSet<ipc::Service>,
    timeout: Duration,
    mut mark: impl FnMut(&WaitSetAttachmentId<ipc::Service>, &mut Fired),
) -> Result<Fired> {
    let mut fired = NONE_FIRED;
    let result = waitset.wait_and_process_once_with_timeout(
        |id| {
            mark(&id, &mut fired);
            CallbackProgression::Continue
        },
        timeout,
    );
    match result.map_err(TransportError::WaitSetRun)? {
        // Signal handling is disabled, so TerminationRequest cannot occur; an interrupted
        // wait simply returns and the caller's loop re-checks the shutdown flag.
        WaitSetRunResult::AllEventsHandled
        | WaitSetRunResult::StopRequest
        | WaitSetRunResult::Interrupt
        | WaitSetRunResult::TerminationRequest => Ok(fired),
    }
}

/// Sleeps in short slices until `deadline_ns` or shutdown (used when there is nothing to wait
/// on).
fn idle_until(deadline_ns: u64, shutdown: &Shutdown) -> WaitOutcome {
    const SLICE_NS: u64 = 10_000_000;
    loop {
        if shutdown.requested() {
            return WaitOutcome::Shutdown;
        }
        let now = monotonic_ns();
        if now >= deadline_ns {
            return WaitOutcome::Timeout;
        }
        sleep_until_monotonic_ns(deadline_ns.min(now + SLICE_NS));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predictive_needs_a_period() {
        assert!(Waiter::new(WaitConfig::new(WaitMode::Predictive)).is_err());
        assert!(
            Waiter::new(WaitConfig::predictive(Duration::ZERO)).is_err(),
            "zero period"
        );
        assert!(Waiter::new(WaitConfig::event().with_timeout(Duration::ZERO)).is_err());
        assert!(Waiter::new(WaitConfig::predictive(Duration::from_micros(100))).is_ok());
    }

    #[test]
    fn due_time_projects_through_missed_samples() {
        let mut w = Waiter::new(
            WaitConfig::predictive(Duration::from_micros(100))
                .with_window(Duration::from_micros(20), Duration::from_micros(30)),
        )
        .unwrap();
        assert_eq!(w.core.next_due_ns(1, 1_000_000), None, "nothing seen yet");
        w.core.last_arrival_ns[0] = Some(1_000_000);
        // right after the arrival: the next period
        assert_eq!(w.core.next_due_ns(1, 1_000_010), Some(1_100_000));
        // inside the late window of the first due time: still that one
        assert_eq!(w.core.next_due_ns(1, 1_129_999), Some(1_100_000));
        // after its late window: the one after
        assert_eq!(w.core.next_due_ns(1, 1_130_001), Some(1_200_000));
        // the earliest of two subscribers with different phases
        w.core.last_arrival_ns[1] = Some(1_050_000);
        assert_eq!(w.core.next_due_ns(2, 1_000_010), Some(1_100_000));
        assert_eq!(w.core.next_due_ns(2, 1_130_001), Some(1_150_000));
        // silent for too long: ignored
        let far = 1_000_000 + (MAX_PROJECTED_PERIODS + 1) * 100_000;
        assert_eq!(w.core.next_due_ns(1, far), None);
    }

    /// A thread with a publisher of WEC 0's sensors under `prefix`: each Duration sent to it is
    /// a delay, after which it sends one sample (which notifies) and acknowledges on the
    /// receiver. Returns once the publisher is open; drop the sender to end the thread.
    fn spawn_sender(
        prefix: &str,
    ) -> (
        std::sync::mpsc::Sender<Duration>,
        std::sync::mpsc::Receiver<()>,
        std::thread::JoinHandle<()>,
    ) {
        use crate::{TopicPublisher, open_node};
        use wec_messages::{SensorSample, sensors_service};
        let (to_sender, commands) = std::sync::mpsc::channel::<Duration>();
        let (acks, sent) = std::sync::mpsc::channel::<()>();
        let p = prefix.to_owned();
        let sender = std::thread::spawn(move || {
            let node = open_node(&p, "wait_test_pub").unwrap();
            let publisher =
                TopicPublisher::<SensorSample>::open(&node, &sensors_service(0)).unwrap();
            acks.send(()).unwrap();
            while let Ok(delay) = commands.recv() {
                std::thread::sleep(delay);
                publisher.send(&SensorSample::default()).unwrap();
                acks.send(()).unwrap();
            }
        });
        sent.recv().unwrap();
        (to_sender, sent, sender)
    }

    /// Has the sender send one sample in 200 ms and waits for it: returns once the wait was
    /// woken (by the notification, not the 60 s timeout) and the sample taken.
    fn wake_by_notification<W: Waitable>(
        attached: &mut AttachedWaiter<'_, W>,
        sub: &crate::TopicSubscriber<wec_messages::SensorSample>,
        to_sender: &std::sync::mpsc::Sender<Duration>,
        sent: &std::sync::mpsc::Receiver<()>,
    ) {
        to_sender.send(Duration::from_millis(200)).unwrap();
        let t0 = std::time::Instant::now();
        assert_eq!(attached.wait(&Shutdown::new()).unwrap(), WaitOutcome::Ready);
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "woken by the notification, not the 60 s timeout ({:?})",
            attached.stats()
        );
        sent.recv().unwrap();
        assert!(sub.try_recv().unwrap().is_some());
    }

    /// iceoryx2 0.10's listener can be left "notified" with its datagram already read (a
    /// notification that races the listener's drain after a wake-up, `WaitCore::event_wait`):
    /// its notifiers then send nothing. The test puts a listener in that state by hand after a
    /// wake-up (a notification whose datagram it reads off the socket itself) and checks that
    /// the next wait still wakes by the next notification instead of sleeping until its 60 s
    /// timeout.
    #[test]
    fn a_listener_left_notified_without_its_datagram_still_wakes() {
        use crate::{TopicSubscriber, open_node, remove_prefix_files};
        use wec_messages::{SensorSample, sensors_service};
        let prefix = format!("wu{}rearm_", std::process::id());
        let node = open_node(&prefix, "rearm_test").unwrap();
        let subs = [TopicSubscriber::<SensorSample>::open(&node, &sensors_service(0)).unwrap()];
        let (to_sender, sent, sender) = spawn_sender(&prefix);
        let mut waiter =
            Waiter::new(WaitConfig::event().with_timeout(Duration::from_secs(60))).unwrap();
        let mut attached = waiter.attach(&subs).unwrap();

        // An ordinary wake-up, by the listener (the sample comes while the waiter sleeps).
        wake_by_notification(&mut attached, &subs[0], &to_sender, &sent);
        assert_eq!(attached.stats().event_wakeups, 1, "{:?}", attached.stats());

        // The stuck state: notified, the datagram gone, the sample taken.
        to_sender.send(Duration::ZERO).unwrap();
        sent.recv().unwrap();
        assert!(subs[0].try_recv().unwrap().is_some());
        read_datagram_by_hand(&subs[0]);

        // The next sample comes while the waiter sleeps.
        wake_by_notification(&mut attached, &subs[0], &to_sender, &sent);
        drop(to_sender);
        sender.join().unwrap();
        drop(attached);
        drop(subs);
        drop(node);
        let _ = remove_prefix_files(&prefix);
    }

    /// A subscriber whose drain, once armed, is raced by a notifier the way a soak's probe is
    /// by a second estimator thread: the notifier sends between the drain's reset of the state
    /// and its emptying of the socket, so the drain reads the datagram, counts the event, and
    /// leaves the state "notified".
    struct RacedDrain<'a> {
        inner: &'a crate::TopicSubscriber<wec_messages::SensorSample>,
        race: std::cell::Cell<bool>,
        to_sender: &'a std::sync::mpsc::Sender<Duration>,
        sent: &'a std::sync::mpsc::Receiver<()>,
    }

    impl Waitable for RacedDrain<'_> {
        fn service_name(&self) -> &str {
            self.inner.service_name()
        }
        fn has_samples(&self) -> Result<bool> {
            self.inner.has_samples()
        }
        fn listener(&self) -> Option<&iceoryx2::port::listener::Listener<ipc::Service>> {
            self.inner.listener()
        }
        fn drain_events(&self) -> Result<u64> {
            let drained = self.inner.drain_events()?;
            if !self.race.replace(false) {
                return Ok(drained);
            }
            self.to_sender.send(Duration::ZERO).unwrap();
            self.sent.recv().unwrap();
            read_datagram_by_hand(self.inner);
            Ok(drained + 1)
        }
    }

    /// Takes one datagram off a listener's socket, as a drain racing a notifier does; panics if
    /// there was none.
    fn read_datagram_by_hand(sub: &crate::TopicSubscriber<wec_messages::SensorSample>) {
        use iceoryx2::prelude::FileDescriptorBased;
        let fd = unsafe { sub.listener().unwrap().file_descriptor().native_handle() };
        let mut buf = [0u8; 64];
        let read =
            unsafe { libc::recv(fd, buf.as_mut_ptr().cast(), buf.len(), libc::MSG_DONTWAIT) };
        assert!(read > 0, "the notification's datagram was in the socket");
    }

    /// The re-arming drain itself can be raced (`WaitCore::event_wait`): the waiter returns the
    /// racing notifier's sample, and the listener must still wake the wait after next. Fails
    /// with a waiter that re-arms once and trusts it (it sleeps the 60 s timeout).
    #[test]
    fn a_raced_rearm_is_drained_again() {
        use crate::{TopicSubscriber, open_node, remove_prefix_files};
        use wec_messages::{SensorSample, sensors_service};
        let prefix = format!("wu{}rerace_", std::process::id());
        let node = open_node(&prefix, "rerace_test").unwrap();
        let sub = TopicSubscriber::<SensorSample>::open(&node, &sensors_service(0)).unwrap();
        let (to_sender, sent, sender) = spawn_sender(&prefix);
        let subs = [RacedDrain {
            inner: &sub,
            race: std::cell::Cell::new(false),
            to_sender: &to_sender,
            sent: &sent,
        }];
        let shutdown = Shutdown::new();
        let mut waiter =
            Waiter::new(WaitConfig::event().with_timeout(Duration::from_secs(60))).unwrap();
        let mut attached = waiter.attach(&subs).unwrap();

        // An ordinary wake-up: its listener is re-armed at the next wait.
        wake_by_notification(&mut attached, &sub, &to_sender, &sent);

        // The next wait's re-arming drain is raced; the racing notifier's sample is returned.
        subs[0].race.set(true);
        assert_eq!(attached.wait(&shutdown).unwrap(), WaitOutcome::Ready);
        assert!(!subs[0].race.get(), "the re-arming drain ran");
        assert!(sub.try_recv().unwrap().is_some());

        // The wait after next is woken by the next notification.
        wake_by_notification(&mut attached, &sub, &to_sender, &sent);
        assert_eq!(attached.stats().found_after_timeout, 0);
        drop(attached);
        drop(to_sender);
        sender.join().unwrap();
        drop(sub);
        drop(node);
        let _ = remove_prefix_files(&prefix);
    }

    /// A sample whose publisher did not notify is found by the wait that slept to its timeout,
    /// and counted so (`WaitStats::found_after_timeout`, behind the soak's lost-wake-up
    /// warning); a notified one is not.
    #[test]
    fn a_sample_found_only_after_the_timeout_is_counted() {
        use crate::{
            BatchPublisher, BatchSubscriber, TickNotifier, open_node, remove_prefix_files,
        };
        use wec_messages::SensorSample;
        let prefix = format!("wu{}unwoken_", std::process::id());
        let node = open_node(&prefix, "unwoken_test").unwrap();
        let subs =
            [BatchSubscriber::<SensorSample>::open(&node, "wec/farm/sensors", "tick/t").unwrap()];
        // Each command: in 100 ms send a batch of one, then notify the tick if told to.
        let (to_sender, commands) = std::sync::mpsc::channel::<bool>();
        let (acks, sent) = std::sync::mpsc::channel::<()>();
        let p = prefix.clone();
        let sender = std::thread::spawn(move || {
            let node = open_node(&p, "unwoken_test_pub").unwrap();
            let publisher =
                BatchPublisher::<SensorSample>::open(&node, "wec/farm/sensors", 1).unwrap();
            let tick = TickNotifier::open(&node, "tick/t").unwrap();
            acks.send(()).unwrap();
            while let Ok(notify) = commands.recv() {
                std::thread::sleep(Duration::from_millis(100));
                publisher.send_with(1, |_| SensorSample::default()).unwrap();
                if notify {
                    tick.notify().unwrap();
                }
                acks.send(()).unwrap();
            }
        });
        sent.recv().unwrap();
        let shutdown = Shutdown::new();
        let mut waiter =
            Waiter::new(WaitConfig::event().with_timeout(Duration::from_secs(2))).unwrap();
        let mut attached = waiter.attach(&subs).unwrap();
        for (notify, counted) in [(false, 1), (true, 1)] {
            to_sender.send(notify).unwrap();
            // Under load a wait may time out before the sample is sent: wait again.
            while attached.wait(&shutdown).unwrap() != WaitOutcome::Ready {}
            sent.recv().unwrap();
            assert_eq!(subs[0].recv_each(|_| {}).unwrap(), Some(1));
            let stats = attached.stats();
            assert_eq!(
                stats.found_after_timeout, counted,
                "notify {notify}: {stats:?}"
            );
        }
        drop(attached);
        drop(to_sender);
        sender.join().unwrap();
        drop(subs);
        drop(node);
        let _ = remove_prefix_files(&prefix);
    }

    #[test]
    fn attached_event_wait_wakes_for_any_of_many_subscribers() {
        use crate::{TopicPublisher, TopicSubscriber, open_node, remove_prefix_files};
        use wec_messages::{SensorSample, sensors_service};
        const N: u32 = 70; // more than one 64-bit word of the fired set
        let prefix = format!("wu{}attach_", std::process::id());
        let node = open_node(&prefix, "attach_test").unwrap();
        let subs: Vec<_> = (0..N)
            .map(|id| TopicSubscriber::<SensorSample>::open(&node, &sensors_service(id)).unwrap())
            .collect();
        let shutdown = Shutdown::new();
        let mut waiter =
            Waiter::new(WaitConfig::event().with_timeout(Duration::from_millis(2_000))).unwrap();
        let mut attached = waiter.attach(&subs).unwrap();
        for id in [N - 1, 3] {
            let p = prefix.clone();
            let (taken, keep) = std::sync::mpsc::channel::<()>();
            let sender = std::thread::spawn(move || {
                let node = open_node(&p, "attach_test_pub").unwrap();
                let publisher =
                    TopicPublisher::<SensorSample>::open(&node, &sensors_service(id)).unwrap();
                std::thread::sleep(Duration::from_millis(50));
                publisher.send(&SensorSample::default()).unwrap();
                // Keep the publisher until the sample was taken: a subscriber connects at its
                // first receive after the publisher appeared, and a dropped publisher's samples
                // are gone. (Disconnected if the test failed first.)
                let _ = keep.recv_timeout(Duration::from_secs(30));
            });
            let t0 = std::time::Instant::now();
            assert_eq!(attached.wait(&shutdown).unwrap(), WaitOutcome::Ready);
            assert!(
                t0.elapsed() < Duration::from_millis(1_500),
                "woken by the event"
            );
            let got: Vec<usize> = subs
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.try_recv().unwrap().map(|_| i))
                .collect();
            assert_eq!(got, vec![id as usize]);
            let _ = taken.send(());
            sender.join().unwrap();
        }
        assert!(
            attached.stats().event_wakeups >= 2,
            "{:?}",
            attached.stats()
        );
        shutdown.request();
        assert_eq!(attached.wait(&shutdown).unwrap(), WaitOutcome::Shutdown);
        drop(attached);
        drop(subs);
        drop(node);
        let _ = remove_prefix_files(&prefix);
    }

    #[test]
    fn a_tick_group_is_woken_by_the_tick_after_a_batch_on_many_topics() {
        use crate::{TickGroup, TickNotifier, TopicPublisher, open_node, remove_prefix_files};
        use wec_messages::{SENSORS_TICK_SERVICE, SensorSample, sensors_service};
        const N: u32 = 300; // more topics than a waiter takes one by one
        let prefix = format!("wu{}tick_", std::process::id());
        let node = open_node(&prefix, "tick_test").unwrap();
        let names: Vec<String> = (0..N).map(sensors_service).collect();
        let group = [TickGroup::<SensorSample>::open(&node, SENSORS_TICK_SERVICE, &names).unwrap()];
        assert_eq!(group[0].subscribers().len(), N as usize);
        let shutdown = Shutdown::new();
        {
            let mut waiter =
                Waiter::new(WaitConfig::event().with_timeout(Duration::from_millis(5_000)))
                    .unwrap();
            let mut attached = waiter.attach(&group).unwrap();
            let p = prefix.clone();
            let (taken, keep) = std::sync::mpsc::channel::<()>();
            let sender = std::thread::spawn(move || {
                let node = open_node(&p, "tick_test_pub").unwrap();
                let pubs: Vec<_> = (0..N)
                    .map(|id| {
                        TopicPublisher::<SensorSample>::open(&node, &sensors_service(id)).unwrap()
                    })
                    .collect();
                let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE).unwrap();
                std::thread::sleep(Duration::from_millis(50));
                for p in &pubs {
                    p.send(&SensorSample::default()).unwrap();
                }
                tick.notify().unwrap();
                // keep the publishers until the samples were taken (see the test above)
                let _ = keep.recv_timeout(Duration::from_secs(30));
            });
            let t0 = std::time::Instant::now();
            let mut got = 0;
            while got < N as usize && t0.elapsed() < Duration::from_secs(20) {
                assert_ne!(attached.wait(&shutdown).unwrap(), WaitOutcome::Shutdown);
                for s in group[0].subscribers() {
                    while s.try_recv().unwrap().is_some() {
                        got += 1;
                    }
                }
            }
            assert_eq!(got, N as usize, "every topic's sample, after the tick");
            let _ = taken.send(());
            let stats = attached.stats();
            assert!(stats.event_wakeups + stats.ready_on_entry >= 1, "{stats:?}");
            sender.join().unwrap();
        }
        // a group cannot be waited on by topic: its subscribers have no listener
        let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
        let err = waiter.attach(&group[0].subscribers()[..3]).unwrap_err();
        assert!(err.to_string().contains("has no listener"), "{err}");
        drop(group);
        drop(node);
        let _ = remove_prefix_files(&prefix);
    }

    #[test]
    fn empty_subscriber_set_times_out_or_shuts_down() {
        let subs: [&dyn Waitable; 0] = [];
        let mut w =
            Waiter::new(WaitConfig::busy_poll().with_timeout(Duration::from_millis(5))).unwrap();
        let shutdown = Shutdown::new();
        assert_eq!(w.wait(&subs, &shutdown).unwrap(), WaitOutcome::Timeout);
        shutdown.request();
        assert_eq!(w.wait(&subs, &shutdown).unwrap(), WaitOutcome::Shutdown);
    }
}
