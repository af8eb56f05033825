#!/usr/bin/env bash
# The system packages `make test` needs: libclang-dev (bindgen in the Rust test dependencies fmi and
# fmi-sys), a C compiler (the cc crate) and liggghts (the side-by-side physics tests). Installs the
# missing ones with apt-get when running as root; otherwise names them and fails.
set -euo pipefail

missing=()
have_pkg() { command -v dpkg-query >/dev/null && dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

if ! have_pkg libclang-dev && ! ls /usr/lib/llvm-*/lib/libclang.so* /usr/lib/*/libclang*.so* >/dev/null 2>&1; then
    missing+=(libclang-dev)
fi
if ! command -v cc >/dev/null; then
    missing+=(build-essential)
fi
if ! have_pkg liggghts && ! command -v liggghts >/dev/null && ! command -v lmp_auto >/dev/null; then
    missing+=(liggghts)
fi
if ! command -v cargo >/dev/null; then
    echo "cargo is not installed: install Rust (https://rustup.rs), then run make again" >&2
    exit 1
fi

if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing ${missing[*]} with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q
    apt-get install -y -q --no-install-recommends "${missing[@]}"
else
    echo "missing system packages: ${missing[*]}" >&2
    echo "install them, e.g.: sudo apt-get install -y --no-install-recommends ${missing[*]}" >&2
    exit 1
fi
