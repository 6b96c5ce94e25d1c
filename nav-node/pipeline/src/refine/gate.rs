//! The fit gate: whether a finished fit is published (DESIGN §6), and how well it fits, to
//! choose between starts.
//!
//! Published when the measurements determine the pose (every direction but
//! [`PRIOR_ONLY_DIRECTIONS`] measured at least as well as the prior knows it), each term has
//! enough inliers with residuals that fit their noise, little measured depth is left uncovered
//! by the model (a pose in another minimum keeps its own pixels on the surface and leaves part
//! of the target bare), the correction is of plausible size and the iterations converged.

use nalgebra::{Matrix6, Rotation3, Vector3, Vector6};

use super::normal::TermStats;
use super::outcome::{RefineOutcome, Refined};
use super::solver::Fit;
use crate::config::RefineConfig;
use crate::so3;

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
/// The depth term's weight against the image term's in [`fit_cost`]. Each term's cost is a
/// mean, and the depth has 5–8 times as many samples as the edges (at 1–2.5 m), so at 2 a depth
/// pixel's misfit counted for less than an edge sample's, and a start into another minimum that
/// found a few more edges won against one that fitted the depth far better. Development seeds
/// through the pipeline (`refine_eval pipeline`, five scenarios, with
/// [`super::depth::unexplained_depth`]): 2 / 4 / 8 / 16 gave 0.531° / 0.530° / 0.530° / 0.530° on
/// 201–203 and 0.520° / 0.520° / 0.518° / 0.520° on 204–206; basin from 10° / 10 cm at 8: 99.1 %
/// and 98.7 % (99.0 % and 98.7 % at 2). Until 2026-12-23 it was 2 (seed 201, 10° starts: 1, 2
/// and 4 converged within 1 % of each other).
const DEPTH_COST_WEIGHT: f64 = 8.0;
/// How well a finished refinement fits its frame, to choose between starts (lower is better;
/// infinite unless it passed the fit gate): per term, the mean over its samples of the squared
/// normalised residual truncated at the outlier threshold, so that an edge point or a depth
/// pixel a wrong pose does not find costs as much as an outlier, and so does a measured depth
/// pixel the pose leaves uncovered ([`TermStats::unexplained`]: counted among the depth's
/// samples); the depth's mean weighted by [`DEPTH_COST_WEIGHT`]. A mean, not a sum, because
/// starts see different parts of the model.
pub fn fit_cost(out: &Refined, outlier_sigmas: f64) -> f64 {
    if !out.is_refined() {
        return f64::INFINITY;
    }
    let truncated = |s: &TermStats| {
        let missed = f64::from(s.samples.saturating_sub(s.inliers) + s.unexplained);
        (s.sum_sq + missed * outlier_sigmas * outlier_sigmas)
            / f64::from((s.samples + s.unexplained).max(1))
    };
    truncated(&out.edges) + DEPTH_COST_WEIGHT * truncated(&out.depth)
}

/// Whether the measurements alone (the information `h` less the prior's) know every
/// direction of the pose but at most [`PRIOR_ONLY_DIRECTIONS`] at least as well as the prior
/// does: otherwise the refinement only repeats the network along several directions (a plane
/// seen in depth, a blank image), and is called degenerate rather than passed off as a
/// measurement. Along the one direction it may leave, the covariance from `h` is about the
/// prior's.
pub(super) fn measures_enough_directions(prior_info: &Vector6<f64>, h: &Matrix6<f64>) -> bool {
    // whiten by the prior: P^-1/2 (H − P⁻¹) P^-1/2, whose eigenvalues compare the two
    let s = prior_info.map(|i| 1.0 / i.sqrt());
    let m = Matrix6::from_fn(|i, j| {
        let prior = if i == j { prior_info[i] } else { 0.0 };
        (h[(i, j)] - prior) * s[i] * s[j]
    });
    let eig = m.symmetric_eigenvalues();
    eig.iter().all(|e| e.is_finite())
        && eig.iter().filter(|e| **e < MIN_MEASURED_OVER_PRIOR).count() <= PRIOR_ONLY_DIRECTIONS
}

/// The fit gate: the verdict on a finished fit, whose network estimate was `start`.
pub(super) fn fit_gate(
    c: &RefineConfig,
    fit: &Fit,
    start: (&Rotation3<f64>, &Vector3<f64>),
) -> RefineOutcome {
    let (depth, edges, converged) = (&fit.depth, &fit.edges, fit.converged);
    let refined = (&fit.r, &fit.t);
    if c.depth_term && depth.inliers < c.min_depth_inliers {
        return RefineOutcome::FewDepth;
    }
    if c.image_term && edges.inliers < c.min_edge_inliers {
        return RefineOutcome::FewEdges;
    }
    if (c.depth_term && depth.rms() > c.max_rms_sigmas)
        || (c.image_term && edges.rms() > c.max_rms_sigmas)
    {
        return RefineOutcome::Residuals;
    }
    // measured surface the pose leaves uncovered: the depth's residuals where the model
    // is not (see [`super::depth::unexplained_depth`])
    if c.depth_term && depth.uncovered_more_than(c.max_unexplained_fraction) {
        return RefineOutcome::Residuals;
    }
    let angle = so3::angle_between(refined.0, start.0).to_degrees();
    if angle > c.max_correction_deg || (refined.1 - start.1).norm() > c.max_correction_m {
        return RefineOutcome::Correction;
    }
    if !converged {
        return RefineOutcome::NotConverged;
    }
    RefineOutcome::Refined
}
