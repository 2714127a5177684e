//! `CLOCK_MONOTONIC`, the one clock every process on the machine shares.
//!
//! All `*send_time_ns` / `receive_time_ns` fields of the messages are read with
//! [`monotonic_ns`], so a latency is a plain difference of two such values even when they were
//! taken in different processes.

use core::time::Duration;

/// `CLOCK_MONOTONIC` now, in nanoseconds (since an arbitrary, machine-wide fixed point, usually
/// boot). Does not allocate and takes no lock; a vDSO call on Linux (tens of nanoseconds).
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC is always supported on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0, "clock_gettime(CLOCK_MONOTONIC) failed");
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (absolute, `clock_nanosleep` with
/// `TIMER_ABSTIME`, so the sleep does not drift with the time spent before the call).
///
/// Returns early only if a signal interrupts the sleep (the caller re-checks its condition,
/// e.g. a shutdown flag). A deadline in the past returns immediately. The wake-up is late by the
/// scheduler latency plus the thread's timer slack (50 µs by default for normal threads, see
/// [`set_timer_slack_ns`](crate::set_timer_slack_ns)).
pub fn sleep_until_monotonic_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            core::ptr::null_mut(),
        );
    }
}

/// A [`Duration`] as whole nanoseconds, saturating at `u64::MAX`.
#[inline]
pub fn duration_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// Sets the timer slack of the calling thread (`prctl(PR_SET_TIMERSLACK)`), the amount by which
/// the kernel may delay its timed sleeps to batch wake-ups. Normal threads have 50 µs, which
/// makes [`WaitMode::Predictive`](wec_messages::WaitMode::Predictive) sleeps late; `SCHED_FIFO`
/// threads ignore it. No privilege is needed.
pub fn set_timer_slack_ns(slack_ns: u64) -> crate::Result<()> {
    let slack = slack_ns.max(1) as libc::c_ulong;
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, slack, 0, 0, 0) };
    if rc != 0 {
        return Err(crate::TransportError::Os {
            op: format!("prctl(PR_SET_TIMERSLACK, {slack} ns)"),
            source: std::io::Error::last_os_error(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_is_monotonic_and_sleep_until_waits() {
        let a = monotonic_ns();
        let deadline = a + 2_000_000;
        sleep_until_monotonic_ns(deadline);
        let b = monotonic_ns();
        assert!(b >= deadline, "woke {} ns early", deadline - b);
        // a deadline in the past returns at once
        sleep_until_monotonic_ns(a);
        assert!(monotonic_ns() >= b);
    }

    #[test]
    fn duration_ns_saturates() {
        assert_eq!(duration_ns(Duration::from_micros(3)), 3_000);
        assert_eq!(duration_ns(Duration::MAX), u64::MAX);
    }
}
