//! The acquisition's starts: a refinement with no refined pose to track from
//! ([`Refiner::acquire`]) is tried again from its own result tilted about the camera's x and y
//! axes (`tilt_hypotheses_deg`, both ways), and the start that fits best is kept.
//!
//! A tilt out of the image plane is what the silhouette of a small target shows least and a
//! noisy depth map of a few hundred pixels does not fix alone: from 10° off, the fits that ended
//! in a wrong minimum had kept a tilt of 4–10° about x or y, with fewer edge points found and a
//! larger depth residual than right fits ([`fit_cost`] compares them).

use nalgebra::{Rotation3, Vector3};

use super::Refiner;
use super::edges::GreySearch;
use super::gate::fit_cost;
use super::outcome::Refined;
use super::view::FrameView;
use crate::so3;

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

impl Refiner {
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
}
