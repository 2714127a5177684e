#!/bin/sh
# Installs libwec_client (static and shared library, wec_client.h, wec_messages.h and a
# pkg-config file for the installation prefix) from this repository's cargo build.
#
#   cargo build --release -p wec-client
#   services/libs/client/install.sh [--prefix /usr/local] [--profile release] [--libdir lib]
#
# DESTDIR is honoured (staged installs, packages). CARGO_TARGET_DIR is honoured.
set -eu

prefix=/usr/local
profile=release
libdir_name=lib
while [ $# -gt 0 ]; do
    case "$1" in
        --prefix) prefix=$2; shift 2 ;;
        --profile) profile=$2; shift 2 ;;
        --libdir) libdir_name=$2; shift 2 ;;
        -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
        *) echo "install.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
case "$prefix" in
    /*) ;;
    *) echo "install.sh: --prefix must be an absolute path, not $prefix" >&2; exit 2 ;;
esac

root=$(cd "$(dirname "$0")/../../.." && pwd)
build="${CARGO_TARGET_DIR:-$root/target}/$profile"
for f in libwec_client.a libwec_client.so include/wec_client.h include/wec_messages.h \
         pkgconfig/wec_client.pc; do
    if [ ! -f "$build/$f" ]; then
        echo "install.sh: $build/$f is missing: run 'cargo build --$profile -p wec-client' first" \
             "(or 'cargo build -p wec-client' for --profile debug)" >&2
        exit 1
    fi
done

dest="${DESTDIR:-}"
lib="$prefix/$libdir_name"
install -d "$dest$lib" "$dest$lib/pkgconfig" "$dest$prefix/include"
install -m 0644 "$build/libwec_client.a" "$dest$lib/libwec_client.a"
install -m 0755 "$build/libwec_client.so" "$dest$lib/libwec_client.so"
install -m 0644 "$build/include/wec_client.h" "$build/include/wec_messages.h" "$dest$prefix/include/"
# The build tree's .pc with this prefix and library directory.
sed -e "s|^prefix=.*|prefix=$prefix|" \
    -e "s|^libdir=.*|libdir=\${prefix}/$libdir_name|" \
    "$build/pkgconfig/wec_client.pc" > "$dest$lib/pkgconfig/wec_client.pc"
chmod 0644 "$dest$lib/pkgconfig/wec_client.pc"
echo "installed libwec_client into $dest$prefix (pkg-config: $lib/pkgconfig/wec_client.pc)"
