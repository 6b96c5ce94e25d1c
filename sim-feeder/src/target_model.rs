//! The target model asset: the mesh the renderer draws, as an indexed triangle mesh in binary
//! PLY (`sim-feeder target-model`), for the node's model-based refinement (DESIGN §6, §8).
//!
//! The renderer's mesh is a triangle soup in the target frame R (DESIGN §4), metres. Here each
//! triangle becomes a face with a flat normal, the unit normal of its winding
//! `(v1 − v0) × (v2 − v0)`: the renderer culls by that winding ([`crate::render`]), so it is the
//! side the renderer shows, and on the built-in mock-up it agrees with the shading normals
//! (tested in [`crate::target`]). Vertices are shared only where position and normal are
//! bitwise equal, so flat shading survives (a box corner appears once per face normal), and
//! are numbered in order of first use, so the same mesh always gives the same bytes.
//!
//! The file is exactly [`header`] followed by the vertices (six little-endian `f32`:
//! x, y, z, nx, ny, nz) and the faces (a `u8` 3, then three little-endian `u32` indices);
//! Open3D, MeshLab and CloudCompare read it as it is.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::mesh::{Mesh, MeshError};
use crate::target;

/// Why a target model could not be made or written. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum TargetModelError {
    /// The user mesh was refused.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The output exists and overwriting was not asked for.
    #[error("target model {0} already exists (remove it or pass --force)")]
    Exists(PathBuf),
    /// The output is not a `.ply` file name.
    #[error("target model {0}: the file name must end in .ply")]
    NotPly(PathBuf),
    /// File system error.
    #[error("target model {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// What was read back differs from what was written.
    #[error("target model {path}: read back {read} bytes that differ from the {written} written")]
    ReadBack {
        /// File.
        path: PathBuf,
        /// Bytes written.
        written: usize,
        /// Bytes read back.
        read: usize,
    },
    /// Every triangle of the mesh has zero area in single precision.
    #[error(
        "mesh {mesh}: all {triangles} triangles are degenerate (zero area in single precision) at scale {scale}"
    )]
    NoFaces {
        /// The mesh: the OBJ's path, or the built-in mock-up's name.
        mesh: String,
        /// Triangles in the mesh.
        triangles: usize,
        /// Scale applied.
        scale: f64,
    },
    /// A vertex is too large for single precision.
    #[error(
        "mesh {mesh}: vertex ({x:?}, {y:?}, {z:?}) m at scale {scale} does not fit single precision"
    )]
    Range {
        /// The mesh: the OBJ's path, or the built-in mock-up's name.
        mesh: String,
        /// Vertex, m.
        x: f64,
        /// Vertex, m.
        y: f64,
        /// Vertex, m.
        z: f64,
        /// Scale applied.
        scale: f64,
    },
    /// Too many triangles for 32-bit vertex indices.
    #[error("mesh {mesh}: {triangles} triangles are more than 32-bit vertex indices reach")]
    TooLarge {
        /// The mesh: the OBJ's path, or the built-in mock-up's name.
        mesh: String,
        /// Triangles in the mesh.
        triangles: usize,
    },
}

/// One vertex of the file: position (m, target frame) and unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertex {
    /// Position, m, target frame R.
    pub p: [f32; 3],
    /// Unit normal of the faces that use it.
    pub n: [f32; 3],
}

/// A target mesh as indexed triangles with flat normals, as written to PLY.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetModel {
    /// Mesh name (the built-in mock-up's name, or the OBJ's file name).
    pub name: String,
    /// Scale that was applied to the source mesh's vertices.
    pub scale: f64,
    /// Vertices in order of first use.
    pub vertices: Vec<Vertex>,
    /// Faces, counter-clockwise seen from the side the renderer shows.
    pub faces: Vec<[u32; 3]>,
    /// Triangles of the source mesh left out because they have zero area in `f32`.
    pub degenerate: usize,
}

impl TargetModel {
    /// The built-in mock-up (scale 1), as `render` draws it without `--mesh`.
    pub fn mockup() -> Self {
        Self::from_mesh(&target::mockup(), 1.0, target::MOCKUP_NAME).expect("the mock-up fits")
    }

    /// A Wavefront OBJ file with its vertices scaled by `scale`, loaded as `render --mesh`
    /// loads it.
    pub fn from_obj(path: &Path, scale: f64) -> Result<Self, TargetModelError> {
        Self::from_mesh(
            &Mesh::load_obj(path, scale)?,
            scale,
            &path.display().to_string(),
        )
    }

    /// Indexes a renderer mesh; `scale` is recorded (the mesh is already scaled), `source`
    /// names it in errors (the OBJ's path).
    pub(crate) fn from_mesh(
        mesh: &Mesh,
        scale: f64,
        source: &str,
    ) -> Result<Self, TargetModelError> {
        if mesh.triangles.len() > u32::MAX as usize / 3 {
            return Err(TargetModelError::TooLarge {
                mesh: source.to_owned(),
                triangles: mesh.triangles.len(),
            });
        }
        let mut index: HashMap<[u32; 6], u32> = HashMap::new();
        let mut vertices = Vec::new();
        let mut faces = Vec::with_capacity(mesh.triangles.len());
        let mut degenerate = 0;
        for t in &mesh.triangles {
            // + 0.0 turns −0.0 into 0.0, so that equal points share one vertex
            let p: [[f32; 3]; 3] = t.p.map(|q| q.map(|c| c as f32 + 0.0).into());
            if let Some(q) =
                t.p.iter()
                    .find(|q| q.iter().any(|c| !(*c as f32).is_finite()))
            {
                return Err(TargetModelError::Range {
                    mesh: source.to_owned(),
                    x: q.x,
                    y: q.y,
                    z: q.z,
                    scale,
                });
            }
            // the normal of the positions as stored, so that the file agrees with itself
            let wide = p.map(|q| Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64));
            let g = (wide[1] - wide[0]).cross(&(wide[2] - wide[0]));
            let norm = g.norm();
            if !(norm > 0.0 && norm.is_finite()) {
                degenerate += 1;
                continue;
            }
            let n = (g / norm).map(|c| c as f32 + 0.0);
            let n = [n.x, n.y, n.z];
            let mut face = [0u32; 3];
            for (slot, q) in face.iter_mut().zip(p) {
                let key = [q[0], q[1], q[2], n[0], n[1], n[2]].map(f32::to_bits);
                let next = vertices.len() as u32;
                *slot = *index.entry(key).or_insert_with(|| {
                    vertices.push(Vertex { p: q, n });
                    next
                });
            }
            faces.push(face);
        }
        if faces.is_empty() {
            return Err(TargetModelError::NoFaces {
                mesh: source.to_owned(),
                triangles: mesh.triangles.len(),
                scale,
            });
        }
        Ok(Self {
            name: mesh.name.clone(),
            scale,
            vertices,
            faces,
            degenerate,
        })
    }

    /// Smallest and largest coordinates of the vertices, m.
    pub fn bounding_box(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for v in &self.vertices {
            for k in 0..3 {
                lo[k] = lo[k].min(v.p[k]);
                hi[k] = hi[k].max(v.p[k]);
            }
        }
        (lo, hi)
    }

    /// The PLY header (ASCII, each line ending in `\n`).
    pub fn header(&self) -> String {
        header(
            &self.name,
            self.scale,
            self.vertices.len(),
            self.faces.len(),
        )
    }

    /// The whole file.
    pub fn to_ply(&self) -> Vec<u8> {
        let head = self.header();
        let mut out =
            Vec::with_capacity(head.len() + self.vertices.len() * 24 + self.faces.len() * 13);
        out.extend_from_slice(head.as_bytes());
        for v in &self.vertices {
            for c in v.p.iter().chain(&v.n) {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
        for f in &self.faces {
            out.push(3);
            for i in f {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        out
    }

    /// Writes the file at `path` (as `path.partial`, read back, then renamed into place);
    /// refuses an existing file unless `overwrite`. Returns the number of bytes.
    pub fn write(&self, path: &Path, overwrite: bool) -> Result<usize, TargetModelError> {
        if path
            .extension()
            .is_none_or(|e| !e.eq_ignore_ascii_case("ply"))
        {
            return Err(TargetModelError::NotPly(path.to_owned()));
        }
        if path.exists() && !overwrite {
            return Err(TargetModelError::Exists(path.to_owned()));
        }
        let io = |source| TargetModelError::Io {
            path: path.to_owned(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let bytes = self.to_ply();
        let partial = crate::recording::partial_path(path);
        let mut file = std::fs::File::create(&partial).map_err(io)?;
        file.write_all(&bytes).map_err(io)?;
        file.sync_all().map_err(io)?;
        drop(file);
        let read = std::fs::read(&partial).map_err(io)?;
        if read != bytes {
            return Err(TargetModelError::ReadBack {
                path: path.to_owned(),
                written: bytes.len(),
                read: read.len(),
            });
        }
        std::fs::rename(&partial, path).map_err(io)?;
        Ok(bytes.len())
    }
}

/// The header of a target model file of `vertices` vertices and `faces` faces: the format the
/// node's reader expects, byte for byte. Characters other than printable ASCII in the mesh
/// name become `_` (the header is ASCII, one comment line).
pub fn header(name: &str, scale: f64, vertices: usize, faces: usize) -> String {
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_graphic() || c == ' ' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!(
        "ply\n\
         format binary_little_endian 1.0\n\
         comment nav target model {name}; metres; target frame R (DESIGN 4); scale {scale:?}\n\
         element vertex {vertices}\n\
         property float x\n\
         property float y\n\
         property float z\n\
         property float nx\n\
         property float ny\n\
         property float nz\n\
         element face {faces}\n\
         property list uchar uint vertex_indices\n\
         end_header\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{DefaultElement, Encoding, Property};

    /// What an independent reader (ply-rs-bw) makes of a file.
    struct Read {
        header: ply_rs_bw::ply::Header,
        p: Vec<Vector3<f64>>,
        n: Vec<Vector3<f64>>,
        faces: Vec<[usize; 3]>,
    }

    fn read(bytes: &[u8]) -> Read {
        let ply = Parser::<DefaultElement>::new()
            .read_ply(&mut &bytes[..])
            .expect("ply-rs-bw reads the file");
        let f = |e: &DefaultElement, k: &str| match e.get(k) {
            Some(Property::Float(v)) => *v as f64,
            other => panic!("vertex property {k}: {other:?}"),
        };
        let verts = &ply.payload["vertex"];
        Read {
            p: verts
                .iter()
                .map(|e| Vector3::new(f(e, "x"), f(e, "y"), f(e, "z")))
                .collect(),
            n: verts
                .iter()
                .map(|e| Vector3::new(f(e, "nx"), f(e, "ny"), f(e, "nz")))
                .collect(),
            faces: ply.payload["face"]
                .iter()
                .map(|e| match e.get("vertex_indices") {
                    Some(Property::ListUInt(v)) if v.len() == 3 => {
                        [v[0] as usize, v[1] as usize, v[2] as usize]
                    }
                    other => panic!("face: {other:?}"),
                })
                .collect(),
            header: ply.header,
        }
    }

    fn area(mesh: &Mesh) -> f64 {
        mesh.triangles
            .iter()
            .map(|t| 0.5 * (t.p[1] - t.p[0]).cross(&(t.p[2] - t.p[0])).norm())
            .sum()
    }

    /// Counts, flat normals from the winding, area against the source mesh.
    fn check_against(mesh: &Mesh, bytes: &[u8]) -> Read {
        let r = read(bytes);
        assert_eq!(r.header.encoding, Encoding::BinaryLittleEndian);
        assert_eq!(r.faces.len(), mesh.triangles.len());
        assert_eq!(r.header.elements["vertex"].count, r.p.len());
        let mut total = 0.0;
        for (k, f) in r.faces.iter().enumerate() {
            let [a, b, c] = f.map(|i| r.p[i]);
            let g = (b - a).cross(&(c - a));
            total += 0.5 * g.norm();
            let g = g.normalize();
            for &i in f {
                assert!(
                    (r.n[i] - g).norm() < 1e-6,
                    "face {k}: vertex {i} normal {:?} against winding {g:?}",
                    r.n[i]
                );
            }
        }
        let want = area(mesh);
        assert!(
            ((total - want) / want).abs() < 1e-6,
            "area {total} against the mesh's {want}"
        );
        r
    }

    #[test]
    fn header_is_the_agreed_format_word_for_word() {
        assert_eq!(
            header("jason1-mockup", 1.0, 8, 12),
            "ply\nformat binary_little_endian 1.0\n\
             comment nav target model jason1-mockup; metres; target frame R (DESIGN 4); scale 1.0\n\
             element vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\n\
             element face 12\nproperty list uchar uint vertex_indices\nend_header\n"
        );
        assert!(header("sat\nx é.obj", 0.001, 1, 1).contains("model sat_x _.obj; "));
        assert!(header("a", 0.001, 1, 1).contains("; scale 0.001\n"));
    }

    #[test]
    fn mockup_reads_back_with_flat_normals_along_the_winding_and_its_area() {
        let mesh = target::mockup();
        let model = TargetModel::from_mesh(&mesh, 1.0, "test").unwrap();
        assert_eq!(model.degenerate, 0);
        let bytes = model.to_ply();
        assert_eq!(
            bytes.len(),
            model.header().len() + 24 * model.vertices.len() + 13 * model.faces.len()
        );
        let r = check_against(&mesh, &bytes);
        assert_eq!(r.p.len(), model.vertices.len());
        assert_eq!(
            r.header.comments,
            ["nav target model jason1-mockup; metres; target frame R (DESIGN 4); scale 1.0"]
        );
        // the winding's side is the one the renderer shows and shades (outward)
        for (f, t) in r.faces.iter().zip(&mesh.triangles) {
            let shading = t.n[0] + t.n[1] + t.n[2];
            assert!(r.n[f[0]].dot(&shading) > 0.0, "{t:?}");
            for (i, p) in f.iter().zip(&t.p) {
                assert!((r.p[*i] - p).norm() < 1e-7);
            }
        }
        // a box corner is one vertex per face normal, no more: the bus's 8 corners × 3
        let bus: Vec<_> =
            r.p.iter()
                .filter(|p| {
                    (p.x.abs() - 0.05).abs() < 1e-7
                        && (p.y.abs() - 0.04).abs() < 1e-7
                        && (p.z.abs() - 0.04).abs() < 1e-7
                })
                .collect();
        assert_eq!(bus.len(), 24);
        // nothing repeated
        let mut keys: Vec<_> = model
            .vertices
            .iter()
            .map(|v| {
                v.p.iter()
                    .chain(&v.n)
                    .map(|c| c.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), model.vertices.len());
    }

    #[test]
    fn same_mesh_same_bytes_and_vertices_in_order_of_first_use() {
        let a = TargetModel::mockup().to_ply();
        let b = TargetModel::mockup().to_ply();
        assert_eq!(a, b);
        let m = TargetModel::mockup();
        let mut next = 0;
        for i in m.faces.iter().flatten() {
            assert!(*i <= next, "vertex {i} used before {next}");
            if *i == next {
                next += 1;
            }
        }
        assert_eq!(next as usize, m.vertices.len());

        let dir = tempfile::tempdir().unwrap();
        let (p1, p2) = (dir.path().join("a.ply"), dir.path().join("b.ply"));
        m.write(&p1, false).unwrap();
        TargetModel::mockup().write(&p2, false).unwrap();
        assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
        assert!(!crate::recording::partial_path(&p1).exists());
    }

    #[test]
    fn shared_positions_with_one_normal_are_one_vertex() {
        // a unit square in z = 0 as two triangles, facing +Z: 4 vertices, not 6
        let mut mesh = Mesh::new("square");
        let mat = mesh.add_material(crate::mesh::Material::plain([1.0; 3]));
        let v = Vector3::new;
        mesh.add_quad(
            [
                v(0.0, 0.0, 0.0),
                v(1.0, 0.0, 0.0),
                v(1.0, 1.0, 0.0),
                v(0.0, 1.0, 0.0),
            ],
            mat,
        );
        let m = TargetModel::from_mesh(&mesh, 1.0, "test").unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3]]);
        assert!(m.vertices.iter().all(|x| x.n == [0.0, 0.0, 1.0]));
        check_against(&mesh, &m.to_ply());
    }

    #[test]
    fn an_obj_is_scaled_and_refusals_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let obj = dir.path().join("tet.obj");
        // a tetrahedron in millimetres, outward winding, with a degenerate face
        std::fs::write(
            &obj,
            "v 0 0 0\nv 100 0 0\nv 0 100 0\nv 0 0 100\n\
             f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 1 1 2\n",
        )
        .unwrap();
        let mesh = Mesh::load_obj(&obj, 0.001).unwrap();
        let m = TargetModel::from_obj(&obj, 0.001).unwrap();
        assert_eq!((m.vertices.len(), m.faces.len()), (12, 4));
        assert_eq!(m.bounding_box(), ([0.0; 3], [0.1; 3]));
        assert!(m.header().contains("model tet.obj; metres;"));
        assert!(m.header().contains("; scale 0.001\n"));
        let r = check_against(&mesh, &m.to_ply());
        let centroid = Vector3::new(0.025, 0.025, 0.025);
        for f in &r.faces {
            assert!(r.n[f[0]].dot(&(r.p[f[0]] - centroid)) > 0.0, "inward face");
        }

        let out = dir.path().join("tet.ply");
        m.write(&out, false).unwrap();
        let e = m.write(&out, false).unwrap_err().to_string();
        assert!(e.contains("tet.ply") && e.contains("--force"), "{e}");
        m.write(&out, true).unwrap();
        let e = m
            .write(&dir.path().join("tet.obj2"), true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("tet.obj2") && e.contains(".ply"), "{e}");
        let e = TargetModel::from_obj(&obj, 0.0).unwrap_err().to_string();
        assert!(e.contains("scale 0"), "{e}");
        let e = TargetModel::from_obj(&dir.path().join("nope.obj"), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope.obj") && e.contains("not found"), "{e}");
    }

    #[test]
    fn triangles_that_vanish_in_f32_are_left_out_and_counted() {
        // a 1 cm triangle 1000 km out: a triangle in f64, one point in f32 (ulp 0.0625 m)
        let v = Vector3::new;
        let tri = |p: [Vector3<f64>; 3]| crate::mesh::Triangle {
            p,
            n: [Vector3::z(); 3],
            uv: [nalgebra::Vector2::zeros(); 3],
            material: 0,
        };
        let far = tri([v(1e6, 0.0, 0.0), v(1e6 + 0.01, 0.0, 0.0), v(1e6, 0.01, 0.0)]);
        let mut mesh = Mesh::new("far");
        mesh.add_material(crate::mesh::Material::plain([1.0; 3]));
        mesh.triangles.push(far);
        let e = TargetModel::from_mesh(&mesh, 2.0, "/data/far.obj")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "mesh /data/far.obj: all 1 triangles are degenerate (zero area in single precision) at scale 2"
        );
        mesh.triangles
            .push(tri([v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)]));
        let m = TargetModel::from_mesh(&mesh, 2.0, "/data/far.obj").unwrap();
        assert_eq!((m.faces.len(), m.degenerate, m.vertices.len()), (1, 1, 3));
        // a coordinate beyond f32 is refused by value, not dropped
        mesh.triangles
            .push(tri([v(0.0, 0.0, 0.0), v(1e39, 0.0, 0.0), v(0.0, 1.0, 0.0)]));
        let e = TargetModel::from_mesh(&mesh, 2.0, "/data/far.obj")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "mesh /data/far.obj: vertex (1e39, 0.0, 0.0) m at scale 2 does not fit single precision"
        );
    }

    #[test]
    fn the_committed_flight_target_is_the_current_mockup() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/flight/target.ply");
        let committed = std::fs::read(&path).unwrap();
        assert!(
            committed == TargetModel::mockup().to_ply(),
            "{} differs from the mock-up: run `target/release/sim-feeder target-model --out \
             models/flight/target.ply --force` and update [target] in models/flight/manifest.toml",
            path.display()
        );
    }
}
