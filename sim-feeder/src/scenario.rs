//! Built-in, seeded scenarios over an operating envelope ([`crate::envelope`]; DESIGN §9).
//!
//! The built-in envelope: range 1.4–2.6 m; lateral offset |x| ≤ 0.06·z, |y| ≤ 0.04·z; attitude
//! R = Ry(α)·Rx(β)·Rz(γ) with α anywhere in 360° and |β|, |γ| ≤ 15°; rates up to 10°/s and
//! 0.1 m/s; black or Earth background; the sun at least 25° off the boresight. An envelope file
//! scales the scenarios' profiles to its own limits.
//!
//! Every scenario draws its parameters from its seed (start attitude, rates, oscillation phases,
//! lateral drift, sun, Earth geometry) and stays inside the envelope for any frame count: rates
//! are bounded first, and the distance covered follows from the duration.

use std::f64::consts::TAU;

use nalgebra::Vector3;

use crate::background::{Background, EarthView};
use crate::envelope::Envelope;
use crate::pose::{Pose, envelope_attitude};
use crate::render::Lighting;
use crate::rng::Rng;
use crate::trajectory::{Trajectory, TrajectorySample};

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
pub(crate) fn random_sun(
    rng: &mut Rng,
    background: &Background,
    min_off_boresight_deg: f64,
) -> Vector3<f64> {
    let min_cos = min_off_boresight_deg.to_radians().cos();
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

/// Draws scenario `kind` from `seed` with `frames` frames at `rate_hz`, inside `env`.
///
/// The profiles are those of the built-in envelope scaled to `env`: ranges by its range span,
/// speeds by its speed limit, angular rates by its rate limit, lateral offsets by its lateral
/// limits, tilts around the middle of its β and γ ranges.
pub(crate) fn build(
    kind: ScenarioKind,
    seed: u64,
    frames: usize,
    rate_hz: f64,
    env: &Envelope,
) -> Scenario {
    let mut rng = Rng::new(seed ^ (kind as u64).wrapping_mul(0xA076_1D64_78BD_642F));
    let duration = frames.saturating_sub(1) as f64 / rate_hz;
    let deg = f64::to_radians;
    let d = Envelope::default();
    let (z_min, z_max) = (env.range_min_m(), env.range_max_m());
    // scales against the built-in envelope (each exactly 1 for it)
    let k_span = (z_max - z_min) / (d.range_max_m() - d.range_min_m());
    let k_speed = env.speed_max_m_s / d.speed_max_m_s;
    let k_rate = env.rate_max_deg_s / d.rate_max_deg_s;
    let k_x = env.lateral_x_over_z_max / d.lateral_x_over_z_max;
    let k_y = env.lateral_y_over_z_max / d.lateral_y_over_z_max;
    // lateral rates (of x / z) stay within the speed limit at the farthest range
    let k_lat_rate = k_speed * d.range_max_m() / z_max;
    let tilt_axis = |r: [f64; 2]| ((deg(r[0]) + deg(r[1])) / 2.0, (deg(r[1]) - deg(r[0])) / 2.0);
    let (beta_mid, beta_half) = tilt_axis(env.beta_deg);
    let (gamma_mid, gamma_half) = tilt_axis(env.gamma_deg);

    // Range profile z(t) and α rate per scenario; rates are bounded before duration is applied.
    let (z0, z_rate, alpha_rate, tilt_rate) = match kind {
        ScenarioKind::Approach | ScenarioKind::ApproachEarth => {
            let z0 = z_max - rng.range(0.0, 0.15 * k_span);
            let speed = (0.08 * k_speed).min((z0 - z_min - 0.05 * k_span) / duration.max(1e-9));
            (
                z0,
                -speed,
                deg(rng.range(-5.0, 5.0)) * k_rate,
                deg(3.0) * k_rate,
            )
        }
        ScenarioKind::Retreat => {
            let z0 = z_min + rng.range(0.0, 0.15 * k_span);
            let speed = (0.08 * k_speed).min((z_max - 0.05 * k_span - z0) / duration.max(1e-9));
            (
                z0,
                speed,
                deg(rng.range(-5.0, 5.0)) * k_rate,
                deg(3.0) * k_rate,
            )
        }
        ScenarioKind::Tumble => {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            (
                rng.range(z_min + 0.2 * k_span, z_max - 0.2 * k_span),
                0.0,
                sign * deg(rng.range(5.0, 6.5)) * k_rate,
                deg(3.5) * k_rate,
            )
        }
        ScenarioKind::FlyAround => {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            (
                rng.range(z_min + 0.3 * k_span, z_max - 0.3 * k_span),
                0.0,
                sign * deg(rng.range(3.0, 6.0)) * k_rate,
                deg(2.5) * k_rate,
            )
        }
    };
    let (alpha_lo, alpha_hi) = (deg(env.alpha_deg[0]), deg(env.alpha_deg[1]));
    let alpha0 = if env.alpha_is_free() {
        rng.range(0.0, TAU)
    } else {
        rng.range(alpha_lo, alpha_hi)
    };
    let beta0 = beta_mid + rng.range(-0.3, 0.3) * beta_half;
    let gamma0 = gamma_mid + rng.range(-0.3, 0.3) * gamma_half;
    // oscillations keep β, γ inside their ranges around their offsets
    let beta_w = Wave::random(
        &mut rng,
        beta_half - (beta0 - beta_mid).abs(),
        tilt_rate,
        (8.0, 25.0),
    );
    let gamma_w = Wave::random(
        &mut rng,
        gamma_half - (gamma0 - gamma_mid).abs(),
        tilt_rate,
        (8.0, 25.0),
    );
    let alpha_w = Wave::random(&mut rng, deg(10.0), deg(1.5) * k_rate, (10.0, 30.0));
    let (lat_x, lat_y) = match kind {
        ScenarioKind::FlyAround => (0.055 * k_x, 0.02 * k_y),
        _ => (0.035 * k_x, 0.025 * k_y),
    };
    let x0 = rng.range(-0.4, 0.4) * lat_x;
    let y0 = rng.range(-0.4, 0.4) * lat_y;
    let x_w = Wave::random(
        &mut rng,
        lat_x - x0.abs(),
        0.01 * k_x.min(k_lat_rate),
        (10.0, 40.0),
    );
    let y_w = Wave::random(
        &mut rng,
        lat_y - y0.abs(),
        0.006 * k_y.min(k_lat_rate),
        (10.0, 40.0),
    );
    let z_w = match kind {
        ScenarioKind::Tumble | ScenarioKind::FlyAround => {
            Wave::random(&mut rng, 0.15 * k_span, 0.02 * k_speed, (20.0, 60.0))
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
    let sun = random_sun(&mut rng, &background, env.sun_min_off_boresight_deg);
    let (beta_lo, beta_hi) = (deg(env.beta_deg[0]), deg(env.beta_deg[1]));
    let (gamma_lo, gamma_hi) = (deg(env.gamma_deg[0]), deg(env.gamma_deg[1]));
    let samples = (0..frames)
        .map(|i| {
            let t = i as f64 / rate_hz;
            let z = (z0 + z_rate * t + z_w.at(t)).clamp(z_min, z_max);
            let x = (x0 + x_w.at(t)) * z;
            let y = (y0 + y_w.at(t)) * z;
            let a = alpha0 + alpha_rate * t + alpha_w.at(t);
            let alpha = if env.alpha_is_free() {
                a.rem_euclid(TAU)
            } else {
                fold_into(a, alpha_lo, alpha_hi)
            };
            let beta = (beta0 + beta_w.at(t)).clamp(beta_lo, beta_hi);
            let gamma = (gamma0 + gamma_w.at(t)).clamp(gamma_lo, gamma_hi);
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

/// `a` reflected back into [lo, hi] (a triangle wave: continuous, rates kept).
fn fold_into(a: f64, lo: f64, hi: f64) -> f64 {
    let w = hi - lo;
    if w <= 0.0 {
        return lo;
    }
    let p = (a - lo).rem_euclid(2.0 * w);
    if p <= w { lo + p } else { hi - (p - w) }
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

    fn own_envelope() -> Envelope {
        Envelope {
            range_m: [3.0, 6.0],
            lateral_x_over_z_max: 0.03,
            lateral_y_over_z_max: 0.02,
            alpha_deg: [-40.0, 60.0],
            beta_deg: [-5.0, 25.0],
            gamma_deg: [-10.0, 0.0],
            rate_max_deg_s: 4.0,
            speed_max_m_s: 0.05,
            earth_fraction: 0.0,
            sun_min_off_boresight_deg: 40.0,
        }
    }

    #[test]
    fn every_scenario_stays_inside_the_envelope() {
        for env in [Envelope::default(), own_envelope()] {
            let (z_min, z_max) = (env.range_min_m(), env.range_max_m());
            let rad = |r: [f64; 2]| (r[0].to_radians() - 1e-9, r[1].to_radians() + 1e-9);
            let ((b_lo, b_hi), (g_lo, g_hi)) = (rad(env.beta_deg), rad(env.gamma_deg));
            let (a_lo, a_hi) = rad(env.alpha_deg);
            for kind in ScenarioKind::ALL {
                for seed in 0..20 {
                    for frames in [2, 50, 200, 1000] {
                        let s = build(kind, seed, frames, DEFAULT_RATE_HZ, &env);
                        assert_eq!(s.trajectory.len(), frames);
                        for w in s.trajectory.samples.windows(2) {
                            let (p, q) = (&w[0].pose, &w[1].pose);
                            let dt = w[1].t_s - w[0].t_s;
                            let rate =
                                rotation_angle_between(&p.rotation, &q.rotation).to_degrees() / dt;
                            let speed = (q.translation - p.translation).norm() / dt;
                            assert!(
                                rate <= env.rate_max_deg_s,
                                "{} seed {seed}: {rate} deg/s",
                                kind.name()
                            );
                            assert!(
                                speed <= env.speed_max_m_s,
                                "{} seed {seed}: {speed} m/s",
                                kind.name()
                            );
                        }
                        for smp in &s.trajectory.samples {
                            let t = smp.pose.translation;
                            assert!((z_min..=z_max).contains(&t.z));
                            assert!(t.x.abs() <= env.lateral_x_over_z_max * t.z + 1e-12);
                            assert!(t.y.abs() <= env.lateral_y_over_z_max * t.z + 1e-12);
                            let (a, b, g) = envelope_angles(&smp.pose.rotation);
                            assert!(
                                (b_lo..=b_hi).contains(&b) && (g_lo..=g_hi).contains(&g),
                                "{} tilt {b} {g}",
                                kind.name()
                            );
                            if !env.alpha_is_free() {
                                // envelope_angles gives α in [0, 2π)
                                let a = if a > a_hi { a - TAU } else { a };
                                assert!((a_lo..=a_hi).contains(&a), "{} α {a}", kind.name());
                            }
                        }
                        assert!(
                            s.lighting.sun_dir.z < env.sun_min_off_boresight_deg.to_radians().cos()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn scenarios_do_what_their_names_say() {
        let a = build(ScenarioKind::Approach, 1, 200, 10.0, &Envelope::default()).trajectory;
        let r = build(ScenarioKind::Retreat, 1, 200, 10.0, &Envelope::default()).trajectory;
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
            build(
                ScenarioKind::ApproachEarth,
                1,
                10,
                10.0,
                &Envelope::default()
            )
            .background,
            Background::Earth(_)
        ));
        let tumble = build(ScenarioKind::Tumble, 1, 200, 10.0, &Envelope::default()).trajectory;
        let turned = rotation_angle_between(
            &tumble.samples[0].pose.rotation,
            &tumble.samples[60].pose.rotation,
        );
        assert!(turned.to_degrees() > 20.0);
        // seeds matter, and the same seed gives the same run
        let b = build(ScenarioKind::Approach, 2, 200, 10.0, &Envelope::default()).trajectory;
        assert_ne!(a, b);
        assert_eq!(
            a,
            build(ScenarioKind::Approach, 1, 200, 10.0, &Envelope::default()).trajectory
        );
    }
}
