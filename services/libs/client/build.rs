//! Generates `wec_client.h` with cbindgen into `$OUT_DIR`, and lays out the C development
//! files next to the libraries cargo builds, at a stable place (README.md, "Building"):
//!
//! ```text
//! target/<profile>/libwec_client.a, libwec_client.so     (cargo)
//! target/<profile>/include/wec_client.h                  (this script)
//! target/<profile>/include/wec_messages.h                (copied from messages/include)
//! target/<profile>/pkgconfig/wec_client.pc               (prefix = target/<profile>)
//! ```

use std::fs;
use std::path::{Path, PathBuf};

/// The system libraries a static `libwec_client.a` needs on Linux (`rustc --print
/// native-static-libs`).
const NATIVE_STATIC_LIBS: &str = "-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc";

fn main() {
    let crate_dir = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets it"));
    let messages_header = crate_dir.join("../../../messages/include/wec_messages.h");
    for path in ["src/lib.rs", "cbindgen.toml"] {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-changed={}", messages_header.display());

    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("services/libs/client/cbindgen.toml");
    let header = out_dir.join("wec_client.h");
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(crate_dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen: generating wec_client.h")
        .write_to_file(&header);

    // OUT_DIR = <target>/<profile>/build/wec-client-<hash>/out: the libraries are three up.
    let Some(profile_dir) = out_dir.ancestors().nth(3) else {
        println!(
            "cargo:warning=unexpected OUT_DIR layout; the header is only in {}",
            out_dir.display()
        );
        return;
    };
    let include = profile_dir.join("include");
    install(&header, &include.join("wec_client.h"));
    install(&messages_header, &include.join("wec_messages.h"));
    let pc = pkg_config(profile_dir);
    write_atomic(
        &profile_dir.join("pkgconfig").join("wec_client.pc"),
        pc.as_bytes(),
    );
    println!(
        "cargo:rustc-env=WEC_CLIENT_INCLUDE_DIR={}",
        include.display()
    );
}

/// The pkg-config file for the libraries in `prefix` (the build tree; `install.sh` writes one
/// for an installation prefix).
fn pkg_config(prefix: &Path) -> String {
    format!(
        "prefix={prefix}\n\
         libdir=${{prefix}}\n\
         includedir=${{prefix}}/include\n\
         \n\
         Name: wec_client\n\
         Description: C client of the WEC estimation service (iceoryx2 0.10.0)\n\
         Version: {version}\n\
         Cflags: -I${{includedir}}\n\
         Libs: -L${{libdir}} -lwec_client\n\
         Libs.private: {NATIVE_STATIC_LIBS}\n",
        prefix = prefix.display(),
        version = env!("CARGO_PKG_VERSION"),
    )
}

fn install(from: &Path, to: &Path) {
    let bytes = fs::read(from).unwrap_or_else(|e| panic!("{}: {e}", from.display()));
    write_atomic(to, &bytes);
}

/// Writes through a temporary file and a rename, so a concurrent reader (a C build, another
/// cargo) never sees half a file; skips the write when the content is unchanged.
fn write_atomic(to: &Path, bytes: &[u8]) {
    if fs::read(to).is_ok_and(|old| old == bytes) {
        return;
    }
    let dir = to.parent().expect("a file in a directory");
    fs::create_dir_all(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        to.file_name().expect("a file name").to_string_lossy(),
        std::process::id()
    ));
    fs::write(&tmp, bytes).unwrap_or_else(|e| panic!("{}: {e}", tmp.display()));
    fs::rename(&tmp, to).unwrap_or_else(|e| panic!("{}: {e}", to.display()));
}
