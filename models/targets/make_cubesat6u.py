#!/usr/bin/env python3
"""A 6U CubeSat with two deployed solar panels, as a Wavefront OBJ (+ MTL) for sim-feeder
(`dataset --mesh`, `render --mesh`, `target-model --mesh`). Standard library only.

  python3 models/targets/make_cubesat6u.py            # writes cubesat6u/cubesat6u.obj and .mtl
  python3 models/targets/make_cubesat6u.py --check    # and checks cubesat6u/camera.toml + envelope.toml

Target frame R (metres; DESIGN section 4): origin at the centre of the body; at R = I, +X points
right in the image, +Y down and +Z away from the camera, as for the built-in mock-up. The
envelope's attitude R = Ry(alpha) Rx(beta) Rz(gamma) spins the target about the camera's Y axis,
so everything wide lies in the target's XZ plane and the Y extent (the image's short side) is
the body's 0.2263 m.

Parts:
- body 0.1 (X) x 0.2263 (Y) x 0.366 (Z) m, centred at the origin, 8.5 mm aluminium rails on its
  twelve edges; each face its own finish: +X body-mounted cells, -X gold MLI, +Y white radiator
  stripes, -Y dark panel, +Z black anodised with the camera lens, -Z grey;
- two solar panels 0.2263 x 0.366 m, 4 mm thick, stowed on +-X and deployed by 90 degrees about
  hinges on the -Z edges: they lie in the plane z = -0.183 m and reach x = +-0.421 m, cells on
  the -Z side, white backs in two shades; the two panels have different cell layouts;
- a camera lens (barrel r 20 mm, 25 mm long) off-centre on +Z, a magnetometer boom (10 mm square,
  tip cube 30 mm) from -X near +Z, a GPS patch off-centre on +Y.
The body is symmetric, the assembly is not: no rotation maps it onto itself (the lens, the boom,
the patch and the differing panel layouts each break the 180-degree turns about X, Y and Z), so
its attitude is unambiguous. Interior tiles of every face take one of two shades chosen by a
fixed pseudo-random rule: plain OBJ materials have no texture, and the renderer's plenoptic
depth keeps a pixel only where the image has local contrast, i.e. near tile borders.

Faces are triangles, counter-clockwise seen from outside (every quad is checked against its
outward direction); `v` and `f` lines only (no normals: sim-feeder uses flat face normals),
`mtllib` / `usemtl` for the diffuse colours (`Kd`, `Ks`, `Ns`).

Fit in the image (--check; the same test as sim-feeder's Envelope::check_fits): at the nearest
range, at each corner of the lateral limits, over alpha every 15 degrees and beta, gamma at their
limits and middle, every vertex must project inside the RGB image. The widest point is a panel
tip, 0.461 m from the Y axis (0.474 m from the origin). With the 14 degree camera of camera.toml
(fx = 202.5 / tan 7 deg = 1649 px) and the envelope's |x| <= 0.03 z, |y| <= 0.02 z, the nearest
range that fits is about 5.5 m; envelope.toml's 6.0 m leaves at least 21.9 px (at the left
edge; 56 px at the farthest 9 m; --check prints both). A first guess of 2.5-5 m
at 12 degrees would not do: at 2.5 m a 12 degree image is 0.53 m wide, the target 0.84 m.
"""

import argparse
import math
import os
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
OUT_DIR = os.path.join(HERE, "cubesat6u")
NAME = "cubesat6u"

BX, BY, BZ = 0.05, 0.2263 / 2, 0.366 / 2  # body half sizes, m
RAIL = 0.0085
GAP = 0.004
PANEL_T = 0.004
PANEL_HINGE_GAP = 0.005

# name: (Kd, Ks, Ns)
MATERIALS = {
    "aluminium": ((0.62, 0.63, 0.66), 0.35, 32),
    "cell_a": ((0.05, 0.07, 0.22), 0.30, 48),
    "cell_b": ((0.09, 0.12, 0.34), 0.30, 48),
    "cell_gap": ((0.80, 0.80, 0.78), 0.10, 8),
    "gold_a": ((0.78, 0.55, 0.16), 0.35, 24),
    "gold_b": ((0.52, 0.36, 0.10), 0.35, 24),
    "radiator_a": ((0.86, 0.86, 0.83), 0.08, 8),
    "radiator_b": ((0.55, 0.55, 0.53), 0.08, 8),
    "dark_a": ((0.16, 0.16, 0.17), 0.10, 8),
    "dark_b": ((0.30, 0.30, 0.32), 0.10, 8),
    "black_a": ((0.04, 0.04, 0.04), 0.20, 32),
    "black_b": ((0.14, 0.14, 0.15), 0.20, 32),
    "grey_a": ((0.45, 0.45, 0.46), 0.10, 8),
    "grey_b": ((0.68, 0.68, 0.70), 0.10, 8),
    "panel_back_a": ((0.85, 0.85, 0.85), 0.05, 8),
    "panel_back_b": ((0.60, 0.62, 0.64), 0.05, 8),
    "glass": ((0.02, 0.03, 0.06), 0.80, 96),
    "gps_patch": ((0.75, 0.72, 0.60), 0.10, 8),
}


def shade(face, i, j):
    """'a' or 'b' for tile (i, j) of `face`: a fixed hash, so no two faces look alike."""
    h = (hash_str(face) ^ (i * 73856093) ^ (j * 19349663)) & 0xFFFFFFFF
    h = (h * 2654435761) & 0xFFFFFFFF
    return "a" if (h >> 16) & 1 else "b"


def hash_str(s):
    h = 2166136261
    for c in s.encode():
        h = ((h ^ c) * 16777619) & 0xFFFFFFFF
    return h


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


class Obj:
    def __init__(self):
        self.vertices = []  # (x, y, z)
        self.index = {}
        self.faces = []  # (material, (i, j, k)), 0-based

    def vertex(self, p):
        key = tuple(round(c, 9) for c in p)
        if key not in self.index:
            self.index[key] = len(self.vertices)
            self.vertices.append(key)
        return self.index[key]

    def tri(self, a, b, c, material, outward):
        n = cross(sub(b, a), sub(c, a))
        if math.sqrt(dot(n, n)) < 1e-12:
            raise ValueError(f"degenerate triangle {a} {b} {c}")
        if dot(n, outward) < 0:
            b, c = c, b
        self.faces.append((material, (self.vertex(a), self.vertex(b), self.vertex(c))))

    def quad(self, q, material, outward):
        """q: four corners in order around the quad (either direction); wound to face `outward`."""
        self.tri(q[0], q[1], q[2], material, outward)
        self.tri(q[0], q[2], q[3], material, outward)

    def grid_face(self, axis, coord, sign, ubreaks, vbreaks, material):
        """The face of a box perpendicular to `axis` at `coord`, outward along sign * axis, tiled
        at the breakpoints of the two other axes (in X, Y, Z order); material(i, j) per tile."""
        u_ax, v_ax = [a for a in range(3) if a != axis]
        outward = tuple(float(sign) if a == axis else 0.0 for a in range(3))

        def point(u, v):
            p = [0.0, 0.0, 0.0]
            p[axis], p[u_ax], p[v_ax] = coord, u, v
            return tuple(p)

        for i in range(len(ubreaks) - 1):
            for j in range(len(vbreaks) - 1):
                u0, u1, v0, v1 = ubreaks[i], ubreaks[i + 1], vbreaks[j], vbreaks[j + 1]
                self.quad([point(u0, v0), point(u1, v0), point(u1, v1), point(u0, v1)], material(i, j), outward)

    def box(self, lo, hi, material):
        """An axis-aligned box, one material (callable per face name or a string)."""
        for axis in range(3):
            for sign, coord in ((-1, lo[axis]), (1, hi[axis])):
                others = [a for a in range(3) if a != axis]
                self.grid_face(axis, coord, sign, [lo[others[0]], hi[others[0]]], [lo[others[1]], hi[others[1]]],
                               lambda i, j, a=axis, s=sign: material if isinstance(material, str) else material(a, s))

    def cylinder(self, base, radius, length, segments, side, cap):
        """A cylinder along +Z from `base` (its base hidden on a face), capped at the far end."""
        cx, cy, z0 = base
        z1 = z0 + length
        ring = [(cx + radius * math.cos(2 * math.pi * k / segments), cy + radius * math.sin(2 * math.pi * k / segments))
                for k in range(segments)]
        for k in range(segments):
            (x0, y0), (x1, y1) = ring[k], ring[(k + 1) % segments]
            mid = (math.cos(2 * math.pi * (k + 0.5) / segments), math.sin(2 * math.pi * (k + 0.5) / segments), 0.0)
            self.quad([(x0, y0, z0), (x1, y1, z0), (x1, y1, z1), (x0, y0, z1)], side, mid)
        centre = (cx, cy, z1)
        for k in range(segments):
            (x0, y0), (x1, y1) = ring[k], ring[(k + 1) % segments]
            self.tri(centre, (x0, y0, z1), (x1, y1, z1), cap, (0.0, 0.0, 1.0))


def breaks(half, rail, cells, gap):
    """Rail, then `cells` equal intervals separated by gaps, then rail: from -half to +half.
    Returns the breakpoints and each interval's kind ('rail', 'cell', 'gap')."""
    inner = 2 * half - 2 * rail
    cell = (inner - (cells - 1) * gap) / cells
    pts, kinds = [-half, -half + rail], ["rail"]
    x = -half + rail
    for k in range(cells):
        x += cell
        pts.append(x)
        kinds.append("cell")
        if k < cells - 1:
            x += gap
            pts.append(x)
            kinds.append("gap")
    pts.append(half)
    kinds.append("rail")
    pts[-2] = half - rail  # exact
    return pts, kinds


def build():
    m = Obj()
    # the same breakpoints along each axis on every face, so faces share vertices at the edges
    xb, xk = [-BX, -BX + RAIL, 0.0, BX - RAIL, BX], ["rail", "cell", "cell", "rail"]
    yb, yk = breaks(BY, RAIL, 2, GAP)
    zb, zk = breaks(BZ, RAIL, 4, GAP)
    kinds = {0: xk, 1: yk, 2: zk}
    pts = {0: xb, 1: yb, 2: zb}
    finish = {  # (axis, sign): (face name, interior material stem, gap material)
        (0, 1): ("+x", "cell", "cell_gap"),
        (0, -1): ("-x", "gold", None),
        (1, 1): ("+y", "radiator", None),
        (1, -1): ("-y", "dark", None),
        (2, 1): ("+z", "black", None),
        (2, -1): ("-z", "grey", None),
    }
    for (axis, sign), (face, stem, gap_mat) in finish.items():
        u_ax, v_ax = [a for a in range(3) if a != axis]

        def material(i, j, u_ax=u_ax, v_ax=v_ax, face=face, stem=stem, gap_mat=gap_mat):
            ku, kv = kinds[u_ax][i], kinds[v_ax][j]
            if "rail" in (ku, kv):
                return "aluminium"
            if gap_mat and "gap" in (ku, kv):
                return gap_mat
            if stem == "radiator":  # stripes along X, alternating with Z
                return "radiator_" + ("a" if j % 2 else "b")
            return f"{stem}_{shade(face, i, j)}"

        coord = sign * (BX, BY, BZ)[axis]
        m.grid_face(axis, coord, sign, pts[u_ax], pts[v_ax], material)

    # solar panels in the plane z = -BZ, deployed along +-X; cells face -Z
    for side, (ncells_y, ncells_x) in ((1, (3, 5)), (-1, (2, 4))):
        x_in, x_out = side * (BX + PANEL_HINGE_GAP), side * (BX + PANEL_HINGE_GAP + 2 * BZ)
        x_lo, x_hi = min(x_in, x_out), max(x_in, x_out)
        z_front, z_back = -BZ - PANEL_T, -BZ
        ub, uk = breaks((x_hi - x_lo) / 2, 0.006, ncells_x, GAP)
        ub = [u + (x_hi + x_lo) / 2 for u in ub]
        vb, vk = breaks(BY, 0.006, ncells_y, GAP)
        name = f"panel{side:+d}"
        m.grid_face(2, z_front, -1, ub, vb,
                    lambda i, j, uk=uk, vk=vk, name=name: f"cell_{shade(name, i, j)}"
                    if uk[i] == "cell" and vk[j] == "cell" else "cell_gap")
        # back: white substrate, tiles in two shades, on the front's breakpoints (and the edges on
        # them too), so that the panel is closed without T-junctions
        m.grid_face(2, z_back, 1, ub, vb, lambda i, j, name=name: f"panel_back_{shade(name + 'back', i, j)}")
        for axis, coord, sgn, ua, va in (
            (0, x_lo, -1, vb, [z_front, z_back]),
            (0, x_hi, 1, vb, [z_front, z_back]),
            (1, -BY, -1, ub, [z_front, z_back]),
            (1, BY, 1, ub, [z_front, z_back]),
        ):
            m.grid_face(axis, coord, sgn, ua, va, lambda i, j: "aluminium")

    # camera lens on +Z, off-centre towards -Y: barrel and glass
    m.cylinder((0.012, -0.06, BZ), 0.020, 0.025, 16, "black_a", "glass")
    # magnetometer boom from -X near +Z, and its tip
    m.box((-0.25, 0.065, 0.140), (-BX, 0.075, 0.150), "aluminium")
    m.box((-0.28, 0.055, 0.130), (-0.25, 0.085, 0.160), "black_b")
    # GPS patch on +Y (the radiator face), off-centre
    m.box((-0.025, BY, 0.06), (0.025, BY + 0.006, 0.11), "gps_patch")
    return m


def write(m, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    mtl = os.path.join(out_dir, NAME + ".mtl")
    with open(mtl, "w") as f:
        f.write(f"# {NAME}: materials (generated by models/targets/make_cubesat6u.py)\n")
        for name, (kd, ks, ns) in MATERIALS.items():
            f.write(f"newmtl {name}\nKd {kd[0]:.3f} {kd[1]:.3f} {kd[2]:.3f}\nKs {ks:.3f} {ks:.3f} {ks:.3f}\nNs {ns}\n\n")
    obj = os.path.join(out_dir, NAME + ".obj")
    with open(obj, "w") as f:
        f.write(f"# {NAME}: a 6U CubeSat with two deployed solar panels; metres, target frame R\n")
        f.write("# generated by models/targets/make_cubesat6u.py (edit that, not this file)\n")
        f.write(f"# {len(m.vertices)} vertices, {len(m.faces)} triangles, counter-clockwise seen from outside\n")
        f.write(f"mtllib {NAME}.mtl\no {NAME}\n")
        for x, y, z in m.vertices:
            f.write(f"v {x:.6f} {y:.6f} {z:.6f}\n")
        current = None
        for mat, (a, b, c) in sorted(m.faces, key=lambda fm: list(MATERIALS).index(fm[0])):
            if mat != current:
                f.write(f"usemtl {mat}\n")
                current = mat
            f.write(f"f {a + 1} {b + 1} {c + 1}\n")
    return obj, mtl


def closed_check(m):
    """Every edge of the body-and-panels assembly should be seen twice in opposite directions
    where the surface is closed; returns how many directed edges have no opposite (T-junctions
    and the open bases of the parts set on faces make some)."""
    seen = set()
    for _, (a, b, c) in m.faces:
        seen |= {(a, b), (b, c), (c, a)}
    return sum(1 for (a, b) in seen if (b, a) not in seen)


# -- fit of the target in the image over the envelope (as sim-feeder's Envelope::check_fits) --

def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return ((c, 0, s), (0, 1, 0), (-s, 0, c))


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return ((1, 0, 0), (0, c, -s), (0, s, c))


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return ((c, -s, 0), (s, c, 0), (0, 0, 1))


def matmul(a, b):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def steps(r, n):
    return [r[0] + (r[1] - r[0]) * i / max(1, n - 1) for i in range(n)]


def fit_margin(vertices, width, height, fx, fy, cx, cy, env):
    """Smallest margin (px) of any vertex to the image border over the check's grid; < 0 = leaves."""
    z = env["range_m"][0]
    alphas = [15.0 * i for i in range(24)] if env["alpha_deg"][1] - env["alpha_deg"][0] >= 360 else steps(env["alpha_deg"], 9)
    worst = (math.inf, "")
    for sx, sy in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        t = (sx * env["lateral_x_over_z_max"] * z, sy * env["lateral_y_over_z_max"] * z, z)
        for a in alphas:
            for b in steps(env["beta_deg"], 3):
                for g in steps(env["gamma_deg"], 3):
                    r = matmul(matmul(rot_y(math.radians(a)), rot_x(math.radians(b))), rot_z(math.radians(g)))
                    for v in vertices:
                        p = [sum(r[i][k] * v[k] for k in range(3)) + t[i] for i in range(3)]
                        u, w = fx * p[0] / p[2] + cx, fy * p[1] / p[2] + cy
                        for d, side in ((u + 0.5, "left"), (width - 0.5 - u, "right"), (w + 0.5, "top"), (height - 0.5 - w, "bottom")):
                            if d < worst[0]:
                                worst = (d, f"{side} at corner ({sx:+d}, {sy:+d}), alpha {a:.0f} beta {b:.0f} gamma {g:.0f}")
    return worst


def check(m, out_dir):
    with open(os.path.join(out_dir, "camera.toml"), "rb") as f:
        cam = tomllib.load(f)
    with open(os.path.join(out_dir, "envelope.toml"), "rb") as f:
        env = tomllib.load(f)
    w, h = cam["rgb"]["width"], cam["rgb"]["height"]
    fx = w / 2 / math.tan(math.radians(cam["rgb"]["hfov_deg"]) / 2)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    margin, where = fit_margin(m.vertices, w, h, fx, fx, cx, cy, env)
    r_xz = max(math.hypot(x, z) for x, y, z in m.vertices)
    r = max(math.sqrt(x * x + y * y + z * z) for x, y, z in m.vertices)
    print(f"camera {w}x{h}, hfov {cam['rgb']['hfov_deg']} deg, fx {fx:.1f} px; envelope range {env['range_m']} m, "
          f"|x| <= {env['lateral_x_over_z_max']} z, |y| <= {env['lateral_y_over_z_max']} z")
    print(f"target radius {r:.3f} m ({r_xz:.3f} m from the Y axis); smallest margin to the image border at "
          f"{env['range_m'][0]} m: {margin:.1f} px ({where})")
    # margins to each side separately, for the docstring's numbers
    env_far = dict(env, range_m=[env["range_m"][1], env["range_m"][1]])
    far, _ = fit_margin(m.vertices, w, h, fx, fx, cx, cy, env_far)
    print(f"at the farthest range {env['range_m'][1]} m the smallest margin is {far:.1f} px")
    return margin >= 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=OUT_DIR, help="folder for cubesat6u.obj and .mtl")
    p.add_argument("--check", action="store_true", help="check camera.toml + envelope.toml in --out: the target fits")
    a = p.parse_args()
    m = build()
    obj, mtl = write(m, a.out)
    print(f"{obj}: {len(m.vertices)} vertices, {len(m.faces)} triangles; {mtl}: {len(MATERIALS)} materials; "
          f"{closed_check(m)} unmatched directed edges")
    if len(m.faces) >= 2000:
        sys.exit("more than 2000 faces")
    if a.check and not check(m, a.out):
        sys.exit("the target leaves the image at the nearest range: raise range_m's min or lower the lateral limits")


if __name__ == "__main__":
    main()
