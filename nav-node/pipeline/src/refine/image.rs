//! The image term: each visible model edge sampled along its projection, its image edge located
//! per sample ([`super::edges`]), the points that agree along the edge added to the normal
//! equations.
//!
//! Visible model edges are the silhouette (a front face beside a back face or a border) and
//! creases between two front faces; visibility is checked in the z-buffer. A finish line
//! parallel to a crease, or a shading step beside it, is not told apart by its direction: creases
//! are weighted with their own, wider σ (`crease_sigma_px`, twice the silhouettes' in the shipped
//! configs), which a silhouette against the background does not need.

use nalgebra::Vector3;

use super::depth::depth_pixel_px;
use super::edges::{EdgeFinder, EdgeSearch, contour_search};
use super::model::Edge;
use super::normal::{Normal, Robust, TermStats, jacobian};
use super::raster::{NO_FACE, Raster, nearest};
use super::view::FrameView;

/// Which model face each image point sees: a z-buffer of the model at the current pose, at
/// the image's resolution or a coarser one (the depth map's), with the scale from image pixels
/// to its pixels.
#[derive(Debug, Clone, Copy)]
pub struct Visibility<'a> {
    /// The z-buffer.
    pub raster: &'a Raster,
    /// Its pixels per image pixel, x and y (1 at the image's resolution, 0.5 at half).
    pub scale: (f64, f64),
}

impl Visibility<'_> {
    /// The face drawn at image point `u` (the nearest pixel of the z-buffer).
    fn face_at(&self, u: (f64, f64)) -> u32 {
        self.raster
            .face_at(nearest(u.0 * self.scale.0), nearest(u.1 * self.scale.1))
    }

    /// Whether a face for which `ours` holds is drawn within an image pixel of `u` (in the
    /// z-buffer's pixels covering ±1 image pixel about it).
    fn near(&self, u: (f64, f64), ours: impl Fn(u32) -> bool) -> bool {
        let (sx, sy) = self.scale;
        let (x0, x1) = (nearest((u.0 - 1.0) * sx), nearest((u.0 + 1.0) * sx));
        let (y0, y1) = (nearest((u.1 - 1.0) * sy), nearest((u.1 + 1.0) * sy));
        (y0..=y1).any(|y| {
            (x0..=x1).any(|x| {
                let f = self.raster.face_at(x, y);
                f != NO_FACE && ours(f)
            })
        })
    }
}

/// Which way from `u` along ±`n` the background is, for a sample of a model edge drawn at the
/// current pose: `Some(1.0)` along `n`, `Some(-1.0)` against it, when the model is drawn on
/// one side (by one of the edge's faces) and nothing on the other, i.e. a point of the outer
/// contour; `None` otherwise (a crease, or a silhouette in front of another part).
fn background_side(vis: &Visibility<'_>, e: &Edge, u: (f64, f64), n: (f64, f64)) -> Option<f64> {
    const AWAY_PX: f64 = 2.0;
    let at = |s: f64| vis.face_at((u.0 + s * n.0, u.1 + s * n.1));
    let ours = |f: u32| e.has_face(f);
    let (plus, minus) = (at(AWAY_PX), at(-AWAY_PX));
    match (plus == NO_FACE, minus == NO_FACE) {
        (true, false) if ours(minus) => Some(1.0),
        (false, true) if ours(plus) => Some(-1.0),
        _ => None,
    }
}

/// How a model edge is seen in the image at this pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    /// Not at all: both faces turned away, or two front faces meeting smoothly.
    No,
    /// On the silhouette: a front face beside a back face, or a front face's border.
    Silhouette,
    /// A crease between two front faces.
    Crease,
}

/// How the model edge is seen in the image at this pose ([`Seen`]).
fn edge_shows(e: &Edge, front: &[bool]) -> Seen {
    let f0 = front[e.faces[0] as usize];
    let f1 = (e.faces[1] != u32::MAX).then(|| front[e.faces[1] as usize]);
    // a double-sided sheet seen from its other side: the reversed faces are in front
    let (f0, f1) = match (f0, f1) {
        (false, Some(false)) if e.backs[0] != u32::MAX => (true, Some(true)),
        other => other,
    };
    match (f0, f1) {
        (true, None) => Seen::Silhouette,
        (f0, Some(f1)) if f0 != f1 => Seen::Silhouette,
        (true, Some(true)) if e.crease => Seen::Crease,
        _ => Seen::No,
    }
}

/// Most samples taken along one model edge.
const PER_EDGE: usize = 48;

/// One image edge point found for a model edge sample.
#[derive(Clone, Copy, Default)]
struct Found {
    p: Vector3<f64>,
    off: f64,
    /// σ of its position, px.
    sigma: f64,
}

/// The image term at the pose of the model edges' camera-frame end points `ends` (the same
/// order as `edges`), with visibility from `vis` (rendered at the same pose); `finder`
/// locates the image edges ([`super::edges::GreySearch`] in flight).
///
/// The points found along one model edge must agree: a true image edge gives offsets that vary
/// smoothly along it, texture gives scattered ones. Points further than a pixel (or two median
/// absolute deviations) from their edge's median offset are dropped, and an edge where fewer
/// than half agree is dropped whole.
#[allow(clippy::too_many_arguments)]
pub fn image_term(
    frame: &FrameView<'_>,
    vis: &Visibility<'_>,
    edges: &[Edge],
    ends: &[[Vector3<f64>; 2]],
    front: &[bool],
    t: &Vector3<f64>,
    search_cfg: &EdgeSearch,
    robust: &Robust,
    finder: &mut dyn EdgeFinder,
    normal: &mut Normal,
) -> TermStats {
    let k = &frame.k;
    let mut stats = TermStats::default();
    let mut samples = 0usize;
    let mut found = [Found::default(); PER_EDGE];
    let mut offs = [0.0f64; PER_EDGE];
    for (index, (e, [a, b])) in edges.iter().zip(ends).enumerate() {
        let seen = edge_shows(e, front);
        if a.z < 0.05 || b.z < 0.05 || seen == Seen::No {
            continue;
        }
        // a crease's grey step is less sure than a silhouette's against the background: the
        // faces' texture and shading beside it
        let edge_sigma = match seen {
            Seen::Crease => search_cfg.crease_sigma_px,
            _ => search_cfg.sigma_px,
        };
        let (pa, pb) = (k.project(a), k.project(b));
        let (dx, dy) = (pb.0 - pa.0, pb.1 - pa.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 2.0 * search_cfg.step_px {
            continue;
        }
        let n = (-dy / len, dx / len);
        let count = ((len / search_cfg.step_px).floor() as usize).min(PER_EDGE);
        let mut m = 0;
        for i in 0..count {
            if samples >= search_cfg.max_samples {
                break;
            }
            let s = (i as f64 + 0.5) / count as f64;
            let p = a + (b - a) * s;
            let u = k.project(&p);
            // visible: one of the edge's faces is drawn next to it
            let seen = vis.near(u, |f| e.has_face(f));
            if !seen {
                continue;
            }
            let hit = match search_cfg.contour {
                // the outer contour alone, in the depth map: the other edges (creases,
                // silhouettes in front of other parts) would be found in the grey levels, with
                // the clutter a wide search meets there
                Some(c) => {
                    let Some(side) = background_side(vis, e, u, n) else {
                        continue;
                    };
                    samples += 1;
                    // a depth pixel's width, in RGB px, is the contour's position noise
                    contour_search(frame, u, (side * n.0, side * n.1), c.range_px)
                        .map(|off| (side * off, depth_pixel_px(frame)))
                }
                None => {
                    samples += 1;
                    finder
                        .find(frame, index, u, n, search_cfg)
                        .map(|off| (off, edge_sigma))
                }
            };
            if let Some((off, sigma)) = hit {
                found[m] = Found { p, off, sigma };
                offs[m] = off;
                m += 1;
            }
        }
        if m < 3 {
            continue;
        }
        let med = median(&mut offs[..m]);
        for (o, f) in offs[..m].iter_mut().zip(&found[..m]) {
            *o = (f.off - med).abs();
        }
        let mad = median(&mut offs[..m]);
        let tol = (2.0 * mad).max(1.0);
        let agree = found[..m]
            .iter()
            .filter(|f| (f.off - med).abs() <= tol)
            .count();
        if 2 * agree < m {
            continue;
        }
        for f in found[..m].iter().filter(|f| (f.off - med).abs() <= tol) {
            let (p, r) = (f.p, -f.off);
            let zr = r / f.sigma;
            stats.count(zr, robust);
            let w = robust.weight(zr) / (f.sigma * f.sigma);
            if w <= 0.0 {
                continue;
            }
            // d(n·π(P))/dP, then P moves by ω × (P − t) + v
            let w3 = Vector3::new(
                n.0 * k.fx / p.z,
                n.1 * k.fy / p.z,
                -(n.0 * k.fx * p.x + n.1 * k.fy * p.y) / (p.z * p.z),
            );
            normal.add(&jacobian((p - t).cross(&w3), w3), r, w);
        }
    }
    stats.samples = samples as u32;
    stats
}

/// Median of `v` (reordered in place; the upper one of an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    v[v.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A double-sided sheet (each triangle drawn again reversed, as the mock-up's dish is): its
    /// edges show as they would on a sheet seen from either side, a flat one's inner edge not
    /// at all (it showed as a silhouette, as the sheet's front and back faces were its two
    /// faces), its border as a silhouette, a fold beyond the crease angle as a crease.
    #[test]
    fn a_double_sided_sheet_shows_its_border_and_its_folds_only_from_either_side() {
        use super::super::model::TargetModel;
        // a square of two triangles, flat (z = 0) or folded along its diagonal (z = 1 at two
        // opposite corners: the halves meet at about 110°)
        for fold in [0.0, 1.0] {
            let v = [
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(1.0, 0.0, fold),
                Vector3::new(1.0, 1.0, 0.0),
                Vector3::new(0.0, 1.0, fold),
            ];
            let tris = [[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]];
            let m = TargetModel::from_mesh(&v, &tris, 25.0).unwrap();
            assert_eq!(m.edges.len(), 5);
            for eye in [Vector3::new(0.3, 0.6, 5.0), Vector3::new(0.6, 0.3, -5.0)] {
                let front: Vec<bool> = m
                    .faces
                    .iter()
                    .zip(&m.normals)
                    .map(|(f, n)| n.dot(&(f[0] - eye)) < 0.0)
                    .collect();
                for e in &m.edges {
                    let diagonal = (e.a - e.b).xy().norm() > 1.2;
                    let expected = match (diagonal, fold > 0.0) {
                        (false, _) => Seen::Silhouette,
                        (true, false) => Seen::No,
                        (true, true) => Seen::Crease,
                    };
                    assert_eq!(
                        edge_shows(e, &front),
                        expected,
                        "fold {fold} eye {eye} {e:?}"
                    );
                }
            }
        }
    }
}
