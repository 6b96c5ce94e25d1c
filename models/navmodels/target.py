"""The target model file (target.ply, DESIGN section 6): the mesh the node's refinement
registers against, written by `sim-feeder target-model` and listed in the manifest's [target].

Standard library only: check_flight.py runs it without torch, export.py with it.

  python -m navmodels.target flight/target.ply     # prints the manifest's [target] table

The format, exactly (binary, little endian; sim-feeder/src/target_model.rs writes it, the node's
reader expects it): the header below, then the vertices (six float32: x y z nx ny nz, metres,
target frame R) and the faces (a uint8 3, then three uint32 vertex indices).
"""

import hashlib
import json
import os
import re
import struct
import sys

COMMENT = re.compile(r"comment nav target model (.*); metres; target frame R \(DESIGN 4\); scale (\S+)")
HEADER = [
    "ply",
    "format binary_little_endian 1.0",
    COMMENT,
    re.compile(r"element vertex (0|[1-9][0-9]*)"),
    "property float x",
    "property float y",
    "property float z",
    "property float nx",
    "property float ny",
    "property float nz",
    re.compile(r"element face (0|[1-9][0-9]*)"),
    "property list uchar uint vertex_indices",
    "end_header",
]
END = b"end_header\n"
VERTEX = struct.Struct("<6f")
FACE = struct.Struct("<B3I")


def read(path):
    """Reads and checks a target model file; returns mesh, scale, vertices, faces, sha256 and
    bytes. Raises ValueError naming the file, the line and the value."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(END)
    if end < 0:
        raise ValueError(f"target model {path}: no `end_header` line")
    try:
        lines = data[: end + len(END)].decode("ascii").split("\n")[:-1]
    except UnicodeDecodeError as e:
        raise ValueError(f"target model {path}: header is not ASCII ({e})") from None
    if len(lines) != len(HEADER):
        raise ValueError(f"target model {path}: header has {len(lines)} lines, the format {len(HEADER)}")
    groups = []
    for k, (line, want) in enumerate(zip(lines, HEADER), 1):
        if isinstance(want, str):
            if line != want:
                raise ValueError(f"target model {path}: header line {k} is `{line}`, expected `{want}`")
        else:
            m = want.fullmatch(line)
            if not m:
                raise ValueError(f"target model {path}: header line {k} is `{line}`, expected `{want.pattern}`")
            groups += m.groups()
    mesh, scale, vertices, faces = groups[0], float(groups[1]), int(groups[2]), int(groups[3])
    body = end + len(END)
    size = body + vertices * VERTEX.size + faces * FACE.size
    if len(data) != size:
        raise ValueError(
            f"target model {path}: {len(data)} bytes, the header's {vertices} vertices and {faces} faces make {size}"
        )
    for k, (x, y, z, nx, ny, nz) in enumerate(VERTEX.iter_unpack(data[body : body + vertices * VERTEX.size])):
        if not (abs(nx * nx + ny * ny + nz * nz - 1.0) <= 1e-5 and all(abs(c) < 1e30 for c in (x, y, z))):
            raise ValueError(f"target model {path}: vertex {k} ({x}, {y}, {z}; n {nx}, {ny}, {nz}) is not a point with a unit normal")
    for k, (n, a, b, c) in enumerate(FACE.iter_unpack(data[body + vertices * VERTEX.size :])):
        if n != 3 or max(a, b, c) >= vertices:
            raise ValueError(f"target model {path}: face {k} is {n} indices {a} {b} {c} (3 below {vertices} expected)")
    return dict(
        mesh=mesh, scale=scale, vertices=vertices, faces=faces, sha256=hashlib.sha256(data).hexdigest(), bytes=len(data)
    )


def manifest_entry(path):
    """The manifest's [target] for the file at `path` (named by its base name)."""
    r = read(path)
    return dict(file=os.path.basename(path), sha256=r["sha256"], mesh=r["mesh"], scale=r["scale"],
                vertices=r["vertices"], faces=r["faces"])


def manifest_lines(entry):
    """The [target] table, in the manifest's order and formatting."""
    return [
        "[target]",
        "file = " + json.dumps(entry["file"]),
        "sha256 = " + json.dumps(entry["sha256"]),
        "mesh = " + json.dumps(entry["mesh"]),
        "scale = " + repr(float(entry["scale"])),
        "vertices = " + str(int(entry["vertices"])),
        "faces = " + str(int(entry["faces"])),
    ]


if __name__ == "__main__":
    print("\n".join(manifest_lines(manifest_entry(sys.argv[1]))))
