//! Scene background: black space or the Earth seen from low orbit.
//!
//! The Earth is a sphere of radius 6371 km whose centre lies along `nadir` (camera frame) at
//! `R_E + altitude`. Its surface is procedural (oceans, land, cloud) in an Earth-fixed frame that
//! turns about `spin_axis` as the orbit moves on, so the ground drifts behind a target that
//! holds still. It is lit by the same sun as the target, with a night side and limb haze.

use nalgebra::{Rotation3, Unit, Vector3};

use crate::texture::fbm3;

/// Mean Earth radius, km.
pub const EARTH_RADIUS_KM: f64 = 6371.0;

/// What lies behind the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    /// Deep space: no light.
    Black,
    /// The Earth below the orbit.
    Earth(EarthView),
}

impl Background {
    /// Short name for metadata and file names.
    pub fn name(&self) -> &'static str {
        match self {
            Background::Black => "black",
            Background::Earth(_) => "earth",
        }
    }
}

/// Geometry of the Earth behind the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarthView {
    /// Unit vector from the camera to the Earth's centre, camera frame.
    pub nadir: Vector3<f64>,
    /// Orbit altitude, km.
    pub altitude_km: f64,
    /// Axis (camera frame) about which the ground turns, and the rate, rad/s.
    pub spin_axis: Vector3<f64>,
    /// Angular rate of the ground about `spin_axis`, rad/s (orbital rate at LEO ≈ 0.0011).
    pub spin_rate: f64,
    /// Offset of the surface pattern (picks a different patch of the planet).
    pub texture_seed: u64,
}

impl EarthView {
    /// Earth with its centre `off_boresight_deg` from the boresight, in the direction `roll_deg`
    /// about it, at `altitude_km`. The limb is at asin(R / (R + h)) from nadir (≈ 68° at 500 km).
    pub fn new(off_boresight_deg: f64, roll_deg: f64, altitude_km: f64, texture_seed: u64) -> Self {
        let (th, ph) = (off_boresight_deg.to_radians(), roll_deg.to_radians());
        let nadir = Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
        let along = Vector3::z().cross(&nadir);
        let spin_axis = if along.norm() > 1e-6 {
            along.normalize()
        } else {
            Vector3::x()
        };
        let r = EARTH_RADIUS_KM + altitude_km;
        Self {
            nadir,
            altitude_km,
            spin_axis,
            spin_rate: (398_600.0 / r.powi(3)).sqrt(),
            texture_seed,
        }
    }

    /// Rotation from the camera frame into the Earth-fixed frame of the surface texture at `t_s`.
    pub fn spin_at(&self, t_s: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Unit::new_normalize(self.spin_axis), -self.spin_rate * t_s)
    }

    /// Radiance (linear RGB) seen along the unit camera-frame ray `d`, with the sun along `sun`
    /// (unit, camera frame) and the ground turned by `spin` ([`Self::spin_at`]).
    pub fn radiance(
        &self,
        d: &Vector3<f64>,
        sun: &Vector3<f64>,
        spin: &Rotation3<f64>,
    ) -> [f32; 3] {
        let dist = EARTH_RADIUS_KM + self.altitude_km;
        let centre = self.nadir * dist;
        let b = d.dot(&centre);
        let disc = b * b - (dist * dist - EARTH_RADIUS_KM * EARTH_RADIUS_KM);
        if disc < 0.0 || b <= 0.0 {
            // thin glow just above the limb
            let miss = (dist * dist - b * b).max(0.0).sqrt() - EARTH_RADIUS_KM;
            if b > 0.0 && miss < 80.0 {
                let k = (1.0 - miss / 80.0) as f32;
                let lit = (0.5 - 0.5 * sun.dot(&self.nadir)).clamp(0.0, 1.0) as f32;
                return [0.05 * k * k * lit, 0.09 * k * k * lit, 0.2 * k * k * lit];
            }
            return [0.0; 3];
        }
        let s = b - disc.sqrt();
        let n = (d * s - centre) / EARTH_RADIUS_KM; // outward surface normal
        let q = spin * n;
        let off = (self.texture_seed % 1000) as f32 * 3.7;
        // features of tens of km: a 18° view from LEO spans a few hundred km of ground
        const LAND_FREQ: f32 = 90.0;
        let (x, y, z) = (
            q.x as f32 * LAND_FREQ + off,
            q.y as f32 * LAND_FREQ,
            q.z as f32 * LAND_FREQ,
        );
        let land = fbm3(x, y, z, 4, self.texture_seed);
        let cloud = fbm3(x * 2.3, y * 2.3, z * 2.3, 4, self.texture_seed ^ 0xC10D);
        let mut albedo = if land > 0.55 {
            let g = ((land - 0.55) * 4.0).min(1.0);
            [0.16 + 0.2 * g, 0.20 + 0.12 * g, 0.10 + 0.08 * g]
        } else {
            [0.03, 0.07, 0.16]
        };
        let c = ((cloud - 0.5) * 3.0).clamp(0.0, 1.0);
        for a in &mut albedo {
            *a = *a * (1.0 - c) + 0.8 * c;
        }
        let lambert = n.dot(sun).max(0.0) as f32;
        // haze towards the limb, where the line of sight grazes the atmosphere
        let grazing = (1.0 - (-d).dot(&n).clamp(0.0, 1.0)) as f32;
        let haze = grazing.powi(4) * 0.4;
        let mut out = [0.0f32; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let sky = [0.35, 0.5, 0.85][k];
            *o = ((albedo[k] * (1.0 - haze) + sky * haze) * lambert).max(0.0);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limb_is_where_geometry_puts_it() {
        let e = EarthView::new(0.0, 0.0, 500.0, 1);
        let sun = Vector3::new(0.0, 0.0, -1.0).normalize(); // sun behind the camera: Earth lit
        let limb = (EARTH_RADIUS_KM / (EARTH_RADIUS_KM + 500.0)).asin();
        let inside = Vector3::new((limb - 0.01).sin(), 0.0, (limb - 0.01).cos());
        let outside = Vector3::new((limb + 0.05).sin(), 0.0, (limb + 0.05).cos());
        let sun_over = (e.nadir * -1.0).normalize();
        assert!(
            e.radiance(&inside, &sun_over, &e.spin_at(0.0))
                .iter()
                .sum::<f32>()
                > 0.0
        );
        assert_eq!(e.radiance(&outside, &sun, &e.spin_at(0.0)), [0.0; 3]);
        assert!(e.spin_rate > 0.001 && e.spin_rate < 0.0012);
    }

    #[test]
    fn night_side_is_dark() {
        let e = EarthView::new(0.0, 0.0, 500.0, 1);
        let sun_behind_earth = e.nadir;
        assert_eq!(
            e.radiance(&Vector3::z(), &sun_behind_earth, &e.spin_at(0.0)),
            [0.0; 3]
        );
    }
}
