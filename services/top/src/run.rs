//! Running the view: logging, the terminal (raw mode, alternate screen, restored on every
//! exit path), the refresh loop, the snapshot mode and the exit code.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use wec_process::LogFormat;
use wec_process::cli::{self, Failure};
use wec_transport::{Shutdown, monotonic_ns};

use crate::args::Args;
use crate::ipc::Ipc;
use crate::model::{Model, Watch};
use crate::view;

/// Where logs go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LogSink {
    Stderr,
    File,
    Off,
}

/// The binary: parses the command line (bad flags: clap's error, exit 2), runs, and returns
/// the exit code after the terminal is restored.
pub fn main() -> ExitCode {
    use clap::Parser;
    let args = Args::parse();
    let sink = match init_logging(&args) {
        Ok(sink) => sink,
        Err(e) => {
            eprintln!("wec-top: error: {}", cli::describe(e.chain()));
            return ExitCode::from(2);
        }
    };
    let result = run(&args);
    if sink == LogSink::Stderr {
        return cli::exit_code(result);
    }
    // stderr has no log subscriber: the error line is printed here, after the terminal was
    // restored (and logged to the file, if any)
    if let Err(f) = &result {
        let (Failure::Usage(e) | Failure::Runtime(e)) = f;
        let line = cli::describe(e.chain());
        tracing::error!("{line}");
        eprintln!("wec-top: error: {line}");
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => ExitCode::from(f.code()),
    }
}

fn init_logging(args: &Args) -> anyhow::Result<LogSink> {
    use tracing_subscriber::EnvFilter;
    let json = args.common.log_format == LogFormat::Json;
    if args.log_file.is_none() && args.snapshot {
        args.common.init_logging();
        return Ok(LogSink::Stderr);
    }
    // iceoryx2 logs to stderr through its own logger: only fatal messages while the view owns
    // the terminal (its failures reach us as errors anyway)
    if args.snapshot {
        wec_transport::set_iceoryx_log_level_from_env();
    } else {
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Fatal);
    }
    let Some(path) = &args.log_file else {
        return Ok(LogSink::Off);
    };
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("--log-file {}", path.display()))?;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_writer(std::sync::Mutex::new(file));
    let _ = if json {
        builder.json().try_init()
    } else {
        builder.try_init()
    };
    Ok(LogSink::File)
}

/// The watch of `args`.
pub fn watch(args: &Args) -> Watch {
    Watch {
        prefix: args.common.prefix.clone(),
        wecs: args.wecs.clone(),
        filters: args.filter.kinds(),
        window_ns: args.window_s.as_nanos() as u64,
        refresh_ms: args.refresh_ms,
    }
}

fn run(args: &Args) -> Result<(), Failure> {
    // a bad prefix is a usage error, before the terminal is touched
    wec_transport::iceoryx_config(&args.common.prefix).map_err(|e| Failure::Usage(e.into()))?;
    let shutdown = Shutdown::install()?;
    let mut model = Model::new(watch(args));
    let mut ipc = Ipc::open(&args.common.prefix).context("opening the deployment")?;
    let refresh = Duration::from_millis(args.refresh_ms);
    if args.snapshot {
        snapshot(args, &mut ipc, &mut model, refresh, &shutdown)
    } else {
        interactive(&mut ipc, &mut model, refresh, &shutdown)
    }
}

fn snapshot(
    args: &Args,
    ipc: &mut Ipc,
    model: &mut Model,
    refresh: Duration,
    shutdown: &Shutdown,
) -> Result<(), Failure> {
    let end = Instant::now() + args.for_s;
    loop {
        ipc.poll(model)?;
        let now = Instant::now();
        if now >= end || shutdown.requested() {
            break;
        }
        std::thread::sleep(refresh.min(end - now));
    }
    let text = view::render_text(model, monotonic_ns(), args.width, args.height);
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("writing the snapshot to stdout")?;
    Ok(())
}

/// Restores the terminal when dropped: on return, on error and while unwinding. (ratatui's
/// panic hook restores it before the panic message is printed; SIGINT, SIGTERM and SIGHUP end
/// the loop through [`Shutdown`]; Ctrl-C in raw mode arrives as a key.)
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

fn interactive(
    ipc: &mut Ipc,
    model: &mut Model,
    refresh: Duration,
    shutdown: &Shutdown,
) -> Result<(), Failure> {
    let mut terminal = ratatui::try_init().map_err(|e| {
        ratatui::restore();
        anyhow::Error::from(e).context("setting up the terminal (is stdout a terminal?)")
    })?;
    let _guard = TerminalGuard;
    let mut next_tick = Instant::now();
    loop {
        if shutdown.requested() {
            return Ok(());
        }
        let now = Instant::now();
        if now >= next_tick {
            ipc.poll(model)?;
            terminal
                .draw(|f| view::render(f, model, monotonic_ns()))
                .context("drawing")?;
            next_tick += refresh;
            if next_tick <= now {
                next_tick = now + refresh;
            }
        }
        // wait for a key until the next tick, at most 100 ms (to see a signal soon)
        let timeout = next_tick
            .saturating_duration_since(Instant::now())
            .min(Duration::from_millis(100));
        if !event::poll(timeout).context("reading the terminal")? {
            continue;
        }
        match event::read().context("reading the terminal")? {
            Event::Key(key) if key.kind != KeyEventKind::Release => {
                let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
                match key.code {
                    KeyCode::Char('c') if ctrl => return Ok(()),
                    KeyCode::Char('q') | KeyCode::Esc => return Ok(()),
                    KeyCode::Up | KeyCode::Char('k') => model.move_selection(-1),
                    KeyCode::Down | KeyCode::Char('j') => model.move_selection(1),
                    KeyCode::PageUp => model.move_selection(-10),
                    KeyCode::PageDown => model.move_selection(10),
                    KeyCode::Home | KeyCode::Char('g') => model.select_end(false),
                    KeyCode::End | KeyCode::Char('G') => model.select_end(true),
                    _ => continue,
                }
                terminal
                    .draw(|f| view::render(f, model, monotonic_ns()))
                    .context("drawing")?;
            }
            Event::Resize(..) => {
                terminal
                    .draw(|f| view::render(f, model, monotonic_ns()))
                    .context("drawing")?;
            }
            _ => {}
        }
    }
}
