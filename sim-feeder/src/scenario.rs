//! Built-in, seeded scenarios over the operating envelope of DESIGN §9.
//!
//! Envelope: range 1.4–2.6 m; lateral offset |x| ≤ 0.06·z, |y| ≤ 0.04·z; attitude
//! R = Ry(α)·Rx(β)·Rz(γ) with α anywhere in 360° and |β|, |γ| ≤ 15°; rates up to 10°/s and
//! 0.1 m/s; black or Earth background; the sun anywhere outside the field of view.
//!
//! Every scenario draws its parameters from its seed (start attitude, rates, oscillation phases,
//! lateral drift, sun, Earth geometry) and stays inside the envelope for any frame count: rates
//! are bounded first, and the distance covered follows from the duration.

use std::f64::consts::TAU;

use nalgebra::Vector3;

use crate::background::{Background, EarthView};
use crate::pose::{Pose, envelope_attitude};
use crate::render::Lighting;
use crate::rng::Rng;
use crate::trajectory::{Trajectory, TrajectorySample};

/// Nearest range of the envelope, m.
pub(crate) const RANGE_MIN_M: f64 = 1.4;
/// Farthest range of the envelope, m.
pub(crate) const RANGE_MAX_M: f64 = 2.6;
/// Largest |x| / z of the envelope.
pub(crate) const LATERAL_X_MAX: f64 = 0.06;
/// Largest |y| / z of the envelope.
pub(crate) const LATERAL_Y_MAX: f64 = 0.04;
/// Largest |β|, |γ| of the envelope, degrees.
pub(crate) const TILT_MAX_DEG: f64 = 15.0;
/// Largest relative angular rate, deg/s.
pub(crate) const RATE_MAX_DEG_S: f64 = 10.0;
/// Largest relative speed, m/s.
pub(crate) const SPEED_MAX_M_S: f64 = 0.1;
/// Smallest angle between the sun and the boresight, degrees (the sun stays out of view).
pub(crate) const SUN_MIN_OFF_BORESIGHT_DEG: f64 = 25.0;
/// Default frame rate, Hz.
pub const DEFAULT_RATE_HZ: f64 = 10.0;

/// The built-in scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ScenarioKind {
    /// Closing from 2.6 m towards 1.4 m, black background (CaDNET scenario 1).
    Approach,
    /// The same with the Earth behind the target (CaDNET scenario 2).
    ApproachEarth,
    /// Holding range while the target tumbles at up to 10°/s about all axes.
    Tumble,
    /// Circling the target: α sweeps steadily while the lateral offset swings.
    FlyAround,
    /// Backing away from 1.4 m towards 2.6 m.
    Retreat,
}

impl ScenarioKind {
    /// All scenarios, in a fixed order.
    pub const ALL: [ScenarioKind; 5] = [
        ScenarioKind::Approach,
        ScenarioKind::ApproachEarth,
        ScenarioKind::Tumble,
        ScenarioKind::FlyAround,
        ScenarioKind::Retreat,
    ];

    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ScenarioKind::Approach => "approach",
            ScenarioKind::ApproachEarth => "approach-earth",
            ScenarioKind::Tumble => "tumble",
            ScenarioKind::FlyAround => "fly-around",
            ScenarioKind::Retreat => "retreat",
        }
    }

    /// Looks a scenario up by name.
    pub(crate) fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Frames rendered when `--frames` is not given.
    pub(crate) fn default_frames(self) -> usize {
        200
    }
}

/// A rendered-to-be run: poses over time, background and light.
#[derive(Debug, Clone)]
pub(crate) struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Poses.
    pub trajectory: Trajectory,
    /// Background.
    pub background: Background,
    /// Sun and fill.
    pub lighting: Lighting,
}

/// A sun direction (camera frame, towards the sun) outside the field of view, uniform over the
/// rest of the sphere; with the Earth behind the target, also over its day side (sun elevation
/// above the ground below the orbit at least 12°), so that the Earth is seen, not night.
pub(crate) fn random_sun(rng: &mut Rng, background: &Background) -> Vector3<f64> {
    let min_cos = SUN_MIN_OFF_BORESIGHT_DEG.to_radians().cos();
    loop {
        let v = Vector3::from(rng.unit_vector());
        let day = match background {
            Background::Black => true,
            Background::Earth(e) => -v.dot(&e.nadir) > 0.2,
        };
        if v.z < min_cos && day {
            return v;
        }
    }
}

/// Default lighting for a sun direction and background: Earth-shine adds fill light.
pub(crate) fn lighting_for(sun_dir: Vector3<f64>, background: &Background) -> Lighting {
    Lighting {
        sun_dir: sun_dir.normalize(),
        irradiance: 1.0,
        ambient: match background {
            Background::Black => 0.03,
            Background::Earth(_) => 0.08,
        },
    }
}

/// A random Earth view: from full-disc views to the limb crossing the image.
pub(crate) fn random_earth(rng: &mut Rng) -> EarthView {
    EarthView::new(
        rng.range(35.0, 74.0),
        rng.range(0.0, 360.0),
        rng.range(400.0, 800.0),
        rng.next_u64(),
    )
}

/// A sinusoid a·sin(ω t + φ) with a rate bound: |a ω| ≤ `max_rate`.
#[derive(Debug, Clone, Copy)]
struct Wave {
    amplitude: f64,
    omega: f64,
    phase: f64,
}

impl Wave {
    fn random(rng: &mut Rng, max_amplitude: f64, max_rate: f64, period_s: (f64, f64)) -> Self {
        let omega = TAU / rng.range(period_s.0, period_s.1);
        let amplitude = rng.range(0.3, 1.0) * max_amplitude.min(max_rate / omega);
        Self {
            amplitude,
            omega,
            phase: rng.range(0.0, TAU),
        }
    }

    fn at(&self, t: f64) -> f64 {
        self.amplitude * (self.omega * t + self.phase).sin()
    }
}

/// Draws scenario `kind` from `seed` with `frames` frames at `rate_hz`.
pub(crate) fn build(kind: ScenarioKind, seed: u64, frames: usize, rate_hz: f64) -> Scenario {
    let mut rng = Rng::new(seed ^ (kind as u64).wrapping_mul(0xA076_1D64_78BD_642F));
    let duration = frames.saturating_sub(1) as f64 / rate_hz;
    let deg = f64::to_radians;
    let tilt = deg(TILT_MAX_DEG);

    // Range profile z(t) and α rate per scenario; rates are bounded before duration is applied.
    let (z0, z_rate, alpha_rate, tilt_rate) = match kind {
        ScenarioKind::Approach | ScenarioKind::ApproachEarth => {
            let z0 = RANGE_MAX_M - rng.range(0.0, 0.15);
            let speed = (0.08f64).min((z0 - RANGE_MIN_M - 0.05) / duration.max(1e-9));
            (z0, -speed, deg(rng.range(-5.0, 5.0)), deg(3.0))
        }
        ScenarioKind::Retreat => {
            let z0 = RANGE_MIN_M + rng.range(0.0, 0.15);
            let speed = (0.08f64).min((RANGE_MAX_M - 0.05 - z0) / duration.max(1e-9));
            (z0, speed, deg(rng.range(-5.0, 5.0)), deg(3.0))
        }
        ScenarioKind::Tumble => {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            (
                rng.range(1.6, 2.4),
                0.0,
                sign * deg(rng.range(5.0, 6.5)),
                deg(3.5),
            )
        }
        ScenarioKind::FlyAround => {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            (
                rng.range(1.7, 2.3),
                0.0,
                sign * deg(rng.range(3.0, 6.0)),
                deg(2.5),
            )
        }
    };
    let alpha0 = rng.range(0.0, TAU);
    let beta0 = rng.range(-0.3, 0.3) * tilt;
    let gamma0 = rng.range(-0.3, 0.3) * tilt;
    // oscillations keep |β|, |γ| ≤ 15° around their offsets
    let beta_w = Wave::random(&mut rng, tilt - beta0.abs(), tilt_rate, (8.0, 25.0));
    let gamma_w = Wave::random(&mut rng, tilt - gamma0.abs(), tilt_rate, (8.0, 25.0));
    let alpha_w = Wave::random(&mut rng, deg(10.0), deg(1.5), (10.0, 30.0));
    let (lat_x, lat_y) = match kind {
        ScenarioKind::FlyAround => (0.055, 0.02),
        _ => (0.035, 0.025),
    };
    let x0 = rng.range(-0.4, 0.4) * lat_x;
    let y0 = rng.range(-0.4, 0.4) * lat_y;
    let x_w = Wave::random(&mut rng, lat_x - x0.abs(), 0.01, (10.0, 40.0));
    let y_w = Wave::random(&mut rng, lat_y - y0.abs(), 0.006, (10.0, 40.0));
    let z_w = match kind {
        ScenarioKind::Tumble | ScenarioKind::FlyAround => {
            Wave::random(&mut rng, 0.15, 0.02, (20.0, 60.0))
        }
        _ => Wave {
            amplitude: 0.0,
            omega: 0.0,
            phase: 0.0,
        },
    };

    let background = match kind {
        ScenarioKind::ApproachEarth => Background::Earth(random_earth(&mut rng)),
        _ => Background::Black,
    };
    let sun = random_sun(&mut rng, &background);
    let samples = (0..frames)
        .map(|i| {
            let t = i as f64 / rate_hz;
            let z = (z0 + z_rate * t + z_w.at(t)).clamp(RANGE_MIN_M, RANGE_MAX_M);
            let x = (x0 + x_w.at(t)) * z;
            let y = (y0 + y_w.at(t)) * z;
            let alpha = (alpha0 + alpha_rate * t + alpha_w.at(t)).rem_euclid(TAU);
            let beta = (beta0 + beta_w.at(t)).clamp(-tilt, tilt);
            let gamma = (gamma0 + gamma_w.at(t)).clamp(-tilt, tilt);
            TrajectorySample {
                t_s: t,
                pose: Pose::new(envelope_attitude(alpha, beta, gamma), Vector3::new(x, y, z)),
            }
        })
        .collect();
    Scenario {
        name: kind.name().to_owned(),
        trajectory: Trajectory { samples },
        lighting: lighting_for(sun, &background),
        background,
    }
}

/// Attitude angles (α, β, γ) of R = Ry(α)·Rx(β)·Rz(γ), α in [0, 2π).
pub(crate) fn envelope_angles(r: &nalgebra::Rotation3<f64>) -> (f64, f64, f64) {
    // R = Ry Rx Rz: m12 = −sin β; m02 / m22 = tan α; m10 / m11 = tan γ
    let m = r.matrix();
    let beta = (-m[(1, 2)]).clamp(-1.0, 1.0).asin();
    let alpha = m[(0, 2)].atan2(m[(2, 2)]).rem_euclid(TAU);
    let gamma = m[(1, 0)].atan2(m[(1, 1)]);
    (alpha, beta, gamma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::rotation_angle_between;

    #[test]
    fn envelope_angles_invert_the_attitude() {
        for (a, b, g) in [(0.3, 0.1, -0.2), (5.9, -0.25, 0.26), (3.0, 0.0, 0.0)] {
            let (a2, b2, g2) = envelope_angles(&envelope_attitude(a, b, g));
            assert!((a - a2).abs() < 1e-9 && (b - b2).abs() < 1e-9 && (g - g2).abs() < 1e-9);
        }
    }

    #[test]
    fn every_scenario_stays_inside_the_envelope() {
        for kind in ScenarioKind::ALL {
            for seed in 0..20 {
                for frames in [2, 50, 200, 1000] {
                    let s = build(kind, seed, frames, DEFAULT_RATE_HZ);
                    assert_eq!(s.trajectory.len(), frames);
                    let tilt = TILT_MAX_DEG.to_radians() + 1e-9;
                    for w in s.trajectory.samples.windows(2) {
                        let (p, q) = (&w[0].pose, &w[1].pose);
                        let dt = w[1].t_s - w[0].t_s;
                        let rate =
                            rotation_angle_between(&p.rotation, &q.rotation).to_degrees() / dt;
                        let speed = (q.translation - p.translation).norm() / dt;
                        assert!(
                            rate <= RATE_MAX_DEG_S,
                            "{} seed {seed}: {rate} deg/s",
                            kind.name()
                        );
                        assert!(
                            speed <= SPEED_MAX_M_S,
                            "{} seed {seed}: {speed} m/s",
                            kind.name()
                        );
                    }
                    for smp in &s.trajectory.samples {
                        let t = smp.pose.translation;
                        assert!((RANGE_MIN_M..=RANGE_MAX_M).contains(&t.z));
                        assert!(t.x.abs() <= LATERAL_X_MAX * t.z + 1e-12);
                        assert!(t.y.abs() <= LATERAL_Y_MAX * t.z + 1e-12);
                        let (_, b, g) = envelope_angles(&smp.pose.rotation);
                        assert!(
                            b.abs() <= tilt && g.abs() <= tilt,
                            "{} tilt {b} {g}",
                            kind.name()
                        );
                    }
                    assert!(s.lighting.sun_dir.z < SUN_MIN_OFF_BORESIGHT_DEG.to_radians().cos());
                }
            }
        }
    }

    #[test]
    fn scenarios_do_what_their_names_say() {
        let a = build(ScenarioKind::Approach, 1, 200, 10.0).trajectory;
        let r = build(ScenarioKind::Retreat, 1, 200, 10.0).trajectory;
        let first_last = |t: &Trajectory| {
            (
                t.samples[0].pose.translation.z,
                t.samples.last().unwrap().pose.translation.z,
            )
        };
        let (a0, a1) = first_last(&a);
        let (r0, r1) = first_last(&r);
        assert!(a0 - a1 > 1.0, "approach closes from {a0} to {a1}");
        assert!(r1 - r0 > 1.0, "retreat opens from {r0} to {r1}");
        assert!(matches!(
            build(ScenarioKind::ApproachEarth, 1, 10, 10.0).background,
            Background::Earth(_)
        ));
        let tumble = build(ScenarioKind::Tumble, 1, 200, 10.0).trajectory;
        let turned = rotation_angle_between(
            &tumble.samples[0].pose.rotation,
            &tumble.samples[60].pose.rotation,
        );
        assert!(turned.to_degrees() > 20.0);
        // seeds matter, and the same seed gives the same run
        let b = build(ScenarioKind::Approach, 2, 200, 10.0).trajectory;
        assert_ne!(a, b);
        assert_eq!(a, build(ScenarioKind::Approach, 1, 200, 10.0).trajectory);
    }
}
