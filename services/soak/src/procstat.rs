//! CPU time and resident memory of a process, read from `/proc` once a second.
//!
//! CPU: `utime + stime` of `/proc/PID/stat` (fields 14 and 15, all threads, in clock ticks of
//! `sysconf(_SC_CLK_TCK)`, 10 ms on Linux), so a per-second figure has a resolution of 1 % of a
//! core. Memory: `VmRSS` and `VmHWM` (peak) of `/proc/PID/status`, in kB. The machine's total
//! load comes from the first line of `/proc/stat`, so a report can tell how much of the CPU
//! other work on the machine took during the run.

use serde::Serialize;

/// One reading of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcReading {
    /// CLOCK_MONOTONIC at the reading, ns.
    pub at_ns: u64,
    /// User + system CPU time so far, ns.
    pub cpu_ns: u64,
    /// Resident set size, kB.
    pub rss_kb: u64,
    /// Peak resident set size so far (`VmHWM`), kB.
    pub hwm_kb: u64,
}

fn clock_tick_ns() -> u64 {
    // SAFETY: sysconf has no memory-safety preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz > 0 {
        1_000_000_000 / hz as u64
    } else {
        10_000_000
    }
}

/// `utime + stime` in clock ticks from the text of `/proc/PID/stat`. The command name (field
/// 2) is in parentheses and may contain spaces, so fields are counted after the last `)`.
pub fn parse_stat_cpu_ticks(stat: &str) -> Option<u64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    // After ")": field 3 (state) is index 0, so utime (14) is index 11 and stime (15) index 12.
    let mut fields = rest.split_ascii_whitespace();
    let utime: u64 = fields.nth(11)?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some(utime + stime)
}

/// The value in kB of `key` (e.g. `VmRSS`) in the text of `/proc/PID/status`.
pub fn parse_status_kb(status: &str, key: &str) -> Option<u64> {
    status.lines().find_map(|line| {
        let value = line.strip_prefix(key)?.strip_prefix(':')?;
        value.split_ascii_whitespace().next()?.parse().ok()
    })
}

/// Reads process `pid` now; `None` if it is gone.
pub fn read(pid: u32) -> Option<ProcReading> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let at_ns = wec_transport::monotonic_ns();
    // A zombie (exited, not yet reaped) has no VmRSS line: gone.
    Some(ProcReading {
        at_ns,
        cpu_ns: parse_stat_cpu_ticks(&stat)? * clock_tick_ns(),
        rss_kb: parse_status_kb(&status, "VmRSS")?,
        hwm_kb: parse_status_kb(&status, "VmHWM").unwrap_or(0),
    })
}

/// One point of a process's time series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProcPoint {
    /// Seconds since the publisher started.
    pub t_s: f64,
    /// CPU used over the last interval, % of one core.
    pub cpu_pct: f64,
    /// Resident set size, kB.
    pub rss_kb: u64,
}

/// The readings of one process over a run.
#[derive(Debug, Clone)]
pub struct ProcTrack {
    /// Name in the report (publisher, estimator, probe).
    pub label: String,
    /// Its pid.
    pub pid: u32,
    first: Option<ProcReading>,
    last: Option<ProcReading>,
    peak_rss_kb: u64,
    /// Per-interval points.
    pub points: Vec<ProcPoint>,
}

/// What a [`ProcTrack`] amounts to.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcSummary {
    /// pid of the process.
    pub pid: u32,
    /// Mean CPU from the first to the last reading, % of one core.
    pub cpu_avg_pct: f64,
    /// Highest one-interval CPU, % of one core.
    pub cpu_max_pct: f64,
    /// CPU seconds (user + system) between the first and the last reading.
    pub cpu_s: f64,
    /// Peak resident set size (VmHWM, or the highest VmRSS read), kB.
    pub peak_rss_kb: u64,
    /// Last VmRSS read, kB.
    pub last_rss_kb: u64,
    /// VmRSS at the last reading while the publisher ran minus VmRSS at `rss_growth_from_s`,
    /// kB (negative: shrank). Readings after the publisher stopped are left out: a subscriber
    /// unmaps the publisher's shared memory when it goes, which is not the process shrinking.
    pub rss_growth_kb: i64,
    /// Where the growth is measured from, seconds since the publisher started (60 s, or the
    /// middle of a run shorter than 2 min).
    pub rss_growth_from_s: f64,
    /// Readings taken.
    pub readings: usize,
}

impl ProcTrack {
    /// A track for `pid`.
    pub fn new(label: &str, pid: u32) -> Self {
        Self {
            label: label.to_string(),
            pid,
            first: None,
            last: None,
            peak_rss_kb: 0,
            points: Vec::with_capacity(4096),
        }
    }

    /// Takes a reading; `origin_ns` is the run's time zero. False if the process is gone.
    pub fn sample(&mut self, origin_ns: u64) -> bool {
        let Some(r) = read(self.pid) else {
            return false;
        };
        if let Some(prev) = self.last {
            let dt = r.at_ns.saturating_sub(prev.at_ns).max(1) as f64;
            self.points.push(ProcPoint {
                t_s: r.at_ns.saturating_sub(origin_ns) as f64 * 1e-9,
                cpu_pct: 100.0 * r.cpu_ns.saturating_sub(prev.cpu_ns) as f64 / dt,
                rss_kb: r.rss_kb,
            });
        }
        self.first.get_or_insert(r);
        self.last = Some(r);
        self.peak_rss_kb = self.peak_rss_kb.max(r.rss_kb).max(r.hwm_kb);
        true
    }

    /// The figures of the run so far; `run_s` is the planned run length (for the growth
    /// reference point), `publishing_until_s` when the publisher stopped (the growth's end).
    pub fn summary(&self, run_s: f64, publishing_until_s: f64) -> ProcSummary {
        let (cpu_avg_pct, cpu_s) = match (self.first, self.last) {
            (Some(a), Some(b)) if b.at_ns > a.at_ns => {
                let cpu = b.cpu_ns.saturating_sub(a.cpu_ns) as f64;
                (100.0 * cpu / (b.at_ns - a.at_ns) as f64, cpu * 1e-9)
            }
            _ => (0.0, 0.0),
        };
        let from_s = if run_s >= 120.0 { 60.0 } else { run_s / 2.0 };
        let last_rss = self.last.map_or(0, |r| r.rss_kb);
        let end_rss = self
            .points
            .iter()
            .rev()
            .find(|p| p.t_s <= publishing_until_s)
            .map_or(last_rss, |p| p.rss_kb);
        let reference = self
            .points
            .iter()
            .find(|p| p.t_s >= from_s)
            .map_or(end_rss, |p| p.rss_kb);
        ProcSummary {
            pid: self.pid,
            cpu_avg_pct,
            cpu_max_pct: self.points.iter().map(|p| p.cpu_pct).fold(0.0, f64::max),
            cpu_s,
            peak_rss_kb: self.peak_rss_kb,
            last_rss_kb: last_rss,
            rss_growth_kb: end_rss as i64 - reference as i64,
            rss_growth_from_s: from_s,
            readings: self.points.len() + usize::from(self.first.is_some()),
        }
    }
}

/// Jiffies of the whole machine, from the first line of `/proc/stat`: (busy, total).
pub fn machine_jiffies() -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    parse_machine_jiffies(stat.lines().next()?)
}

/// (busy, total) jiffies from a `cpu  user nice system idle iowait irq softirq steal ...` line;
/// idle and iowait are not busy.
pub fn parse_machine_jiffies(line: &str) -> Option<(u64, u64)> {
    let mut fields = line.split_ascii_whitespace();
    if fields.next()? != "cpu" {
        return None;
    }
    let values: Vec<u64> = fields.take(8).filter_map(|f| f.parse().ok()).collect();
    if values.len() < 5 {
        return None;
    }
    let total: u64 = values.iter().sum();
    let idle = values[3] + values[4];
    Some((total - idle, total))
}

/// The 1-minute load average (`/proc/loadavg`).
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_ascii_whitespace()
        .next()?
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_fields_are_counted_after_the_command_name() {
        let stat = "1234 (wec soak) (x) S 1 1234 1234 0 -1 4194560 100 0 0 0 \
                    250 75 0 0 20 0 3 0 555 1000000 300 18446744073709551615";
        assert_eq!(parse_stat_cpu_ticks(stat), Some(325));
        assert_eq!(parse_stat_cpu_ticks("garbage"), None);
    }

    #[test]
    fn status_values_in_kb() {
        let status = "Name:\twec-estimator\nVmHWM:\t   12345 kB\nVmRSS:\t    9876 kB\n";
        assert_eq!(parse_status_kb(status, "VmRSS"), Some(9876));
        assert_eq!(parse_status_kb(status, "VmHWM"), Some(12345));
        assert_eq!(parse_status_kb(status, "VmSwap"), None);
    }

    #[test]
    fn machine_line() {
        let line = "cpu  100 5 50 800 20 3 2 0 0 0";
        assert_eq!(parse_machine_jiffies(line), Some((160, 980)));
        assert_eq!(parse_machine_jiffies("cpu0 1 2 3 4 5"), None);
    }

    #[test]
    fn this_process_can_be_read() {
        let r = read(std::process::id()).expect("own /proc entry");
        assert!(r.rss_kb > 0 && r.hwm_kb >= r.rss_kb);
        let mut track = ProcTrack::new("self", std::process::id());
        let origin = wec_transport::monotonic_ns();
        assert!(track.sample(origin));
        let t0 = std::time::Instant::now();
        while t0.elapsed() < std::time::Duration::from_millis(30) {
            std::hint::black_box(0u64);
        }
        assert!(track.sample(origin));
        let s = track.summary(10.0, 10.0);
        assert_eq!(s.readings, 2);
        assert!(s.peak_rss_kb > 0);
    }
}
