//! The built-in target: a mock-up satellite in the spirit of CaDNET's 1:4 Jason-1 mock-up.
//!
//! Target frame R (mesh coordinates, metres): origin at the bus centre; at R = I the target's
//! +X points right in the image, +Y down and +Z away from the camera. Parts:
//! - bus 0.10 × 0.08 × 0.08 m, each face with its own finish (gold and silver MLI, white
//!   radiator with stripes, dark panel), so that no face looks like another;
//! - one solar wing on +X (cells on the −Z side, white back), on a yoke: nothing on −X looks
//!   like it, so a rotation by 180° about any axis is never a look-alike;
//! - a dish antenna on −X, a radiometer drum on −Y and a short GPS mast on +Y.
//!
//! Sized to stay inside the default camera's view over the envelope of DESIGN §9: its
//! horizontal extent about the Y axis is 0.12 m and its vertical extent ±0.065 m, which at
//! 1.4 m with the largest lateral offset and ±15° tilts stays in the 405 × 281 image.

use nalgebra::Vector3;

use crate::mesh::{Material, Mesh, Pattern};

/// Name of the built-in target in recordings.
pub const MOCKUP_NAME: &str = "jason1-mockup";

/// Builds the built-in mock-up.
pub fn mockup() -> Mesh {
    let mut m = Mesh::new(MOCKUP_NAME);
    let gold = m.add_material(Material {
        albedo: [0.78, 0.55, 0.16],
        specular: 0.35,
        shininess: 24.0,
        pattern: Pattern::Crinkle {
            scale_m: 0.006,
            contrast: 0.35,
        },
    });
    let gold_fine = m.add_material(Material {
        albedo: [0.70, 0.50, 0.14],
        specular: 0.35,
        shininess: 24.0,
        pattern: Pattern::Crinkle {
            scale_m: 0.003,
            contrast: 0.40,
        },
    });
    let silver = m.add_material(Material {
        albedo: [0.62, 0.63, 0.66],
        specular: 0.4,
        shininess: 32.0,
        pattern: Pattern::Crinkle {
            scale_m: 0.005,
            contrast: 0.30,
        },
    });
    let radiator = m.add_material(Material {
        albedo: [0.85, 0.85, 0.82],
        specular: 0.08,
        shininess: 8.0,
        pattern: Pattern::Stripes {
            period_m: 0.016,
            contrast: 0.55,
        },
    });
    let radiator_cross = m.add_material(Material {
        albedo: [0.80, 0.82, 0.85],
        specular: 0.08,
        shininess: 8.0,
        pattern: Pattern::Stripes {
            period_m: 0.028,
            contrast: 0.35,
        },
    });
    let dark_panel = m.add_material(Material {
        albedo: [0.18, 0.20, 0.26],
        specular: 0.2,
        shininess: 16.0,
        pattern: Pattern::Crinkle {
            scale_m: 0.008,
            contrast: 0.45,
        },
    });
    let cells = m.add_material(Material {
        albedo: [0.06, 0.10, 0.30],
        specular: 0.5,
        shininess: 48.0,
        pattern: Pattern::Cells {
            pitch_m: 0.009,
            gap_m: 0.0012,
        },
    });
    let wing_back = m.add_material(Material {
        albedo: [0.75, 0.74, 0.70],
        specular: 0.05,
        shininess: 8.0,
        pattern: Pattern::Stripes {
            period_m: 0.011,
            contrast: 0.25,
        },
    });
    let white = m.add_material(Material {
        albedo: [0.88, 0.88, 0.86],
        specular: 0.15,
        shininess: 12.0,
        pattern: Pattern::Crinkle {
            scale_m: 0.004,
            contrast: 0.15,
        },
    });
    let black = m.add_material(Material::plain([0.05, 0.05, 0.05]));
    let strut = m.add_material(Material::plain([0.45, 0.45, 0.45]));

    let v = Vector3::new;
    // bus: faces +X, −X, +Y, −Y, +Z, −Z
    m.add_box(
        v(-0.05, -0.04, -0.04),
        v(0.05, 0.04, 0.04),
        [
            gold,
            radiator,
            silver,
            radiator_cross,
            gold_fine,
            dark_panel,
        ],
    );
    // solar wing on +X: yoke, then a thin panel in the z ≈ 0 plane
    m.add_cylinder(
        v(0.05, 0.0, 0.0),
        Vector3::x(),
        0.004,
        0.016,
        8,
        [strut, strut],
    );
    m.add_quad(
        [
            v(0.066, -0.03, -0.0015),
            v(0.066, 0.03, -0.0015),
            v(0.12, 0.03, -0.0015),
            v(0.12, -0.03, -0.0015),
        ],
        cells,
    );
    m.add_quad(
        [
            v(0.066, -0.03, 0.0015),
            v(0.12, -0.03, 0.0015),
            v(0.12, 0.03, 0.0015),
            v(0.066, 0.03, 0.0015),
        ],
        wing_back,
    );
    for (a, b) in [
        ([0.066, -0.03], [0.12, -0.03]),
        ([0.12, -0.03], [0.12, 0.03]),
        ([0.12, 0.03], [0.066, 0.03]),
        ([0.066, 0.03], [0.066, -0.03]),
    ] {
        // panel edges, outward
        m.add_quad(
            [
                v(a[0], a[1], -0.0015),
                v(b[0], b[1], -0.0015),
                v(b[0], b[1], 0.0015),
                v(a[0], a[1], 0.0015),
            ],
            strut,
        );
    }
    // dish antenna on −X on a short mast
    m.add_cylinder(
        v(-0.05, 0.012, 0.0),
        -Vector3::x(),
        0.003,
        0.008,
        8,
        [strut, strut],
    );
    m.add_dish(v(-0.058, 0.012, 0.0), -Vector3::x(), 0.03, 0.008, 24, white);
    // radiometer drum on −Y (top in the image at R = I)
    m.add_cylinder(
        v(-0.022, -0.04, 0.008),
        -Vector3::y(),
        0.016,
        0.024,
        16,
        [white, black],
    );
    // GPS mast on +Y
    m.add_cylinder(
        v(0.025, 0.04, -0.022),
        Vector3::y(),
        0.005,
        0.02,
        8,
        [black, silver],
    );
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mockup_is_sized_for_the_default_camera() {
        let m = mockup();
        assert!(m.triangles.len() > 200);
        let r = m.bounding_radius();
        assert!(r > 0.1 && r < 0.135, "bounding radius {r}");
        let (mut max_xz, mut max_y) = (0.0f64, 0.0f64);
        for p in m.triangles.iter().flat_map(|t| t.p.iter()) {
            max_xz = max_xz.max((p.x * p.x + p.z * p.z).sqrt());
            max_y = max_y.max(p.y.abs());
        }
        assert!(max_xz <= 0.122 && max_y <= 0.066, "extent {max_xz} {max_y}");
    }

    #[test]
    fn faces_and_normals_are_unit_and_finite() {
        for t in &mockup().triangles {
            for n in &t.n {
                assert!((n.norm() - 1.0).abs() < 1e-9);
            }
            assert!(t.p.iter().all(|p| p.iter().all(|c| c.is_finite())));
            // the renderer culls by winding: it must agree with the shading normals
            let geometric = (t.p[1] - t.p[0]).cross(&(t.p[2] - t.p[0]));
            assert!(geometric.dot(&(t.n[0] + t.n[1] + t.n[2])) > 0.0, "{t:?}");
        }
    }
}
