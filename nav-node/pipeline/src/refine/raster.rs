//! A z-buffer of the target model at a pose, in a camera's pixel grid: for each pixel the
//! nearest face and its depth. The refinement renders it at the depth map's resolution (which
//! model face each depth pixel sees) and at the image's (which model edges are visible).
//! Buffers are sized once; a render clears only the window it drew into last time.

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
        let sx = (width.max(2) as f64 - 1.0) / (self.width.max(2) as f64 - 1.0);
        let sy = (height.max(2) as f64 - 1.0) / (self.height.max(2) as f64 - 1.0);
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

/// Closest a face may come to the camera before it is left out, m.
const NEAR_M: f64 = 0.02;

/// The z-buffer.
#[derive(Debug, Clone)]
pub struct Raster {
    /// Grid.
    pub k: Pinhole,
    depth: Vec<f32>,
    face: Vec<u32>,
    /// x of the ray through each column, (u − cx) / fx, for the current intrinsics.
    ray_x: Vec<f64>,
    /// Window drawn into by the last render: x0..x1, y0..y1 (exclusive ends).
    pub window: [usize; 4],
}

impl Raster {
    /// A z-buffer for grid `k`, empty.
    pub fn new(k: Pinhole) -> Self {
        let n = k.width * k.height;
        Self {
            k,
            depth: vec![f32::INFINITY; n],
            face: vec![NO_FACE; n],
            ray_x: vec![0.0; k.width],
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

    /// Depth of the nearest face at pixel (x, y), m (infinite where there is none).
    pub fn depth_at(&self, x: usize, y: usize) -> f32 {
        self.depth[y * self.k.width + x]
    }

    /// Renders the faces (camera frame) with intrinsics `k` (the grid's size stays). With
    /// `drawn` (one flag per face), only the faces flagged are drawn: the back faces of a
    /// closed, outward mesh are always behind one of its front faces, so leaving them out
    /// changes no visible pixel and halves the work.
    pub fn render(&mut self, k: Pinhole, faces: &[[Vector3<f64>; 3]], drawn: Option<&[bool]>) {
        self.k = Pinhole {
            width: self.k.width,
            height: self.k.height,
            ..k
        };
        let [x0, x1, y0, y1] = self.window;
        for y in y0..y1 {
            let row = y * self.k.width;
            self.depth[row + x0..row + x1].fill(f32::INFINITY);
            self.face[row + x0..row + x1].fill(NO_FACE);
        }
        // the rays of `Pinhole::ray`, by column and by row: the same operations, done once
        let kk = self.k;
        for (x, r) in self.ray_x.iter_mut().enumerate() {
            *r = (x as f64 - kk.cx) / kk.fx;
        }
        let (w, h) = (self.k.width as f64, self.k.height as f64);
        let mut win = [usize::MAX, 0, usize::MAX, 0];
        for (id, tri) in faces.iter().enumerate() {
            if drawn.is_some_and(|d| !d[id]) || tri.iter().any(|p| p.z < NEAR_M) {
                continue;
            }
            let p = tri.map(|v| self.k.project(&v));
            let (mut lx, mut hx, mut ly, mut hy) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for (u, v) in p {
                (lx, hx, ly, hy) = (lx.min(u), hx.max(u), ly.min(v), hy.max(v));
            }
            let (bx0, bx1) = (lx.ceil().max(0.0), hx.floor().min(w - 1.0));
            let (by0, by1) = (ly.ceil().max(0.0), hy.floor().min(h - 1.0));
            if bx0 > bx1 || by0 > by1 {
                continue;
            }
            let area = edge(p[0], p[1], p[2]);
            if area.abs() < 1e-12 {
                continue;
            }
            // depth at a pixel: where its ray meets the face's plane (exact, not interpolated)
            let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
            let nd = n.dot(&tri[0]);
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
            for y in by0..=by1 {
                let qy = y as f64;
                let rows = e.map(|(a, dx, _)| dx * (qy - a.1));
                let ray_y = (qy - kk.cy) / kk.fy;
                // where the row enters the triangle: the largest of the edges' crossings that
                // bound it from the left, less a pixel for rounding (the exact test decides)
                let mut x_in = bx0 as f64;
                for (k, (a, _, dy)) in e.iter().enumerate() {
                    if s * dy < 0.0 {
                        x_in = x_in.max(a.0 + rows[k] / dy - 1.0);
                    }
                }
                let start = (x_in as usize).clamp(bx0, bx1 + 1); // x_in ≥ bx0 ≥ 0: the floor
                let mut entered = false;
                for x in start..=bx1 {
                    let qx = x as f64;
                    let w = |k: usize| {
                        let (a, _, dy) = e[k];
                        s * (rows[k] - dy * (qx - a.0))
                    };
                    if !(w(0) >= 0.0 && w(1) >= 0.0 && w(2) >= 0.0) {
                        // a triangle is convex and each edge function monotonic along the row:
                        // once left, the row holds no more of it
                        if entered {
                            break;
                        }
                        continue;
                    }
                    entered = true;
                    let z = nd / n.dot(&Vector3::new(self.ray_x[x], ray_y, 1.0));
                    let i = y * self.k.width + x;
                    if z > 0.0 && (z as f32) < self.depth[i] {
                        self.depth[i] = z as f32;
                        self.face[i] = id as u32;
                    }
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

/// Twice the signed area of (a, b, q): which side of a → b the point q is on.
fn edge(a: (f64, f64), b: (f64, f64), q: (f64, f64)) -> f64 {
    (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_face_wins_and_the_window_is_cleared() {
        let k = Pinhole {
            fx: 100.0,
            fy: 100.0,
            cx: 20.0,
            cy: 20.0,
            width: 41,
            height: 41,
        };
        let square = |z: f64, s: f64| {
            let v = |x: f64, y: f64| Vector3::new(x * s, y * s, z);
            [
                [v(-1., -1.), v(1., -1.), v(1., 1.)],
                [v(-1., -1.), v(1., 1.), v(-1., 1.)],
            ]
        };
        let mut r = Raster::new(k);
        let far = square(2.0, 0.3);
        let near = square(1.0, 0.05);
        let faces = [far[0], far[1], near[0], near[1]];
        r.render(k, &faces, None);
        // the centre sees the near square (faces 2, 3), the far one around it
        assert!(matches!(r.face_at(20, 20), 2 | 3));
        assert!(matches!(r.face_at(20, 6), 0 | 1));
        assert_eq!(r.face_at(0, 0), NO_FACE);
        assert!((r.depth[20 * 41 + 20] - 1.0).abs() < 1e-6);
        // far square spans ±15 px about the centre
        assert_eq!(r.window, [5, 36, 5, 36]);
        r.render(k, &faces[2..], None);
        assert_eq!(r.face_at(20, 6), NO_FACE, "the last window was cleared");
        assert_eq!(r.window, [15, 26, 15, 26]);
    }
}
