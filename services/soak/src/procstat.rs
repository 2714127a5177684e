//! CPU time and resident memory of a process, read from `/proc` once a second through the
//! `procfs` crate.
//!
//! CPU: `utime + stime` of `/proc/PID/stat` (all threads, in clock ticks, 10 ms on Linux), so a
//! per-second figure has a resolution of 1 % of a core. Memory: `VmRSS` and `VmHWM` (peak) of
//! `/proc/PID/status`, in kB. The machine's total load comes from `/proc/stat`, so a report can
//! tell how much of the CPU other work on the machine took during the run.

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

/// Reads process `pid` now; `None` if it is gone (a zombie, exited but not yet reaped, has
/// no `VmRSS`: gone too).
pub fn read(pid: u32) -> Option<ProcReading> {
    let process = procfs::process::Process::new(i32::try_from(pid).ok()?).ok()?;
    let stat = process.stat().ok()?;
    let status = process.status().ok()?;
    let at_ns = wec_transport::monotonic_ns();
    let tick_ns = 1_000_000_000 / procfs::ticks_per_second().max(1);
    Some(ProcReading {
        at_ns,
        cpu_ns: (stat.utime + stat.stime) * tick_ns,
        rss_kb: status.vmrss?,
        hwm_kb: status.vmhwm.unwrap_or(0),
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

/// The whole machine's idle time at one instant, from `/proc/stat`.
#[derive(Debug, Clone, Copy)]
pub struct MachineIdle {
    /// Idle and iowait clock ticks of all CPUs since boot.
    pub idle_ticks: u64,
    /// The CPUs `/proc/stat` lists.
    pub cpus: usize,
    /// When it was read.
    pub at: std::time::Instant,
}

/// Reads the machine's idle time now ([`MachineIdle`]).
pub fn machine_idle() -> Option<MachineIdle> {
    use procfs::CurrentSI;
    let stats = procfs::KernelStats::current().ok()?;
    Some(MachineIdle {
        idle_ticks: stats.total.idle + stats.total.iowait.unwrap_or(0),
        cpus: stats.cpu_time.len().max(1),
        at: std::time::Instant::now(),
    })
}

/// The machine's busy share of all CPUs between two readings, percent: the wall clock's time
/// on every CPU less the idle time. Not the busy fields of `/proc/stat`: a tickless kernel
/// measures idle time at each idle entry and exit, but samples busy time at the scheduler's
/// tick, and a pipeline woken at 1 kHz that sleeps between its bursts can miss nearly every
/// tick (measured on this VM during a 1,000-WEC soak: 12 busy ticks in 10 s, 0.7 %, while the
/// soak's own processes used 14 % of the machine; wall less idle gave 15 %). Steal time, the
/// host's, counts as busy.
pub fn busy_percent(start: &MachineIdle, end: &MachineIdle, ticks_per_s: u64) -> f64 {
    let wall_ticks = end.at.saturating_duration_since(start.at).as_secs_f64()
        * ticks_per_s as f64
        * end.cpus as f64;
    if wall_ticks <= 0.0 {
        return 0.0;
    }
    let idle = end.idle_ticks.saturating_sub(start.idle_ticks) as f64;
    (100.0 * (1.0 - idle / wall_ticks)).clamp(0.0, 100.0)
}

/// Clock ticks per second of `/proc/stat`'s counters.
pub fn ticks_per_second() -> u64 {
    procfs::ticks_per_second()
}

/// The 1-minute load average (`/proc/loadavg`).
pub fn load_average() -> Option<f64> {
    use procfs::Current;
    procfs::LoadAverage::current()
        .ok()
        .map(|l| f64::from(l.one))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_machine_is_read() {
        let idle = machine_idle().expect("/proc/stat");
        assert!(idle.cpus >= 1 && idle.idle_ticks > 0);
        assert!(ticks_per_second() > 0);
        assert!(load_average().is_some_and(|l| l >= 0.0));
    }

    #[test]
    fn a_missing_process_is_gone() {
        assert_eq!(read(u32::MAX), None);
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

    #[test]
    fn busy_is_the_wall_clock_on_every_cpu_less_the_idle_time() {
        let t0 = std::time::Instant::now();
        let at = |s: f64, idle_ticks: u64| MachineIdle {
            idle_ticks,
            cpus: 2,
            at: t0 + std::time::Duration::from_secs_f64(s),
        };
        // 10 s on 2 CPUs at 100 ticks/s: 2,000 ticks of wall clock
        let busy = busy_percent(&at(0.0, 5_000), &at(10.0, 6_700), 100);
        assert!((busy - 15.0).abs() < 1e-9, "{busy}");
        // all idle, none idle, and readings out of order
        assert_eq!(busy_percent(&at(0.0, 0), &at(10.0, 2_000), 100), 0.0);
        assert_eq!(busy_percent(&at(0.0, 0), &at(10.0, 0), 100), 100.0);
        assert_eq!(busy_percent(&at(10.0, 0), &at(0.0, 0), 100), 0.0);
        assert_eq!(busy_percent(&at(0.0, 0), &at(10.0, 9_000), 100), 0.0);
    }
}
