//! systemd integration for daemons run as `Type=notify` units (`config/systemd/`).
//!
//! - [`ready`] sends `READY=1` (with a `STATUS=` line) once the daemon's services are open, so
//!   `systemctl start` returns, and units ordered `After=` it start, only when it serves;
//! - a [`Watchdog`] sends `WATCHDOG=1` at half the unit's `WatchdogSec`, fed from the daemon's
//!   event loop: a loop that hangs stops feeding it, and systemd restarts the unit;
//! - [`stopping`] sends `STOPPING=1` when shutdown begins.
//!
//! Outside systemd (`NOTIFY_SOCKET` unset) every call does nothing. A notification that cannot
//! be sent is logged once as a warning and never stops the daemon. The messages are datagrams on
//! the unix socket named by `NOTIFY_SOCKET` (the `sd-notify` crate); they are sent at start, at
//! stop and once per half watchdog period, never per sample.

use std::time::Duration;

use sd_notify::NotifyState;

fn send(states: &[NotifyState]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::warn!("systemd notification failed: {e}");
    }
}

/// `READY=1` and `STATUS=<status>`.
pub fn ready(status: &str) {
    send(&[NotifyState::Ready, NotifyState::Status(status)]);
}

/// `STOPPING=1`.
pub fn stopping() {
    send(&[NotifyState::Stopping]);
}

/// The watchdog of a `WatchdogSec=` unit (`WATCHDOG_USEC`, for this process): fed from the event
/// loop with the monotonic time, it pings at half the period.
#[derive(Debug, Clone, Copy)]
pub struct Watchdog {
    interval_ns: Option<u64>,
    next_ns: u64,
}

impl Watchdog {
    /// The unit's watchdog, or one that never pings when the unit has none.
    pub fn from_env(now_ns: u64) -> Self {
        Self::with_period(sd_notify::watchdog_enabled(), now_ns)
    }

    /// A watchdog of `period` (`None`: disabled).
    pub fn with_period(period: Option<Duration>, now_ns: u64) -> Self {
        let interval_ns = period
            .filter(|p| !p.is_zero())
            .map(|p| (p.as_nanos() / 2).clamp(1, u128::from(u64::MAX)) as u64);
        Self {
            interval_ns,
            next_ns: now_ns,
        }
    }

    /// How long the event loop may sleep at most, so that it pings in time (`None`: no limit).
    pub fn max_sleep(&self) -> Option<Duration> {
        self.interval_ns.map(|ns| Duration::from_nanos(ns / 2))
    }

    /// Pings if a ping is due at `now_ns`; true if it pinged. Cheap when not due.
    #[inline]
    pub fn feed(&mut self, now_ns: u64) -> bool {
        let Some(interval) = self.interval_ns else {
            return false;
        };
        if now_ns < self.next_ns {
            return false;
        }
        send(&[NotifyState::Watchdog]);
        self.next_ns = now_ns.saturating_add(interval);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_disabled_watchdog_never_pings() {
        let mut w = Watchdog::with_period(None, 0);
        assert!(!w.feed(0) && !w.feed(u64::MAX));
        assert_eq!(w.max_sleep(), None);
        let mut w = Watchdog::with_period(Some(Duration::ZERO), 0);
        assert!(!w.feed(10));
    }

    #[test]
    fn pings_at_half_the_period() {
        let mut w = Watchdog::with_period(Some(Duration::from_secs(2)), 100);
        assert_eq!(w.max_sleep(), Some(Duration::from_millis(500)));
        assert!(w.feed(100), "the first ping at once");
        assert!(!w.feed(100 + 999_999_999));
        assert!(w.feed(100 + 1_000_000_000));
        assert!(!w.feed(100 + 1_500_000_000));
    }
}
