//! The measurement terms alone: the depth term, the image term from exact and sampled edges,
//! and where visibility is read.

use super::*;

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
    assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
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
        s: &EdgeSearch,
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
        assert_eq!(
            out.outcome,
            RefineOutcome::Refined,
            "{crease_sigma_px} px: {out:?}"
        );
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
        assert_eq!(out.outcome, RefineOutcome::Refined, "{grids:?}: {out:?}");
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
    assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
    let eq = so3::angle_between(&out.r, &r).to_degrees();
    // not 1e-6: the image's edges are located to a few hundredths of a pixel (they are
    // sampled, as a camera's are), which at ~100 px from the centre is a few hundredths of
    // a degree
    assert!(eq < 0.08, "rotation error {eq}° from 1°");
    assert!((out.t - t).norm() < 0.002, "{}", (out.t - t).norm());
    assert!(out.edges.inliers > 100, "{}", out.edges.inliers);
}
