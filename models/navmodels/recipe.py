"""One recipe from a dataset config to a model folder, for any target and camera: datasets
(sim-feeder), one training schedule fixed in advance per profile, export, evaluation on two
held-out sets, and a nav-node.toml for the model. models/train.sh runs it:

  models/train.sh --dataset-config models/targets/cubesat6u/dataset.toml --out models/cubesat6u --profile quick

Stages (each skipped when its output exists, so a re-run continues where one stopped):
1. four datasets, each `sim-feeder dataset` with the config's mesh, camera and envelope:
   train (seeds.train), held-out (seeds.eval: the training-time check and [evaluation]), the
   LSTM's own sequences (seeds.lstm) and an untouched set (seeds.untouched: looked at once, at
   the end, for [evaluation.untouched]);
2. training, one schedule per profile, nothing chosen on any evaluation set (no warm restarts,
   no best epoch: the last weights of each stage are the model):
   full:  frame rgb 24 epochs, then fused 60 epochs (one cosine schedule from 1e-3, the RGB
          backbone from the rgb stage, beta 20, turned cameras roll +-20 / pan-tilt +-1.5 deg:
          the settings of the flight model's last warm restarts, models/train_all.sh);
   quick: frame fused only, fewer epochs on a smaller dataset (sized to finish within an hour on
          two cores, datasets included);
   then the LSTM on the seed-`lstm` sequences as the flight LSTM (feature noise 0.02, one turned
   copy, roll 20 / tilt 1.5, 25 epochs). The translation normalisation follows the envelope
   (translation_norm below) instead of net.py's mock-up numbers;
3. export (navmodels.export) with the target mesh from `sim-feeder target-model`;
4. evaluation (navmodels.evaluate) on the held-out and the untouched sets; the manifest gets
   [camera], [envelope], [target] mesh_sha256, the recipe's [provenance] and
   [evaluation.untouched];
5. nav-node.toml next to the manifest: deploy/config/nav-node-hil.toml with [model] and [camera]
   for this model; then check_flight.py on the folder.

The dataset config (TOML; paths relative to it; models/README.md):
  name = "cubesat6u"; mesh = "x.obj" (optional: sim-feeder's built-in mock-up); mesh_scale = 1.0;
  camera = "camera.toml" (optional); envelope = "envelope.toml" (optional);
  variation = "nominal:0.4,harsh-light:0.15,..." (optional: the training and LSTM datasets drawn
  through sim-feeder's variation profiles with these shares; the held-out and untouched sets stay
  nominal, so the accuracy figures are those of the renderer's own world);
  [seeds] train = 1, eval = 1001, untouched = 2001, lstm = 3
"""

import argparse
import json
import math
import os
import shlex
import subprocess
import sys
import time
import tomllib

MODELS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.dirname(MODELS)
HIL_CONFIG = os.path.join(ROOT, "deploy", "config", "nav-node-hil.toml")

# the network's input shapes (net.py): another image size is another architecture
RGB_SIZE, DEPTH_SIZE = (405, 281), (203, 141)

SEQUENCE_LENGTH = 40
# (singles, sequences) of each dataset, training epochs; fixed before any training was run
PROFILES = {
    # the flight model's datasets (train_all.sh): about 72 s an rgb epoch and 115 s a fused one on
    # two cores (measured on 2 000 frames), about 2.5-3.5 h in all
    "full": dict(
        train=(10000, 300), eval=(1000, 60), lstm=(0, 400), untouched=(0, 60),
        rgb_epochs=24, fused_epochs=60, lstm_epochs=25,
    ),
    # 8 000 training frames: about 43 s a fused epoch (195 frames/s with the turned cameras, and
    # 2 s for the 1 500-frame training-time check), 50 epochs 36 min, about 45 min in all
    "quick": dict(
        train=(4000, 100), eval=(300, 30), lstm=(0, 100), untouched=(0, 30),
        rgb_epochs=0, fused_epochs=50, lstm_epochs=25,
    ),
    # every stage once on a few frames (a test of the recipe, not a model)
    "smoke": dict(
        train=(64, 6), eval=(32, 4), lstm=(0, 8), untouched=(0, 4),
        rgb_epochs=1, fused_epochs=1, lstm_epochs=1,
    ),
}
# the schedule's fixed settings (train.py arguments): the flight model's last stages
RGB_LR = 2e-3
FUSED_LR_FROM_RGB = 1e-3  # after the rgb stage (as train_all.sh's first fused run)
FUSED_LR_SCRATCH = 2e-3  # fused without an rgb stage (train.py's default)
BETA = 20.0
ROLL_DEG, TILT_DEG = 20.0, 1.5
LSTM_ARGS = ["--feature-noise", "0.02", "--turn-copies", "1", "--roll-deg", "20", "--tilt-deg", "1.5"]
SELECTION_SET = "none: one fixed schedule per profile"
# the RGB backbone's layer choices (net.py RGBBackbone.ARCHS; not imported: net.py needs torch)
ARCHS = ("v1", "p4")


def sha256_file(path):
    from .export import sha256

    return sha256(path)


def shown(path):
    """A path as the commands and provenance show it: relative to models/ inside the repository
    (where the stages run), absolute elsewhere."""
    p = os.path.abspath(path)
    if p == ROOT or p.startswith(ROOT + os.sep):
        return os.path.relpath(p, MODELS)
    return p


def repo_relative(path):
    p = os.path.abspath(path)
    return os.path.relpath(p, ROOT) if p.startswith(ROOT + os.sep) else p


def say(msg):
    print(f"[recipe] {msg}", flush=True)


def run(cmd, log=None, append=False):
    """Runs a stage in models/ (its output to the terminal and to `log`); fails the recipe on error."""
    cmd = [str(c) for c in cmd]
    say("$ " + " ".join(shlex.quote(c) for c in cmd))
    t0 = time.time()
    with open(log, "a" if append else "w") if log else open(os.devnull, "w") as lf:
        p = subprocess.Popen(cmd, cwd=MODELS, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        for line in p.stdout:
            sys.stdout.write(line)
            lf.write(line)
        rc = p.wait()
    if rc != 0:
        raise SystemExit(f"[recipe] failed ({rc}): {' '.join(cmd)}" + (f"; log {log}" if log else ""))
    return time.time() - t0


# -- the dataset config --------------------------------------------------------------------


def load_config(path):
    with open(path, "rb") as f:
        cfg = tomllib.load(f)
    base = os.path.dirname(os.path.abspath(path))
    known = {"name", "mesh", "mesh_scale", "camera", "envelope", "seeds", "variation"}
    unknown = set(cfg) - known
    if unknown:
        raise SystemExit(f"{path}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    seeds = cfg.get("seeds", {})
    for key in ("train", "eval", "untouched", "lstm"):
        if not isinstance(seeds.get(key), int):
            raise SystemExit(f"{path}: [seeds] {key} must be an integer (train, eval, untouched, lstm)")
    if len({seeds[k] for k in ("train", "eval", "untouched", "lstm")}) != 4:
        raise SystemExit(f"{path}: [seeds] must be four different seeds, {seeds}")
    out = {"path": os.path.abspath(path), "name": cfg.get("name"), "seeds": seeds,
           "mesh_scale": float(cfg.get("mesh_scale", 1.0)), "variation": cfg.get("variation")}
    if out["variation"] is not None:
        if not isinstance(out["variation"], str):
            raise SystemExit(f"{path}: variation = {out['variation']!r} must be a string (NAME:FRACTION,...)")
        mix_of(out["variation"], path)
    if "mesh_scale" in cfg and "mesh" not in cfg:
        raise SystemExit(f"{path}: mesh_scale without mesh")
    for key in ("mesh", "camera", "envelope"):
        if key in cfg:
            p = os.path.join(base, cfg[key])
            if not os.path.isfile(p):
                raise SystemExit(f"{path}: {key} = {cfg[key]!r}: {p} not found")
            out[key] = p
        else:
            out[key] = None
    return out


# -- datasets ------------------------------------------------------------------------------

# the datasets drawn through the config's variation mix (the others stay nominal)
VARIED_ROLES = ("train", "lstm")


def mix_of(spec, where):
    """[(profile, fraction)] of a `sim-feeder dataset --variation` mix (sim-feeder checks the
    profiles themselves)."""
    items = [x.strip() for x in spec.split(",")]
    out = []
    for x in items:
        name, sep, frac = x.rpartition(":")
        if not sep:
            if len(items) != 1:
                raise SystemExit(f"{where}: variation {spec!r}: {x!r} needs a fraction (NAME:FRACTION)")
            name, frac = x, "1"
        try:
            out.append((name, float(frac)))
        except ValueError:
            raise SystemExit(f"{where}: variation {spec!r}: fraction {frac!r} is not a number") from None
    return out


def wanted_mix(cfg, role):
    return mix_of(cfg["variation"], cfg["path"]) if cfg["variation"] and role in VARIED_ROLES else [("nominal", 1.0)]


def feeder_flags(feeder):
    """The options of `sim-feeder dataset` (a binary from before --mesh/--camera/--envelope lacks them)."""
    r = subprocess.run([feeder, "dataset", "--help"], cwd=MODELS, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{feeder} dataset --help failed: {r.stderr.strip()}")
    return r.stdout


def scene_args(cfg):
    args = []
    if cfg["mesh"]:
        args += ["--mesh", shown(cfg["mesh"]), "--mesh-scale", repr(cfg["mesh_scale"])]
    if cfg["camera"]:
        args += ["--camera", shown(cfg["camera"])]
    if cfg["envelope"]:
        args += ["--envelope", shown(cfg["envelope"])]
    return args


def target_of(manifest):
    """The dataset manifest's target as {name, mesh_sha256 (None: built-in), scale}: an object
    (name, mesh {path, sha256} or mesh_sha256, scale) or, from older sim-feeders, a name."""
    t = manifest.get("target")
    if isinstance(t, str):
        return {"name": t, "mesh_sha256": None, "scale": 1.0}
    t = dict(t or {})
    mesh = t.get("mesh")
    sha = t.get("mesh_sha256", mesh.get("sha256") if isinstance(mesh, dict) else None)
    return {"name": t.get("name"), "mesh_sha256": sha, "scale": float(t.get("scale", 1.0))}


def check_dataset(d, cfg, singles, sequences, seed, role):
    """None if `d` holds the dataset asked for, else why not."""
    with open(os.path.join(d, "manifest.json")) as f:
        m = json.load(f)
    spec = m.get("spec", {})
    want = {"singles": singles, "sequences": sequences, "sequence_length": SEQUENCE_LENGTH, "seed": seed}
    diff = {k: (spec.get(k), v) for k, v in want.items() if spec.get(k) != v}
    if diff:
        return f"spec differs (found, wanted): {diff}"
    # a dataset from before the profiles is nominal
    found = [(v["profile"], v["fraction"]) for v in spec.get("variation", [{"profile": "nominal", "fraction": 1.0}])]
    if found != wanted_mix(cfg, role):
        return f"variation {found}, wanted {wanted_mix(cfg, role)}"
    t = target_of(m)
    mesh_sha = sha256_file(cfg["mesh"]) if cfg["mesh"] else None
    if cfg["mesh"] and t["mesh_sha256"] is not None and t["mesh_sha256"] != mesh_sha:
        return f"rendered from another mesh (sha256 {t['mesh_sha256']}, {cfg['mesh']} is {mesh_sha})"
    if not cfg["mesh"] and t["mesh_sha256"] is not None:
        return "rendered from a mesh file, the config has the built-in mock-up"
    if cfg["mesh"] and t["mesh_sha256"] is None and isinstance(m.get("target"), str):
        return "rendered by a sim-feeder without --mesh (target is a name only)"
    env = m.get("envelope", {})
    if cfg["envelope"]:
        if env.get("sha256") != sha256_file(cfg["envelope"]):
            return f"envelope sha256 {env.get('sha256')} is not that of {cfg['envelope']}"
    elif env.get("sha256"):
        return "rendered with an envelope file, the config has the default envelope"
    cam_file = m.get("camera_file")
    if cfg["camera"]:
        if not cam_file or cam_file.get("sha256") != sha256_file(cfg["camera"]):
            return f"camera file {cam_file} is not {cfg['camera']}"
    elif cam_file:
        return "rendered with a camera file, the config has the default camera"
    return None


def dataset(feeder, cfg, d, singles, sequences, seed, help_text, times, role):
    if os.path.exists(os.path.join(d, "manifest.json")):
        why = check_dataset(d, cfg, singles, sequences, seed, role)
        if why:
            raise SystemExit(f"[recipe] {d} exists but is not the dataset asked for: {why}; remove it")
        say(f"dataset {shown(d)}: done")
        return
    extra = scene_args(cfg)
    for flag in ("--mesh", "--camera", "--envelope"):
        if flag in extra and flag not in help_text:
            raise SystemExit(f"[recipe] {feeder} dataset has no {flag} (rebuild sim-feeder: cargo build --release -p sim-feeder)")
    os.makedirs(os.path.dirname(d), exist_ok=True)
    if cfg["variation"] and role in VARIED_ROLES:
        if "--variation" not in help_text:
            raise SystemExit(f"[recipe] {feeder} dataset has no --variation (rebuild sim-feeder: cargo build --release -p sim-feeder)")
        extra += ["--variation", cfg["variation"]]
    cmd = [feeder, "--quiet", "dataset", "--out", shown(d), "--singles", singles, "--sequences", sequences,
           "--sequence-length", SEQUENCE_LENGTH, "--seed", seed, *extra]
    times[f"dataset {os.path.basename(d)}"] = run(cmd)
    why = check_dataset(d, cfg, singles, sequences, seed, role)
    if why:
        raise SystemExit(f"[recipe] {d}: {why}")


def camera_name(cfg):
    """The camera file's `name` (deploy/cameras/default.toml's for the built-in camera), if any."""
    path = cfg["camera"] or os.path.join(ROOT, "deploy", "cameras", "default.toml")
    if not os.path.isfile(path):
        return None
    with open(path, "rb") as f:
        return tomllib.load(f).get("name")


def camera_of(manifest):
    """The model manifest's [camera] from a dataset manifest's camera (RGB intrinsics)."""
    c = manifest["camera"]
    rgb, depth = c["rgb"], c["depth"]
    if (rgb["width"], rgb["height"]) != RGB_SIZE or (depth["width"], depth["height"]) != DEPTH_SIZE:
        raise SystemExit(
            f"[recipe] the camera is RGB {rgb['width']}x{rgb['height']}, depth {depth['width']}x{depth['height']}: "
            f"the network (net.py) takes {RGB_SIZE[0]}x{RGB_SIZE[1]} and {DEPTH_SIZE[0]}x{DEPTH_SIZE[1]}")
    out = {"rgb_width": rgb["width"], "rgb_height": rgb["height"], "depth_width": depth["width"],
           "depth_height": depth["height"], "fx_px": float(rgb["fx"]), "fy_px": float(rgb["fy"]),
           "cx_px": float(rgb["cx"]), "cy_px": float(rgb["cy"])}
    sigma = manifest.get("depth_sigma_per_m2", depth.get("sigma_per_m2", c.get("depth_sigma_per_m2")))
    if sigma is not None:
        out["depth_sigma_per_m2"] = float(sigma)
    return out


def envelope_of(manifest):
    """The model manifest's [envelope]: the dataset manifest's envelope, flat (a nested table's
    keys joined with _), without null values."""
    out = {}

    def put(prefix, v):
        if v is None:
            return
        if isinstance(v, dict):
            for k, x in v.items():
                put(f"{prefix}_{k}" if prefix else k, x)
        elif isinstance(v, list) and any(x is None or isinstance(x, (dict, list)) for x in v):
            return
        else:
            out[prefix] = v

    put("", manifest.get("envelope", {}))
    return out


def translation_norm(env):
    """Translation normalisation (t = raw * std + mean) from the envelope: the mean and standard
    deviation of its single frames, z uniform over range_m and x, y uniform within the lateral
    limits times z (so std_x = lateral_x_over_z_max * sqrt(E[z^2] / 3)); rounded to 4 figures,
    and no std below 1 % of the mean range (an envelope without lateral freedom)."""
    z0, z1 = (float(v) for v in env["range_m"])
    zm = (z0 + z1) / 2
    ez2 = zm * zm + (z1 - z0) ** 2 / 12
    floor = 0.01 * zm

    def r4(v):
        return float(f"{max(v, floor):.4g}")

    std = [r4(env["lateral_x_over_z_max"] * math.sqrt(ez2 / 3)), r4(env["lateral_y_over_z_max"] * math.sqrt(ez2 / 3)),
           r4((z1 - z0) / math.sqrt(12))]
    return [0.0, 0.0, float(f"{zm:.4g}")], std


# -- training ------------------------------------------------------------------------------


def train_stage(py, runs, name, args, data, ev, threads, times, expect):
    """`python -m navmodels.train ARGS` into runs/NAME unless its train.json is there (and was
    made with the arguments in `expect`)."""
    out = os.path.join(runs, name)
    done = os.path.join(out, "train.json")
    if os.path.exists(done):
        with open(done) as f:
            found = json.load(f)["args"]
        diff = {k: (found.get(k), v) for k, v in expect.items() if found.get(k) != v}
        if diff:
            raise SystemExit(f"[recipe] {out} was trained otherwise (found, wanted): {diff}; remove it")
        say(f"train {name}: done")
        return out
    cmd = [py, "-m", "navmodels.train", *args, "--threads", threads, "--data", shown(data), "--eval", shown(ev),
           "--out", shown(out)]
    stopped = os.path.exists(os.path.join(out, "checkpoint.pt"))
    if stopped:
        say(f"train {name}: continuing a stopped run from its checkpoint.pt")
    # a continued run appends to the log of the one that stopped
    took = run(cmd, log=out + ".log", append=stopped)
    if stopped:
        # the epochs before the stop count too (the stage's own per-epoch times)
        with open(done) as f:
            took = sum(e["seconds"] for e in json.load(f)["log"])
    times[f"train {name}"] = took
    return out


# -- nav-node.toml -------------------------------------------------------------------------


def toml_scalar(v):
    from .export import toml_value

    return toml_value(v)


def nav_node_config(manifest_path, out_path):
    """deploy/config/nav-node-hil.toml for this model: in [model] the manifest (this folder's) and
    target_sha256, in [camera] the sizes and intrinsics of the manifest's [camera]; every other
    line as it is there (keys it lacks are added at the end of their section)."""
    with open(manifest_path, "rb") as f:
        man = tomllib.load(f)
    cam, tgt = man["camera"], man["target"]
    want = {
        "model": {"manifest": "manifest.toml", "target_sha256": tgt["sha256"]},
        "camera": {k: cam[k] for k in
                   ("rgb_width", "rgb_height", "depth_width", "depth_height", "fx_px", "fy_px", "cx_px", "cy_px")},
    }
    # the numbers that follow the model and its sensor, by one fixed rule from the held-out
    # evaluation ([evaluation], never the untouched set) and the camera, as the flight config's
    # were set from the flight model's: SO(3) gate at 2.6x / 2.5x the raw estimate's p99.9, the
    # refinement's prior at the network's RMS error per axis, correction and motion allowances no
    # tighter than the flight config's and wide enough for the network's error
    ev = man.get("evaluation", {})
    notes = {}
    if "orth_residual_p999" in ev and "det_deviation_p999" in ev:
        want["gate"] = {
            "tau_orth": round(max(0.25, 2.6 * ev["orth_residual_p999"]), 3),
            "tau_det": round(max(0.20, 2.5 * ev["det_deviation_p999"]), 3),
        }
        notes["gate"] = "this model's held-out p99.9 x 2.6 (orth) and x 2.5 (det), at least the flight config's"
    refine = {}
    if cam.get("depth_sigma_per_m2") is not None:
        refine["depth_sigma_per_m2"] = cam["depth_sigma_per_m2"]
    if "rmse_axis_m" in ev and "e_q_mean_deg" in ev:
        rms_t = [round(float(v), 4) for v in ev["rmse_axis_m"]]
        # per axis from the mean angle: a rotation error's axes share it, RMS ~ 1.25 x mean / sqrt 3
        rot = round(1.25 * ev["e_q_mean_deg"] / math.sqrt(3.0), 2)
        refine["prior_sigma_rot_deg"] = [rot, rot, rot]
        refine["prior_sigma_t_m"] = rms_t
        refine["max_correction_deg"] = round(max(12.0, 1.5 * ev.get("e_q_p95_deg", 0.0)), 1)
        refine["max_correction_m"] = round(max(0.12, 5.0 * max(rms_t)), 3)
        want.setdefault("gate", {})
        want["gate"]["motion_margin_deg"] = round(max(15.0, 2.0 * ev.get("e_q_p95_deg", 0.0)), 1)
        want["gate"]["motion_margin_m"] = round(max(0.15, 5.0 * max(rms_t)), 3)
        notes["gate"] = "from this model's held-out evaluation (navmodels.recipe, nav_node_config)"
    if refine:
        want["refine"] = refine
        notes["refine"] = "from this model's camera and held-out evaluation (navmodels.recipe, nav_node_config)"
    with open(HIL_CONFIG) as f:
        lines = f.read().splitlines()
    out, section, seen = [], None, {k: set() for k in want}
    pending = []  # blank lines held back, so that added keys go before a section's trailing blanks

    def close_section():
        if section in want:
            out.extend(f"{k} = {toml_scalar(v)}" for k, v in want[section].items() if k not in seen[section])

    for line in lines:
        s = line.strip()
        if s.startswith("[") and not s.startswith("[["):
            close_section()
            section = s[1:s.index("]")]
        elif section in want and "=" in s and not s.startswith("#"):
            key = s.split("=", 1)[0].strip()
            if key in want[section]:
                value_part = line.split("=", 1)[1]
                # a comment after the value (the values of these keys hold no '#'); a value this
                # model sets gets its own
                comment = "   #" + value_part.split("#", 1)[1] if "#" in value_part else ""
                if section in notes:
                    comment = f"   # {notes[section]}"
                line = f"{key} = {toml_scalar(want[section][key])}{comment}"
                seen[section].add(key)
        if s == "":
            pending.append(line)
            continue
        out.extend(pending)
        pending = []
        out.append(line)
    close_section()
    out.extend(pending)
    header = [
        f"# nav-node configuration for the model in this folder ({man['name']}), written by navmodels.recipe",
        "# (models/train.sh) from deploy/config/nav-node-hil.toml: [model] and [camera] are this model's, and",
        "# so are the SO(3) gate, the motion allowances, and the refinement's depth noise, prior and",
        "# correction limits (each from the camera or the held-out evaluation by a fixed rule: its comment);",
        "# everything else is as there (lockstep pacing, HIL), tuned for the built-in mock-up at 1.4-2.6 m.",
        "# Every number carries its unit in its name. `nav-node check --config FILE` explains what it resolved.",
    ]
    # the HIL file's own opening comment describes the HIL file: replaced
    while out and out[0].startswith("#"):
        out.pop(0)
    with open(out_path, "w") as f:
        f.write("\n".join(header + out).rstrip("\n") + "\n")
    # what the node reads must be what the manifest says, and the rest the HIL file's
    with open(out_path, "rb") as f:
        got = tomllib.load(f)
    with open(HIL_CONFIG, "rb") as f:
        hil = tomllib.load(f)
    for sec, keys in want.items():
        for k, v in keys.items():
            assert got[sec][k] == v, (sec, k)
        extra = {k: v for k, v in got[sec].items() if k not in keys}
        assert extra == {k: v for k, v in hil[sec].items() if k not in keys}, sec
    for sec in hil:
        if sec not in want:
            assert got[sec] == hil[sec], sec


# -- the recipe ----------------------------------------------------------------------------


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset-config", required=True, metavar="FILE", help="the target, camera, envelope and seeds (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="the model folder, e.g. models/cubesat6u")
    p.add_argument("--profile", default="quick", choices=sorted(PROFILES),
                   help="quick: under an hour on two cores; full: the flight model's data (several hours); "
                        "smoke: every stage on a few frames (a test of the recipe, not a model)")
    p.add_argument("--work", metavar="DIR",
                   help="datasets and runs (default models/data/NAME and models/runs/NAME, ignored by git)")
    p.add_argument("--feeder", default=os.path.join(ROOT, "target", "release", "sim-feeder"), help="sim-feeder binary")
    p.add_argument("--threads", type=int, default=2, help="torch threads (part of reproducing the weights)")
    p.add_argument("--singles", type=int, help="override: single frames of the training set")
    p.add_argument("--sequences", type=int, help="override: sequences of the training set")
    p.add_argument("--epochs", type=int, help="override: epochs of the fused frame stage")
    p.add_argument("--arch", default="v1", choices=ARCHS,
                   help="the RGB backbone's layers (net.py RGBBackbone.ARCHS; v1: the flight model's)")
    a = p.parse_args()
    t_start = time.time()
    cfg = load_config(a.dataset_config)
    name = cfg["name"] or os.path.basename(os.path.abspath(a.out))
    prof = dict(PROFILES[a.profile])
    plan = a.profile
    if a.singles is not None or a.sequences is not None:
        prof["train"] = (prof["train"][0] if a.singles is None else a.singles,
                         prof["train"][1] if a.sequences is None else a.sequences)
        plan += f"-train{prof['train'][0]}s{prof['train'][1]}q"
    if a.epochs is not None:
        prof["fused_epochs"] = a.epochs
        plan += f"-e{a.epochs}"
    if a.arch != "v1":
        plan += f"-{a.arch}"
    if not os.access(a.feeder, os.X_OK):
        raise SystemExit(f"[recipe] no sim-feeder at {a.feeder} (cargo build --release -p sim-feeder)")
    feeder = shown(a.feeder)  # the stages run in models/
    py = sys.executable
    data_root = os.path.join(a.work, "data") if a.work else os.path.join(MODELS, "data", name)
    runs = os.path.join(a.work, "runs", plan) if a.work else os.path.join(MODELS, "runs", name, plan)
    os.makedirs(runs, exist_ok=True)
    out = os.path.abspath(a.out)
    times = {}
    command = ["models/train.sh", "--dataset-config", repo_relative(a.dataset_config), "--out", repo_relative(out),
               "--profile", a.profile]
    for flag in ("singles", "sequences", "epochs"):
        if getattr(a, flag) is not None:
            command += [f"--{flag}", str(getattr(a, flag))]
    if a.threads != 2:
        command += ["--threads", str(a.threads)]
    if a.arch != "v1":
        command += ["--arch", a.arch]
    say(f"{name}: profile {plan}, datasets in {data_root}, runs in {runs}, model in {out}")

    # 1. datasets
    help_text = feeder_flags(feeder)
    seeds = cfg["seeds"]
    dirs = {}
    for role in ("train", "eval", "lstm", "untouched"):
        singles, sequences = prof[role]
        varied = "-varied" if cfg["variation"] and role in VARIED_ROLES else ""
        dirs[role] = os.path.join(data_root, f"{role}-seed{seeds[role]}-{singles}s{sequences}x{SEQUENCE_LENGTH}{varied}")
        dataset(feeder, cfg, dirs[role], singles, sequences, seeds[role], help_text, times, role)
    with open(os.path.join(dirs["train"], "manifest.json")) as f:
        train_manifest = json.load(f)
    camera = camera_of(train_manifest)
    envelope = envelope_of(train_manifest)
    cam_name = camera_name(cfg)
    for role in ("eval", "lstm", "untouched"):
        with open(os.path.join(dirs[role], "manifest.json")) as f:
            m = json.load(f)
        if camera_of(m) != camera or envelope_of(m) != envelope or target_of(m) != target_of(train_manifest):
            raise SystemExit(f"[recipe] {dirs[role]}: camera, envelope or target differ from {dirs['train']}")
    t_mean, t_std = translation_norm(train_manifest["envelope"])
    say(f"translation normalisation from the envelope: mean {t_mean} m, std {t_std} m")

    # 2. training: one schedule, fixed by the profile
    threads = str(a.threads)
    norm = ["--t-mean", *map(repr, t_mean), "--t-std", *map(repr, t_std)]
    turn = ["--roll-deg", repr(ROLL_DEG), "--tilt-deg", repr(TILT_DEG)]
    common = {"t_mean": t_mean, "t_std": t_std, "data": shown(dirs["train"]), "eval": shown(dirs["eval"]),
              "threads": a.threads, "arch": a.arch}
    schedule = []
    init = []
    if prof["rgb_epochs"]:
        rgb = train_stage(py, runs, "rgb", ["frame", "--modality", "rgb", "--arch", a.arch, "--epochs", prof["rgb_epochs"], "--lr", repr(RGB_LR), *norm],
                          dirs["train"], dirs["eval"], threads, times,
                          dict(common, modality="rgb", epochs=prof["rgb_epochs"], lr=RGB_LR))
        init = ["--init", shown(rgb)]
        schedule.append(f"rgb {prof['rgb_epochs']} epochs from {RGB_LR}")
    fused_lr = FUSED_LR_FROM_RGB if init else FUSED_LR_SCRATCH
    fused = train_stage(
        py, runs, "fused",
        ["frame", "--modality", "fused", "--arch", a.arch, "--epochs", prof["fused_epochs"], "--lr", repr(fused_lr),
         "--beta", repr(BETA),
         *turn, *norm, *init],
        dirs["train"], dirs["eval"], threads, times,
        dict(common, modality="fused", epochs=prof["fused_epochs"], lr=fused_lr, beta=BETA, roll_deg=ROLL_DEG,
             tilt_deg=TILT_DEG, init=init[1] if init else None))
    schedule.append(f"fused {prof['fused_epochs']} epochs, one cosine schedule from {fused_lr}, beta {BETA:g}, "
                    f"turned cameras roll +-{ROLL_DEG:g} / pan-tilt +-{TILT_DEG:g} deg"
                    + (", RGB backbone from the rgb stage" if init else ""))
    lstm = train_stage(
        py, runs, "lstm", ["lstm", "--frame", shown(fused), *LSTM_ARGS, "--epochs", prof["lstm_epochs"]],
        dirs["lstm"], dirs["eval"], threads, times,
        dict(frame=shown(fused), epochs=prof["lstm_epochs"], feature_noise=0.02, turn_copies=1, roll_deg=20.0,
             tilt_deg=1.5, data=shown(dirs["lstm"]), eval=shown(dirs["eval"]), threads=a.threads))
    schedule.append(f"lstm {prof['lstm_epochs']} epochs on the seed-{seeds['lstm']} sequences, feature noise 0.02, "
                    "one turned copy (roll +-20 / pan-tilt +-1.5 deg)")

    # 3. export with the target mesh
    ply = os.path.join(runs, "target.ply")
    tm = [feeder, "--quiet", "target-model", "--out", shown(ply), "--force"]
    if cfg["mesh"]:
        tm += ["--mesh", shown(cfg["mesh"]), "--mesh-scale", repr(cfg["mesh_scale"])]
    run(tm)
    target_extra = {}
    if cfg["mesh"]:
        target_extra["mesh_sha256"] = sha256_file(cfg["mesh"])
    def eval_cmd(role):
        with open(os.path.join(dirs[role], "manifest.json")) as f:
            return json.load(f)["command"]

    extra = {
        "name": name,
        "camera": ({"name": cam_name} if cam_name else {}) | camera,
        "envelope": envelope,
        "target": target_extra,
        "provenance": {
            "training_command": " ".join(shlex.quote(c) for c in command),
            "profile": plan,
            "dataset_config": repo_relative(cfg["path"]),
            "dataset_config_sha256": sha256_file(cfg["path"]),
            "selection_set": SELECTION_SET,
            "schedule": schedule,
            "translation_normalisation": "from the envelope (navmodels.recipe.translation_norm): "
                                         f"mean {t_mean} m, std {t_std} m",
            "evaluation_dataset_seed": seeds["eval"],
            "evaluation_dataset_command": " ".join(eval_cmd("eval")),
            "untouched_dataset_seed": seeds["untouched"],
            "untouched_dataset_command": " ".join(eval_cmd("untouched")),
            "torch_threads": a.threads,
        },
    }
    if a.arch != "v1":  # the flight model's layers are the default; folders made with them are unchanged
        extra["provenance"]["rgb_arch"] = a.arch
    extra_path = os.path.join(runs, "extra.json")
    with open(extra_path, "w") as f:
        json.dump(extra, f, indent=1)
    export_json = os.path.join(out, "export.json")
    redo = True
    if os.path.exists(export_json):
        with open(export_json) as f:
            ex = json.load(f)
        redo = not (ex.get("frame_run") == shown(fused) and ex.get("recurrent_run") == shown(lstm)
                    and ex.get("extra") == extra and ex.get("target", {}).get("sha256") == sha256_file(ply))
    if redo:
        times["export"] = run([py, "-m", "navmodels.export", "--frame", shown(fused), "--recurrent", shown(lstm),
                               "--eval", shown(dirs["eval"]), "--target-ply", shown(ply), "--out", shown(out),
                               "--extra", shown(extra_path)], log=os.path.join(runs, "export.log"))
    else:
        say(f"export {shown(out)}: done")

    # 4. evaluation on the held-out and the untouched sets
    ev_json = os.path.join(out, "evaluation.json")
    done = False
    if os.path.exists(ev_json) and os.path.getmtime(ev_json) >= os.path.getmtime(export_json):
        with open(ev_json) as f:
            done = "untouched" in json.load(f)
    if not done:
        times["evaluate"] = run([py, "-m", "navmodels.evaluate", "--flight", shown(out), "--eval", shown(dirs["eval"]),
                                 "--untouched", shown(dirs["untouched"]), "--ablation-cnn", shown(fused)],
                                log=os.path.join(runs, "evaluate.log"))
    else:
        say(f"evaluate {shown(out)}: done")

    # 5. nav-node.toml, and the folder's own check
    nav_node_config(os.path.join(out, "manifest.toml"), os.path.join(out, "nav-node.toml"))
    run([py, os.path.join(MODELS, "check_flight.py"), shown(out)])
    with open(ev_json) as f:
        res = json.load(f)
    log_path = os.path.join(runs, "recipe.json")
    if os.path.exists(log_path):  # a re-run: keep the times of the stages it skipped
        with open(log_path) as f:
            times = dict(json.load(f).get("times_s", {}), **times)
    with open(log_path, "w") as f:
        json.dump({"command": command, "times_s": times}, f, indent=1)
    for label, r in (("held-out", res["flight"]), ("untouched", res["untouched"]["flight"])):
        say(f"{label}: e_q {r['e_q_mean_deg']:.3f} deg, e_t {r['e_t_mean']:.4f}, SPEED {r['speed_score']:.4f}, "
            f"RMSE {r['rmse_m']:.4f} m over {r['frames']} frames")
    say(f"{shown(out)}: manifest.toml, nav-node.toml; stage times {json.dumps({k: round(v) for k, v in times.items()})}, "
        f"{time.time() - t_start:.0f} s in all")


if __name__ == "__main__":
    main()
