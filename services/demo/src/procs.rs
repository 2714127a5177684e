//! Starting the project's binaries as child processes and stopping them cleanly.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};

/// The directory of the running executable, where cargo puts the sibling binaries.
pub fn bin_dir() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the demo executable")?;
    Ok(exe
        .parent()
        .context("the executable has no directory")?
        .to_path_buf())
}

/// A sibling binary, or an error that says how to build it.
pub fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let path = bin_dir()?.join(name);
    if !path.exists() {
        bail!(
            "{} not found: build the workspace's binaries first with \
             `cargo build --release --workspace --bins` (./scripts/demo does)",
            path.display()
        );
    }
    Ok(path)
}

/// A child process with its log files.
#[derive(Debug)]
pub struct Proc {
    /// Short name for messages.
    pub label: String,
    child: Child,
    /// Where its stderr (its log) goes.
    pub log: PathBuf,
    status: Option<ExitStatus>,
}

impl Proc {
    /// Starts `bin` with `args`; stdout and stderr go to `<dir>/<label>.{out,log}`.
    pub fn start(label: &str, bin: &Path, args: &[String], dir: &Path) -> anyhow::Result<Self> {
        let out = dir.join(format!("{label}.out"));
        let log = dir.join(format!("{label}.log"));
        let child = Command::new(bin)
            .args(args)
            .stdin(Stdio::null())
            .stdout(File::create(&out).with_context(|| format!("creating {}", out.display()))?)
            .stderr(File::create(&log).with_context(|| format!("creating {}", log.display()))?)
            .spawn()
            .with_context(|| format!("starting {}", bin.display()))?;
        Ok(Self {
            label: label.to_string(),
            child,
            log,
            status: None,
        })
    }

    /// The exit status if it has exited.
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// SIGTERM, then wait up to `grace`; SIGKILL after that. Returns the exit status.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if self.poll().is_some() {
            return self.status;
        }
        // SAFETY: kill(2) on our own child, not yet reaped.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        if let Some(s) = self.wait(grace) {
            return Some(s);
        }
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
        self.status
    }

    /// Waits up to `timeout` for the process to exit by itself.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.poll()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
