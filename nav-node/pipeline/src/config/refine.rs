//! `[refine]`: the refinement's settings, with their limits and the shipped defaults.

use serde::Deserialize;

use super::{ValueError, positive};

/// `[refine]`: registration of each accepted estimate against the target model (DESIGN §6).
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineConfig {
    /// Refine accepted estimates (needs the manifest's `[target]` model).
    pub enabled: bool,
    /// Use the depth map (point-to-plane against the model surface): fixes translation.
    pub depth_term: bool,
    /// Use the image's edges (model silhouette and creases): fixes rotation.
    pub image_term: bool,
    /// While tracking, retry a refinement that fails the fit gate from the last refined pose
    /// carried to the frame (the tracker's constant-velocity prediction; after frames that were
    /// not refined, the last refined pose at its own velocity, while at most
    /// [`crate::pipeline::ANCHOR_MAX_AGE_S`] old).
    pub second_start: bool,
    /// With `second_start`: a refinement that passes but ends further than this from that
    /// prediction, deg, is tried from the prediction as well, and the better fit kept (0:
    /// after a failure only). A network estimate several degrees off can lead the fit into
    /// another minimum that fits about as well, where the last refined pose, carried on, leads
    /// to the right one.
    pub second_start_deg: f64,
    /// Gauss-Newton iterations at most.
    pub max_iterations: u32,
    /// Depth noise along the ray: σ = depth_sigma_per_m2 · z², m (the sensor's model).
    pub depth_sigma_per_m2: f64,
    /// Noise of an image edge's position along its normal, px.
    pub edge_sigma_px: f64,
    /// The same at a crease (an edge between two faces in view, not on the silhouette), px:
    /// there a face's texture or a part's shading can give a grey step a little off the edge,
    /// which the silhouette, against the background, has not.
    pub crease_sigma_px: f64,
    /// Distance searched for an image edge either side of a model edge, px (first iteration;
    /// it halves each iteration down to a third of itself).
    pub edge_search_px: f64,
    /// Spacing of the points sampled along each model edge, px.
    pub edge_step_px: f64,
    /// Image iterations, first of all, in which the target's outer contour is located in the
    /// depth map's valid pixels rather than in the image's grey levels (0: none; needs the
    /// depth term): the background gives no depth, so that contour has no clutter, and it is
    /// searched further, which widens the basin; the grey-level search then refines it.
    pub contour_iterations: u32,
    /// Distance searched for the outer contour in the depth map either side of the model's, in
    /// RGB px.
    pub contour_search_px: f64,
    /// A refinement goes through the coarse stage when, after the depth's first iterations,
    /// the outer contour is off by more than this (RMS, RGB px) or fewer than half its points
    /// are found near it; otherwise the grey levels start at once.
    pub contour_gate_px: f64,
    /// At acquisition (no refined pose to track from), the refinement is tried again from its
    /// result tilted by this angle about camera x and y, both ways (four more starts), and the
    /// start that fits best is kept, deg (0: none). Out-of-plane tilt is what a small target's
    /// silhouette and a noisy depth map show least.
    pub tilt_hypotheses_deg: f64,
    /// Smallest grey-level step across an image edge, DN.
    pub edge_min_contrast_dn: f64,
    /// Faces meeting at more than this angle make an edge seen in the image, deg.
    pub crease_angle_deg: f64,
    /// Residuals beyond this many σ are down-weighted (Huber).
    pub huber_sigmas: f64,
    /// Residuals beyond this many σ are outliers: no weight, not counted as inliers.
    pub outlier_sigmas: f64,
    /// The network's rotation error per camera axis (1σ, its measured residuals), deg: the
    /// prior's weight and the covariance of an unrefined pose.
    pub prior_sigma_rot_deg: [f64; 3],
    /// The network's translation error per camera axis (1σ), m.
    pub prior_sigma_t_m: [f64; 3],
    /// The fit's prior on rotation is this many times wider than `prior_sigma_rot_deg` (the
    /// published covariance of an unrefined pose stays the measured one). The network's error
    /// is no white noise of its RMS: it runs in stretches of frames, several degrees off about
    /// the same axis, and a prior of its RMS held the fit there along the direction the image
    /// and depth show least (a face seen square on, tilted out of the image plane).
    pub prior_rot_scale: f64,
    /// Fit gate: depth pixels matched at least.
    pub min_depth_inliers: u32,
    /// Fit gate: image edge points matched at least.
    pub min_edge_inliers: u32,
    /// Fit gate: RMS of the inliers' normalised residuals at most, per term.
    pub max_rms_sigmas: f64,
    /// Fit gate: measured depth around the model's render that the refined pose leaves
    /// uncovered, as a fraction of the depth pixels it covers and those, at most (a pose that
    /// keeps its own pixels on the surface but leaves part of the target bare: one shifted or
    /// tilted into another minimum). It counts on a background that gives no depth; where
    /// something else near the target does (a fixture in a lab), 1 turns the limit off.
    pub max_unexplained_fraction: f64,
    /// Fit gate: rotation correction of the network's estimate at most, deg.
    pub max_correction_deg: f64,
    /// Fit gate: translation correction at most, m.
    pub max_correction_m: f64,
    /// Factor on the refinement's covariance (calibrated so that its NEES is near 6).
    pub covariance_scale: f64,
    /// Least rotation uncertainty a refined pose claims, per axis (1σ), deg: what the model and
    /// the sensor model leave unmodelled, which more pixels do not average away (close in, the
    /// information matrix alone would claim hundredths of a degree).
    pub covariance_floor_rot_deg: f64,
    /// Least translation uncertainty a refined pose claims, per axis (1σ), m.
    pub covariance_floor_t_m: f64,
}

impl RefineConfig {
    pub(super) fn validate(&self) -> Result<(), ValueError> {
        if !(1..=100).contains(&self.max_iterations) {
            return Err(ValueError {
                key: "refine.max_iterations",
                value: self.max_iterations.to_string(),
                rule: "must be 1..=100",
            });
        }
        if self.contour_iterations > 20 {
            return Err(ValueError {
                key: "refine.contour_iterations",
                value: self.contour_iterations.to_string(),
                rule: "must be 0..=20",
            });
        }
        if !(self.tilt_hypotheses_deg.is_finite()
            && (0.0..=30.0).contains(&self.tilt_hypotheses_deg))
        {
            return Err(ValueError {
                key: "refine.tilt_hypotheses_deg",
                value: self.tilt_hypotheses_deg.to_string(),
                rule: "must be 0..=30 (0: none)",
            });
        }
        if !(self.max_unexplained_fraction > 0.0 && self.max_unexplained_fraction <= 1.0) {
            return Err(ValueError {
                key: "refine.max_unexplained_fraction",
                value: self.max_unexplained_fraction.to_string(),
                rule: "must be in (0, 1] (1: no limit)",
            });
        }
        if self.enabled && !self.depth_term && !self.image_term {
            return Err(ValueError {
                key: "refine.enabled",
                value: "true".into(),
                rule: "needs `depth_term` or `image_term` (or both) on",
            });
        }
        for (key, v) in [
            ("refine.depth_sigma_per_m2", self.depth_sigma_per_m2),
            ("refine.edge_sigma_px", self.edge_sigma_px),
            ("refine.crease_sigma_px", self.crease_sigma_px),
            ("refine.edge_search_px", self.edge_search_px),
            ("refine.edge_step_px", self.edge_step_px),
            ("refine.contour_search_px", self.contour_search_px),
            ("refine.contour_gate_px", self.contour_gate_px),
            ("refine.edge_min_contrast_dn", self.edge_min_contrast_dn),
            ("refine.crease_angle_deg", self.crease_angle_deg),
            ("refine.huber_sigmas", self.huber_sigmas),
            ("refine.outlier_sigmas", self.outlier_sigmas),
            ("refine.max_rms_sigmas", self.max_rms_sigmas),
            ("refine.max_correction_deg", self.max_correction_deg),
            ("refine.max_correction_m", self.max_correction_m),
            ("refine.covariance_scale", self.covariance_scale),
            ("refine.prior_rot_scale", self.prior_rot_scale),
        ] {
            positive(key, v)?;
        }
        for (key, v) in [
            (
                "refine.covariance_floor_rot_deg",
                self.covariance_floor_rot_deg,
            ),
            ("refine.covariance_floor_t_m", self.covariance_floor_t_m),
            ("refine.second_start_deg", self.second_start_deg),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ValueError {
                    key,
                    value: v.to_string(),
                    rule: "must be a number ≥ 0",
                });
            }
        }
        for (key, v) in [
            ("refine.prior_sigma_rot_deg", self.prior_sigma_rot_deg),
            ("refine.prior_sigma_t_m", self.prior_sigma_t_m),
        ] {
            if !v.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(ValueError {
                    key,
                    value: format!("{v:?}"),
                    rule: "must be three positive numbers",
                });
            }
        }
        Ok(())
    }
}

impl Default for RefineConfig {
    /// Refinement off; the numbers are those of the shipped configurations.
    fn default() -> Self {
        Self {
            enabled: false,
            depth_term: true,
            image_term: true,
            second_start: true,
            second_start_deg: 2.0,
            max_iterations: 13,
            depth_sigma_per_m2: 0.005,
            edge_sigma_px: 1.0,
            crease_sigma_px: 2.0,
            edge_search_px: 3.0,
            edge_step_px: 3.0,
            contour_iterations: 3,
            contour_search_px: 16.0,
            contour_gate_px: 3.0,
            tilt_hypotheses_deg: 11.0,
            edge_min_contrast_dn: 6.0,
            crease_angle_deg: 25.0,
            huber_sigmas: 1.5,
            outlier_sigmas: 4.0,
            prior_sigma_rot_deg: [1.9, 1.8, 1.4],
            prior_sigma_t_m: [0.0015, 0.001, 0.024],
            prior_rot_scale: 4.0,
            min_depth_inliers: 150,
            min_edge_inliers: 40,
            max_rms_sigmas: 2.5,
            max_unexplained_fraction: 0.07,
            max_correction_deg: 12.0,
            max_correction_m: 0.12,
            covariance_scale: 0.6,
            covariance_floor_rot_deg: 0.2,
            covariance_floor_t_m: 0.00025,
        }
    }
}
