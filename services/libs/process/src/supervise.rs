//! Child-process supervision: the one way the demo, the soak harness and the multi-process tests
//! start the project's binaries, watch them and stop them.
//!
//! A [`Child`] owns a started process and its two files in a scratch directory (`<label>.out`
//! for stdout, `<label>.log` for stderr, where its `tracing` log goes). It is started with
//! `RUST_LOG=info` and `NO_COLOR=1` unless the caller's environment sets them, in a process group
//! of its own (a terminal's Ctrl-C reaches the supervisor, which stops its children in order),
//! and with `PR_SET_PDEATHSIG` so that it gets SIGTERM if the supervisor dies. Dropping a `Child`
//! that still runs kills it: a failing supervisor leaves no process behind.
//!
//! ```no_run
//! use std::process::Command;
//! use std::time::Duration;
//! use wec_process::supervise::{Child, sibling};
//!
//! let dir = std::env::temp_dir();
//! let mut cmd = Command::new(sibling("wec-estimator")?);
//! cmd.args(["--prefix", "wec_example_"]);
//! let mut estimator = Child::start("estimator", cmd, &dir)?;
//! // ... run the deployment ...
//! let stopped = estimator.stop(Duration::from_secs(5));
//! assert!(stopped.clean(), "{}", estimator.log_tail(5));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Why a child could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SuperviseError {
    /// The binary is not where cargo puts it.
    #[error(
        "{0} not found: build the workspace's binaries first with \
         `cargo build --release --workspace --bins`"
    )]
    Missing(PathBuf),
    /// The running executable's directory cannot be found.
    #[error("locating the running executable: {0}")]
    CurrentExe(#[source] std::io::Error),
    /// A log file cannot be created.
    #[error("creating {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The process cannot be started.
    #[error("starting {label} ({program}): {source}")]
    Spawn {
        /// The child's label.
        label: String,
        /// The program.
        program: String,
        /// Why.
        source: std::io::Error,
    },
}

/// The directory of the project's binaries: that of the running executable, or its parent when
/// the executable is a test binary in cargo's `deps/`.
pub fn bin_dir() -> Result<PathBuf, SuperviseError> {
    let exe = std::env::current_exe().map_err(SuperviseError::CurrentExe)?;
    let mut dir = exe
        .parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| SuperviseError::CurrentExe(std::io::Error::other("no parent directory")))?;
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.pop();
    }
    Ok(dir)
}

/// The path of the project binary `name` next to the running one, or an error that says how to
/// build it.
pub fn sibling(name: &str) -> Result<PathBuf, SuperviseError> {
    let path = bin_dir()?.join(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(SuperviseError::Missing(path))
    }
}

/// How a child ended when it was stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stopped {
    /// Its exit status (`None` only if it could not be reaped).
    pub status: Option<ExitStatus>,
    /// Whether it had to be killed because it did not exit within the grace period.
    pub killed: bool,
}

impl Stopped {
    /// Exited by itself (or on SIGTERM) with code 0.
    pub fn clean(&self) -> bool {
        !self.killed && self.status.is_some_and(|s| s.success())
    }

    /// "exited cleanly (0)", "exited with code 3", "killed after the grace period", ...
    pub fn describe(&self) -> String {
        match (self.killed, self.status) {
            (true, _) => "killed after the grace period".into(),
            (false, Some(s)) if s.success() => "exited cleanly (0)".into(),
            (false, Some(s)) => format!("exited with {s}"),
            (false, None) => "could not be reaped".into(),
        }
    }
}

/// A started child process and its output files.
#[derive(Debug)]
pub struct Child {
    label: String,
    child: std::process::Child,
    out: PathBuf,
    log: PathBuf,
    status: Option<ExitStatus>,
    /// SIGTERM or SIGINT was sent: [`Child::stop`] does not send it again (the project's
    /// daemons take a second one as "exit at once").
    terminating: bool,
}

/// How often [`Child::wait`] looks at the child (a sleep, never a spin).
const POLL: Duration = Duration::from_millis(10);

impl Child {
    /// Starts `cmd`; its stdout goes to `<dir>/<label>.out`, its stderr to `<dir>/<label>.log`.
    pub fn start(label: &str, mut cmd: Command, dir: &Path) -> Result<Self, SuperviseError> {
        let out = dir.join(format!("{label}.out"));
        let log = dir.join(format!("{label}.log"));
        let create = |path: &Path| {
            File::create(path).map_err(|source| SuperviseError::Create {
                path: path.to_path_buf(),
                source,
            })
        };
        cmd.stdin(Stdio::null())
            .stdout(create(&out)?)
            .stderr(create(&log)?)
            .process_group(0);
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "info");
        }
        // The logs go to files: no terminal colour codes in them.
        if std::env::var_os("NO_COLOR").is_none() {
            cmd.env("NO_COLOR", "1");
        }
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let program = cmd.get_program().to_string_lossy().into_owned();
        let child = cmd.spawn().map_err(|source| SuperviseError::Spawn {
            label: label.to_string(),
            program,
            source,
        })?;
        tracing::debug!(label, pid = child.id(), "started");
        Ok(Self {
            label: label.to_string(),
            child,
            out,
            log,
            status: None,
            terminating: false,
        })
    }

    /// Its label.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The file its stderr (its log) goes to.
    pub fn log_path(&self) -> &Path {
        &self.log
    }

    /// The file its stdout goes to.
    pub fn out_path(&self) -> &Path {
        &self.out
    }

    /// Its exit status, if it has exited (reaps it).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        self.poll().is_none()
    }

    /// Sends `signal` (`libc::SIGTERM`, `SIGINT`, `SIGKILL`, `SIGSTOP`, ...) if it still runs.
    pub fn signal(&mut self, signal: i32) {
        if signal == libc::SIGTERM || signal == libc::SIGINT {
            self.terminating = true;
        }
        if self.poll().is_none() {
            // SAFETY: kill(2) on our own child, not yet reaped, so its pid is not reused.
            unsafe {
                libc::kill(self.child.id() as i32, signal);
            }
        }
    }

    /// Waits up to `timeout` for it to exit by itself; `None` if it still runs.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(POLL);
        }
    }

    /// SIGTERM (unless one was sent already: a second one means "exit at once" to the
    /// project's daemons), then up to `grace` for it to exit; SIGKILL after that.
    pub fn stop(&mut self, grace: Duration) -> Stopped {
        if !self.terminating {
            self.signal(libc::SIGTERM);
        }
        if let Some(status) = self.wait(grace) {
            return Stopped {
                status: Some(status),
                killed: false,
            };
        }
        self.kill()
    }

    /// SIGKILL, and reap it.
    pub fn kill(&mut self) -> Stopped {
        if let Some(status) = self.poll() {
            return Stopped {
                status: Some(status),
                killed: false,
            };
        }
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
        Stopped {
            status: self.status,
            killed: true,
        }
    }

    /// Its log (stderr) so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Its stdout so far.
    pub fn out_text(&self) -> String {
        std::fs::read_to_string(&self.out).unwrap_or_default()
    }

    /// The label, the log's path and its last `lines` lines, for an error message.
    pub fn log_tail(&self, lines: usize) -> String {
        let text = self.log_text();
        let all: Vec<&str> = text.lines().collect();
        let tail = all[all.len().saturating_sub(lines)..].join("\n    ");
        format!("{} (log {}):\n    {tail}", self.label, self.log.display())
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("wec-process-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn captures_output_and_reports_a_clean_exit() {
        let dir = scratch("clean");
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo out; echo err >&2"]);
        let mut c = Child::start("sh", cmd, &dir).unwrap();
        let status = c.wait(Duration::from_secs(30)).expect("sh exits");
        assert!(status.success());
        assert_eq!(c.out_text(), "out\n");
        assert_eq!(c.log_text(), "err\n");
        assert!(c.log_tail(1).contains("err"));
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn stop_terminates_and_a_stubborn_child_is_killed() {
        let dir = scratch("stop");
        let mut cmd = Command::new("sleep");
        cmd.arg("60");
        let mut c = Child::start("sleep", cmd, &dir).unwrap();
        assert!(c.running());
        let s = c.stop(Duration::from_secs(30));
        assert!(!s.killed, "sleep exits on SIGTERM");
        assert!(!s.clean(), "by a signal, not with code 0");

        let mut cmd = Command::new("sh");
        cmd.args(["-c", "trap '' TERM; sleep 60"]);
        let mut c = Child::start("stubborn", cmd, &dir).unwrap();
        std::thread::sleep(Duration::from_millis(200));
        let s = c.stop(Duration::from_millis(300));
        assert!(s.killed);
        assert_eq!(s.describe(), "killed after the grace period");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_missing_binary_says_how_to_build_it() {
        let e = sibling("no-such-wec-binary").unwrap_err();
        assert!(e.to_string().contains("cargo build --release"), "{e}");
    }
}
