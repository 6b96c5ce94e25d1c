//! A z-buffer of the target model at a pose, in a camera's pixel grid: for each pixel the
//! nearest face and its depth (kept as the inverse depth, which is linear along a row: a
//! multiply-add a pixel where the depth itself is a division). The refinement renders it at
//! the depth map's resolution (which model face each depth pixel sees, and which model edges
//! the image shows), and at the image's for the image term where the depth map's grid is
//! coarser than half the image's. Buffers are sized once; a render clears only the window it
//! drew into last time.

use nalgebra::Vector3;

/// No face at this pixel.
pub const NO_FACE: u32 = u32::MAX;

/// Pinhole intrinsics of one pixel grid (DESIGN §4: pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
}

impl Pinhole {
    /// Pixel coordinates of a camera-frame point (z > 0).
    pub fn project(&self, p: &Vector3<f64>) -> (f64, f64) {
        (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// The ray through pixel (u, v), z = 1.
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// The same field of view on a grid of `width` × `height` (the depth map's intrinsics from
    /// the image's: both grids span the same field, DESIGN §4).
    pub fn scaled_to(&self, width: usize, height: usize) -> Self {
        let sx = grid_scale(width, self.width);
        let sy = grid_scale(height, self.height);
        Self {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
            width,
            height,
        }
    }
}

use nav_geometry::grid_scale;

/// Twice the projected area, px², under which a face is left out (degenerate).
const MIN_AREA: f64 = 1e-12;

/// A face's box at most this much wider than one pixel has its rows tested pixel by pixel
/// instead of as runs, px (most faces of the flight target at the depth map's resolution).
const NARROW_PX: usize = 8;

/// Closest a face may come to the camera before it is left out, m.
const NEAR_M: f64 = 0.02;

/// The z-buffer.
#[derive(Debug, Clone)]
pub struct Raster {
    /// Grid.
    pub k: Pinhole,
    /// 1 / depth of the nearest face, 1/m (0 where there is none).
    inv_depth: Vec<f32>,
    face: Vec<u32>,
    /// x of the ray through each column, (u − cx) / fx, for the current intrinsics.
    ray_x: Vec<f64>,
    /// y of the ray through each row, (v − cy) / fy.
    ray_y: Vec<f64>,
    /// Window drawn into by the last render: x0..x1, y0..y1 (exclusive ends).
    pub window: [usize; 4],
}

impl Raster {
    /// A z-buffer for grid `k`, empty.
    pub fn new(k: Pinhole) -> Self {
        let n = k.width * k.height;
        Self {
            k,
            inv_depth: vec![0.0; n],
            face: vec![NO_FACE; n],
            ray_x: vec![0.0; k.width],
            ray_y: vec![0.0; k.height],
            window: [0, 0, 0, 0],
        }
    }

    /// Face at pixel (x, y), or [`NO_FACE`] (also outside the grid).
    pub fn face_at(&self, x: i64, y: i64) -> u32 {
        if x < 0 || y < 0 || x as usize >= self.k.width || y as usize >= self.k.height {
            return NO_FACE;
        }
        self.face[y as usize * self.k.width + x as usize]
    }

    /// x of the ray through column `x` at the last render's intrinsics: `Pinhole::ray`'s, the
    /// same bits.
    pub fn ray_x(&self, x: usize) -> f64 {
        self.ray_x[x]
    }

    /// y of the ray through row `y`, like [`Self::ray_x`].
    pub fn ray_y(&self, y: usize) -> f64 {
        self.ray_y[y]
    }

    /// Depth of the nearest face at pixel (x, y), m (infinite where there is none).
    pub fn depth_at(&self, x: usize, y: usize) -> f32 {
        1.0 / self.inv_depth[y * self.k.width + x]
    }

    /// Takes intrinsics `k` (the grid's size stays), clears the last window and makes the
    /// column and row rays of `Pinhole::ray` (the same operations, done once).
    fn begin(&mut self, k: Pinhole) {
        self.k = Pinhole {
            width: self.k.width,
            height: self.k.height,
            ..k
        };
        let [x0, x1, y0, y1] = self.window;
        for y in y0..y1 {
            let row = y * self.k.width;
            self.inv_depth[row + x0..row + x1].fill(0.0);
            self.face[row + x0..row + x1].fill(NO_FACE);
        }
        let kk = self.k;
        for (x, r) in self.ray_x.iter_mut().enumerate() {
            *r = (x as f64 - kk.cx) / kk.fx;
        }
        for (y, r) in self.ray_y.iter_mut().enumerate() {
            *r = (y as f64 - kk.cy) / kk.fy;
        }
    }

    /// Renders the faces (camera frame) with intrinsics `k` (the grid's size stays). With
    /// `drawn` (one flag per face), only the faces flagged are drawn: the back faces of a
    /// closed, outward mesh are always behind one of its front faces, so leaving them out
    /// changes no visible pixel and halves the work.
    pub fn render(&mut self, k: Pinhole, faces: &[[Vector3<f64>; 3]], drawn: Option<&[bool]>) {
        self.begin(k);
        let kk = self.k;
        let (w, h) = (self.k.width as f64, self.k.height as f64);
        let mut win = [usize::MAX, 0, usize::MAX, 0];
        for (id, tri) in faces.iter().enumerate() {
            if drawn.is_some_and(|d| !d[id]) || tri.iter().any(|p| p.z < NEAR_M) {
                continue;
            }
            let p = tri.map(|v| screen(&kk, &v));
            let (mut lx, mut hx, mut ly, mut hy) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for (u, v) in p {
                (lx, hx, ly, hy) = (lx.min(u), hx.max(u), ly.min(v), hy.max(v));
            }
            // the pixel centres inside the box, on the grid: integer ceil and floor (no libm
            // call where the CPU has no rounding instruction; clamped first, so they fit), and
            // coordinates through i64 below (the same values; x86-64 converts between f64 and
            // i64 in one instruction, between f64 and u64 in several)
            let (bx0, bx1) = (
                ceil(lx.max(-1.0)).max(0),
                floor(hx.min(w)).min(w as i64 - 1),
            );
            let (by0, by1) = (
                ceil(ly.max(-1.0)).max(0),
                floor(hy.min(h)).min(h as i64 - 1),
            );
            if bx0 > bx1 || by0 > by1 {
                continue;
            }
            let area = edge(p[0], p[1], p[2]);
            if area.abs() < MIN_AREA {
                continue;
            }
            // depth at a pixel: where its ray meets the face's plane n·P = n·v₀ (exact, not
            // interpolated), z = n·v₀ / n·ray; its inverse is linear in the ray
            let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
            let inv_nd = 1.0 / n.dot(&tri[0]);
            let (bx0, bx1, by0, by1) = (bx0 as usize, bx1 as usize, by0 as usize, by1 as usize);
            win = [
                win[0].min(bx0),
                win[1].max(bx1 + 1),
                win[2].min(by0),
                win[3].max(by1 + 1),
            ];
            // the edge functions of `edge`, with the same operations in the same order (so the
            // same bits), the row's term hoisted; the sign flipped for a clockwise face
            let s = if area > 0.0 { 1.0 } else { -1.0 };
            let e =
                [(p[1], p[2]), (p[2], p[0]), (p[0], p[1])].map(|(a, b)| (a, b.0 - a.0, b.1 - a.1));
            // Each edge function is monotonic along a row, exactly so in floating point (every
            // operation in it is monotonic in qx): it grows with x for an edge that bounds the
            // triangle from the left (s·dy < 0), falls for one from the right (s·dy > 0) and is
            // constant for a horizontal one. So a row's pixels inside the triangle are one run,
            // from the first pixel every left edge admits to the last every right edge admits:
            // both ends are found from the edges' crossings and checked with the exact test,
            // and the pixels between need none (the same pixels as testing each: a unit test).
            let side = e.map(|(_, _, dy)| {
                if s * dy < 0.0 {
                    Side::Left
                } else if s * dy > 0.0 {
                    Side::Right
                } else {
                    Side::Flat
                }
            });
            // only rows searched for their run use the crossings
            let inv_dy = if bx1 - bx0 >= NARROW_PX {
                e.map(|(_, _, dy)| 1.0 / dy)
            } else {
                [0.0; 3]
            };
            for y in by0..=by1 {
                let qy = y as i64 as f64;
                let rows = e.map(|(a, dx, _)| dx * (qy - a.1));
                let w = |k: usize, x: usize| {
                    let (a, _, dy) = e[k];
                    s * (rows[k] - dy * (x as i64 as f64 - a.0))
                };
                let n_row = n.y * self.ray_y[y] + n.z;
                let row = y * self.k.width;
                if bx1 - bx0 < NARROW_PX {
                    // a narrow box: every pixel tested, no run to find (most rows of a small
                    // face: the search for a run's ends costs more than the pixels)
                    let (from, to) = (row + bx0, row + bx1 + 1);
                    let rays = &self.ray_x[bx0..=bx1];
                    let invs = &mut self.inv_depth[from..to];
                    let faces = &mut self.face[from..to];
                    for (i, rx) in rays.iter().enumerate() {
                        // inside where none of the three is negative (no NaN: finite
                        // vertices), as one comparison: no branch to mispredict
                        let x = bx0 + i;
                        let inside = w(0, x).min(w(1, x)).min(w(2, x)) >= 0.0;
                        let iz = ((n.x * rx + n_row) * inv_nd) as f32;
                        let nearer = inside & (iz > invs[i]);
                        invs[i] = if nearer { iz } else { invs[i] };
                        faces[i] = if nearer { id as u32 } else { faces[i] };
                    }
                    continue;
                }
                let admits =
                    |which: Side, x: usize| (0..3).all(|k| side[k] != which || w(k, x) >= 0.0);
                if !admits(Side::Flat, bx0) {
                    continue;
                }
                // where the row enters the triangle: the largest of the left edges' crossings,
                // less a pixel for rounding; where it leaves: the smallest of the right edges',
                // plus one
                let (mut x_in, mut x_out) = (bx0 as f64, bx1 as f64);
                for (k, (a, _, _)) in e.iter().enumerate() {
                    // an estimate only (the exact test below decides): by the reciprocal
                    let cross = a.0 + rows[k] * inv_dy[k];
                    match side[k] {
                        Side::Left => x_in = x_in.max(cross - 1.0),
                        Side::Right => x_out = x_out.min(cross + 1.0),
                        Side::Flat => {}
                    }
                }
                let mut first = (x_in.min(bx1 as f64 + 1.0) as i64 as usize).max(bx0); // x_in ≥ 0: the floor
                while first <= bx1 && !admits(Side::Left, first) {
                    first += 1;
                }
                if first > bx1 || !admits(Side::Right, first) {
                    continue;
                }
                let mut last = (x_out.max(first as f64) as i64 as usize).min(bx1);
                while last < bx1 && admits(Side::Right, last + 1) {
                    last += 1;
                }
                while !admits(Side::Right, last) {
                    last -= 1; // stops at `first` at the latest
                }
                let run = row + first..row + last + 1;
                // nearer where the inverse depth is larger; behind the camera (negative) or
                // empty (0) never wins: written without branches, a select per pixel
                for ((rx, inv), face) in self.ray_x[first..=last]
                    .iter()
                    .zip(&mut self.inv_depth[run.clone()])
                    .zip(&mut self.face[run])
                {
                    let iz = ((n.x * rx + n_row) * inv_nd) as f32;
                    let nearer = iz > *inv;
                    *inv = if nearer { iz } else { *inv };
                    *face = if nearer { id as u32 } else { *face };
                }
            }
        }
        self.window = if win[0] == usize::MAX {
            [0, 0, 0, 0]
        } else {
            [win[0], win[1], win[2], win[3]]
        };
    }
}

/// Pixel coordinates of a camera-frame point (z > 0) as the render places a vertex:
/// `Pinhole::project` by one reciprocal of z instead of two divisions (three vertices of every
/// face drawn, each iteration; a division is several multiplications' time).
fn screen(k: &Pinhole, p: &Vector3<f64>) -> (f64, f64) {
    let iz = 1.0 / p.z;
    (k.fx * p.x * iz + k.cx, k.fy * p.y * iz + k.cy)
}

/// ⌈v⌉ for |v| < 2⁶³.
fn ceil(v: f64) -> i64 {
    let t = v as i64; // towards zero
    t + i64::from((t as f64) < v)
}

/// The integer nearest to v, halves up (`f64::round` takes them away from zero: the same for
/// v ≥ 0), for |v| < 2⁶². In integers, like [`ceil`] and [`floor`]: `f64::round` is a libm call
/// on x86-64's baseline.
pub(crate) fn nearest(v: f64) -> i64 {
    floor(v + 0.5)
}

/// ⌊v⌋ for |v| < 2⁶³.
fn floor(v: f64) -> i64 {
    let t = v as i64;
    t - i64::from((t as f64) > v)
}

/// Which way an edge function changes along a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    /// Grows with x: the edge bounds the triangle from the left.
    Left,
    /// Falls with x: from the right.
    Right,
    /// Constant (a horizontal edge).
    Flat,
}

/// Twice the signed area of (a, b, q): which side of a → b the point q is on.
fn edge(a: (f64, f64), b: (f64, f64), q: (f64, f64)) -> f64 {
    (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0)
}

#[cfg(test)]
mod tests;
