//! Deterministic software renderer: RGB image and plenoptic-like depth map of a target.
//!
//! Per frame:
//! 1. visibility: every front-facing triangle is rasterised into a z-buffer that keeps, per
//!    pixel, the nearest triangle and its perspective-correct barycentric coordinates (so the
//!    surface point, normal and texture are exact, not screen-space interpolations);
//! 2. shading: Lambert + Blinn–Phong from the sun, a small ambient term, the material's texture;
//!    background pixels take black or the Earth (the `background` module);
//! 3. optics and sensor: optional Gaussian blur, then shot + read noise in electrons, a 12-bit
//!    ADC and a gamma curve to 8 bits;
//! 4. depth: the same geometry rasterised at the depth resolution; the true range along +Z gets
//!    a plenoptic-like error (σ = k·z²) and is dropped where the light field has too little
//!    texture to match (local contrast in the clean image), as a plenoptic camera drops it.
//!    Background pixels are [`nav_msgs::NAV_DEPTH_INVALID`].
//!
//! The same scene, pose, time and frame index give the same bytes: noise comes from a
//! counter-based hash of (scene seed, frame index, pixel), never from a shared stream, so frames
//! can be rendered in any order or in parallel.

use nalgebra::{Vector2, Vector3};
use nav_geometry::grid_scale;

use crate::background::Background;
use crate::camera::{CameraModel, Intrinsics};
use crate::mesh::Mesh;
use crate::pose::Pose;
use crate::rng::{derive_seed, fast_normal, mix64, unit_f32};
use crate::texture::pattern_gain;
use crate::variation::Sample;
use crate::variation::effects::{self, DepthEffects, Distortion, FrameMotion, SourceMaps};

/// Sun and fill light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lighting {
    /// Unit vector towards the sun, camera frame.
    pub sun_dir: Vector3<f64>,
    /// Sun irradiance; 1.0 puts a white face at normal incidence near full scale.
    pub irradiance: f32,
    /// Ambient (Earth-shine and scatter) as a fraction of the sun.
    pub ambient: f32,
}

/// Optics and image sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SensorModel {
    /// Add shot and read noise.
    pub noise: bool,
    /// Electrons at full scale.
    pub full_well_e: f32,
    /// Read noise, electrons RMS.
    pub read_noise_e: f32,
    /// Gaussian blur σ, pixels (0 for none).
    pub blur_sigma_px: f32,
    /// Analogue gain: digital numbers per electron against nominal (1).
    pub gain: f32,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            noise: true,
            full_well_e: 10_000.0,
            read_noise_e: 12.0,
            blur_sigma_px: 0.0,
            gain: 1.0,
        }
    }
}

/// Plenoptic-like depth error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DepthModel {
    /// Add range noise.
    pub noise: bool,
    /// σ of the range error per squared metre: σ(z) = k · z² (m).
    pub sigma_per_m2: f32,
    /// Drop depth where the local contrast is too weak.
    pub holes: bool,
    /// Local relative contrast below which depth is always dropped.
    pub contrast_low: f32,
    /// Local relative contrast above which depth is always kept.
    pub contrast_high: f32,
}

impl Default for DepthModel {
    fn default() -> Self {
        Self {
            noise: true,
            sigma_per_m2: 0.005,
            holes: true,
            contrast_low: 0.015,
            contrast_high: 0.06,
        }
    }
}

/// Everything that stays fixed over a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Target model (shared: scenes are cloned per worker thread).
    pub(crate) mesh: std::sync::Arc<Mesh>,
    /// Camera.
    pub camera: CameraModel,
    /// Light.
    pub(crate) lighting: Lighting,
    /// What is behind the target.
    pub(crate) background: Background,
    /// Image sensor.
    pub(crate) sensor: SensorModel,
    /// Depth error model.
    pub(crate) depth: DepthModel,
    /// Seed of the sensor noise.
    pub(crate) seed: u64,
    /// The variation drawn for this scene ([`crate::variation`]; empty: nominal).
    pub(crate) variation: Sample,
}

const NO_TRI: u32 = u32::MAX;
const NEAR_M: f64 = 0.05;
const EARTH_GRID: usize = 4;

/// Per-pixel result of the visibility pass.
#[derive(Debug, Clone)]
struct VisBuffer {
    width: usize,
    height: usize,
    z: Vec<f64>,
    tri: Vec<u32>,
    bary: Vec<[f64; 2]>,
}

impl VisBuffer {
    fn new(k: &Intrinsics) -> Self {
        let n = k.pixels();
        Self {
            width: k.width as usize,
            height: k.height as usize,
            z: vec![f64::INFINITY; n],
            tri: vec![NO_TRI; n],
            bary: vec![[0.0; 2]; n],
        }
    }

    fn clear(&mut self) {
        self.z.fill(f64::INFINITY);
        self.tri.fill(NO_TRI);
    }

    /// Rasterises the camera-frame triangles with intrinsics `k`.
    fn rasterise(&mut self, tris: &[CamTri], k: &Intrinsics) {
        self.clear();
        let (w, h) = (self.width as i64, self.height as i64);
        for (index, t) in tris.iter().enumerate() {
            let s =
                t.p.map(|p| (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy));
            let area = edge(s[0], s[1], s[2]);
            if area.abs() < 1e-12 {
                continue;
            }
            let inv_area = 1.0 / area;
            let umin = s
                .iter()
                .map(|p| p.0)
                .fold(f64::INFINITY, f64::min)
                .ceil()
                .max(0.0) as i64;
            let umax = s
                .iter()
                .map(|p| p.0)
                .fold(f64::NEG_INFINITY, f64::max)
                .floor()
                .min((w - 1) as f64) as i64;
            let vmin = s
                .iter()
                .map(|p| p.1)
                .fold(f64::INFINITY, f64::min)
                .ceil()
                .max(0.0) as i64;
            let vmax = s
                .iter()
                .map(|p| p.1)
                .fold(f64::NEG_INFINITY, f64::max)
                .floor()
                .min((h - 1) as f64) as i64;
            if umin > umax || vmin > vmax {
                continue;
            }
            let inv_z = t.p.map(|p| 1.0 / p.z);
            for v in vmin..=vmax {
                let row = v as usize * self.width;
                for u in umin..=umax {
                    let q = (u as f64, v as f64);
                    let w0 = edge(s[1], s[2], q) * inv_area;
                    let w1 = edge(s[2], s[0], q) * inv_area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                        continue;
                    }
                    let iz = w0 * inv_z[0] + w1 * inv_z[1] + w2 * inv_z[2];
                    let z = 1.0 / iz;
                    let idx = row + u as usize;
                    if z < self.z[idx] {
                        self.z[idx] = z;
                        self.tri[idx] = index as u32;
                        self.bary[idx] = [w1 * inv_z[1] * z, w2 * inv_z[2] * z];
                    }
                }
            }
        }
    }
}

#[inline]
fn edge(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// A front-facing triangle in the camera frame.
#[derive(Debug, Clone, Copy)]
struct CamTri {
    p: [Vector3<f64>; 3],
    n: [Vector3<f64>; 3],
    uv: [Vector2<f64>; 3],
    material: u16,
}

/// Renders frames of one camera, reusing its buffers from frame to frame.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: CameraModel,
    rgb_vis: VisBuffer,
    depth_vis: VisBuffer,
    tris: Vec<CamTri>,
    linear: Vec<[f32; 3]>,
    scratch: Vec<[f32; 3]>,
    luminance: Vec<f32>,
    earth: Vec<[f32; 3]>,
    gamma: Vec<u8>,
    /// RGB pixels per depth pixel along x and y (the depth map covers the RGB field).
    depth_to_rgb: (f64, f64),
    /// A variation's lens distortion: the source maps of the RGB and depth cameras, and the
    /// ideal depth map it is resampled from.
    rgb_map: SourceMaps,
    depth_map: SourceMaps,
    ideal_depth: Vec<f32>,
}

impl Renderer {
    /// A renderer for `camera` with all buffers allocated.
    pub fn new(camera: CameraModel) -> Self {
        let n = camera.rgb.pixels();
        let gw = camera.rgb.width as usize / EARTH_GRID + 2;
        let gh = camera.rgb.height as usize / EARTH_GRID + 2;
        Self {
            camera,
            rgb_vis: VisBuffer::new(&camera.rgb),
            depth_vis: VisBuffer::new(&camera.depth),
            tris: Vec::new(),
            linear: vec![[0.0; 3]; n],
            scratch: vec![[0.0; 3]; n],
            luminance: vec![0.0; n],
            earth: vec![[0.0; 3]; gw * gh],
            depth_to_rgb: (
                grid_scale(camera.rgb.width as usize, camera.depth.width as usize),
                grid_scale(camera.rgb.height as usize, camera.depth.height as usize),
            ),
            rgb_map: SourceMaps::default(),
            depth_map: SourceMaps::default(),
            ideal_depth: vec![0.0; camera.depth.pixels()],
            gamma: (0..4096)
                .map(|i| ((i as f32 / 4095.0).powf(1.0 / 2.2) * 255.0).round() as u8)
                .collect(),
        }
    }

    /// Renders `scene` at `pose` and time `t_s` as frame `frame_index` (which seeds the noise).
    ///
    /// `rgb` receives W × H × 3 bytes (row-major, interleaved), `depth` W_d × H_d metres.
    ///
    /// # Panics
    /// If the buffers do not have those sizes or the scene's camera is not this renderer's.
    pub fn render(
        &mut self,
        scene: &Scene,
        pose: &Pose,
        t_s: f64,
        frame_index: u64,
        rgb: &mut [u8],
        depth: &mut [f32],
    ) {
        self.render_moving(scene, pose, None, t_s, frame_index, rgb, depth);
    }

    /// [`Self::render`] with the target's relative motion over the frame, for the motion blur of
    /// a variation profile (`None`: no blur).
    ///
    /// # Panics
    /// As [`Self::render`].
    #[allow(clippy::too_many_arguments)]
    pub fn render_moving(
        &mut self,
        scene: &Scene,
        pose: &Pose,
        motion: Option<&FrameMotion>,
        t_s: f64,
        frame_index: u64,
        rgb: &mut [u8],
        depth: &mut [f32],
    ) {
        assert_eq!(
            scene.camera, self.camera,
            "scene camera differs from the renderer's"
        );
        assert_eq!(rgb.len(), self.camera.rgb.pixels() * 3, "rgb buffer size");
        assert_eq!(depth.len(), self.camera.depth.pixels(), "depth buffer size");
        let frame_seed = derive_seed(scene.seed, frame_index);
        let v = &scene.variation;
        // the camera the scene is really seen through (the declared one unless miscalibrated)
        let (k_rgb, k_depth) = if v.is_nominal() {
            (self.camera.rgb, self.camera.depth)
        } else {
            (
                effects::true_intrinsics(v, &self.camera.rgb, &self.camera.rgb),
                effects::true_intrinsics(v, &self.camera.depth, &self.camera.rgb),
            )
        };
        self.transform(&scene.mesh, pose);
        self.rgb_vis.rasterise(&self.tris, &k_rgb);
        self.shade(scene, t_s, &k_rgb);
        if !v.is_nominal() {
            self.optics(scene, motion, &k_rgb);
        }
        if scene.sensor.blur_sigma_px > 0.0 {
            self.blur(scene.sensor.blur_sigma_px);
        }
        self.expose(&scene.sensor, frame_seed, rgb);
        if let Some(o) = effects::depth_offset(v) {
            // the depth camera sits at o in the RGB camera's frame, axes parallel
            self.transform(&scene.mesh, &Pose::new(pose.rotation, pose.translation - o));
        }
        self.depth_vis.rasterise(&self.tris, &k_depth);
        match DepthEffects::of(v) {
            None => self.range(&scene.depth, frame_seed, depth),
            Some(fx) => self.range_varied(&scene.depth, &fx, frame_seed, depth),
        }
        if let Some(d) = Distortion::of(v) {
            self.ideal_depth.copy_from_slice(depth);
            let map = self.depth_map.get(&d, &k_depth);
            effects::distort_depth(&self.ideal_depth, depth, &k_depth, map);
        }
    }

    /// The variation's optics on the linear image, in the order light meets them: motion blur,
    /// distortion, defocus, bloom, stray light, vignetting.
    fn optics(&mut self, scene: &Scene, motion: Option<&FrameMotion>, k: &Intrinsics) {
        let v = &scene.variation;
        if let (Some(ms), Some(m)) = (v.get("optics.exposure_ms"), motion)
            && effects::motion_blur(&self.linear, &mut self.scratch, k, m, ms * 1e-3)
        {
            std::mem::swap(&mut self.linear, &mut self.scratch);
        }
        if let Some(d) = Distortion::of(v) {
            let map = self.rgb_map.get(&d, k);
            effects::distort_rgb(&self.linear, &mut self.scratch, k, map);
            std::mem::swap(&mut self.linear, &mut self.scratch);
        }
        if let Some(sigma) = v.get("optics.defocus_px").filter(|&s| s > 0.0) {
            effects::gaussian(&mut self.linear, &mut self.scratch, k, sigma as f32);
        }
        if let Some(b) = v.get("light.bloom").filter(|&b| b > 0.0) {
            let sigma = v.get("light.bloom_radius_px").unwrap_or(3.0) as f32;
            effects::bloom(&mut self.linear, &mut self.scratch, k, b as f32, sigma);
        }
        if let Some(f) = v.get("light.flare") {
            effects::flare(&mut self.linear, k, &scene.lighting.sun_dir, f as f32);
        }
        if let Some(a) = v.get("sensor.vignetting").filter(|&a| a > 0.0) {
            effects::vignette(&mut self.linear, k, a as f32);
        }
    }

    fn transform(&mut self, mesh: &Mesh, pose: &Pose) {
        self.tris.clear();
        let r = pose.rotation;
        for t in &mesh.triangles {
            let p = t.p.map(|p| pose.apply(&p));
            if p.iter().any(|q| q.z < NEAR_M) {
                continue;
            }
            let geometric = (p[1] - p[0]).cross(&(p[2] - p[0]));
            if geometric.dot(&p[0]) >= 0.0 {
                continue; // back-facing
            }
            self.tris.push(CamTri {
                p,
                n: t.n.map(|n| r * n),
                uv: t.uv,
                material: t.material,
            });
        }
    }

    fn shade(&mut self, scene: &Scene, t_s: f64, k: &Intrinsics) {
        let k = *k;
        let (w, h) = (k.width as usize, k.height as usize);
        let light = &scene.lighting;
        let sun = light.sun_dir.normalize();
        let ray =
            |u: f64, v: f64| Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalize();
        let gw = w / EARTH_GRID + 2;
        if let Background::Earth(earth) = &scene.background {
            let spin = earth.spin_at(t_s);
            for gy in 0..(h / EARTH_GRID + 2) {
                for gx in 0..gw {
                    let d = ray((gx * EARTH_GRID) as f64, (gy * EARTH_GRID) as f64);
                    self.earth[gy * gw + gx] = earth.radiance(&d, &sun, &spin);
                }
            }
        }
        for v in 0..h {
            for u in 0..w {
                let idx = v * w + u;
                let tri = self.rgb_vis.tri[idx];
                let c = if tri == NO_TRI {
                    match scene.background {
                        Background::Black => [0.0; 3],
                        Background::Earth(_) => bilinear(&self.earth, gw, u, v),
                    }
                } else {
                    let t = &self.tris[tri as usize];
                    let [b1, b2] = self.rgb_vis.bary[idx];
                    let b0 = 1.0 - b1 - b2;
                    let p = t.p[0] * b0 + t.p[1] * b1 + t.p[2] * b2;
                    let mut n = (t.n[0] * b0 + t.n[1] * b1 + t.n[2] * b2).normalize();
                    let view = -p.normalize();
                    if n.dot(&view) < 0.0 {
                        n = -n; // seen from behind through a thin part: shade the visible side
                    }
                    let uv = t.uv[0] * b0 + t.uv[1] * b1 + t.uv[2] * b2;
                    let m = &scene.mesh.materials[t.material as usize];
                    let gain = pattern_gain(
                        &m.pattern,
                        uv.x as f32,
                        uv.y as f32,
                        t.material as u64 * 7919,
                    );
                    let ndl = n.dot(&sun).max(0.0) as f32;
                    let spec = if ndl > 0.0 {
                        let half = (sun + view).normalize();
                        m.specular * (n.dot(&half).max(0.0) as f32).powf(m.shininess)
                    } else {
                        0.0
                    };
                    let diffuse = light.ambient + ndl;
                    let mut c = [0.0f32; 3];
                    for (ch, out) in c.iter_mut().enumerate() {
                        *out = light.irradiance * (m.albedo[ch] * gain * diffuse + spec);
                    }
                    c
                };
                self.linear[idx] = c;
                self.luminance[idx] = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
            }
        }
    }

    fn blur(&mut self, sigma: f32) {
        effects::gaussian(&mut self.linear, &mut self.scratch, &self.camera.rgb, sigma);
    }

    fn expose(&self, sensor: &SensorModel, frame_seed: u64, rgb: &mut [u8]) {
        let full = sensor.full_well_e;
        let read2 = sensor.read_noise_e * sensor.read_noise_e;
        let noise_seed = derive_seed(frame_seed, 1);
        for (idx, px) in self.linear.iter().enumerate() {
            for c in 0..3 {
                let mut e = px[c].clamp(0.0, 1.0) * full;
                if sensor.noise {
                    let bits = mix64(
                        noise_seed ^ ((idx * 3 + c) as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    );
                    e += (e + read2).sqrt() * fast_normal(bits);
                }
                let dn = ((e / full * sensor.gain).clamp(0.0, 1.0) * 4095.0 + 0.5) as usize;
                rgb[idx * 3 + c] = self.gamma[dn.min(4095)];
            }
        }
    }

    /// The chance that the light field matches at depth pixel (i, j): a smooth step of the
    /// local relative contrast of the RGB image there (3 × 3, edges clamped) between the model's
    /// low and high thresholds.
    fn depth_keep(&self, model: &DepthModel, i: usize, j: usize) -> f32 {
        let k = self.camera.rgb;
        let (sx, sy) = self.depth_to_rgb;
        let (u, v) = (
            (i as f64 * sx).round() as i64,
            (j as f64 * sy).round() as i64,
        );
        let (w, h) = (k.width as i64, k.height as i64);
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for dv in -1..=1 {
            for du in -1..=1 {
                let l = self.luminance
                    [((v + dv).clamp(0, h - 1) * w + (u + du).clamp(0, w - 1)) as usize];
                lo = lo.min(l);
                hi = hi.max(l);
            }
        }
        let contrast = (hi - lo) / (hi + lo + 0.02);
        let keep = ((contrast - model.contrast_low) / (model.contrast_high - model.contrast_low))
            .clamp(0.0, 1.0);
        keep * keep * (3.0 - 2.0 * keep)
    }

    fn range(&self, model: &DepthModel, frame_seed: u64, depth: &mut [f32]) {
        let kd = self.camera.depth;
        let (wd, hd) = (kd.width as usize, kd.height as usize);
        let hole_seed = derive_seed(frame_seed, 2);
        let noise_seed = derive_seed(frame_seed, 3);
        for j in 0..hd {
            for i in 0..wd {
                let idx = j * wd + i;
                if self.depth_vis.tri[idx] == NO_TRI {
                    depth[idx] = nav_msgs::NAV_DEPTH_INVALID;
                    continue;
                }
                let z = self.depth_vis.z[idx] as f32;
                let keep = self.depth_keep(model, i, j);
                let salt = (idx as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
                if model.holes && unit_f32(mix64(hole_seed ^ salt)) >= keep {
                    depth[idx] = nav_msgs::NAV_DEPTH_INVALID;
                    continue;
                }
                let mut d = z;
                if model.noise {
                    d += model.sigma_per_m2 * z * z * fast_normal(mix64(noise_seed ^ salt));
                }
                depth[idx] = d.max(1e-3);
            }
        }
    }

    /// [`Self::range`] with a variation's plenoptic errors: mixed pixels at depth edges (on
    /// both sides, against empty space too), false depths instead of holes, then the nominal
    /// noise, the range bias, the scale error and the virtual-depth quantisation.
    fn range_varied(
        &self,
        model: &DepthModel,
        fx: &DepthEffects,
        frame_seed: u64,
        depth: &mut [f32],
    ) {
        let kd = self.camera.depth;
        let (wd, hd) = (kd.width as usize, kd.height as usize);
        let hole_seed = derive_seed(frame_seed, 2);
        let noise_seed = derive_seed(frame_seed, 3);
        let flying_seed = derive_seed(frame_seed, 4);
        let spurious_seed = derive_seed(frame_seed, 5);
        let z = &self.depth_vis.z;
        for j in 0..hd {
            for i in 0..wd {
                let idx = j * wd + i;
                let salt = (idx as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
                let flying = fx.flying_value(z, wd, hd, idx, flying_seed);
                if self.depth_vis.tri[idx] == NO_TRI {
                    depth[idx] = match flying {
                        Some(f) => fx.finish(f, f).max(1e-3),
                        None => nav_msgs::NAV_DEPTH_INVALID,
                    };
                    continue;
                }
                let z_true = z[idx] as f32;
                let keep = self.depth_keep(model, i, j);
                let mut d = flying.unwrap_or(z_true);
                if model.holes && unit_f32(mix64(hole_seed ^ salt)) >= keep {
                    match fx.spurious_value(z_true, mix64(spurious_seed ^ salt)) {
                        Some(f) => d = f,
                        None => {
                            depth[idx] = nav_msgs::NAV_DEPTH_INVALID;
                            continue;
                        }
                    }
                }
                if model.noise {
                    d += model.sigma_per_m2
                        * z_true
                        * z_true
                        * fast_normal(mix64(noise_seed ^ salt));
                }
                depth[idx] = fx.finish(d, z_true).max(1e-3);
            }
        }
    }
}

fn bilinear(grid: &[[f32; 3]], gw: usize, u: usize, v: usize) -> [f32; 3] {
    let (gx, gy) = (u / EARTH_GRID, v / EARTH_GRID);
    let (fx, fy) = (
        (u % EARTH_GRID) as f32 / EARTH_GRID as f32,
        (v % EARTH_GRID) as f32 / EARTH_GRID as f32,
    );
    let at = |x: usize, y: usize| grid[y * gw + x];
    let (a, b, c, d) = (
        at(gx, gy),
        at(gx + 1, gy),
        at(gx, gy + 1),
        at(gx + 1, gy + 1),
    );
    let mut out = [0.0; 3];
    for k in 0..3 {
        let top = a[k] + (b[k] - a[k]) * fx;
        let bottom = c[k] + (d[k] - c[k]) * fx;
        out[k] = top + (bottom - top) * fy;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::background::EarthView;
    use crate::mesh::Material;
    use crate::pose::envelope_attitude;
    use crate::target::mockup;
    use nalgebra::Rotation3;

    fn scene_with(mesh: Mesh, background: Background) -> Scene {
        Scene {
            mesh: std::sync::Arc::new(mesh),
            camera: CameraModel::default_camera(),
            lighting: Lighting {
                sun_dir: Vector3::new(0.3, -0.4, -1.0).normalize(),
                irradiance: 1.0,
                ambient: 0.04,
            },
            background,
            sensor: SensorModel::default(),
            depth: DepthModel::default(),
            seed: 42,
            variation: Sample::default(),
        }
    }

    fn render(scene: &Scene, pose: &Pose, index: u64) -> (Vec<u8>, Vec<f32>) {
        let mut r = Renderer::new(scene.camera);
        let mut rgb = vec![0u8; scene.camera.rgb.pixels() * 3];
        let mut depth = vec![0f32; scene.camera.depth.pixels()];
        r.render(scene, pose, index as f64 * 0.1, index, &mut rgb, &mut depth);
        (rgb, depth)
    }

    /// A flat square plate of half-size `half` in the target's z = 0 plane, facing −Z (the
    /// camera at R = I), crinkle-textured so that it has depth everywhere.
    fn plate(half: f64) -> Mesh {
        let mut m = Mesh::new("plate");
        let mat = m.add_material(Material {
            albedo: [0.8; 3],
            specular: 0.0,
            shininess: 1.0,
            pattern: crate::mesh::Pattern::Crinkle {
                scale_m: 0.002,
                contrast: 0.5,
            },
        });
        let v = Vector3::new;
        m.add_quad(
            [
                v(-half, -half, 0.0),
                v(-half, half, 0.0),
                v(half, half, 0.0),
                v(half, -half, 0.0),
            ],
            mat,
        );
        m
    }

    #[test]
    fn same_inputs_give_identical_bytes_and_noise_changes_with_frame() {
        let scene = scene_with(
            mockup(),
            Background::Earth(EarthView::new(60.0, 30.0, 500.0, 3)),
        );
        let pose = Pose::new(
            envelope_attitude(1.0, 0.1, -0.1),
            Vector3::new(0.02, -0.01, 2.0),
        );
        let a = render(&scene, &pose, 5);
        let b = render(&scene, &pose, 5);
        assert!(
            a.0 == b.0
                && a.1
                    .iter()
                    .map(|d| d.to_bits())
                    .eq(b.1.iter().map(|d| d.to_bits()))
        );
        let c = render(&scene, &pose, 6);
        assert_ne!(a.0, c.0, "noise must differ between frames");
    }

    #[test]
    fn depth_on_a_face_matches_the_analytic_range_within_the_noise_model() {
        let scene = scene_with(plate(0.1), Background::Black);
        let z = 2.0;
        let pose = Pose::new(Rotation3::identity(), Vector3::new(0.0, 0.0, z));
        let (_, depth) = render(&scene, &pose, 1);
        let kd = scene.camera.depth;
        let sigma = scene.depth.sigma_per_m2 as f64 * z * z;
        let mut n = 0;
        let mut sum = 0.0;
        for j in 60..80 {
            for i in 90..110 {
                let d = depth[j * kd.width as usize + i] as f64;
                if d == 0.0 {
                    continue;
                }
                assert!(
                    (d - z).abs() < 4.5 * sigma,
                    "depth {d} at ({i},{j}) vs {z} ± {sigma}"
                );
                sum += d;
                n += 1;
            }
        }
        assert!(
            n > 300,
            "a textured face keeps its depth: only {n} of 400 valid"
        );
        let mean = sum / n as f64;
        assert!(
            (mean - z).abs() < 4.0 * sigma / (n as f64).sqrt(),
            "mean {mean}"
        );
        // background stays invalid
        assert_eq!(depth[0], nav_msgs::NAV_DEPTH_INVALID);
    }

    #[test]
    fn projected_target_origin_lands_where_the_intrinsics_say() {
        let mut scene = scene_with(plate(0.01), Background::Black);
        scene.sensor.noise = false;
        let k = scene.camera.rgb;
        for t in [
            Vector3::new(0.0, 0.0, 2.0),
            Vector3::new(0.11, -0.07, 1.6),
            Vector3::new(-0.15, 0.09, 2.5),
        ] {
            let pose = Pose::new(Rotation3::identity(), t);
            let (rgb, _) = render(&scene, &pose, 0);
            let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
            for v in 0..k.height as usize {
                for u in 0..k.width as usize {
                    if rgb[(v * k.width as usize + u) * 3 + 1] > 0 {
                        su += u as f64;
                        sv += v as f64;
                        n += 1.0;
                    }
                }
            }
            let (eu, ev) = k.project(&t).unwrap();
            assert!(n > 10.0);
            assert!(
                (su / n - eu).abs() < 0.5 && (sv / n - ev).abs() < 0.5,
                "centroid ({}, {}) vs ({eu}, {ev})",
                su / n,
                sv / n
            );
        }
    }

    #[test]
    fn plain_faces_lose_depth_and_textured_faces_keep_it() {
        let mut m = Mesh::new("plain");
        let mat = m.add_material(Material::plain([0.8; 3]));
        let v = Vector3::new;
        m.add_quad(
            [
                v(-0.1, -0.1, 0.0),
                v(-0.1, 0.1, 0.0),
                v(0.1, 0.1, 0.0),
                v(0.1, -0.1, 0.0),
            ],
            mat,
        );
        let mut scene = scene_with(m, Background::Black);
        scene.sensor.noise = false;
        let pose = Pose::new(Rotation3::identity(), Vector3::new(0.0, 0.0, 2.0));
        let (_, depth) = render(&scene, &pose, 0);
        let w = scene.camera.depth.width as usize;
        let valid = (60..80)
            .flat_map(|j| (90..110).map(move |i| j * w + i))
            .filter(|&i| depth[i] > 0.0)
            .count();
        assert!(
            valid < 20,
            "a uniform face should be mostly holes, {valid} of 400 valid"
        );
        let (_, textured) = render(&scene_with(plate(0.1), Background::Black), &pose, 0);
        let valid = (60..80)
            .flat_map(|j| (90..110).map(move |i| j * w + i))
            .filter(|&i| textured[i] > 0.0)
            .count();
        assert!(valid > 300);
    }

    #[test]
    fn mockup_stays_in_view_over_the_envelope_corners() {
        let scene = scene_with(mockup(), Background::Black);
        let k = scene.camera.rgb;
        let mut r = Renderer::new(scene.camera);
        let mut rgb = vec![0u8; k.pixels() * 3];
        let mut depth = vec![0f32; scene.camera.depth.pixels()];
        let b = 15f64.to_radians();
        for z in [1.4, 2.6] {
            for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                for alpha in (0..12).map(|i| i as f64 * 30f64.to_radians()) {
                    for (beta, gamma) in [(b, b), (-b, b), (b, -b), (-b, -b)] {
                        let t = Vector3::new(sx * 0.06 * z, sy * 0.04 * z, z);
                        let pose = Pose::new(envelope_attitude(alpha, beta, gamma), t);
                        for tri in &scene.mesh.triangles {
                            for p in &tri.p {
                                let (u, v) = k.project(&pose.apply(p)).unwrap();
                                assert!(
                                    u >= 0.0
                                        && u <= (k.width - 1) as f64
                                        && v >= 0.0
                                        && v <= (k.height - 1) as f64,
                                    "vertex at ({u:.1}, {v:.1}) leaves the image at z {z} alpha {alpha:.2}"
                                );
                            }
                        }
                    }
                }
            }
        }
        // and it covers a sensible part of the image at mid range
        let pose = Pose::new(
            envelope_attitude(0.5, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 2.0),
        );
        r.render(&scene, &pose, 0.0, 0, &mut rgb, &mut depth);
        let covered = r.rgb_vis.tri.iter().filter(|&&t| t != NO_TRI).count();
        assert!(covered > 2000, "covered {covered}");
    }

    #[test]
    fn no_half_turn_look_alikes() {
        // a turn by 180° about the camera's Y axis (the free axis α of the envelope) must change
        // the image: otherwise attitude is ambiguous for a network
        let mut scene = scene_with(mockup(), Background::Black);
        scene.sensor.noise = false;
        let k = scene.camera.rgb;
        let mut r = Renderer::new(scene.camera);
        let mut a = vec![0u8; k.pixels() * 3];
        let mut b = vec![0u8; k.pixels() * 3];
        let mut depth = vec![0f32; scene.camera.depth.pixels()];
        for alpha in (0..12).map(|i| i as f64 * 30f64.to_radians()) {
            let t = Vector3::new(0.0, 0.0, 2.0);
            r.render(
                &scene,
                &Pose::new(envelope_attitude(alpha, 0.1, -0.1), t),
                0.0,
                0,
                &mut a,
                &mut depth,
            );
            let sa = r
                .rgb_vis
                .tri
                .iter()
                .map(|&t| t != NO_TRI)
                .collect::<Vec<_>>();
            let turned = envelope_attitude(alpha + std::f64::consts::PI, 0.1, -0.1);
            r.render(&scene, &Pose::new(turned, t), 0.0, 0, &mut b, &mut depth);
            let sb = r
                .rgb_vis
                .tri
                .iter()
                .map(|&t| t != NO_TRI)
                .collect::<Vec<_>>();
            let union: Vec<usize> = (0..k.pixels()).filter(|&i| sa[i] || sb[i]).collect();
            let diff: f64 = union
                .iter()
                .map(|&i| {
                    (0..3)
                        .map(|c| (a[i * 3 + c] as f64 - b[i * 3 + c] as f64).abs())
                        .sum::<f64>()
                        / 3.0
                })
                .sum::<f64>()
                / union.len() as f64;
            assert!(
                diff > 15.0,
                "alpha {:.0} deg and its half turn differ by only {diff:.1} DN",
                alpha.to_degrees()
            );
        }
    }
}
