"""nav-node (tract) and onnxruntime side by side, in one run, on one core (or the same N cores).

  python models/side_by_side.py [--frames 1000] [--core 0 | --cores 0,1 [--backbones 2]]
                                [--matmul M] [--flight models/flight] [--nav-node target/release/nav-node]
                                [--config deploy/config/nav-node.toml]

Runs `nav-node bench --json --pin CORE` (the whole pipeline: preprocess, tract backbones,
recurrent step, gate), then each ONNX file of the flight model through onnxruntime with one
intra-op and one inter-op thread, pinned to the same core, on the inputs of its golden vectors,
and prints p50 / p99 per stage and the ratio nav-node / onnxruntime. The onnxruntime figures are
the model alone (no preprocessing or gate), so the totals compare the model stages only.

With `--cores LIST` (N cores) both sides get the N cores: nav-node runs under `taskset -c LIST`
with `--matmul M` (M threads share each matrix product; `--matmul`, default N) and `--threads B`
backbone threads (`--backbones`, default 1), onnxruntime with N intra-op threads, its process on
the same cores.
Needs onnxruntime and numpy (models/requirements-check.txt), not torch.
"""

import argparse
import json
import os
import subprocess
import sys
import time
import tomllib

import numpy as np
import onnxruntime as ort

STAGES = {"rgb": "rgb_backbone", "depth": "depth_backbone", "recurrent": "recurrent"}


def percentiles(us):
    v = np.sort(np.asarray(us))
    def at(q):  # nearest rank, as nav-node bench
        return float(v[min(len(v), max(1, int(np.ceil(q * len(v))))) - 1])

    return at(0.5), at(0.99)


def ort_times(path, feed_of, frames, warmup=10, threads=1):
    """Per-run µs of `frames` runs of `path` in onnxruntime, `threads` intra-op threads and one
    inter-op thread, after `warmup` runs; `feed_of(session)` gives the inputs."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    feed = feed_of(sess)
    for _ in range(warmup):
        sess.run(None, feed)
    us = []
    for _ in range(frames):
        t0 = time.perf_counter_ns()
        sess.run(None, feed)
        us.append((time.perf_counter_ns() - t0) / 1e3)
    return us


def ort_stage(path, golden, frames, threads):
    g = np.load(golden)
    # golden inputs have the model's shapes
    feed = lambda sess: {i.name: g[i.name] for i in sess.get_inputs()}  # noqa: E731
    return percentiles(ort_times(path, feed, frames, threads=threads))


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=1000)
    p.add_argument("--core", type=int, default=0)
    p.add_argument("--cores", default=None, help="comma-separated cores for both sides (N threads each)")
    p.add_argument("--backbones", type=int, choices=[1, 2], default=1, help="nav-node's backbone threads")
    p.add_argument("--matmul", type=int, default=None, help="nav-node's threads per matrix product (default: N)")
    p.add_argument("--flight", default=os.path.join(root, "models", "flight"))
    p.add_argument("--nav-node", default=os.path.join(root, "target", "release", "nav-node"))
    p.add_argument("--config", default=os.path.join(root, "deploy", "config", "nav-node.toml"))
    a = p.parse_args()
    if not os.access(a.nav_node, os.X_OK):
        sys.exit(f"side_by_side: {a.nav_node} not found: cargo build --release -p nav-node")
    cores = [int(c) for c in a.cores.split(",")] if a.cores else [a.core]
    matmul = a.matmul or len(cores)
    cmd = [a.nav_node, "bench", "--config", a.config, "--frames", str(a.frames), "--json", "--period-ms", "1000"]
    if len(cores) == 1:
        cmd += ["--pin", str(cores[0])]
    else:
        cmd = ["taskset", "-c", ",".join(map(str, cores))] + cmd + [
            "--matmul", str(matmul), "--threads", str(a.backbones)]
    bench = subprocess.run(cmd, check=True, capture_output=True, text=True)
    tract = {s["name"]: s for s in json.loads(bench.stdout)["stages"]}
    os.sched_setaffinity(0, set(cores))
    with open(os.path.join(a.flight, "manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    rows, sums = [], {"tract": [0.0, 0.0], "ort": [0.0, 0.0]}
    for key, stage in STAGES.items():
        spec = manifest["files"][key]
        o50, o99 = ort_stage(os.path.join(a.flight, spec["file"]), os.path.join(a.flight, spec["golden"]), a.frames,
                            len(cores))
        t50, t99 = tract[stage]["p50_us"], tract[stage]["p99_us"]
        rows.append((stage, t50, t99, o50, o99))
        for k, v in (("tract", (t50, t99)), ("ort", (o50, o99))):
            sums[k][0] += v[0]
            sums[k][1] += v[1]
    if len(cores) == 1:
        how = f"one thread each, core {cores[0]}"
    else:
        how = (f"{len(cores)} threads each (nav-node: --matmul {matmul}, {a.backbones} backbone thread(s)), "
               f"cores {a.cores}")
    print(f"nav-node (tract) vs onnxruntime {ort.__version__}, {how}, {a.frames} frames; µs")
    print(f"  {'stage':<16} {'tract p50':>10} {'tract p99':>10} {'ort p50':>10} {'ort p99':>10} {'ratio p50':>10} {'ratio p99':>10}")
    for stage, t50, t99, o50, o99 in rows + [("model stages", *sums["tract"], *sums["ort"])]:
        print(f"  {stage:<16} {t50:>10.0f} {t99:>10.0f} {o50:>10.0f} {o99:>10.0f} {t50 / o50:>10.2f} {t99 / o99:>10.2f}")
    if a.backbones == 2 and len(cores) > 1:
        wall = max(tract["rgb_backbone"]["p50_us"], tract["depth_backbone"]["p50_us"]) + tract["recurrent"]["p50_us"]
        print(f"  with the backbones side by side the model stages take about {wall:.0f} µs of a frame at p50 "
              f"(the longer backbone + recurrent), {wall / sums['ort'][0]:.2f}× onnxruntime's")
    others = sum(tract[s]["p50_us"] for s in tract if s not in STAGES.values())
    print(f"  nav-node's other stages (validate, preprocess, gate): {others:.0f} µs at p50")


if __name__ == "__main__":
    main()
