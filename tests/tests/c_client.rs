//! The C controller example (`examples/c/controller.c`) over `libwec_client` against the Rust
//! side.
//!
//! * `c_csv_text_matches_rust`: the example's CSV text of floats and times is Rust's `{}` /
//!   wec-formats' text exactly, awkward values included (NaN, infinities, -0, subnormals, 1e-7,
//!   1e300, rounding ties) and 20 000 random bit patterns.
//! * `c_client_matches_wec_record`: the deployment as a user runs it — `wec-estimator`,
//!   `wec-record` and the C example subscribed to WEC 0's EKF estimates, then `wec-sim run` for
//!   5 s; the C example received every sequence number wec-record received, with the same
//!   values bit for bit (floats compared after parsing; the text is compared too).
//!
//! The example is compiled here with `$CC` (default `cc`) against the static library and the
//! generated header of this build (`target/<profile>/libwec_client.a`, `include/`, the system
//! libraries from `pkgconfig/wec_client.pc`), which `cargo build --release -p wec-client`
//! makes (as does `cargo test --release -p wec-client` or `--workspace`).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use wec_tests::{
    Csv, Deployment, ESTIMATE_COLUMNS, by_seq, compare_with_record, gaps, same_f64,
    start_estimator_and_recorder,
};

fn workspace_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// target/<profile>: the test binary is in target/<profile>/deps.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/<test>")
        .to_path_buf()
}

/// The newest static library of this build profile: `target/<profile>/libwec_client.a` (made
/// by `cargo build -p wec-client`) or `target/<profile>/deps/libwec_client*.a` (made by `cargo
/// test -p wec-client` or `--workspace`, which does not copy it up), so a test run after either
/// links the library of the current sources.
fn static_lib(lib_dir: &Path) -> PathBuf {
    let mut candidates = vec![lib_dir.join("libwec_client.a")];
    if let Ok(rd) = std::fs::read_dir(lib_dir.join("deps")) {
        candidates.extend(rd.flatten().map(|e| e.path()).filter(|p| {
            p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with("libwec_client") && n.ends_with(".a")
            })
        }));
    }
    candidates
        .into_iter()
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .max()
        .map(|(_, p)| p)
        .unwrap_or_else(|| lib_dir.join("libwec_client.a"))
}

/// Compiles the C example into `dir` against this build's static library; returns its path.
fn build_controller(dir: &Path) -> PathBuf {
    let lib_dir = profile_dir();
    let lib = static_lib(&lib_dir);
    let include = lib_dir.join("include");
    let pc = lib_dir.join("pkgconfig/wec_client.pc");
    assert!(
        lib.exists() && include.join("wec_client.h").exists() && pc.exists(),
        "no libwec_client.a, include/wec_client.h and pkgconfig/wec_client.pc in {}: run \
         `cargo build --release -p wec-client` first",
        lib_dir.display()
    );
    let pc_text = std::fs::read_to_string(&pc).expect("wec_client.pc");
    let libs_private: Vec<&str> = pc_text
        .lines()
        .find_map(|l| l.strip_prefix("Libs.private:"))
        .expect("Libs.private in wec_client.pc")
        .split_whitespace()
        .collect();
    let cc = std::env::var("CC")
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "cc".to_owned());
    let exe = dir.join("controller");
    let out = Command::new(&cc)
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror"])
        .arg("-I")
        .arg(&include)
        .arg(workspace_dir().join("examples/c/controller.c"))
        .arg(&lib)
        .args(&libs_private)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler `{cc}` (set CC): {e}"));
    assert!(
        out.status.success(),
        "compiling examples/c/controller.c failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

// ---------------------------------------------------------------------------------------------

/// Values that are easy to get wrong in a CSV.
const AWKWARD: [f64; 24] = [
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
    -5e-324,
    2.2250738585072014e-308,
    f64::MAX,
    f64::MIN,
    1e21,
    1e22,
    123456789012345680.0,
    // exact ties between two shortest representations (Rust takes the upper one)
    f64::from_bits(0x4308_b053_d66d_41ea), // 868659195914301.25 -> ...301.3
    f64::from_bits(0xc2e6_ea3c_8367_fff4), // -201562347225087.625
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    std::f64::consts::PI,
];

#[test]
fn c_csv_text_matches_rust() {
    let dir = std::env::temp_dir().join(format!("wec-tests-c-format-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let exe = build_controller(&dir);

    let mut values: Vec<f64> = AWKWARD.to_vec();
    let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
    for i in 0..20_000 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        values.push(match i % 4 {
            0 => f64::from_bits(rng),                      // any bits, any exponent
            1 => (rng >> 11) as f64 / (1u64 << 53) as f64, // [0, 1)
            2 => ((rng >> 11) as f64 - 4.5e15) * 1e-6,     // estimator-like magnitudes
            _ => ((rng % 2_000_001) as f64 - 1e6) / 8.0,   // short decimals, ties
        });
    }
    let times: [u64; 8] = [
        0,
        1,
        9_000_000,
        1_000_000_000,
        1_500_000_000,
        2_000_000_001,
        123_456_789_000,
        u64::MAX,
    ];
    let mut input = String::new();
    for v in &values {
        input.push_str(&format!("{:016x}\n", v.to_bits()));
    }
    for t in &times {
        input.push_str(&format!("t {t}\n"));
    }
    let mut child = Command::new(&exe)
        .arg("--selftest-format")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run the C example");
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(out.status.success(), "{}", out.status);
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), values.len() + times.len());
    let mut value_mismatches = Vec::new();
    let mut text_mismatches = Vec::new();
    for (v, got) in values.iter().zip(&lines) {
        let want = format!("{v}");
        if !same_f64(got, &want) {
            value_mismatches.push(format!("{:016x}: C {got} vs Rust {want}", v.to_bits()));
        } else if *got != want {
            text_mismatches.push(format!("{:016x}: C {got} vs Rust {want}", v.to_bits()));
        }
    }
    assert!(
        value_mismatches.is_empty(),
        "{} values do not round-trip: {:?}",
        value_mismatches.len(),
        &value_mismatches[..value_mismatches.len().min(10)]
    );
    assert!(
        text_mismatches.is_empty(),
        "{} values round-trip but differ from Rust's text: {:?}",
        text_mismatches.len(),
        &text_mismatches[..text_mismatches.len().min(10)]
    );
    for (t, got) in times.iter().zip(&lines[values.len()..]) {
        assert_eq!(*got, wec_formats::t_s_text(*t), "t_s of {t} ns");
    }
    eprintln!(
        "C example: {} floats and {} times formatted exactly as Rust",
        values.len(),
        times.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------

#[test]
fn c_client_matches_wec_record() {
    let mut d = Deployment::new("cclient");
    let exe = build_controller(&d.dir);
    let rust_csv = d.path("rust.csv");
    let c_csv = d.path("c.csv");

    start_estimator_and_recorder(&mut d, &rust_csv);
    let mut cmd = Command::new(&exe);
    cmd.args(["--prefix", &d.prefix, "--wec", "0", "--filter", "ekf"])
        .args(["--duration", "300", "--record"])
        .arg(&c_csv);
    d.spawn("c", cmd);
    assert!(
        d.wait_for_log("c", "ready:", Duration::from_secs(60)),
        "the C example did not subscribe within 60 s\n{}",
        d.log("c")
    );

    d.start("sim", "wec-sim", &["run", "--duration", "5"]);
    d.expect_success("sim", Duration::from_secs(120));
    // The subscribers drain their queues, then stop cleanly (SIGTERM).
    std::thread::sleep(Duration::from_secs(2));
    d.stop("c", Duration::from_secs(30));
    d.stop("record", Duration::from_secs(30));
    d.stop("estimator", Duration::from_secs(30));

    let rust = by_seq(&Csv::read(&rust_csv), "wec-record");
    let c = by_seq(&Csv::read(&c_csv), "C example");
    assert!(
        rust.len() >= 3000,
        "wec-record recorded {} rows: want >= 3000 of the 5 s\n{}",
        rust.len(),
        d.log("record")
    );
    assert_eq!(gaps(&rust), 0, "wec-record lost samples");
    assert_eq!(gaps(&c), 0, "the C example lost samples");
    let missing: Vec<u64> = rust
        .keys()
        .filter(|s| !c.contains_key(s))
        .copied()
        .collect();
    assert!(
        missing.is_empty(),
        "the C example lacks {} of the {} seq wec-record received (first {:?}); C has {} rows",
        missing.len(),
        rust.len(),
        &missing[..missing.len().min(10)],
        c.len()
    );
    let textual = compare_with_record(&rust, &c, rust.keys(), "C");
    let fields = rust.len() * ESTIMATE_COLUMNS.len();
    assert_eq!(
        textual, fields,
        "the C example's text differs from wec-record's"
    );
    let summary = d
        .stderr("c")
        .lines()
        .find(|l| l.starts_with("summary:"))
        .unwrap_or_else(|| panic!("no summary line\n{}", d.log("c")))
        .to_owned();
    let stdout = d.stdout("c");
    assert!(
        stdout
            .lines()
            .any(|l| l.contains("f_ex=") && l.contains("latency=")),
        "no per-second line with f_ex and latency:\n{stdout}"
    );
    let last_line = stdout
        .lines()
        .rfind(|l| l.contains("latency="))
        .unwrap_or_default()
        .to_owned();
    eprintln!(
        "C example: all {} seq of wec-record ({}..={}) received, equal bit for bit, {textual} of \
         {fields} fields textually equal; C {} rows; {summary}; last line: {last_line}",
        rust.len(),
        rust.keys().next().unwrap(),
        rust.keys().next_back().unwrap(),
        c.len()
    );
}
