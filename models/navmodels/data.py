"""sim-feeder datasets (`sim-feeder dataset`) as arrays, cached next to the data.

The cache holds, for every frame (singles first, then the sequences in order):
- rgb_pooled  uint16 [N,3,140,202]: sums of 2x2 blocks of the u8 image (exact; the RGB backbone
  starts with the same 2x2 average pool, so training on the cache equals running the graph);
- depth       float16 [N,1,141,203]: metres, 0 = no depth;
- pose12      float32 [N,12]: DESIGN's head layout;
- meta.json   the sequences as (start, length, scenario, background).
"""

import csv
import json
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from PIL import Image

HEAD12 = ["r11", "r21", "r31", "r12", "r22", "r32", "r13", "r23", "r33", "x", "y", "z"]


def _rows(group_dir):
    with open(os.path.join(group_dir, "labels.csv")) as f:
        return list(csv.DictReader(f))


def _load_one(args):
    group_dir, row = args
    img = np.asarray(Image.open(os.path.join(group_dir, row["rgb"])).convert("RGB"), dtype=np.uint16)
    h, w = (img.shape[0] // 2) * 2, (img.shape[1] // 2) * 2
    img = img[:h, :w]
    pooled = img[0::2, 0::2] + img[1::2, 0::2] + img[0::2, 1::2] + img[1::2, 1::2]
    depth = np.load(os.path.join(group_dir, row["depth"])).astype(np.float16)
    pose = np.array([float(row[k]) for k in HEAD12], dtype=np.float32)
    return pooled.transpose(2, 0, 1).copy(), depth[None], pose


def build_cache(root, workers=2):
    """Reads a dataset folder into arrays under root/cache (once)."""
    cache = os.path.join(root, "cache")
    if os.path.exists(os.path.join(cache, "meta.json")):
        return cache
    if not os.path.exists(os.path.join(root, "manifest.json")):
        raise SystemExit(f"dataset {root}: no manifest.json (incomplete or not a sim-feeder dataset)")
    jobs, groups = [], []
    singles = os.path.join(root, "singles")
    if os.path.exists(os.path.join(singles, "labels.csv")):
        rows = _rows(singles)
        groups.append(("singles", 0, len(rows), "single", rows[0]["background"] if rows else ""))
        jobs += [(singles, r) for r in rows]
    seq_root = os.path.join(root, "sequences")
    for name in sorted(os.listdir(seq_root)) if os.path.isdir(seq_root) else []:
        d = os.path.join(seq_root, name)
        rows = _rows(d)
        groups.append((name, len(jobs), len(rows), rows[0]["scenario"], rows[0]["background"]))
        jobs += [(d, r) for r in rows]
    n = len(jobs)
    os.makedirs(cache, exist_ok=True)
    rgb = np.lib.format.open_memmap(os.path.join(cache, "rgb_pooled.npy"), "w+", np.uint16, (n, 3, 140, 202))
    depth = np.lib.format.open_memmap(os.path.join(cache, "depth.npy"), "w+", np.float16, (n, 1, 141, 203))
    pose = np.zeros((n, 12), np.float32)
    with ProcessPoolExecutor(workers) as ex:
        for i, (r, d, p) in enumerate(ex.map(_load_one, jobs, chunksize=64)):
            rgb[i], depth[i], pose[i] = r, d, p
            if i % 2000 == 0:
                print(f"cache {root}: {i}/{n}", flush=True)
    rgb.flush()
    depth.flush()
    np.save(os.path.join(cache, "pose12.npy"), pose)
    meta = {
        "frames": n,
        "groups": [
            {"name": g, "start": s, "length": l, "scenario": sc, "background": bg} for g, s, l, sc, bg in groups
        ],
    }
    with open(os.path.join(cache, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
    return cache


class Dataset:
    """A cached dataset, memory-mapped."""

    def __init__(self, root):
        cache = build_cache(root)
        self.root = root
        self.rgb = np.load(os.path.join(cache, "rgb_pooled.npy"), mmap_mode="r")
        self.depth = np.load(os.path.join(cache, "depth.npy"), mmap_mode="r")
        self.pose = np.load(os.path.join(cache, "pose12.npy"))
        with open(os.path.join(cache, "meta.json")) as f:
            self.meta = json.load(f)
        self.sequences = [g for g in self.meta["groups"] if g["name"] != "singles"]
        with open(os.path.join(root, "manifest.json")) as f:
            self.camera = json.load(f)["camera"]  # the intrinsics the frames were rendered with

    def __len__(self):
        return len(self.pose)
