//! What a refinement made of one estimate: the typed outcome and the figures behind it. The
//! outcome becomes the wire's `NAV_REFINE_*` code only where the pose message is filled
//! ([`RefineOutcome::wire`]).

use nalgebra::{Rotation3, Vector3};
use nav_msgs::*;

use super::normal::TermStats;

/// A refinement's verdict: refined, or why not (DESIGN §5's `refine_status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefineOutcome {
    /// It passed the fit gate: the refined pose and its covariance are published.
    Refined,
    /// Fewer depth inliers than `min_depth_inliers`.
    FewDepth,
    /// Fewer image-edge inliers than `min_edge_inliers`.
    FewEdges,
    /// A term's RMS residual above `max_rms_sigmas`, or more measured depth left uncovered than
    /// `max_unexplained_fraction`.
    Residuals,
    /// A correction of the network's estimate larger than `max_correction_deg` /
    /// `max_correction_m`.
    Correction,
    /// The iterations ran out before a step small against the uncertainty.
    NotConverged,
    /// The measurements do not determine the pose (singular normal equations, a non-finite
    /// step or intrinsics, too many directions left to the prior).
    Degenerate,
}

impl RefineOutcome {
    /// The `NAV_REFINE_*` code of the wire contract.
    pub const fn wire(self) -> u32 {
        match self {
            RefineOutcome::Refined => NAV_REFINE_OK,
            RefineOutcome::FewDepth => NAV_REFINE_FEW_DEPTH,
            RefineOutcome::FewEdges => NAV_REFINE_FEW_EDGES,
            RefineOutcome::Residuals => NAV_REFINE_RESIDUALS,
            RefineOutcome::Correction => NAV_REFINE_CORRECTION,
            RefineOutcome::NotConverged => NAV_REFINE_NOT_CONVERGED,
            RefineOutcome::Degenerate => NAV_REFINE_DEGENERATE,
        }
    }

    /// Whether the refined pose is to be published.
    pub const fn is_refined(self) -> bool {
        matches!(self, RefineOutcome::Refined)
    }
}

/// What the refinement made of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// Refined, or why not.
    pub outcome: RefineOutcome,
    /// The last iterate's rotation (to be used only when [`RefineOutcome::Refined`]).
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

impl Refined {
    /// Whether the refined pose is to be published.
    pub fn is_refined(&self) -> bool {
        self.outcome.is_refined()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_outcome_has_its_own_wire_code_and_only_refined_is_ok() {
        use RefineOutcome::*;
        let all = [
            Refined,
            FewDepth,
            FewEdges,
            Residuals,
            Correction,
            NotConverged,
            Degenerate,
        ];
        let codes = all.map(RefineOutcome::wire);
        assert_eq!(codes, [1, 2, 3, 4, 5, 6, 7]);
        assert!(
            codes
                .iter()
                .all(|c| (*c as usize) < NAV_REFINE_REASON_SLOTS)
        );
        assert!(!codes.contains(&NAV_REFINE_NOT_TRIED));
        for o in all {
            assert_eq!(o.is_refined(), o.wire() == NAV_REFINE_OK, "{o:?}");
        }
    }
}
