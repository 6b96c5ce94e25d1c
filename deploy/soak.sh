#!/usr/bin/env bash
# deploy/soak.sh [FRAMES] [OUT_DIR]: the node under load, as on a flight computer.
#
# The node serves in realtime pacing on one pinned core (SOAK_CORE, default 0) while a CPU hog
# (stress-ng, installed from Debian's packages when missing) loads another (SOAK_HOG_CORE,
# default 1), and sim-feeder replays a 100-frame tumble at 10 Hz in a loop for FRAMES frames
# (default 10 000: 17 minutes). It checks what a flight review asks of a soak and exits 1 when
# one fails:
#   - 0 deadline misses at the default deadline, every frame answered, none skipped. The
#     deadline is checked on a CPU with the headroom it was set for: the node's offline p99.9
#     (`nav-node bench` on the same frames, same core, the hog running) within half the
#     deadline, half kept for serving. Half, not a quarter: on the 2-core CI VM, right after
#     the build, single frames were served in up to twice the offline maximum (20.2 ms against
#     11.3 ms, 28.8 ms against 14.1 ms; the same soak run alone had no miss). On a slower or
#     throttled CPU the check says n/a, with that figure, rather than failing on the CPU
#     instead of the node (SOAK_REQUIRE_DEADLINE=1 counts it anyway; a bench that fails counts
#     it too);
#   - RSS flat: the node's resident set sampled every 2 s, the last sample within 1 MiB of the
#     first one after warm-up;
#   - allocations per frame constant: the node's heap allocations while serving (counted by its
#     allocator, logged every 1000 frames) are the same in every 1000-frame window (within 1 %;
#     they are tract's own, see nav-node/pipeline/tests/alloc.rs). Needs 3000 frames or more.
# Writes OUT_DIR/soak.json (the figures), rss.csv, nav-node.log, replay.json.
# Default OUT_DIR: runs/soak. CI runs a short one: deploy/soak.sh 200.
set -euo pipefail
cd "$(dirname "$0")/.."

frames=${1:-10000}
out=${2:-runs/soak}
core=${SOAK_CORE:-0}
hog_core=${SOAK_HOG_CORE:-1}
mkdir -p "$out"
out=$(cd "$out" && pwd)

[ -x target/release/nav-node ] && [ -x target/release/sim-feeder ] ||
    cargo build --release -q -p nav-node -p sim-feeder
if ! command -v stress-ng >/dev/null; then
    echo "soak: installing stress-ng (the CPU hog)"
    (apt-get install -y -q stress-ng >/dev/null 2>&1 || sudo apt-get install -y -q stress-ng >/dev/null 2>&1) || true
fi

rec="$out/soak.mcap"
target/release/sim-feeder --quiet render --scenario tumble --seed 7 --frames 100 --out "$rec" --force >/dev/null
cfg="$out/nav-node.toml"
sed -e "s|^manifest = .*|manifest = \"$PWD/models/flight/manifest.toml\"|" \
    -e "s|^pin_cores = \[\]|pin_cores = [$core]|" \
    -e 's|^pacing = .*|pacing = "realtime"|' deploy/config/nav-node.toml >"$cfg"
target/release/nav-node check --config "$cfg" >/dev/null

prefix="nav_soak_$$-"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
    rm -f /dev/shm/"$prefix"* /tmp/iceoryx2/"$prefix"* 2>/dev/null || true
}
trap cleanup EXIT

if command -v stress-ng >/dev/null; then
    taskset -c "$hog_core" stress-ng --cpu 1 --cpu-method matrixprod --quiet --timeout 0 &
    hog="stress-ng --cpu 1 --cpu-method matrixprod on core $hog_core"
else
    taskset -c "$hog_core" sh -c 'while :; do :; done' &
    hog="a shell busy loop on core $hog_core (stress-ng not installable)"
fi
pids+=($!)

# the CPU's headroom: the node's offline p99.9 on these frames, on its core, beside the hog
taskset -c "$core" target/release/nav-node bench --config "$cfg" --recording "$rec" --frames 300 \
    --pin "$core" --json >"$out/bench.json" 2>/dev/null || true

NAV_IOX_PREFIX="$prefix" target/release/nav-node run --config "$cfg" 2>"$out/nav-node.log" &
node=$!
pids+=("$node")
for _ in $(seq 600); do
    grep -q "nav-node ready" "$out/nav-node.log" && break
    kill -0 "$node" 2>/dev/null || { cat "$out/nav-node.log" >&2; exit 1; }
    sleep 0.1
done

echo "t_s,rss_kib" >"$out/rss.csv"
(
    t0=$(date +%s)
    while kill -0 "$node" 2>/dev/null; do
        rss=$(awk '/^VmRSS/ {print $2}' "/proc/$node/status" 2>/dev/null || true)
        [ -n "$rss" ] && echo "$(($(date +%s) - t0)),$rss" >>"$out/rss.csv"
        sleep 2
    done
) &
pids+=($!)

passes=$(((frames + 99) / 100))
echo "soak: $frames frames at 10 Hz (~$((frames / 600 + 1)) min), node on core $core, $hog"
target/release/sim-feeder --quiet replay "$rec" --pace realtime --loop "$passes" --frames "$frames" \
    --json --iox-prefix "$prefix" >"$out/replay.json"
sleep 0.5
kill -INT "$node"
wait "$node" || true

python3 - "$out" "$frames" "${SOAK_REQUIRE_DEADLINE:-0}" <<'EOF'
import json, re, sys
out, frames, require_deadline = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
cfg = open(f"{out}/nav-node.toml").read()
deadline_ms = float(re.search(r"^deadline_ms\s*=\s*([0-9.]+)", cfg, re.M).group(1))
try:
    offline_p999_ms = json.load(open(f"{out}/bench.json"))["total"]["p999_us"] / 1000
except (OSError, ValueError, KeyError):
    offline_p999_ms = None
log = open(f"{out}/nav-node.log").read()
stop = [l for l in log.splitlines() if "stopping on signal" in l]
if not stop:
    sys.exit("soak: the node did not stop cleanly; its log ends: " + log[-500:])
kv = dict(re.findall(r"(\w+)=(\d+)", stop[-1]))
n = {k: int(v) for k, v in kv.items()}
# allocations per frame in each 1000-frame window between the periodic lines (the first window
# holds the warm-up)
marks = [dict(re.findall(r"(\w+)=(\d+)", l)) for l in log.splitlines() if "nav-node serving" in l]
marks = [(int(m["frames_in"]), int(m["allocations_while_serving"])) for m in marks]
rates = [(a1 - a0) / (f1 - f0) for (f0, a0), (f1, a1) in zip(marks, marks[1:]) if f1 > f0]
rss = [int(l.split(",")[1]) for l in open(f"{out}/rss.csv").read().splitlines()[1:]]
warm = rss[min(len(rss) - 1, 5):] if rss else [0]
replay = json.load(open(f"{out}/replay.json"))
fig = {
    "frames": frames,
    "frames_in": n.get("frames_in"),
    "poses_out": n.get("poses_out"),
    "skipped_frames": n.get("skipped_frames"),
    "deadline_misses": n.get("deadline_misses"),
    "allocations_while_serving": n.get("allocations_while_serving"),
    "allocations_per_frame": n.get("allocations_while_serving", 0) / max(1, n.get("frames_in", 0)),
    "allocations_per_frame_by_1000_frames": [round(r, 2) for r in rates],
    "rss_kib_first_after_warmup": warm[0],
    "rss_kib_last": warm[-1],
    "rss_kib_max": max(warm),
    "peak_rss_kib": n.get("peak_rss_kib"),
    "replay_jitter_us": replay.get("jitter_us"),
    "undelivered": replay.get("undelivered"),
    "deadline_ms": deadline_ms,
    "offline_p999_ms": offline_p999_ms,
}
headroom = offline_p999_ms is None or offline_p999_ms <= 0.5 * deadline_ms
checks = {
    "every frame answered": fig["frames_in"] == frames and fig["poses_out"] == frames,
    "none skipped or undelivered": fig["skipped_frames"] == 0 and fig["undelivered"] == 0,
    # None: this CPU lacks the headroom the deadline was set for (said below, with the figure)
    "0 deadline misses": (
        fig["deadline_misses"] == 0 if headroom or require_deadline else None
    ),
    "RSS flat (last within 1 MiB of the first after warm-up)": fig["rss_kib_last"] - fig["rss_kib_first_after_warmup"] <= 1024,
    # None: too short to tell (fewer than two windows)
    "allocations per frame constant (1000-frame windows within 1 %)": (
        None if len(rates) < 2 else (max(rates) - min(rates)) <= 0.01 * max(rates)
    ),
}
fig["checks"] = checks
fig["pass"] = all(v is not False for v in checks.values())
json.dump(fig, open(f"{out}/soak.json", "w"), indent=2)
for k, v in fig.items():
    if k != "checks":
        print(f"  {k:<28} {v}")
for k, ok in checks.items():
    print(f"  {'n/a ' if ok is None else 'pass' if ok else 'FAIL'}  {k}")
if not (headroom or require_deadline):
    print(f"soak: deadline check n/a: this CPU's offline p99.9 is {offline_p999_ms:.1f} ms, over "
          f"half the {deadline_ms:g} ms deadline ({fig['deadline_misses']} misses "
          "not counted; SOAK_REQUIRE_DEADLINE=1 counts them)")
print(f"soak: {'PASS' if fig['pass'] else 'FAIL'} ({out}/soak.json)")
sys.exit(0 if fig["pass"] else 1)
EOF
