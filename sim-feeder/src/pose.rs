//! Poses (DESIGN §4, from nav-recording) and the envelope's attitude parametrisation (DESIGN §9).

use nalgebra::{Rotation3, Vector3};
pub use nav_recording::pose::*;

/// Attitude of the operating envelope (DESIGN §9): R = Ry(α)·Rx(β)·Rz(γ), elementary rotations
/// about the camera axes, angles in radians.
pub(crate) fn envelope_attitude(alpha: f64, beta: f64, gamma: f64) -> Rotation3<f64> {
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), alpha);
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), beta);
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), gamma);
    ry * rx * rz
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_attitude_order_is_y_then_x_then_z() {
        // Rz acts first: the target's +X axis rotated by γ about Z, then β about X, then α about Y.
        let r = envelope_attitude(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
        let v = r * Vector3::x();
        assert!((v - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }
}
