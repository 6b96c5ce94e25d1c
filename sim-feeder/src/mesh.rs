//! Triangle meshes of targets: the built-in mock-up ([`crate::target`]) or a user's OBJ file.

use std::path::{Path, PathBuf};

use nalgebra::{Vector2, Vector3};

/// Surface texture, evaluated from the face's (u, v) coordinates in metres.
///
/// Texture matters twice: it makes attitude observable in RGB, and a plenoptic camera only
/// measures depth where the light field has texture (see [`crate::render`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// Uniform colour.
    Plain,
    /// Crinkled multi-layer insulation: value noise at `scale_m`, albedo varies by ±`contrast`.
    Crinkle {
        /// Feature size, m.
        scale_m: f32,
        /// Relative albedo variation.
        contrast: f32,
    },
    /// Solar cells: square cells of `pitch_m` separated by bright gaps of `gap_m`.
    Cells {
        /// Cell pitch, m.
        pitch_m: f32,
        /// Gap width, m.
        gap_m: f32,
    },
    /// Stripes along u of period `period_m`, the second half darkened by `contrast`.
    Stripes {
        /// Period, m.
        period_m: f32,
        /// Relative darkening.
        contrast: f32,
    },
}

/// Reflectance of a surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Diffuse albedo, linear RGB in [0, 1].
    pub albedo: [f32; 3],
    /// Specular reflectance (Blinn–Phong), [0, 1].
    pub specular: f32,
    /// Blinn–Phong exponent.
    pub shininess: f32,
    /// Texture.
    pub pattern: Pattern,
}

impl Material {
    /// A plain diffuse material.
    pub const fn plain(albedo: [f32; 3]) -> Self {
        Self {
            albedo,
            specular: 0.05,
            shininess: 8.0,
            pattern: Pattern::Plain,
        }
    }
}

/// One triangle in the target frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle {
    /// Vertices, m, target frame.
    pub p: [Vector3<f64>; 3],
    /// Unit vertex normals (equal for a flat face).
    pub n: [Vector3<f64>; 3],
    /// Texture coordinates of the vertices, m.
    pub uv: [Vector2<f64>; 3],
    /// Index into [`Mesh::materials`].
    pub material: u16,
}

/// A target model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Name (shown in recordings' metadata).
    pub name: String,
    /// Triangles, target frame.
    pub triangles: Vec<Triangle>,
    /// Materials referenced by the triangles.
    pub materials: Vec<Material>,
}

/// Why a mesh could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read or parsed.
    #[error("mesh {path}: {message}")]
    Load {
        /// File.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The file has no triangles.
    #[error("mesh {0}: no triangles")]
    Empty(PathBuf),
    /// The scale is not a positive finite number.
    #[error("mesh scale {0} is not a positive finite number")]
    Scale(f64),
    /// A vertex is not finite.
    #[error("mesh {path}: vertex {index} is not finite")]
    NotFinite {
        /// File.
        path: PathBuf,
        /// Vertex index.
        index: usize,
    },
}

impl Mesh {
    /// An empty mesh named `name`.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            ..Self::default()
        }
    }

    /// Adds a material and returns its index.
    pub fn add_material(&mut self, m: Material) -> u16 {
        self.materials.push(m);
        (self.materials.len() - 1) as u16
    }

    /// Adds a flat quad `a b c d` (counter-clockwise seen from outside) with texture axes along
    /// `b − a` and `d − a`.
    pub fn add_quad(&mut self, q: [Vector3<f64>; 4], material: u16) {
        let e1 = q[1] - q[0];
        let e2 = q[3] - q[0];
        let n = e1.cross(&e2).normalize();
        let (ue, ve) = (e1.normalize(), e2.normalize());
        let uv = |p: &Vector3<f64>| Vector2::new((p - q[0]).dot(&ue), (p - q[0]).dot(&ve));
        for idx in [[0, 1, 2], [0, 2, 3]] {
            self.triangles.push(Triangle {
                p: idx.map(|i| q[i]),
                n: [n; 3],
                uv: idx.map(|i| uv(&q[i])),
                material,
            });
        }
    }

    /// Adds an axis-aligned box between `min` and `max`; `materials` per face in the order
    /// +X, −X, +Y, −Y, +Z, −Z.
    pub fn add_box(&mut self, min: Vector3<f64>, max: Vector3<f64>, materials: [u16; 6]) {
        let c = |x: bool, y: bool, z: bool| {
            Vector3::new(
                if x { max.x } else { min.x },
                if y { max.y } else { min.y },
                if z { max.z } else { min.z },
            )
        };
        let (t, f) = (true, false);
        self.add_quad(
            [c(t, f, f), c(t, t, f), c(t, t, t), c(t, f, t)],
            materials[0],
        );
        self.add_quad(
            [c(f, f, f), c(f, f, t), c(f, t, t), c(f, t, f)],
            materials[1],
        );
        self.add_quad(
            [c(f, t, f), c(f, t, t), c(t, t, t), c(t, t, f)],
            materials[2],
        );
        self.add_quad(
            [c(f, f, f), c(t, f, f), c(t, f, t), c(f, f, t)],
            materials[3],
        );
        self.add_quad(
            [c(f, f, t), c(t, f, t), c(t, t, t), c(f, t, t)],
            materials[4],
        );
        self.add_quad(
            [c(f, f, f), c(f, t, f), c(t, t, f), c(t, f, f)],
            materials[5],
        );
    }

    /// Adds a closed cylinder of `radius` from `base` along `axis` (unit) for `length`, with
    /// `segments` facets, smooth side normals and materials `[side, caps]`.
    pub fn add_cylinder(
        &mut self,
        base: Vector3<f64>,
        axis: Vector3<f64>,
        radius: f64,
        length: f64,
        segments: usize,
        [side, cap]: [u16; 2],
    ) {
        let (e1, e2) = orthonormal_basis(&axis);
        let top = base + axis * length;
        let ring = |k: usize| {
            let a = std::f64::consts::TAU * k as f64 / segments as f64;
            e1 * a.cos() + e2 * a.sin()
        };
        for k in 0..segments {
            let (d0, d1) = (ring(k), ring(k + 1));
            let (s0, s1) = (
                radius * std::f64::consts::TAU * k as f64 / segments as f64,
                radius * std::f64::consts::TAU * (k + 1) as f64 / segments as f64,
            );
            let p = [
                base + d0 * radius,
                base + d1 * radius,
                top + d1 * radius,
                top + d0 * radius,
            ];
            let uv = [
                Vector2::new(s0, 0.0),
                Vector2::new(s1, 0.0),
                Vector2::new(s1, length),
                Vector2::new(s0, length),
            ];
            let n = [d0, d1, d1, d0];
            for idx in [[0, 1, 2], [0, 2, 3]] {
                self.triangles.push(Triangle {
                    p: idx.map(|i| p[i]),
                    n: idx.map(|i| n[i]),
                    uv: idx.map(|i| uv[i]),
                    material: side,
                });
            }
            for (centre, normal, flip) in [(top, axis, false), (base, -axis, true)] {
                let (a, b) = if flip { (d1, d0) } else { (d0, d1) };
                let pts = [centre, centre + a * radius, centre + b * radius];
                self.triangles.push(Triangle {
                    p: pts,
                    n: [normal; 3],
                    uv: pts.map(|q| Vector2::new((q - centre).dot(&e1), (q - centre).dot(&e2))),
                    material: cap,
                });
            }
        }
    }

    /// Adds a shallow dish (paraboloid of `radius` and `depth`) opening along `axis` from
    /// `centre`, as `segments` × 3 rings of facets, both sides drawn.
    pub fn add_dish(
        &mut self,
        centre: Vector3<f64>,
        axis: Vector3<f64>,
        radius: f64,
        depth: f64,
        segments: usize,
        material: u16,
    ) {
        let (e1, e2) = orthonormal_basis(&axis);
        let rings = 3;
        let point = |ring: usize, k: usize| {
            let r = radius * ring as f64 / rings as f64;
            let a = std::f64::consts::TAU * k as f64 / segments as f64;
            let h = depth * (r / radius).powi(2);
            centre + (e1 * a.cos() + e2 * a.sin()) * r + axis * h
        };
        let normal = |p: &Vector3<f64>| {
            // gradient of h(r) = depth r²/R²: the concave side faces +axis
            let radial = p - centre - axis * (p - centre).dot(&axis);
            (axis - radial * (2.0 * depth / (radius * radius))).normalize()
        };
        for ring in 0..rings {
            for k in 0..segments {
                let q = [
                    point(ring, k),
                    point(ring + 1, k),
                    point(ring + 1, k + 1),
                    point(ring, k + 1),
                ];
                for idx in [[0, 1, 2], [0, 2, 3]] {
                    let p = idx.map(|i| q[i]);
                    if (p[1] - p[0]).cross(&(p[2] - p[0])).norm() < 1e-12 {
                        continue;
                    }
                    let n = p.map(|v| normal(&v));
                    let uv = p.map(|v| Vector2::new((v - centre).dot(&e1), (v - centre).dot(&e2)));
                    self.triangles.push(Triangle { p, n, uv, material });
                    // back side
                    self.triangles.push(Triangle {
                        p: [p[0], p[2], p[1]],
                        n: [-n[0], -n[2], -n[1]],
                        uv: [uv[0], uv[2], uv[1]],
                        material,
                    });
                }
            }
        }
    }

    /// Largest distance of a vertex from the target origin, m (the tests check sizes with it).
    #[cfg(test)]
    pub fn bounding_radius(&self) -> f64 {
        self.triangles
            .iter()
            .flat_map(|t| t.p.iter())
            .map(|p| p.norm())
            .fold(0.0, f64::max)
    }

    /// Loads a Wavefront OBJ file (triangulated on load), scaling vertices by `scale`.
    ///
    /// Diffuse colours come from the OBJ's materials (`Kd`) when the `.mtl` file is found, grey
    /// otherwise; the surface is untextured, so expect depth holes on large uniform faces.
    pub fn load_obj(path: &Path, scale: f64) -> Result<Self, MeshError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(MeshError::Scale(scale));
        }
        let load_err = |message: String| MeshError::Load {
            path: path.to_owned(),
            message,
        };
        if !path.is_file() {
            return Err(load_err("file not found".into()));
        }
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        };
        let (models, mats) = tobj::load_obj(path, &opts).map_err(|e| load_err(e.to_string()))?;
        let mats = mats.unwrap_or_default();
        let mut mesh = Mesh::new(
            &path
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        );
        let default_mat = mesh.add_material(Material::plain([0.6, 0.6, 0.6]));
        let mut mat_ids = Vec::with_capacity(mats.len());
        for m in &mats {
            let kd = m.diffuse.unwrap_or([0.6, 0.6, 0.6]);
            let ks = m
                .specular
                .map(|s| (s[0] + s[1] + s[2]) / 3.0)
                .unwrap_or(0.05);
            mat_ids.push(mesh.add_material(Material {
                albedo: kd,
                specular: ks.clamp(0.0, 1.0),
                shininess: m.shininess.unwrap_or(16.0).max(1.0),
                pattern: Pattern::Plain,
            }));
        }
        for model in &models {
            let m = &model.mesh;
            let material = m
                .material_id
                .and_then(|i| mat_ids.get(i).copied())
                .unwrap_or(default_mat);
            let vertex = |i: u32| -> Result<Vector3<f64>, MeshError> {
                let i = i as usize;
                let v = Vector3::new(
                    m.positions[3 * i] as f64,
                    m.positions[3 * i + 1] as f64,
                    m.positions[3 * i + 2] as f64,
                ) * scale;
                if v.iter().all(|c| c.is_finite()) {
                    Ok(v)
                } else {
                    Err(MeshError::NotFinite {
                        path: path.to_owned(),
                        index: i,
                    })
                }
            };
            for tri in m.indices.chunks_exact(3) {
                let tri = [tri[0], tri[1], tri[2]];
                let p = [vertex(tri[0])?, vertex(tri[1])?, vertex(tri[2])?];
                let face_n = (p[1] - p[0]).cross(&(p[2] - p[0]));
                if face_n.norm() < 1e-15 {
                    continue; // degenerate
                }
                let face_n = face_n.normalize();
                let n = if m.normals.len() == m.positions.len() {
                    tri.map(|i| {
                        let i = i as usize;
                        let n = Vector3::new(
                            m.normals[3 * i] as f64,
                            m.normals[3 * i + 1] as f64,
                            m.normals[3 * i + 2] as f64,
                        );
                        if n.norm() > 1e-9 {
                            n.normalize()
                        } else {
                            face_n
                        }
                    })
                } else {
                    [face_n; 3]
                };
                let (e1, e2) = orthonormal_basis(&face_n);
                let uv = p.map(|v| Vector2::new(v.dot(&e1), v.dot(&e2)));
                mesh.triangles.push(Triangle { p, n, uv, material });
            }
        }
        if mesh.triangles.is_empty() {
            return Err(MeshError::Empty(path.to_owned()));
        }
        Ok(mesh)
    }
}

/// Two unit vectors completing `axis` (unit) to a right-handed orthonormal basis.
pub fn orthonormal_basis(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = axis.cross(&helper).normalize();
    let e2 = axis.cross(&e1);
    (e1, e2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn box_faces_point_outwards() {
        let mut m = Mesh::new("box");
        let mat = m.add_material(Material::plain([1.0; 3]));
        m.add_box(
            Vector3::new(-1.0, -2.0, -3.0),
            Vector3::new(1.0, 2.0, 3.0),
            [mat; 6],
        );
        assert_eq!(m.triangles.len(), 12);
        for t in &m.triangles {
            let centroid = (t.p[0] + t.p[1] + t.p[2]) / 3.0;
            let geometric = (t.p[1] - t.p[0]).cross(&(t.p[2] - t.p[0]));
            assert!(
                geometric.dot(&centroid) > 0.0,
                "face at {centroid:?} points inwards"
            );
            assert!((geometric.normalize() - t.n[0]).norm() < 1e-12);
        }
    }

    #[test]
    fn obj_loads_with_scale_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tri.obj");
        let mut f = std::fs::File::create(&path).unwrap();
        writeln!(f, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4").unwrap();
        let m = Mesh::load_obj(&path, 0.5).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert!((m.bounding_radius() - 0.5).abs() < 1e-12);

        let missing = dir.path().join("missing.obj");
        let e = Mesh::load_obj(&missing, 1.0).unwrap_err().to_string();
        assert!(e.contains("missing.obj") && e.contains("not found"), "{e}");
        assert!(
            Mesh::load_obj(&path, -1.0)
                .unwrap_err()
                .to_string()
                .contains("-1")
        );

        let empty = dir.path().join("empty.obj");
        std::fs::write(&empty, "# nothing\n").unwrap();
        assert!(Mesh::load_obj(&empty, 1.0).is_err());
    }
}
