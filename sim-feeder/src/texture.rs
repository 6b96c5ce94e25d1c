//! Procedural textures: lattice value noise and the surface patterns of [`crate::mesh::Pattern`].

use crate::mesh::Pattern;
use crate::rng::mix64;

#[inline]
fn lattice(ix: i64, iy: i64, iz: i64, salt: u64) -> f32 {
    let h = mix64(
        (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (iz as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
            ^ salt,
    );
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// 2-D value noise in [0, 1).
pub fn value_noise2(x: f32, y: f32, salt: u64) -> f32 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (smooth(x - fx), smooth(y - fy));
    let a = lattice(ix, iy, 0, salt);
    let b = lattice(ix + 1, iy, 0, salt);
    let c = lattice(ix, iy + 1, 0, salt);
    let d = lattice(ix + 1, iy + 1, 0, salt);
    let top = a + (b - a) * tx;
    let bottom = c + (d - c) * tx;
    top + (bottom - top) * ty
}

/// 3-D value noise in [0, 1).
pub fn value_noise3(x: f32, y: f32, z: f32, salt: u64) -> f32 {
    let (fx, fy, fz) = (x.floor(), y.floor(), z.floor());
    let (ix, iy, iz) = (fx as i64, fy as i64, fz as i64);
    let (tx, ty, tz) = (smooth(x - fx), smooth(y - fy), smooth(z - fz));
    let mut layer = [0.0f32; 2];
    for (k, l) in layer.iter_mut().enumerate() {
        let z = iz + k as i64;
        let a = lattice(ix, iy, z, salt);
        let b = lattice(ix + 1, iy, z, salt);
        let c = lattice(ix, iy + 1, z, salt);
        let d = lattice(ix + 1, iy + 1, z, salt);
        let top = a + (b - a) * tx;
        let bottom = c + (d - c) * tx;
        *l = top + (bottom - top) * ty;
    }
    layer[0] + (layer[1] - layer[0]) * tz
}

/// Fractal sum of `octaves` 3-D value noises, in [0, 1).
pub fn fbm3(x: f32, y: f32, z: f32, octaves: u32, salt: u64) -> f32 {
    let (mut sum, mut amp, mut freq, mut norm) = (0.0, 0.5, 1.0, 0.0);
    for o in 0..octaves {
        sum += amp * value_noise3(x * freq, y * freq, z * freq, salt.wrapping_add(o as u64));
        norm += amp;
        amp *= 0.5;
        freq *= 2.03;
    }
    sum / norm
}

/// Albedo multiplier of `pattern` at texture coordinates (u, v), metres.
pub fn pattern_gain(pattern: &Pattern, u: f32, v: f32, salt: u64) -> f32 {
    match *pattern {
        Pattern::Plain => 1.0,
        Pattern::Crinkle { scale_m, contrast } => {
            let (x, y) = (u / scale_m, v / scale_m);
            let n =
                0.65 * value_noise2(x, y, salt) + 0.35 * value_noise2(2.1 * x, 2.1 * y, salt ^ 1);
            1.0 + contrast * (2.0 * n - 1.0)
        }
        Pattern::Cells { pitch_m, gap_m } => {
            let fu = (u / pitch_m).rem_euclid(1.0) * pitch_m;
            let fv = (v / pitch_m).rem_euclid(1.0) * pitch_m;
            if fu < gap_m || fv < gap_m { 2.2 } else { 1.0 }
        }
        Pattern::Stripes { period_m, contrast } => {
            if (u / period_m).rem_euclid(1.0) < 0.5 {
                1.0
            } else {
                1.0 - contrast
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_bounded_and_continuous() {
        let mut prev = value_noise3(0.0, 0.3, 0.7, 5);
        for i in 1..1000 {
            let x = i as f32 * 0.001;
            let n = value_noise3(x, 0.3, 0.7, 5);
            assert!((0.0..1.0).contains(&n));
            assert!((n - prev).abs() < 0.01, "jump at {x}");
            prev = n;
        }
        let f = fbm3(1.5, 2.5, -3.5, 4, 9);
        assert!((0.0..1.0).contains(&f));
    }

    #[test]
    fn patterns_vary_over_a_face() {
        let crinkle = Pattern::Crinkle {
            scale_m: 0.004,
            contrast: 0.3,
        };
        let gains: Vec<f32> = (0..50)
            .map(|i| pattern_gain(&crinkle, i as f32 * 0.001, 0.01, 1))
            .collect();
        let (lo, hi) = gains
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &g| (a.min(g), b.max(g)));
        assert!(hi - lo > 0.1 && lo > 0.6 && hi < 1.4);
        assert_eq!(pattern_gain(&Pattern::Plain, 0.3, 0.2, 0), 1.0);
    }
}
