//! The Python client package (`examples/python/wec_client`) and its controller example
//! (`examples/python/controller.py`) against the Rust side.
//!
//! * `python_structs_match_rust_layout`: the ctypes structures of `wec_client.messages` and the
//!   numpy dtypes of `wec_client.arrays` have the size, alignment, type name and field offsets
//!   of the Rust types, and the package's constants (flags, QoS) are the Rust ones.
//! * `python_client_receives_rust_publisher_bit_for_bit`: the client, started first (so it
//!   creates the services), receives what a Rust `TopicPublisher<Estimate>` (opening them with
//!   `TopicSpec::STREAM`) sends, and records it textually identical to Rust's `{}` formatting,
//!   awkward values included (NaN, infinities, -0, subnormals, 1e-7, 1e300, rounding ties).
//! * `python_client_matches_wec_record`: the deployment as a user runs it — `wec-estimator`,
//!   `wec-record` and the Python client subscribed to WEC 0's EKF estimates, then `wec-sim run`
//!   for 5 s at 1 kHz; the two recordings agree bit for bit over their common sequence numbers,
//!   which cover the run without a gap.
//! * `python_package_tests_pass_against_the_daemon`: the package's own pytest suite
//!   (`examples/python/tests`), which starts `wec-estimator`, `wec-sim` and `wec-soak` from this
//!   build and publishes sensor samples and farm batches from Python, passes.
//!
//! The Python interpreter is `$WEC_PYTHON` (scripts/test and .ci/run set it to a virtual
//! environment made from `examples/python/requirements.txt`: `iceoryx2==0.10.0`, numpy,
//! pytest), else `target/venv/bin/python` if it exists. The package is used from the source
//! tree (`examples/python` on `sys.path` / `PYTHONPATH`), not installed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use wec_messages::*;
use wec_tests::{
    Csv, Deployment, ESTIMATE_COLUMNS, FLOAT_COLUMNS, by_seq, compare_with_record, gaps, same_f64,
    start_estimator_and_recorder,
};
use wec_transport::{
    BATCH_QOS, TICK_MAX_LISTENERS, TICK_MAX_NODES, TICK_MAX_NOTIFIERS, TopicPublisher, TopicSpec,
    monotonic_ns, open_node, sleep_until_monotonic_ns,
};

fn workspace_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

fn examples_dir() -> PathBuf {
    workspace_dir().join("examples").join("python")
}

/// The Python interpreter with the iceoryx2 package.
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("WEC_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let venv = workspace_dir().join("target/venv/bin/python");
    assert!(
        venv.exists(),
        "no Python with the iceoryx2 package: set WEC_PYTHON, or run ./scripts/test, which makes \
         target/venv (python3 -m venv target/venv && target/venv/bin/pip install -r \
         examples/python/requirements.txt)"
    );
    venv
}

/// The Python client's command line (prefix, WEC 0, EKF, recording to `record`).
fn controller(d: &Deployment, record: &Path) -> Command {
    let mut cmd = Command::new(python());
    cmd.arg(examples_dir().join("controller.py"))
        .args(["--prefix", &d.prefix, "--wec", "0", "--filter", "ekf"])
        .args(["--duration", "120", "--record"])
        .arg(record)
        .env("PYTHONUNBUFFERED", "1")
        .env("PYTHONDONTWRITEBYTECODE", "1");
    cmd
}

/// Starts the Python client and waits for its `ready:` line.
fn start_controller(d: &mut Deployment, record: &Path) {
    let cmd = controller(d, record);
    d.spawn("python", cmd);
    assert!(
        d.wait_for_log("python", "ready:", Duration::from_secs(30)),
        "the Python client did not subscribe within 30 s\n{}",
        d.log("python")
    );
}

/// The client's final `summary:` line (samples, lost, latency percentiles).
fn summary(d: &Deployment, label: &str) -> String {
    let log = d.stderr(label);
    log.lines()
        .find(|l| l.starts_with("summary:"))
        .unwrap_or_else(|| panic!("no summary line\n{}", d.log(label)))
        .to_string()
}

// ---------------------------------------------------------------------------------------------

#[derive(Debug)]
struct RustLayout {
    name: &'static str,
    size: usize,
    align: usize,
    type_name: &'static str,
    /// (field, offset, size, "u64" | "u32" | "f64" | "f64[64]")
    fields: Vec<(&'static str, usize, usize, String)>,
}

/// The wire type of a field as the Python side and messages/README.md write it: `u64`, `u32`,
/// `f64`, or an array as `f64[64]` (Rust's `[f64; 64]`).
fn type_of<T>(_: &T) -> String {
    let ty = std::any::type_name::<T>();
    match ty
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'))
        .and_then(|t| t.split_once("; "))
    {
        Some((elem, len)) => format!("{elem}[{len}]"),
        None => ty.to_string(),
    }
}

macro_rules! rust_layout {
    ($t:ident { $($f:ident),+ $(,)? }) => {{
        let v = $t::default();
        let $t { $($f: _),+ } = v; // exhaustive: every Rust field is listed
        RustLayout {
            name: stringify!($t),
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            type_name: $t::TYPE_NAME,
            fields: vec![$((
                stringify!($f),
                core::mem::offset_of!($t, $f),
                size_of_val(&v.$f),
                type_of(&v.$f),
            )),+],
        }
    }};
}

#[test]
fn python_structs_match_rust_layout() {
    let rust = [
        rust_layout!(SensorSample {
            seq,
            sample_time_ns,
            send_time_ns,
            z_m,
            f_em_n,
            wec_id,
            flags
        }),
        rust_layout!(Estimate {
            seq,
            sample_time_ns,
            sensor_send_time_ns,
            receive_time_ns,
            send_time_ns,
            f_ex_n,
            v_mps,
            z_m,
            var_f_ex_n2,
            var_v_m2ps2,
            var_z_m2,
            innovation_m,
            nis,
            wec_id,
            filter_kind,
            flags,
            _reserved
        }),
        rust_layout!(PlantTruth {
            seq,
            sample_time_ns,
            send_time_ns,
            eta_m,
            f_ex_n,
            z_m,
            v_mps,
            f_em_n,
            power_w,
            wec_id,
            flags
        }),
        rust_layout!(ExcitationForecast {
            seq,
            sample_time_ns,
            sensor_send_time_ns,
            send_time_ns,
            horizon_step_s,
            f_ex_n,
            var_f_ex_n2,
            wec_id,
            filter_kind,
            horizon_count,
            flags
        }),
        rust_layout!(PtoCommand {
            seq,
            source_seq,
            sensor_send_time_ns,
            send_time_ns,
            force_n,
            damping_n_s_per_m,
            stiffness_n_per_m,
            wec_id,
            _reserved
        }),
        rust_layout!(EstimatorStatus {
            send_time_ns,
            uptime_ns,
            received,
            used,
            rejected,
            dropped,
            gap_filled,
            gated,
            resets,
            published,
            last_seq,
            last_sample_age_ns,
            proc_p50_ns,
            proc_p99_ns,
            proc_max_ns,
            input_rate_hz,
            wec_id,
            filter_kind,
            flags,
            wait_mode,
            sample_period_ns
        }),
    ];
    let stream = TopicSpec::STREAM;
    let heartbeat = TopicSpec::HEARTBEAT;
    let qos = |s: &TopicSpec| {
        format!(
            "{} {} {} {} {} {} {}",
            s.max_publishers,
            s.max_subscribers,
            s.max_nodes,
            s.subscriber_max_buffer_size,
            s.subscriber_max_borrowed_samples,
            s.history_size,
            if s.safe_overflow { "True" } else { "False" }
        )
    };
    let constants: Vec<(&str, String)> = vec![
        ("SENSOR_Z_VALID", SENSOR_Z_VALID.to_string()),
        ("SENSOR_F_EM_VALID", SENSOR_F_EM_VALID.to_string()),
        ("ESTIMATE_CONVERGING", ESTIMATE_CONVERGING.to_string()),
        ("ESTIMATE_GAP_FILLED", ESTIMATE_GAP_FILLED.to_string()),
        (
            "ESTIMATE_SAMPLE_REJECTED",
            ESTIMATE_SAMPLE_REJECTED.to_string(),
        ),
        ("ESTIMATE_UPDATE_GATED", ESTIMATE_UPDATE_GATED.to_string()),
        ("ESTIMATE_FILTER_RESET", ESTIMATE_FILTER_RESET.to_string()),
        ("ESTIMATE_STALE_INPUT", ESTIMATE_STALE_INPUT.to_string()),
        ("STATUS_STALE_INPUT", STATUS_STALE_INPUT.to_string()),
        ("STATUS_CONVERGING", STATUS_CONVERGING.to_string()),
        ("STATUS_RT_DEGRADED", STATUS_RT_DEGRADED.to_string()),
        ("STATUS_SHUTTING_DOWN", STATUS_SHUTTING_DOWN.to_string()),
        ("TRUTH_PTO_ACTIVE", TRUTH_PTO_ACTIVE.to_string()),
        ("TRUTH_PTO_FALLBACK", TRUTH_PTO_FALLBACK.to_string()),
        ("TRUTH_PTO_SATURATED", TRUTH_PTO_SATURATED.to_string()),
        ("TRUTH_COMMAND_REJECTED", TRUTH_COMMAND_REJECTED.to_string()),
        ("TRUTH_COMMAND_CLAMPED", TRUTH_COMMAND_CLAMPED.to_string()),
        ("TRUTH_END_STOP", TRUTH_END_STOP.to_string()),
        ("FILTER_KIND_EKF", FilterKind::Ekf.as_u32().to_string()),
        ("FILTER_KIND_KF", FilterKind::Kf.as_u32().to_string()),
        ("WAIT_MODE_EVENT", WAIT_MODE_EVENT.to_string()),
        ("WAIT_MODE_BUSY_POLL", WAIT_MODE_BUSY_POLL.to_string()),
        ("WAIT_MODE_PREDICTIVE", WAIT_MODE_PREDICTIVE.to_string()),
        ("STREAM_QOS", qos(&stream)),
        ("HEARTBEAT_QOS", qos(&heartbeat)),
        ("BATCH_QOS", qos(&BATCH_QOS)),
        (
            "TICK_QOS",
            format!("{TICK_MAX_NOTIFIERS} {TICK_MAX_LISTENERS} {TICK_MAX_NODES}"),
        ),
        ("SENSORS_TICK_SERVICE", SENSORS_TICK_SERVICE.to_string()),
        ("ESTIMATES_TICK_SERVICE", ESTIMATES_TICK_SERVICE.to_string()),
        ("FARM_SENSORS_SERVICE", FARM_SENSORS_SERVICE.to_string()),
        (
            "farm_estimate_service('kf')",
            farm_estimate_service(FilterKind::Kf),
        ),
        (
            "estimate_service(3, 'kf')",
            estimate_service(3, FilterKind::Kf),
        ),
        (
            "status_service(3, 'ekf')",
            status_service(3, FilterKind::Ekf),
        ),
        ("sensors_service(3)", sensors_service(3)),
        ("truth_service(3)", truth_service(3)),
        ("pto_command_service(3)", pto_command_service(3)),
        (
            "forecast_service(3, 'ekf')",
            forecast_service(3, FilterKind::Ekf),
        ),
        ("FORECAST_MAX_HORIZONS", FORECAST_MAX_HORIZONS.to_string()),
    ];
    // The same script for every constant: `print(<expression>)`, with the QoS dicts flattened.
    let mut script = String::from(
        "import sys\nsys.path.insert(0, sys.argv[1])\nimport wec_client.messages as w\n\
         import wec_client.arrays as a\n\
         print(w.layout())\n\
         kinds = {'<u8': 'u64', '<u4': 'u32', '<f8': 'f64'}\n\
         for t in w.PAYLOADS:\n    d = a.DTYPES[t]\n    print('dtypesize', t.__name__, d.itemsize)\n    \
         for f in d.names:\n        ft, off = d.fields[f][:2]\n        \
         k = kinds[ft.subdtype[0].str] + '[%d]' % ft.shape[0] if ft.subdtype else kinds.get(ft.str, ft.str)\n        \
         print('dtype', t.__name__ + '.' + f, off, ft.itemsize, k)\n\
         def qos(d):\n    return ' '.join(str(d[k]) for k in ('max_publishers', \
         'max_subscribers', 'max_nodes', 'subscriber_max_buffer_size', \
         'subscriber_max_borrowed_samples', 'history_size', 'enable_safe_overflow'))\n\
         def tick(d):\n    return ' '.join(str(d[k]) for k in ('max_notifiers', 'max_listeners', \
         'max_nodes'))\n",
    );
    for (name, _) in &constants {
        let expr = match *name {
            "STREAM_QOS" | "HEARTBEAT_QOS" | "BATCH_QOS" => format!("qos(w.{name})"),
            "TICK_QOS" => format!("tick(w.{name})"),
            n => format!("w.{n}"),
        };
        script.push_str(&format!(
            "print('const', {name:?}.replace(' ', ''), {expr})\n"
        ));
    }
    script.push_str("print('const DEFAULT_PREFIX', w.DEFAULT_PREFIX)\n");
    let out = Command::new(python())
        .arg("-c")
        .arg(&script)
        .arg(examples_dir())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "python failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: BTreeMap<String, String> = text
        .lines()
        .map(|l| {
            let mut it = l.splitn(3, ' ');
            let kind = it.next().unwrap();
            let key = it.next().unwrap_or("");
            (format!("{kind} {key}"), it.next().unwrap_or("").to_string())
        })
        .collect();
    let get = |key: &str| {
        lines
            .get(key)
            .unwrap_or_else(|| panic!("python printed no `{key}`:\n{text}"))
            .as_str()
    };
    let mut fields = 0;
    for t in &rust {
        assert_eq!(
            get(&format!("type {}", t.name)),
            format!("{} {} {}", t.size, t.align, t.type_name),
            "Python {}: size, alignment, type name",
            t.name
        );
        let mut end = 0;
        for (f, offset, size, ty) in &t.fields {
            let (f, offset, size) = (*f, *offset, *size);
            assert_eq!(offset, end, "Rust {}.{f}: padding before it", t.name);
            end = offset + size;
            assert_eq!(
                get(&format!("field {}.{f}", t.name)),
                format!("{offset} {size} {ty}"),
                "Python {}.{f}: offset, size, type",
                t.name
            );
            assert_eq!(
                get(&format!("dtype {}.{f}", t.name)),
                format!("{offset} {size} {ty}"),
                "numpy dtype of {}: {f}: offset, size, type",
                t.name
            );
            fields += 1;
        }
        assert_eq!(end, t.size, "Rust {}: padding at the end", t.name);
        assert_eq!(
            get(&format!("dtypesize {}", t.name)),
            t.size.to_string(),
            "numpy dtype of {}: item size",
            t.name
        );
        // Python has no field that Rust lacks (neither in ctypes nor in numpy).
        for kind in ["field", "dtype"] {
            let python_fields = lines
                .keys()
                .filter(|k| k.starts_with(&format!("{kind} {}.", t.name)))
                .count();
            assert_eq!(
                python_fields,
                t.fields.len(),
                "Python {}: number of fields ({kind})",
                t.name
            );
        }
    }
    for (name, value) in &constants {
        assert_eq!(
            get(&format!("const {}", name.replace(' ', ""))),
            value,
            "Python {name}"
        );
    }
    let header = std::fs::read_to_string(workspace_dir().join("messages/include/wec_messages.h"))
        .expect("messages/include/wec_messages.h");
    let prefix = get("const DEFAULT_PREFIX");
    assert!(
        header.contains(&format!("#define WEC_DEFAULT_PREFIX \"{prefix}\"")),
        "Python DEFAULT_PREFIX {prefix:?} differs from the C header's WEC_DEFAULT_PREFIX"
    );
    eprintln!(
        "Python: {} payloads, {fields} fields (ctypes and numpy), {} constants match Rust",
        rust.len(),
        constants.len()
    );
}

// ---------------------------------------------------------------------------------------------

/// Values that are easy to get wrong in a CSV: every one must come back with the same bits.
const AWKWARD: [f64; 22] = [
    0.0,
    -0.0,
    1.0,
    -1.5,
    0.1,
    0.30000000000000004,
    1e-7,
    -2.5e-5,
    1e300,
    -1e-300,
    5e-324,
    2.2250738585072014e-308,
    f64::MAX,
    f64::MIN,
    1e21,
    123456789012345680.0,
    // exact ties between two shortest representations (Rust rounds half up, Python half even)
    f64::from_bits(0x4308_b053_d66d_41ea), // 868659195914301.25: Rust ...301.3, Python repr ...301.2
    f64::from_bits(0xc2e6_ea3c_8367_fff4), // -201562347225087.625
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    std::f64::consts::PI,
];

#[test]
fn python_client_receives_rust_publisher_bit_for_bit() {
    let mut d = Deployment::new("pyrust");
    let record = d.path("python.csv");
    // The client first: it creates both services, the Rust publisher then opens them with
    // TopicSpec::STREAM, which fails unless the client created them compatibly.
    start_controller(&mut d, &record);

    let node = open_node(&d.prefix, "test_estimate_publisher").expect("node");
    let publisher = TopicPublisher::<Estimate>::open(&node, &estimate_service(0, FilterKind::Ekf))
        .expect("the Rust publisher opens the services the Python client created");
    let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let n = 2000u64;
    let mut sent = Vec::new();
    let start = monotonic_ns();
    for seq in 0..n {
        sleep_until_monotonic_ns(start + seq * 1_000_000); // 1 kHz
        let pick = |k: u64| AWKWARD[((seq + k) % AWKWARD.len() as u64) as usize];
        let e = Estimate {
            seq,
            // ns counts of every size (t_s is written exactly from the integer ns)
            sample_time_ns: if seq % 3 == 0 {
                seq * 1_000_000
            } else {
                next() >> (seq % 20)
            },
            sensor_send_time_ns: 0,
            receive_time_ns: next(),
            send_time_ns: 0,
            f_ex_n: if seq % 2 == 0 {
                pick(0)
            } else {
                f64::from_bits(next())
            },
            v_mps: pick(1),
            z_m: (next() >> 11) as f64 / (1u64 << 53) as f64 * 1e-3,
            var_f_ex_n2: pick(5),
            var_v_m2ps2: f64::from_bits(next()),
            var_z_m2: 0.0,
            innovation_m: 0.0,
            nis: pick(11),
            wec_id: 0,
            filter_kind: FilterKind::Ekf.as_u32(),
            flags: (next() as u32) & 0x3f,
            _reserved: 0,
        };
        publisher
            .send_with(|s| {
                *s = e;
                s.sensor_send_time_ns = monotonic_ns();
            })
            .expect("send");
        sent.push(e);
    }
    // Let the client drain its queue, then stop it (SIGTERM: it closes the CSV and exits 0).
    std::thread::sleep(Duration::from_millis(500));
    d.stop("python", Duration::from_secs(10));
    drop(publisher);
    drop(node);

    let got = by_seq(&Csv::read(&record), "python.csv");
    assert_eq!(
        got.len() as u64,
        n,
        "Python received {} of {n} estimates",
        got.len()
    );
    let mut textual = 0;
    for e in &sent {
        let row = &got[&e.seq];
        let expected = [
            wec_formats::t_s_text(e.sample_time_ns),
            format!("{}", e.f_ex_n),
            format!("{}", e.v_mps),
            format!("{}", e.z_m),
            format!("{}", e.var_f_ex_n2),
            format!("{}", e.var_v_m2ps2),
            format!("{}", e.nis),
            format!("{}", e.flags),
            format!("{}", e.seq),
        ];
        for (i, col) in ESTIMATE_COLUMNS.iter().enumerate() {
            if *col == "t_s" {
                assert_eq!(row[i], expected[i], "seq {}: t_s", e.seq);
            } else if FLOAT_COLUMNS.contains(col) {
                assert!(
                    same_f64(&row[i], &expected[i]),
                    "seq {}: {col} Python {} vs Rust {}",
                    e.seq,
                    row[i],
                    expected[i]
                );
            }
            assert_eq!(
                row[i], expected[i],
                "seq {}: {col} not formatted as Rust's {{}}",
                e.seq
            );
            textual += 1;
        }
    }
    let s = summary(&d, "python");
    assert!(
        s.contains(&format!("received {n} estimates")) && s.contains("lost 0"),
        "{s}"
    );
    let stdout = d.stdout("python");
    assert!(
        stdout
            .lines()
            .any(|l| l.contains("f_ex=") && l.contains("latency")),
        "no per-second line with f_ex and latency:\n{stdout}"
    );
    eprintln!("Python client: {n} estimates, {textual} fields identical to Rust; {s}");
}

// ---------------------------------------------------------------------------------------------

#[test]
fn python_client_matches_wec_record() {
    let mut d = Deployment::new("pyclient");
    let rust_csv = d.path("rust.csv");
    let python_csv = d.path("python.csv");

    start_estimator_and_recorder(&mut d, &rust_csv);
    start_controller(&mut d, &python_csv);

    d.start(
        "sim",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s1",
            "--wec-count",
            "1",
            "--duration",
            "5",
            "--speed",
            "1",
        ],
    );
    d.expect_success("sim", Duration::from_secs(60));
    // Both subscribers drain their queues, then stop cleanly (SIGTERM).
    std::thread::sleep(Duration::from_secs(1));
    d.stop("python", Duration::from_secs(10));
    d.stop("record", Duration::from_secs(10));
    d.stop("estimator", Duration::from_secs(10));

    let rust = by_seq(&Csv::read(&rust_csv), "wec-record");
    let python = by_seq(&Csv::read(&python_csv), "python client");
    assert_eq!(gaps(&rust), 0, "wec-record lost samples");
    assert_eq!(gaps(&python), 0, "the Python client lost samples");
    let common: Vec<u64> = rust
        .keys()
        .filter(|s| python.contains_key(s))
        .copied()
        .collect();
    assert!(
        common.len() >= 3000,
        "common seq range {} rows (wec-record {} rows, Python {} rows): want >= 3000 of the 5 s \
         at 1 kHz",
        common.len(),
        rust.len(),
        python.len()
    );
    let textual = compare_with_record(&rust, &python, &common, "Python");
    let s = summary(&d, "python");
    eprintln!(
        "common seq {}..={} ({} rows) equal bit for bit; {textual} of {} fields also textually \
         equal; wec-record {} rows, Python {} rows; Python {s}",
        common[0],
        common[common.len() - 1],
        common.len(),
        common.len() * ESTIMATE_COLUMNS.len(),
        rust.len(),
        python.len()
    );
    let stdout = d.stdout("python");
    assert!(
        stdout
            .lines()
            .any(|l| l.contains("f_ex=") && l.contains("latency")),
        "no per-second line with f_ex and latency:\n{stdout}"
    );
}

// ---------------------------------------------------------------------------------------------

#[test]
fn python_package_tests_pass_against_the_daemon() {
    // Holds this binary's serial lock (the suite starts its own daemons); its prefix starts every
    // prefix the Python tests use (WEC_PREFIX_BASE), so dropping it also removes what they left.
    let d = Deployment::new("pytest");
    let bin_dir = wec_tests::bin("wec-estimator")
        .parent()
        .expect("a binary has a directory")
        .to_path_buf();
    wec_tests::bin("wec-sim");
    wec_tests::bin("wec-soak"); // test_farm.py's farm publisher
    let tests = examples_dir().join("tests");
    let (out_path, err_path) = (d.path("pytest.out"), d.path("pytest.err"));
    let mut child = Command::new(python())
        .args([
            "-m",
            "pytest",
            "-q",
            "-rfE",
            "-p",
            "no:cacheprovider",
            "--basetemp",
        ])
        .arg(d.path("pytest-tmp"))
        .arg(&tests)
        .current_dir(workspace_dir())
        .env("WEC_BIN_DIR", &bin_dir)
        .env("WEC_PREFIX_BASE", &d.prefix)
        // the package from the source tree, not an installed copy
        .env("PYTHONPATH", examples_dir())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .env("PYTHONUNBUFFERED", "1")
        .stdin(std::process::Stdio::null())
        .stdout(std::fs::File::create(&out_path).expect("pytest.out"))
        .stderr(std::fs::File::create(&err_path).expect("pytest.err"))
        .spawn()
        .expect("run python -m pytest");
    // Every wait in the suite is bounded; this bounds the whole run on a stalled machine.
    let deadline = std::time::Instant::now() + Duration::from_secs(900);
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for pytest") {
            break status;
        }
        if std::time::Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "pytest did not finish within 900 s\n{}\n{}",
                std::fs::read_to_string(&out_path).unwrap_or_default(),
                std::fs::read_to_string(&err_path).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let stdout = std::fs::read_to_string(&out_path).unwrap_or_default();
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    assert!(
        !stderr.contains("No module named pytest"),
        "{} has no pytest: pip install -r examples/python/requirements.txt (scripts/test makes \
         target/venv from it)\n{stderr}",
        python().display()
    );
    assert!(
        status.success(),
        "`{} -m pytest -q {}` (WEC_BIN_DIR={}) failed with {status}\n--- stdout\n{stdout}\n--- \
         stderr\n{stderr}",
        python().display(),
        tests.display(),
        bin_dir.display()
    );
    let summary = stdout.lines().rev().find(|l| l.contains("passed"));
    eprintln!(
        "examples/python/tests: {}",
        summary.unwrap_or("(no summary line)").trim()
    );
}
