//! The target model: a triangle mesh read from the PLY file the manifest names
//! (`sim-feeder target-model` writes it), with what the refinement needs prepared at start-up:
//! face planes, and the mesh edges with their adjacent faces (welded by position, so that a
//! flat-shaded file with duplicated vertices still has its topology).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

pub use super::ply::MAX_FACES;
use super::ply::parse_ply;

/// Why a target model could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// The file could not be read.
    #[error("target model {path}: cannot read it")]
    Read {
        /// File.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a PLY mesh this reader takes.
    #[error("target model {path}: {message}")]
    Format {
        /// File.
        path: PathBuf,
        /// What is wrong, with the value.
        message: String,
    },
}

/// A mesh edge and the faces on either side (`u32::MAX` for a border edge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// End points, target frame, m.
    pub a: Vector3<f64>,
    /// Second end point.
    pub b: Vector3<f64>,
    /// The faces sharing the edge: on one side of a double-sided sheet, where it is one.
    pub faces: [u32; 2],
    /// On a double-sided sheet (each face drawn again, reversed, on the same vertices: the dish
    /// of the built-in mock-up), those reversed faces, in the order of `faces`; `u32::MAX`
    /// elsewhere. The sheet's other side shows the same edge.
    pub backs: [u32; 2],
    /// The faces meet at more than the crease angle (or it is a border): an edge in the image
    /// wherever it is seen, not only on the silhouette.
    pub crease: bool,
}

impl Edge {
    /// Whether face `f` is one of the edge's, on either side of a double-sided sheet (never
    /// for `u32::MAX`, which marks no face).
    pub fn has_face(&self, f: u32) -> bool {
        f != u32::MAX && (self.faces.contains(&f) || self.backs.contains(&f))
    }
}

/// The target mesh, target frame R (DESIGN §4), metres.
#[derive(Debug, Clone)]
pub struct TargetModel {
    /// Vertices of each face, counter-clockwise seen from outside.
    pub faces: Vec<[Vector3<f64>; 3]>,
    /// Outward unit normal of each face.
    pub normals: Vec<Vector3<f64>>,
    /// Edges with their faces.
    pub edges: Vec<Edge>,
    /// Radius of the bounding sphere about the target origin, m.
    pub radius: f64,
    /// Per face: whether it belongs to a closed, outward part of the mesh (a connected set of
    /// faces whose every edge is run along as often in one direction as in the other, enclosing
    /// a volume that is not negative: a solid, or a double-sided sheet). A camera outside such
    /// a part sees only its front faces, so its back faces need not be drawn; the faces of an
    /// open part (a border, a single-sided panel) are always drawn.
    pub closed: Vec<bool>,
}

impl TargetModel {
    /// Reads a PLY mesh (binary little-endian or ASCII; vertex x, y, z as float or double;
    /// faces as lists of vertex indices, polygons split into fans) and prepares its edges:
    /// faces meeting at more than `crease_angle_deg` make a crease.
    pub fn load(path: &Path, crease_angle_deg: f64) -> Result<Self, ModelFileError> {
        let bytes = std::fs::read(path).map_err(|source| ModelFileError::Read {
            path: path.to_owned(),
            source,
        })?;
        let (vertices, faces) = parse_ply(&bytes).map_err(|message| ModelFileError::Format {
            path: path.to_owned(),
            message,
        })?;
        Self::from_mesh(&vertices, &faces, crease_angle_deg).map_err(|message| {
            ModelFileError::Format {
                path: path.to_owned(),
                message,
            }
        })
    }

    /// A model from vertices and triangles (indices into `vertices`); degenerate triangles are
    /// dropped.
    pub fn from_mesh(
        vertices: &[Vector3<f64>],
        triangles: &[[u32; 3]],
        crease_angle_deg: f64,
    ) -> Result<Self, String> {
        let mut faces = Vec::with_capacity(triangles.len());
        let mut normals = Vec::with_capacity(triangles.len());
        for (i, t) in triangles.iter().enumerate() {
            let v = t.map(|k| vertices.get(k as usize).copied());
            let [Some(a), Some(b), Some(c)] = v else {
                return Err(format!(
                    "face {i} names vertex {:?}, the file has {} vertices",
                    t,
                    vertices.len()
                ));
            };
            let n = (b - a).cross(&(c - a));
            if n.norm() > 1e-12 && [a, b, c].iter().all(|p| p.iter().all(|x| x.is_finite())) {
                faces.push([a, b, c]);
                normals.push(n.normalize());
            }
        }
        if faces.is_empty() {
            return Err("no usable triangle (all empty, degenerate or not finite)".into());
        }
        if faces.len() > MAX_FACES {
            return Err(format!(
                "{} faces, the node takes at most {MAX_FACES}",
                faces.len()
            ));
        }
        let (edges, closed) = edges(&faces, &normals, crease_angle_deg.to_radians().cos());
        let radius = faces.iter().flatten().map(|p| p.norm()).fold(0.0, f64::max);
        Ok(Self {
            faces,
            normals,
            edges,
            radius,
            closed,
        })
    }
}

/// Position key for welding: the bit patterns of the coordinates (the writer stores each
/// position once per normal, bit for bit).
fn key(p: &Vector3<f64>) -> [u64; 3] {
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
}

/// Positions welded by their bits ([`key`]): each distinct one numbered in the order first
/// seen.
#[derive(Debug, Default)]
pub(crate) struct Weld {
    ids: BTreeMap<[u64; 3], u32>,
    /// The distinct positions, by number.
    pub(crate) vertices: Vec<Vector3<f64>>,
}

impl Weld {
    /// The number of `p`, a new one if it was not seen before.
    pub(crate) fn id(&mut self, p: &Vector3<f64>) -> u32 {
        let n = self.vertices.len() as u32;
        *self.ids.entry(key(p)).or_insert_with(|| {
            self.vertices.push(*p);
            n
        })
    }
}

/// The mesh's edges, and per face whether it is in a closed, outward part
/// ([`TargetModel::closed`]).
fn edges(
    faces: &[[Vector3<f64>; 3]],
    normals: &[Vector3<f64>],
    crease_cos: f64,
) -> (Vec<Edge>, Vec<bool>) {
    let mut weld = Weld::default();
    // edge (lower id, higher id) → its end points, faces in the order they come with their
    // directions along it (+1 lower → higher, −1 back), and the sum of those
    type Sides = (Vector3<f64>, Vector3<f64>, Vec<(u32, i64)>, i64);
    let mut by_key: BTreeMap<(u32, u32), Sides> = BTreeMap::new();
    for (f, tri) in faces.iter().enumerate() {
        for k in 0..3 {
            let (p, q) = (tri[k], tri[(k + 1) % 3]);
            let (ip, iq) = (weld.id(&p), weld.id(&q));
            let (lo, hi, a, b, dir) = if ip < iq {
                (ip, iq, p, q, 1)
            } else {
                (iq, ip, q, p, -1)
            };
            let side = by_key
                .entry((lo, hi))
                .or_insert_with(|| (a, b, Vec::new(), 0));
            side.2.push((f as u32, dir));
            side.3 += dir;
        }
    }
    // parts: faces joined through their edges (union-find, each face pointing towards its root)
    let mut root: Vec<usize> = (0..faces.len()).collect();
    fn find(root: &mut [usize], mut f: usize) -> usize {
        while root[f] != f {
            root[f] = root[root[f]];
            f = root[f];
        }
        f
    }
    for (_, _, fs, _) in by_key.values() {
        let a = find(&mut root, fs[0].0 as usize);
        for (f, _) in &fs[1..] {
            let b = find(&mut root, *f as usize);
            root[b] = a;
        }
    }
    let mut open = vec![false; faces.len()];
    for (_, _, fs, dir) in by_key.values() {
        if fs.len() < 2 || *dir != 0 {
            let r = find(&mut root, fs[0].0 as usize);
            open[r] = true;
        }
    }
    // six times each part's enclosed volume (divergence theorem over its faces), and the sum
    // of the terms' sizes for its rounding: outward is a positive volume, and a double-sided
    // sheet (both sides, no volume) shows its front side only too; inside out is negative
    let mut volume6 = vec![(0.0f64, 0.0f64); faces.len()];
    for (f, [a, b, c]) in faces.iter().enumerate() {
        let r = find(&mut root, f);
        let v = a.dot(&b.cross(c));
        volume6[r].0 += v;
        volume6[r].1 += v.abs();
    }
    let closed = (0..faces.len())
        .map(|f| {
            let r = find(&mut root, f);
            !open[r] && volume6[r].0 >= -1e-9 * volume6[r].1
        })
        .collect();
    let edges = by_key
        .into_values()
        .map(|(a, b, fs, _)| {
            if let Some((faces, backs)) = sheet_sides(&fs, faces, normals) {
                let [f0, f1] = faces.map(|f| f as usize);
                return Edge {
                    a,
                    b,
                    faces,
                    backs,
                    crease: normals[f0].dot(&normals[f1]) < crease_cos,
                };
            }
            let f0 = fs[0].0;
            let f1 = fs.get(1).map_or(u32::MAX, |f| f.0);
            let crease = f1 == u32::MAX
                || normals[f0 as usize].dot(&normals[f1 as usize]) < crease_cos
                || fs.len() > 2;
            Edge {
                a,
                b,
                faces: [f0, f1],
                backs: [u32::MAX; 2],
                crease,
            }
        })
        .collect();
    (edges, closed)
}

/// For an edge inside a double-sided sheet, four faces (with their directions along it): two
/// faces A, B that meet there on one side, and their reversed copies A′, B′ on the same
/// vertices. Returns ([A, B], [A′, B′]); `None` for any other edge. Treated as any other edge
/// with more than two faces, such an edge was a crease wherever seen, and as its first two
/// faces are A and A′, one of them always in front, a silhouette: every edge inside the dish
/// was searched for in the image, where its smooth surface shows none.
fn sheet_sides(
    fs: &[(u32, i64)],
    faces: &[[Vector3<f64>; 3]],
    normals: &[Vector3<f64>],
) -> Option<([u32; 2], [u32; 2])> {
    if fs.len() != 4 {
        return None;
    }
    let same_vertices = |f: u32, g: u32| {
        let (f, g) = (&faces[f as usize], &faces[g as usize]);
        f.iter().all(|p| g.iter().any(|q| key(p) == key(q)))
    };
    let reversed = |f: u32, g: u32| {
        same_vertices(f, g) && normals[f as usize].dot(&normals[g as usize]) < -0.999
    };
    let a = fs[0];
    let back_of = |f: (u32, i64)| {
        fs.iter()
            .copied()
            .filter(|g| g.0 != f.0 && reversed(f.0, g.0))
            .exactly_one()
    };
    let a_back = back_of(a)?;
    // the face beside A on its side runs along the edge the other way, as A′ does
    let b = fs
        .iter()
        .copied()
        .filter(|g| g.0 != a.0 && g.0 != a_back.0 && g.1 == -a.1)
        .exactly_one()?;
    let b_back = back_of(b)?;
    if b_back.0 == a.0 || b_back.0 == a_back.0 {
        return None;
    }
    Some(([a.0, b.0], [a_back.0, b_back.0]))
}

/// The one item of an iterator, `None` for none or several.
trait ExactlyOne: Iterator + Sized {
    fn exactly_one(mut self) -> Option<Self::Item> {
        let first = self.next()?;
        self.next().is_none().then_some(first)
    }
}

impl<I: Iterator> ExactlyOne for I {}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A unit cube as an ASCII PLY with quads, and the same as binary triangles.
    fn cube_ascii() -> String {
        let v = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n";
        let f = "4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 2 3 7 6\n4 1 2 6 5\n4 0 4 7 3\n";
        format!(
            "ply\nformat ascii 1.0\ncomment cube\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n{v}{f}"
        )
    }

    /// A box of the given half-sizes about `centre`: vertex i at the signs of bits x, y, z of i,
    /// outward triangles.
    pub(crate) fn box_mesh(
        h: [f64; 3],
        centre: Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let side = |i: usize, bit: usize| if i & (1 << bit) == 0 { -h[bit] } else { h[bit] };
        let v = (0..8)
            .map(|i| centre + Vector3::new(side(i, 0), side(i, 1), side(i, 2)))
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [1, 3, 7, 5],
            [0, 4, 6, 2],
        ];
        let tris = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (v, tris)
    }

    #[test]
    fn a_cube_has_outward_faces_and_crease_edges_only() {
        let dir = std::env::temp_dir().join(format!("nav_ply_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("cube.ply");
        std::fs::write(&p, cube_ascii()).unwrap();
        let m = TargetModel::load(&p, 20.0).unwrap();
        assert_eq!(m.faces.len(), 12);
        // outward: each normal points away from the centre
        for (f, n) in m.faces.iter().zip(&m.normals) {
            let c = (f[0] + f[1] + f[2]) / 3.0 - Vector3::new(0.5, 0.5, 0.5);
            assert!(c.dot(n) > 0.0, "{f:?} {n}");
        }
        // 12 cube edges (creases) and 6 face diagonals (flat, not creases), each with 2 faces
        assert_eq!(m.edges.len(), 18);
        assert_eq!(m.edges.iter().filter(|e| e.crease).count(), 12);
        assert!(m.edges.iter().all(|e| e.faces[1] != u32::MAX));
        assert!((m.radius - 3f64.sqrt()).abs() < 1e-12);
        assert!(m.closed.iter().all(|c| *c));
        // a closed cube beside the same cube turned inside out, and beside one with a face
        // missing: only the closed, outward cube's faces may be left out when they face away
        let (v, tris) = box_mesh([0.5; 3], Vector3::repeat(0.5));
        let (moved, _) = box_mesh([0.5; 3], Vector3::new(3.5, 0.5, 0.5));
        let both = [v, moved].concat();
        let inward: Vec<[u32; 3]> = tris
            .iter()
            .map(|t| [t[0] + 8, t[2] + 8, t[1] + 8])
            .collect();
        let open: Vec<[u32; 3]> = tris[1..].iter().map(|t| t.map(|i| i + 8)).collect();
        for second in [inward, open] {
            let m = TargetModel::from_mesh(&both, &[tris.clone(), second].concat(), 20.0).unwrap();
            assert_eq!(&m.closed[..12], &[true; 12]);
            assert!(m.closed[12..].iter().all(|c| !c));
        }
        let bad = dir.join("bad.ply");
        std::fs::write(&bad, cube_ascii().replace("4 0 3 2 1", "4 0 3 2 99")).unwrap();
        let e = TargetModel::load(&bad, 20.0).unwrap_err().to_string();
        assert!(e.contains("bad.ply") && e.contains("99"), "{e}");
        std::fs::write(&bad, b"solid stl\n").unwrap();
        let e = TargetModel::load(&bad, 20.0).unwrap_err().to_string();
        assert!(e.contains("not a PLY file"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Inside a double-sided sheet each edge has four faces: it is told as the two faces of one
    /// side and their reversed copies, a crease by the angle between the two; four faces that
    /// are not such a sheet stay a crease.
    #[test]
    fn an_edge_inside_a_double_sided_sheet_has_one_side_s_faces_and_their_backs() {
        let v = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.5, 0.5, 1.0),
        ];
        let sheet = [[0, 1, 2], [0, 2, 1], [0, 2, 3], [0, 3, 2]];
        let m = TargetModel::from_mesh(&v, &sheet, 20.0).unwrap();
        let inner = |m: &TargetModel| {
            *m.edges
                .iter()
                .find(|e| (e.a - e.b).norm() > 1.2)
                .expect("the diagonal")
        };
        let e = inner(&m);
        assert!(!e.crease, "{e:?}");
        // faces 0 and 2 are the front side (+z), 1 and 3 their backs
        assert_eq!((e.faces, e.backs), ([0, 2], [1, 3]), "{e:?}");
        assert!((0..4).all(|f| e.has_face(f)) && !e.has_face(4));
        // the same four faces in another order pair the same way
        let m =
            TargetModel::from_mesh(&v, &[sheet[1], sheet[3], sheet[0], sheet[2]], 20.0).unwrap();
        let e = inner(&m);
        assert_eq!((e.faces, e.backs), ([0, 1], [2, 3]), "{e:?}");
        // the sheet's one side and a double-sided fin on the diagonal: not a sheet
        let fins = [[0, 1, 2], [0, 2, 3], [0, 4, 2], [2, 4, 0]];
        let e = inner(&TargetModel::from_mesh(&v, &fins, 20.0).unwrap());
        assert!(e.crease && e.backs == [u32::MAX; 2], "{e:?}");
    }
}
