//! The solver stage: a bounded robust Gauss-Newton iteration over the six pose parameters,
//! each iteration a linearisation of every term at the current iterate (the depth term, the
//! image term or the outer contour, and the network's estimate as a prior).
//!
//! Converged means a step small against the estimate's uncertainty, or two steps that cancel:
//! an association that changes sides with each iterate (a face's visibility, which of two image
//! edges a search finds) makes the iterates alternate between two poses, and their midpoint is
//! taken (without it such a fit ran to the iteration limit and failed as not converged).

use nalgebra::{Rotation3, Vector3, Vector6};

use super::Refiner;
use super::depth::{depth_pixel_px, depth_term};
use super::edges::{ContourSearch, EdgeFinder, EdgeSearch};
use super::image::{Visibility, image_term};
use super::normal::{Normal, Robust, TermStats};
use super::view::FrameView;
use crate::config::RefineConfig;
use crate::so3;

/// Most image edge samples per iteration.
const MAX_EDGE_SAMPLES: usize = 4096;
/// Largest rotation step per iteration, rad (3°), and translation step, m.
const MAX_STEP_RAD: f64 = 0.052;
const MAX_STEP_M: f64 = 0.03;
/// Iterations with the depth term alone (translation only) before the image term joins.
pub(super) const DEPTH_FIRST_ITERATIONS: u32 = 2;
/// Converged when a step is small against the estimate's own uncertainty: δᵀHδ below this
/// (a step of less than one standard deviation in the information metric). Steps along a weakly
/// observed direction then stop early, as they should: they are within the covariance
/// published. 2, 3 and 4 were measured and not kept (the measurement notes in
/// the git history of deploy/README.md, "The stage's cost per tracked frame").
const CONVERGED_CHI2: f64 = 1.0;
/// How one refinement's iterations are spent: the depth's first (translation only), then the
/// coarse stage's on the outer contour where its first image iteration found the start far off.
#[derive(Debug, Clone, Copy)]
pub(super) struct Schedule {
    /// Depth-first iterations: [`DEPTH_FIRST_ITERATIONS`], none from the track.
    pub(super) depth_first: u32,
    /// It goes through the coarse stage (set at its first image iteration).
    pub(super) coarse: bool,
}

impl Schedule {
    /// A refinement from the network's estimate, or (`from_track`) from the last refined pose
    /// carried to the frame, whose translation is already the depth's fit.
    pub(super) fn new(from_track: bool) -> Self {
        Self {
            depth_first: if from_track {
                0
            } else {
                DEPTH_FIRST_ITERATIONS
            },
            coarse: false,
        }
    }

    /// Image iterations of the coarse stage.
    fn coarse_iterations(&self, cfg: &RefineConfig) -> u32 {
        if self.coarse {
            cfg.contour_iterations
        } else {
            0
        }
    }

    /// Whether iteration `it` is one of the depth's first, translation only (both terms on).
    fn depth_first(&self, cfg: &RefineConfig, it: u32) -> bool {
        cfg.depth_term && cfg.image_term && it < self.depth_first
    }
}

/// Where the iterations ended, and what the last linearisation measured there.
#[derive(Debug, Clone, Copy)]
pub(super) struct Fit {
    /// The last iterate (the midpoint of a settled limit cycle).
    pub(super) r: Rotation3<f64>,
    /// Its translation.
    pub(super) t: Vector3<f64>,
    /// The last step was small against the uncertainty, every term in.
    pub(super) converged: bool,
    /// Iterations run.
    pub(super) iterations: u32,
    /// The last step's δᵀHδ (infinite before one).
    pub(super) last_step_chi2: f64,
    /// The last linearisation's normal equations.
    pub(super) normal: Normal,
    /// The depth term's figures there.
    pub(super) depth: TermStats,
    /// The image term's figures there.
    pub(super) edges: TermStats,
    /// It went through the coarse stage.
    pub(super) coarse: bool,
}

/// The iterations stopped on singular normal equations or a step that is not finite.
#[derive(Debug, Clone, Copy)]
pub(super) struct Singular {
    /// Iterations run, the failed one included.
    pub(super) iterations: u32,
    /// The last finished step's δᵀHδ (infinite before one).
    pub(super) last_step_chi2: f64,
}

impl Refiner {
    /// The iterations from `start` with the network's estimate (r0, t0) as prior, at most
    /// `limit` of them besides `max_iterations` and the coarse stage's.
    pub(super) fn iterate(
        &mut self,
        frame: &FrameView<'_>,
        (r0, t0): (Rotation3<f64>, Vector3<f64>),
        start: (Rotation3<f64>, Vector3<f64>),
        mut schedule: Schedule,
        finder: &mut dyn EdgeFinder,
        limit: u32,
    ) -> Result<Fit, Singular> {
        let (mut r, mut t) = start;
        let mut converged = false;
        let mut last = (Normal::zero(), TermStats::default(), TermStats::default());
        let mut iterations = 0;
        let mut last_step_chi2 = f64::INFINITY;
        let mut it = 0;
        let mut previous: Option<Vector6<f64>> = None;
        // the coarse stage's iterations come on top of the limit
        while it < (self.cfg.max_iterations + schedule.coarse_iterations(&self.cfg)).min(limit) {
            last = self.linearise(frame, &r, &t, (&r0, &t0), it, &mut schedule, finder);
            iterations = it + 1;
            let singular = Singular {
                iterations,
                last_step_chi2,
            };
            let h = last.0.h();
            let Some(chol) = h.cholesky() else {
                return Err(singular);
            };
            let step = -chol.solve(&last.0.g);
            if !step.iter().all(|v| v.is_finite()) {
                return Err(singular);
            }
            let (mut w, mut v) = (
                step.fixed_rows::<3>(0).into_owned(),
                step.fixed_rows::<3>(3).into_owned(),
            );
            // the depth's first iterations hold the rotation where the start put it: their
            // rotation rows carry the prior alone, whose step would take a start other than the
            // network's estimate (a tilted hypothesis, the last refined pose) straight back to it
            if schedule.depth_first(&self.cfg, it) {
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
                || it >= schedule.depth_first + schedule.coarse_iterations(&self.cfg);
            let chi2 = (step.transpose() * h * step)[(0, 0)];
            last_step_chi2 = chi2;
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
        let (normal, depth, edges) = last;
        Ok(Fit {
            r,
            t,
            converged,
            iterations,
            last_step_chi2,
            normal,
            depth,
            edges,
            coarse: schedule.coarse,
        })
    }

    /// One linearisation at (r, t): the normal equations of every term and its statistics.
    #[allow(clippy::too_many_arguments)]
    fn linearise(
        &mut self,
        frame: &FrameView<'_>,
        r: &Rotation3<f64>,
        t: &Vector3<f64>,
        prior: (&Rotation3<f64>, &Vector3<f64>),
        iteration: u32,
        schedule: &mut Schedule,
        finder: &mut dyn EdgeFinder,
    ) -> (Normal, TermStats, TermStats) {
        let cfg = self.cfg;
        let translation_only = schedule.depth_first(&cfg, iteration);
        self.placed.place(&self.model, r, t);
        let robust = self.robust();
        let mut normal = Normal::zero();
        let mut depth = TermStats::default();
        let mut edges = TermStats::default();
        // first the depth alone fixes the translation, rotation held where it is: a depth map
        // says little about rotation, and far from it its associations pull rotation astray;
        // then both terms from a good translation, the edge search range shrinking
        let image_iteration = iteration
            .checked_sub(schedule.depth_first * u32::from(cfg.depth_term))
            .filter(|_| cfg.image_term);
        let kd = frame
            .k
            .scaled_to(frame.depth.width as usize, frame.depth.height as usize);
        // the image term's visibility in the depth map's z-buffer where it can be
        // ([`Grids::visibility_scale`]), in the image's own otherwise
        let in_depth = self.visibility_scale.is_some();
        if image_iteration.is_some() && !in_depth {
            self.rgb_raster.render(
                frame.k,
                &self.placed.faces_cam,
                Some(&self.placed.drawn[..]),
            );
        }
        if cfg.depth_term || (image_iteration.is_some() && in_depth) {
            self.depth_raster
                .render(kd, &self.placed.faces_cam, Some(&self.placed.drawn[..]));
        }
        if cfg.depth_term {
            depth = depth_term(
                frame,
                &self.depth_raster,
                &self.placed.faces_cam,
                &self.placed.normals_cam,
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
                let rms_px = stats.rms() * depth_pixel_px(frame);
                schedule.coarse = 2 * stats.inliers < stats.samples || rms_px > cfg.contour_gate_px;
                if schedule.coarse {
                    normal.merge(&probe);
                    edges = stats;
                }
            }
            let coarse_iterations = schedule.coarse_iterations(&cfg);
            if image_iteration >= coarse_iterations {
                let grey_iteration = image_iteration - coarse_iterations;
                let range = (cfg.edge_search_px * 0.5f64.powi(grey_iteration as i32))
                    .max(cfg.edge_search_px / 3.0)
                    .min(32.0);
                edges = image_term(
                    frame,
                    &self.visibility(),
                    &self.model.edges,
                    &self.placed.ends_cam,
                    &self.placed.front,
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
            &self.placed.ends_cam,
            &self.placed.front,
            t,
            &self.edge_search(0.0, Some(contour)),
            &self.robust(),
            finder,
            &mut probe,
        );
        (probe, stats)
    }
}
