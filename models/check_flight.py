"""Fast check of the committed flight model, without torch (CI runs it):
the files load, match their sha256 in manifest.toml, have the shapes the manifest states, stay
within the size budget, and reproduce their golden vectors with onnxruntime; the target model
(target.ply, the manifest's [target]) matches its sha256, is in the format of navmodels/target.py
and has the vertices, faces, mesh name and scale the manifest states.

  python models/check_flight.py [models/flight]
"""

import hashlib
import os
import sys
import tomllib

import numpy as np
import onnxruntime as ort

from navmodels import target as target_model

MAX_PARAMETERS = 1_100_000
MAX_BYTES = 10_000_000


def fail(msg):
    print(f"check_flight: {msg}", file=sys.stderr)
    sys.exit(1)


def check_target(folder, manifest):
    spec = manifest.get("target")
    if spec is None:
        fail(f"{os.path.join(folder, 'manifest.toml')}: no [target] (export with --target-ply, see models/README.md)")
    path = os.path.join(folder, spec["file"])
    if not os.path.isfile(path):
        fail(f"{path}: not found (named by [target] in manifest.toml)")
    try:
        found = target_model.read(path)
    except ValueError as e:
        fail(str(e))
    if found["sha256"] != spec["sha256"]:
        fail(f"{path}: sha256 {found['sha256']} differs from the manifest's {spec['sha256']}")
    for key in ("vertices", "faces", "mesh", "scale"):
        if found[key] != spec.get(key):
            fail(f"{path}: {key} {found[key]!r} in the file, {spec.get(key)!r} in the manifest")
    print(f"{spec['file']}: sha256 ok, {found['vertices']} vertices, {found['faces']} faces")


def main():
    folder = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "flight")
    with open(os.path.join(folder, "manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    total_bytes = 0
    if manifest["parameters"] > MAX_PARAMETERS:
        fail(f"{manifest['parameters']} parameters exceed {MAX_PARAMETERS}")
    for key, spec in manifest["files"].items():
        path = os.path.join(folder, spec["file"])
        with open(path, "rb") as f:
            data = f.read()
        digest = hashlib.sha256(data).hexdigest()
        if digest != spec["sha256"]:
            fail(f"{path}: sha256 {digest} differs from the manifest's {spec['sha256']}")
        golden_path = os.path.join(folder, spec["golden"])
        total_bytes += len(data) + os.path.getsize(golden_path)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        s = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
        for io, actual in (("inputs", s.get_inputs()), ("outputs", s.get_outputs())):
            stated = [(t["name"], t["shape"]) for t in spec[io]]
            found = [(t.name, list(t.shape)) for t in actual]
            if stated != found:
                fail(f"{path}: {io} {found} differ from the manifest's {stated}")
        golden = np.load(golden_path)
        feeds = {t["name"]: golden[t["name"]] for t in spec["inputs"]}
        outs = s.run(None, feeds)
        for t, got in zip(spec["outputs"], outs):
            want = golden[t["name"]]
            err = float(np.max(np.abs(got - want)))
            if not np.allclose(got, want, rtol=1e-4, atol=1e-5):
                fail(f"{path}: output {t['name']} differs from its golden vector by {err:.3g}")
        print(f"{spec['file']}: sha256 ok, shapes ok, golden vectors reproduced")
    check_target(folder, manifest)
    if total_bytes > MAX_BYTES:
        fail(f"model files take {total_bytes} bytes, more than {MAX_BYTES}")
    print(f"flight model ok: {manifest['parameters']} parameters, {total_bytes / 1e6:.2f} MB with golden vectors")


if __name__ == "__main__":
    main()
