//! Camera geometry (DESIGN §4): pinhole intrinsics of the RGB image and of the depth map.
//!
//! Pixel centres sit at integer coordinates: pixel (u, v) spans u − ½ … u + ½, so the principal
//! point of a centred camera is ((W − 1)/2, (H − 1)/2). The depth map shares the optical centre
//! and covers the same field: depth pixel i sits at RGB coordinate i · (W − 1)/(W_d − 1).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics of one image plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// Projects a camera-frame point to pixel coordinates; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        (p.z > 1e-9).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// Horizontal field of view, degrees (edge to edge of the outer pixels).
    pub fn hfov_deg(&self) -> f64 {
        2.0 * (self.width as f64 / 2.0 / self.fx).atan().to_degrees()
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// 3×3 camera matrix K, row-major.
    pub fn k(&self) -> [f64; 9] {
        [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]
    }
}

/// The camera: RGB intrinsics and depth intrinsics with a common optical centre and axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// RGB image.
    pub rgb: Intrinsics,
    /// Depth map.
    pub depth: Intrinsics,
}

/// Why a camera description is unusable.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// A dimension is zero or too large for the wire contract.
    #[error("camera {plane} size {width}x{height} is out of range (1..=8192 pixels per side)")]
    Size {
        /// `rgb` or `depth`.
        plane: &'static str,
        /// Width given.
        width: u32,
        /// Height given.
        height: u32,
    },
    /// The field of view is not in (0, 170) degrees.
    #[error("camera horizontal field of view {0} deg is out of range (0, 170)")]
    Fov(f64),
    /// An intrinsic value is not a positive finite number.
    #[error("camera {plane} intrinsic {name} = {value} is not a positive finite number")]
    Intrinsic {
        /// `rgb` or `depth`.
        plane: &'static str,
        /// fx, fy, cx or cy.
        name: &'static str,
        /// Value given.
        value: f64,
    },
}

/// Horizontal field of view of the default camera (DESIGN §4), degrees.
pub const DEFAULT_HFOV_DEG: f64 = 18.0;
/// RGB size of the default camera (DESIGN §4), pixels.
pub const DEFAULT_RGB_SIZE: (u32, u32) = (405, 281);
/// Depth size of the default camera (DESIGN §4), pixels.
pub const DEFAULT_DEPTH_SIZE: (u32, u32) = (203, 141);

impl CameraModel {
    /// Default camera of DESIGN §4: Lytro Illum processed resolution, RGB 405 × 281, depth
    /// 203 × 141, 18° horizontal field of view, square pixels.
    pub fn default_camera() -> Self {
        let ((w, h), (dw, dh)) = (DEFAULT_RGB_SIZE, DEFAULT_DEPTH_SIZE);
        Self::from_fov(w, h, dw, dh, DEFAULT_HFOV_DEG).expect("the default camera is valid")
    }

    /// A centred camera with square pixels from its sizes and horizontal field of view.
    pub fn from_fov(
        width: u32,
        height: u32,
        depth_width: u32,
        depth_height: u32,
        hfov_deg: f64,
    ) -> Result<Self, CameraError> {
        check_size("rgb", width, height)?;
        check_size("depth", depth_width, depth_height)?;
        if !(hfov_deg > 0.0 && hfov_deg < 170.0) {
            return Err(CameraError::Fov(hfov_deg));
        }
        let fx = width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        let rgb = Intrinsics {
            width,
            height,
            fx,
            fy: fx,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
        };
        Self::with_depth_size(rgb, depth_width, depth_height)
    }

    /// A camera from explicit RGB intrinsics; the depth map covers the same field at its size.
    pub fn with_depth_size(
        rgb: Intrinsics,
        depth_width: u32,
        depth_height: u32,
    ) -> Result<Self, CameraError> {
        check_size("rgb", rgb.width, rgb.height)?;
        check_size("depth", depth_width, depth_height)?;
        let sx = nav_geometry::grid_scale(depth_width as usize, rgb.width as usize);
        let sy = nav_geometry::grid_scale(depth_height as usize, rgb.height as usize);
        let depth = Intrinsics {
            width: depth_width,
            height: depth_height,
            fx: rgb.fx * sx,
            fy: rgb.fy * sy,
            cx: rgb.cx * sx,
            cy: rgb.cy * sy,
        };
        let cam = Self { rgb, depth };
        cam.validate()?;
        Ok(cam)
    }

    /// Checks sizes and intrinsics.
    pub fn validate(&self) -> Result<(), CameraError> {
        for (plane, k) in [("rgb", &self.rgb), ("depth", &self.depth)] {
            check_size(plane, k.width, k.height)?;
            for (name, value) in [("fx", k.fx), ("fy", k.fy), ("cx", k.cx), ("cy", k.cy)] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(CameraError::Intrinsic { plane, name, value });
                }
            }
        }
        Ok(())
    }
}

fn check_size(plane: &'static str, width: u32, height: u32) -> Result<(), CameraError> {
    if width == 0 || height == 0 || width > 8192 || height > 8192 {
        return Err(CameraError::Size {
            plane,
            width,
            height,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_matches_design() {
        let c = CameraModel::default_camera();
        assert_eq!((c.rgb.width, c.rgb.height), (405, 281));
        assert_eq!((c.depth.width, c.depth.height), (203, 141));
        assert!((c.rgb.hfov_deg() - 18.0).abs() < 1e-9);
        assert_eq!(c.rgb.fx, c.rgb.fy);
        // depth pixel i sits at RGB coordinate 2i
        assert!((c.depth.fx * 2.0 - c.rgb.fx).abs() < 1e-9);
        assert!((c.depth.cx * 2.0 - c.rgb.cx).abs() < 1e-9);
    }

    #[test]
    fn optical_axis_projects_to_principal_point() {
        let c = CameraModel::default_camera();
        let (u, v) = c.rgb.project(&Vector3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!((u, v), (202.0, 140.0));
        assert!(c.rgb.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn bad_geometry_is_named() {
        let e = CameraModel::from_fov(0, 281, 203, 141, 18.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "camera rgb size 0x281 is out of range (1..=8192 pixels per side)"
        );
        assert!(CameraModel::from_fov(405, 281, 203, 141, 0.0).is_err());
    }
}
