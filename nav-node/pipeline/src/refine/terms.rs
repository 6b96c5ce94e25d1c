//! The measurement terms of the refinement, each adding its linearised residuals to the 6×6
//! normal equations at the current pose. Parameters: δ = (ω, v), R ← exp([ω]×)·R, t ← t + v,
//! i.e. a small rotation about the target origin expressed in the camera frame, then a
//! translation (the covariance's order, DESIGN §5).
//!
//! - Depth: projective association. The model is rendered at the depth map's resolution; each
//!   valid depth pixel on a model face gives the point-to-plane residual r = n·(p − v₀) of its
//!   back-projected point p against that face's plane, with σ = |n·ray| · k·z² (the depth error
//!   is along the ray). Exact planes, not interpolated depths; holes and background simply give
//!   no residual.
//! - Image: moving edges (RAPiD-style search along the normal) rather than a distance transform
//!   of detected edges: the search is done in the grey levels at the predicted edge, so it needs
//!   no edge detector and its threshold, finds the sub-pixel position of the strongest step
//!   along the model edge's normal, and ignores image edges of other directions (the Earth's
//!   texture behind the target, the finish patterns on its faces) that a distance transform
//!   would attract. Visible model edges are the silhouette (a front face beside a back face or
//!   a border) and creases between two front faces; visibility is checked in the z-buffer.
//!   A finish line parallel to a crease, or a shading step beside it, is not told apart by its
//!   direction: creases are weighted with their own, wider σ (`crease_sigma_px`, twice the
//!   silhouettes' in the shipped configs), which a silhouette against the background does not
//!   need.
//! - Outer contour in the depth map (the coarse stage of a far start, [`ContourSearch`]): the
//!   same samples and Jacobian, for the model edges with the background on one side only; the
//!   image edge is where the depth map's last valid pixel along the normal gives way to the
//!   background, σ one depth pixel.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use nav_msgs::ImagePlane;

use super::model::Edge;
use super::raster::{NO_FACE, Pinhole, Raster, nearest};

/// (R + G + B) / 3 for every sum of three u8: the same divisions, done once (the edge search
/// takes four pixels for each of its many grey levels).
const GREY_OF_SUM: [f64; 766] = {
    let mut t = [0.0; 766];
    let mut i = 0;
    while i < 766 {
        t[i] = i as f64 / 3.0;
        i += 1;
    }
    t
};

/// The frame as the refinement reads it.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// The frame payload.
    pub payload: &'a [u8],
    /// RGB plane (u8 × 3).
    pub rgb: &'a ImagePlane,
    /// Depth plane (f32 LE metres, 0 = none).
    pub depth: &'a ImagePlane,
    /// RGB intrinsics (the frame header's).
    pub k: Pinhole,
}

impl<'a> FrameView<'a> {
    /// The frame of `header` with its payload, intrinsics from the header.
    pub fn new(header: &'a nav_msgs::FrameHeader, payload: &'a [u8]) -> Self {
        Self {
            payload,
            rgb: &header.rgb,
            depth: &header.depth,
            k: Pinhole {
                fx: header.fx as f64,
                fy: header.fy as f64,
                cx: header.cx as f64,
                cy: header.cy as f64,
                width: header.rgb.width as usize,
                height: header.rgb.height as usize,
            },
        }
    }

    /// Depth at pixel (x, y), m (0 = none).
    pub fn depth_at(&self, x: usize, y: usize) -> f32 {
        let o = self.depth.offset as usize + y * self.depth.stride as usize + x * 4;
        self.payload
            .get(o..o + 4)
            .map_or(0.0, |b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    #[inline(always)]
    fn grey_px(&self, x: usize, y: usize) -> f64 {
        let o = self.rgb.offset as usize + y * self.rgb.stride as usize + x * 3;
        match self.payload.get(o..o + 3) {
            Some(p) => GREY_OF_SUM[p[0] as usize + p[1] as usize + p[2] as usize],
            None => 0.0,
        }
    }

    /// Grey level (mean of R, G, B) at (x, y), bilinear; `None` outside the image. Always
    /// inlined, like [`Self::grey_px`]: the edge search calls it a dozen times per grey step it
    /// compares (1.3 % fewer instructions in the refinement, callgrind).
    #[inline(always)]
    fn grey(&self, x: f64, y: f64) -> Option<f64> {
        let (w, h) = (self.rgb.width as f64, self.rgb.height as f64);
        if !(x >= 0.0 && y >= 0.0 && x <= w - 1.0 && y <= h - 1.0) {
            return None;
        }
        // x, y ≥ 0 here: truncation is the floor (and no libm call where the CPU has no
        // rounding instruction)
        let (x0, y0) = (x as i64 as usize, y as i64 as usize); // via i64: one instruction on x86-64
        let (x1, y1) = (
            (x0 + 1).min(self.rgb.width as usize - 1),
            (y0 + 1).min(self.rgb.height as usize - 1),
        );
        Some(self.bilinear(x, y, (x0, y0), (x1, y1)))
    }

    /// [`Self::grey`] where 0 ≤ x < width − 1 and 0 ≤ y < height − 1 (the caller has checked):
    /// no bounds to test and no neighbour to clamp, the same value.
    #[inline(always)]
    fn grey_inside(&self, x: f64, y: f64) -> f64 {
        let (x0, y0) = (x as i64 as usize, y as i64 as usize);
        self.bilinear(x, y, (x0, y0), (x0 + 1, y0 + 1))
    }

    /// The grey level at (x, y) from the four pixels around it, (x0, y0) the one below-left.
    #[inline(always)]
    fn bilinear(&self, x: f64, y: f64, (x0, y0): (usize, usize), (x1, y1): (usize, usize)) -> f64 {
        let (fx, fy) = (x - x0 as i64 as f64, y - y0 as i64 as f64);
        let top = self.grey_px(x0, y0) * (1.0 - fx) + self.grey_px(x1, y0) * fx;
        let bottom = self.grey_px(x0, y1) * (1.0 - fx) + self.grey_px(x1, y1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// The robust weighting of normalised residuals.
#[derive(Debug, Clone, Copy)]
pub struct Robust {
    /// Huber threshold, σ.
    pub huber: f64,
    /// Outlier threshold, σ (no weight beyond it).
    pub outlier: f64,
}

impl Robust {
    /// Weight of a residual of `z` σ (0 for an outlier).
    fn weight(&self, z: f64) -> f64 {
        let a = z.abs();
        if a > self.outlier {
            0.0
        } else if a > self.huber {
            self.huber / a
        } else {
            1.0
        }
    }
}

/// The normal equations H δ = −g and the robust cost.
#[derive(Debug, Clone, Copy)]
pub struct Normal {
    /// JᵀWJ, its upper triangle row by row (H is symmetric: [`Normal::h`] gives it whole).
    upper: [f64; 21],
    /// JᵀWr.
    pub g: Vector6<f64>,
}

impl Normal {
    /// Empty.
    pub fn zero() -> Self {
        Self {
            upper: [0.0; 21],
            g: Vector6::zeros(),
        }
    }

    /// Adds another term's normal equations.
    pub fn merge(&mut self, other: &Normal) {
        for (a, b) in self.upper.iter_mut().zip(&other.upper) {
            *a += b;
        }
        for (a, b) in self.g.iter_mut().zip(other.g.iter()) {
            *a += b;
        }
    }

    /// Adds residual `r` with Jacobian `j` and weight `w` (1/σ² times the robust weight).
    /// Each entry is (jᵢ·jₖ)·w, the operations of the whole outer product `j jᵀ w`, for the
    /// 21 entries on and above the diagonal only: the ones below are the same products (the
    /// same bits), so H is the same matrix for 63 operations a residual instead of 108.
    #[inline]
    pub fn add(&mut self, j: &Vector6<f64>, r: f64, w: f64) {
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                self.upper[k] += j[a] * j[b] * w;
                k += 1;
            }
        }
        self.g += j * (r * w);
    }

    /// Adds the pixels of one depth face of normal `n`, summed in `s` ([`FaceSums`]): the sum
    /// over them of [`Normal::add`] with j = (n × d, −n), its rotation rows left out
    /// (zero) with `translation_only`.
    pub fn add_face(&mut self, n: &Vector3<f64>, s: &FaceSums, translation_only: bool) {
        let mut h = Matrix6::zeros();
        let mut g = Vector6::zeros();
        // translation: Σ w n nᵀ, and −n Σ w r
        h.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(n * n.transpose() * s.w));
        g.fixed_rows_mut::<3>(3).copy_from(&(-n * s.wr));
        if !translation_only {
            // rotation: n × d = N d with N = [n]×, so Σ w (Nd)(Nd)ᵀ = N (Σ w d dᵀ) Nᵀ,
            // Σ w (Nd)(−n)ᵀ = −N (Σ w d) nᵀ and Σ w r N d = N Σ w r d
            let c = n.cross_matrix();
            let q = s.wdd;
            let m = Matrix3::new(q[0], q[1], q[2], q[1], q[3], q[4], q[2], q[4], q[5]);
            let wd = Vector3::from(s.wd);
            let wrd = Vector3::from(s.wrd);
            h.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(c * m * c.transpose()));
            let cross = -(c * wd) * n.transpose();
            h.fixed_view_mut::<3, 3>(0, 3).copy_from(&cross);
            g.fixed_rows_mut::<3>(0).copy_from(&(c * wrd));
        }
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                self.upper[k] += h[(a, b)];
                k += 1;
            }
        }
        self.g += g;
    }

    /// JᵀWJ.
    pub fn h(&self) -> Matrix6<f64> {
        let mut h = Matrix6::zeros();
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                h[(a, b)] = self.upper[k];
                h[(b, a)] = self.upper[k];
                k += 1;
            }
        }
        h
    }
}

/// What a term measured at one pose.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TermStats {
    /// Measurements tried: depth pixels on the model with a depth value; image edge samples
    /// searched (visible model edge points).
    pub samples: u32,
    /// Residuals within the outlier threshold.
    pub inliers: u32,
    /// Sum of the inliers' squared normalised residuals.
    pub sum_sq: f64,
    /// The depth term's only: valid depth pixels around the model's render that it does not
    /// cover ([`unexplained_depth`]), at the end of a refinement (0 before).
    pub unexplained: u32,
}

impl TermStats {
    /// RMS of the inliers' normalised residuals (0 with none).
    pub fn rms(&self) -> f64 {
        if self.inliers == 0 {
            0.0
        } else {
            (self.sum_sq / self.inliers as f64).sqrt()
        }
    }

    /// Whether the pose leaves more than `fraction` of the measured depth around it uncovered:
    /// [`Self::unexplained`] against those pixels and the ones on the model
    /// ([`Self::samples`]), the fit gate's `max_unexplained_fraction`.
    pub fn uncovered_more_than(&self, fraction: f64) -> bool {
        f64::from(self.unexplained) > fraction * f64::from(self.samples + self.unexplained)
    }

    fn count(&mut self, z: f64, robust: &Robust) {
        if z.abs() <= robust.outlier {
            self.inliers += 1;
            self.sum_sq += z * z;
        }
    }
}

fn jacobian(j_omega: Vector3<f64>, j_v: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(j_omega.x, j_omega.y, j_omega.z, j_v.x, j_v.y, j_v.z)
}

/// One face's share of the depth term, summed over its pixels. Every pixel on a face has the
/// face's normal n, so its Jacobian (n × d, −n), d = P − t with P the model's point on the
/// pixel's ray, is linear in d: the face's normal equations follow from the sums of w, w·r,
/// w·d, w·r·d and w·d·dᵀ ([`Normal::add_face`]). A pixel then costs 14 multiply-adds into
/// these instead of the 27 entries of its own outer product, and each face's sums go into H
/// once.
#[derive(Debug, Clone, Copy, Default)]
pub struct FaceSums {
    /// Σ w.
    w: f64,
    /// Σ w r.
    wr: f64,
    /// Σ w d.
    wd: [f64; 3],
    /// Σ w r d.
    wrd: [f64; 3],
    /// Σ w d dᵀ, upper triangle row by row (xx, xy, xz, yy, yz, zz).
    wdd: [f64; 6],
}

impl FaceSums {
    #[inline]
    fn add(&mut self, d: &Vector3<f64>, r: f64, w: f64) {
        self.w += w;
        self.wr += w * r;
        let (wd, wrd) = (d * w, d * (w * r));
        for i in 0..3 {
            self.wd[i] += wd[i];
            self.wrd[i] += wrd[i];
        }
        self.wdd[0] += wd.x * d.x;
        self.wdd[1] += wd.x * d.y;
        self.wdd[2] += wd.x * d.z;
        self.wdd[3] += wd.y * d.y;
        self.wdd[4] += wd.y * d.z;
        self.wdd[5] += wd.z * d.z;
    }
}

/// The depth term at the pose whose model faces (camera frame) `raster` was rendered from;
/// `translation_only` leaves rotation out of its Jacobian. `sums` holds one [`FaceSums`] per
/// face, all zero, and is left so.
#[allow(clippy::too_many_arguments)]
pub fn depth_term(
    frame: &FrameView<'_>,
    raster: &Raster,
    faces: &[[Vector3<f64>; 3]],
    normals: &[Vector3<f64>],
    t: &Vector3<f64>,
    sigma_per_m2: f64,
    robust: &Robust,
    translation_only: bool,
    sums: &mut [FaceSums],
    normal: &mut Normal,
) -> TermStats {
    let mut stats = TermStats::default();
    let [x0, x1, y0, y1] = raster.window;
    for y in y0..y1 {
        // `Pinhole::ray` from the render's tables (the same bits)
        let ray_y = raster.ray_y(y);
        for x in x0..x1 {
            let f = raster.face_at(x as i64, y as i64);
            if f == NO_FACE {
                continue;
            }
            let z = frame.depth_at(x, y) as f64;
            if z <= 0.0 {
                continue;
            }
            stats.samples += 1;
            let ray = Vector3::new(raster.ray_x(x), ray_y, 1.0);
            let p = ray * z;
            let (n, v0) = (normals[f as usize], faces[f as usize][0]);
            // the noise from the model's depth here, not the measured one: a weight that grew
            // with the measurement's own error would pull the fit towards the camera
            let zm = raster.depth_at(x, y) as f64;
            let sigma = (n.dot(&ray).abs().max(0.3) * sigma_per_m2 * zm * zm).max(1e-9);
            let r = n.dot(&(p - v0));
            // one division a pixel, not two
            let inv_sigma = 1.0 / sigma;
            let zr = r * inv_sigma;
            stats.count(zr, robust);
            let w = robust.weight(zr) * (inv_sigma * inv_sigma);
            if w > 0.0 {
                // the Jacobian at the model's point on this ray, not the measured one: one that
                // moved with the measurement's noise would correlate with the residual and bias
                // the rotation (errors in variables)
                sums[f as usize].add(&(ray * zm - t), r, w);
            }
        }
    }
    // each face's sums in face order (a fixed order: the same bits every run)
    for (s, n) in sums.iter_mut().zip(normals) {
        if s.w > 0.0 {
            normal.add_face(n, s, translation_only);
            *s = FaceSums::default();
        }
    }
    stats
}

/// The valid depth pixels in `raster`'s last window, widened by `margin` px each side, on
/// which the model drawn there has no face: measured surface the pose does not explain. The
/// background is beyond a range sensor's reach and gives no depth (as the outer contour's
/// search assumes too), so at the right pose these are only the few noisy pixels along the
/// target's border; a pose that leaves part of the target uncovered adds that part. The depth
/// term itself looks only at the model's pixels, so that a shifted or tilted pose which keeps
/// its own pixels on the surface costs it nothing.
pub fn unexplained_depth(frame: &FrameView<'_>, raster: &Raster, margin: usize) -> u32 {
    let [x0, x1, y0, y1] = raster.window;
    if x0 >= x1 || y0 >= y1 {
        return 0;
    }
    let w = raster.k.width.min(frame.depth.width as usize);
    let h = raster.k.height.min(frame.depth.height as usize);
    let (x0, x1) = (x0.saturating_sub(margin), (x1 + margin).min(w));
    let (y0, y1) = (y0.saturating_sub(margin), (y1 + margin).min(h));
    let mut n = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            if raster.face_at(x as i64, y as i64) == NO_FACE && frame.depth_at(x, y) > 0.0 {
                n += 1;
            }
        }
    }
    n
}

/// Settings of the image term for one iteration.
#[derive(Debug, Clone, Copy)]
pub struct EdgeSearch {
    /// Search range either side, px.
    pub range_px: f64,
    /// Spacing of samples along a model edge, px.
    pub step_px: f64,
    /// Smallest grey step, DN.
    pub min_contrast: f64,
    /// σ of an edge position, px.
    pub sigma_px: f64,
    /// σ of an edge position at a crease (both of the edge's faces in view), px.
    pub crease_sigma_px: f64,
    /// Most samples per iteration.
    pub max_samples: usize,
    /// Where set, the target's outer contour alone is located, in the depth map's valid
    /// pixels, instead of every edge in the grey levels.
    pub contour: Option<ContourSearch>,
}

/// The outer contour's search in the depth map's valid pixels.
#[derive(Debug, Clone, Copy)]
pub struct ContourSearch {
    /// Search range either side, RGB px.
    pub range_px: f64,
}

/// Which way from `u` along ±`n` the background is, for a sample of a model edge drawn at the
/// current pose: `Some(1.0)` along `n`, `Some(-1.0)` against it, when the model is drawn on
/// one side (by one of the edge's faces) and nothing on the other, i.e. a point of the outer
/// contour; `None` otherwise (a crease, or a silhouette in front of another part).
fn background_side(vis: &Visibility<'_>, e: &Edge, u: (f64, f64), n: (f64, f64)) -> Option<f64> {
    const AWAY_PX: f64 = 2.0;
    let at = |s: f64| vis.face_at((u.0 + s * n.0, u.1 + s * n.1));
    let ours = |f: u32| e.has_face(f);
    let (plus, minus) = (at(AWAY_PX), at(-AWAY_PX));
    match (plus == NO_FACE, minus == NO_FACE) {
        (true, false) if ours(minus) => Some(1.0),
        (false, true) if ours(plus) => Some(-1.0),
        _ => None,
    }
}

/// The outer contour near `u` (RGB px) along `out`, the unit normal towards the background, as
/// the depth map sees it: the background gives no depth (too far for the sensor), so the
/// contour is where the last valid depth pixel along the line gives way to the background.
/// Depth has holes inside the target (where its surface has too little contrast), never
/// outside, so the last valid pixel is taken, not the first invalid one. Returns the signed
/// offset along `out`, RGB px; `None` when no valid pixel lies on the line or no background is
/// seen beyond the last one within `range_px`.
fn contour_search(
    frame: &FrameView<'_>,
    u: (f64, f64),
    out: (f64, f64),
    range_px: f64,
) -> Option<f64> {
    const STEP_PX: f64 = 0.5;
    let (w, h) = (frame.rgb.width as f64, frame.rgb.height as f64);
    let (dw, dh) = (frame.depth.width as usize, frame.depth.height as usize);
    let sx = (dw.max(2) as f64 - 1.0) / (w.max(2.0) - 1.0);
    let sy = (dh.max(2) as f64 - 1.0) / (h.max(2.0) - 1.0);
    let steps = (range_px / STEP_PX).ceil() as i64;
    let valid = |s: f64| {
        let (x, y) = ((u.0 + s * out.0) * sx, (u.1 + s * out.1) * sy);
        if !(x >= -0.5 && y >= -0.5) {
            return false;
        }
        let (x, y) = ((x + 0.5) as i64 as usize, (y + 0.5) as i64 as usize);
        x < dw && y < dh && frame.depth_at(x, y) > 0.0
    };
    let last = (-steps..=steps)
        .rev()
        .map(|k| k as f64 * STEP_PX)
        .find(|s| valid(*s))?;
    // the contour lies between the last valid sample and the next, invalid one; a depth pixel
    // of background beyond it at least
    let beyond = range_px - last;
    if beyond < 1.0 / sx.min(sy) {
        return None;
    }
    Some(last + 0.5 * STEP_PX)
}

/// How a model edge is seen in the image at this pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    /// Not at all: both faces turned away, or two front faces meeting smoothly.
    No,
    /// On the silhouette: a front face beside a back face, or a front face's border.
    Silhouette,
    /// A crease between two front faces.
    Crease,
}

/// How the model edge is seen in the image at this pose ([`Seen`]).
fn edge_shows(e: &Edge, front: &[bool]) -> Seen {
    let f0 = front[e.faces[0] as usize];
    let f1 = (e.faces[1] != u32::MAX).then(|| front[e.faces[1] as usize]);
    // a double-sided sheet seen from its other side: the reversed faces are in front
    let (f0, f1) = match (f0, f1) {
        (false, Some(false)) if e.backs[0] != u32::MAX => (true, Some(true)),
        other => other,
    };
    match (f0, f1) {
        (true, None) => Seen::Silhouette,
        (f0, Some(f1)) if f0 != f1 => Seen::Silhouette,
        (true, Some(true)) if e.crease => Seen::Crease,
        _ => Seen::No,
    }
}

/// Half-length of the segment along the edge over which the grey profile is averaged, px: an
/// edge runs along the model edge, the finish's texture does not, so averaging along it keeps
/// the one and smooths the other.
const ALONG_PX: f64 = 1.5;

/// The three points whose grey levels make the profile at offset `off` along the normal `n`
/// from `u`: on the normal, and ±[`ALONG_PX`] along the edge's tangent.
#[inline(always)]
fn profile_points(u: (f64, f64), n: (f64, f64), off: f64) -> [(f64, f64); 3] {
    let (x, y) = (u.0 + off * n.0, u.1 + off * n.1);
    let (tx, ty) = (-n.1 * ALONG_PX, n.0 * ALONG_PX);
    [(x - tx, y - ty), (x, y), (x + tx, y + ty)]
}

/// Grey level at offset `off` along the normal `n` from `u`, averaged over the three
/// [`profile_points`].
fn profile(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), off: f64) -> Option<f64> {
    let [a, b, c] = profile_points(u, n, off);
    Some((frame.grey(a.0, a.1)? + frame.grey(b.0, b.1)? + frame.grey(c.0, c.1)?) / 3.0)
}

/// [`profile`] where [`profiles_inside`] holds for its offset: the same value.
#[inline(always)]
fn profile_inside(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), off: f64) -> f64 {
    let [a, b, c] = profile_points(u, n, off);
    (frame.grey_inside(a.0, a.1) + frame.grey_inside(b.0, b.1) + frame.grey_inside(c.0, c.1)) / 3.0
}

/// Whether every point [`profile`] reads for the offsets `lo` … `hi` lies where
/// [`FrameView::grey_inside`] may read it. Each coordinate of the [`profile_points`] is
/// monotonic in the offset (a product by a fixed factor, then fixed sums, each rounded
/// monotonically), so the extreme offsets bound all the others: checking their points is
/// checking every point.
fn profiles_inside(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), lo: f64, hi: f64) -> bool {
    let (w, h) = (frame.rgb.width as f64, frame.rgb.height as f64);
    [lo, hi].into_iter().all(|off| {
        profile_points(u, n, off)
            .into_iter()
            .all(|(a, b)| a >= 0.0 && b >= 0.0 && a < w - 1.0 && b < h - 1.0)
    })
}

/// `steps[k]`: the grey step |g(at(k)) − g(at(k − 1))|, `at(−1)` being `first`; `None` where
/// `grey` finds no grey level. Generic, so that the lookup is inlined and `Some` of the
/// unchecked one costs nothing.
#[inline(always)]
fn grey_steps(
    steps: &mut [f64],
    first: f64,
    at: impl Fn(usize) -> f64,
    grey: impl Fn(f64) -> Option<f64>,
) -> Option<()> {
    let mut prev = grey(first)?;
    for (k, g) in steps.iter_mut().enumerate() {
        let next = grey(at(k))?;
        *g = (next - prev).abs();
        prev = next;
    }
    Some(())
}

/// The sub-pixel offset along the normal of the grey step that best explains the model edge
/// near `u`: local maxima of the step above the contrast threshold, scored by strength and by
/// closeness (σ half the range), the best refined by a parabola. `None` when no step reaches
/// the contrast or the search leaves the image.
fn search(frame: &FrameView<'_>, u: (f64, f64), n: (f64, f64), s: &EdgeSearch) -> Option<f64> {
    let half = (s.range_px.ceil() as i64).min(31);
    // grey levels at half-integer offsets −half−½ … half+½, steps between them at −half … half
    let first = -half as f64 - 0.5;
    let mut steps = [0.0f64; 63];
    let count = (2 * half + 1) as usize;
    let at = |k: usize| -half as f64 + k as i64 as f64 + 0.5;
    if profiles_inside(frame, u, n, first, at(count - 1)) {
        // the whole line inside the image (nearly every sample): no lookup can fail
        grey_steps(&mut steps[..count], first, at, |off| {
            Some(profile_inside(frame, u, n, off))
        })?;
    } else {
        grey_steps(&mut steps[..count], first, at, |off| {
            profile(frame, u, n, off)
        })?;
    }
    let spread = (0.5 * s.range_px).max(1.0);
    let mut best: Option<(usize, f64)> = None;
    for k in 0..count {
        let g = steps[k];
        let left = if k > 0 { steps[k - 1] } else { 0.0 };
        let right = if k + 1 < count { steps[k + 1] } else { 0.0 };
        if g < s.min_contrast || g < left || g < right {
            continue;
        }
        let off = k as i64 as f64 - half as f64;
        let score = g * (-0.5 * (off / spread).powi(2)).exp();
        if best.is_none_or(|(_, b)| score > b) {
            best = Some((k, score));
        }
    }
    let (k, _) = best?;
    let mut off = k as i64 as f64 - half as f64;
    if k > 0 && k + 1 < count {
        let (a, b, c) = (steps[k - 1], steps[k], steps[k + 1]);
        let d = a - 2.0 * b + c;
        if d.abs() > 1e-12 {
            off += (0.5 * (a - c) / d).clamp(-0.5, 0.5);
        }
    }
    Some(off)
}

/// Where the image edge of a model edge is, for one sample: the signed offset, px, along the
/// model edge's image normal from the sample's projection, or `None` when none is found.
pub trait EdgeFinder {
    /// The offset for model edge `edge` (index into the model's edges) at image point `u` with
    /// unit normal `n`.
    fn find(
        &mut self,
        frame: &FrameView<'_>,
        edge: usize,
        u: (f64, f64),
        n: (f64, f64),
        s: &EdgeSearch,
    ) -> Option<f64>;
}

/// The flight edge finder: the moving-edge search in the image's grey levels ([`search`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct GreySearch;

impl EdgeFinder for GreySearch {
    fn find(
        &mut self,
        frame: &FrameView<'_>,
        _edge: usize,
        u: (f64, f64),
        n: (f64, f64),
        s: &EdgeSearch,
    ) -> Option<f64> {
        search(frame, u, n, s)
    }
}

/// Which model face each image point sees: a z-buffer of the model at the current pose, at
/// the image's resolution or a coarser one (the depth map's), with the scale from image pixels
/// to its pixels.
#[derive(Debug, Clone, Copy)]
pub struct Visibility<'a> {
    /// The z-buffer.
    pub raster: &'a Raster,
    /// Its pixels per image pixel, x and y (1 at the image's resolution, 0.5 at half).
    pub scale: (f64, f64),
}

impl Visibility<'_> {
    /// The face drawn at image point `u` (the nearest pixel of the z-buffer).
    fn face_at(&self, u: (f64, f64)) -> u32 {
        self.raster
            .face_at(nearest(u.0 * self.scale.0), nearest(u.1 * self.scale.1))
    }

    /// Whether a face for which `ours` holds is drawn within an image pixel of `u` (in the
    /// z-buffer's pixels covering ±1 image pixel about it).
    fn near(&self, u: (f64, f64), ours: impl Fn(u32) -> bool) -> bool {
        let (sx, sy) = self.scale;
        let (x0, x1) = (nearest((u.0 - 1.0) * sx), nearest((u.0 + 1.0) * sx));
        let (y0, y1) = (nearest((u.1 - 1.0) * sy), nearest((u.1 + 1.0) * sy));
        (y0..=y1).any(|y| {
            (x0..=x1).any(|x| {
                let f = self.raster.face_at(x, y);
                f != NO_FACE && ours(f)
            })
        })
    }
}

/// Most samples taken along one model edge.
const PER_EDGE: usize = 48;

/// One image edge point found for a model edge sample.
#[derive(Clone, Copy, Default)]
struct Found {
    p: Vector3<f64>,
    off: f64,
    /// σ of its position, px.
    sigma: f64,
}

/// The image term at the pose of the model edges' camera-frame end points `ends` (the same
/// order as `edges`), with visibility from `vis` (rendered at the same pose); `finder`
/// locates the image edges ([`GreySearch`] in flight).
///
/// The points found along one model edge must agree: a true image edge gives offsets that vary
/// smoothly along it, texture gives scattered ones. Points further than a pixel (or two median
/// absolute deviations) from their edge's median offset are dropped, and an edge where fewer
/// than half agree is dropped whole.
#[allow(clippy::too_many_arguments)]
pub fn image_term(
    frame: &FrameView<'_>,
    vis: &Visibility<'_>,
    edges: &[Edge],
    ends: &[[Vector3<f64>; 2]],
    front: &[bool],
    t: &Vector3<f64>,
    search_cfg: &EdgeSearch,
    robust: &Robust,
    finder: &mut dyn EdgeFinder,
    normal: &mut Normal,
) -> TermStats {
    let k = &frame.k;
    let mut stats = TermStats::default();
    let mut samples = 0usize;
    let mut found = [Found::default(); PER_EDGE];
    let mut offs = [0.0f64; PER_EDGE];
    for (index, (e, [a, b])) in edges.iter().zip(ends).enumerate() {
        let seen = edge_shows(e, front);
        if a.z < 0.05 || b.z < 0.05 || seen == Seen::No {
            continue;
        }
        // a crease's grey step is less sure than a silhouette's against the background: the
        // faces' texture and shading beside it
        let edge_sigma = match seen {
            Seen::Crease => search_cfg.crease_sigma_px,
            _ => search_cfg.sigma_px,
        };
        let (pa, pb) = (k.project(a), k.project(b));
        let (dx, dy) = (pb.0 - pa.0, pb.1 - pa.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 2.0 * search_cfg.step_px {
            continue;
        }
        let n = (-dy / len, dx / len);
        let count = ((len / search_cfg.step_px).floor() as usize).min(PER_EDGE);
        let mut m = 0;
        for i in 0..count {
            if samples >= search_cfg.max_samples {
                break;
            }
            let s = (i as f64 + 0.5) / count as f64;
            let p = a + (b - a) * s;
            let u = k.project(&p);
            // visible: one of the edge's faces is drawn next to it
            let seen = vis.near(u, |f| e.has_face(f));
            if !seen {
                continue;
            }
            let hit = match search_cfg.contour {
                // the outer contour alone, in the depth map: the other edges (creases,
                // silhouettes in front of other parts) would be found in the grey levels, with
                // the clutter a wide search meets there
                Some(c) => {
                    let Some(side) = background_side(vis, e, u, n) else {
                        continue;
                    };
                    samples += 1;
                    // a depth pixel's width, in RGB px, is the contour's position noise
                    contour_search(frame, u, (side * n.0, side * n.1), c.range_px)
                        .map(|off| (side * off, depth_pixel_px(frame)))
                }
                None => {
                    samples += 1;
                    finder
                        .find(frame, index, u, n, search_cfg)
                        .map(|off| (off, edge_sigma))
                }
            };
            if let Some((off, sigma)) = hit {
                found[m] = Found { p, off, sigma };
                offs[m] = off;
                m += 1;
            }
        }
        if m < 3 {
            continue;
        }
        let med = median(&mut offs[..m]);
        for (o, f) in offs[..m].iter_mut().zip(&found[..m]) {
            *o = (f.off - med).abs();
        }
        let mad = median(&mut offs[..m]);
        let tol = (2.0 * mad).max(1.0);
        let agree = found[..m]
            .iter()
            .filter(|f| (f.off - med).abs() <= tol)
            .count();
        if 2 * agree < m {
            continue;
        }
        for f in found[..m].iter().filter(|f| (f.off - med).abs() <= tol) {
            let (p, r) = (f.p, -f.off);
            let zr = r / f.sigma;
            stats.count(zr, robust);
            let w = robust.weight(zr) / (f.sigma * f.sigma);
            if w <= 0.0 {
                continue;
            }
            // d(n·π(P))/dP, then P moves by ω × (P − t) + v
            let w3 = Vector3::new(
                n.0 * k.fx / p.z,
                n.1 * k.fy / p.z,
                -(n.0 * k.fx * p.x + n.1 * k.fy * p.y) / (p.z * p.z),
            );
            normal.add(&jacobian((p - t).cross(&w3), w3), r, w);
        }
    }
    stats.samples = samples as u32;
    stats
}

/// Width of a depth pixel in RGB px (the larger of the two axes').
pub(crate) fn depth_pixel_px(frame: &FrameView<'_>) -> f64 {
    let ratio = |rgb: u32, depth: u32| (rgb.max(2) as f64 - 1.0) / (depth.max(2) as f64 - 1.0);
    ratio(frame.rgb.width, frame.depth.width).max(ratio(frame.rgb.height, frame.depth.height))
}

/// Median of `v` (reordered in place; the upper one of an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    v[v.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face's pixels summed in [`FaceSums`] give the normal equations of each pixel's own
    /// outer product (to rounding), with and without the rotation rows.
    #[test]
    fn a_face_s_sums_give_the_normal_equations_of_its_pixels() {
        let n = Vector3::new(0.3, -0.5, -0.8).normalize();
        for translation_only in [false, true] {
            let (mut each, mut summed) = (Normal::zero(), Normal::zero());
            let mut sums = FaceSums::default();
            let mut state = 12345u64;
            let mut next = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            for _ in 0..200 {
                let d = Vector3::new(next() * 0.3, next() * 0.3, next() * 0.1);
                let (r, w) = (next() * 0.02, 1000.0 * (1.0 + next()));
                let j_omega = if translation_only {
                    Vector3::zeros()
                } else {
                    n.cross(&d)
                };
                each.add(&jacobian(j_omega, -n), r, w);
                sums.add(&d, r, w);
            }
            summed.add_face(&n, &sums, translation_only);
            let (a, b) = (each.h(), summed.h());
            let scale = a.norm();
            assert!((a - b).norm() < 1e-12 * scale, "H {a} vs {b}");
            assert!((each.g - summed.g).norm() < 1e-12 * each.g.norm().max(1e-300));
            if translation_only {
                assert_eq!(b.fixed_view::<3, 3>(0, 0).norm(), 0.0);
            }
        }
    }

    /// On a line the check finds inside the image, every checked lookup succeeds and the
    /// unchecked ones give its bits; random lines, on both sides of the check.
    #[test]
    fn a_line_inside_the_image_reads_the_same_grey_levels_unchecked() {
        let layout = nav_ipc::FrameLayout::new(61, 41, 31, 21).unwrap();
        let header = layout.header(0, 0, [100.0, 100.0, 30.0, 20.0], 0);
        let mut payload = vec![0u8; layout.payload_len as usize];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for b in payload[..header.rgb.stride as usize * 41].iter_mut() {
            *b = next() as u8;
        }
        let frame = FrameView::new(&header, &payload);
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..2000 {
            let u = (
                (next() % 6100) as f64 / 100.0 - 0.5,
                (next() % 4100) as f64 / 100.0 - 0.5,
            );
            let a = (next() % 6283) as f64 / 1000.0;
            let n = (a.cos(), a.sin());
            let half = (next() % 8) as f64;
            let (lo, hi) = (-half - 0.5, half + 0.5);
            let offs = (0..=2 * half as usize + 1).map(|k| lo + k as f64);
            if profiles_inside(&frame, u, n, lo, hi) {
                inside += 1;
                for off in offs {
                    let checked = profile(&frame, u, n, off).expect("inside the image");
                    assert_eq!(
                        profile_inside(&frame, u, n, off).to_bits(),
                        checked.to_bits()
                    );
                }
            } else {
                outside += 1;
            }
        }
        assert!(
            inside > 200 && outside > 200,
            "{inside} inside, {outside} outside"
        );
        // the last column is outside the unchecked lookup's domain (it has no right neighbour)
        let along_x = |x: f64| profiles_inside(&frame, (x, 20.0), (1.0, 0.0), -0.5, 0.5);
        assert!(!along_x(59.5) && along_x(58.5));
    }

    /// A double-sided sheet (each triangle drawn again reversed, as the mock-up's dish is): its
    /// edges show as they would on a sheet seen from either side, a flat one's inner edge not
    /// at all (it showed as a silhouette, as the sheet's front and back faces were its two
    /// faces), its border as a silhouette, a fold beyond the crease angle as a crease.
    #[test]
    fn a_double_sided_sheet_shows_its_border_and_its_folds_only_from_either_side() {
        use super::super::model::TargetModel;
        // a square of two triangles, flat (z = 0) or folded along its diagonal (z = 1 at two
        // opposite corners: the halves meet at about 110°)
        for fold in [0.0, 1.0] {
            let v = [
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(1.0, 0.0, fold),
                Vector3::new(1.0, 1.0, 0.0),
                Vector3::new(0.0, 1.0, fold),
            ];
            let tris = [[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]];
            let m = TargetModel::from_mesh(&v, &tris, 25.0).unwrap();
            assert_eq!(m.edges.len(), 5);
            for eye in [Vector3::new(0.3, 0.6, 5.0), Vector3::new(0.6, 0.3, -5.0)] {
                let front: Vec<bool> = m
                    .faces
                    .iter()
                    .zip(&m.normals)
                    .map(|(f, n)| n.dot(&(f[0] - eye)) < 0.0)
                    .collect();
                for e in &m.edges {
                    let diagonal = (e.a - e.b).xy().norm() > 1.2;
                    let expected = match (diagonal, fold > 0.0) {
                        (false, _) => Seen::Silhouette,
                        (true, false) => Seen::No,
                        (true, true) => Seen::Crease,
                    };
                    assert_eq!(
                        edge_shows(e, &front),
                        expected,
                        "fold {fold} eye {eye} {e:?}"
                    );
                }
            }
        }
    }
}
