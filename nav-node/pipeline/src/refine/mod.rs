//! Refinement: each accepted network estimate registered against the known target model in the
//! frame's depth map and image (DESIGN §6), and its covariance.
//!
//! One robust Gauss-Newton problem over the six pose parameters: the depth term (mostly
//! translation), the image-edge term (mostly rotation) and the network's estimate as a prior
//! with its measured error. Bounded iterations; every buffer is sized at start-up from the model
//! and the frame geometry, so a frame allocates nothing here; plain sequential f64 arithmetic,
//! so the result is the same bit for bit on any thread count.
//!
//! A refinement is a pipeline of stages, one file each, in the order a frame goes through them
//! ([`Refiner::run`]):
//!
//! | stage | file | in → out |
//! |---|---|---|
//! | the frame as read | [`view`] | header, payload → [`FrameView`] |
//! | placement | [`placement`] | pose → the model's faces, normals, edges in the camera frame |
//! | z-buffer | [`raster`] | placed faces → nearest face and depth per pixel |
//! | depth selection | [`depth`] | z-buffer, depth map → first translation step ([`depth::centroid_shift`]) |
//! | depth term | [`depth`] | z-buffer, depth map → normal equations, [`TermStats`] |
//! | edge search | [`edges`] | a model-edge sample → the image edge's offset ([`EdgeFinder`]) |
//! | image term | [`image`] | placed edges, visibility → normal equations, [`TermStats`] |
//! | solver | [`solver`] | start, prior → the fit (iterate, normal equations, figures) |
//! | fit gate | [`gate`] | fit → [`RefineOutcome`] |
//! | covariance | [`covariance`] | normal equations → the published covariance |
//! | acquisition | [`acquire`] | the first fit → the best of its tilted and mirrored starts |
//!
//! [`normal`] holds the least-squares bookkeeping the terms share, [`model`] and [`ply`] the
//! target model and its file.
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
//! When the fit gate refuses a fit, the network's pose is published with the network's
//! covariance and the reason ([`RefineOutcome`], `NAV_REFINE_*` on the wire).

pub mod acquire;
pub mod covariance;
pub mod depth;
pub mod edges;
pub mod gate;
pub mod image;
pub mod model;
pub mod normal;
pub mod outcome;
pub(crate) mod placement;
pub mod ply;
pub mod raster;
pub mod solver;
pub mod view;

#[cfg(test)]
mod tests;

use nalgebra::{Rotation3, Vector3, Vector6};

use crate::config::RefineConfig;
use model::TargetModel;
use nav_geometry::grid_scale;
use normal::FaceSums;
use placement::Placement;
use raster::{Pinhole, Raster};

pub use covariance::network_covariance;
pub use edges::{EdgeFinder, EdgeSearch, GreySearch};
pub use gate::fit_cost;
pub use normal::TermStats;
pub use outcome::{RefineOutcome, Refined};
pub use view::FrameView;

/// How far beyond the model's render, px of the depth map, [`depth::unexplained_depth`] looks
/// for measured surface it leaves uncovered (2, 4 and 8 gave the same poses, seeds 201–206).
const UNEXPLAINED_MARGIN_PX: usize = 2;

/// The refinement, built once at start-up.
#[derive(Debug)]
pub struct Refiner {
    cfg: RefineConfig,
    model: TargetModel,
    /// The model at the last placement.
    placed: Placement,
    /// The depth term's sums per face (zero between its calls).
    face_sums: Vec<FaceSums>,
    depth_raster: Raster,
    /// The image's z-buffer, where the image term's visibility needs one of its own
    /// ([`Grids::visibility_scale`]; empty otherwise).
    rgb_raster: Raster,
    /// Pixels of the z-buffer the image term reads visibility in per image pixel, x and y.
    visibility_scale: Option<(f64, f64)>,
    prior_info: Vector6<f64>,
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
    /// refinement (the bench's approach, docs/src/results/latency.md).
    pub fn visibility_scale(&self) -> Option<(f64, f64)> {
        let half = |rgb: usize, depth: usize| 2 * depth >= rgb;
        (half(self.rgb.0, self.depth.0) && half(self.rgb.1, self.depth.1)).then(|| {
            (
                grid_scale(self.depth.0, self.rgb.0),
                grid_scale(self.depth.1, self.rgb.1),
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
        let visibility_scale = grids.visibility_scale();
        Self {
            placed: Placement::new(&model),
            face_sums: vec![FaceSums::default(); model.faces.len()],
            depth_raster: Raster::new(k(grids.depth)),
            rgb_raster: Raster::new(k(match visibility_scale {
                Some(_) => (0, 0),
                None => grids.rgb,
            })),
            visibility_scale,
            prior_info: covariance::prior_information(&cfg),
            cfg,
            model,
        }
    }

    /// The settings it was built with.
    pub fn config(&self) -> RefineConfig {
        self.cfg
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
        1 + solver::DEPTH_FIRST_ITERATIONS * u32::from(self.cfg.depth_term && self.cfg.image_term)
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

    /// The refinement proper, for every entry point, stage by stage (never inlined:
    /// `deploy/instructions.sh` counts the stage's instructions inside it): the prior (r0, t0),
    /// the network's estimate, and the start.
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
            outcome: RefineOutcome::Degenerate,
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
        // depth selection: from the track, the translation is already the depth's fit: no
        // centroid shift, no translation-only iterations
        let (r, mut t) = start;
        if self.cfg.depth_term && !from_track {
            t += self.centroid_shift(frame, &r, &t);
        }
        // solver
        let schedule = solver::Schedule::new(from_track);
        let mut fit = match self.iterate(frame, (r0, t0), (r, t), schedule, finder, limit) {
            Ok(fit) => fit,
            Err(singular) => {
                out.iterations = singular.iterations;
                out.last_step_chi2 = singular.last_step_chi2;
                return out;
            }
        };
        if self.cfg.depth_term && fit.iterations > 0 {
            // the last linearisation's render: the pose its depth figures are of (with no
            // iteration run, the z-buffer is another refinement's)
            fit.depth.unexplained =
                depth::unexplained_depth(frame, &self.depth_raster, UNEXPLAINED_MARGIN_PX);
        }
        out.iterations = fit.iterations;
        out.last_step_chi2 = fit.last_step_chi2;
        out.coarse = fit.coarse;
        (out.r, out.t) = (fit.r, fit.t);
        (out.depth, out.edges) = (fit.depth, fit.edges);
        // fit gate
        let h = fit.normal.h();
        if !gate::measures_enough_directions(&self.prior_info, &h) {
            return out;
        }
        out.outcome = gate::fit_gate(&self.cfg, &fit, (&r0, &t0));
        // covariance
        if out.outcome.is_refined() {
            match covariance::refined_covariance(&self.cfg, &h) {
                Some(cov) => out.covariance = cov,
                None => out.outcome = RefineOutcome::Degenerate,
            }
        }
        out
    }

    /// Places the model at (r, t) and renders it on the depth map's grid, for the depth
    /// selection stage ([`depth::centroid_shift`]).
    fn centroid_shift(
        &mut self,
        frame: &FrameView<'_>,
        r: &Rotation3<f64>,
        t: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.placed.place(&self.model, r, t);
        let kd = frame
            .k
            .scaled_to(frame.depth.width as usize, frame.depth.height as usize);
        self.depth_raster
            .render(kd, &self.placed.faces_cam, Some(&self.placed.drawn[..]));
        depth::centroid_shift(frame, &self.depth_raster, &kd)
    }
}
