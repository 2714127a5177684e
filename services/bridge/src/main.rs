//! `wec-bridge`: publishes sensor samples from a data-acquisition box (UDP) or a CSV file.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, anyhow};
use clap::{Parser, Subcommand};
use wec_bridge::{
    DATAGRAM_LEN, ManyWecs, Pace, ReplayConfig, ReplaySummary, SubscriberWait, UdpConfig, WecSet,
    WecsOutput, replay, replay_wecs, run_udp, run_udp_wecs, sleep_until_or_shutdown,
    wait_for_subscribers,
};
use wec_formats::SensorsCsvReader;
use wec_messages::{FARM_SENSORS_SERVICE, SENSORS_TICK_SERVICE, SensorSample, sensors_service};
use wec_process::CommonArgs;
use wec_process::cli::{self, Failure};
use wec_transport::{
    BatchPublisher, Shutdown, TickNotifier, TopicPublisher, duration_ns, monotonic_ns, open_node,
};

/// wec-bridge: the hardware bridge. Publishes SensorSample on wec/{id}/sensors, from a data-acquisition box
/// over UDP or from a sensors CSV file.
///
/// Exit codes: 0 done (end of file, or SIGINT/SIGTERM), 1 runtime failure, 2 bad arguments or
/// unreadable input file. Logs go to stderr (RUST_LOG sets the level); summaries to stdout.
#[derive(Debug, Parser)]
#[command(name = "wec-bridge", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Replay a sensors CSV (`t_s,z_m,f_em_n[,seq]`), then exit 0.
    ///
    /// seq comes from the file's seq column, or is the row index if the file has none;
    /// sample_time_ns = round(t_s * 1e9). Rows that do not parse are skipped with a warning
    /// naming their line, counted, and never published. Validity flags are set from the
    /// finiteness of z_m and f_em_n.
    ///
    /// Many WECs (--wec-file ID=FILE, once per WEC): the files side by side, row k of every file
    /// in one round (with --farm one batch on wec/farm/sensors, else each on its WEC's topic),
    /// then one wec/tick/sensors notification.
    Csv(CsvArgs),
    /// Receive one 40-byte datagram per sample and publish it, until SIGINT/SIGTERM.
    ///
    /// Datagram, little-endian: magic u32 "WEC1" (0x31434557), wec_id u32, seq u64,
    /// sample_time_ns u64, z_m f64, f_em_n f64. Truncated, oversized, bad-magic and
    /// other-WEC datagrams are counted and dropped; non-finite values are published with
    /// their validity flag cleared. Counters are logged every 10 s and at exit.
    ///
    /// One WEC (--wec ID): each sample on wec/{ID}/sensors, the sensors tick after each. Many
    /// WECs (--wec-ids SET): after each wake-up the bridge also takes every datagram already
    /// queued, publishes them (each on its WEC's wec/{id}/sensors, or with --farm as one batch
    /// on wec/farm/sensors) and notifies wec/tick/sensors once.
    Udp(UdpArgs),
}

#[derive(Debug, clap::Args)]
struct CsvArgs {
    #[command(flatten)]
    common: CommonArgs,

    /// The sensors CSV to replay (one WEC, --wec).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "wec_files",
        conflicts_with = "wec_files"
    )]
    file: Option<PathBuf>,

    /// Replay many WECs, one sensors CSV each, as ID=FILE; repeat it (`--wec-file 0=a.csv
    /// --wec-file 1=b.csv`). Round k publishes row k of every file that has one (each sample
    /// with its own seq and time stamp), then notifies wec/tick/sensors once; files of
    /// different lengths end at their own last row.
    #[arg(
        long = "wec-file",
        value_name = "ID=FILE",
        value_parser = parse_wec_file,
        conflicts_with = "wec"
    )]
    wec_files: Vec<(u32, PathBuf)>,

    /// With --wec-file: each round as one farm batch on wec/farm/sensors (for an estimator
    /// started with `--wake farm`), instead of each sample on its WEC's wec/{id}/sensors.
    #[arg(long)]
    farm: bool,

    /// `file`: publish at the file's time stamps (absolute deadlines, no drift); `max`: as
    /// fast as allowed by --max-rate.
    #[arg(long, value_enum, default_value_t = Pace::File)]
    pace: Pace,

    /// Average rate of --pace max, samples/s per WEC (bursts of 64): keep it below what the
    /// slowest subscriber can take, or its queue overflows and drops the oldest samples.
    #[arg(long, value_name = "HZ", default_value = "20000", value_parser = cli::positive_number)]
    max_rate: f64,

    /// WEC id of the published samples.
    #[arg(long, default_value_t = 0, value_name = "ID")]
    wec: u32,

    /// Before the first sample, wait until the sensors service has at least N subscribers
    /// (with --wec-file: the farm batch's service, or every WEC's), 0: do not wait, so the
    /// replay does not start into the void.
    #[arg(long, default_value_t = 1, value_name = "N")]
    wait_subscribers: usize,

    /// Longest wait for --wait-subscribers, seconds; exit 1 if they do not appear.
    #[arg(long, value_name = "S", default_value = "10", value_parser = cli::positive_seconds)]
    wait_timeout: Duration,

    /// Sleep this long before the first sample (after the subscriber wait), seconds: gives
    /// subscribers that are not counted (or --wait-subscribers 0) time to start.
    #[arg(long, value_name = "S", default_value = "0", value_parser = cli::non_negative_seconds)]
    start_delay: Duration,

    /// Keep the publisher alive this long after the last row, seconds, before exiting. A
    /// subscriber maps the bridge's shared memory at its first receive after the bridge
    /// appeared; samples it has not mapped yet are lost if the bridge is already gone.
    #[arg(long, value_name = "S", default_value = "0.5", value_parser = cli::non_negative_seconds)]
    linger: Duration,
}

#[derive(Debug, clap::Args)]
struct UdpArgs {
    #[command(flatten)]
    common: CommonArgs,

    /// Address and port to receive datagrams on, e.g. 0.0.0.0:5005.
    #[arg(long, value_name = "ADDR")]
    listen: SocketAddr,

    /// WEC id: datagrams carrying another id are dropped and counted.
    #[arg(
        long,
        default_value_t = 0,
        value_name = "ID",
        conflicts_with = "wec_ids"
    )]
    wec: u32,

    /// Serve many WECs: a list (`0,3,7`), a range (`0..100`, ids 0 to 99) or a count (`..100`),
    /// at most 10000 distinct ids. Datagrams of other ids are dropped and counted; sequence
    /// numbers are checked per WEC.
    #[arg(long, visible_alias = "wecs", value_name = "SET")]
    wec_ids: Option<WecSet>,

    /// Send farm batches: the samples of each wake-up as one sample of `[SensorSample]` on
    /// wec/farm/sensors (sized once for the WECs served), instead of one sample per WEC on
    /// wec/{id}/sensors; for an estimator started with `--wake farm`.
    #[arg(long)]
    farm: bool,

    /// Ask for a socket receive buffer of this many bytes (SO_RCVBUF), for a farm whose
    /// datagrams must wait while the bridge is descheduled (the default holds about 200).
    /// Linux caps it at net.core.rmem_max; the size obtained is logged, with a warning if it
    /// is less.
    #[arg(long, value_name = "BYTES", value_parser = clap::value_parser!(u32).range(1..=i64::from(i32::MAX)))]
    recv_buffer: Option<u32>,

    /// Sample period of the acquisition box, seconds (for the rate report, and to log a
    /// silence of 10 periods).
    #[arg(long, value_name = "S", value_parser = cli::positive_seconds)]
    period: Duration,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Csv(args) => {
            args.common.init_logging();
            run_csv(args)
        }
        Command::Udp(args) => {
            args.common.init_logging();
            run_udp_bridge(args)
        }
    };
    cli::exit_code(result)
}

/// `ID=FILE` of `--wec-file`.
fn parse_wec_file(text: &str) -> Result<(u32, PathBuf), String> {
    let (id, path) = text
        .split_once('=')
        .ok_or_else(|| format!("`{text}`: expected ID=FILE, e.g. 3=buoy3.csv"))?;
    let id = id
        .trim()
        .parse::<u32>()
        .map_err(|e| format!("`{text}`: WEC id `{id}`: {e}"))?;
    if path.is_empty() {
        return Err(format!("`{text}`: no file after `=`"));
    }
    Ok((id, PathBuf::from(path)))
}

/// Waits for `--wait-subscribers` on `count` (the subscribers there are now); `Ok(false)`:
/// shutdown was requested.
fn wait_subscribers(
    args: &CsvArgs,
    service: &str,
    count: impl Fn() -> usize,
    shutdown: &Shutdown,
) -> Result<bool, Failure> {
    if args.wait_subscribers == 0 {
        return Ok(true);
    }
    tracing::info!(
        service,
        n = args.wait_subscribers,
        "waiting for subscribers (at most {:?})",
        args.wait_timeout
    );
    match wait_for_subscribers(count, args.wait_subscribers, args.wait_timeout, shutdown) {
        SubscriberWait::Ready(n) => {
            tracing::info!(service, subscribers = n, "subscribed");
            Ok(true)
        }
        SubscriberWait::Shutdown => Ok(false),
        SubscriberWait::TimedOut(n) => Err(Failure::Runtime(anyhow!(
            "`{service}` has {n} subscriber(s) after {:?}, {} requested: nothing \
             published (start the subscribers first, or lower --wait-subscribers)",
            args.wait_timeout,
            args.wait_subscribers
        ))),
    }
}

/// ` (lines 3, 7, ...)` for the malformed rows of a replay, or nothing.
fn malformed_note(summary: &ReplaySummary) -> String {
    if summary.malformed == 0 {
        return String::new();
    }
    let lines: Vec<String> = summary
        .malformed_lines
        .iter()
        .map(|l| l.to_string())
        .collect();
    let more = if summary.malformed > lines.len() as u64 {
        ", ..."
    } else {
        ""
    };
    format!(" (lines {}{more})", lines.join(", "))
}

/// Where a bridge of many WECs publishes: the farm batch publisher, or one topic per WEC.
type WecsPublishers = (
    Option<BatchPublisher<SensorSample>>,
    Vec<TopicPublisher<SensorSample>>,
);

/// The farm batch publisher (`--farm`) or one topic per WEC, for a bridge of many WECs.
fn open_wecs_output(
    node: &wec_transport::Node<wec_transport::ipc::Service>,
    wecs: &WecSet,
    farm: bool,
) -> Result<WecsPublishers, Failure> {
    if farm {
        let batches = BatchPublisher::<SensorSample>::open(node, FARM_SENSORS_SERVICE, wecs.len())
            .with_context(|| format!("a farm batch publisher for {} WECs", wecs.len()))?;
        return Ok((Some(batches), Vec::new()));
    }
    // A topic and its notifier per WEC: several open files each.
    if let Err(e) = wec_process::raise_open_file_limit() {
        tracing::warn!("keeping the open-file limit: {e}");
    }
    let topics = wecs
        .ids()
        .iter()
        .map(|&id| TopicPublisher::<SensorSample>::open(node, &sensors_service(id)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((None, topics))
}

/// `csv --wec-file ID=FILE ...`: the files of many WECs, row by row.
fn run_csv_many(args: &CsvArgs) -> Result<(), Failure> {
    let ids: Vec<String> = args
        .wec_files
        .iter()
        .map(|(id, _)| id.to_string())
        .collect();
    let wecs = WecSet::parse(&ids.join(","))
        .map_err(|e| Failure::Usage(anyhow!("--wec-file ids: {e}")))?;
    let mut files = args
        .wec_files
        .iter()
        .map(|(_, path)| SensorsCsvReader::open(path))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Failure::Usage(e.into()))?;
    let shutdown = Shutdown::install()?;
    let mode = if args.farm { "farm" } else { "topics" };
    let node = open_node(&args.common.prefix, &format!("wec-bridge-csv-{mode}"))?;
    let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE)?;
    let (farm, topics) = open_wecs_output(&node, &wecs, args.farm)?;
    let (output, service) = match &farm {
        Some(batches) => (WecsOutput::Farm(batches), FARM_SENSORS_SERVICE.to_string()),
        None => (WecsOutput::Topics(&topics), "wec/{id}/sensors".to_string()),
    };
    let mut sink = ManyWecs::new(&wecs, output, &tick)?;
    if !wait_subscribers(args, &service, || sink.subscriber_count(), &shutdown)? {
        return Ok(());
    }
    if !sleep_until_or_shutdown(
        monotonic_ns().saturating_add(duration_ns(args.start_delay)),
        &shutdown,
    ) {
        return Ok(());
    }
    tracing::info!(wecs = %wecs, service, pace = ?args.pace, "replaying {} files", files.len());
    let summary = replay_wecs(&mut files, &mut sink, args.pace, args.max_rate, &shutdown)
        .context("replaying the --wec-file files")?;
    let end = if summary.interrupted {
        "stopped by signal"
    } else {
        "end of the files"
    };
    tracing::info!(
        rounds = summary.rounds,
        published = summary.published,
        malformed = summary.malformed,
        time_backwards = summary.time_backwards,
        elapsed_s = summary.elapsed.as_secs_f64(),
        "replay finished: {end}"
    );
    println!(
        "wec-bridge csv: {} of {} rows of {} WECs published in {} rounds ({} farm batches) on \
         `{service}` in {:.3} s, {} malformed skipped{}, {} time stamps backwards, {} with \
         invalid z, {} with invalid f_em; {end}",
        summary.published,
        summary.rows,
        wecs.len(),
        summary.rounds,
        sink.batches(),
        summary.elapsed.as_secs_f64(),
        summary.malformed,
        malformed_note(&summary),
        summary.time_backwards,
        summary.z_invalid,
        summary.f_em_invalid,
    );
    if summary.published > 0 && !summary.interrupted {
        sleep_until_or_shutdown(
            monotonic_ns().saturating_add(duration_ns(args.linger)),
            &shutdown,
        );
    }
    Ok(())
}

fn run_csv(args: &CsvArgs) -> Result<(), Failure> {
    if !args.wec_files.is_empty() {
        return run_csv_many(args);
    }
    if args.farm {
        return Err(Failure::Usage(anyhow!(
            "--farm replays the files of many WECs: give each as --wec-file ID=FILE, not --file"
        )));
    }
    let Some(file) = &args.file else {
        return Err(Failure::Usage(anyhow!(
            "give --file FILE or --wec-file ID=FILE"
        )));
    };
    let shutdown = Shutdown::install()?;
    let mut rows = SensorsCsvReader::open(file).map_err(|e| Failure::Usage(e.into()))?;
    let service = sensors_service(args.wec);
    let node = open_node(&args.common.prefix, &format!("wec-bridge-csv-{}", args.wec))?;
    // One WEC per bridge: the sensors' tick follows every sample.
    let publisher = TopicPublisher::<SensorSample>::open(&node, &service)?
        .with_tick(&node, SENSORS_TICK_SERVICE)?;

    if !wait_subscribers(args, &service, || publisher.subscriber_count(), &shutdown)? {
        return Ok(());
    }
    if !sleep_until_or_shutdown(
        monotonic_ns().saturating_add(duration_ns(args.start_delay)),
        &shutdown,
    ) {
        return Ok(());
    }

    let config = ReplayConfig {
        wec_id: args.wec,
        pace: args.pace,
        max_rate_hz: args.max_rate,
    };
    tracing::info!(
        file = %file.display(),
        service,
        pace = ?args.pace,
        seq_column = rows.has_seq(),
        "replaying"
    );
    let summary = replay(&mut rows, &publisher, &config, &shutdown)
        .with_context(|| format!("replaying {}", file.display()))?;
    let malformed_lines = malformed_note(&summary);
    let rate = summary.published as f64 / summary.elapsed.as_secs_f64().max(1e-9);
    let end = if summary.interrupted {
        "stopped by signal"
    } else {
        "end of file"
    };
    tracing::info!(
        published = summary.published,
        malformed = summary.malformed,
        time_backwards = summary.time_backwards,
        z_invalid = summary.z_invalid,
        f_em_invalid = summary.f_em_invalid,
        elapsed_s = summary.elapsed.as_secs_f64(),
        "replay finished: {end}"
    );
    println!(
        "wec-bridge csv: {} of {} rows published on `{service}` in {:.3} s ({rate:.0}/s), \
         {} malformed skipped{malformed_lines}, {} time stamps backwards, \
         {} with invalid z, {} with invalid f_em; {end}",
        summary.published,
        summary.rows,
        summary.elapsed.as_secs_f64(),
        summary.malformed,
        summary.time_backwards,
        summary.z_invalid,
        summary.f_em_invalid,
    );
    if summary.published == 0 && !summary.interrupted {
        tracing::warn!("{}: no valid row to publish", file.display());
    }
    if summary.published > 0 && !summary.interrupted {
        sleep_until_or_shutdown(
            monotonic_ns().saturating_add(duration_ns(args.linger)),
            &shutdown,
        );
    }
    Ok(())
}

fn run_udp_bridge(args: &UdpArgs) -> Result<(), Failure> {
    if args.farm || args.wec_ids.is_some() {
        return run_udp_many(args);
    }
    let shutdown = Shutdown::install()?;
    let service = sensors_service(args.wec);
    let node = open_node(&args.common.prefix, &format!("wec-bridge-udp-{}", args.wec))?;
    // One WEC per bridge: the sensors' tick follows every sample.
    let publisher = TopicPublisher::<SensorSample>::open(&node, &service)?
        .with_tick(&node, SENSORS_TICK_SERVICE)?;
    let socket = bind(args)?;
    tracing::info!(
        listen = %args.listen,
        local = %local_addr(&socket, args.listen),
        service,
        period_s = args.period.as_secs_f64(),
        "receiving {DATAGRAM_LEN}-byte datagrams"
    );
    let config = UdpConfig {
        wec_id: args.wec,
        period: args.period,
    };
    let counters = run_udp(&socket, &publisher, &config, &shutdown)?;
    tracing::info!("udp bridge stopped: {counters}");
    println!("wec-bridge udp: {counters}");
    Ok(())
}

/// Binds the socket and sets its receive buffer (`--recv-buffer`); logs the buffer it has.
fn bind(args: &UdpArgs) -> Result<std::net::UdpSocket, Failure> {
    let socket = wec_bridge::udp::bind(args.listen)?;
    let got = match args.recv_buffer {
        Some(bytes) => {
            let got = wec_bridge::udp::set_recv_buffer(&socket, bytes)
                .with_context(|| format!("--recv-buffer {bytes}: setsockopt(SO_RCVBUF)"))?;
            if got < bytes as usize {
                tracing::warn!(
                    requested = bytes,
                    got,
                    "receive buffer smaller than asked: the kernel caps it at \
                     net.core.rmem_max (raise it with sysctl)"
                );
            }
            got
        }
        None => wec_bridge::udp::recv_buffer(&socket).unwrap_or(0),
    };
    tracing::info!(bytes = got, "socket receive buffer");
    Ok(socket)
}

/// The address the socket is bound to (the port the OS chose for `:0`), else the one asked for.
fn local_addr(socket: &std::net::UdpSocket, listen: SocketAddr) -> SocketAddr {
    socket.local_addr().unwrap_or(listen)
}

/// `--wec-ids SET` (or `--farm`): many WECs, one drain and one tick per wake-up.
fn run_udp_many(args: &UdpArgs) -> Result<(), Failure> {
    let wecs = match &args.wec_ids {
        Some(set) => set.clone(),
        None => WecSet::parse(&args.wec.to_string()).map_err(|e| Failure::Usage(e.into()))?,
    };
    let shutdown = Shutdown::install()?;
    let mode = if args.farm { "farm" } else { "topics" };
    let node = open_node(&args.common.prefix, &format!("wec-bridge-udp-{mode}"))?;
    let tick = TickNotifier::open(&node, SENSORS_TICK_SERVICE)?;
    let (farm, topics) = open_wecs_output(&node, &wecs, args.farm)?;
    let (output, service) = match &farm {
        Some(batches) => (WecsOutput::Farm(batches), FARM_SENSORS_SERVICE.to_string()),
        None => (WecsOutput::Topics(&topics), "wec/{id}/sensors".to_string()),
    };
    let socket = bind(args)?;
    tracing::info!(
        listen = %args.listen,
        local = %local_addr(&socket, args.listen),
        wecs = %wecs,
        count = wecs.len(),
        service,
        period_s = args.period.as_secs_f64(),
        "receiving {DATAGRAM_LEN}-byte datagrams"
    );
    let counters = run_udp_wecs(&socket, &wecs, output, &tick, args.period, &shutdown)?;
    tracing::info!("udp bridge stopped: {counters}");
    println!("wec-bridge udp: {counters}");
    Ok(())
}
