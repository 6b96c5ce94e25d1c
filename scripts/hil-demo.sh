#!/usr/bin/env bash
# Main job until the HIL harness exists: render a built-in scenario, check the recording, and
# replay it in lockstep over iceoryx2 shared memory to a stand-in consumer (frame-probe, which
# checks every frame against the wire contract and answers with a pose per frame, as nav-node
# will). Output under runs/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
out=runs/demo
mkdir -p "$out"
cargo build --release -p sim-feeder -p nav-e2e
feeder=target/release/sim-feeder
probe=target/release/frame-probe
prefix="nav_demo_$$"
frames=200

"$feeder" render --scenario approach --seed 1 --frames "$frames" --out "$out/approach.mcap" --force
"$feeder" info "$out/approach.mcap" --verify

"$probe" --prefix "$prefix" --frames "$frames" --echo --timeout-s 120 > "$out/probe.txt" &
probe_pid=$!
trap 'kill $probe_pid 2>/dev/null || true' EXIT
until grep -q ready "$out/probe.txt" 2>/dev/null; do sleep 0.1; done

"$feeder" replay "$out/approach.mcap" --pace lockstep --iox-prefix "$prefix" --json > "$out/replay.json"
wait $probe_pid
trap - EXIT
received=$(grep -c '^[0-9]' "$out/probe.txt")
echo "lockstep replay: $received of $frames frames received intact by the consumer"
echo "summary: $(cat "$out/replay.json")"
echo "recording: $out/approach.mcap (opens in Foxglove)"
test "$received" -eq "$frames"
