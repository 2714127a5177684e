//! `wec-gateway bench`: the latency one gateway hop adds, and the throughput, at N WECs.
//!
//! Two deployments on this machine (two iceoryx2 prefixes) stand for two hosts: deployment A
//! runs an exporting gateway listening on `tcp/127.0.0.1:<port>`, deployment B an importing
//! one connecting to it (both are this binary's `run`, as separate processes). The bench
//! publishes `Estimate`s for N WECs at a fixed rate in A, stamping `send_time_ns`
//! (`CLOCK_MONOTONIC`) at the send, and subscribes to them in A (direct, the iceoryx2 floor)
//! and in B (through the hop). Both receivers compute `now - send_time_ns` on the same clock;
//! the difference of their percentiles is what the hop (export gateway, Zenoh over TCP,
//! import gateway) adds. Losses are counted per WEC from the sequence numbers of the
//! measured window.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hdrhistogram::Histogram;
use wec_messages::{Estimate, FilterKind, estimate_service};
use wec_process::cli;
use wec_process::latency::{Percentiles, latency_histogram};
use wec_process::supervise::Child;
use wec_transport::{
    MAX_WAIT_SUBSCRIBERS, Shutdown, TopicPublisher, TopicSubscriber, WaitConfig, Waiter,
    monotonic_ns, open_node, sleep_until_monotonic_ns,
};

/// `wec-gateway bench` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// WECs (one estimate topic each), at most 256.
    #[arg(long, default_value_t = 100)]
    pub wecs: u32,
    /// Estimates per second per WEC.
    #[arg(long, default_value = "1000", value_parser = cli::positive_number)]
    pub rate_hz: f64,
    /// Seconds measured, after the warm-up.
    #[arg(long, default_value = "5", value_parser = cli::positive_seconds)]
    pub duration: Duration,
    /// Seconds published before the measurement (the gateways connect and discover).
    #[arg(long, default_value = "3", value_parser = cli::positive_seconds)]
    pub warmup: Duration,
    /// Run the exporting gateway with --express (no batching in Zenoh).
    #[arg(long)]
    pub express: bool,
    /// TCP port of the exporting gateway on 127.0.0.1 (0: a free one).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
}

/// What one receiver saw of the measured window.
#[derive(Debug)]
struct Received {
    latency: Histogram<u64>,
    /// Per WEC: samples of the window received.
    in_window: Vec<u64>,
}

fn free_port() -> anyhow::Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free TCP port")?;
    Ok(l.local_addr()?.port())
}

fn receive(
    prefix: &str,
    wecs: u32,
    window: Arc<(AtomicBool, std::sync::Mutex<(u64, u64)>)>,
    stop: Shutdown,
    ready: std::sync::mpsc::Sender<()>,
) -> anyhow::Result<Received> {
    let node = open_node(prefix, "wec-gateway-bench-rx")?;
    let subs = (0..wecs)
        .map(|id| TopicSubscriber::<Estimate>::open(&node, &estimate_service(id, FilterKind::Ekf)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut waiter = Waiter::new(WaitConfig::event().with_timeout(Duration::from_millis(50)))?;
    let mut waiter = waiter.attach(&subs)?;
    let mut latency = latency_histogram();
    let mut in_window = vec![0u64; wecs as usize];
    let _ = ready.send(());
    while !stop.requested() {
        waiter.wait(&stop)?;
        let now_measuring = window.0.load(Ordering::Relaxed);
        let (k0, k1) = *window.1.lock().unwrap_or_else(|p| p.into_inner());
        for (i, sub) in subs.iter().enumerate() {
            while let Some(e) = sub.try_recv()? {
                let now = monotonic_ns();
                if now_measuring && e.seq >= k0 && e.seq < k1 {
                    latency.saturating_record(now.saturating_sub(e.send_time_ns).max(1));
                    in_window[i] += 1;
                }
            }
        }
    }
    Ok(Received { latency, in_window })
}

/// Runs the bench and prints its report on stdout.
pub fn run_bench(args: &BenchArgs) -> anyhow::Result<()> {
    if args.wecs == 0 || args.wecs as usize > MAX_WAIT_SUBSCRIBERS {
        bail!("--wecs {}: must be 1 ..= {MAX_WAIT_SUBSCRIBERS}", args.wecs);
    }
    let shutdown = Shutdown::install()?;
    let pid = std::process::id();
    let (pa, pb) = (format!("wgb{pid}a_"), format!("wgb{pid}b_"));
    let port = if args.port == 0 {
        free_port()?
    } else {
        args.port
    };
    let dir = std::env::temp_dir().join(format!("wec-gateway-bench-{pid}"));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let exe = std::env::current_exe().context("locating wec-gateway")?;
    let ids = format!("..{}", args.wecs);
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let express = args.express;
    let gateway = |label: &str, prefix: &str, route: [&str; 2], ep: [&str; 2]| {
        let mut cmd = std::process::Command::new(&exe);
        cmd.args(["run", "--prefix", prefix, "--wec-ids", &ids]);
        cmd.args(route).args(ep);
        if express && label == "export" {
            cmd.arg("--express");
        }
        Child::start(label, cmd, &dir).with_context(|| format!("starting the {label} gateway"))
    };
    let pattern = "wec/*/estimate/ekf";
    let mut export = gateway(
        "export",
        &pa,
        ["--export", pattern],
        ["--listen", &endpoint],
    )?;
    let mut import = gateway(
        "import",
        &pb,
        ["--import", pattern],
        ["--connect", &endpoint],
    )?;

    let window = Arc::new((AtomicBool::new(false), std::sync::Mutex::new((0u64, 0u64))));
    let stop_rx = Shutdown::new();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let spawn_rx = |prefix: String| {
        let (w, s, r) = (window.clone(), stop_rx.clone(), ready_tx.clone());
        let wecs = args.wecs;
        std::thread::spawn(move || receive(&prefix, wecs, w, s, r))
    };
    let direct = spawn_rx(pa.clone());
    let hop = spawn_rx(pb.clone());
    for _ in 0..2 {
        ready_rx
            .recv_timeout(Duration::from_secs(30))
            .context("a receiver did not start")?;
    }

    let node = open_node(&pa, "wec-gateway-bench-tx")?;
    let pubs = (0..args.wecs)
        .map(|id| TopicPublisher::<Estimate>::open(&node, &estimate_service(id, FilterKind::Ekf)))
        .collect::<Result<Vec<_>, _>>()?;
    let period_ns = (1e9 / args.rate_hz).round().max(1.0) as u64;
    let warm = (args.warmup.as_secs_f64() * args.rate_hz).ceil() as u64;
    let measured = (args.duration.as_secs_f64() * args.rate_hz).ceil() as u64;
    *window.1.lock().unwrap_or_else(|p| p.into_inner()) = (warm, warm + measured);
    let start = monotonic_ns() + 10_000_000;
    let mut measure_start = Instant::now();
    let mut late_ticks = 0u64;
    for k in 0..warm + measured {
        if shutdown.requested() {
            break;
        }
        if k == warm {
            for g in [&mut export, &mut import] {
                if !g.running() {
                    stop_rx.request();
                    bail!("the {} gateway exited: {}", g.label(), g.log_tail(5));
                }
            }
            window.0.store(true, Ordering::Relaxed);
            measure_start = Instant::now();
        }
        let due = start + k * period_ns;
        if monotonic_ns() > due + period_ns {
            late_ticks += 1;
        }
        sleep_until_monotonic_ns(due);
        for (id, p) in pubs.iter().enumerate() {
            p.send_with(|e| {
                e.seq = k;
                e.sample_time_ns = k * period_ns;
                e.wec_id = id as u32;
                e.filter_kind = FilterKind::Ekf.as_u32();
                e.send_time_ns = monotonic_ns();
            })?;
        }
    }
    let measured_s = measure_start.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(1000));
    stop_rx.request();
    let direct = direct
        .join()
        .map_err(|_| anyhow::anyhow!("receiver panicked"))??;
    let hop = hop
        .join()
        .map_err(|_| anyhow::anyhow!("receiver panicked"))??;
    drop(pubs);
    drop(node);
    let grace = Duration::from_secs(10);
    // both at once: an exporter blocked on a congested link waits for the importer to drain
    export.signal(libc::SIGTERM);
    import.signal(libc::SIGTERM);
    let (se, si) = (export.stop(grace), import.stop(grace));
    let summary = |c: &Child| {
        c.out_text()
            .lines()
            .find_map(|l| l.strip_prefix("wec-gateway summary: ").map(str::to_owned))
            .unwrap_or_else(|| format!("(no summary; log: {})", c.log_tail(5)))
    };
    let (sum_e, sum_i) = (summary(&export), summary(&import));
    for p in [&pa, &pb] {
        let _ = wec_transport::cleanup_dead_nodes(p);
        let _ = wec_transport::remove_prefix_files(p);
    }
    if se.clean() && si.clean() {
        let _ = std::fs::remove_dir_all(&dir);
    }

    let expected = measured * u64::from(args.wecs);
    let got = |r: &Received| r.in_window.iter().sum::<u64>();
    let (pd, ph) = (
        Percentiles::of_ns(&direct.latency),
        Percentiles::of_ns(&hop.latency),
    );
    println!(
        "wec-gateway bench: {} WECs x {} Hz = {:.0} estimates/s, {:.1} s measured after {:.1} s \
         warm-up; gateways over {endpoint} (scouting off, {}); {} publisher ticks late",
        args.wecs,
        args.rate_hz,
        f64::from(args.wecs) * args.rate_hz,
        args.duration.as_secs_f64(),
        args.warmup.as_secs_f64(),
        if args.express { "express" } else { "batched" },
        late_ticks,
    );
    println!(
        "direct iceoryx2 (A -> A):        received {}/{expected}, latency p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
        got(&direct),
        pd.p50,
        pd.p99,
        pd.p999,
        pd.max
    );
    println!(
        "through the gateway hop (A -> B): received {}/{expected} (lost {}), latency p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
        got(&hop),
        expected.saturating_sub(got(&hop)),
        ph.p50,
        ph.p99,
        ph.p999,
        ph.max
    );
    println!(
        "added by one gateway hop:        p50 {:+.1} us, p99 {:+.1} us",
        ph.p50 - pd.p50,
        ph.p99 - pd.p99
    );
    println!(
        "throughput through the hop:      {:.0} estimates/s ({:.2} MB/s of 136-byte frames)",
        got(&hop) as f64 / measured_s,
        got(&hop) as f64 * 136.0 / measured_s / 1e6
    );
    println!("export gateway: {} ({})", sum_e, se.describe());
    println!("import gateway: {} ({})", sum_i, si.describe());
    Ok(())
}
