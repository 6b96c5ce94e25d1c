"""Export of the trained flight network to ONNX (opset 17, concrete shapes), with golden vectors
recorded by onnxruntime and a manifest (DESIGN section 8).

  ../target/release/sim-feeder target-model --out runs/target.ply --force
  python -m navmodels.export --frame runs/fused --recurrent runs/fused_lstm --target-ply runs/target.ply --out flight

Files: rgb.onnx, depth.onnx, recurrent.onnx, one <name>.npz of golden vectors per file (arrays
named after that model's inputs and outputs), target.ply (a copy of --target-ply, the target
mesh for the node's refinement; navmodels/target.py checks it), manifest.toml.

The manifest's [normalisation.translation] is the frame model's own (train.py --t-mean/--t-std,
kept in its weights; net.py's T_MEAN, T_STD when not given). `--extra FILE.json` (written by
navmodels.recipe) adds a model name, [camera], [envelope], keys of [target] and of [provenance].
"""

import argparse
import hashlib
import json
import os
import shutil

import numpy as np
import onnxruntime as ort
import torch
from PIL import Image
from torch import nn

from . import target
from .net import DEPTH_SCALE, DEPTH_SHAPE, RGB_MEAN, RGB_SHAPE, RGB_STD, T_MEAN, T_STD, Recurrent, parameter_count

# backbone inputs after the node's 2x2 reduction
RGB_INPUT = (3, RGB_SHAPE[1] // 2, RGB_SHAPE[2] // 2)
DEPTH_INPUT = (1, DEPTH_SHAPE[1] // 2, DEPTH_SHAPE[2] // 2)
from .train import load_frame_model

OPSET = 17


def count_flops(module, *inputs):
    """Multiply-adds x 2 of convolutions, linear layers and LSTMs for one call."""
    total = [0]

    def conv(m, i, o):
        total[0] += 2 * o.numel() * (m.in_channels // m.groups) * m.kernel_size[0] * m.kernel_size[1]

    def linear(m, i, o):
        total[0] += 2 * m.in_features * m.out_features * (o.numel() // m.out_features)

    def lstm(m, i, o):
        steps = i[0].shape[0] * i[0].shape[1]
        total[0] += 2 * steps * 4 * m.hidden_size * (m.input_size + m.hidden_size)

    hooks = []
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            hooks.append(m.register_forward_hook(conv))
        elif isinstance(m, nn.Linear):
            hooks.append(m.register_forward_hook(linear))
        elif isinstance(m, nn.LSTM):
            hooks.append(m.register_forward_hook(lstm))
    with torch.no_grad():
        module(*inputs)
    for h in hooks:
        h.remove()
    return total[0]


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def export_onnx(module, inputs, names_in, names_out, path):
    module.eval()
    torch.onnx.export(
        module,
        inputs,
        path,
        input_names=names_in,
        output_names=names_out,
        opset_version=OPSET,
        do_constant_folding=True,
        dynamo=False,
    )


def session(path):
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    return ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])


def load_frame(group_dir, row):
    """A dataset frame as the node feeds it to the backbones (manifest [normalisation]): the
    2x2 mean of the u8 RGB image, normalised; the 2x2 maximum of the depth map, scaled."""
    rgb = np.asarray(Image.open(os.path.join(group_dir, row["rgb"])).convert("RGB"), dtype=np.float64)
    h, w = rgb.shape[0] // 2 * 2, rgb.shape[1] // 2 * 2
    rgb = rgb[:h, :w].reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
    rgb = ((rgb / 255.0 - RGB_MEAN) / RGB_STD).transpose(2, 0, 1)[None].astype(np.float32)
    depth = np.load(os.path.join(group_dir, row["depth"])).astype(np.float32)
    dh, dw = depth.shape[0] // 2 * 2, depth.shape[1] // 2 * 2
    depth = depth[:dh, :dw].reshape(dh // 2, 2, dw // 2, 2).max(axis=(1, 3))[None, None] * np.float32(DEPTH_SCALE)
    return np.ascontiguousarray(rgb), np.ascontiguousarray(depth.astype(np.float32))


class RgbPooled(nn.Module):
    """The RGB backbone after its 2x2 mean, which the node does while it normalises."""

    def __init__(self, rgb):
        super().__init__()
        self.rgb = rgb

    def forward(self, x):
        return self.rgb.forward_pooled(x)


class DepthPooled(nn.Module):
    """The depth backbone after its 2x2 maximum, which the node does while it scales."""

    def __init__(self, depth):
        super().__init__()
        self.depth = depth

    def forward(self, x):
        return torch.relu(self.depth.fc(torch.flatten(self.depth.convs(x), 1)))


class FrameHeadOnly(nn.Module):
    """features -> pose12 (the ablation without LSTM)."""

    def __init__(self, head):
        super().__init__()
        self.head = head

    def forward(self, features):
        return self.head(features)


def float32_value(v):
    """A float32 graph constant as the shortest decimal that reads back to it (0.06, not
    0.05999999865889549)."""
    return float(str(np.float32(v)))


def translation_norm(frame):
    """The frame model's translation normalisation (its head's Denorm buffers), in metres."""
    d = frame.head.denorm
    return {"mean_m": [float32_value(v) for v in d.shift[9:]], "std_m": [float32_value(v) for v in d.scale[9:]]}


def export_set(frame_run, recurrent_run, out, golden_frames=None):
    """Writes rgb.onnx, [depth.onnx], recurrent.onnx (or frame_head.onnx without a recurrent run)
    into `out`; returns a description of every file."""
    os.makedirs(out, exist_ok=True)
    frame = load_frame_model(frame_run)
    files = {}
    rgb_mod = RgbPooled(frame.rgb)
    rgb_in = torch.zeros((1,) + RGB_INPUT)
    export_onnx(rgb_mod, (rgb_in,), ["rgb"], ["rgb_features"], os.path.join(out, "rgb.onnx"))
    files["rgb"] = dict(
        file="rgb.onnx",
        inputs=[dict(name="rgb", shape=[1, *RGB_INPUT], dtype="float32")],
        outputs=[dict(name="rgb_features", shape=[1, frame.rgb.features], dtype="float32")],
        flops=count_flops(rgb_mod, rgb_in),
        parameters=parameter_count(frame.rgb),
    )
    feats = frame.rgb.features
    if frame.depth is not None:
        depth_mod = DepthPooled(frame.depth)
        d_in = torch.zeros((1,) + DEPTH_INPUT)
        export_onnx(depth_mod, (d_in,), ["depth"], ["depth_features"], os.path.join(out, "depth.onnx"))
        files["depth"] = dict(
            file="depth.onnx",
            inputs=[dict(name="depth", shape=[1, *DEPTH_INPUT], dtype="float32")],
            outputs=[dict(name="depth_features", shape=[1, frame.depth.features], dtype="float32")],
            flops=count_flops(depth_mod, d_in),
            parameters=parameter_count(frame.depth),
        )
        feats += frame.depth.features
    f_in = torch.zeros(1, feats)
    if recurrent_run:
        with open(os.path.join(recurrent_run, "train.json")) as fh:
            hidden = json.load(fh)["args"]["hidden"]
        rec = Recurrent(feats, frame.head, hidden=hidden)
        rec.load_state_dict(torch.load(os.path.join(recurrent_run, "model.pt")))
        rec.eval()
        h0 = torch.zeros(1, 1, hidden)
        export_onnx(
            rec, (f_in, h0, h0), ["features", "h", "c"], ["pose12", "h_out", "c_out"], os.path.join(out, "recurrent.onnx")
        )
        files["recurrent"] = dict(
            file="recurrent.onnx",
            inputs=[
                dict(name="features", shape=[1, feats], dtype="float32"),
                dict(name="h", shape=[1, 1, hidden], dtype="float32"),
                dict(name="c", shape=[1, 1, hidden], dtype="float32"),
            ],
            outputs=[
                dict(name="pose12", shape=[1, 12], dtype="float32"),
                dict(name="h_out", shape=[1, 1, hidden], dtype="float32"),
                dict(name="c_out", shape=[1, 1, hidden], dtype="float32"),
            ],
            flops=count_flops(rec, f_in, h0, h0),
            parameters=parameter_count(rec),
        )
    else:
        export_onnx(FrameHeadOnly(frame.head), (f_in,), ["features"], ["pose12"], os.path.join(out, "frame_head.onnx"))
        files["frame_head"] = dict(file="frame_head.onnx", flops=count_flops(frame.head, f_in))
    if golden_frames:
        write_golden(out, files, golden_frames)
    for d in files.values():
        d["sha256"] = sha256(os.path.join(out, d["file"]))
    return files


def frame_translation_norm(frame_run):
    return translation_norm(load_frame_model(frame_run))


def write_golden(out, files, frames):
    """Runs real frames through the exported files with onnxruntime and stores the vectors.
    The recurrent vector is taken at the last frame, so its h and c are not zero."""
    s_rgb = session(os.path.join(out, "rgb.onnx"))
    s_depth = session(os.path.join(out, "depth.onnx"))
    s_rec = session(os.path.join(out, "recurrent.onnx"))
    hidden = files["recurrent"]["inputs"][1]["shape"][2]
    h = np.zeros((1, 1, hidden), np.float32)
    c = np.zeros((1, 1, hidden), np.float32)
    for rgb, depth in frames:
        (fr,) = s_rgb.run(None, {"rgb": rgb})
        (fd,) = s_depth.run(None, {"depth": depth})
        feats = np.concatenate([fr, fd], axis=1)
        pose, h2, c2 = s_rec.run(None, {"features": feats, "h": h, "c": c})
        last = dict(rgb=rgb, rgb_features=fr, depth=depth, depth_features=fd, features=feats, h=h, c=c,
                    pose12=pose, h_out=h2, c_out=c2)
        h, c = h2, c2
    np.savez_compressed(os.path.join(out, "rgb.npz"), rgb=last["rgb"], rgb_features=last["rgb_features"])
    np.savez_compressed(os.path.join(out, "depth.npz"), depth=last["depth"], depth_features=last["depth_features"])
    np.savez_compressed(
        os.path.join(out, "recurrent.npz"),
        features=last["features"], h=last["h"], c=last["c"],
        pose12=last["pose12"], h_out=last["h_out"], c_out=last["c_out"],
    )
    for name in ("rgb", "depth", "recurrent"):
        files[name]["golden"] = f"{name}.npz"


def golden_frames(eval_root, count=4):
    import csv

    d = os.path.join(eval_root, "sequences", sorted(os.listdir(os.path.join(eval_root, "sequences")))[0])
    with open(os.path.join(d, "labels.csv")) as f:
        rows = list(csv.DictReader(f))[:count]
    return [load_frame(d, r) for r in rows]


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(v)


def write_manifest(folder, export, results, provenance):
    files = export["files"]
    extra = export.get("extra", {})
    translation = export.get("translation", {"mean_m": list(T_MEAN), "std_m": list(T_STD)})
    lines = [
        "# nav-node flight model (DESIGN section 8). Generated by models/navmodels/evaluate.py.",
        "name = " + toml_value(extra.get("name", "flight")),
        'head = "rotmat12"',
        "head_layout = " + toml_value(["r11", "r21", "r31", "r12", "r22", "r32", "r13", "r23", "r33", "tX", "tY", "tZ"]),
        'head_units = "R column by column (target to camera), t in metres (DESIGN section 4)"',
        "parameters = " + toml_value(sum(f["parameters"] for f in files.values())),
        "feature_sizes = " + toml_value([files["rgb"]["outputs"][0]["shape"][1], files["depth"]["outputs"][0]["shape"][1]]),
        'features = "concatenation [rgb_features, depth_features] is the recurrent input"',
        "recurrent_hidden = " + toml_value(files["recurrent"]["inputs"][1]["shape"][2]),
        'recurrent_state = "h and c start at zero (ACQUIRING) and are owned by the node"',
        "",
        "[normalisation.rgb]",
        'layout = "NCHW float32, channels R, G, B from the u8 RGB plane"',
        "image = " + toml_value([RGB_SHAPE[1], RGB_SHAPE[2]]),
        "downsample = 2",
        "scale = " + toml_value(1.0 / 255.0),
        "mean = " + toml_value([RGB_MEAN] * 3),
        "std = " + toml_value([RGB_STD] * 3),
        'formula = "x = (m * scale - mean) / std, m = mean of each 2x2 block of the u8 image (last odd row and column dropped)"',
        "",
        "[normalisation.depth]",
        'layout = "NCHW float32, metres from the depth plane"',
        "image = " + toml_value([DEPTH_SHAPE[1], DEPTH_SHAPE[2]]),
        "downsample = 2",
        "scale = " + toml_value(DEPTH_SCALE),
        "invalid_value = 0.0",
        'formula = "x = m * scale, m = maximum of each 2x2 block of the depth map (last odd row and column dropped); a block without depth (0.0) stays 0.0"',
        "",
        "[normalisation.translation]",
        "mean_m = " + toml_value(list(translation["mean_m"])),
        "std_m = " + toml_value(list(translation["std_m"])),
        'note = "inside recurrent.onnx: pose12 is already in metres"',
    ]
    for table in ("camera", "envelope"):
        # what the model was trained for: the dataset's camera and envelope (navmodels.recipe)
        if extra.get(table):
            lines += ["", f"[{table}]"] + [f"{k} = {toml_value(v)}" for k, v in extra[table].items()]
    if export.get("target"):
        lines += [""] + target.manifest_lines(export["target"])
        lines += [f"{k} = {toml_value(v)}" for k, v in extra.get("target", {}).items()]
    for key in ("rgb", "depth", "recurrent"):
        f = files[key]
        lines += ["", f"[files.{key}]", "file = " + toml_value(f["file"]), "sha256 = " + toml_value(f["sha256"]),
                  "golden = " + toml_value(f.get("golden", "")), "parameters = " + toml_value(f["parameters"]),
                  "flops = " + toml_value(f["flops"])]
        for io in ("inputs", "outputs"):
            for t in f[io]:
                lines += [f"[[files.{key}.{io}]]", "name = " + toml_value(t["name"]), "shape = " + toml_value(t["shape"]),
                          "dtype = " + toml_value(t["dtype"])]
    lines += ["", "[provenance]"] + [f"{k} = {toml_value(v)}" for k, v in provenance.items()]
    lines += ["", "[evaluation]", 'method = "onnxruntime, frame by frame with the LSTM state carried, R projected to SO(3), frames after the first 5 of each sequence"']
    for k, v in results["flight"].items():
        lines.append(f"{k} = {toml_value(v)}")
    if results.get("untouched"):
        # a second held-out set on which nothing was ever chosen (navmodels.recipe)
        lines += ["", "[evaluation.untouched]"] + [f"{k} = {toml_value(v)}" for k, v in results["untouched"]["flight"].items()]
    for name, m in results["ablation"].items():
        lines += ["", f"[evaluation.ablation.{name}]"] + [
            f"{k} = {toml_value(v)}" for k, v in m.items() if k in ("rmse_m", "drift_rss_m", "e_q_mean_deg", "e_t_mean", "speed_score")
        ]
    with open(os.path.join(folder, "manifest.toml"), "w") as f:
        f.write("\n".join(lines) + "\n")


def turned(run):
    """A frame run's camera-turn augmentation (augment.py), if it had one."""
    if run.get("roll_deg", 0) > 0 or run.get("tilt_deg", 0) > 0:
        return f", turned cameras (roll +-{run['roll_deg']} deg, pan/tilt +-{run['tilt_deg']} deg, share {run['turn_prob']})"
    return ""


def lstm_turns(run):
    """The turns of an LSTM run's turned copies of its sequences, if it had any."""
    if run.get("turn_copies", 0) > 0:
        return {"lstm_turns": f"roll +-{run['roll_deg']} deg, pan/tilt +-{run['tilt_deg']} deg, held over each sequence"}
    return {}


def provenance(flight, export):
    runs = {}
    for key in ("frame_run", "recurrent_run"):
        with open(os.path.join(export[key], "train.json")) as f:
            run = json.load(f)
            runs[key] = dict(run["args"], epochs_run=len(run["log"]) if key == "frame_run" else run["args"]["epochs"])
    with open(os.path.join(runs["frame_run"]["data"], "manifest.json")) as f:
        data = json.load(f)
    lstm_data = {}
    if runs["recurrent_run"]["data"] != runs["frame_run"]["data"]:
        # the LSTM learnt on sequences the frame model never saw (its per-frame errors as on new data)
        with open(os.path.join(runs["recurrent_run"]["data"], "manifest.json")) as f:
            d = json.load(f)
        lstm_data = {"lstm_dataset_command": " ".join(d["command"]), "lstm_dataset_seed": d["spec"]["seed"]}
    # the frame model's history: warm restarts (--resume) back to the run that started it
    chain = [runs["frame_run"]]
    while chain[-1].get("resume"):
        with open(os.path.join(chain[-1]["resume"], "train.json")) as f:
            earlier = json.load(f)
        chain.append(dict(earlier["args"], epochs_run=len(earlier["log"])))
    chain.reverse()
    resumed = {}
    if len(chain) > 1:
        resumed = {
            "frame_runs": [
                f"{r['out']}: {r['modality']}, {r['epochs_run']} of {r['epochs']} epochs, lr {r['lr']}, beta {r['beta']}, "
                f"seed {r['seed']}" + (f", RGB backbone from {r['init']}" if r.get("init") else "") + turned(r)
                for r in chain
            ],
            "frame_epochs_total": sum(r["epochs_run"] for r in chain),
        }
    return {
        "dataset_command": " ".join(data["command"]),
        "dataset_seed": data["spec"]["seed"],
        "dataset_frames": data["frames_total"],
        "evaluation_dataset_seed": 1001,
        "training_command": "models/train_all.sh",
        "frame_epochs_schedule": runs["frame_run"]["epochs"],
        "frame_epochs_run": runs["frame_run"]["epochs_run"],
        "frame_seed": runs["frame_run"]["seed"],
        "frame_beta": runs["frame_run"]["beta"],
        "lstm_epochs": runs["recurrent_run"]["epochs"],
        "lstm_seed": runs["recurrent_run"]["seed"],
        "lstm_feature_noise": runs["recurrent_run"]["feature_noise"],
        "lstm_turned_copies": runs["recurrent_run"].get("turn_copies", 0),
        **lstm_turns(runs["recurrent_run"]),
        "opset": 17,
        **lstm_data,
        **resumed,
        # the recipe's own (navmodels.recipe: profile, dataset config, selection set, seeds), last
        **export.get("extra", {}).get("provenance", {}),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frame", required=True)
    p.add_argument("--recurrent", required=True)
    p.add_argument("--eval", default="data/eval")
    p.add_argument("--target-ply", metavar="PATH",
                   help="target model from `sim-feeder target-model`: copied into --out as target.ply, listed in [target]")
    p.add_argument("--out", required=True)
    p.add_argument("--extra", metavar="JSON",
                   help="name, [camera], [envelope], [target] and [provenance] additions (navmodels.recipe writes it)")
    a = p.parse_args()
    torch.set_num_threads(2)
    target_entry = None
    if a.target_ply:
        target.read(a.target_ply)  # refuse a bad file before the export starts
    files = export_set(a.frame, a.recurrent, a.out, golden_frames(a.eval))
    export = {"files": files, "frame_run": a.frame, "recurrent_run": a.recurrent}
    norm = frame_translation_norm(a.frame)
    if norm != {"mean_m": list(T_MEAN), "std_m": list(T_STD)}:
        export["translation"] = norm  # (absent: net.py's, so that the flight model's export.json stays as it was)
    if a.extra:
        with open(a.extra) as f:
            export["extra"] = json.load(f)
    if a.target_ply:
        dest = os.path.join(a.out, "target.ply")
        if not (os.path.exists(dest) and os.path.samefile(a.target_ply, dest)):
            shutil.copyfile(a.target_ply, dest)
        target_entry = target.manifest_entry(dest)
        export["target"] = target_entry
    else:
        print("no --target-ply: the manifest gets no [target] (the node's refinement needs one)")
    with open(os.path.join(a.out, "export.json"), "w") as f:
        json.dump(export, f, indent=1)
    # a manifest now (evaluation pending); navmodels.evaluate rewrites it with the results
    write_manifest(a.out, export, {"flight": {}, "ablation": {}}, provenance(a.out, export))
    total = sum(d["parameters"] for d in files.values())
    names = [d["file"] for d in files.values()] + (["target.ply"] if target_entry else [])
    print(f"exported {', '.join(names)} to {a.out}: {total} parameters")


if __name__ == "__main__":
    main()
