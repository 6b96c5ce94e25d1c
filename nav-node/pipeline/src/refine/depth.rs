//! The depth stages of the refinement: the first translation step from the depth map alone
//! ([`centroid_shift`]), the depth term of every iteration ([`depth_term`]) and, at the end, the
//! measured surface the pose leaves uncovered ([`unexplained_depth`]).
//!
//! The depth term is a projective association. The model is rendered at the depth map's
//! resolution; each valid depth pixel on a model face gives the point-to-plane residual
//! r = n·(p − v₀) of its back-projected point p against that face's plane, with
//! σ = |n·ray| · k·z² (the depth error is along the ray). Exact planes, not interpolated depths;
//! holes and background simply give no residual.

use nalgebra::Vector3;

use super::normal::{FaceSums, Normal, Robust, TermStats};
use nav_geometry::grid_scale;

use super::raster::{NO_FACE, Pinhole, Raster};
use super::view::FrameView;

/// A first translation step from the depth map alone: the shift that brings the centroid of
/// the model's visible surface (rendered at the estimate) onto the centroid of the measured
/// points around it. It needs no association, so it works from errors of many centimetres,
/// where a projective association or an edge search of a few pixels would not.
///
/// `raster` holds the model rendered at the estimate on the depth map's grid `kd`.
pub fn centroid_shift(frame: &FrameView<'_>, raster: &Raster, kd: &Pinhole) -> Vector3<f64> {
    let [x0, x1, y0, y1] = raster.window;
    if x1 <= x0 || y1 <= y0 {
        return Vector3::zeros();
    }
    // the measured points are searched in the window grown by its own size on each side
    let (gx, gy) = (x1 - x0, y1 - y0);
    let (sx0, sx1) = (x0.saturating_sub(gx), (x1 + gx).min(kd.width));
    let (sy0, sy1) = (y0.saturating_sub(gy), (y1 + gy).min(kd.height));
    let (mut model, mut nm) = (Vector3::zeros(), 0usize);
    let (mut data, mut nd) = (Vector3::zeros(), 0usize);
    for y in sy0..sy1 {
        // `Pinhole::ray` from the render's tables (the same bits)
        let ray_y = raster.ray_y(y);
        for x in sx0..sx1 {
            let ray = Vector3::new(raster.ray_x(x), ray_y, 1.0);
            let zm = raster.depth_at(x, y) as f64;
            if zm.is_finite() {
                model += ray * zm;
                nm += 1;
            }
            let z = frame.depth_at(x, y) as f64;
            if z > 0.0 {
                data += ray * z;
                nd += 1;
            }
        }
    }
    if nm < 30 || nd < 30 {
        return Vector3::zeros();
    }
    data / nd as f64 - model / nm as f64
}

/// The depth term at the pose whose model faces (camera frame) `raster` was rendered from;
/// `translation_only` leaves rotation out of its Jacobian. `sums` holds one [`FaceSums`] per
/// face, all zero, and is left so.
#[allow(clippy::too_many_arguments)]
pub fn depth_term(
    frame: &FrameView<'_>,
    raster: &Raster,
    faces: &[[Vector3<f64>; 3]],
    normals: &[Vector3<f64>],
    t: &Vector3<f64>,
    sigma_per_m2: f64,
    robust: &Robust,
    translation_only: bool,
    sums: &mut [FaceSums],
    normal: &mut Normal,
) -> TermStats {
    let mut stats = TermStats::default();
    let [x0, x1, y0, y1] = raster.window;
    for y in y0..y1 {
        // `Pinhole::ray` from the render's tables (the same bits)
        let ray_y = raster.ray_y(y);
        for x in x0..x1 {
            let f = raster.face_at(x as i64, y as i64);
            if f == NO_FACE {
                continue;
            }
            let z = frame.depth_at(x, y) as f64;
            if z <= 0.0 {
                continue;
            }
            stats.samples += 1;
            let ray = Vector3::new(raster.ray_x(x), ray_y, 1.0);
            let p = ray * z;
            let (n, v0) = (normals[f as usize], faces[f as usize][0]);
            // the noise from the model's depth here, not the measured one: a weight that grew
            // with the measurement's own error would pull the fit towards the camera
            let zm = raster.depth_at(x, y) as f64;
            let sigma = (n.dot(&ray).abs().max(0.3) * sigma_per_m2 * zm * zm).max(1e-9);
            let r = n.dot(&(p - v0));
            // one division a pixel, not two
            let inv_sigma = 1.0 / sigma;
            let zr = r * inv_sigma;
            stats.count(zr, robust);
            let w = robust.weight(zr) * (inv_sigma * inv_sigma);
            if w > 0.0 {
                // the Jacobian at the model's point on this ray, not the measured one: one that
                // moved with the measurement's noise would correlate with the residual and bias
                // the rotation (errors in variables)
                sums[f as usize].add(&(ray * zm - t), r, w);
            }
        }
    }
    // each face's sums in face order (a fixed order: the same bits every run)
    for (s, n) in sums.iter_mut().zip(normals) {
        if s.w > 0.0 {
            normal.add_face(n, s, translation_only);
            *s = FaceSums::default();
        }
    }
    stats
}

/// The valid depth pixels in `raster`'s last window, widened by `margin` px each side, on
/// which the model drawn there has no face: measured surface the pose does not explain. The
/// background is beyond a range sensor's reach and gives no depth (as the outer contour's
/// search assumes too), so at the right pose these are only the few noisy pixels along the
/// target's border; a pose that leaves part of the target uncovered adds that part. The depth
/// term itself looks only at the model's pixels, so that a shifted or tilted pose which keeps
/// its own pixels on the surface costs it nothing.
pub fn unexplained_depth(frame: &FrameView<'_>, raster: &Raster, margin: usize) -> u32 {
    let [x0, x1, y0, y1] = raster.window;
    if x0 >= x1 || y0 >= y1 {
        return 0;
    }
    let w = raster.k.width.min(frame.depth.width as usize);
    let h = raster.k.height.min(frame.depth.height as usize);
    let (x0, x1) = (x0.saturating_sub(margin), (x1 + margin).min(w));
    let (y0, y1) = (y0.saturating_sub(margin), (y1 + margin).min(h));
    let mut n = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            if raster.face_at(x as i64, y as i64) == NO_FACE && frame.depth_at(x, y) > 0.0 {
                n += 1;
            }
        }
    }
    n
}

/// Width of a depth pixel in RGB px (the larger of the two axes').
pub fn depth_pixel_px(frame: &FrameView<'_>) -> f64 {
    let ratio = |rgb: u32, depth: u32| grid_scale(rgb as usize, depth as usize);
    ratio(frame.rgb.width, frame.depth.width).max(ratio(frame.rgb.height, frame.depth.height))
}
