#!/usr/bin/env bash
# Run every fuzz target of fuzz/ for SECONDS seconds each with AddressSanitizer (and its leak
# checker), starting from the committed corpus in fuzz/corpus/<target>/. Exits non-zero when a
# target crashes, hangs (a single input running longer than TIMEOUT seconds), leaks or runs out of
# memory; the reproducer is then in fuzz/artifacts/<target>/.
#
#   tools/fuzz.sh build               build every target (what a run would build), run nothing
#   tools/fuzz.sh SECONDS [TARGET...] build, then run the targets, JOBS of them at a time (default 1)
#
# Each target is single-threaded, so JOBS=2 on two cores halves the wall time at the same fuzzing
# time per target. A run's output goes to target/fuzz-logs/<target>.log; the final statistics are
# printed, the whole log when the target failed. New inputs that reach new code go to
# target/fuzz-corpus/<target>/ (not into the repository); copy interesting ones into
# fuzz/corpus/<target>/ by hand. Needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
set -u -o pipefail

arg=${1:?usage: tools/fuzz.sh build | SECONDS [TARGET...]}
shift
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root/fuzz"

# -sanitizer=address is cargo-fuzz's default; spelled out so that build and run use the same flags
# (a run then finds the binaries up to date).
flags=(--sanitizer=address)
if ! cargo +nightly fuzz build "${flags[@]}"; then
    echo "FAILED: the fuzz targets do not build"
    exit 1
fi
if [ "$arg" = build ]; then
    exit 0
fi
seconds=$arg

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(cargo +nightly fuzz list)
fi
timeout_s=${TIMEOUT:-30}
jobs=${JOBS:-1}
logs="$root/target/fuzz-logs"
mkdir -p "$logs"

run_one() {
    local t=$1 work="$root/target/fuzz-corpus/$1"
    mkdir -p "$work" "$root/fuzz/artifacts/$t"
    # Leaks are reported by LeakSanitizer at the end of each input that allocated more than it
    # freed (-detect_leaks=1, the default).
    cargo +nightly fuzz run "${flags[@]}" "$t" "$work" "corpus/$t" -- \
        -max_total_time="$seconds" -timeout="$timeout_s" -rss_limit_mb=4096 -detect_leaks=1 -print_final_stats=1 \
        >"$logs/$t.log" 2>&1
}

failed=()
report() {
    local t=$1 status=$2
    if [ "$status" -eq 0 ]; then
        echo "== $t: ${seconds}s, no crash, hang or leak ($(grep -h '^stat::number_of_executed_units' "$logs/$t.log" | tr -s ' ' | cut -d' ' -f2) inputs)"
    else
        echo "== $t FAILED (exit $status); its log:"
        cat "$logs/$t.log"
        failed+=("$t")
    fi
}

echo "== fuzzing ${targets[*]}: ${seconds}s each, $jobs at a time (corpus fuzz/corpus/<target>, new inputs in target/fuzz-corpus/<target>)"
i=0
while [ $i -lt ${#targets[@]} ]; do
    batch=("${targets[@]:i:jobs}")
    pids=()
    for t in "${batch[@]}"; do
        run_one "$t" &
        pids+=($!)
    done
    for k in "${!batch[@]}"; do
        status=0
        wait "${pids[$k]}" || status=$?
        report "${batch[$k]}" "$status"
    done
    i=$((i + jobs))
done
if [ ${#failed[@]} -ne 0 ]; then
    echo "FAILED: ${failed[*]} (reproducers in fuzz/artifacts/, logs in target/fuzz-logs/)"
    exit 1
fi
echo "all targets ran ${seconds}s without a crash, hang or leak: ${targets[*]}"
