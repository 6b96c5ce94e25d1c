//! The model placed at a pose: every face, normal and edge end in the camera frame, and which
//! faces are front-facing and drawn. Each refinement iteration starts here.

use nalgebra::{Rotation3, Vector3};

use super::model::{self, TargetModel};

/// The model's distinct vertex positions (faces' corners and edges' ends, welded by their
/// bits as the model's edges are, [`model::Weld`]), and per face and per edge the index of each
/// of its corners or ends among them.
#[derive(Debug)]
struct Welded {
    vertices: Vec<Vector3<f64>>,
    faces: Vec<[u32; 3]>,
    edges: Vec<[u32; 2]>,
}

impl Welded {
    fn new(model: &TargetModel) -> Self {
        let mut weld = model::Weld::default();
        let faces = model
            .faces
            .iter()
            .map(|f| [weld.id(&f[0]), weld.id(&f[1]), weld.id(&f[2])])
            .collect();
        let edges = model
            .edges
            .iter()
            .map(|e| [weld.id(&e.a), weld.id(&e.b)])
            .collect();
        Self {
            vertices: weld.vertices,
            faces,
            edges,
        }
    }
}

/// The model at the last [`Placement::place`], camera frame; buffers sized once from the model.
#[derive(Debug)]
pub(crate) struct Placement {
    /// The model's distinct vertices, each placed once per placement.
    welded: Welded,
    vertices_cam: Vec<Vector3<f64>>,
    /// Each face's corners.
    pub(crate) faces_cam: Vec<[Vector3<f64>; 3]>,
    /// Each face's outward normal.
    pub(crate) normals_cam: Vec<Vector3<f64>>,
    /// Front-facing.
    pub(crate) front: Vec<bool>,
    /// Drawn by a render: front-facing or in an open part of the model (the back faces of a
    /// closed part are always hidden, [`TargetModel::closed`]).
    pub(crate) drawn: Vec<bool>,
    /// Each edge's ends, in the order of the model's edges.
    pub(crate) ends_cam: Vec<[Vector3<f64>; 2]>,
}

impl Placement {
    /// Buffers for `model`, nothing placed yet (every face drawn).
    pub(crate) fn new(model: &TargetModel) -> Self {
        let n = model.faces.len();
        let welded = Welded::new(model);
        Self {
            vertices_cam: vec![Vector3::zeros(); welded.vertices.len()],
            welded,
            faces_cam: vec![[Vector3::zeros(); 3]; n],
            normals_cam: vec![Vector3::zeros(); n],
            front: vec![false; n],
            drawn: vec![true; n],
            ends_cam: vec![[Vector3::zeros(); 2]; model.edges.len()],
        }
    }

    /// How many distinct vertices a placement places.
    #[cfg(test)]
    pub(crate) fn distinct_vertices(&self) -> usize {
        self.welded.vertices.len()
    }

    /// Places `model` (the one this was made for) at (r, t): faces, normals and edge ends in the
    /// camera frame. Each distinct vertex is placed once (the same bits as placing it per face:
    /// the same `r * p + t` on the same p), then copied to its faces and edges.
    pub(crate) fn place(&mut self, model: &TargetModel, r: &Rotation3<f64>, t: &Vector3<f64>) {
        let m = model;
        let w = &self.welded;
        for (p, out) in w.vertices.iter().zip(self.vertices_cam.iter_mut()) {
            *out = r * p + t;
        }
        let v = &self.vertices_cam;
        for (i, ids) in w.faces.iter().enumerate() {
            let fc = [v[ids[0] as usize], v[ids[1] as usize], v[ids[2] as usize]];
            let n = r * m.normals[i];
            self.front[i] = n.dot(&fc[0]) < 0.0;
            self.drawn[i] = self.front[i] || !m.closed[i];
            self.faces_cam[i] = fc;
            self.normals_cam[i] = n;
        }
        for (ids, out) in w.edges.iter().zip(self.ends_cam.iter_mut()) {
            *out = [v[ids[0] as usize], v[ids[1] as usize]];
        }
    }
}
