#!/usr/bin/env bash
# Build and run every cargo-fuzz target in fuzz/ for a bounded time each, with AddressSanitizer
# (cargo-fuzz's default) on the nightly toolchain; exit non-zero on the first crash, leak or
# timeout. New inputs go to a temporary corpus: the seed corpus in fuzz/corpus/<target>/ stays as
# it is.
#
#   tools/fuzz.sh [seconds per target, default 60]
#
# Needs: rustup's nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
set -euo pipefail
seconds="${1:-60}"
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root/fuzz"
command -v cargo-fuzz >/dev/null || { echo "fuzz.sh: cargo-fuzz is not installed (cargo install cargo-fuzz)" >&2; exit 2; }
targets=$(cargo +nightly fuzz list)
[ -n "$targets" ] || { echo "fuzz.sh: no fuzz targets in fuzz/" >&2; exit 2; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for t in $targets; do
    mkdir -p "$work/$t" "corpus/$t"
    echo "== fuzz target $t: $seconds s (AddressSanitizer)"
    cargo +nightly fuzz build --sanitizer address "$t"
    # The temporary corpus first (libFuzzer writes new inputs to the first directory).
    cargo +nightly fuzz run --sanitizer address "$t" "$work/$t" "corpus/$t" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
    echo "== $t: no crash in $seconds s"
done
