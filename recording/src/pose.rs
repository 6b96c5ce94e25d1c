//! Relative pose in the conventions of DESIGN §4: `x_C = R · x_R + t`.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Relative pose of the target in the camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// R: maps target-frame vectors into the camera frame.
    pub rotation: Rotation3<f64>,
    /// t: target origin in the camera frame, metres.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// A pose from R and t.
    pub fn new(rotation: Rotation3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// A pose from a Hamilton quaternion (w, x, y, z) of R (normalised here) and t.
    pub fn from_wxyz(q: [f64; 4], t: [f64; 3]) -> Self {
        let uq = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
        Self::new(uq.to_rotation_matrix(), Vector3::new(t[0], t[1], t[2]))
    }

    /// Quaternion of R, (w, x, y, z), with w ≥ 0 so that each rotation has one spelling.
    pub fn wxyz(&self) -> [f64; 4] {
        let q = UnitQuaternion::from_rotation_matrix(&self.rotation);
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.i, s * q.j, s * q.k]
    }

    /// The 12-value head layout: R column by column, then t (DESIGN §4).
    pub fn head12(&self) -> [f64; 12] {
        let m = self.rotation.matrix();
        let t = self.translation;
        [
            m[(0, 0)],
            m[(1, 0)],
            m[(2, 0)],
            m[(0, 1)],
            m[(1, 1)],
            m[(2, 1)],
            m[(0, 2)],
            m[(1, 2)],
            m[(2, 2)],
            t.x,
            t.y,
            t.z,
        ]
    }

    /// R row-major.
    pub fn rotation_row_major(&self) -> [f64; 9] {
        let m = self.rotation.matrix();
        [
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 0)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 0)],
            m[(2, 1)],
            m[(2, 2)],
        ]
    }

    /// Maps a target-frame point into the camera frame.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }
}

/// Angle in radians between two rotations (geodesic distance on SO(3)):
/// [`nav_geometry::angle_between`].
pub use nav_geometry::angle_between as rotation_angle_between;

/// Rotation from a row-major matrix (no projection; the caller knows it is orthonormal).
pub fn rotation_from_row_major(r: &[f64; 9]) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// R = Ry(a)·Rx(b)·Rz(g), as the scenarios build attitudes.
    fn attitude(a: f64, b: f64, g: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::y_axis(), a)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), b)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), g)
    }

    proptest! {
        #[test]
        fn quaternion_round_trip_and_sign(a in 0.0..std::f64::consts::TAU, b in -0.3..0.3f64, g in -0.3..0.3f64) {
            let p = Pose::new(attitude(a, b, g), Vector3::new(0.1, -0.05, 2.0));
            let q = p.wxyz();
            prop_assert!(q[0] >= 0.0);
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            prop_assert!((norm - 1.0).abs() < 1e-12);
            let back = Pose::from_wxyz(q, [0.1, -0.05, 2.0]);
            prop_assert!(rotation_angle_between(&p.rotation, &back.rotation) < 1e-9);
            // the negated quaternion is the same rotation
            let neg = Pose::from_wxyz([-q[0], -q[1], -q[2], -q[3]], [0.0; 3]);
            prop_assert!(rotation_angle_between(&p.rotation, &neg.rotation) < 1e-9);
        }
    }

    #[test]
    fn head12_is_column_major_rotation_then_translation() {
        let p = Pose::new(attitude(0.3, 0.1, -0.2), Vector3::new(1.0, 2.0, 3.0));
        let h = p.head12();
        let m = p.rotation.matrix();
        assert_eq!(h[1], m[(1, 0)]);
        assert_eq!(h[3], m[(0, 1)]);
        assert_eq!(&h[9..], &[1.0, 2.0, 3.0]);
        let rm = p.rotation_row_major();
        assert_eq!(rm[1], m[(0, 1)]);
    }
}
