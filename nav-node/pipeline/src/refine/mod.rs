//! Refinement: each accepted network estimate registered against the known target model in the
//! frame's depth map and image (DESIGN §6), and its covariance.
//!
//! One robust Gauss-Newton problem over the six pose parameters: the depth term (mostly
//! translation), the image-edge term (mostly rotation, see [`terms`]) and the network's
//! estimate as a prior with its measured error. Bounded iterations; every buffer is sized at
//! start-up from the model and the frame geometry, so a frame allocates nothing here; plain
//! sequential f64 arithmetic, so the result is the same bit for bit on any thread count.
//!
//! A start far off (the outer contour, located in the depth map after the depth's first
//! iterations, more than `contour_gate_px` away) first goes through a coarse stage: a few
//! iterations with the image term on that contour alone, found in the depth map's valid pixels
//! and searched further than the grey levels are. The background gives a range sensor no depth,
//! so that contour has none of the clutter (the Earth, the target's own creases) a wide search
//! in the grey levels meets, which is what limited the basin; a depth pixel is two RGB pixels,
//! so the grey levels then take over for the precision. A start within the gate goes to the
//! grey levels at once, exactly as without the stage.
//!
//! A refinement at acquisition (no refined pose to track from, [`Refiner::acquire`]) is tried
//! again from its own result tilted about the camera's x and y axes (`tilt_hypotheses_deg`, both
//! ways), and the start that fits best is kept. A tilt out of the image plane is what the
//! silhouette of a small target shows least and a noisy depth map of a few hundred pixels does
//! not fix alone: from 10° off, the fits that ended in a wrong minimum had kept a tilt of 4–10°
//! about x or y, with fewer edge points found and a larger depth residual than right fits
//! ([`fit_cost`] compares them).
//!
//! Converged means a step small against the estimate's uncertainty, or two steps that cancel:
//! an association that changes sides with each iterate (a face's visibility, which of two image
//! edges a search finds) makes the iterates alternate between two poses, and their midpoint is
//! taken (without it such a fit ran to the iteration limit and failed as not converged).
//!
//! A fit gate decides whether the refined pose is published: enough inliers per term, residuals
//! that fit their noise, little measured depth left uncovered by the model (a pose in another
//! minimum keeps its own pixels on the surface and leaves part of the target bare), a
//! correction of plausible size, convergence. Otherwise the network's
//! pose is published with the network's covariance and the reason (`NAV_REFINE_*`).

pub mod model;
pub mod raster;
pub mod terms;

use nalgebra::{Matrix6, Rotation3, Vector3, Vector6};
use nav_msgs::*;

use crate::config::RefineConfig;
use crate::so3;
use model::TargetModel;
use raster::{Pinhole, Raster};
use terms::{
    ContourSearch, EdgeFinder, EdgeSearch, FaceSums, FrameView, GreySearch, Normal, Robust,
    TermStats, Visibility, depth_term, image_term,
};

/// Most image edge samples per iteration.
const MAX_EDGE_SAMPLES: usize = 4096;
/// Largest rotation step per iteration, rad (3°), and translation step, m.
const MAX_STEP_RAD: f64 = 0.052;
const MAX_STEP_M: f64 = 0.03;
/// The measurements must carry at least this much information, relative to the prior's, in
/// every direction of the pose but [`PRIOR_ONLY_DIRECTIONS`].
const MIN_MEASURED_OVER_PRIOR: f64 = 1.0;
/// Directions of the pose the measurements may leave to the prior (measured less than
/// [`MIN_MEASURED_OVER_PRIOR`]), where the published covariance is then about the prior's: one. A
/// small target seen end-on, or far off, shows a tilt about camera x (y) much as a shift along
/// y (x): the one combination of the two goes unmeasured while the other five directions are
/// measured well. Refusing such frames published the network's pose for all six (seeds 201–203,
/// fly-around 90 % refined, 1.00° / e_t 0.0016); with one direction left to the prior, 99.8 %,
/// 0.80° / 0.0004, mean NEES 3.8 → 3.5. Two or more (a plane seen in depth, a blank image) stay
/// degenerate.
const PRIOR_ONLY_DIRECTIONS: usize = 1;
/// Iterations with the depth term alone (translation only) before the image term joins.
const DEPTH_FIRST_ITERATIONS: u32 = 2;
/// Converged when a step is small against the estimate's own uncertainty: δᵀHδ below this
/// (a step of less than one standard deviation in the information metric). Steps along a weakly
/// observed direction then stop early, as they should: they are within the covariance
/// published. 2, 3 and 4 were measured and not kept (deploy/README.md, "The stage's cost per
/// tracked frame").
const CONVERGED_CHI2: f64 = 1.0;
/// The depth term's weight against the image term's in [`fit_cost`]. Each term's cost is a
/// mean, and the depth has 5–8 times as many samples as the edges (at 1–2.5 m), so at 2 a depth
/// pixel's misfit counted for less than an edge sample's, and a start into another minimum that
/// found a few more edges won against one that fitted the depth far better. Development seeds
/// through the pipeline (`refine_eval pipeline`, five scenarios, with
/// [`terms::unexplained_depth`]): 2 / 4 / 8 / 16 gave 0.531° / 0.530° / 0.530° / 0.530° on
/// 201–203 and 0.520° / 0.520° / 0.518° / 0.520° on 204–206; basin from 10° / 10 cm at 8: 99.1 %
/// and 98.7 % (99.0 % and 98.7 % at 2). Until 2026-12-23 it was 2 (seed 201, 10° starts: 1, 2
/// and 4 converged within 1 % of each other).
const DEPTH_COST_WEIGHT: f64 = 8.0;
/// How far beyond the model's render, px of the depth map, [`terms::unexplained_depth`] looks
/// for measured surface it leaves uncovered (2, 4 and 8 gave the same poses, seeds 201–206).
const UNEXPLAINED_MARGIN_PX: usize = 2;
/// Starts of an acquisition besides the first: its result tilted both ways about camera x, y.
const TILT_HYPOTHESES: usize = 4;
/// An acquisition whose first start ended further than this from the network's estimate (χ²
/// of the rotation between them, in the network's measured error per axis: 2σ) also starts from
/// the mirror image of that result through the estimate, the same rotation the other way. A
/// first start that walked away from the truth walked across the estimate, and the truth lies
/// on the mirror's side. From 10° / 10 cm on seeds 201–203, 27 of the 48 frames that did not
/// converge had a passing fit at the truth of lower cost than the one kept: the first start
/// ended 12–21° off about camera x or y, and the tilted starts around that result went back to
/// it.
const MIRROR_CHI2: f64 = 4.0;

/// What the refinement made of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// `NAV_REFINE_*`.
    pub status: u32,
    /// The last iterate's rotation (to be used only when `status` is `NAV_REFINE_OK`).
    pub r: Rotation3<f64>,
    /// The last iterate's translation.
    pub t: Vector3<f64>,
    /// Covariance of (δθ, t), row-major: the refinement's when refined, else the prior's.
    pub covariance: [[f64; 6]; 6],
    /// Iterations done (by an acquisition: all its starts together).
    pub iterations: u32,
    /// Starts tried (an acquisition's first, its tilted ones and the mirror; else 1).
    pub starts: u32,
    /// The depth term's figures at the last iteration (its inliers are the pose's
    /// `depth_inliers`).
    pub depth: TermStats,
    /// The image term's figures at the last iteration (its inliers are the pose's
    /// `edge_inliers`).
    pub edges: TermStats,
    /// The last step's size in the information metric, δᵀHδ (converged below 1).
    pub last_step_chi2: f64,
    /// It went through the coarse stage (the outer contour, from the depth map, was off).
    pub coarse: bool,
}

/// The covariance of the network's estimate, the refinement's prior: diagonal, from its
/// measured error per camera axis (`prior_sigma_rot_deg`, `prior_sigma_t_m`).
pub fn network_covariance(c: &RefineConfig) -> [[f64; 6]; 6] {
    let sigma = c
        .prior_sigma_rot_deg
        .map(f64::to_radians)
        .into_iter()
        .chain(c.prior_sigma_t_m);
    let mut cov = [[0.0; 6]; 6];
    for (i, s) in sigma.enumerate() {
        cov[i][i] = s * s;
    }
    cov
}

/// How well a finished refinement fits its frame, to choose between starts (lower is better;
/// infinite unless it passed the fit gate): per term, the mean over its samples of the squared
/// normalised residual truncated at the outlier threshold, so that an edge point or a depth
/// pixel a wrong pose does not find costs as much as an outlier, and so does a measured depth
/// pixel the pose leaves uncovered ([`TermStats::unexplained`]: counted among the depth's
/// samples); the depth's mean weighted by [`DEPTH_COST_WEIGHT`]. A mean, not a sum, because
/// starts see different parts of the model.
pub fn fit_cost(out: &Refined, outlier_sigmas: f64) -> f64 {
    if out.status != NAV_REFINE_OK {
        return f64::INFINITY;
    }
    let truncated = |s: &TermStats| {
        let missed = f64::from(s.samples.saturating_sub(s.inliers) + s.unexplained);
        (s.sum_sq + missed * outlier_sigmas * outlier_sigmas)
            / f64::from((s.samples + s.unexplained).max(1))
    };
    truncated(&out.edges) + DEPTH_COST_WEIGHT * truncated(&out.depth)
}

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

/// The refinement, built once at start-up.
#[derive(Debug)]
pub struct Refiner {
    cfg: RefineConfig,
    model: TargetModel,
    /// The model's distinct vertices, each placed once per placement ([`Self::place`]).
    welded: Welded,
    vertices_cam: Vec<Vector3<f64>>,
    faces_cam: Vec<[Vector3<f64>; 3]>,
    normals_cam: Vec<Vector3<f64>>,
    /// The depth term's sums per face (zero between its calls).
    face_sums: Vec<FaceSums>,
    /// Front-facing at the last placement.
    front: Vec<bool>,
    /// Drawn by a render at the last placement: front-facing or in an open part of the model
    /// (the back faces of a closed part are always hidden, [`TargetModel::closed`]).
    drawn: Vec<bool>,
    ends_cam: Vec<[Vector3<f64>; 2]>,
    depth_raster: Raster,
    /// The image's z-buffer, where the image term's visibility needs one of its own
    /// ([`Grids::visibility_scale`]; empty otherwise).
    rgb_raster: Raster,
    /// Pixels of the z-buffer the image term reads visibility in per image pixel, x and y.
    visibility_scale: Option<(f64, f64)>,
    prior_info: Vector6<f64>,
    /// This refinement goes through the coarse stage (set at its first image iteration).
    coarse: bool,
    /// This refinement's depth-first iterations: [`DEPTH_FIRST_ITERATIONS`], none from the
    /// track ([`Self::refine_from_track`]).
    depth_first_n: u32,
}

/// Grid sizes the refinement works on.
#[derive(Debug, Clone, Copy)]
pub struct Grids {
    /// RGB width, height.
    pub rgb: (usize, usize),
    /// Depth width, height.
    pub depth: (usize, usize),
}

impl Grids {
    /// Where the image term's visibility (which model face an image point sees) can be read
    /// in the depth map's z-buffer, rendered for the depth term anyway: when the depth grid has
    /// at least half the image's pixels on both axes (2 × 203 ≥ 405 in the shipped geometry,
    /// 2 × 320 ≥ 640 in a common one). Then its pixels per image pixel, x and y; `None` when
    /// the image needs a z-buffer of its own. Rendering the depth map's grid alone takes a
    /// quarter of the pixels and half the rows of the image's: a quarter less time in the
    /// refinement (the bench's approach, `deploy/README.md`).
    pub fn visibility_scale(&self) -> Option<(f64, f64)> {
        let ratio =
            |rgb: usize, depth: usize| (depth.max(2) as f64 - 1.0) / (rgb.max(2) as f64 - 1.0);
        let half = |rgb: usize, depth: usize| 2 * depth >= rgb;
        (half(self.rgb.0, self.depth.0) && half(self.rgb.1, self.depth.1)).then(|| {
            (
                ratio(self.rgb.0, self.depth.0),
                ratio(self.rgb.1, self.depth.1),
            )
        })
    }
}

impl Refiner {
    /// A refiner for `model` on frames of `grids`.
    pub fn new(cfg: RefineConfig, model: TargetModel, grids: Grids) -> Self {
        let k = |(width, height): (usize, usize)| Pinhole {
            fx: 1.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
            width,
            height,
        };
        let n = model.faces.len();
        let cov = network_covariance(&cfg);
        // the fit's prior: the rotation's `prior_rot_scale` times wider than measured
        let widen = |i: usize| {
            if i < 3 {
                cfg.prior_rot_scale.powi(2)
            } else {
                1.0
            }
        };
        let prior_info = Vector6::from_fn(|i, _| 1.0 / (cov[i][i] * widen(i)));
        let visibility_scale = grids.visibility_scale();
        let welded = Welded::new(&model);
        Self {
            vertices_cam: vec![Vector3::zeros(); welded.vertices.len()],
            welded,
            faces_cam: vec![[Vector3::zeros(); 3]; n],
            normals_cam: vec![Vector3::zeros(); n],
            face_sums: vec![FaceSums::default(); n],
            front: vec![false; n],
            drawn: vec![true; n],
            ends_cam: vec![[Vector3::zeros(); 2]; model.edges.len()],
            depth_raster: Raster::new(k(grids.depth)),
            rgb_raster: Raster::new(k(match visibility_scale {
                Some(_) => (0, 0),
                None => grids.rgb,
            })),
            visibility_scale,
            cfg,
            model,
            prior_info,
            coarse: false,
            depth_first_n: DEPTH_FIRST_ITERATIONS,
        }
    }

    /// The settings it was built with.
    pub fn config(&self) -> RefineConfig {
        self.cfg
    }

    /// Image iterations of this refinement's coarse stage.
    fn coarse_iterations(&self) -> u32 {
        if self.coarse {
            self.cfg.contour_iterations
        } else {
            0
        }
    }

    /// Whether iteration `it` is one of the depth's first, translation only (both terms on).
    fn depth_first(&self, it: u32) -> bool {
        self.cfg.depth_term && self.cfg.image_term && it < self.depth_first_n
    }

    /// Places the model at (r, t): faces, normals and edge ends in the camera frame.
    /// Each distinct vertex is placed once (the same bits as placing it per face: the same
    /// `r * p + t` on the same p), then copied to its faces and edges.
    fn place(&mut self, r: &Rotation3<f64>, t: &Vector3<f64>) {
        let m = &self.model;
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

    /// One linearisation at (r, t): the normal equations of every term and its statistics.
    fn linearise(
        &mut self,
        frame: &FrameView<'_>,
        r: &Rotation3<f64>,
        t: &Vector3<f64>,
        prior: (&Rotation3<f64>, &Vector3<f64>),
        iteration: u32,
        finder: &mut dyn EdgeFinder,
    ) -> (Normal, TermStats, TermStats) {
        let cfg = self.cfg;
        let translation_only = self.depth_first(iteration);
        self.place(r, t);
        let robust = self.robust();
        let mut normal = Normal::zero();
        let mut depth = TermStats::default();
        let mut edges = TermStats::default();
        // first the depth alone fixes the translation, rotation held where it is: a depth map
        // says little about rotation, and far from it its associations pull rotation astray;
        // then both terms from a good translation, the edge search range shrinking
        let image_iteration = iteration
            .checked_sub(self.depth_first_n * u32::from(cfg.depth_term))
            .filter(|_| cfg.image_term);
        let kd = frame
            .k
            .scaled_to(frame.depth.width as usize, frame.depth.height as usize);
        // the image term's visibility in the depth map's z-buffer where it can be
        // ([`Grids::visibility_scale`]), in the image's own otherwise
        let in_depth = self.visibility_scale.is_some();
        if image_iteration.is_some() && !in_depth {
            self.rgb_raster
                .render(frame.k, &self.faces_cam, Some(&self.drawn[..]));
        }
        if cfg.depth_term || (image_iteration.is_some() && in_depth) {
            self.depth_raster
                .render(kd, &self.faces_cam, Some(&self.drawn[..]));
        }
        if cfg.depth_term {
            depth = depth_term(
                frame,
                &self.depth_raster,
                &self.faces_cam,
                &self.normals_cam,
                t,
                cfg.depth_sigma_per_m2,
                &robust,
                translation_only,
                &mut self.face_sums,
                &mut normal,
            );
        }
        if let Some(image_iteration) = image_iteration {
            // the first image iteration looks at the outer contour in the depth map: a start
            // whose contour is off by more than the grey-level search can follow goes through
            // the coarse stage (the contour alone, searched further: a wide basin) first
            if image_iteration == 0 && cfg.contour_iterations > 0 && cfg.depth_term {
                let (probe, stats) = self.contour_probe(frame, t, finder);
                let rms_px = stats.rms() * terms::depth_pixel_px(frame);
                self.coarse = 2 * stats.inliers < stats.samples || rms_px > cfg.contour_gate_px;
                if self.coarse {
                    normal.merge(&probe);
                    edges = stats;
                }
            }
            let coarse_iterations = self.coarse_iterations();
            if image_iteration >= coarse_iterations {
                let grey_iteration = image_iteration - coarse_iterations;
                let range = (cfg.edge_search_px * 0.5f64.powi(grey_iteration as i32))
                    .max(cfg.edge_search_px / 3.0)
                    .min(32.0);
                edges = image_term(
                    frame,
                    &self.visibility(),
                    &self.model.edges,
                    &self.ends_cam,
                    &self.front,
                    t,
                    &self.edge_search(range, None),
                    &robust,
                    finder,
                    &mut normal,
                );
            } else if image_iteration > 0 {
                let (probe, stats) = self.contour_probe(frame, t, finder);
                normal.merge(&probe);
                edges = stats;
            }
        }
        // the network's estimate: residual (log(R R_nᵀ), t − t_n), identity Jacobian
        let (rn, tn) = prior;
        let dr = so3::log(&(r * rn.inverse()));
        let dt = t - tn;
        for i in 0..6 {
            let mut j = Vector6::zeros();
            j[i] = 1.0;
            let res = if i < 3 { dr[i] } else { dt[i - 3] };
            normal.add(&j, res, self.prior_info[i]);
        }
        (normal, depth, edges)
    }

    /// The z-buffer the image term's visibility is read in, as the last render of an image
    /// iteration left it.
    fn visibility(&self) -> Visibility<'_> {
        match self.visibility_scale {
            Some(scale) => Visibility {
                raster: &self.depth_raster,
                scale,
            },
            None => Visibility {
                raster: &self.rgb_raster,
                scale: (1.0, 1.0),
            },
        }
    }

    /// The robust weighting of every term.
    fn robust(&self) -> Robust {
        Robust {
            huber: self.cfg.huber_sigmas,
            outlier: self.cfg.outlier_sigmas,
        }
    }

    /// The image term's settings: the grey levels searched ±`range_px`, or the outer contour.
    fn edge_search(&self, range_px: f64, contour: Option<ContourSearch>) -> EdgeSearch {
        EdgeSearch {
            range_px,
            step_px: self.cfg.edge_step_px,
            min_contrast: self.cfg.edge_min_contrast_dn,
            sigma_px: self.cfg.edge_sigma_px,
            crease_sigma_px: self.cfg.crease_sigma_px,
            max_samples: MAX_EDGE_SAMPLES,
            contour,
        }
    }

    /// The outer contour's term in the depth map at the placement and visibility z-buffer of
    /// the last [`Self::place`] and render (the start of the image iterations): its normal equations
    /// apart, and its figures.
    fn contour_probe(
        &self,
        frame: &FrameView<'_>,
        t: &Vector3<f64>,
        finder: &mut dyn EdgeFinder,
    ) -> (Normal, TermStats) {
        let mut probe = Normal::zero();
        let contour = ContourSearch {
            range_px: self.cfg.contour_search_px,
        };
        let stats = image_term(
            frame,
            &self.visibility(),
            &self.model.edges,
            &self.ends_cam,
            &self.front,
            t,
            &self.edge_search(0.0, Some(contour)),
            &self.robust(),
            finder,
            &mut probe,
        );
        (probe, stats)
    }

    /// Refines the network's estimate (r0, t0) on `frame`.
    pub fn refine(
        &mut self,
        frame: &FrameView<'_>,
        r0: Rotation3<f64>,
        t0: Vector3<f64>,
    ) -> Refined {
        self.refine_with(frame, r0, t0, &mut GreySearch)
    }

    /// The most iterations one refinement runs: `max_iterations`, and the coarse stage's on top.
    /// The pipeline holds a whole frame to it (both starts together), which bounds the stage's
    /// worst case.
    pub fn frame_iterations(&self) -> u32 {
        self.cfg.max_iterations + self.cfg.contour_iterations
    }

    /// The fewest iterations in which a refinement from the network's estimate can converge
    /// (the depth's first iterations come before convergence is looked at); one from the track
    /// ([`Self::refine_from_track`]) has none of those and may converge in one.
    pub fn min_iterations(&self) -> u32 {
        1 + DEPTH_FIRST_ITERATIONS * u32::from(self.cfg.depth_term && self.cfg.image_term)
    }

    /// The most iterations an acquisition runs: [`Self::frame_iterations`] for each of its starts
    /// (the first, the tilted ones, the mirror).
    pub fn acquisition_iterations(&self) -> u32 {
        let starts = if self.cfg.tilt_hypotheses_deg > 0.0 {
            2 + TILT_HYPOTHESES as u32
        } else {
            1
        };
        self.frame_iterations() * starts
    }

    /// [`Self::refine`] for an estimate with no refined pose to track from (the first frame, or
    /// after a frame that was not refined): when `tilt_hypotheses_deg` is set, the result is
    /// refined again from itself tilted by that angle about camera x and y, both ways, and of
    /// the starts that pass the fit gate the one of least [`fit_cost`] is kept (the first on a
    /// tie); where the first ended further than [`MIRROR_CHI2`] from the estimate, its mirror
    /// image through the estimate is a start too. The prior stays the network's estimate for
    /// every start. `iterations` counts all the starts' (at most
    /// [`Self::acquisition_iterations`]).
    pub fn acquire(
        &mut self,
        frame: &FrameView<'_>,
        r0: Rotation3<f64>,
        t0: Vector3<f64>,
    ) -> Refined {
        let first = self.run(frame, (r0, t0), (r0, t0), &mut GreySearch, u32::MAX, false);
        let tilt = self.cfg.tilt_hypotheses_deg.to_radians();
        if tilt <= 0.0 || first.iterations == 0 {
            return first;
        }
        let outlier = self.cfg.outlier_sigmas;
        let (mut best, mut best_cost) = (first, fit_cost(&first, outlier));
        let mut iterations = first.iterations;
        let axes = [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()];
        let mut starts = [first.r; TILT_HYPOTHESES + 1];
        for (s, axis) in starts.iter_mut().zip(axes.iter().take(TILT_HYPOTHESES)) {
            *s = so3::exp(&(axis * tilt)) * first.r;
        }
        // the first's rotation from the estimate, in the estimate's own measured error
        let moved = so3::log(&(first.r * r0.inverse()));
        let sigma = self.cfg.prior_sigma_rot_deg.map(f64::to_radians);
        let chi2: f64 = (0..3).map(|i| (moved[i] / sigma[i]).powi(2)).sum();
        let n = if chi2 > MIRROR_CHI2 {
            starts[TILT_HYPOTHESES] = so3::exp(&(-moved)) * r0;
            TILT_HYPOTHESES + 1
        } else {
            TILT_HYPOTHESES
        };
        for r in &starts[..n] {
            let out = self.run(
                frame,
                (r0, t0),
                (*r, first.t),
                &mut GreySearch,
                u32::MAX,
                false,
            );
            iterations += out.iterations;
            let cost = fit_cost(&out, outlier);
            if cost < best_cost {
                (best, best_cost) = (out, cost);
            }
        }
        best.iterations = iterations;
        best.starts = 1 + n as u32;
        best
    }

    /// [`Self::refine`] with at most `limit` iterations in all, the coarse stage's included (a
    /// second start gets what the first left of [`Self::frame_iterations`]).
    pub fn refine_limited(
        &mut self,
        frame: &FrameView<'_>,
        r0: Rotation3<f64>,
        t0: Vector3<f64>,
        limit: u32,
    ) -> Refined {
        self.run(frame, (r0, t0), (r0, t0), &mut GreySearch, limit, false)
    }

    /// [`Self::refine_limited`] from the last refined pose carried to this frame (the tracker's
    /// prediction), which is its prior too. Its translation is already the depth's fit, so the
    /// refinement goes to both terms at once: no centroid shift, no translation-only
    /// iterations, and it may converge in one iteration. As the pipeline's second start
    /// (development seeds 201–203 / 204–206, through the pipeline): 0.546° → 0.538° and
    /// 0.541° → 0.531°; its five iterations are five of both terms, not three.
    pub fn refine_from_track(
        &mut self,
        frame: &FrameView<'_>,
        r: Rotation3<f64>,
        t: Vector3<f64>,
        limit: u32,
    ) -> Refined {
        self.run(frame, (r, t), (r, t), &mut GreySearch, limit, true)
    }

    /// [`Self::refine`] with another way of locating the image's edges (a test's exact edges).
    pub fn refine_with(
        &mut self,
        frame: &FrameView<'_>,
        r0: Rotation3<f64>,
        t0: Vector3<f64>,
        finder: &mut dyn EdgeFinder,
    ) -> Refined {
        self.run(frame, (r0, t0), (r0, t0), finder, u32::MAX, false)
    }

    /// The refinement proper, for every entry point (never inlined: `deploy/instructions.sh`
    /// counts the stage's instructions inside it): the prior (r0, t0), the network's estimate,
    /// and the start.
    #[inline(never)]
    fn run(
        &mut self,
        frame: &FrameView<'_>,
        (r0, t0): (Rotation3<f64>, Vector3<f64>),
        start: (Rotation3<f64>, Vector3<f64>),
        finder: &mut dyn EdgeFinder,
        limit: u32,
        from_track: bool,
    ) -> Refined {
        let mut out = Refined {
            status: NAV_REFINE_DEGENERATE,
            r: r0,
            t: t0,
            covariance: network_covariance(&self.cfg),
            iterations: 0,
            starts: 1,
            depth: TermStats::default(),
            edges: TermStats::default(),
            last_step_chi2: f64::INFINITY,
            coarse: false,
        };
        let k = frame.k;
        if ![k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite()) || k.fx <= 0.0 || k.fy <= 0.0 {
            return out;
        }
        let (mut r, mut t) = start;
        // from the track, the translation is already the depth's fit: no centroid shift, no
        // translation-only iterations
        self.depth_first_n = if from_track {
            0
        } else {
            DEPTH_FIRST_ITERATIONS
        };
        if self.cfg.depth_term && !from_track {
            t += self.centroid_shift(frame, &r, &t);
        }
        let mut converged = false;
        let mut last = (Normal::zero(), TermStats::default(), TermStats::default());
        self.coarse = false;
        let mut it = 0;
        let mut previous: Option<Vector6<f64>> = None;
        // the coarse stage's iterations come on top of the limit
        while it < (self.cfg.max_iterations + self.coarse_iterations()).min(limit) {
            last = self.linearise(frame, &r, &t, (&r0, &t0), it, finder);
            out.iterations = it + 1;
            let h = last.0.h();
            let Some(chol) = h.cholesky() else {
                return out;
            };
            let step = -chol.solve(&last.0.g);
            if !step.iter().all(|v| v.is_finite()) {
                return out;
            }
            let (mut w, mut v) = (
                step.fixed_rows::<3>(0).into_owned(),
                step.fixed_rows::<3>(3).into_owned(),
            );
            // the depth's first iterations hold the rotation where the start put it: their
            // rotation rows carry the prior alone, whose step would take a start other than the
            // network's estimate (a tilted hypothesis, the last refined pose) straight back to it
            if self.depth_first(it) {
                w = Vector3::zeros();
            }
            if w.norm() > MAX_STEP_RAD {
                w *= MAX_STEP_RAD / w.norm();
            }
            if v.norm() > MAX_STEP_M {
                v *= MAX_STEP_M / v.norm();
            }
            r = so3::exp(&w) * r;
            t += v;
            // converged only once every term is in, the grey levels locating every edge
            let all_terms = !(self.cfg.image_term && self.cfg.depth_term)
                || it >= self.depth_first_n + self.coarse_iterations();
            let chi2 = (step.transpose() * h * step)[(0, 0)];
            out.last_step_chi2 = chi2;
            if all_terms && chi2 < CONVERGED_CHI2 {
                converged = true;
                break;
            }
            // a limit cycle: an edge or a depth pixel that changes sides with each iterate
            // (visibility, which image edge a search finds) makes the iterates alternate
            // between two poses, each step undoing the last. Where the two steps together are
            // small against the uncertainty, the iterate has settled: the midpoint of the two
            // poses is the answer, and the fit is converged
            let applied = Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
            if let Some(p) = previous.filter(|_| all_terms) {
                let two: Vector6<f64> = applied + p;
                if (two.transpose() * h * two)[(0, 0)] < CONVERGED_CHI2 {
                    r = so3::exp(&(-0.5 * w)) * r;
                    t -= 0.5 * v;
                    converged = true;
                    break;
                }
            }
            previous = all_terms.then_some(applied);
            it += 1;
        }
        let (normal, mut depth, edges) = last;
        if self.cfg.depth_term && out.iterations > 0 {
            // the last linearisation's render: the pose its depth figures are of (with no
            // iteration run, the z-buffer is another refinement's)
            depth.unexplained =
                terms::unexplained_depth(frame, &self.depth_raster, UNEXPLAINED_MARGIN_PX);
        }
        out.coarse = self.coarse;
        (out.r, out.t) = (r, t);
        (out.depth, out.edges) = (depth, edges);
        let h = normal.h();
        if !self.measures_enough_directions(&h) {
            return out;
        }
        out.status = self.fit_gate(&depth, &edges, converged, (&r, &t), (&r0, &t0));
        if out.status == NAV_REFINE_OK {
            let Some(cov) = h.try_inverse() else {
                out.status = NAV_REFINE_DEGENERATE;
                return out;
            };
            let mut cov: Matrix6<f64> = cov * self.cfg.covariance_scale;
            let (fr, ft) = (
                self.cfg.covariance_floor_rot_deg.to_radians(),
                self.cfg.covariance_floor_t_m,
            );
            for i in 0..6 {
                cov[(i, i)] += if i < 3 { fr * fr } else { ft * ft };
            }
            for (i, row) in out.covariance.iter_mut().enumerate() {
                for (j, c) in row.iter_mut().enumerate() {
                    // symmetric by construction; average away rounding
                    *c = 0.5 * (cov[(i, j)] + cov[(j, i)]);
                }
            }
        }
        out
    }

    /// A first translation step from the depth map alone: the shift that brings the centroid of
    /// the model's visible surface (rendered at the estimate) onto the centroid of the measured
    /// points around it. It needs no association, so it works from errors of many centimetres,
    /// where a projective association or an edge search of a few pixels would not.
    fn centroid_shift(
        &mut self,
        frame: &FrameView<'_>,
        r: &Rotation3<f64>,
        t: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.place(r, t);
        let kd = frame
            .k
            .scaled_to(frame.depth.width as usize, frame.depth.height as usize);
        self.depth_raster
            .render(kd, &self.faces_cam, Some(&self.drawn[..]));
        let [x0, x1, y0, y1] = self.depth_raster.window;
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
            let ray_y = self.depth_raster.ray_y(y);
            for x in sx0..sx1 {
                let ray = Vector3::new(self.depth_raster.ray_x(x), ray_y, 1.0);
                let zm = self.depth_raster.depth_at(x, y) as f64;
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

    /// Whether the measurements alone (the information `h` less the prior's) know every
    /// direction of the pose but at most [`PRIOR_ONLY_DIRECTIONS`] at least as well as the prior
    /// does: otherwise the refinement only repeats the network along several directions (a plane
    /// seen in depth, a blank image), and is called degenerate rather than passed off as a
    /// measurement. Along the one direction it may leave, the covariance from `h` is about the
    /// prior's.
    fn measures_enough_directions(&self, h: &Matrix6<f64>) -> bool {
        // whiten by the prior: P^-1/2 (H − P⁻¹) P^-1/2, whose eigenvalues compare the two
        let s = self.prior_info.map(|i| 1.0 / i.sqrt());
        let m = Matrix6::from_fn(|i, j| {
            let prior = if i == j { self.prior_info[i] } else { 0.0 };
            (h[(i, j)] - prior) * s[i] * s[j]
        });
        let eig = m.symmetric_eigenvalues();
        eig.iter().all(|e| e.is_finite())
            && eig.iter().filter(|e| **e < MIN_MEASURED_OVER_PRIOR).count() <= PRIOR_ONLY_DIRECTIONS
    }

    /// The fit gate: the `NAV_REFINE_*` verdict on a finished refinement.
    fn fit_gate(
        &self,
        depth: &TermStats,
        edges: &TermStats,
        converged: bool,
        refined: (&Rotation3<f64>, &Vector3<f64>),
        start: (&Rotation3<f64>, &Vector3<f64>),
    ) -> u32 {
        let c = &self.cfg;
        if c.depth_term && depth.inliers < c.min_depth_inliers {
            return NAV_REFINE_FEW_DEPTH;
        }
        if c.image_term && edges.inliers < c.min_edge_inliers {
            return NAV_REFINE_FEW_EDGES;
        }
        if (c.depth_term && depth.rms() > c.max_rms_sigmas)
            || (c.image_term && edges.rms() > c.max_rms_sigmas)
        {
            return NAV_REFINE_RESIDUALS;
        }
        // measured surface the pose leaves uncovered: the depth's residuals where the model
        // is not (see [`terms::unexplained_depth`])
        if c.depth_term && depth.uncovered_more_than(c.max_unexplained_fraction) {
            return NAV_REFINE_RESIDUALS;
        }
        let angle = so3::angle_between(refined.0, start.0).to_degrees();
        if angle > c.max_correction_deg || (refined.1 - start.1).norm() > c.max_correction_m {
            return NAV_REFINE_CORRECTION;
        }
        if !converged {
            return NAV_REFINE_NOT_CONVERGED;
        }
        NAV_REFINE_OK
    }
}

#[cfg(test)]
mod tests {
    //! The refinement on synthetic frames of a known box at a known pose: exact depth from the
    //! z-buffer, and an image rendered 4×4 supersampled (so edges fall between pixels as a
    //! camera's do), each face its own grey level.
    use super::*;
    use crate::config::RefineConfig;

    const W: usize = 405;
    const H: usize = 281;
    const DW: usize = 203;
    const DH: usize = 141;

    fn k() -> Pinhole {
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
    fn cuboid(hx: f64, hy: f64, hz: f64) -> TargetModel {
        let (v, tris) = model::tests::box_mesh([hx, hy, hz], Vector3::zeros());
        TargetModel::from_mesh(&v, &tris, 25.0).unwrap()
    }

    /// Header and payload of the model at (r, t): exact depth, supersampled shaded image.
    fn frame(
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

    fn view<'a>(h: &'a FrameHeader, b: &'a [u8]) -> FrameView<'a> {
        FrameView {
            payload: b,
            rgb: &h.rgb,
            depth: &h.depth,
            k: k(),
        }
    }

    fn truth() -> (Rotation3<f64>, Vector3<f64>) {
        let r = Rotation3::from_euler_angles(0.45, 0.6, 0.2);
        (r, Vector3::new(0.012, -0.008, 1.3))
    }

    fn perturbed(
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

    fn cfg(depth: bool, image: bool) -> RefineConfig {
        RefineConfig {
            enabled: true,
            depth_term: depth,
            image_term: image,
            max_iterations: 30,
            covariance_scale: 1.0,
            ..RefineConfig::default()
        }
    }

    const GRIDS: Grids = Grids {
        rgb: (W, H),
        depth: (DW, DH),
    };

    #[test]
    fn a_closed_model_drawn_without_its_back_faces_shows_the_same_pixels() {
        let model = cuboid(0.07, 0.05, 0.04);
        assert!(model.closed.iter().all(|c| *c));
        let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
        let (r, t) = truth();
        for (deg, m) in [(0.0, 0.0), (20.0, 0.03), (75.0, 0.1)] {
            let (r, t) = perturbed(&r, &t, deg, m);
            refiner.place(&r, &t);
            let (mut all, mut culled) = (Raster::new(k()), Raster::new(k()));
            all.render(k(), &refiner.faces_cam, None);
            culled.render(k(), &refiner.faces_cam, Some(&refiner.drawn));
            let (mut drawn, mut front_pixels) = (0, 0);
            for y in 0..H {
                for x in 0..W {
                    let f = all.face_at(x as i64, y as i64);
                    drawn += usize::from(f != raster::NO_FACE);
                    front_pixels += usize::from(f != raster::NO_FACE && refiner.front[f as usize]);
                    assert_eq!(
                        (culled.face_at(x as i64, y as i64), culled.depth_at(x, y)),
                        (f, all.depth_at(x, y)),
                        "pixel {x}, {y} at {deg}°"
                    );
                }
            }
            assert!(
                drawn > 1000 && drawn == front_pixels,
                "{drawn} {front_pixels}"
            );
        }
    }

    #[test]
    fn placing_each_distinct_vertex_once_gives_every_face_and_edge_the_same_bits() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/flight/target.ply");
        let model = TargetModel::load(&path, 25.0).unwrap();
        let (faces, edges) = (model.faces.clone(), model.edges.clone());
        let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
        // the corners the faces share are placed once, not once a face
        assert!(
            refiner.welded.vertices.len() < faces.len(),
            "{} distinct vertices for {} faces",
            refiner.welded.vertices.len(),
            faces.len()
        );
        let r = Rotation3::from_euler_angles(0.3, -1.1, 2.4);
        let t = Vector3::new(0.04, -0.03, 1.7);
        refiner.place(&r, &t);
        for (i, f) in faces.iter().enumerate() {
            for (c, p) in f.iter().enumerate() {
                let placed = r * p + t;
                assert_eq!(
                    refiner.faces_cam[i][c].map(f64::to_bits),
                    placed.map(f64::to_bits),
                    "face {i} corner {c}"
                );
            }
        }
        for (i, e) in edges.iter().enumerate() {
            assert_eq!(
                refiner.ends_cam[i].map(|p| p.map(f64::to_bits)),
                [r * e.a + t, r * e.b + t].map(|p| p.map(f64::to_bits)),
                "edge {i}"
            );
        }
    }

    #[test]
    fn the_flight_target_drawn_without_hidden_faces_shows_the_same_surface() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/flight/target.ply");
        let model = TargetModel::load(&path, 25.0).unwrap();
        // the bus, panels and instruments are closed parts; one open part is always drawn
        let closed = model.closed.iter().filter(|c| **c).count();
        assert!(
            closed > model.faces.len() * 9 / 10,
            "{closed} of {}",
            model.faces.len()
        );
        assert!(closed < model.faces.len());
        let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
        for i in 0..12 {
            let a = i as f64;
            let r = Rotation3::from_euler_angles(0.5 * a, 1.3 * a, 0.7 * a);
            let t = Vector3::new(0.02 * (a - 6.0), 0.01 * (3.0 - a), 1.5 + 0.1 * a);
            refiner.place(&r, &t);
            let (mut all, mut culled) = (Raster::new(k()), Raster::new(k()));
            all.render(k(), &refiner.faces_cam, None);
            culled.render(k(), &refiner.faces_cam, Some(&refiner.drawn));
            for y in 0..H {
                for x in 0..W {
                    // the same depth everywhere; another face only where two are equally near
                    // (the common edge of two parts)
                    assert_eq!(
                        culled.depth_at(x, y),
                        all.depth_at(x, y),
                        "{x}, {y} pose {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_depth_term_alone_recovers_a_known_motion_exactly() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, false, true);
        let mut c = cfg(true, false);
        // exact data: a noise model near zero makes the measurements, not the prior, decide,
        // and plain least squares (no residual is an outlier when nothing is noisy)
        c.depth_sigma_per_m2 = 1e-7;
        (c.huber_sigmas, c.outlier_sigmas) = (1e12, 1e12);
        let mut refiner = Refiner::new(c, model, GRIDS);
        let (r0, t0) = perturbed(&r, &t, 1.0, 0.005);
        let out = refiner.refine(&view(&h, &b), r0, t0);
        assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
        let (eq, et) = (so3::angle_between(&out.r, &r), (out.t - t).norm());
        assert!(
            eq < 1e-6 && et < 1e-6,
            "rotation {eq} rad, translation {et} m"
        );
        // exact depth: every depth pixel on the model is an inlier, and what is left is the
        // depth map's f32 rounding, under the tiny σ (normalised RMS 0.2 here)
        assert!(out.depth.samples > 500, "{:?}", out.depth);
        assert_eq!(out.depth.inliers, out.depth.samples, "{:?}", out.depth);
        assert!(out.depth.rms() < 0.5, "{:?}", out.depth);
    }

    /// The image edges exactly where the model's edges project at the true pose: where the
    /// search line u + s·n crosses the true projection of the same model edge. The image term's
    /// geometry (residuals, Jacobian, the iteration) is then tested alone, without how precisely
    /// edges are located in sampled grey levels (the next test).
    struct ExactEdges {
        edges: Vec<model::Edge>,
        r: Rotation3<f64>,
        t: Vector3<f64>,
    }

    impl EdgeFinder for ExactEdges {
        fn find(
            &mut self,
            frame: &FrameView<'_>,
            edge: usize,
            u: (f64, f64),
            n: (f64, f64),
            _s: &terms::EdgeSearch,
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

    /// [`ExactEdges`], but the creases (both faces in view at the truth) are found `shift_px`
    /// off along the search line, as a texture line or a shading step beside them would be.
    struct ShiftedCreases {
        exact: ExactEdges,
        normals: Vec<Vector3<f64>>,
        shift_px: f64,
    }

    impl EdgeFinder for ShiftedCreases {
        fn find(
            &mut self,
            frame: &FrameView<'_>,
            edge: usize,
            u: (f64, f64),
            n: (f64, f64),
            s: &terms::EdgeSearch,
        ) -> Option<f64> {
            let (r, t) = (self.exact.r, self.exact.t);
            let e = &self.exact.edges[edge];
            let at = r * e.a + t;
            let front = |f: u32| (r * self.normals[f as usize]).dot(&at) < 0.0;
            let crease = e.faces[1] != u32::MAX && front(e.faces[0]) && front(e.faces[1]);
            let off = self.exact.find(frame, edge, u, n, s)?;
            Some(if crease { off + self.shift_px } else { off })
        }
    }

    #[test]
    fn creases_found_off_their_edge_pull_the_pose_less_with_their_wider_sigma() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, true);
        let error_deg = |crease_sigma_px: f64| {
            let mut c = cfg(true, true);
            c.crease_sigma_px = crease_sigma_px;
            let mut finder = ShiftedCreases {
                exact: ExactEdges {
                    edges: model.edges.clone(),
                    r,
                    t,
                },
                normals: model.normals.clone(),
                shift_px: 1.5,
            };
            let mut refiner = Refiner::new(c, model.clone(), GRIDS);
            let (r0, t0) = perturbed(&r, &t, 1.0, 0.005);
            let out = refiner.refine_with(&view(&h, &b), r0, t0, &mut finder);
            assert_eq!(out.status, NAV_REFINE_OK, "{crease_sigma_px} px: {out:?}");
            so3::angle_between(&out.r, &r).to_degrees()
        };
        // creases as sure as silhouettes: the shifted ones pull the pose off
        let same = error_deg(1.0);
        assert!(same > 0.05, "{same}°");
        // the shipped default, twice the silhouettes' σ: the silhouettes hold it closer
        let wider = error_deg(RefineConfig::default().crease_sigma_px);
        assert!(wider < 0.7 * same, "{wider}° against {same}°");
    }

    #[test]
    fn the_image_term_alone_recovers_a_known_motion_exactly_from_exact_edges() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        // the image only says which faces are visible (the search is replaced)
        let (h, b) = frame(&model, &r, &t, true, false);
        let mut c = cfg(false, true);
        // exact edges: a σ near zero makes them, not the prior, decide; plain least squares
        (c.edge_sigma_px, c.crease_sigma_px) = (1e-6, 1e-6);
        (c.huber_sigmas, c.outlier_sigmas) = (1e12, 1e12);
        let mut finder = ExactEdges {
            edges: model.edges.clone(),
            r,
            t,
        };
        // visibility in the depth map's z-buffer (the shipped grids, half the image's), and
        // in the image's own (a depth grid of a quarter: too coarse to read it in)
        let quarter = Grids {
            rgb: GRIDS.rgb,
            depth: (102, 71),
        };
        assert_eq!(GRIDS.visibility_scale(), Some((0.5, 0.5)));
        assert_eq!(quarter.visibility_scale(), None);
        for grids in [GRIDS, quarter] {
            let mut refiner = Refiner::new(c, model.clone(), grids);
            let (r0, t0) = perturbed(&r, &t, 1.0, 0.005);
            let out = refiner.refine_with(&view(&h, &b), r0, t0, &mut finder);
            assert_eq!(out.status, NAV_REFINE_OK, "{grids:?}: {out:?}");
            let (eq, et) = (so3::angle_between(&out.r, &r), (out.t - t).norm());
            assert!(
                eq < 1e-6 && et < 1e-6,
                "{grids:?}: rotation {eq} rad, translation {et} m"
            );
            assert!(out.edges.inliers > 100, "{grids:?}: {}", out.edges.inliers);
            // at the truth the exact edges lie on the model's: residuals vanish
            assert!(out.edges.inliers <= out.edges.samples, "{:?}", out.edges);
            assert!(out.edges.rms() < 1e-3, "{grids:?}: {:?}", out.edges);
        }
    }

    #[test]
    fn visibility_is_read_in_the_depth_grid_down_to_half_the_image_resolution() {
        let at = |rgb, depth| Grids { rgb, depth }.visibility_scale();
        assert_eq!(at((405, 281), (405, 281)), Some((1.0, 1.0)));
        assert_eq!(at((405, 281), (203, 141)), Some((0.5, 0.5)));
        assert_eq!(
            at((640, 480), (320, 240)),
            Some((319.0 / 639.0, 239.0 / 479.0))
        );
        // coarser than half on one axis: the image's own z-buffer
        assert_eq!(at((405, 281), (203, 140)), None);
        assert_eq!(at((405, 281), (202, 141)), None);
        assert_eq!(at((640, 480), (160, 120)), None);
    }

    /// The exact edges moved by ±`shift_px` along the normal, the sign changing with each pass
    /// over the model's edges (each linearisation): an association that changes sides with
    /// every iterate, as a visibility flip or a second image edge at the search's reach does.
    struct AlternatingEdges {
        exact: ExactEdges,
        shift_px: f64,
        last_edge: usize,
        passes: u32,
    }

    impl EdgeFinder for AlternatingEdges {
        fn find(
            &mut self,
            frame: &FrameView<'_>,
            edge: usize,
            u: (f64, f64),
            n: (f64, f64),
            s: &terms::EdgeSearch,
        ) -> Option<f64> {
            if edge < self.last_edge {
                self.passes += 1;
            }
            self.last_edge = edge;
            let sign = if self.passes.is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            self.exact
                .find(frame, edge, u, n, s)
                .map(|off| off + sign * self.shift_px)
        }
    }

    #[test]
    fn iterates_that_alternate_between_two_poses_settle_at_their_midpoint() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, false);
        let c = RefineConfig {
            max_iterations: 13,
            ..cfg(false, true)
        };
        let mut finder = AlternatingEdges {
            exact: ExactEdges {
                edges: model.edges.clone(),
                r,
                t,
            },
            shift_px: 0.7,
            last_edge: 0,
            passes: 0,
        };
        let mut refiner = Refiner::new(c, model, GRIDS);
        let (r0, t0) = perturbed(&r, &t, 1.0, 0.005);
        let out = refiner.refine_with(&view(&h, &b), r0, t0, &mut finder);
        // each step moves the edges by 1.4 px against σ 1 px on a few hundred points: never
        // small by itself, so without the midpoint this ran out of iterations, not converged
        assert!(finder.passes >= 3, "{} passes", finder.passes);
        assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
        assert!(out.iterations < 13, "{out:?}");
        // the midpoint is the truth, but for the prior's pull and the two poses' asymmetry
        let (eq, et) = (
            so3::angle_between(&out.r, &r).to_degrees(),
            (out.t - t).norm(),
        );
        assert!(eq < 0.1 && et < 0.002, "rotation {eq}°, translation {et} m");
    }

    #[test]
    fn the_image_term_alone_recovers_a_rotation_to_a_small_fraction_of_a_pixel() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, false);
        let mut c = cfg(false, true);
        (c.edge_sigma_px, c.crease_sigma_px) = (0.3, 0.3);
        let mut refiner = Refiner::new(c, model, GRIDS);
        let (r0, _) = perturbed(&r, &t, 1.0, 0.0);
        let out = refiner.refine(&view(&h, &b), r0, t);
        assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
        let eq = so3::angle_between(&out.r, &r).to_degrees();
        // not 1e-6: the image's edges are located to a few hundredths of a pixel (they are
        // sampled, as a camera's are), which at ~100 px from the centre is a few hundredths of
        // a degree
        assert!(eq < 0.08, "rotation error {eq}° from 1°");
        assert!((out.t - t).norm() < 0.002, "{}", (out.t - t).norm());
        assert!(out.edges.inliers > 100, "{}", out.edges.inliers);
    }

    #[test]
    fn a_far_start_goes_through_the_contour_stage_and_converges() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, true);
        let mut c = cfg(true, true);
        (c.contour_iterations, c.max_iterations) = (3, 10);
        // the prior as wide as the start's error, as in the basin's measurement
        (c.prior_sigma_rot_deg, c.prior_sigma_t_m) = ([10.0 / 3f64.sqrt(); 3], [0.05; 3]);
        let mut refiner = Refiner::new(c, model.clone(), GRIDS);
        let (r0, t0) = perturbed(&r, &t, 10.0, 0.08);
        let out = refiner.refine(&view(&h, &b), r0, t0);
        assert!(
            out.coarse,
            "a contour 10° and 8 cm off takes the coarse stage: {out:?}"
        );
        assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
        let (eq, et) = (
            so3::angle_between(&out.r, &r).to_degrees(),
            (out.t - t).norm(),
        );
        assert!(eq < 0.1 && et < 0.001, "rotation {eq}°, translation {et} m");
        // a start close to the truth goes straight to the grey levels: the same iterations
        // as without the stage, the same pose to the bit
        let (r1, t1) = perturbed(&r, &t, 1.0, 0.005);
        let near = refiner.refine(&view(&h, &b), r1, t1);
        assert!(!near.coarse, "{near:?}");
        let without = Refiner::new(
            RefineConfig {
                contour_iterations: 0,
                ..c
            },
            model,
            GRIDS,
        )
        .refine(&view(&h, &b), r1, t1);
        assert_eq!(near, without);
        // a limit counts the coarse stage's iterations too (a second start's budget)
        assert_eq!(refiner.frame_iterations(), 13);
        assert!(out.iterations > 5, "{out:?}");
        let limited = refiner.refine_limited(&view(&h, &b), r0, t0, 5);
        assert!(limited.coarse, "{limited:?}");
        assert_eq!(limited.iterations, 5, "{limited:?}");
        assert_eq!(limited.status, NAV_REFINE_NOT_CONVERGED, "{limited:?}");
    }

    #[test]
    fn an_acquisition_tries_its_tilted_starts_and_keeps_a_converged_one() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, true);
        let mut c = cfg(true, true);
        (c.contour_iterations, c.max_iterations) = (3, 13);
        (c.prior_sigma_rot_deg, c.prior_sigma_t_m) = ([10.0 / 3f64.sqrt(); 3], [0.05; 3]);
        let r0 = so3::exp(&(Vector3::x() * 10f64.to_radians())) * r;
        let mut refiner = Refiner::new(c, model.clone(), GRIDS);
        let one = refiner.refine(&view(&h, &b), r0, t);
        let acq = refiner.acquire(&view(&h, &b), r0, t);
        assert_eq!(acq.status, NAV_REFINE_OK, "{acq:?}");
        assert!(
            so3::angle_between(&acq.r, &r).to_degrees() < 0.05,
            "{acq:?}"
        );
        assert!((acq.t - t).norm() < 0.0005, "{acq:?}");
        // every start ran: more iterations than the first alone, within the stated bound
        assert!(
            acq.iterations > one.iterations + 4 * refiner.min_iterations(),
            "{acq:?}"
        );
        assert!(acq.iterations <= refiner.acquisition_iterations());
        assert_eq!(
            refiner.acquisition_iterations(),
            6 * refiner.frame_iterations()
        );
        // the first moved 10° from an estimate whose error is 10° (χ² 3): no mirror start
        assert_eq!(acq.starts, 5, "{acq:?}");
        // the same 10° from an estimate measured to 3° per axis (χ² 11): its mirror is tried
        // too, 20° off the other way, and loses to the truth
        let mut narrow = c;
        narrow.prior_sigma_rot_deg = [3.0; 3];
        let mut refiner = Refiner::new(narrow, model.clone(), GRIDS);
        let mirrored = refiner.acquire(&view(&h, &b), r0, t);
        assert_eq!(mirrored.starts, 6, "{mirrored:?}");
        assert_eq!(mirrored.status, NAV_REFINE_OK, "{mirrored:?}");
        assert!(
            so3::angle_between(&mirrored.r, &r).to_degrees() < 0.05,
            "{mirrored:?}"
        );
        assert!(mirrored.iterations <= refiner.acquisition_iterations());
        // no hypotheses: an acquisition is the single start, to the bit
        c.tilt_hypotheses_deg = 0.0;
        let mut plain = Refiner::new(c, model, GRIDS);
        assert_eq!(plain.acquire(&view(&h, &b), r0, t), one);
        assert_eq!(one.starts, 1);
        assert_eq!(plain.acquisition_iterations(), plain.frame_iterations());
        // a failed fit never wins a comparison
        let failed = Refined {
            status: NAV_REFINE_NOT_CONVERGED,
            ..one
        };
        assert_eq!(fit_cost(&failed, 4.0), f64::INFINITY);
        assert!(fit_cost(&one, 4.0).is_finite());
    }

    #[test]
    fn the_depth_first_iterations_keep_a_start_s_rotation_and_not_the_prior_s() {
        // a start other than the prior (a tilted hypothesis) 2° from the truth, the prior 8° off
        // the other way: the depth's first iterations move translation only; they must not
        // carry the rotation 3° an iteration back to the prior
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, true);
        let mut c = cfg(true, true);
        (c.prior_sigma_rot_deg, c.prior_sigma_t_m) = ([5.0; 3], [0.05; 3]);
        let prior = (so3::exp(&(Vector3::x() * 8f64.to_radians())) * r, t);
        let start = (so3::exp(&(Vector3::x() * -2f64.to_radians())) * r, t);
        let mut refiner = Refiner::new(c, model, GRIDS);
        let held = refiner.run(
            &view(&h, &b),
            prior,
            start,
            &mut GreySearch,
            DEPTH_FIRST_ITERATIONS,
            false,
        );
        assert_eq!(held.iterations, DEPTH_FIRST_ITERATIONS, "{held:?}");
        assert_eq!(held.r, start.0, "{held:?}");
        // and from there the whole refinement converges to the truth, not to the prior
        let out = refiner.run(
            &view(&h, &b),
            prior,
            start,
            &mut GreySearch,
            u32::MAX,
            false,
        );
        assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
        assert!(
            so3::angle_between(&out.r, &r).to_degrees() < 0.05,
            "{out:?}"
        );
    }

    #[test]
    fn a_start_from_the_track_moves_rotation_from_its_first_iteration_and_converges() {
        // the last refined pose carried on, 1.5° and 3 mm off: no translation-only iterations
        // (a start from the network's estimate holds its rotation through two)
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, true, true);
        let mut c = cfg(true, true);
        (c.prior_sigma_rot_deg, c.prior_sigma_t_m) = ([5.0; 3], [0.05; 3]);
        let r1 = so3::exp(&(Vector3::new(1.0, -0.5, 0.3).normalize() * 1.5f64.to_radians())) * r;
        let t1 = t + Vector3::new(0.002, -0.001, 0.002);
        let mut refiner = Refiner::new(c, model, GRIDS);
        let held = refiner.refine_limited(&view(&h, &b), r1, t1, 1);
        assert_eq!(held.r, r1, "{held:?}");
        let moved = refiner.refine_from_track(&view(&h, &b), r1, t1, 1);
        assert!(so3::angle_between(&moved.r, &r) < so3::angle_between(&r1, &r));
        let out = refiner.refine_from_track(&view(&h, &b), r1, t1, 5);
        assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
        assert!(out.iterations <= 5, "{out:?}");
        assert!(
            so3::angle_between(&out.r, &r).to_degrees() < 0.05,
            "{out:?}"
        );
        assert!((out.t - t).norm() < 2e-4, "{out:?}");
        let from_estimate = refiner.refine(&view(&h, &b), r1, t1);
        assert!(
            out.iterations < from_estimate.iterations,
            "{out:?} {from_estimate:?}"
        );
    }

    #[test]
    fn with_depth_noise_the_error_stays_within_the_covariance() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, clean) = frame(&model, &r, &t, true, true);
        let mut c = cfg(true, true);
        // the prior says what the start's error is (the perturbation below), as the network's
        // measured error does in flight
        (c.prior_sigma_rot_deg, c.prior_sigma_t_m) = ([1.5; 3], [0.01; 3]);
        let mut refiner = Refiner::new(c, model, GRIDS);
        let mut seed = 0x1234_5678_9abc_def1u64;
        let mut gauss = || {
            // Box-Muller from a xorshift
            let mut u = || {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let mut nees = Vec::new();
        for _ in 0..12 {
            let mut b = clean.clone();
            for y in 0..DH {
                for x in 0..DW {
                    let o = h.depth.offset as usize + y * h.depth.stride as usize + x * 4;
                    let z = f32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as f64;
                    if z > 0.0 {
                        let noisy = (z + 0.005 * z * z * gauss()) as f32;
                        b[o..o + 4].copy_from_slice(&noisy.to_le_bytes());
                    }
                }
            }
            let (r0, t0) = perturbed(&r, &t, 1.5, 0.01);
            let out = refiner.refine(&view(&h, &b), r0, t0);
            assert_eq!(out.status, NAV_REFINE_OK, "{out:?}");
            let d = so3::log(&(r * out.r.inverse()));
            let e = Vector6::new(d.x, d.y, d.z, out.t.x - t.x, out.t.y - t.y, out.t.z - t.z);
            let cov = Matrix6::from_fn(|i, j| out.covariance[i][j]);
            nees.push((e.transpose() * cov.try_inverse().unwrap() * e)[(0, 0)]);
        }
        let mean = nees.iter().sum::<f64>() / nees.len() as f64;
        assert!(mean < 12.0, "mean NEES {mean} over {nees:?}");
    }

    /// `prior_rot_scale` widens the network's rotation prior in the fit: measurements that
    /// know the rotation only about as well as the prior claims to (exact depth, weighted as
    /// five times the sensor's noise) then hold the estimate less where the network is off, and
    /// the covariance of a frame it does not refine is still the network's measured one.
    #[test]
    fn the_rotation_prior_is_widened_in_the_fit_and_not_in_an_unrefined_covariance() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, false, true);
        // the network 4° off, its measured error 1.5° a axis
        let (r0, t0) = perturbed(&r, &t, 4.0, 0.0);
        let error_deg = |scale: f64| {
            let mut c = cfg(true, false);
            (c.prior_sigma_rot_deg, c.prior_sigma_t_m) = ([1.5; 3], [0.01; 3]);
            c.depth_sigma_per_m2 = 0.025;
            c.prior_rot_scale = scale;
            let mut refiner = Refiner::new(c, model.clone(), GRIDS);
            let out = refiner.refine(&view(&h, &b), r0, t0);
            assert_eq!(out.status, NAV_REFINE_OK, "× {scale}: {out:?}");
            // a blank frame is not refined: it carries the network's measured covariance
            let blank = vec![0u8; b.len()];
            let unrefined = refiner.refine(&view(&h, &blank), r0, t0);
            assert_ne!(unrefined.status, NAV_REFINE_OK);
            assert_eq!(unrefined.covariance, network_covariance(&c));
            assert!((unrefined.covariance[1][1].sqrt().to_degrees() - 1.5).abs() < 1e-12);
            so3::angle_between(&out.r, &r).to_degrees()
        };
        let (held, widened) = (error_deg(1.0), error_deg(4.0));
        assert!(
            held > 0.3 && widened < 0.3 * held,
            "{widened}° off with the prior × 4, {held}° with it as measured"
        );
    }

    #[test]
    fn one_direction_may_be_left_to_the_prior_not_two() {
        let refiner = Refiner::new(cfg(true, true), cuboid(0.07, 0.05, 0.04), GRIDS);
        let prior = Matrix6::from_diagonal(&refiner.prior_info);
        // measured 10× the prior's information along each of the whitened directions in `dirs`
        let measured = |dirs: &[Vector6<f64>]| {
            let s = refiner.prior_info.map(f64::sqrt);
            let mut h = prior;
            for d in dirs {
                let u = d.normalize().component_mul(&s);
                h += 10.0 * u * u.transpose();
            }
            h
        };
        let e = |i: usize| Vector6::from_fn(|k, _| f64::from(u8::from(k == i)));
        // every direction measured
        assert!(refiner.measures_enough_directions(&measured(&[
            e(0),
            e(1),
            e(2),
            e(3),
            e(4),
            e(5)
        ])));
        // a tilt about x against a shift along y, one combination (`b`) unmeasured (the end-on
        // view): the other five are
        let (a, b) = (e(0) + e(4), e(0) - e(4));
        assert!(refiner.measures_enough_directions(&measured(&[a, e(1), e(2), e(3), e(5)])));
        // with `b` measured as well, all six are
        assert!(refiner.measures_enough_directions(&measured(&[a, b, e(1), e(2), e(3), e(5)])));
        // two directions left to the prior (rotation about z and the shift along x): degenerate
        assert!(!refiner.measures_enough_directions(&measured(&[e(0), e(1), e(4), e(5)])));
        // barely less than the prior along one, and nothing along another: degenerate
        let mut h = measured(&[e(0), e(1), e(2), e(3)]);
        h[(4, 4)] += 0.5 * refiner.prior_info[4];
        assert!(!refiner.measures_enough_directions(&h));
        // non-finite information is never enough
        let mut h = measured(&[e(0), e(1), e(2), e(3), e(4), e(5)]);
        h[(2, 2)] = f64::NAN;
        assert!(!refiner.measures_enough_directions(&h));
    }

    #[test]
    fn measured_depth_the_pose_leaves_uncovered_is_counted_and_costs_a_start() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (h, b) = frame(&model, &r, &t, false, true);
        let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
        let kd = k().scaled_to(DW, DH);
        let mut uncovered = |r: &Rotation3<f64>, t: &Vector3<f64>| {
            refiner.place(r, t);
            refiner
                .depth_raster
                .render(kd, &refiner.faces_cam, Some(&refiner.drawn));
            terms::unexplained_depth(&view(&h, &b), &refiner.depth_raster, 2)
        };
        // at the truth the model covers every measured pixel (the same render made them)
        assert_eq!(uncovered(&r, &t), 0);
        // 1 cm sideways at 1.3 m is about 5 depth pixels: a strip of the box's side left bare
        let moved = uncovered(&r, &(t + Vector3::new(0.01, 0.0, 0.0)));
        assert!(moved > 100, "{moved} pixels uncovered");
        // and a start that leaves them costs more than one that fits as well and does not
        let mut a = Refined {
            status: NAV_REFINE_OK,
            r,
            t,
            covariance: [[0.0; 6]; 6],
            iterations: 5,
            starts: 1,
            depth: TermStats {
                samples: 1000,
                inliers: 1000,
                sum_sq: 900.0,
                unexplained: 0,
            },
            edges: TermStats {
                samples: 100,
                inliers: 100,
                sum_sq: 90.0,
                unexplained: 0,
            },
            last_step_chi2: 0.1,
            coarse: false,
        };
        let covered = fit_cost(&a, 4.0);
        a.depth.unexplained = 100;
        assert!(fit_cost(&a, 4.0) > covered + 1.0);
    }

    #[test]
    fn a_model_that_leaves_part_of_the_measured_target_bare_fails_the_fit_gate() {
        // the frame shows a box 5 cm longer and 3 cm wider than the model: the model's faces
        // fit the measured surface they land on, and the rest of the box is no face of it
        let (r, t) = truth();
        let (h, b) = frame(&cuboid(0.12, 0.08, 0.04), &r, &t, false, true);
        let c = cfg(true, false);
        let mut refiner = Refiner::new(c, cuboid(0.07, 0.05, 0.04), GRIDS);
        let out = refiner.refine(&view(&h, &b), r, t);
        let d = out.depth;
        assert_eq!(out.status, NAV_REFINE_RESIDUALS, "{out:?}");
        assert!(d.uncovered_more_than(c.max_unexplained_fraction), "{d:?}");
        // that limit, and nothing else, is what fails it
        let loose = RefineConfig {
            max_unexplained_fraction: 1.0,
            ..c
        };
        let mut unlimited = Refiner::new(loose, cuboid(0.07, 0.05, 0.04), GRIDS);
        assert_eq!(unlimited.refine(&view(&h, &b), r, t).status, NAV_REFINE_OK);
        // the same frame of the model's own box passes
        let (h, b) = frame(&cuboid(0.07, 0.05, 0.04), &r, &t, false, true);
        assert_eq!(refiner.refine(&view(&h, &b), r, t).status, NAV_REFINE_OK);
    }

    #[test]
    fn degenerate_input_fails_the_fit_gate_instead_of_returning_a_pose() {
        let model = cuboid(0.07, 0.05, 0.04);
        let (r, t) = truth();
        let (r0, t0) = perturbed(&r, &t, 1.0, 0.005);
        // no depth at all, and an image: too few depth pixels
        let (h, b) = frame(&model, &r, &t, true, false);
        let mut both = Refiner::new(cfg(true, true), model.clone(), GRIDS);
        assert_eq!(
            both.refine(&view(&h, &b), r0, t0).status,
            NAV_REFINE_FEW_DEPTH
        );
        // depth but a black image: too few edges
        let (h, b) = frame(&model, &r, &t, false, true);
        assert_eq!(
            both.refine(&view(&h, &b), r0, t0).status,
            NAV_REFINE_FEW_EDGES
        );
        // a flat plate seen in depth: three of the six directions are not measured
        let plate = cuboid(0.08, 0.06, 1e-4);
        let (h, b) = frame(&plate, &Rotation3::identity(), &t, false, true);
        let mut depth_only = Refiner::new(cfg(true, false), plate, GRIDS);
        let out = depth_only.refine(
            &view(&h, &b),
            Rotation3::identity(),
            t + Vector3::new(0.0, 0.0, 0.004),
        );
        assert_eq!(out.status, NAV_REFINE_DEGENERATE, "{out:?}");
        // unusable intrinsics
        let (h, b) = frame(&model, &r, &t, true, true);
        let mut v = view(&h, &b);
        v.k.fx = f64::NAN;
        assert_eq!(both.refine(&v, r0, t0).status, NAV_REFINE_DEGENERATE);
        // nothing here allocates per frame beyond what `new` sized: the same refiner ran five times
        assert!(both.refine(&view(&h, &b), r0, t0).status == NAV_REFINE_OK);
    }
}
