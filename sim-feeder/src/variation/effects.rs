//! The per-frame effects of a [`Sample`] on the renderer's buffers (the scene-level ones are
//! [`super::scene`]'s). Per frame, in
//! the order light meets them: motion blur over the exposure, lens distortion, defocus, bloom,
//! stray light and vignetting on the linear image; the true camera (miscalibration) for both
//! rasterisations and the RGB-depth offset for the depth one; the plenoptic errors on the depth
//! map ([`DepthEffects`]). Every effect is absent from a nominal sample, so a nominal render runs
//! the renderer's own code and gives its bytes.

use nalgebra::Vector3;

use super::Sample;
use crate::camera::Intrinsics;
use crate::rng::{derive_seed, fast_normal, mix64, unit_f32};

/// The camera the scene is really seen through: the declared one with the sample's focal and
/// principal point errors (the same relative focal error for the depth camera, which shares the
/// lens; its principal point moves by the same fraction of its size).
pub(crate) fn true_intrinsics(s: &Sample, k: &Intrinsics, rgb: &Intrinsics) -> Intrinsics {
    let mut t = *k;
    if let Some(e) = s.get("calibration.focal_error") {
        t.fx *= 1.0 + e;
        t.fy *= 1.0 + e;
    }
    if let Some([dx, dy, _]) = s.axes("calibration.principal_point_px") {
        t.cx += dx * k.width as f64 / rgb.width as f64;
        t.cy += dy * k.height as f64 / rgb.height as f64;
    }
    t
}

/// The depth camera's offset from the RGB camera (m, camera frame), when the sample has one.
pub(crate) fn depth_offset(s: &Sample) -> Option<Vector3<f64>> {
    s.axes("calibration.depth_offset_m").map(Vector3::from)
}

/// The relative motion of the target over one frame: its origin's velocity (m/s) in the camera
/// frame. Motion blur takes the image motion of the target's origin over the exposure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMotion {
    /// Target origin, camera frame, m.
    pub position: Vector3<f64>,
    /// Its velocity, camera frame, m/s.
    pub velocity: Vector3<f64>,
}

impl FrameMotion {
    /// The motion at sample `index` of a trajectory: its position, and the velocity by central
    /// difference (one-sided at the ends; zero over no time).
    pub(crate) fn at(samples: &[crate::trajectory::TrajectorySample], index: usize) -> Self {
        let (a, b) = (index.saturating_sub(1), (index + 1).min(samples.len() - 1));
        let dt = samples[b].t_s - samples[a].t_s;
        Self {
            position: samples[index].pose.translation,
            velocity: if dt > 0.0 {
                (samples[b].pose.translation - samples[a].pose.translation) / dt
            } else {
                Vector3::zeros()
            },
        }
    }
}

/// Brown-Conrady distortion of normalised coordinates, when the sample has any.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Distortion {
    k: [f64; 3],
    p: [f64; 2],
}

impl Distortion {
    pub(crate) fn of(s: &Sample) -> Option<Self> {
        let keys = [
            "optics.k1",
            "optics.k2",
            "optics.k3",
            "optics.p1",
            "optics.p2",
        ];
        if keys.iter().all(|k| s.get(k).is_none()) {
            return None;
        }
        let g = |k: &str| s.get(k).unwrap_or(0.0);
        Some(Self {
            k: [g(keys[0]), g(keys[1]), g(keys[2])],
            p: [g(keys[3]), g(keys[4])],
        })
    }

    /// Ideal (x, y) → distorted (the model; the renderer needs only [`Self::invert`]).
    #[cfg(test)]
    pub(crate) fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k[0] + r2 * (self.k[1] + r2 * self.k[2]));
        let [p1, p2] = self.p;
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Distorted (x, y) → ideal, by fixed-point iteration (converges for the distortions of a
    /// real lens inside its field).
    pub(crate) fn invert(&self, xd: f64, yd: f64) -> (f64, f64) {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (self.k[0] + r2 * (self.k[1] + r2 * self.k[2]));
            let [p1, p2] = self.p;
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            (x, y) = ((xd - dx) / radial, (yd - dy) / radial);
        }
        (x, y)
    }

    /// For each output pixel of `k`, the ideal pixel it sees (row-major).
    pub(crate) fn source_map(&self, k: &Intrinsics) -> Vec<(f64, f64)> {
        let mut m = Vec::with_capacity(k.pixels());
        for v in 0..k.height {
            for u in 0..k.width {
                let (x, y) = self.invert((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy);
                m.push((k.fx * x + k.cx, k.fy * y + k.cy));
            }
        }
        m
    }
}

/// A distortion's source map, kept while the distortion and camera stay the same (a run's
/// frames share one; a dataset's frames each draw their own).
#[derive(Debug, Clone, Default)]
pub(crate) struct SourceMaps {
    key: Option<(Distortion, Intrinsics)>,
    map: Vec<(f64, f64)>,
}

impl SourceMaps {
    /// The map of `d` through camera `k`, made only when either changed.
    pub(crate) fn get(&mut self, d: &Distortion, k: &Intrinsics) -> &[(f64, f64)] {
        if self.key != Some((*d, *k)) {
            self.map = d.source_map(k);
            self.key = Some((*d, *k));
        }
        &self.map
    }
}

/// `img` (w × h) sampled bilinearly at (x, y), edges clamped.
fn bilinear(img: &[[f32; 3]], w: usize, h: usize, x: f64, y: f64) -> [f32; 3] {
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let at = |xx: usize, yy: usize| img[yy * w + xx];
    let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
    let mut out = [0.0; 3];
    for ch in 0..3 {
        let top = a[ch] + (b[ch] - a[ch]) * fx;
        let bottom = c[ch] + (d[ch] - c[ch]) * fx;
        out[ch] = top + (bottom - top) * fy;
    }
    out
}

/// Resamples the linear image through a distortion's source map (bilinear).
pub(crate) fn distort_rgb(
    src: &[[f32; 3]],
    dst: &mut [[f32; 3]],
    k: &Intrinsics,
    map: &[(f64, f64)],
) {
    let (w, h) = (k.width as usize, k.height as usize);
    for (out, &(x, y)) in dst.iter_mut().zip(map) {
        *out = bilinear(src, w, h, x, y);
    }
}

/// Resamples a depth map through a distortion's source map (nearest: depth is not blended
/// across edges here; the plenoptic profile's mixed pixels are their own effect).
pub(crate) fn distort_depth(src: &[f32], dst: &mut [f32], k: &Intrinsics, map: &[(f64, f64)]) {
    let (w, h) = (k.width as i64, k.height as i64);
    for (out, &(x, y)) in dst.iter_mut().zip(map) {
        let (u, v) = (x.round() as i64, y.round() as i64);
        *out = if (0..w).contains(&u) && (0..h).contains(&v) {
            src[(v * w + u) as usize]
        } else {
            nav_msgs::NAV_DEPTH_INVALID
        };
    }
}

/// Motion blur: the image averaged along the target's image motion over the exposure
/// (`exposure_s`), centred on the frame's time.
pub(crate) fn motion_blur(
    src: &[[f32; 3]],
    dst: &mut [[f32; 3]],
    k: &Intrinsics,
    motion: &FrameMotion,
    exposure_s: f64,
) -> bool {
    let p = motion.position;
    let q = p + motion.velocity * exposure_s;
    let (Some(a), Some(b)) = (k.project(&p), k.project(&q)) else {
        return false;
    };
    let (du, dv) = (b.0 - a.0, b.1 - a.1);
    let len = (du * du + dv * dv).sqrt();
    if len < 0.05 {
        return false;
    }
    let n = (len.ceil() as usize * 2 + 1).min(129);
    let (w, h) = (k.width as usize, k.height as usize);
    for v in 0..h {
        for u in 0..w {
            let mut acc = [0.0f32; 3];
            for i in 0..n {
                let s = i as f64 / (n - 1) as f64 - 0.5;
                let c = bilinear(src, w, h, u as f64 + s * du, v as f64 + s * dv);
                for ch in 0..3 {
                    acc[ch] += c[ch];
                }
            }
            dst[v * w + u] = acc.map(|x| x / n as f32);
        }
    }
    true
}

/// Saturation bloom: a share `amount` of the light above full scale spreads with a Gaussian of
/// `sigma` pixels (energy kept).
pub(crate) fn bloom(
    img: &mut [[f32; 3]],
    scratch: &mut [[f32; 3]],
    k: &Intrinsics,
    amount: f32,
    sigma: f32,
) {
    let excess: Vec<[f32; 3]> = img.iter().map(|c| c.map(|x| (x - 1.0).max(0.0))).collect();
    if excess.iter().all(|c| c.iter().all(|&x| x == 0.0)) {
        return;
    }
    let mut spread = excess.clone();
    gaussian(&mut spread, scratch, k, sigma);
    for ((c, e), s) in img.iter_mut().zip(&excess).zip(&spread) {
        for ch in 0..3 {
            c[ch] += amount * (s[ch] - e[ch]);
        }
    }
}

/// Separable Gaussian blur of σ pixels in place (edges clamped).
pub(crate) fn gaussian(img: &mut [[f32; 3]], scratch: &mut [[f32; 3]], k: &Intrinsics, sigma: f32) {
    let radius = (3.0 * sigma).ceil().max(1.0) as i64;
    let weights: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f32 = weights.iter().sum();
    let (w, h) = (k.width as i64, k.height as i64);
    for pass in 0..2 {
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0.0f32; 3];
                for (i, wt) in weights.iter().enumerate() {
                    let o = i as i64 - radius;
                    let (sx, sy) = if pass == 0 {
                        ((x + o).clamp(0, w - 1), y)
                    } else {
                        (x, (y + o).clamp(0, h - 1))
                    };
                    let s = if pass == 0 {
                        img[(sy * w + sx) as usize]
                    } else {
                        scratch[(sy * w + sx) as usize]
                    };
                    for c in 0..3 {
                        acc[c] += wt * s[c];
                    }
                }
                let out = acc.map(|a| a / norm);
                if pass == 0 {
                    scratch[(y * w + x) as usize] = out;
                } else {
                    img[(y * w + x) as usize] = out;
                }
            }
        }
    }
}

/// Stray light from a sun near the field of view: a veil that falls off with the distance from
/// the sun's image point, `amount` of full scale at the nearest image edge when the sun is just
/// outside the field, weaker the farther off it is (e-folding 10° beyond the field's corner). A
/// sun behind the camera's hemisphere gives none.
pub(crate) fn flare(img: &mut [[f32; 3]], k: &Intrinsics, sun: &Vector3<f64>, amount: f32) {
    if sun.z <= 1e-3 || amount <= 0.0 {
        return;
    }
    let off = sun.z.clamp(-1.0, 1.0).acos().to_degrees();
    let corner = (((k.width as f64 / 2.0 / k.fx).powi(2) + (k.height as f64 / 2.0 / k.fy).powi(2))
        .sqrt())
    .atan()
    .to_degrees();
    let strength = amount as f64 * (-(off - corner).max(0.0) / 10.0).exp();
    let (su, sv) = k.project(sun).expect("in front");
    let (w, h) = (k.width as usize, k.height as usize);
    // distance from the sun's image point to the nearest image point
    let (nu, nv) = (su.clamp(0.0, (w - 1) as f64), sv.clamp(0.0, (h - 1) as f64));
    let d_edge = ((su - nu).powi(2) + (sv - nv).powi(2)).sqrt();
    let d0 = (w.max(h) as f64) / 3.0;
    for v in 0..h {
        for u in 0..w {
            let d = ((u as f64 - su).powi(2) + (v as f64 - sv).powi(2)).sqrt();
            let g = strength * ((d0 + d_edge) / (d0 + d)).powi(2);
            let c = &mut img[v * w + u];
            // a warm veil: the sun through glass
            c[0] += g as f32;
            c[1] += 0.95 * g as f32;
            c[2] += 0.85 * g as f32;
        }
    }
}

/// Vignetting: the light falls off quadratically with the radius, by `amount` at the corners.
pub(crate) fn vignette(img: &mut [[f32; 3]], k: &Intrinsics, amount: f32) {
    let (w, h) = (k.width as usize, k.height as usize);
    let r2max = k.cx.max(w as f64 - 1.0 - k.cx).powi(2) + k.cy.max(h as f64 - 1.0 - k.cy).powi(2);
    for v in 0..h {
        for u in 0..w {
            let r2 = ((u as f64 - k.cx).powi(2) + (v as f64 - k.cy).powi(2)) / r2max;
            let g = 1.0 - amount * r2.min(1.0) as f32;
            for c in &mut img[v * w + u] {
                *c *= g;
            }
        }
    }
}

/// The plenoptic depth errors of a sample (`None`: the nominal depth model alone).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DepthEffects {
    flying: f32,
    band: i64,
    tail_m: f32,
    spurious: f32,
    spurious_sigma: f32,
    bias_per_m2: f32,
    scale: f32,
    /// 1/z of the far plane, the step in 1/z, the number of steps, near and far, m.
    planes: Option<(f32, f32, f32, f32, f32)>,
}

impl DepthEffects {
    pub(crate) fn of(s: &Sample) -> Option<Self> {
        let keys = [
            "depth.flying_pixels",
            "depth.spurious",
            "depth.bias_per_m2",
            "depth.planes",
            "calibration.depth_scale",
        ];
        if keys.iter().all(|k| s.get(k).is_none()) {
            return None;
        }
        let planes = s.get("depth.planes").map(|n| {
            let near = s.get("depth.planes_near_m").unwrap_or(0.5) as f32;
            let far = s.get("depth.planes_far_m").unwrap_or(10.0) as f32;
            let n = n.round() as f32;
            (1.0 / far, (1.0 / near - 1.0 / far) / n, n, near, far)
        });
        Some(Self {
            flying: s.get("depth.flying_pixels").unwrap_or(0.0) as f32,
            band: s.get("depth.flying_band_px").unwrap_or(1.0).round() as i64,
            tail_m: s.get("depth.flying_tail_m").unwrap_or(0.3) as f32,
            spurious: s.get("depth.spurious").unwrap_or(0.0) as f32,
            spurious_sigma: s.get("depth.spurious_sigma_rel").unwrap_or(0.1) as f32,
            bias_per_m2: s.get("depth.bias_per_m2").unwrap_or(0.0) as f32,
            scale: 1.0 + s.get("calibration.depth_scale").unwrap_or(0.0) as f32,
            planes,
        })
    }

    /// A mixed (flying) value for pixel `idx` of a `w` × `h` map whose true ranges are `z`
    /// (infinite where nothing is hit), or `None` when it is not near an edge or not chosen.
    /// `true_z` is its own range (infinite for a background pixel).
    pub(crate) fn flying_value(
        &self,
        z: &[f64],
        w: usize,
        h: usize,
        idx: usize,
        seed: u64,
    ) -> Option<f32> {
        if self.flying <= 0.0 {
            return None;
        }
        let (i, j) = ((idx % w) as i64, (idx / w) as i64);
        let own = z[idx];
        let (mut near, mut far) = (own, own);
        for dj in -self.band..=self.band {
            for di in -self.band..=self.band {
                let (x, y) = (i + di, j + dj);
                if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                    continue;
                }
                let n = z[y as usize * w + x as usize];
                near = near.min(n);
                far = far.max(n);
            }
        }
        if !near.is_finite() {
            return None; // nothing of the target around
        }
        let far = if far.is_finite() {
            far
        } else {
            near + self.tail_m as f64
        };
        if far - near < 0.02 * near {
            return None; // not an edge
        }
        let bits = mix64(derive_seed(seed, idx as u64));
        // a background pixel flies half as often as one on the target
        let p = if own.is_finite() {
            self.flying
        } else {
            0.5 * self.flying
        };
        if unit_f32(bits) >= p {
            return None;
        }
        let u = unit_f32(mix64(bits ^ 0x5EED)) as f64;
        Some((near + u * (far - near)) as f32)
    }

    /// A false depth for a texture-less pixel at true range `z`, or `None` (it stays a hole).
    pub(crate) fn spurious_value(&self, z: f32, bits: u64) -> Option<f32> {
        if unit_f32(bits) >= self.spurious {
            return None;
        }
        Some(z * (1.0 + self.spurious_sigma * fast_normal(mix64(bits ^ 0xFA15E))))
    }

    /// Bias, scale error and quantisation applied to a measured range.
    pub(crate) fn finish(&self, d: f32, z_true: f32) -> f32 {
        let mut d = (d + self.bias_per_m2 * z_true * z_true) * self.scale;
        if let Some((inv_far, step, n, near, far)) = self.planes {
            // the nearest plane in 1/z; beyond the planes, the last one
            let q = ((1.0 / d.max(1e-3) - inv_far) / step).round().clamp(0.0, n);
            d = (1.0 / (inv_far + q * step)).clamp(near, far);
        }
        d
    }
}
