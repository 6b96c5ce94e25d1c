//! The geometry the node (`nav-pipeline`), the feeder (`sim-feeder`) and the recording crate
//! (`nav-recording`) share, defined once: the scale between two pixel grids over the same field
//! of view (the depth map's and the image's, DESIGN §4), and the angle between two rotations.

#![warn(missing_docs)]

use nalgebra::{Rotation3, UnitQuaternion};

/// Pixels of a grid of `to` pixels per pixel of a grid of `from` pixels along the same axis of
/// the same field of view (pixel centres at integer coordinates, the first and last on the
/// field's edges: DESIGN §4): (to − 1) / (from − 1), grids of fewer than two pixels taken as two.
/// The depth map's scale against the image's is `grid_scale(depth, rgb)`, the image's against
/// the depth map's `grid_scale(rgb, depth)`.
pub fn grid_scale(to: usize, from: usize) -> f64 {
    (to.max(2) as f64 - 1.0) / (from.max(2) as f64 - 1.0)
}

/// Angle between two rotations, rad: the geodesic distance on SO(3), through the quaternion of
/// `a⁻¹ b`, which keeps its precision near zero (the arc cosine of the trace does not).
pub fn angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let q = UnitQuaternion::from_rotation_matrix(&(a.inverse() * b));
    2.0 * q.imag().norm().atan2(q.w.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    #[test]
    fn the_shipped_grids_scale_by_their_pixel_counts_less_one() {
        assert_eq!(grid_scale(203, 405), 202.0 / 404.0);
        assert_eq!(grid_scale(405, 203), 2.0);
        assert_eq!(grid_scale(1, 1), 1.0);
        assert_eq!(grid_scale(0, 640), 1.0 / 639.0);
    }

    proptest! {
        /// A rotation by θ about any axis is θ from where it started, either way round, and
        /// precise at small angles.
        #[test]
        fn a_rotation_by_theta_is_theta_away(
            theta in 1e-9f64..3.1,
            axis in prop::array::uniform3(-1.0f64..1.0),
            start in prop::array::uniform3(-3.0f64..3.0),
        ) {
            let axis = Vector3::from(axis);
            prop_assume!(axis.norm() > 0.1);
            let a = Rotation3::new(Vector3::from(start));
            let b = Rotation3::new(axis.normalize() * theta) * a;
            let tol = 1e-12 + 1e-9 * theta;
            prop_assert!((angle_between(&a, &b) - theta).abs() < tol);
            prop_assert!((angle_between(&b, &a) - theta).abs() < tol);
        }
    }
}
