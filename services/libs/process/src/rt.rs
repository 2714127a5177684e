//! Real-time helpers for the calling thread: CPU pinning, `SCHED_FIFO`, memory locking, timer
//! slack.
//!
//! Each returns a [`Result`]; the usual caller logs a warning and carries on degraded (and sets
//! `STATUS_RT_DEGRADED` in its heartbeat), because an unprivileged container or CI runner
//! refuses `SCHED_FIFO` and `mlockall`:
//!
//! ```no_run
//! if let Err(e) = wec_process::set_sched_fifo(80) {
//!     tracing::warn!("running without SCHED_FIFO: {e}");
//! }
//! ```

use std::io;

use wec_transport::{Result, TransportError};

fn os_error(op: String) -> TransportError {
    TransportError::Os {
        op,
        source: io::Error::last_os_error(),
    }
}

/// Pins the calling thread to CPU `core` (`sched_setaffinity`).
pub fn pin_to_cpu(core: usize) -> Result<()> {
    let op = || format!("sched_setaffinity(calling thread, cpu {core})");
    if core >= libc::CPU_SETSIZE as usize {
        return Err(TransportError::Os {
            op: op(),
            source: io::Error::from(io::ErrorKind::InvalidInput),
        });
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET is given an in-range index; pid 0
    // means the calling thread.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set)
    };
    if rc != 0 {
        return Err(os_error(op()));
    }
    Ok(())
}

/// Switches the calling thread to `SCHED_FIFO` with `priority` (1..=99 on Linux). Needs
/// `CAP_SYS_NICE` or an `rtprio` limit (`ulimit -r`).
pub fn set_sched_fifo(priority: i32) -> Result<()> {
    let op = || format!("pthread_setschedparam(calling thread, SCHED_FIFO, priority {priority})");
    // SAFETY: plain syscalls without pointers.
    let (min, max) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    if priority < min || priority > max {
        return Err(TransportError::Os {
            op: format!("{} (allowed {min}..={max})", op()),
            source: io::Error::from(io::ErrorKind::InvalidInput),
        });
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; pthread_self() is the calling thread.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc != 0 {
        return Err(TransportError::Os {
            op: op(),
            source: io::Error::from_raw_os_error(rc),
        });
    }
    Ok(())
}

/// Locks all current and future pages of the process in RAM (`mlockall`), so the hot path never
/// takes a page fault. Needs `CAP_IPC_LOCK` or a sufficient `ulimit -l`.
pub fn lock_memory() -> Result<()> {
    // SAFETY: plain syscall without pointers.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 {
        return Err(os_error("mlockall(MCL_CURRENT | MCL_FUTURE)".to_owned()));
    }
    Ok(())
}

pub use wec_transport::set_timer_slack_ns;

/// CPUs this process may run on (1 if unknown).
pub fn available_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Raises the limit of open files as far as permitted and returns the new soft limit: the hard
/// limit itself up to the kernel's `fs.nr_open` where the process may (root, or
/// `CAP_SYS_RESOURCE`), then the soft limit to the hard one.
///
/// Every iceoryx2 port and service holds file descriptors (shared-memory segments, port tags,
/// static configurations, listeners' sockets): the estimator holds about 24 per WEC with the
/// forecast on, so 1,000 WECs need more than the usual hard limit of 20,000, and the usual
/// soft limit of 1,024 is too low for 50. Every process that serves many WECs raises it first.
pub fn raise_open_file_limit() -> Result<u64> {
    let op = || "setrlimit(RLIMIT_NOFILE)".to_string();
    let nr_open: u64 = std::fs::read_to_string("/proc/sys/fs/nr_open")
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(0);
    // SAFETY: getrlimit/setrlimit are given a valid, initialized rlimit.
    unsafe {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 {
            return Err(os_error(op()));
        }
        if nr_open > lim.rlim_max {
            let wider = libc::rlimit {
                rlim_cur: nr_open,
                rlim_max: nr_open,
            };
            // Refused without the privilege: the hard limit stays.
            if libc::setrlimit(libc::RLIMIT_NOFILE, &wider) == 0 {
                return Ok(nr_open);
            }
        }
        if lim.rlim_cur < lim.rlim_max {
            lim.rlim_cur = lim.rlim_max;
            if libc::setrlimit(libc::RLIMIT_NOFILE, &lim) != 0 {
                return Err(os_error(op()));
            }
        }
        Ok(lim.rlim_cur)
    }
}

/// This process's open files and its (soft) limit of them: the entries of `/proc/self/fd` and
/// `RLIMIT_NOFILE`. `None` where either cannot be read.
pub fn open_files() -> Option<(u64, u64)> {
    // less the directory handle that reading it takes
    let open = (std::fs::read_dir("/proc/self/fd").ok()?.count() as u64).saturating_sub(1);
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit is given a valid rlimit to fill.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        return None;
    }
    Some((open, lim.rlim_cur))
}

/// Files a process may still open before [`open_files_exhausted`] says it has run out: one
/// WEC's ports take 8 to 24.
pub const OPEN_FILES_MARGIN: u64 = 64;

/// `Some((open, limit))` when this process has run out of open files, or has fewer than
/// [`OPEN_FILES_MARGIN`] left: the likely cause of an iceoryx2 port or service that failed to
/// open, which iceoryx2 reports only as an unknown or internal failure (its `open` saw
/// `EMFILE`).
pub fn open_files_exhausted() -> Option<(u64, u64)> {
    open_files().filter(|&(open, limit)| open.saturating_add(OPEN_FILES_MARGIN) >= limit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_arguments_are_errors_not_panics() {
        assert!(pin_to_cpu(usize::MAX).is_err());
        assert!(set_sched_fifo(1000).is_err());
        assert!(set_sched_fifo(-5).is_err());
    }

    #[test]
    fn pin_to_an_allowed_cpu_and_set_slack() {
        // Run in a scratch thread so the test harness thread keeps its affinity.
        std::thread::spawn(|| {
            // SAFETY: sched_getcpu has no arguments.
            let cpu = unsafe { libc::sched_getcpu() };
            assert!(cpu >= 0);
            pin_to_cpu(cpu as usize).expect("pinning to the current cpu");
            set_timer_slack_ns(1_000).expect("timer slack");
        })
        .join()
        .unwrap();
    }

    #[test]
    fn the_open_file_limit_is_raised_to_the_hard_limit_or_beyond() {
        let soft = raise_open_file_limit().unwrap();
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: a valid rlimit to fill.
        assert_eq!(unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) }, 0);
        assert_eq!((lim.rlim_cur, soft), (lim.rlim_max, lim.rlim_max));
        // a second call keeps what the first reached
        assert_eq!(raise_open_file_limit().unwrap(), soft);
        assert!(available_cpus() >= 1);
    }

    #[test]
    fn open_files_are_counted_and_running_out_is_seen() {
        let (open, limit) = open_files().expect("/proc/self/fd and RLIMIT_NOFILE");
        assert!(open >= 3 && limit > 0, "{open} of {limit}");
        // Files opened are counted (other tests' threads may open and close some meanwhile,
        // so the count is compared with a margin).
        let held: Vec<std::fs::File> = (0..200)
            .map(|_| std::fs::File::open("/proc/self/stat").unwrap())
            .collect();
        let (more, _) = open_files().unwrap();
        assert!(
            more + 20 >= open + 200,
            "{open} -> {more} with 200 more open"
        );
        drop(held);
        // Far below the limit, the files are not exhausted (at the limit: the farm tests).
        if limit > open + 1000 {
            assert_eq!(open_files_exhausted(), None);
        }
    }
}
