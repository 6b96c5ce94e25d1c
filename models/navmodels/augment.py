"""Camera-rotation augmentation: the same frame as a camera turned about its optical centre saw it.

A camera turned by Q about its optical centre sees every point at x' = Q x, so the pose label
becomes (Q R, Q t) exactly, and the image is an exact warp of the original by the homography
K Q K^-1 (pinhole camera, DESIGN section 4): no scene depth enters. The depth map (range along +Z)
warps the same way and each range is rescaled, z' = z * (Q K^-1 [u v 1]^T)_z. A roll about +Z
leaves every range as it is. What the turned camera would see beyond the original image's edges
is unknown and filled with black RGB and "no depth" (space behind an uncooperative target is
mostly black; the Earth backgrounds get black corners).

Rolls about the boresight change the target's attitude in the camera frame without moving it
off the boresight, which is what the orientation head lacks most: 22 000 rendered frames are
learnt to 0.9 degrees while the held-out frames score 5 degrees. Pan and tilt are kept small
(they move the target across the image, and the envelope keeps it near the centre).

Works on the training tensors: RGB as the 2x2-pooled image in [0, 1] before normalisation, depth
in metres at the depth map's size, with the intrinsics the dataset's manifest records (`Camera`).
"""

import math

import numpy as np
import torch
import torch.nn.functional as F

class Camera:
    """The intrinsics of a sim-feeder dataset (the "camera" of its manifest.json) as the warps use
    them: (fx, fy, cx, cy) of the 2x2-pooled RGB image and of the depth map."""

    def __init__(self, camera):
        rgb, depth = camera["rgb"], camera["depth"]
        # pooled pixel i averages RGB pixels 2i and 2i + 1, so it sits at RGB coordinate 2i + 1/2
        self.pooled = (rgb["fx"] / 2.0, rgb["fy"] / 2.0, (rgb["cx"] - 0.5) / 2.0, (rgb["cy"] - 0.5) / 2.0)
        self.depth = (depth["fx"], depth["fy"], depth["cx"], depth["cy"])


def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def sample_rotations(rng, n, roll_deg, tilt_deg, prob):
    """n camera rotations: with probability prob a roll uniform in +-roll_deg about +Z after a
    pan and tilt each uniform in +-tilt_deg; otherwise the identity."""
    out = np.tile(np.eye(3), (n, 1, 1))
    for i in range(n):
        if rng.uniform() < prob:
            g = math.radians(rng.uniform(-roll_deg, roll_deg))
            a = math.radians(rng.uniform(-tilt_deg, tilt_deg))
            b = math.radians(rng.uniform(-tilt_deg, tilt_deg))
            out[i] = rot("z", g) @ rot("x", a) @ rot("y", b)
    return out


_BASE = {}


def _base_rays(k, w, h):
    """K^-1 [u v 1]^T of every pixel, [P,3] float32 (cached per image plane)."""
    key = (k, w, h)
    if key not in _BASE:
        fx, fy, cx, cy = k
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
        _BASE[key] = torch.from_numpy(rays.astype(np.float32))
    return _BASE[key]


def _source_grid(q, k, w, h):
    """For each output pixel of the turned camera, where it comes from in the original image
    (normalised grid_sample coordinates, align_corners=True) and the range factor z' / z.
    q: [N,3,3]."""
    fx, fy, cx, cy = k
    n = q.shape[0]
    # source ray of output pixel u': x = Q^T K^-1 u' (as row vectors: x^T = (K^-1 u')^T Q)
    rays = torch.matmul(_base_rays(k, w, h).unsqueeze(0), torch.from_numpy(np.asarray(q, dtype=np.float32)))
    inv_z = 1.0 / rays[..., 2]
    su = fx * rays[..., 0] * inv_z + cx
    sv = fy * rays[..., 1] * inv_z + cy
    grid = torch.stack([su * (2.0 / (w - 1)) - 1.0, sv * (2.0 / (h - 1)) - 1.0], dim=-1)
    # the point seen along output ray r' (r'_z = 1) at source range z is z / x_z * r', so its
    # new range is z' = z / x_z
    return grid.reshape(n, h, w, 2), inv_z.reshape(n, 1, h, w)


def _turned(q):
    """Indices of the rotations that are not the identity (those frames stay untouched)."""
    return np.flatnonzero(np.abs(np.asarray(q) - np.eye(3)).max(axis=(1, 2)) > 0)


def warp_rgb(x, q, camera):
    """x [N,3,H,W] pooled RGB in [0,1] -> the turned cameras' images (bilinear, black outside)."""
    turned = _turned(q)
    if len(turned) == 0:
        return x
    h, w = x.shape[2:]
    grid, _ = _source_grid(np.asarray(q)[turned], camera.pooled, w, h)
    out = x.clone()
    i = torch.from_numpy(turned)
    out[i] = F.grid_sample(x[i], grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    return out


def warp_depth(d, q, camera):
    """d [N,1,H,W] range along +Z in metres, 0 = no depth -> the turned cameras' depth maps
    (nearest neighbour, so holes stay holes and no range is blended across an edge)."""
    turned = _turned(q)
    if len(turned) == 0:
        return d
    h, w = d.shape[2:]
    grid, factor = _source_grid(np.asarray(q)[turned], camera.depth, w, h)
    out = d.clone()
    i = torch.from_numpy(turned)
    out[i] = F.grid_sample(d[i], grid, mode="nearest", padding_mode="zeros", align_corners=True) * factor
    return out


def rotate_pose12(pose, q):
    """pose [N,12] (DESIGN head layout) -> (Q R, Q t)."""
    p = np.asarray(pose, dtype=np.float64)
    r = np.swapaxes(p[:, :9].reshape(-1, 3, 3), 1, 2)
    t = p[:, 9:]
    r2 = q @ r
    t2 = np.einsum("nij,nj->ni", q, t)
    cols = np.swapaxes(r2, 1, 2).reshape(-1, 9)
    return np.concatenate([cols, t2], axis=1).astype(np.float32)


def _selfcheck():
    """The warp, the range factor and the label rotation agree: points of a target at pose
    (R, t), splatted into a depth map and drawn as blobs into an RGB image (one per image), land
    after the warp where the rotated label (Q R, Q t) projects them, at the rotated label's range."""
    rng = np.random.default_rng(7)
    f = 1278.5  # pixels: about the default camera's (18 degrees over 405 pixels)
    camera = Camera({"rgb": {"fx": f, "fy": f, "cx": 202.0, "cy": 140.0}, "depth": {"fx": f / 2, "fy": f / 2, "cx": 101.0, "cy": 70.0}})
    worst_px, worst_m, checked = 0.0, 0.0, 0
    for _ in range(20):
        q = sample_rotations(rng, 1, 10.0, 1.0, 1.0)
        a = rng.normal(size=3)
        r = rot("z", a[0]) @ rot("y", a[1]) @ rot("x", a[2])
        t = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(1.5, 2.5)])
        label = rotate_pose12(np.concatenate([r.T.reshape(9), t])[None], q)[0].astype(np.float64)
        r2, t2 = label[:9].reshape(3, 3).T, label[9:]
        for p in rng.uniform(-0.12, 0.12, size=(6, 3)):  # target frame, inside the field of view
            x, x2 = r @ p + t, r2 @ p + t2
            for (fx, fy, cx, cy), (w, h), depth in ((camera.depth, (203, 141), True), (camera.pooled, (202, 140), False)):
                u, v = fx * x[0] / x[2] + cx, fy * x[1] / x[2] + cy
                u2, v2 = fx * x2[0] / x2[2] + cx, fy * x2[1] / x2[2] + cy
                if not all(3 <= a < b - 3 for a, b in ((u, w), (v, h), (u2, w), (v2, h))):
                    continue
                checked += 1
                img = torch.zeros(1, 1, h, w)
                if depth:
                    iu, iv = int(round(u)), int(round(v))
                    img[0, 0, iv - 1 : iv + 2, iu - 1 : iu + 2] = float(x[2])
                    out = warp_depth(img, q, camera)[0, 0]
                    worst_m = max(worst_m, abs(float(out[int(round(v2)), int(round(u2))]) - x2[2]))
                else:
                    uu, vv = torch.meshgrid(torch.arange(w), torch.arange(h), indexing="xy")
                    img[0, 0] = torch.exp(-((uu - u) ** 2 + (vv - v) ** 2) / 2.0)
                    j = int(torch.argmax(warp_rgb(img, q, camera)))
                    worst_px = max(worst_px, math.hypot(j % w - u2, j // w - v2))
    print(f"augment self-check, {checked} points: blob peaks within {worst_px:.2f} px, ranges within {worst_m * 1000:.2f} mm")
    assert checked > 100 and worst_px <= 0.75 and worst_m <= 0.001, "warp and rotated label disagree"


if __name__ == "__main__":
    _selfcheck()
