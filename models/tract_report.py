"""The upstream-ready reproducer for tract's convolution speed on the flight model's early layers
(docs/src/results/tract.md, "Small-channel convolutions").

  models/.venv/bin/python models/tract_report.py [--core 1] [--runs 500] [--repeats 3] [--out DIR]

Writes one single-operator ONNX file per case (onnx.helper, random weights from a fixed seed: the
time does not depend on their values), times each in onnxruntime (one intra- and one inter-op
thread) and in tract (nav-node's `onnx_time` example: the way the node loads a model, concrete
input shape, `into_optimized`, one thread), both pinned to the same core, and prints a Markdown
table: the matrix-product shape tract runs (m output channels, k = input channels x kernel, n
output pixels), MFLOP, p50 in each runtime (best of --repeats runs of --runs), the ratio, the
GFLOP/s each reaches and the operators of tract's plan (those with 1 % of the run or more). Needs
onnx, onnxruntime and numpy (models/.venv has them; no torch) and

  cargo build --release -p nav-pipeline --example onnx_time

An upstream reader without this repository runs the same files with tract's own command line:
`tract FILE.onnx -i 1,3,140,202,f32 profile --bench`.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from side_by_side import ort_times  # noqa: E402

OPSET = 17
# name, input shape, output channels, kernel, stride, pad: the flight model's first layers
# (net.py, on the 2x2-pooled inputs the node feeds), and a wider layer for contrast
CONVS = [
    ("rgb conv1", (1, 3, 140, 202), 16, 5, 2, 2),
    ("rgb conv2", (1, 16, 70, 101), 32, 3, 2, 1),
    ("rgb conv3", (1, 32, 35, 51), 64, 3, 2, 1),
    ("depth conv1", (1, 1, 70, 101), 16, 3, 2, 1),
]
# layers that tract 0.23.10 plans as its direct convolution (`DirectSpatialConv`: at most 64
# inputs per output point, output rows of at least 128, a stride along W of at most 2), for
# contrast: the same kernel and channels as rgb conv1 / depth conv1 but at stride 1, so the
# output rows are 202 and 203 wide
DIRECT = [
    ("rgb conv1 at stride 1, 3x3", (1, 3, 140, 202), 16, 3, 1, 1),
    ("depth conv1 at stride 1, full-size map", (1, 1, 141, 203), 16, 3, 1, 1),
]


# a ReLU after the convolution, as in the flight model: tract fuses it into the 1x1
# convolution's product, and runs it as an operator of its own after an im2col one
RELU = [
    ("rgb conv1", (1, 3, 140, 202), 16, 5, 2, 2),
    ("the flight model's last conv, 1x1", (1, 128, 5, 7), 32, 1, 1, 0),
]


def conv_model(shape, co, k, s, p, rng, relu=False):
    ci = shape[1]
    w = numpy_helper.from_array((rng.standard_normal((co, ci, k, k)) * 0.1).astype(np.float32), "w")
    b = numpy_helper.from_array(np.zeros(co, np.float32), "b")
    node = helper.make_node("Conv", ["x", "w", "b"], ["c" if relu else "y"], kernel_shape=[k, k],
                            strides=[s, s], pads=[p] * 4)
    oh, ow = (shape[2] + 2 * p - k) // s + 1, (shape[3] + 2 * p - k) // s + 1
    nodes = [node, helper.make_node("Relu", ["c"], ["y"])] if relu else [node]
    g = helper.make_graph(
        nodes, "conv", [helper.make_tensor_value_info("x", TensorProto.FLOAT, list(shape))],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, co, oh, ow])], [w, b])
    mkn = (co, ci * k * k, oh * ow)
    return g, mkn


def matmul_model(n, kk, m, rng):
    """conv1's arithmetic on patches gathered beforehand: [n, k] x [k, m]."""
    w = numpy_helper.from_array((rng.standard_normal((kk, m)) * 0.1).astype(np.float32), "w")
    node = helper.make_node("MatMul", ["x", "w"], ["y"])
    g = helper.make_graph(
        [node], "matmul", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [n, kk])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [n, m])], [w])
    return g, (m, kk, n)


def save(graph, path):
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="tract_report")
    m.ir_version = 8
    onnx.checker.check_model(m)
    onnx.save(m, path)


def tract_p50(timer, path, shape, runs, core):
    out = subprocess.run(["taskset", "-c", str(core), timer, path, ",".join(map(str, shape)), str(runs)],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)["p50_us"]


def tract_plan(timer, path, shape, core):
    """The operators tract runs for the case (those with at least 1 % of the run), in order."""
    out = subprocess.run(["taskset", "-c", str(core), timer, path, ",".join(map(str, shape)), "50", "--nodes"],
                         check=True, capture_output=True, text=True).stdout
    return " + ".join(n["op"] for n in json.loads(out)["nodes"] if n["op"] != "Source")


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--core", type=int, default=1)
    p.add_argument("--runs", type=int, default=500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", help="folder for the ONNX files (default: a temporary one)")
    p.add_argument("--timer", default=os.path.join(root, "target", "release", "examples", "onnx_time"))
    a = p.parse_args()
    if not os.access(a.timer, os.X_OK):
        raise SystemExit(f"no tract timer at {a.timer}: cargo build --release -p nav-pipeline --example onnx_time")
    out = a.out or tempfile.mkdtemp(prefix="tract_report_")
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(7)
    cases = []
    for (name, shape, co, k, s, pad), relu in [(c, False) for c in CONVS + DIRECT] + [(c, True) for c in RELU]:
        g, mkn = conv_model(shape, co, k, s, pad, rng, relu)
        cases.append((f"{name}: Conv {shape[1]}->{co}, {k}x{k}/{s} pad {pad} on {'x'.join(map(str, shape))}"
                      + (" + Relu" if relu else ""), g, shape, mkn))
    m, kk, n = cases[0][3]
    g, mkn = matmul_model(n, kk, m, rng)
    cases.insert(len(CONVS), (f"rgb conv1 as MatMul [{n}x{kk}] x [{kk}x{m}] (patches gathered beforehand)", g, (n, kk), mkn))
    os.sched_setaffinity(0, {a.core})
    print(f"one thread, core {a.core}, best p50 of {a.repeats} x {a.runs} runs; files in {out}\n")
    print("| case | m, k, n | MFLOP | onnxruntime p50 µs | tract p50 µs | tract / onnxruntime | GFLOP/s onnxruntime / tract | tract's plan |")
    print("|---|---|---|---|---|---|---|---|")
    for i, (label, g, shape, (m, kk, n)) in enumerate(cases):
        path = os.path.join(out, f"case{i}.onnx")
        save(g, path)
        x = np.random.default_rng(i).standard_normal(shape).astype(np.float32)
        ort = min(float(np.median(ort_times(path, lambda sess: {"x": x}, a.runs))) for _ in range(a.repeats))
        tr = min(tract_p50(a.timer, path, shape, a.runs, a.core) for _ in range(a.repeats))
        plan = tract_plan(a.timer, path, shape, a.core)
        mflop = 2 * m * kk * n / 1e6
        print(f"| {label} | {m}, {kk}, {n} | {mflop:.1f} | {ort:.0f} | {tr:.0f} | {tr / ort:.2f} | "
              f"{mflop / ort * 1e3:.0f} / {mflop / tr * 1e3:.0f} | {plan} |", flush=True)


if __name__ == "__main__":
    main()
