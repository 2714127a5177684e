//! `include/wec_messages.h` has the same layout as the Rust payloads.
//!
//! The test writes a small C program that includes the header and prints, for every payload,
//! `sizeof`, `_Alignof`, the iceoryx2 type name and, for every field, `offsetof`, `sizeof` and
//! the C type; it compiles it with the system C compiler (`$CC`, else `cc`, `gcc`, `clang`),
//! runs it and compares every number with Rust's `size_of` / `align_of` / `offset_of!`. The
//! same program is compiled as C++17 too (when a C++ compiler is found), where it also prints
//! each struct's `IOX2_TYPE_NAME` member. Constants (flag bits, filter kinds, wait modes, QoS,
//! default prefix) and service names are compared as well.
//!
//! Completeness: the field lists below are destructuring patterns without `..`, so a field
//! added to a Rust struct and not listed here fails to compile; and the listed fields must tile
//! the struct (each starts where the previous ends, the last ends at the size), so neither side
//! can have a field or padding the other lacks.
//!
//! Without any C compiler the test is skipped with a message (there is one on every machine
//! this project is built on).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use iceoryx2::prelude::ZeroCopySend;
use wec_messages::*;

/// Layout of one field, as Rust sees it.
#[derive(Debug)]
struct Field {
    name: &'static str,
    offset: usize,
    size: usize,
    ty: &'static str,
}

/// Layout of one payload, as Rust sees it, with the name of its C counterpart.
#[derive(Debug)]
struct Payload {
    c_name: &'static str,
    type_name_macro: &'static str,
    size: usize,
    align: usize,
    type_name: &'static str,
    fields: Vec<Field>,
}

fn type_of<T>(_: &T) -> &'static str {
    std::any::type_name::<T>()
}

fn iceoryx_type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: only reads the name the derive macro set; the layout guarantee is what this test
    // checks.
    unsafe { <T as ZeroCopySend>::type_name() }
}

macro_rules! payload {
    ($rust:ident => $c:literal, $macro:literal { $($field:ident),+ $(,)? }) => {{
        let value = <$rust>::default();
        // Exhaustive on purpose (no `..`): every field of the Rust struct must be listed.
        let $rust { $($field: _),+ } = value;
        Payload {
            c_name: $c,
            type_name_macro: $macro,
            size: size_of::<$rust>(),
            align: align_of::<$rust>(),
            type_name: iceoryx_type_name::<$rust>(),
            fields: vec![$(Field {
                name: stringify!($field),
                offset: core::mem::offset_of!($rust, $field),
                size: size_of_val(&value.$field),
                ty: type_of(&value.$field),
            }),+],
        }
    }};
}

fn payloads() -> Vec<Payload> {
    vec![
        payload!(SensorSample => "WecSensorSample", "WEC_SENSOR_SAMPLE_TYPE_NAME" {
            seq, sample_time_ns, send_time_ns, z_m, f_em_n, wec_id, flags,
        }),
        payload!(Estimate => "WecEstimate", "WEC_ESTIMATE_TYPE_NAME" {
            seq, sample_time_ns, sensor_send_time_ns, receive_time_ns, send_time_ns,
            f_ex_n, v_mps, z_m, var_f_ex_n2, var_v_m2ps2, var_z_m2, innovation_m, nis,
            wec_id, filter_kind, flags, _reserved,
        }),
        payload!(PlantTruth => "WecPlantTruth", "WEC_PLANT_TRUTH_TYPE_NAME" {
            seq, sample_time_ns, send_time_ns, eta_m, f_ex_n, z_m, v_mps, f_em_n, power_w,
            wec_id, flags,
        }),
        payload!(PtoCommand => "WecPtoCommand", "WEC_PTO_COMMAND_TYPE_NAME" {
            seq, source_seq, sensor_send_time_ns, send_time_ns, force_n, damping_n_s_per_m,
            stiffness_n_per_m, wec_id, _reserved,
        }),
        payload!(ExcitationForecast => "WecExcitationForecast", "WEC_EXCITATION_FORECAST_TYPE_NAME" {
            seq, sample_time_ns, sensor_send_time_ns, send_time_ns, horizon_step_s, f_ex_n,
            var_f_ex_n2, wec_id, filter_kind, horizon_count, flags,
        }),
        payload!(EstimatorStatus => "WecEstimatorStatus", "WEC_ESTIMATOR_STATUS_TYPE_NAME" {
            send_time_ns, uptime_ns, received, used, rejected, dropped, gap_filled, gated,
            resets, published, last_seq, last_sample_age_ns, proc_p50_ns, proc_p99_ns,
            proc_max_ns, input_rate_hz, wec_id, filter_kind, flags, wait_mode, sample_period_ns,
        }),
    ]
}

/// Integer constants of the header with the Rust value they must equal.
fn constants() -> Vec<(&'static str, u64)> {
    let stream = wec_transport::TopicSpec::STREAM;
    let heartbeat = wec_transport::TopicSpec::HEARTBEAT;
    let u = |v: usize| v as u64;
    vec![
        ("WEC_SENSOR_Z_VALID", SENSOR_Z_VALID.into()),
        ("WEC_SENSOR_F_EM_VALID", SENSOR_F_EM_VALID.into()),
        ("WEC_ESTIMATE_CONVERGING", ESTIMATE_CONVERGING.into()),
        ("WEC_ESTIMATE_GAP_FILLED", ESTIMATE_GAP_FILLED.into()),
        (
            "WEC_ESTIMATE_SAMPLE_REJECTED",
            ESTIMATE_SAMPLE_REJECTED.into(),
        ),
        ("WEC_ESTIMATE_UPDATE_GATED", ESTIMATE_UPDATE_GATED.into()),
        ("WEC_ESTIMATE_FILTER_RESET", ESTIMATE_FILTER_RESET.into()),
        ("WEC_ESTIMATE_STALE_INPUT", ESTIMATE_STALE_INPUT.into()),
        ("WEC_STATUS_STALE_INPUT", STATUS_STALE_INPUT.into()),
        ("WEC_STATUS_CONVERGING", STATUS_CONVERGING.into()),
        ("WEC_STATUS_RT_DEGRADED", STATUS_RT_DEGRADED.into()),
        ("WEC_STATUS_SHUTTING_DOWN", STATUS_SHUTTING_DOWN.into()),
        ("WEC_TRUTH_PTO_ACTIVE", TRUTH_PTO_ACTIVE.into()),
        ("WEC_TRUTH_PTO_FALLBACK", TRUTH_PTO_FALLBACK.into()),
        ("WEC_TRUTH_PTO_SATURATED", TRUTH_PTO_SATURATED.into()),
        ("WEC_TRUTH_COMMAND_REJECTED", TRUTH_COMMAND_REJECTED.into()),
        ("WEC_TRUTH_COMMAND_CLAMPED", TRUTH_COMMAND_CLAMPED.into()),
        ("WEC_TRUTH_END_STOP", TRUTH_END_STOP.into()),
        ("WEC_FORECAST_MAX_HORIZONS", u(FORECAST_MAX_HORIZONS)),
        ("WEC_FILTER_KIND_EKF", FilterKind::Ekf.as_u32().into()),
        ("WEC_FILTER_KIND_KF", FilterKind::Kf.as_u32().into()),
        ("WEC_WAIT_MODE_EVENT", WAIT_MODE_EVENT.into()),
        ("WEC_WAIT_MODE_BUSY_POLL", WAIT_MODE_BUSY_POLL.into()),
        ("WEC_WAIT_MODE_PREDICTIVE", WAIT_MODE_PREDICTIVE.into()),
        // The QoS is the same for both kinds of topic except for the buffer size.
        ("WEC_QOS_MAX_PUBLISHERS", u(stream.max_publishers)),
        ("WEC_QOS_MAX_PUBLISHERS", u(heartbeat.max_publishers)),
        ("WEC_QOS_MAX_SUBSCRIBERS", u(stream.max_subscribers)),
        ("WEC_QOS_MAX_SUBSCRIBERS", u(heartbeat.max_subscribers)),
        ("WEC_QOS_MAX_NODES", u(stream.max_nodes)),
        ("WEC_QOS_MAX_NODES", u(heartbeat.max_nodes)),
        (
            "WEC_QOS_STREAM_SUBSCRIBER_MAX_BUFFER_SIZE",
            u(stream.subscriber_max_buffer_size),
        ),
        (
            "WEC_QOS_HEARTBEAT_SUBSCRIBER_MAX_BUFFER_SIZE",
            u(heartbeat.subscriber_max_buffer_size),
        ),
        (
            "WEC_QOS_SUBSCRIBER_MAX_BORROWED_SAMPLES",
            u(stream.subscriber_max_borrowed_samples),
        ),
        (
            "WEC_QOS_SUBSCRIBER_MAX_BORROWED_SAMPLES",
            u(heartbeat.subscriber_max_borrowed_samples),
        ),
        ("WEC_QOS_HISTORY_SIZE", u(stream.history_size)),
        ("WEC_QOS_HISTORY_SIZE", u(heartbeat.history_size)),
        ("WEC_QOS_ENABLE_SAFE_OVERFLOW", stream.safe_overflow.into()),
        (
            "WEC_QOS_ENABLE_SAFE_OVERFLOW",
            heartbeat.safe_overflow.into(),
        ),
    ]
}

/// The default `--prefix` of the project's binaries.
fn binaries_default_prefix() -> String {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        common: wec_process::CommonArgs,
    }
    Cli::parse_from(["wec"]).common.prefix
}

/// (key printed by the program, the Rust service name) for a few WEC ids and both kinds.
fn service_names() -> Vec<(String, String)> {
    let mut names = Vec::new();
    for id in [0u32, 7, 123, u32::MAX] {
        names.push((format!("sensors.{id}"), sensors_service(id)));
        names.push((format!("truth.{id}"), truth_service(id)));
        names.push((format!("pto.{id}"), pto_command_service(id)));
        for kind in FilterKind::ALL {
            let k = kind.as_u32();
            names.push((format!("estimate.{id}.{k}"), estimate_service(id, kind)));
            names.push((format!("status.{id}.{k}"), status_service(id, kind)));
            names.push((format!("forecast.{id}.{k}"), forecast_service(id, kind)));
        }
    }
    names
}

/// The C (and C++) program printing what the header says, one `key value...` line each.
fn program(payloads: &[Payload], cxx: bool) -> String {
    let mut p = String::new();
    p.push_str(
        r#"#include "wec_messages.h"
#include <stdio.h>
#include <string.h>
#ifdef __cplusplus
#include <type_traits>
static const char *ty(uint64_t) { return "u64"; }
static const char *ty(uint32_t) { return "u32"; }
static const char *ty(double) { return "f64"; }
#define TY(x) ty(std::decay<decltype(x)>::type{})
#define ALIGNOF(t) alignof(t)
#else
#define TY(x) _Generic((x), uint64_t: "u64", uint32_t: "u32", double: "f64", default: "?")
#define ALIGNOF(t) _Alignof(t)
#endif
int main(void) {
    char buf[WEC_SERVICE_NAME_MAX];
    int n;
"#,
    );
    for t in payloads {
        let c = t.c_name;
        writeln!(
            p,
            r#"    printf("type {c} %zu %zu %s\n", sizeof({c}), (size_t)ALIGNOF({c}), {});"#,
            t.type_name_macro
        )
        .unwrap();
        if cxx {
            writeln!(
                p,
                r#"    printf("cxx_type_name {c} %s\n", {c}::IOX2_TYPE_NAME);"#
            )
            .unwrap();
        }
        for f in &t.fields {
            let name = f.name;
            if f.ty.starts_with('[') {
                // An array: its element's type and its length, as Rust writes it ("[f64;64]").
                writeln!(
                    p,
                    r#"    printf("field {c}.{name} %zu %zu [%s;%zu]\n", offsetof({c}, {name}), sizeof((({c} *)0)->{name}), TY((({c} *)0)->{name}[0]), sizeof((({c} *)0)->{name}) / sizeof((({c} *)0)->{name}[0]));"#
                )
                .unwrap();
            } else {
                writeln!(
                    p,
                    r#"    printf("field {c}.{name} %zu %zu %s\n", offsetof({c}, {name}), sizeof((({c} *)0)->{name}), TY((({c} *)0)->{name}));"#
                )
                .unwrap();
            }
        }
    }
    let (consts, names) = (constants(), service_names());
    for (name, _) in &consts {
        writeln!(
            p,
            r#"    printf("const {name} %llu\n", (unsigned long long)({name}));"#
        )
        .unwrap();
    }
    p.push_str(
        r#"    printf("string WEC_DEFAULT_PREFIX %s\n", WEC_DEFAULT_PREFIX);
    printf("string WEC_USER_HEADER_TYPE_NAME %s\n", WEC_USER_HEADER_TYPE_NAME);
    printf("const WEC_EVENT_ID_SAMPLE %u\n", WEC_EVENT_ID_SAMPLE);
    printf("const filter_kind_unknown %d\n", wec_filter_kind_str(0) == NULL && wec_filter_kind_str(3) == NULL
           && wec_estimate_service(buf, sizeof buf, 1, 0) < 0 && wec_status_service(buf, sizeof buf, 1, 3) < 0);
"#,
    );
    for (key, _) in &names {
        let parts: Vec<&str> = key.split('.').collect();
        let call = match parts.as_slice() {
            ["sensors", id] => format!("wec_sensors_service(buf, sizeof buf, {id}u)"),
            ["truth", id] => format!("wec_truth_service(buf, sizeof buf, {id}u)"),
            ["pto", id] => format!("wec_pto_command_service(buf, sizeof buf, {id}u)"),
            ["estimate", id, k] => format!("wec_estimate_service(buf, sizeof buf, {id}u, {k}u)"),
            ["status", id, k] => format!("wec_status_service(buf, sizeof buf, {id}u, {k}u)"),
            ["forecast", id, k] => {
                format!("wec_forecast_service(buf, sizeof buf, {id}u, {k}u)")
            }
            _ => unreachable!(),
        };
        writeln!(
            p,
            r#"    n = {call};
    printf("service {key} %d %d %s\n", n, (int)strlen(buf), buf);"#
        )
        .unwrap();
    }
    p.push_str("    return 0;\n}\n");
    p
}

fn find_compiler(env: &str, candidates: &[&str]) -> Option<String> {
    let from_env = std::env::var(env).ok().filter(|s| !s.trim().is_empty());
    from_env
        .into_iter()
        .chain(candidates.iter().map(|s| s.to_string()))
        .find(|cc| {
            Command::new(cc)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

fn include_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("include")
}

/// Compiles and runs `source` with `compiler` and `flags`; returns its stdout.
fn compile_and_run(compiler: &str, flags: &[&str], source: &str, stem: &str) -> String {
    let dir = std::env::temp_dir().join(format!("wec-{stem}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ext = if stem.ends_with("cxx") { "cpp" } else { "c" };
    let src = dir.join(format!("{stem}.{ext}"));
    let exe = dir.join(stem);
    std::fs::write(&src, source).unwrap();
    let out = Command::new(compiler)
        .args(flags)
        .arg("-I")
        .arg(include_dir())
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {compiler}: {e}"));
    assert!(
        out.status.success(),
        "{compiler} {flags:?} failed on {}:\n{}\n--- source ---\n{source}",
        src.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&exe).output().unwrap();
    assert!(
        run.status.success(),
        "{} failed ({}):\n{}",
        exe.display(),
        run.status,
        String::from_utf8_lossy(&run.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
    String::from_utf8(run.stdout).unwrap()
}

/// `key -> rest of line` of the program's output.
fn parse(output: &str) -> BTreeMap<String, Vec<String>> {
    output
        .lines()
        .map(|line| {
            let mut words = line.split(' ');
            let kind = words.next().unwrap();
            let key = words.next().unwrap();
            (format!("{kind} {key}"), words.map(str::to_string).collect())
        })
        .collect()
}

fn check(lang: &str, output: &str, payloads: &[Payload], cxx: bool) {
    let got = parse(output);
    let get = |key: &str| -> &Vec<String> {
        got.get(key)
            .unwrap_or_else(|| panic!("{lang}: no line `{key}` in\n{output}"))
    };
    let mut checked = 0;
    for t in payloads {
        let c = t.c_name;
        let line = get(&format!("type {c}"));
        assert_eq!(line[0], t.size.to_string(), "{lang}: sizeof({c})");
        assert_eq!(line[1], t.align.to_string(), "{lang}: alignof({c})");
        assert_eq!(line[2], t.type_name, "{lang}: {}", t.type_name_macro);
        if cxx {
            assert_eq!(
                get(&format!("cxx_type_name {c}"))[0],
                t.type_name,
                "{lang}: {c}::IOX2_TYPE_NAME"
            );
        }
        // The Rust fields tile the struct: no implicit padding, nothing unlisted.
        let mut end = 0;
        for f in &t.fields {
            assert_eq!(
                f.offset, end,
                "Rust: {c}.{} does not follow the previous field",
                f.name
            );
            end = f.offset + f.size;
            let line = get(&format!("field {c}.{}", f.name));
            assert_eq!(
                line[0],
                f.offset.to_string(),
                "{lang}: offsetof({c}, {})",
                f.name
            );
            assert_eq!(
                line[1],
                f.size.to_string(),
                "{lang}: sizeof({c}.{})",
                f.name
            );
            assert_eq!(
                line[2],
                f.ty.replace(' ', ""),
                "{lang}: type of {c}.{}",
                f.name
            );
            checked += 1;
        }
        assert_eq!(
            end, t.size,
            "Rust: the fields of {c} do not fill it (padding)"
        );
    }
    for (name, value) in constants() {
        assert_eq!(
            get(&format!("const {name}"))[0],
            value.to_string(),
            "{lang}: {name}"
        );
    }
    assert_eq!(get("const WEC_EVENT_ID_SAMPLE")[0], "0", "{lang}: event id");
    assert_eq!(
        get("const filter_kind_unknown")[0],
        "1",
        "{lang}: unknown filter kinds"
    );
    assert_eq!(
        get("string WEC_DEFAULT_PREFIX")[0],
        binaries_default_prefix(),
        "{lang}: WEC_DEFAULT_PREFIX must be the binaries' default --prefix"
    );
    assert_eq!(
        get("string WEC_USER_HEADER_TYPE_NAME")[0],
        iceoryx_type_name::<()>(),
        "{lang}: user header type name"
    );
    for (key, name) in service_names() {
        let line = get(&format!("service {key}"));
        assert_eq!(
            line[0],
            name.len().to_string(),
            "{lang}: return value for {key}"
        );
        assert_eq!(line[1], name.len().to_string(), "{lang}: length of {key}");
        assert_eq!(line[2], name, "{lang}: service name {key}");
        assert!(
            name.len() < 32,
            "WEC_SERVICE_NAME_MAX (32) too small for {name}"
        );
    }
    eprintln!(
        "{lang}: {} payloads, {checked} fields, {} constants and {} service names match",
        payloads.len(),
        constants().len(),
        service_names().len()
    );
}

#[test]
fn c_header_matches_rust_layout() {
    // A C compiler is a prerequisite of the build itself (Rust links with `cc`; README).
    let cc = find_compiler("CC", &["cc", "gcc", "clang"]).expect(
        "no C compiler found ($CC, cc, gcc, clang): install build-essential (README, quick start)",
    );
    let payloads = payloads();
    let output = compile_and_run(
        &cc,
        &["-std=c11", "-Wall", "-Wextra", "-Wpedantic", "-Werror"],
        &program(&payloads, false),
        "layout_c",
    );
    check(&format!("C ({cc})"), &output, &payloads, false);
}

#[test]
fn cxx_header_matches_rust_layout() {
    let cxx = find_compiler("CXX", &["c++", "g++", "clang++"]).expect(
        "no C++ compiler found ($CXX, c++, g++, clang++): install build-essential (README)",
    );
    let payloads = payloads();
    let output = compile_and_run(
        &cxx,
        &["-std=c++17", "-Wall", "-Wextra", "-Wpedantic", "-Werror"],
        &program(&payloads, true),
        "layout_cxx",
    );
    check(&format!("C++ ({cxx})"), &output, &payloads, true);
}

#[test]
fn header_declares_every_type_name() {
    // Plain text check, independent of any compiler: the header states each type name.
    let header = std::fs::read_to_string(include_dir().join("wec_messages.h")).unwrap();
    for t in payloads() {
        let define = format!("#define {} \"{}\"", t.type_name_macro, t.type_name);
        assert!(header.contains(&define), "header lacks `{define}`");
    }
}
