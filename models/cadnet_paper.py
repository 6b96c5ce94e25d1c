"""CaDNET at the dimensions of its Table I (seed 000), random weights, for latency budgeting.

  models/.venv/bin/python models/cadnet_paper.py --out models/paper

RGB 281x405x3 -> five 5x5 stride-2 convolutions (64, 128, 256, 512, 1024; padding 3, then 2) ->
FC 1024; the same on the 141x203 depth map; 2048 features; three LSTM layers of 1000
(unidirectional for the node; --bidirectional for the offline variant); FC 1024; a 1024-wide
regression of which the first 12 values are used. Exported as rgb.onnx, depth.onnx and
recurrent.onnx with the flight model's interface, with a manifest.toml (shapes, FLOPs, sha256;
full-resolution inputs, no downsampling) and a nav-node.toml next to them, so that the node
runs it as it runs the flight model:

  target/release/nav-node bench --config models/paper/nav-node.toml --frames 20 [--threads 2]

Not committed (hundreds of MB). Prints the parameter count and checks it against the count
implied by Table I.
"""

import argparse
import hashlib
import os
import re
import tomllib

import torch
from torch import nn


def conv_out(n, k=5, s=2, p=2):
    return (n + 2 * p - k) // s + 1


def table_sizes(h, w):
    pads = [3, 2, 2, 2, 2]
    for p in pads:
        h, w = conv_out(h, p=p), conv_out(w, p=p)
    return h, w


class Backbone(nn.Module):
    def __init__(self, cin, h, w):
        super().__init__()
        chans = [cin, 64, 128, 256, 512, 1024]
        pads = [3, 2, 2, 2, 2]
        layers = []
        for i in range(5):
            layers += [nn.Conv2d(chans[i], chans[i + 1], 5, 2, pads[i]), nn.ReLU(inplace=True)]
        self.convs = nn.Sequential(*layers)
        oh, ow = table_sizes(h, w)
        self.fc = nn.Linear(1024 * oh * ow, 1024)

    def forward(self, x):
        return self.fc(torch.flatten(self.convs(x), 1))


class RecurrentStep(nn.Module):
    def __init__(self, bidirectional=False):
        super().__init__()
        self.lstm = nn.LSTM(2048, 1000, num_layers=3, bidirectional=bidirectional)
        d = 2 if bidirectional else 1
        self.fc2 = nn.Linear(1000 * d, 1024)
        self.regression = nn.Linear(1024, 1024)

    def forward(self, features, h, c):
        y, (h2, c2) = self.lstm(features.unsqueeze(0), (h, c))
        return self.regression(torch.relu(self.fc2(y[0])))[:, :12], h2, c2


def expected_parameters(bidirectional=False):
    """Parameters implied by Table I (PyTorch's LSTM has two bias vectors per gate set)."""
    def convs(cin):
        chans = [cin, 64, 128, 256, 512, 1024]
        return sum(chans[i] * chans[i + 1] * 25 + chans[i + 1] for i in range(5))

    def fc(i, o):
        return i * o + o

    rh, rw = table_sizes(281, 405)
    dh, dw = table_sizes(141, 203)
    d = 2 if bidirectional else 1
    lstm = 0
    for layer in range(3):
        inp = 2048 if layer == 0 else 1000 * d
        lstm += d * (4 * 1000 * (inp + 1000) + 2 * 4 * 1000)
    return (convs(3) + fc(1024 * rh * rw, 1024) + convs(1) + fc(1024 * dh * dw, 1024)
            + lstm + fc(1000 * d, 1024) + fc(1024, 1024))


def flops(h, w, cin):
    """Multiply-adds x 2 of one backbone at Table I's sizes."""
    chans = [cin, 64, 128, 256, 512, 1024]
    pads = [3, 2, 2, 2, 2]
    total = 0
    for i in range(5):
        h, w = conv_out(h, p=pads[i]), conv_out(w, p=pads[i])
        total += 2 * chans[i] * chans[i + 1] * 25 * h * w
    return total + 2 * 1024 * h * w * 1024


def recurrent_flops(d=1):
    lstm = sum(2 * d * 4 * 1000 * ((2048 if layer == 0 else 1000 * d) + 1000) for layer in range(3))
    return lstm + 2 * 1000 * d * 1024 + 2 * 1024 * 1024


def write_manifest(out, files, n, d):
    """A manifest nav-node reads (DESIGN section 8) and a config that points at it."""
    def tensors(kind, specs):
        return "".join(f'[[files.{kind[0]}.{kind[1]}]]\nname = "{nm}"\nshape = {list(sh)}\ndtype = "float32"\n'
                       for nm, sh in specs)

    lines = ['# CaDNET at Table I size with random weights (models/cadnet_paper.py): latency budgeting only',
             'name = "cadnet-table1-random"', 'head = "rotmat12"', f"parameters = {n}", "",
             "[normalisation.rgb]", "image = [281, 405]", "downsample = 1", "scale = 0.00392156862745098",
             "mean = [0.5, 0.5, 0.5]", "std = [0.25, 0.25, 0.25]", "",
             "[normalisation.depth]", "image = [141, 203]", "downsample = 1", "scale = 0.3846153846153846",
             "invalid_value = 0.0", ""]
    for key, (ins, outs, fl, params) in files.items():
        with open(os.path.join(out, f"{key}.onnx"), "rb") as f:
            sha = hashlib.sha256(f.read()).hexdigest()
        lines += [f"[files.{key}]", f'file = "{key}.onnx"', f'sha256 = "{sha}"', f"parameters = {params}",
                  f"flops = {fl}", tensors((key, "inputs"), ins) + tensors((key, "outputs"), outs)]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    # the camera the flight model was trained for, whose frames these inputs are sized for (the
    # node checks the config's camera against the manifest's)
    with open(os.path.join(root, "models", "flight", "manifest.toml"), "rb") as f:
        camera = tomllib.load(f)["camera"]
    lines += ["[camera]"] + [f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}" for k, v in camera.items()]
    with open(os.path.join(out, "manifest.toml"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(root, "deploy", "config", "nav-node.toml")) as f:
        cfg = f.read()
    cfg = cfg.replace('"../../models/flight/manifest.toml"', '"manifest.toml"')
    # a frame takes about half a second here: a deadline that does not flood the log
    cfg = cfg.replace("deadline_ms = 20.0", "deadline_ms = 2000.0")
    # random weights: no target to register against, so neither the target's hash nor the
    # refinement (the node refuses a config whose target is not the manifest's)
    cfg = re.sub(r"(?m)^target_sha256 = .*\n", "", cfg)
    cfg, n = re.subn(r"(?m)(^\[refine\]\n(?:#.*\n)*)enabled = true", r"\1enabled = false", cfg)
    assert n == 1, "deploy/config/nav-node.toml: no `enabled = true` under [refine]"
    with open(os.path.join(out, "nav-node.toml"), "w") as f:
        f.write("# generated by models/cadnet_paper.py: nav-node on CaDNET at Table I size\n" + cfg)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="models/paper")
    p.add_argument("--bidirectional", action="store_true")
    p.add_argument("--no-export", action="store_true", help="only count parameters")
    a = p.parse_args()
    torch.manual_seed(0)
    rgb, depth, rec = Backbone(3, 281, 405), Backbone(1, 141, 203), RecurrentStep(a.bidirectional)
    n = sum(q.numel() for m in (rgb, depth, rec) for q in m.parameters())
    want = expected_parameters(a.bidirectional)
    rh, rw = table_sizes(281, 405)
    dh, dw = table_sizes(141, 203)
    print(f"CaDNET Table I{' (bidirectional)' if a.bidirectional else ''}: {n:,} parameters "
          f"(RGB conv5 output 1024x{rh}x{rw}, depth 1024x{dh}x{dw})")
    if n != want:
        raise SystemExit(f"parameter count {n} differs from the {want} implied by Table I")
    print(f"matches the {want:,} implied by Table I")
    if a.no_export:
        return
    os.makedirs(a.out, exist_ok=True)
    d = 2 if a.bidirectional else 1
    h0 = torch.zeros(3 * d, 1, 1000)
    for name, m, args, ins, outs in [
        ("rgb", rgb, (torch.zeros(1, 3, 281, 405),), ["rgb"], ["rgb_features"]),
        ("depth", depth, (torch.zeros(1, 1, 141, 203),), ["depth"], ["depth_features"]),
        ("recurrent", rec, (torch.zeros(1, 2048), h0, h0), ["features", "h", "c"], ["pose12", "h_out", "c_out"]),
    ]:
        path = os.path.join(a.out, f"{name}.onnx")
        torch.onnx.export(m.eval(), args, path, input_names=ins, output_names=outs, opset_version=17, dynamo=False)
        print(f"wrote {path} ({os.path.getsize(path) / 1e6:.0f} MB)")
    count = lambda m: sum(q.numel() for q in m.parameters())
    write_manifest(a.out, {
        "rgb": ([("rgb", (1, 3, 281, 405))], [("rgb_features", (1, 1024))], flops(281, 405, 3), count(rgb)),
        "depth": ([("depth", (1, 1, 141, 203))], [("depth_features", (1, 1024))], flops(141, 203, 1), count(depth)),
        "recurrent": ([("features", (1, 2048)), ("h", (3 * d, 1, 1000)), ("c", (3 * d, 1, 1000))],
                      [("pose12", (1, 12)), ("h_out", (3 * d, 1, 1000)), ("c_out", (3 * d, 1, 1000))],
                      recurrent_flops(d), count(rec)),
    }, n, d)
    print(f"wrote {os.path.join(a.out, 'manifest.toml')} and nav-node.toml: "
          f"target/release/nav-node bench --config {os.path.join(a.out, 'nav-node.toml')} --frames 20")


if __name__ == "__main__":
    main()
