//! The target as it really is: the node's mesh with a [`Sample`]'s model errors. A part is all
//! faces of one material (the mock-up gives each part its own finish; an OBJ its `usemtl`
//! groups).
//!
//! - `target.appendage`: a boom with a panel at its end, out from the middle of one side of the
//!   mesh's bounding box (±X or ±Y, drawn), a part the node's model lacks;
//! - `target.missing_part`: one part, not the largest, left out;
//! - `target.moved_part`: one part moved by `moved_part_m` in a drawn direction;
//! - `target.albedo_gain`, `light.specular_gain`, `light.shininess_gain`: every material's
//!   reflectance scaled (albedo and specular kept within [0, 1]).

use nalgebra::Vector3;

use super::Sample;
use super::stream;
use crate::mesh::{Material, Mesh, Pattern};

/// The varied mesh and what was done to it (for the recording's metadata: `appendage`,
/// `missing_part`, `moved_part`), or `None` when the sample leaves the target as its mesh.
pub(crate) fn varied_mesh(base: &Mesh, s: &Sample) -> Option<(Mesh, Vec<(String, String)>)> {
    let keys = [
        "target.appendage",
        "target.missing_part",
        "target.moved_part",
        "target.albedo_gain",
        "light.specular_gain",
        "light.shininess_gain",
    ];
    if keys.iter().all(|k| s.get(k).is_none()) {
        return None;
    }
    let mut m = base.clone();
    let mut rng = s.rng(stream::TARGET);
    // draws in a fixed order, whether or not each is used, so that one key does not shift another
    let appendage_u = rng.uniform();
    let side = (rng.uniform() * 4.0) as usize % 4;
    let missing_u = rng.uniform();
    let moved_u = rng.uniform();
    let pick_missing = rng.uniform();
    let pick_moved = rng.uniform();
    let dir = Vector3::from(rng.unit_vector());
    for mat in &mut m.materials {
        if let Some(g) = s.get("target.albedo_gain") {
            mat.albedo = mat.albedo.map(|a| (a * g as f32).clamp(0.0, 1.0));
        }
        if let Some(g) = s.get("light.specular_gain") {
            mat.specular = (mat.specular * g as f32).clamp(0.0, 1.0);
        }
        if let Some(g) = s.get("light.shininess_gain") {
            mat.shininess *= g as f32;
        }
    }
    let mut done = Vec::new();
    let parts = parts_by_size(&m);
    if s.get("target.missing_part").is_some_and(|p| missing_u < p) && parts.len() > 1 {
        // never the largest part: the target stays recognisable
        let gone =
            parts[1 + (pick_missing * (parts.len() - 1) as f64) as usize % (parts.len() - 1)];
        m.triangles.retain(|t| t.material != gone);
        done.push(("missing_part".to_owned(), format!("material {gone}")));
    }
    if let Some(p) = s.get("target.moved_part")
        && moved_u < p
        && !parts.is_empty()
    {
        let by = dir * s.get("target.moved_part_m").unwrap_or(0.01);
        let part = parts[(pick_moved * parts.len() as f64) as usize % parts.len()];
        for t in m.triangles.iter_mut().filter(|t| t.material == part) {
            for p in &mut t.p {
                *p += by;
            }
        }
        done.push((
            "moved_part".to_owned(),
            format!("material {part} by {},{},{} m", by.x, by.y, by.z),
        ));
    }
    if let Some(p) = s.get("target.appendage")
        && appendage_u < p
    {
        let length = add_appendage(
            &mut m,
            side,
            s.get("target.appendage_length").unwrap_or(1.0),
            s.get("target.appendage_width").unwrap_or(0.4),
        );
        done.push((
            "appendage".to_owned(),
            format!("{} {length} m", ["+X", "-X", "+Y", "-Y"][side]),
        ));
    }
    Some((m, done))
}

/// Materials in use, the one with the largest area first.
fn parts_by_size(m: &Mesh) -> Vec<u16> {
    let mut area = vec![0.0f64; m.materials.len()];
    for t in &m.triangles {
        area[t.material as usize] += (t.p[1] - t.p[0]).cross(&(t.p[2] - t.p[0])).norm() / 2.0;
    }
    let mut parts: Vec<u16> = (0..m.materials.len() as u16)
        .filter(|&i| area[i as usize] > 0.0)
        .collect();
    parts.sort_by(|a, b| {
        area[*b as usize]
            .total_cmp(&area[*a as usize])
            .then(a.cmp(b))
    });
    parts
}

/// A boom with a panel at its end, out along ±X or ±Y (`side` 0..4) from the middle of that
/// side of the bounding box: `length` and `width` in bounding radii (about the origin). Returns
/// its length, m.
fn add_appendage(m: &mut Mesh, side: usize, length: f64, width: f64) -> f64 {
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for p in m.triangles.iter().flat_map(|t| t.p.iter()) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    if !lo.x.is_finite() {
        return 0.0;
    }
    let radius = m
        .triangles
        .iter()
        .flat_map(|t| t.p.iter())
        .map(|p| p.norm())
        .fold(0.0, f64::max);
    let centre = (lo + hi) / 2.0;
    let (axis, sign) = [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)][side];
    let across = 1 - axis; // the panel's width lies along the other of X, Y; its face towards ±Z
    let root = {
        let mut r = centre;
        r[axis] = if sign > 0.0 { hi[axis] } else { lo[axis] };
        r
    };
    let len = length * radius;
    let boom_len = 0.45 * len;
    let b = 0.03 * radius;
    let boom_mat = m.add_material(Material {
        albedo: [0.55, 0.55, 0.58],
        specular: 0.5,
        shininess: 40.0,
        pattern: Pattern::Crinkle {
            scale_m: (0.05 * radius) as f32,
            contrast: 0.3,
        },
    });
    let panel_mat = m.add_material(Material {
        albedo: [0.08, 0.12, 0.32],
        specular: 0.3,
        shininess: 30.0,
        pattern: Pattern::Cells {
            pitch_m: (width * radius / 5.0) as f32,
            gap_m: (width * radius / 60.0) as f32,
        },
    });
    let segment = |from: f64, to: f64, half_across: f64, half_z: f64| {
        let (mut a, mut c) = (root, root);
        a[axis] += sign * from;
        c[axis] += sign * to;
        let mut min = a.inf(&c);
        let mut max = a.sup(&c);
        min[across] -= half_across;
        max[across] += half_across;
        min.z -= half_z;
        max.z += half_z;
        (min, max)
    };
    let (min, max) = segment(0.0, boom_len, b, b);
    m.add_box(min, max, [boom_mat; 6]);
    let (min, max) = segment(boom_len, len, width * radius / 2.0, 0.01 * radius);
    m.add_box(min, max, [panel_mat; 6]);
    len
}
