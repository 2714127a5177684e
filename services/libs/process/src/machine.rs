//! What machine a measurement was made on, for the figures benchmarks and soaks print.

/// The CPU model from `/proc/cpuinfo` ("unknown CPU" where it cannot be read).
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// Hardware threads available to this process (0 if unknown).
pub fn hardware_threads() -> usize {
    std::thread::available_parallelism().map_or(0, |n| n.get())
}

/// The 1-minute load average from `/proc/loadavg`.
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// "<CPU model>, <n> hardware threads, load average <l>".
pub fn describe() -> String {
    let load = load_average().map_or_else(|| "?".to_string(), |l| format!("{l:.2}"));
    format!(
        "{}, {} hardware threads, load average {load}",
        cpu_model(),
        hardware_threads()
    )
}
