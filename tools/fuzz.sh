#!/usr/bin/env bash
# Run every fuzz target of fuzz/ for SECONDS seconds each with AddressSanitizer (and its leak
# checker), starting from the committed corpus in fuzz/corpus/<target>/. Exits non-zero when a
# target crashes, hangs (a single input running longer than TIMEOUT seconds), leaks or runs out of
# memory; the reproducer is then in fuzz/artifacts/<target>/.
#
#   tools/fuzz.sh SECONDS [TARGET...]
#
# New inputs that reach new code go to target/fuzz-corpus/<target>/ (not into the repository);
# copy interesting ones into fuzz/corpus/<target>/ by hand. Needs a nightly toolchain and
# cargo-fuzz (`cargo install cargo-fuzz`).
set -u -o pipefail

seconds=${1:?usage: tools/fuzz.sh SECONDS [TARGET...]}
shift
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root/fuzz"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(cargo +nightly fuzz list)
fi
timeout_s=${TIMEOUT:-30}
failed=()
for t in "${targets[@]}"; do
    work="$root/target/fuzz-corpus/$t"
    mkdir -p "$work" "$root/fuzz/artifacts/$t"
    echo "== $t: ${seconds}s (corpus fuzz/corpus/$t, new inputs in target/fuzz-corpus/$t)"
    # -sanitizer=address is cargo-fuzz's default; leaks are reported by LeakSanitizer at the end of
    # each input that allocated more than it freed (-detect_leaks=1, the default).
    if ! cargo +nightly fuzz run --sanitizer=address "$t" "$work" "corpus/$t" -- \
        -max_total_time="$seconds" -timeout="$timeout_s" -rss_limit_mb=4096 -detect_leaks=1 -print_final_stats=1; then
        failed+=("$t")
    fi
done
if [ ${#failed[@]} -ne 0 ]; then
    echo "FAILED: ${failed[*]} (reproducers in fuzz/artifacts/)"
    exit 1
fi
echo "all targets ran ${seconds}s without a crash, hang or leak: ${targets[*]}"
