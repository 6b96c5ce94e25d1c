//! The refinement on synthetic frames of a known box at a known pose: exact depth from the
//! z-buffer, and an image rendered 4×4 supersampled (so edges fall between pixels as a camera's
//! do), each face its own grey level. This file holds the fixtures; each stage's tests are in the
//! file of its name.

mod acquire;
mod gate;
mod placement;
mod solver;
mod terms;

use nav_msgs::FrameHeader;

use super::*;
use crate::so3;

pub(super) const W: usize = 405;
pub(super) const H: usize = 281;
pub(super) const DW: usize = 203;
pub(super) const DH: usize = 141;

pub(super) fn k() -> Pinhole {
    Pinhole {
        fx: 1278.5,
        fy: 1278.5,
        cx: 202.0,
        cy: 140.0,
        width: W,
        height: H,
    }
}

/// A box of the given half-sizes about the origin, outward faces.
pub(super) fn cuboid(hx: f64, hy: f64, hz: f64) -> TargetModel {
    let (v, tris) = model::tests::box_mesh([hx, hy, hz], Vector3::zeros());
    TargetModel::from_mesh(&v, &tris, 25.0).unwrap()
}

/// Header and payload of the model at (r, t): exact depth, supersampled shaded image.
pub(super) fn frame(
    model: &TargetModel,
    r: &Rotation3<f64>,
    t: &Vector3<f64>,
    image: bool,
    depth: bool,
) -> (FrameHeader, Vec<u8>) {
    let layout = nav_ipc::FrameLayout::new(W as u32, H as u32, DW as u32, DH as u32).unwrap();
    let header = layout.header(0, 0, [1278.5, 1278.5, 202.0, 140.0], 0);
    let mut payload = vec![0u8; layout.payload_len as usize];
    let faces: Vec<_> = model.faces.iter().map(|f| f.map(|p| r * p + t)).collect();
    if depth {
        let kd = k().scaled_to(DW, DH);
        let mut rd = Raster::new(kd);
        rd.render(kd, &faces, None);
        for y in 0..DH {
            for x in 0..DW {
                let z = rd.depth_at(x, y);
                let z = if z.is_finite() { z } else { 0.0 };
                let o = header.depth.offset as usize + y * header.depth.stride as usize + x * 4;
                payload[o..o + 4].copy_from_slice(&z.to_le_bytes());
            }
        }
    }
    if image {
        let s = 4usize;
        let kf = Pinhole {
            fx: 1278.5 * s as f64,
            fy: 1278.5 * s as f64,
            cx: 202.0 * s as f64 + 1.5,
            cy: 140.0 * s as f64 + 1.5,
            width: W * s,
            height: H * s,
        };
        let mut rf = Raster::new(kf);
        rf.render(kf, &faces, None);
        let light = Vector3::new(0.3, -0.5, -1.0).normalize();
        for y in 0..H {
            for x in 0..W {
                let mut sum = 0.0;
                for dy in 0..s {
                    for dx in 0..s {
                        let f = rf.face_at((x * s + dx) as i64, (y * s + dy) as i64);
                        if f != raster::NO_FACE {
                            let n = r * model.normals[f as usize];
                            sum += 40.0 + 200.0 * (-n.dot(&light)).max(0.0);
                        }
                    }
                }
                let v = (sum / (s * s) as f64).round() as u8;
                let o = y * header.rgb.stride as usize + x * 3;
                payload[o..o + 3].copy_from_slice(&[v, v, v]);
            }
        }
    }
    (header, payload)
}

pub(super) fn view<'a>(h: &'a FrameHeader, b: &'a [u8]) -> FrameView<'a> {
    FrameView {
        payload: b,
        rgb: &h.rgb,
        depth: &h.depth,
        k: k(),
    }
}

pub(super) fn truth() -> (Rotation3<f64>, Vector3<f64>) {
    let r = Rotation3::from_euler_angles(0.45, 0.6, 0.2);
    (r, Vector3::new(0.012, -0.008, 1.3))
}

pub(super) fn perturbed(
    r: &Rotation3<f64>,
    t: &Vector3<f64>,
    deg: f64,
    m: f64,
) -> (Rotation3<f64>, Vector3<f64>) {
    let w = Vector3::new(0.6, -0.5, 0.62).normalize() * deg.to_radians();
    (
        so3::exp(&w) * r,
        t + Vector3::new(0.5, 0.7, -0.5).normalize() * m,
    )
}

pub(super) fn cfg(depth: bool, image: bool) -> RefineConfig {
    RefineConfig {
        enabled: true,
        depth_term: depth,
        image_term: image,
        max_iterations: 30,
        covariance_scale: 1.0,
        ..RefineConfig::default()
    }
}

pub(super) const GRIDS: Grids = Grids {
    rgb: (W, H),
    depth: (DW, DH),
};

/// The image edges exactly where the model's edges project at the true pose: where the
/// search line u + s·n crosses the true projection of the same model edge. The image term's
/// geometry (residuals, Jacobian, the iteration) is then tested alone, without how precisely
/// edges are located in sampled grey levels (the next test).
pub(super) struct ExactEdges {
    pub(super) edges: Vec<model::Edge>,
    pub(super) r: Rotation3<f64>,
    pub(super) t: Vector3<f64>,
}

impl EdgeFinder for ExactEdges {
    fn find(
        &mut self,
        frame: &FrameView<'_>,
        edge: usize,
        u: (f64, f64),
        n: (f64, f64),
        _s: &EdgeSearch,
    ) -> Option<f64> {
        let e = &self.edges[edge];
        let (a, b) = (
            frame.k.project(&(self.r * e.a + self.t)),
            frame.k.project(&(self.r * e.b + self.t)),
        );
        // normal of the true image line, then (u + s n − a)·m = 0
        let m = (-(b.1 - a.1), b.0 - a.0);
        let nm = n.0 * m.0 + n.1 * m.1;
        let len = (m.0 * m.0 + m.1 * m.1).sqrt();
        if nm.abs() < 0.5 * len {
            return None;
        }
        Some(((a.0 - u.0) * m.0 + (a.1 - u.1) * m.1) / nm)
    }
}
