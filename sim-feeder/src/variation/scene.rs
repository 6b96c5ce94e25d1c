//! The scene-level effects of a [`Sample`]: the sun's phase, the fill light, the exposure, the
//! sensor's gain and read noise, the depth noise, and the target's mesh ([`super::target`]).

use nalgebra::Vector3;

use super::{Sample, stream};
use crate::background::Background;
use crate::render::Scene;

/// Applies the scene-level effects: light, sensor, depth noise and the target. Returns what
/// the draws did beyond the sample's values (the target's parts), as metadata keys
/// `variation.drawn.NAME`.
pub(crate) fn apply_to_scene(scene: &mut Scene, s: &Sample) -> Vec<(String, String)> {
    if s.is_nominal() {
        return Vec::new();
    }
    if let Some(phase) = s.get("light.sun_phase_deg") {
        scene.lighting.sun_dir = sun_at_phase(s, phase, &scene.background);
    }
    if let Some(a) = s.get("light.ambient") {
        scene.lighting.ambient = a as f32;
    }
    if let Some(ev) = s.get("light.exposure_ev") {
        scene.lighting.irradiance *= 2f32.powf(ev as f32);
    }
    if let Some(g) = s.get("sensor.gain") {
        scene.sensor.gain = g as f32;
    }
    if let Some(r) = s.get("sensor.read_noise_e") {
        scene.sensor.read_noise_e = r as f32;
    }
    if let Some(g) = s.get("depth.sigma_gain") {
        scene.depth.sigma_per_m2 *= g as f32;
    }
    let mut drawn = Vec::new();
    if let Some((mesh, done)) = super::target::varied_mesh(&scene.mesh, s) {
        scene.mesh = std::sync::Arc::new(mesh);
        drawn = done;
    }
    scene.variation = s.clone();
    drawn
        .into_iter()
        .map(|(k, v)| (format!("variation.drawn.{k}"), v))
        .collect()
}

/// A sun at phase angle `phase_deg` (between the sun and the camera, seen from the target on
/// the boresight) and a seeded azimuth about the line of sight; with the Earth behind, over its
/// day side where one of 64 azimuths allows. The envelope's least angle off the boresight is not
/// kept: a
/// harsh-light profile may put the sun nearer the field of view than the envelope does.
fn sun_at_phase(s: &Sample, phase_deg: f64, background: &Background) -> Vector3<f64> {
    let mut rng = s.rng(stream::SUN);
    let phase = phase_deg.to_radians();
    let mut first = None;
    for _ in 0..64 {
        let psi = rng.range(0.0, std::f64::consts::TAU);
        // towards the sun, camera frame: phase 0 is -Z (behind the camera)
        let v = Vector3::new(
            phase.sin() * psi.cos(),
            phase.sin() * psi.sin(),
            -phase.cos(),
        );
        let day = match background {
            Background::Black => true,
            Background::Earth(e) => -v.dot(&e.nadir) > 0.2,
        };
        if day {
            return v;
        }
        first.get_or_insert(v);
    }
    first.expect("64 draws")
}
