//! The estimator daemon's event loop: subscribe to each WEC's sensors, run its channels (one per
//! filter), publish estimates, their f_ex forecasts every `[forecast] every_samples` and a
//! status heartbeat, log a summary periodically.
//!
//! Per sample the loop takes the sample, runs the channel (input guard and filter step), stamps
//! and sends the estimate, and records the processing time in a fixed-bucket histogram: no
//! allocation, no lock, no log on that path.

use std::cell::{Cell, RefCell};
use std::rc::Rc;
use std::time::Duration;

use hdrhistogram::Histogram;
use wec_config::{EstimatorConfig, Wake, WecConfig};
use wec_messages::{
    ESTIMATES_TICK_SERVICE, Estimate as EstimateMsg, EstimatorStatus, ExcitationForecast,
    FARM_SENSORS_SERVICE, FilterKind, SENSORS_TICK_SERVICE, STATUS_CONVERGING, STATUS_RT_DEGRADED,
    STATUS_SHUTTING_DOWN, STATUS_STALE_INPUT, SensorSample, estimate_service,
    farm_estimate_service, forecast_service, sensors_service, status_service,
};
use wec_transport::{
    BatchPublisher, BatchSubscriber, Shutdown, TickGroup, TickNotifier, TopicPublisher,
    TopicSubscriber, WaitConfig, WaitMode, WaitOutcome, Waitable, Waiter, monotonic_ns, open_node,
};

use wec_filters::channel::{Channel, Counters};
use wec_filters::{ExcitationForecaster, Filter, StateEstimator};

/// Everything the daemon needs, resolved from the files and the command line.
#[derive(Debug, Clone)]
pub struct DaemonSettings {
    /// The WEC model (floater, sensors: the sensor period comes from here).
    pub wec: WecConfig,
    /// The estimator configuration (WEC ids, filters, wait mode, prefix, tuning).
    pub estimator: EstimatorConfig,
    /// Pin the event loop to this CPU.
    pub cpu: Option<usize>,
    /// Run the event loop under SCHED_FIFO at this priority.
    pub fifo_priority: Option<i32>,
}

/// What a run did, per channel, for the final log line and for tests.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// (WEC id, filter, counters) per channel.
    pub channels: Vec<(u32, FilterKind, Counters)>,
}

/// One channel's forecast publisher, its forecaster and its decimation.
struct ForecastOutput {
    /// Boxed, as [`Output`]'s publishers.
    publisher: Box<TopicPublisher<ExcitationForecast>>,
    /// `[forecast] method`, fed with every estimate of the channel.
    forecaster: ExcitationForecaster,
    every: u64,
    step_s: f64,
    count: usize,
    /// Estimates since the last forecast (starts at `every - 1`: the first estimate has one).
    since_last: u64,
    /// The topic had a subscriber at the last look ([`refresh_readers`]).
    read: bool,
}

impl ForecastOutput {
    /// Sends the forecast following `estimate` when one is due (the first estimate, then every
    /// `every`-th), written straight into the loaned sample.
    fn after(&mut self, channel: &Channel, estimate: &EstimateMsg) -> anyhow::Result<()> {
        self.forecaster.observe(
            estimate.seq,
            estimate.f_ex_n,
            estimate.var_f_ex_n2,
            estimate.flags,
        );
        self.since_last += 1;
        if self.since_last < self.every {
            return Ok(());
        }
        self.since_last = 0;
        // Nobody to read it: the forecaster has observed the estimate, the forecast is not
        // computed (with 1,000 WECs most forecast topics have no reader).
        if !self.read {
            return Ok(());
        }
        let (step_s, count) = (self.step_s, self.count);
        let forecaster = &mut self.forecaster;
        self.publisher.send_with(|slot| {
            channel.write_forecast_with(forecaster, estimate, step_s, count, slot);
            slot.send_time_ns = monotonic_ns();
        })?;
        Ok(())
    }
}

/// One filter of one WEC: its channel and what it publishes.
///
/// The publishers (3 kB each, iceoryx2's ports) are boxed, once, when the daemon starts: what
/// the per-sample path reads of a WEC (its filter, flags and counters) then sits in about 2 kB,
/// not 12, and a farm of 1,000 WECs walks 2 MB of them per period instead of 12 (each WEC was
/// on pages of its own, a cache and TLB miss per sample).
struct Output {
    channel: Channel,
    estimates: Box<TopicPublisher<EstimateMsg>>,
    /// The f_ex forecasts (`[forecast] enabled`).
    forecast: Option<ForecastOutput>,
    status: Box<TopicPublisher<EstimatorStatus>>,
    /// Receipt to estimate sent, ns, over the current status period.
    processing_ns: Processing,
    /// Received count at the last status message (for the input rate).
    received_at_last_status: u64,
    /// When the last status message went out (0: none yet; the interval then starts at the
    /// thread's start).
    last_status_ns: u64,
    /// Whether the last check found the input stale (a heartbeat goes out on the transition).
    reported_stale: bool,
    /// The estimate topic had a subscriber at the last look ([`refresh_readers`]): estimates go
    /// out on it only then.
    estimates_read: bool,
}

/// The outputs of one WEC (one per filter).
type WecOutputs = Vec<Output>;

/// Where a channel's heartbeat takes its processing percentiles from.
enum Processing {
    /// Its own estimates' times (tick and per-topic wake-ups).
    Own(Histogram<u32>),
    /// Its thread's farm batches, shared by every channel of the filter on the thread: all the
    /// estimates of a batch have the batch's receipt and send times, so one record per batch
    /// (weighted by its estimates) gives every WEC in it the same percentiles as records of its
    /// own would, without touching a histogram per WEC and batch (at 1,000 WECs, a cache miss
    /// per sample). Its heartbeats report the last whole status period's percentiles, read
    /// once when the period ends ([`SharedProcessing::roll`]), not once per WEC.
    Shared(Rc<SharedProcessing>),
}

/// A thread's farm batch processing times, for the heartbeats of all its channels of a filter.
struct SharedProcessing {
    /// The current status period's batches.
    histogram: RefCell<Histogram<u32>>,
    /// (p50, p99, max) in ns of the last whole status period (zeros before the first ends).
    last_period: Cell<(u64, u64, u64)>,
}

impl SharedProcessing {
    fn new() -> Rc<Self> {
        Rc::new(Self {
            histogram: RefCell::new(wec_process::latency::heartbeat_histogram()),
            last_period: Cell::new((0, 0, 0)),
        })
    }

    /// The status period ended: its percentiles are read once, for every channel's heartbeats
    /// of the next period, and the histogram starts again.
    fn roll(&self) {
        let mut h = self.histogram.borrow_mut();
        self.last_period.set(read_percentiles(&h));
        h.reset();
    }
}

/// (p50, p99, max) of `h` in ns; zeros when nothing was recorded.
fn read_percentiles(h: &Histogram<u32>) -> (u64, u64, u64) {
    if h.is_empty() {
        (0, 0, 0)
    } else {
        (h.value_at_quantile(0.5), h.value_at_quantile(0.99), h.max())
    }
}

impl Processing {
    /// (p50, p99, max) in ns; zeros when nothing was recorded.
    fn percentiles(&self) -> (u64, u64, u64) {
        match self {
            Processing::Own(h) => read_percentiles(h),
            Processing::Shared(shared) => shared.last_period.get(),
        }
    }
}

/// Runs the daemon until `shutdown` is requested: the WECs are split into `daemon.threads`
/// contiguous shares, each served by its own thread ([`serve_share`]: real-time setup, its own
/// node and topics, the event loop, a last heartbeat per channel); systemd hears READY once
/// every thread has opened its topics.
pub fn run(settings: &DaemonSettings, shutdown: &Shutdown) -> anyhow::Result<RunSummary> {
    let d = &settings.estimator.daemon;
    let shares = shares(&d.wecs, d.threads as usize);
    match wec_process::raise_open_file_limit() {
        Ok(limit) => tracing::debug!(limit, "open files"),
        Err(e) => tracing::warn!("keeping the open-file limit: {e}"),
    }
    tracing::info!(
        wecs = d.wecs.len(),
        threads = shares.len(),
        filters = ?d.filters,
        wait = d.wait.as_str(),
        wake = d.wake.as_str(),
        prefix = %d.ipc_prefix,
        topic_events = topic_events_enabled(settings),
        period_s = settings.wec.sensors.period_s,
        "estimator starting"
    );
    let (opened_tx, opened_rx) = std::sync::mpsc::channel::<()>();
    // Opening one thread at a time: each node's opening removes the stale files of dead nodes,
    // which two threads must not do at once, and the services open faster one after the other.
    let opening = std::sync::Mutex::new(());
    let results = std::thread::scope(|scope| {
        let handles: Vec<_> = shares
            .iter()
            .enumerate()
            .map(|(k, ids)| {
                let opened = opened_tx.clone();
                let opening = &opening;
                std::thread::Builder::new()
                    .name(format!("estimator-{k}"))
                    .spawn_scoped(scope, move || {
                        serve_share(settings, k, ids, shutdown, opening, opened)
                    })
            })
            .collect();
        drop(opened_tx);
        // Every thread has opened its topics (or failed, dropping its sender): systemd hears
        // READY once, the threads feed the watchdog from then on.
        let opened = opened_rx.iter().take(shares.len()).count();
        if opened == shares.len() {
            tracing::info!(threads = shares.len(), "estimator running");
            wec_process::systemd::ready(&format!(
                "serving {} WEC(s) on {} thread(s), {} filter(s) each, prefix {}",
                d.wecs.len(),
                shares.len(),
                d.filters.len(),
                d.ipc_prefix
            ));
        } else {
            // A thread failed to open: stop the others, report its error below.
            shutdown.request();
        }
        handles
            .into_iter()
            .map(|h| match h {
                Ok(h) => h
                    .join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("an estimator thread panicked"))),
                Err(e) => Err(anyhow::anyhow!("spawning an estimator thread: {e}")),
            })
            .collect::<Vec<_>>()
    });
    wec_process::systemd::stopping();
    let mut channels = Vec::with_capacity(d.wecs.len() * d.filters.len());
    let mut first_error = None;
    for r in results {
        match r {
            Ok(summary) => channels.extend(summary.channels),
            Err(e) => {
                shutdown.request();
                first_error.get_or_insert(e);
            }
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(RunSummary { channels }),
    }
}

/// Whether the estimate and status topics have their own event services
/// (`daemon.topic_events`, resolved for the daemon's number of WECs).
fn topic_events_enabled(settings: &DaemonSettings) -> bool {
    let d = &settings.estimator.daemon;
    d.topic_events.enabled_for(d.wecs.len())
}

/// An estimate or status publisher: with the topic's event service, or (`topic_events` off)
/// without, its readers then following the estimates tick.
fn open_output<T: wec_transport::Topic>(
    node: &wec_transport::IpcNode,
    service: &str,
    topic_events: bool,
) -> wec_transport::Result<TopicPublisher<T>> {
    if topic_events {
        TopicPublisher::open(node, service)
    } else {
        TopicPublisher::open_without_notifier(node, service)
    }
}

/// `wecs` split into `threads` contiguous shares of sizes differing by at most one.
fn shares(wecs: &[u32], threads: usize) -> Vec<&[u32]> {
    let threads = threads.clamp(1, wecs.len().max(1));
    let (base, extra) = (wecs.len() / threads, wecs.len() % threads);
    let mut out = Vec::with_capacity(threads);
    let mut at = 0;
    for k in 0..threads {
        let n = base + usize::from(k < extra);
        out.push(&wecs[at..at + n]);
        at += n;
    }
    out
}

/// One thread's share of the WECs: real-time setup (thread k pinned to `cpu + k`, or to CPU k
/// with several threads as `daemon.pin_threads` says), its own node and topics, the event loop
/// until shutdown, then a last heartbeat per channel.
fn serve_share(
    settings: &DaemonSettings,
    k: usize,
    ids: &[u32],
    shutdown: &Shutdown,
    opening: &std::sync::Mutex<()>,
    opened: std::sync::mpsc::Sender<()>,
) -> anyhow::Result<RunSummary> {
    let d = &settings.estimator.daemon;
    let cpus = wec_process::available_cpus();
    let threads = d.threads as usize;
    let cpu = match settings.cpu {
        Some(cpu) => Some(cpu + k),
        None if threads > 1 && d.pin_threads.pins(threads, cpus) => Some(k % cpus),
        None => None,
    };
    match cpu {
        Some(cpu) => tracing::info!(thread = k, cpu, "pinning the thread"),
        None if threads > 1 => tracing::info!(
            thread = k,
            pin_threads = d.pin_threads.as_str(),
            cpus,
            "thread unpinned"
        ),
        None => {}
    }
    let rt_degraded = realtime_setup(cpu, settings.fifo_priority);
    let status_flags = if rt_degraded { STATUS_RT_DEGRADED } else { 0 };
    let guard = opening.lock().unwrap_or_else(|e| e.into_inner());
    let name = if d.threads > 1 {
        format!("wec-estimator-{k}")
    } else {
        "wec-estimator".to_owned()
    };
    let node = open_node(&d.ipc_prefix, &name)?;
    let mut wecs = open_channels(settings, &node, ids)?;
    let ticks = TickNotifier::open(&node, ESTIMATES_TICK_SERVICE)?;
    let mut waiter = Waiter::new(wait_config(settings))?;
    let start_ns = monotonic_ns();
    let loop_ = Loop {
        settings,
        ticks: &ticks,
        shutdown,
        start_ns,
        status_flags,
        thread: k,
    };
    // Every topic is open: the next thread may open its own (one at a time: measured with
    // 1,000 WECs, two threads creating iceoryx2 services side by side took over ten times
    // longer than one after the other), and once all have, systemd hears READY.
    let serving = move || {
        drop(guard);
        let _ = opened.send(());
    };
    // Listeners attached once for the whole run, not per blocking wait (with many WECs the
    // per-wait attach and detach cost more than the wake-up).
    let stats = match d.wake {
        Wake::Tick => {
            let names: Vec<String> = ids.iter().map(|&id| sensors_service(id)).collect();
            let group = [
                TickGroup::<SensorSample>::open(&node, SENSORS_TICK_SERVICE, &names)
                    .map_err(|e| files_note(e.into(), |_| "opening the sensor topics".into()))?,
            ];
            let mut waiter = waiter.attach(&group)?;
            serving();
            let subs = group[0].subscribers();
            loop_.serve(&mut wecs, &mut waiter, |wecs| drain_topics(subs, wecs))?;
            waiter.stats()
        }
        Wake::PerTopic => {
            let sensors = ids
                .iter()
                .map(|&id| TopicSubscriber::<SensorSample>::open(&node, &sensors_service(id)))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| files_note(e.into(), |_| "opening the sensor topics".into()))?;
            let mut waiter = waiter.attach(&sensors)?;
            serving();
            loop_.serve(&mut wecs, &mut waiter, |wecs| drain_topics(&sensors, wecs))?;
            waiter.stats()
        }
        Wake::Farm => {
            let batch = [BatchSubscriber::<SensorSample>::open(
                &node,
                FARM_SENSORS_SERVICE,
                SENSORS_TICK_SERVICE,
            )?];
            let mut farm = Farm::open(&node, settings, k, ids)
                .map_err(|e| files_note(e, |_| "opening the farm's estimate batches".into()))?;
            farm.share_processing(&mut wecs);
            let mut waiter = waiter.attach(&batch)?;
            serving();
            loop_.serve(&mut wecs, &mut waiter, |wecs| {
                farm.drain(&batch[0], wecs, &ticks)
            })?;
            farm.log_counts();
            waiter.stats()
        }
    };
    let now = monotonic_ns();
    for out in wecs.iter_mut().flatten() {
        publish_status(
            out,
            now,
            start_ns,
            d.wait,
            status_flags | STATUS_SHUTTING_DOWN,
        )?;
    }
    ticks.notify()?;
    log_summary(&wecs, now);
    tracing::info!(thread = k, ?stats, "estimator thread stopped");
    Ok(RunSummary {
        channels: wecs
            .iter()
            .flatten()
            .map(|o| (o.channel.wec_id(), o.channel.kind(), *o.channel.counters()))
            .collect(),
    })
}

/// CPU pinning and SCHED_FIFO where asked for; true if either was refused (the daemon runs on,
/// degraded, and says so in its heartbeat).
fn realtime_setup(cpu: Option<usize>, fifo_priority: Option<i32>) -> bool {
    let mut rt_degraded = false;
    if let Some(cpu) = cpu
        && let Err(e) = wec_process::pin_to_cpu(cpu)
    {
        tracing::warn!("cannot pin to CPU {cpu}: {e}; running unpinned");
        rt_degraded = true;
    }
    if let Some(prio) = fifo_priority
        && let Err(e) = wec_process::set_sched_fifo(prio)
    {
        tracing::warn!("cannot use SCHED_FIFO priority {prio}: {e}; running SCHED_OTHER");
        rt_degraded = true;
    }
    rt_degraded
}

/// Per WEC of `ids` and filter, the channel and its estimate, forecast and status publishers.
fn open_channels(
    settings: &DaemonSettings,
    node: &wec_transport::IpcNode,
    ids: &[u32],
) -> anyhow::Result<Vec<WecOutputs>> {
    let est = &settings.estimator;
    let d = &est.daemon;
    let period_s = settings.wec.sensors.period_s;
    // The shipped floater's hydrodynamic table: the harmonic models' excitation coefficients.
    let hydro = wec_model::HydroTable::default();
    let topic_events = topic_events_enabled(settings);
    let mut wecs: Vec<WecOutputs> = Vec::with_capacity(ids.len());
    for (index, &id) in ids.iter().enumerate() {
        let mut outputs = Vec::with_capacity(d.filters.len());
        // The WECs opened so far hold their files while this one's error is explained.
        let explain = |e: anyhow::Error| out_of_files(e, id, index, ids.len());
        for &kind in &d.filters {
            let filter = Filter::new(kind, &settings.wec, &hydro, est.tuning(kind), period_s)?;
            outputs.push(Output {
                channel: Channel::new(id, filter, est.input.clone()),
                estimates: Box::new(
                    open_output(node, &estimate_service(id, kind), topic_events)
                        .map_err(|e| explain(e.into()))?,
                ),
                forecast: match &est.forecast {
                    f if f.enabled => Some(ForecastOutput {
                        publisher: Box::new(
                            TopicPublisher::open(node, &forecast_service(id, kind))
                                .map_err(|e| explain(e.into()))?,
                        ),
                        // The AR refits of a thread's channels spread over the refit
                        // period, not all on one sample (one WEC: phase 0, as ever).
                        forecaster: ExcitationForecaster::new(f, period_s)?
                            .with_refit_phase(wec_filters::refit_phase(index, ids.len())),
                        every: u64::from(f.every_samples),
                        step_s: f.horizon_step_s,
                        count: f.horizon_count(),
                        since_last: u64::from(f.every_samples) - 1,
                        read: true,
                    }),
                    _ => None,
                },
                status: Box::new(
                    open_output(node, &status_service(id, kind), topic_events)
                        .map_err(|e| explain(e.into()))?,
                ),
                processing_ns: Processing::Own(wec_process::latency::heartbeat_histogram()),
                received_at_last_status: 0,
                last_status_ns: 0,
                reported_stale: false,
                estimates_read: true,
            });
        }
        wecs.push(outputs);
    }
    Ok(wecs)
}

/// `e`, from opening WEC `id`'s topics (the `index`-th of `count` on this thread), with the
/// likely cause named when the process has run out of open files ([`files_note`]).
fn out_of_files(e: anyhow::Error, id: u32, index: usize, count: usize) -> anyhow::Error {
    let per_wec = |open: u64| {
        if index > 0 {
            format!(", about {} per WEC", open / index as u64)
        } else {
            String::new()
        }
    };
    files_note(e, |open| {
        format!(
            "opening WEC {id}'s topics ({} of {count} on this thread){}",
            index + 1,
            per_wec(open)
        )
    })
}

/// `e`, from opening iceoryx2 ports (`what`, given the files open), with the likely cause named
/// when the process has run out of open files: iceoryx2 reports the `EMFILE` of its `open`
/// only as an unknown or internal failure.
fn files_note(e: anyhow::Error, what: impl FnOnce(u64) -> String) -> anyhow::Error {
    match wec_process::open_files_exhausted() {
        Some((open, limit)) => e.context(format!(
            "{}: {open} files open of this process's limit of {limit} (RLIMIT_NOFILE): raise \
             the hard limit (`ulimit -Hn`, systemd `LimitNOFILE=`) or serve the WECs from more \
             than one daemon (README, \"A wave farm\", open files)",
            what(open)
        )),
        None => e,
    }
}

/// The wait: the configured mode at the sensor period, waking at least once per stale limit
/// even without input, so a silent publisher is reported stale within `stale_after_periods`
/// sensor periods, not at the next 1 s heartbeat.
fn wait_config(settings: &DaemonSettings) -> WaitConfig {
    let est = &settings.estimator;
    let d = &est.daemon;
    let period = Duration::from_secs_f64(settings.wec.sensors.period_s);
    let stale_after = period.mul_f64(est.input.stale_after_periods);
    let mut wait_cfg = WaitConfig::new(d.wait)
        .with_sample_period(period)
        .with_timeout(stale_after.clamp(Duration::from_millis(1), Duration::from_millis(100)));
    if d.wait == WaitMode::Predictive {
        let margin = Duration::from_secs_f64(d.predictive_margin_s);
        wait_cfg = wait_cfg.with_window(margin, margin.max(period / 4));
    }
    wait_cfg
}

/// What one thread's event loop works with.
struct Loop<'a> {
    settings: &'a DaemonSettings,
    /// Notified once per pass that published an estimate or heartbeats.
    ticks: &'a TickNotifier,
    shutdown: &'a Shutdown,
    start_ns: u64,
    status_flags: u32,
    thread: usize,
}

impl Loop<'_> {
    /// The event loop: wait, drain every WEC's sensors through its channels and publish the
    /// estimates, then one estimates tick (the farm's drain ticks after each batch itself);
    /// each channel's heartbeat once per status period, the channels' turns spread over the
    /// period (and at once when an input goes stale), each channel's summary log line once per
    /// log period, spread the same way, the systemd watchdog (thread 0). Returns when shutdown
    /// is requested.
    fn serve<W: Waitable>(
        &self,
        wecs: &mut [WecOutputs],
        waiter: &mut wec_transport::AttachedWaiter<'_, W>,
        mut drain: impl FnMut(&mut [WecOutputs]) -> anyhow::Result<Drained>,
    ) -> anyhow::Result<()> {
        let d = &self.settings.estimator.daemon;
        let start_ns = self.start_ns;
        let mut watchdog = wec_process::systemd::Watchdog::from_env(start_ns);
        let mut heartbeats =
            wec_process::Stagger::new(wecs.len(), (d.status_period_s * 1e9) as u64, start_ns);
        let mut summaries =
            wec_process::Stagger::new(wecs.len(), (d.log_period_s * 1e9) as u64, start_ns);
        let mut reader_cursor = 0;
        loop {
            if waiter.wait(self.shutdown)? == WaitOutcome::Shutdown {
                return Ok(());
            }
            refresh_readers(wecs, &mut reader_cursor);
            let drained = drain(wecs)?;
            if drained == Drained::Unannounced {
                self.ticks.notify()?;
            }
            let now = monotonic_ns();
            if self.thread == 0 {
                watchdog.feed(now);
            }
            let mut beat = false;
            // A channel whose input just went stale reports it at once, between heartbeats.
            for out in wecs.iter_mut().flatten() {
                let stale = out.channel.is_stale(now);
                if stale && !out.reported_stale {
                    publish_status(out, now, start_ns, d.wait, self.status_flags)?;
                    beat = true;
                }
                out.reported_stale = stale;
            }
            // The heartbeats due by now: with 1,000 WECs and a 1 s period, about one per pass
            // at 1 kHz, where all of them in one pass held that pass, and the batch behind it,
            // up for milliseconds once a second (the soak's e2e maximum of every second).
            let (due, new_period) = heartbeats.due(now);
            if new_period {
                roll_shared(wecs);
            }
            for out in wecs[due].iter_mut().flatten() {
                publish_status(out, now, start_ns, d.wait, self.status_flags)?;
                beat = true;
            }
            // Heartbeats wake the tick's readers too (the only wake-up a status reader gets
            // with `daemon.topic_events` off): by their own tick when the pass announced no
            // estimates, else by the next pass's.
            if beat && drained == Drained::Nothing {
                self.ticks.notify()?;
            }
            let (due, _) = summaries.due(now);
            log_summary(&wecs[due], now);
        }
    }
}

/// What a drain of the sensors did, for the pass's estimates tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Drained {
    /// No estimate was published.
    Nothing,
    /// Estimates were published and no tick has announced them yet.
    Unannounced,
    /// Estimates were published and announced (the farm's drain ticks after each batch).
    Announced,
}

/// Where a WEC id's samples go: a table indexed by id (`daemon.wecs` holds ids below 10,000,
/// so at most 10,000 slots). No hashing per sample, no allocation after start.
#[derive(Debug)]
struct Router(Vec<Option<(usize, usize)>>);

impl Router {
    fn new(places: Vec<(u32, (usize, usize))>) -> Self {
        let len = places
            .iter()
            .map(|&(id, _)| id as usize + 1)
            .max()
            .unwrap_or(0);
        let mut table = vec![None; len];
        for (id, place) in places {
            table[id as usize] = Some(place);
        }
        Router(table)
    }

    #[inline]
    fn get(&self, id: u32) -> Option<(usize, usize)> {
        self.0.get(id as usize).copied().flatten()
    }
}

/// One thread's side of the farm batches (`daemon.wake = "farm"`, `messages/README.md`, "Farm
/// batches"): where each WEC's sample goes, and per filter the batch publisher of the
/// estimates and the estimates of the batch being answered.
struct Farm {
    /// WEC id -> (thread serving it, its index in that thread's share), for every WEC of the
    /// daemon: a sample for another thread's WEC is that thread's, one for no WEC is counted.
    route: Router,
    thread: usize,
    /// Per filter of `daemon.filters`.
    outputs: Vec<FarmEstimates>,
    /// Batches taken, and their samples for no WEC of the daemon (counted by thread 0 only).
    batches: u64,
    /// Estimates ticks sent for batches answered: one per batch (a tick per pass would be
    /// fewer whenever a pass takes several).
    ticks_sent: u64,
    unknown_wec: u64,
    /// The counts are logged every `daemon.log_period_s` (checked once per pass).
    log_period_ns: u64,
    next_log_ns: u64,
}

struct FarmEstimates {
    publisher: BatchPublisher<EstimateMsg>,
    /// Receipt of a batch to its estimates' send, once per batch weighted by its estimates:
    /// the heartbeats' processing percentiles of every channel of this filter on the thread.
    processing_ns: Rc<SharedProcessing>,
    /// The estimates of the batch in hand.
    estimates: Vec<EstimateMsg>,
    /// Estimates beyond a batch's room (an input batch holding more than 64 samples beyond one
    /// per WEC): sent on their WEC's own topic only, and counted here.
    overflowed: u64,
}

impl Farm {
    fn open(
        node: &wec_transport::IpcNode,
        settings: &DaemonSettings,
        thread: usize,
        ids: &[u32],
    ) -> anyhow::Result<Self> {
        let d = &settings.estimator.daemon;
        let mut places = Vec::with_capacity(d.wecs.len());
        for (k, share) in shares(&d.wecs, d.threads as usize).iter().enumerate() {
            for (i, &id) in share.iter().enumerate() {
                places.push((id, (k, i)));
            }
        }
        let route = Router::new(places);
        // One estimate per WEC and batch, and room for a few duplicates (beyond: counted).
        let room = ids.len() + 64;
        let outputs = d
            .filters
            .iter()
            .map(|&kind| {
                Ok(FarmEstimates {
                    publisher: BatchPublisher::open(node, &farm_estimate_service(kind), room)?,
                    processing_ns: SharedProcessing::new(),
                    estimates: Vec::with_capacity(room),
                    overflowed: 0,
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(Self {
            route,
            thread,
            outputs,
            batches: 0,
            ticks_sent: 0,
            unknown_wec: 0,
            log_period_ns: (d.log_period_s * 1e9) as u64,
            next_log_ns: monotonic_ns() + (d.log_period_s * 1e9) as u64,
        })
    }

    /// Points every channel's heartbeat at its filter's batch processing histogram.
    fn share_processing(&self, wecs: &mut [WecOutputs]) {
        for outputs in wecs.iter_mut() {
            for (out, farm) in outputs.iter_mut().zip(&self.outputs) {
                out.processing_ns = Processing::Shared(Rc::clone(&farm.processing_ns));
            }
        }
    }

    /// Every queued batch: each of this thread's samples through its WEC's channels (the
    /// estimates also on each WEC's own topic while it has a subscriber), then that batch's
    /// estimates sent as one batch per filter and announced by an estimates tick at once
    /// ([`Drained::Announced`] if any was).
    ///
    /// A tick per batch, not per pass: after the thread was held off for a while, the pass
    /// works through every batch queued meanwhile, one period's work each, and a tick at the
    /// pass's end held every batch already answered back until the last (measured at 1,000
    /// WECs on one thread: estimate -> probe p99.9 25 to 54 ms). In steady state a pass takes
    /// one batch, so the readers see one tick per period as before.
    fn drain(
        &mut self,
        batch: &BatchSubscriber<SensorSample>,
        wecs: &mut [WecOutputs],
        ticks: &TickNotifier,
    ) -> anyhow::Result<Drained> {
        let mut drained = Drained::Nothing;
        loop {
            let mut failed = None;
            // A batch arrives whole: one receipt time for all its samples.
            let receive_ns = monotonic_ns();
            let taken = batch.recv_each(|sample| {
                if failed.is_some() {
                    return;
                }
                match self.route.get(sample.wec_id) {
                    Some((k, i)) if k == self.thread => {
                        if let Err(e) =
                            process_into_batch(sample, receive_ns, &mut wecs[i], &mut self.outputs)
                        {
                            failed = Some(e);
                        }
                    }
                    Some(_) => {}
                    None => self.unknown_wec += u64::from(self.thread == 0),
                }
            })?;
            if let Some(e) = failed {
                return Err(e);
            }
            if taken.is_none() {
                let now = monotonic_ns();
                if now >= self.next_log_ns {
                    self.log_counts();
                    self.next_log_ns = now + self.log_period_ns;
                }
                return Ok(drained);
            }
            self.batches += 1;
            let mut published = false;
            for out in self.outputs.iter_mut() {
                if out.estimates.is_empty() {
                    continue;
                }
                let mut send_ns = 0;
                out.publisher.send_with(out.estimates.len(), |j| {
                    if j == 0 {
                        send_ns = monotonic_ns();
                    }
                    let mut e = out.estimates[j];
                    e.send_time_ns = send_ns;
                    e
                })?;
                // Every estimate of the batch has its receipt time (`process_into_batch`).
                out.processing_ns
                    .histogram
                    .borrow_mut()
                    .saturating_record_n(
                        send_ns.saturating_sub(receive_ns).max(1),
                        u32::try_from(out.estimates.len()).unwrap_or(u32::MAX),
                    );
                out.estimates.clear();
                published = true;
            }
            if published {
                ticks.notify()?;
                self.ticks_sent += 1;
                drained = Drained::Announced;
            }
        }
    }

    fn log_counts(&self) {
        tracing::info!(
            thread = self.thread,
            batches = self.batches,
            ticks = self.ticks_sent,
            unknown_wec = self.unknown_wec,
            overflowed = self.outputs.iter().map(|o| o.overflowed).sum::<u64>(),
            "farm batches"
        );
    }
}

/// One sample of a farm batch through every channel of its WEC (`i` in the share): each
/// estimate queued for its filter's batch, sent on the WEC's own topic while it has a
/// subscriber, its forecast when due.
#[inline]
fn process_into_batch(
    sample: &SensorSample,
    receive_ns: u64,
    outputs: &mut [Output],
    batches: &mut [FarmEstimates],
) -> anyhow::Result<()> {
    for (out, batch) in outputs.iter_mut().zip(batches.iter_mut()) {
        if let Some(estimate) = out.channel.on_sample(sample, receive_ns) {
            if out.estimates_read {
                out.estimates.send_with(|slot| {
                    *slot = estimate;
                    slot.send_time_ns = monotonic_ns();
                })?;
            }
            if batch.estimates.len() < batch.estimates.capacity() {
                batch.estimates.push(estimate);
            } else {
                batch.overflowed += 1;
            }
            if let Some(f) = &mut out.forecast {
                f.after(&out.channel, &estimate)?;
            }
        }
    }
    Ok(())
}

/// Outputs whose readers are looked up per pass, round robin: all of them each pass up to
/// this many, else each within `outputs / READERS_PER_PASS` passes (at 1,000 WECs and 1 kHz,
/// 32 ms). Looking up a topic's subscribers reads its shared dynamic config, which costs as
/// much as a filter step: once per sample it was a fifth of the daemon's time at 1,000 WECs.
const READERS_PER_PASS: usize = 32;

/// Looks up whether the next [`READERS_PER_PASS`] outputs' estimate and forecast topics have
/// subscribers. An estimate or forecast nobody subscribes to is not sent (history 0: a later
/// subscriber would not receive it either); a new subscriber is seen within the round.
fn refresh_readers(wecs: &mut [WecOutputs], cursor: &mut usize) {
    let n = wecs.len();
    for _ in 0..READERS_PER_PASS.min(n) {
        *cursor = (*cursor + 1) % n;
        for out in &mut wecs[*cursor] {
            out.estimates_read = out.estimates.subscriber_count() > 0;
            if let Some(f) = &mut out.forecast {
                f.read = f.publisher.subscriber_count() > 0;
            }
        }
    }
}

/// Every queued sample of each WEC's own topic (`sensors[i]` feeds `wecs[i]`) through its
/// channels; the pass's tick announces what was published.
fn drain_topics(
    sensors: &[TopicSubscriber<SensorSample>],
    wecs: &mut [WecOutputs],
) -> anyhow::Result<Drained> {
    let mut published = false;
    for (sub, outputs) in sensors.iter().zip(wecs.iter_mut()) {
        while let Some(sample) = sub.try_recv()? {
            published |= process(&sample, outputs)?;
        }
    }
    Ok(if published {
        Drained::Unannounced
    } else {
        Drained::Nothing
    })
}

/// One sample through every channel of its WEC: the estimate sent (and its forecast when
/// due), the processing time recorded. True if an estimate was published.
#[inline]
fn process(sample: &SensorSample, outputs: &mut [Output]) -> anyhow::Result<bool> {
    let receive_ns = monotonic_ns();
    let mut published = false;
    for out in outputs.iter_mut() {
        if let Some(estimate) = out.channel.on_sample(sample, receive_ns) {
            // The heartbeat's processing percentiles are of exactly what a client reads on
            // each estimate: send_time_ns - receive_time_ns (not the publish and the
            // notification after the stamp).
            let mut send_ns = receive_ns;
            if out.estimates_read {
                out.estimates.send_with(|slot| {
                    *slot = estimate;
                    send_ns = monotonic_ns();
                    slot.send_time_ns = send_ns;
                })?;
            } else {
                // Nobody reads this WEC's topic (history 0: a later subscriber would not get
                // it either); the estimate counts as published and its time as if sent.
                send_ns = monotonic_ns();
            }
            if let Processing::Own(h) = &mut out.processing_ns {
                h.saturating_record(send_ns.saturating_sub(receive_ns).max(1));
            }
            // After the estimate (its latency is not the forecast's).
            if let Some(f) = &mut out.forecast {
                f.after(&out.channel, &estimate)?;
            }
            published = true;
        }
    }
    Ok(published)
}

/// One channel's heartbeat, covering the time since its last (since `start_ns` for its first).
fn publish_status(
    out: &mut Output,
    now: u64,
    start_ns: u64,
    mode: WaitMode,
    base_flags: u32,
) -> anyhow::Result<()> {
    let since_ns = if out.last_status_ns == 0 {
        start_ns
    } else {
        out.last_status_ns
    };
    let elapsed_s = now.saturating_sub(since_ns) as f64 * 1e-9;
    let ch = &out.channel;
    let c = *ch.counters();
    let mut flags = base_flags;
    if ch.is_stale(now) || ch.last_receive_ns().is_none() {
        flags |= STATUS_STALE_INPUT;
    }
    if ch.is_converging() {
        flags |= STATUS_CONVERGING;
    }
    let (p50, p99, max) = out.processing_ns.percentiles();
    let status = EstimatorStatus {
        send_time_ns: 0,
        uptime_ns: now.saturating_sub(start_ns),
        received: c.received,
        used: c.used,
        rejected: c.rejected,
        dropped: c.dropped,
        gap_filled: c.gap_filled,
        gated: c.gated,
        resets: c.resets,
        published: c.published,
        last_seq: ch.last_seq().unwrap_or(0),
        last_sample_age_ns: ch
            .last_receive_ns()
            .map_or(u64::MAX, |t| now.saturating_sub(t)),
        proc_p50_ns: p50,
        proc_p99_ns: p99,
        proc_max_ns: max,
        input_rate_hz: (c.received - out.received_at_last_status) as f64 / elapsed_s.max(1e-9),
        wec_id: ch.wec_id(),
        filter_kind: ch.kind().as_u32(),
        flags,
        wait_mode: mode.as_u32(),
        sample_period_ns: (out.channel.filter().sample_period_s() * 1e9).round() as u64,
    };
    out.status.send_with(|slot| {
        *slot = status;
        slot.send_time_ns = monotonic_ns();
    })?;
    out.received_at_last_status = c.received;
    out.last_status_ns = now;
    // A shared histogram is read and cleared once per status period (`roll_shared`).
    if let Processing::Own(h) = &mut out.processing_ns {
        h.reset();
    }
    Ok(())
}

/// A status period ended: the farm batches' shared processing histograms are read for the
/// next period's heartbeats and cleared (every channel of a filter on a thread shares one: the
/// first WEC's outputs reach them all).
fn roll_shared(wecs: &[WecOutputs]) {
    for out in wecs.first().into_iter().flatten() {
        if let Processing::Shared(shared) = &out.processing_ns {
            shared.roll();
        }
    }
}

fn log_summary(wecs: &[WecOutputs], now: u64) {
    for out in wecs.iter().flatten() {
        let ch = &out.channel;
        let c = ch.counters();
        tracing::info!(
            wec = ch.wec_id(),
            filter = ch.kind().as_str(),
            received = c.received,
            used = c.used,
            rejected = c.rejected,
            dropped = c.dropped,
            gap_filled = c.gap_filled,
            gated = c.gated,
            resets = c.resets,
            published = c.published,
            stale = ch.is_stale(now),
            // the online estimates of docs/model.md section 9.9 (1: as configured)
            noise_scale = ch.filter().noise_scale(),
            friction_scale = ?ch.filter().friction_scale().map(|(scale, _)| scale),
            "summary"
        );
    }
}
