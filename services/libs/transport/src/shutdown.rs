//! Cooperative shutdown on SIGINT/SIGTERM.
//!
//! iceoryx2's own signal handling is disabled in every node and WaitSet this crate creates
//! (docs/model.md section 7); instead [`Shutdown::install`] registers one `ctrlc` handler (SIGINT and, with the
//! `termination` feature, SIGTERM and SIGHUP) that raises a process-wide flag. Event loops poll
//! [`Shutdown::requested`] (one relaxed atomic load) and return; the iceoryx2 resources are then
//! released by the normal drops. A second signal while the first is still being handled exits
//! the process immediately with status 130, for loops that do not return.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::Result;

/// A cloneable shutdown flag shared by all threads of a process.
#[derive(Debug, Clone, Default)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
}

static INSTALLED: OnceLock<Shutdown> = OnceLock::new();

impl Shutdown {
    /// A flag not connected to any signal (for tests and for embedding in a larger program that
    /// handles signals itself).
    pub fn new() -> Self {
        Self::default()
    }

    /// Installs the SIGINT/SIGTERM handler and returns the flag it raises.
    ///
    /// Calling it again returns the same flag (the handler is installed once per process).
    /// Fails if another part of the program already installed a `ctrlc` handler.
    pub fn install() -> Result<Self> {
        if let Some(existing) = INSTALLED.get() {
            return Ok(existing.clone());
        }
        let shutdown = Shutdown::new();
        let in_handler = shutdown.clone();
        ctrlc::set_handler(move || {
            if in_handler.flag.swap(true, Ordering::SeqCst) {
                tracing::warn!("second termination signal: exiting immediately");
                std::process::exit(130);
            }
            tracing::info!("termination signal received: shutting down (again to force)");
        })?;
        // A concurrent `install` in another thread would have failed in `set_handler` above.
        Ok(INSTALLED.get_or_init(|| shutdown).clone())
    }

    /// True once shutdown was requested (by a signal or [`Shutdown::request`]).
    #[inline]
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }

    /// Requests shutdown; every clone observes it.
    pub fn request(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_share_the_flag() {
        let a = Shutdown::new();
        let b = a.clone();
        assert!(!b.requested());
        a.request();
        assert!(b.requested());
        assert!(!Shutdown::new().requested());
    }
}
