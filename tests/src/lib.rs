//! Support for the multi-process tests: start the project's binaries as a user would, each test
//! in its own iceoryx2 deployment (prefix), one test at a time, and clean up what it created.
//!
//! The binaries are those of `cargo build --release --workspace --bins` (`scripts/test` builds
//! them before running the tests).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use wec_process::supervise::Child;

/// Multi-process tests in one test binary run one at a time: the machine has 2 cores and each
/// test starts several processes.
static SERIAL: Mutex<()> = Mutex::new(());
static COUNTER: AtomicU32 = AtomicU32::new(0);

/// Whether the long variants (soak, fault loops) were asked for (`WEC_LONG=1`).
pub fn long_runs() -> bool {
    std::env::var("WEC_LONG").is_ok_and(|v| v == "1")
}

/// The path of a project binary; panics with the command that builds it when absent.
pub fn bin(name: &str) -> PathBuf {
    wec_process::supervise::sibling(name).unwrap_or_else(|e| panic!("{e} (scripts/test does)"))
}

/// One test's deployment: a unique iceoryx2 prefix, a scratch directory, the processes it
/// started (through the project's one supervisor, `wec_process::supervise`). Dropping it kills
/// what is still running and removes the prefix's shared memory.
pub struct Deployment {
    /// The iceoryx2 prefix of this test.
    pub prefix: String,
    /// Scratch directory for logs and records.
    pub dir: PathBuf,
    children: Vec<Child>,
    /// Further prefixes of this test (other "hosts"), cleaned up with the first.
    extra_prefixes: Vec<String>,
    _serial: MutexGuard<'static, ()>,
}

impl Deployment {
    /// A new deployment for test `name` (short, file-name safe).
    pub fn new(name: &str) -> Self {
        let serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let prefix = format!("wt{}x{}_", std::process::id(), n);
        let dir =
            std::env::temp_dir().join(format!("wec-tests-{}-{}-{}", std::process::id(), n, name));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        Self {
            prefix,
            dir,
            children: Vec::new(),
            extra_prefixes: Vec::new(),
            _serial: serial,
        }
    }

    /// A second (third, ...) iceoryx2 prefix of this test: another deployment standing for
    /// another host. Start processes in it with [`start_in`](Self::start_in); its files are
    /// removed with the test's.
    pub fn extra_prefix(&mut self) -> String {
        // `wt<pid>x<n>b<k>_`: neither starts with the other (iceoryx2 finds a deployment's
        // files by their prefix)
        let base = self.prefix.trim_end_matches('_');
        let prefix = format!("{base}b{}_", self.extra_prefixes.len() + 1);
        self.extra_prefixes.push(prefix.clone());
        prefix
    }

    /// As [`start`](Self::start), in deployment `prefix` (one of [`extra_prefix`](Self::extra_prefix)).
    pub fn start_in(&mut self, prefix: &str, label: &str, name: &str, args: &[&str]) -> u32 {
        let mut cmd = Command::new(bin(name));
        cmd.args(args).args(["--prefix", prefix]);
        self.spawn(label, cmd)
    }

    /// A path in the scratch directory.
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// Starts binary `name` with `args` and `--prefix`; its stderr and stdout go to
    /// `<label>.log` / `<label>.out` in the scratch directory.
    pub fn start(&mut self, label: &str, name: &str, args: &[&str]) -> u32 {
        self.start_with(label, name, args, true)
    }

    /// As [`start`](Self::start), choosing whether to add `--prefix`.
    pub fn start_with(&mut self, label: &str, name: &str, args: &[&str], with_prefix: bool) -> u32 {
        let mut cmd = Command::new(bin(name));
        cmd.args(args);
        if with_prefix {
            cmd.args(["--prefix", &self.prefix]);
        }
        self.spawn(label, cmd)
    }

    /// Starts an arbitrary command (e.g. the Python client) under this deployment.
    pub fn spawn(&mut self, label: &str, cmd: Command) -> u32 {
        let child = Child::start(label, cmd, &self.dir)
            .unwrap_or_else(|e| panic!("cannot start {label}: {e}"));
        let pid = child.pid();
        self.children.push(child);
        pid
    }

    fn child_mut(&mut self, label: &str) -> &mut Child {
        self.children
            .iter_mut()
            .rev()
            .find(|c| c.label() == label)
            .unwrap_or_else(|| panic!("no process labelled {label}"))
    }

    /// Sends `signal` (libc::SIGTERM, SIGKILL, SIGINT) to the process labelled `label`.
    pub fn signal(&mut self, label: &str, signal: i32) {
        self.child_mut(label).signal(signal);
    }

    /// Waits up to `timeout` for the process to exit; `None` if it is still running.
    pub fn wait(&mut self, label: &str, timeout: Duration) -> Option<ExitStatus> {
        self.child_mut(label).wait(timeout)
    }

    /// Waits for a clean exit (code 0) within `timeout`, or panics with the process's log.
    pub fn expect_success(&mut self, label: &str, timeout: Duration) {
        match self.wait(label, timeout) {
            Some(s) if s.success() => {}
            Some(s) => panic!("{label} exited with {s}\n{}", self.log(label)),
            None => panic!(
                "{label} still running after {timeout:?}\n{}",
                self.log(label)
            ),
        }
    }

    /// Stops a process with SIGTERM and asserts it exits 0 within `timeout`.
    pub fn stop(&mut self, label: &str, timeout: Duration) {
        self.signal(label, libc::SIGTERM);
        self.expect_success(label, timeout);
    }

    /// Whether the process is still running.
    pub fn running(&mut self, label: &str) -> bool {
        self.child_mut(label).running()
    }

    /// The stderr (log) and stdout of a process so far.
    pub fn log(&self, label: &str) -> String {
        format!(
            "--- {label} stderr ---\n{}\n--- {label} stdout ---\n{}",
            self.stderr(label),
            self.stdout(label)
        )
    }

    /// The stderr (the `tracing` log) of a process so far.
    pub fn stderr(&self, label: &str) -> String {
        std::fs::read_to_string(self.path(&format!("{label}.log"))).unwrap_or_default()
    }

    /// The stdout of a process so far.
    pub fn stdout(&self, label: &str) -> String {
        std::fs::read_to_string(self.path(&format!("{label}.out"))).unwrap_or_default()
    }

    /// Waits until `label`'s stderr contains `needle` (polling every 20 ms), up to `timeout`.
    pub fn wait_for_log(&self, label: &str, needle: &str, timeout: Duration) -> bool {
        wait_until(timeout, || self.stderr(label).contains(needle))
    }

    /// Files under /dev/shm and iceoryx2's directories that still carry this test's prefix.
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut found = Vec::new();
        for root in [
            "/dev/shm",
            "/tmp/iceoryx2",
            "/tmp/iceoryx2/services",
            "/tmp/iceoryx2/nodes",
        ] {
            if let Ok(rd) = std::fs::read_dir(root) {
                for e in rd.flatten() {
                    if e.file_name().to_string_lossy().starts_with(&self.prefix) {
                        found.push(e.path());
                    }
                }
            }
        }
        found
    }
}

impl Drop for Deployment {
    fn drop(&mut self) {
        // Dropping a Child kills it if it still runs.
        self.children.clear();
        for prefix in std::iter::once(&self.prefix).chain(&self.extra_prefixes) {
            let _ = wec_transport::cleanup_dead_nodes(prefix);
            let _ = wec_transport::remove_prefix_files(prefix);
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Polls `cond` every 20 ms until it holds or `timeout` passes.
pub fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    loop {
        if cond() {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A CSV file read as a header and rows of fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Csv {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, as text (compare as text for bit-exact equality of round-tripped f64).
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    /// Reads a CSV file written by one of the project's tools, as text
    /// ([`wec_formats::read_table`]: blank and `#` lines skipped, fields trimmed).
    pub fn read(path: &Path) -> Csv {
        let (header, rows) = wec_formats::read_table(path).unwrap_or_else(|e| panic!("{e}"));
        Csv { header, rows }
    }

    /// A `t_s` column as exact sample times in nanoseconds ([`wec_formats::parse_t_s`]).
    pub fn times_ns(&self, name: &str) -> Vec<u64> {
        let c = self.col(name);
        self.rows
            .iter()
            .map(|r| wec_formats::parse_t_s(&r[c]).expect("a time"))
            .collect()
    }

    /// The index of a column.
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// A column parsed as f64.
    pub fn f64s(&self, name: &str) -> Vec<f64> {
        let c = self.col(name);
        self.rows
            .iter()
            .map(|r| r[c].parse().expect("number"))
            .collect()
    }

    /// A column parsed as u64.
    pub fn u64s(&self, name: &str) -> Vec<u64> {
        let c = self.col(name);
        self.rows
            .iter()
            .map(|r| r[c].parse().expect("integer"))
            .collect()
    }
}

/// What `wec-record` logs once it has subscribed (tests wait for it before starting a publisher).
pub const RECORDER_READY: &str = "recording";

// ----- comparing a client's estimates CSV with wec-record's ------------------------------------

/// The CSV columns of `wec-record --topic estimate`, which the C and Python clients write too.
pub const ESTIMATE_COLUMNS: [&str; 9] = [
    "t_s", "f_ex_n", "v_mps", "z_m", "var_f_ex", "var_v", "nis", "flags", "seq",
];

/// Two f64 fields are the same value bit for bit (NaN equals NaN: the text carries no payload).
pub fn same_f64(a: &str, b: &str) -> bool {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
        _ => false,
    }
}

/// Rows of an estimates CSV by `seq`, checking the header and that no seq comes twice.
pub fn by_seq(csv: &Csv, what: &str) -> std::collections::BTreeMap<u64, Vec<String>> {
    assert_eq!(csv.header, ESTIMATE_COLUMNS, "{what}: CSV columns");
    let seq = csv.col("seq");
    let mut rows = std::collections::BTreeMap::new();
    for row in &csv.rows {
        assert_eq!(row.len(), ESTIMATE_COLUMNS.len(), "{what}: row {row:?}");
        let s: u64 = row[seq]
            .parse()
            .unwrap_or_else(|_| panic!("{what}: seq in {row:?}"));
        assert!(
            rows.insert(s, row.clone()).is_none(),
            "{what}: seq {s} twice"
        );
    }
    rows
}

/// Sequence numbers missing between the first and the last row.
pub fn gaps(rows: &std::collections::BTreeMap<u64, Vec<String>>) -> u64 {
    match (rows.keys().next(), rows.keys().next_back()) {
        (Some(first), Some(last)) => last - first + 1 - rows.len() as u64,
        _ => 0,
    }
}

/// Columns of [`ESTIMATE_COLUMNS`] holding an f64 other than `t_s` (which is exact decimal text).
pub const FLOAT_COLUMNS: [&str; 6] = ["f_ex_n", "v_mps", "z_m", "var_f_ex", "var_v", "nis"];

/// Compares a client's estimate rows with `wec-record`'s for the sequence numbers `seqs`: every
/// float bit for bit, `t_s`, `flags` and `seq` as the same text. Panics naming the first field
/// that differs; returns how many fields are also textually identical.
pub fn compare_with_record<'a>(
    record: &std::collections::BTreeMap<u64, Vec<String>>,
    client: &std::collections::BTreeMap<u64, Vec<String>>,
    seqs: impl IntoIterator<Item = &'a u64>,
    client_name: &str,
) -> usize {
    let mut textual = 0usize;
    for seq in seqs {
        let (r, c) = (&record[seq], &client[seq]);
        for (i, col) in ESTIMATE_COLUMNS.iter().enumerate() {
            if FLOAT_COLUMNS.contains(col) {
                assert!(
                    same_f64(&r[i], &c[i]),
                    "seq {seq}: {col} differs: wec-record {} vs {client_name} {}",
                    r[i],
                    c[i]
                );
            } else {
                assert_eq!(
                    r[i], c[i],
                    "seq {seq}: {col} differs: wec-record {} vs {client_name} {}",
                    r[i], c[i]
                );
            }
            textual += usize::from(r[i] == c[i]);
        }
    }
    textual
}

/// Starts `wec-estimator` with `args`, labelled `estimator`, and waits (up to 2 minutes) until
/// it serves: every thread has opened its topics and it logged `estimator running`.
pub fn start_estimator(d: &mut Deployment, args: &[&str]) {
    d.start("estimator", "wec-estimator", args);
    assert!(
        d.wait_for_log("estimator", "estimator running", Duration::from_secs(120)),
        "wec-estimator did not log `estimator running`\n{}",
        d.log("estimator")
    );
}

/// Starts `wec-estimator` (WEC 0, EKF) and, once it runs, `wec-record` of its estimates into
/// `out`, labelled `estimator` and `record`; waits until the recorder has subscribed.
pub fn start_estimator_and_recorder(d: &mut Deployment, out: &Path) {
    start_estimator(d, &["--wec-ids", "0", "--filter", "ekf"]);
    let out = out.to_str().expect("a UTF-8 path");
    d.start(
        "record",
        "wec-record",
        &[
            "--topic",
            "estimate",
            "--wec",
            "0",
            "--filter",
            "ekf",
            "--out",
            out,
            "--duration",
            "300",
        ],
    );
    assert!(
        d.wait_for_log("record", RECORDER_READY, Duration::from_secs(60)),
        "wec-record did not subscribe within 60 s\n{}",
        d.log("record")
    );
}
