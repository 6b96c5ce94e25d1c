//! SO(3) arithmetic of the gate: residuals of a raw 3×3 block, nearest rotation, quaternions.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Residuals of a raw rotation estimate (DESIGN §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct So3Residuals {
    /// ‖RᵀR − I‖_F.
    pub orth: f64,
    /// det R.
    pub det: f64,
    /// All nine entries finite.
    pub finite: bool,
}

/// The rotation block of the 12-value head (R column by column) as a matrix.
pub fn rotation_from_head(p: &[f32; 12]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| p[c * 3 + r] as f64)
}

/// Residuals of `m`.
pub fn residuals(m: &Matrix3<f64>) -> So3Residuals {
    let finite = m.iter().all(|v| v.is_finite());
    if !finite {
        return So3Residuals {
            orth: f64::INFINITY,
            det: f64::NAN,
            finite,
        };
    }
    So3Residuals {
        orth: (m.transpose() * m - Matrix3::identity()).norm(),
        det: m.determinant(),
        finite,
    }
}

/// Nearest rotation to `m` in the Frobenius norm (SVD, with det +1 enforced).
pub fn project(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    Rotation3::from_matrix_unchecked(r)
}

/// Quaternion (w, x, y, z) of `r`, Hamilton, with w ≥ 0.
pub fn quaternion_wxyz(r: &Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// The rotation with row-major entries `m` (taken as a rotation, not projected).
pub fn rotation_from_row_major(m: &[f64; 9]) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(m))
}

/// Row-major entries of `r`.
pub fn row_major(r: &Rotation3<f64>) -> [f64; 9] {
    let m = r.matrix();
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

/// Angle between two rotations, rad (precise near zero): [`nav_geometry::angle_between`].
pub use nav_geometry::angle_between;

/// Rotation by the rotation vector `w` (axis × angle, rad).
pub fn exp(w: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*w)
}

/// Rotation vector of `r` (axis × angle, rad).
pub fn log(r: &Rotation3<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn projection_of_a_perturbed_rotation_is_a_near_rotation(
            ax in -3.0..3.0f64, ay in -3.0..3.0f64, az in -3.0..3.0f64,
            n in proptest::collection::vec(-0.02..0.02f64, 9),
        ) {
            let r = Rotation3::new(Vector3::new(ax, ay, az));
            let noisy = r.matrix() + Matrix3::from_row_slice(&n);
            let p = project(&noisy);
            let res = residuals(p.matrix());
            prop_assert!(res.orth < 1e-9 && (res.det - 1.0).abs() < 1e-9);
            prop_assert!(angle_between(&p, &r) < 0.05);
            // a rotation projects to itself
            prop_assert!(angle_between(&project(r.matrix()), &r) < 1e-9);
            let q = quaternion_wxyz(&p);
            prop_assert!(q[0] >= 0.0 && (q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn reflections_and_garbage_show_in_the_residuals() {
        let reflect = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let r = residuals(&reflect);
        assert!(r.orth < 1e-12 && (r.det + 1.0).abs() < 1e-12);
        assert_eq!(project(&reflect).matrix().determinant().signum(), 1.0);
        let mut nan = Matrix3::identity();
        nan[(1, 1)] = f64::NAN;
        assert!(!residuals(&nan).finite);
        let scaled = Matrix3::identity() * 1.1;
        assert!(residuals(&scaled).orth > 0.3);
    }

    #[test]
    fn head_layout_is_column_major() {
        let mut p = [0f32; 12];
        p[1] = 5.0; // r21
        p[3] = 7.0; // r12
        let m = rotation_from_head(&p);
        assert_eq!((m[(1, 0)], m[(0, 1)]), (5.0, 7.0));
    }
}
