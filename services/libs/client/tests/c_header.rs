//! The generated `wec_client.h` against the Rust library: compiled with the system C compiler
//! (C11, warnings as errors) and C++ compiler, it declares `WecEstimate` and
//! `WecEstimatorStatus` with the size, alignment and field offsets of the Rust payloads, and the
//! result codes and option bits with the Rust values. Then a C program linked against the
//! static library calls the bad-input paths through the real C ABI.
//!
//! The header is the one the build lays out in `target/<profile>/include` (build.rs).

use std::path::{Path, PathBuf};
use std::process::Command;

use wec_client::WecClientResult::*;
use wec_messages::{Estimate, EstimatorStatus};

fn include_dir() -> PathBuf {
    PathBuf::from(env!("WEC_CLIENT_INCLUDE_DIR"))
}

fn compiler(var: &str, default: &str) -> String {
    std::env::var(var)
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| default.to_owned())
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wec-client-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

macro_rules! fields {
    ($t:ident { $($f:ident),+ $(,)? }) => {{
        let v = $t::default();
        let $t { $($f: _),+ } = v; // exhaustive: every Rust field is listed
        vec![$((stringify!($f), core::mem::offset_of!($t, $f), size_of_val(&v.$f))),+]
    }};
}

fn layout_program() -> (String, Vec<String>) {
    let estimate = fields!(Estimate {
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
    });
    let status = fields!(EstimatorStatus {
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
    });
    let mut c = String::from(
        "#include <stdio.h>\n#include <stddef.h>\n#include \"wec_client.h\"\n\
         #ifdef __cplusplus\n#define ALIGNOF(t) alignof(t)\n#else\n#define ALIGNOF(t) _Alignof(t)\n#endif\n\
         int main(void) {\n",
    );
    let mut want = Vec::new();
    for (c_name, size, align, fields) in [
        (
            "WecEstimate",
            size_of::<Estimate>(),
            align_of::<Estimate>(),
            &estimate,
        ),
        (
            "WecEstimatorStatus",
            size_of::<EstimatorStatus>(),
            align_of::<EstimatorStatus>(),
            &status,
        ),
    ] {
        c.push_str(&format!(
            "printf(\"{c_name} %zu %zu\\n\", sizeof({c_name}), (size_t)ALIGNOF({c_name}));\n"
        ));
        want.push(format!("{c_name} {size} {align}"));
        for (f, off, sz) in fields {
            c.push_str(&format!(
                "printf(\"{c_name}.{f} %zu %zu\\n\", offsetof({c_name}, {f}), sizeof((({c_name} *)0)->{f}));\n"
            ));
            want.push(format!("{c_name}.{f} {off} {sz}"));
        }
    }
    for (name, value) in [
        ("WEC_CLIENT_OK", WEC_CLIENT_OK as i64),
        ("WEC_CLIENT_TIMEOUT", WEC_CLIENT_TIMEOUT as i64),
        ("WEC_CLIENT_INTERRUPTED", WEC_CLIENT_INTERRUPTED as i64),
        ("WEC_CLIENT_NOT_FOUND", WEC_CLIENT_NOT_FOUND as i64),
        ("WEC_CLIENT_NULL_ARGUMENT", WEC_CLIENT_NULL_ARGUMENT as i64),
        (
            "WEC_CLIENT_INVALID_ARGUMENT",
            WEC_CLIENT_INVALID_ARGUMENT as i64,
        ),
        (
            "WEC_CLIENT_BUFFER_TOO_SMALL",
            WEC_CLIENT_BUFFER_TOO_SMALL as i64,
        ),
        ("WEC_CLIENT_IPC_ERROR", WEC_CLIENT_IPC_ERROR as i64),
        (
            "WEC_CLIENT_INTERNAL_ERROR",
            WEC_CLIENT_INTERNAL_ERROR as i64,
        ),
        (
            "WEC_CLIENT_WITH_STATUS",
            wec_client::WEC_CLIENT_WITH_STATUS as i64,
        ),
        ("sizeof(WecClientResult)", 4),
    ] {
        c.push_str(&format!(
            "printf(\"{name} %lld\\n\", (long long)({name}));\n"
        ));
        want.push(format!("{name} {value}"));
    }
    c.push_str("return 0;\n}\n");
    (c, want)
}

#[test]
fn header_layout_matches_rust_in_c_and_cpp() {
    let include = include_dir();
    assert!(
        include.join("wec_client.h").exists() && include.join("wec_messages.h").exists(),
        "build.rs lays out {}",
        include.display()
    );
    let dir = scratch("layout");
    let (program, want) = layout_program();
    for (lang, var, default, std) in [
        ("c", "CC", "cc", "-std=c11"),
        ("cpp", "CXX", "c++", "-std=c++17"),
    ] {
        let src = dir.join(format!("layout.{lang}"));
        std::fs::write(&src, &program).unwrap();
        let exe = dir.join(format!("layout-{lang}"));
        run(Command::new(compiler(var, default))
            .args([std, "-Wall", "-Wextra", "-Werror", "-pedantic"])
            .arg("-I")
            .arg(&include)
            .arg(&src)
            .arg("-o")
            .arg(&exe));
        let got: Vec<String> = run(&mut Command::new(&exe))
            .lines()
            .map(str::to_owned)
            .collect();
        assert_eq!(got, want, "{lang}: the header's layout and constants");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The newest static library of this build profile: `target/<profile>/libwec_client.a` (made
/// by `cargo build -p wec-client`) or `target/<profile>/deps/libwec_client*.a` (made by `cargo
/// test`, which does not copy it up).
fn static_lib() -> Option<PathBuf> {
    let profile_dir = include_dir().parent()?.to_path_buf();
    let mut candidates = vec![profile_dir.join("libwec_client.a")];
    if let Ok(rd) = std::fs::read_dir(profile_dir.join("deps")) {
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
}

/// The system libraries of `Libs.private` in the generated pkg-config file.
fn libs_private(profile_dir: &Path) -> Vec<String> {
    let pc = std::fs::read_to_string(profile_dir.join("pkgconfig/wec_client.pc")).unwrap();
    assert!(
        pc.contains(&format!("prefix={}\n", profile_dir.display())),
        "wec_client.pc: prefix is the build tree\n{pc}"
    );
    pc.lines()
        .find_map(|l| l.strip_prefix("Libs.private:"))
        .expect("Libs.private in wec_client.pc")
        .split_whitespace()
        .map(str::to_owned)
        .collect()
}

const BAD_INPUT_C: &str = r#"
#include <stdio.h>
#include <string.h>
#include "wec_client.h"

static int failures = 0;
#define CHECK(expr, want) do { \
    WecClientResult rc_ = (expr); \
    char msg_[256]; wec_client_last_error_message(msg_, sizeof msg_); \
    if (rc_ != (want)) { failures++; \
        printf("FAIL %s: %s, want %s (%s)\n", #expr, wec_client_result_name(rc_), #want, msg_); } \
    else printf("ok %s -> %s: %s\n", #expr, wec_client_result_name(rc_), rc_ ? msg_ : ""); \
} while (0)

int main(int argc, char **argv) {
    const char *prefix = argc > 1 ? argv[1] : "wec_";
    WecClient *client = NULL;
    WecSubscription *sub = NULL;
    WecEstimate e;
    WecEstimatorStatus st;
    uint32_t n = 7;
    char tiny[4];
    CHECK(wec_client_open(NULL, &client), WEC_CLIENT_NULL_ARGUMENT);
    CHECK(wec_client_open("no/slash", &client), WEC_CLIENT_INVALID_ARGUMENT);
    CHECK(wec_client_open("", &client), WEC_CLIENT_INVALID_ARGUMENT);
    CHECK(wec_client_last_error_message(tiny, sizeof tiny), WEC_CLIENT_BUFFER_TOO_SMALL);
    if (strlen(tiny) != 3) { failures++; printf("FAIL tiny buffer holds %zu bytes\n", strlen(tiny)); }
    CHECK(wec_client_open(prefix, &client), WEC_CLIENT_OK);
    CHECK(wec_client_subscribe(client, 0, "nope", 0, &sub), WEC_CLIENT_INVALID_ARGUMENT);
    CHECK(wec_client_subscribe(NULL, 0, "ekf", 0, &sub), WEC_CLIENT_NULL_ARGUMENT);
    CHECK(wec_client_subscribe(client, 9999, "ekf", WEC_CLIENT_WITH_STATUS, &sub), WEC_CLIENT_OK);
    CHECK(wec_client_publishers(sub, &n), WEC_CLIENT_OK);
    if (n != 0) { failures++; printf("FAIL %u publishers\n", n); }
    CHECK(wec_client_take_next(sub, 30, &e), WEC_CLIENT_TIMEOUT);
    CHECK(wec_client_take_latest(sub, 0, &e, NULL), WEC_CLIENT_TIMEOUT);
    CHECK(wec_client_take_next(sub, 0, NULL), WEC_CLIENT_NULL_ARGUMENT);
    CHECK(wec_client_latest_status(sub, &st), WEC_CLIENT_NOT_FOUND);
    CHECK(wec_client_wait(NULL, 10), WEC_CLIENT_NULL_ARGUMENT);
    wec_client_unsubscribe(sub);
    wec_client_close(client);
    wec_client_unsubscribe(NULL);
    wec_client_close(NULL);
    printf("%d failures\n", failures);
    return failures != 0;
}
"#;

#[test]
fn a_c_program_linked_statically_gets_error_codes_not_crashes() {
    let Some(lib) = static_lib() else {
        panic!(
            "no libwec_client.a next to {}: `cargo build --release -p wec-client` builds it",
            include_dir().display()
        );
    };
    let profile_dir = include_dir().parent().unwrap().to_path_buf();
    let dir = scratch("badinput");
    let src = dir.join("bad_input.c");
    std::fs::write(&src, BAD_INPUT_C).unwrap();
    let exe = dir.join("bad_input");
    run(Command::new(compiler("CC", "cc"))
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror"])
        .arg("-I")
        .arg(include_dir())
        .arg(&src)
        .arg(&lib)
        .args(libs_private(&profile_dir))
        .arg("-o")
        .arg(&exe));
    let prefix = format!("wcc{}_", std::process::id());
    let out = Command::new(&exe).arg(&prefix).output().unwrap();
    let _ = wec_transport::remove_prefix_files(&prefix);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("0 failures"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
