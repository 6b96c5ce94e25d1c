#!/usr/bin/env bash
# Instructions per frame per stage of nav-node's pipeline, counted by callgrind (valgrind):
# figures that stay the same on a noisy machine and carry over to another CPU by its clock and
# IPC (time ≈ instructions / (IPC × clock)). About 10 minutes: every stage is counted in its own
# run, twice (F1 and F2 frames), and the difference divided by F2 − F1, so model loading,
# warm-up and the bench's own work cancel out. Synthetic frames: the backbones' instructions do
# not depend on what the image shows, and rendering frames under valgrind would only add time.
# The refinement's do (how many pixels the target covers, how many iterations a fit takes), so
# its line is counted on a rendered recording (approach, seed 1: the bench's), frames F1+1…F2,
# and `total` is counted on both.
#
#   deploy/instructions.sh [CONFIG]      # default deploy/config/nav-node.toml; output in target/instructions/
set -euo pipefail
cd "$(dirname "$0")/.."
config=${1:-deploy/config/nav-node.toml}
bin=target/release/nav-node
out=target/instructions
F1=${F1:-5}
F2=${F2:-25}
command -v valgrind >/dev/null || { echo "instructions: valgrind missing (apt-get install valgrind)" >&2; exit 1; }
[ -x "$bin" ] || cargo build --release -p nav-node
mkdir -p "$out"
# stage name, then the function(s) whose inclusive instructions make it (never inlined; see the
# #[inline(never)] markers in nav-node/pipeline/src)
stages=(
  "validate:nav_pipeline::frame::check_header,nav_pipeline::tracker::Tracker::check_sequence"
  "preprocess:nav_pipeline::preprocess::preprocess_rgb,nav_pipeline::preprocess::preprocess_depth"
  "rgb_backbone:nav_pipeline::backbones::rgb_backbone"
  "depth_backbone:nav_pipeline::backbones::depth_backbone"
  "recurrent:nav_pipeline::pipeline::Pipeline::step"
  "gate:nav_pipeline::gate::gate"
  "total:nav_pipeline::pipeline::Pipeline::process"
)
count() { # functions (comma-separated), frames, frame source (bench arguments) → instructions collected inside them
  local args=() f
  IFS=, read -ra fns <<< "$1"
  for f in "${fns[@]}"; do args+=("--toggle-collect=$f"); done
  # shellcheck disable=SC2086 # the source is two words or one
  valgrind --tool=callgrind --collect-atstart=no "${args[@]}" --callgrind-out-file="$out/cg.out" \
    "$bin" bench --config "$config" --frames "$2" $3 --threads 1 --period-ms 1000000 >/dev/null 2>"$out/valgrind.log"
  sed -n 's/.*Collected : \([0-9]*\).*/\1/p' "$out/valgrind.log"
}
line() { # name, functions, frame source
  local a b
  a=$(count "$2" "$F1" "$3")
  b=$(count "$2" "$F2" "$3")
  if [ "${b:-0}" -le 0 ]; then
    # nothing collected: the function is not in the binary under that name (inlined, renamed,
    # or folded into another with the same body); a 0 in the table would read as free
    echo "instructions: $1: callgrind collected nothing inside $2 (see $out/valgrind.log)" >&2
    exit 1
  fi
  printf '%-24s %16d\n' "$1" $(( (b - a) / (F2 - F1) )) | tee -a "$out/instructions.txt"
}
printf '%-24s %16s\n' stage "instructions/frame" | tee "$out/instructions.txt"
for s in "${stages[@]}"; do
  line "${s%%:*}" "${s#*:}" --synthetic
done
rec=$out/approach-1.mcap
if [ ! -f "$rec" ]; then
  [ -x target/release/sim-feeder ] || cargo build --release -p sim-feeder
  target/release/sim-feeder render --scenario approach --seed 1 --out "$rec.partial" >/dev/null
  mv "$rec.partial" "$rec"
fi
line "refine (recording)" nav_pipeline::refine::Refiner::run "--recording $rec"
line "total (recording)" nav_pipeline::pipeline::Pipeline::process "--recording $rec"
echo "instructions: $out/instructions.txt (callgrind, --threads 1, $config; refine and the second total on $rec)"
