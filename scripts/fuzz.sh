#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser and the frame path: scripts/fuzz.sh [SECONDS] [TARGET...]
#
# Runs each target (default: all six) for SECONDS (default 60) with libFuzzer through cargo fuzz
# (nightly toolchain; `cargo install cargo-fuzz`). Corpora are kept in fuzz/corpus/TARGET between
# runs (seeded from fuzz/seeds/, regenerated from the repository each time); every crash, leak
# or timeout input is copied to fuzz/regressions/TARGET/, which `cargo test -p nav-fuzz`
# replays on stable: commit it with the fix. Prints executions, coverage and findings per
# target, and exits 1 when a target found something.
#
# FUZZ_JOBS=N runs N targets at once (default 1); FUZZ_NICE=19 lowers their priority.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(frame mcap trajectory import config campaign)
fi
command -v cargo-fuzz >/dev/null || { echo "fuzz.sh: cargo-fuzz not installed (cargo install cargo-fuzz)" >&2; exit 1; }
rustup run nightly rustc --version >/dev/null 2>&1 || { echo "fuzz.sh: no nightly toolchain (rustup toolchain install nightly)" >&2; exit 1; }

# inputs larger than the default 4 kB: a frame is a 96-byte header and a ~113 kB payload
declare -A max_len=([frame]=131072 [mcap]=65536 [trajectory]=8192 [import]=16384 [config]=16384 [campaign]=8192)

echo "fuzz.sh: seeds"
cargo run -q --release -p nav-fuzz --example write_seeds -- fuzz/seeds >/dev/null
echo "fuzz.sh: building the targets (cargo +nightly fuzz build -O)"
cargo +nightly fuzz build -O 2>&1 | tail -1

run_one() {
    local t=$1
    local log=fuzz/artifacts/$t.log
    mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t" "fuzz/regressions/$t"
    nice -n "${FUZZ_NICE:-0}" cargo +nightly fuzz run -O "$t" "fuzz/corpus/$t" "fuzz/seeds/$t" -- \
        -max_total_time="$seconds" -max_len="${max_len[$t]}" -timeout=20 -rss_limit_mb=4096 \
        -print_final_stats=1 >"$log" 2>&1 || true
    local found=0
    for f in fuzz/artifacts/"$t"/crash-* fuzz/artifacts/"$t"/leak-* fuzz/artifacts/"$t"/timeout-* fuzz/artifacts/"$t"/oom-*; do
        [ -e "$f" ] || continue
        cp "$f" "fuzz/regressions/$t/"
        found=$((found + 1))
    done
    local execs cov ft units
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
    ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
    units=$(find "fuzz/corpus/$t" -type f | wc -l)
    printf '%-11s %6ss  execs %-10s cov %-6s ft %-6s corpus %-5s found %s  (log %s)\n' \
        "$t" "$seconds" "$execs" "$cov" "$ft" "$units" "$found" "$log"
    [ "$found" -eq 0 ]
}

status=0
jobs=${FUZZ_JOBS:-1}
pids=()
for t in "${targets[@]}"; do
    run_one "$t" &
    pids+=($!)
    if [ ${#pids[@]} -ge "$jobs" ]; then
        wait "${pids[0]}" || status=1
        pids=("${pids[@]:1}")
    fi
done
for p in "${pids[@]}"; do wait "$p" || status=1; done
[ $status -eq 0 ] && echo "fuzz.sh: nothing found" || echo "fuzz.sh: findings copied to fuzz/regressions/ (replay: cargo test -p nav-fuzz)"
exit $status
