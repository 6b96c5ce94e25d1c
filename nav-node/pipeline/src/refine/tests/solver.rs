//! The solver: limit cycles, the coarse stage, the depth-first iterations and starts from the
//! track.

use super::*;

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
        s: &EdgeSearch,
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
    assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
    assert!(out.iterations < 13, "{out:?}");
    // the midpoint is the truth, but for the prior's pull and the two poses' asymmetry
    let (eq, et) = (
        so3::angle_between(&out.r, &r).to_degrees(),
        (out.t - t).norm(),
    );
    assert!(eq < 0.1 && et < 0.002, "rotation {eq}°, translation {et} m");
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
    assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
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
    assert_eq!(limited.outcome, RefineOutcome::NotConverged, "{limited:?}");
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
        crate::refine::solver::DEPTH_FIRST_ITERATIONS,
        false,
    );
    assert_eq!(
        held.iterations,
        crate::refine::solver::DEPTH_FIRST_ITERATIONS,
        "{held:?}"
    );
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
    assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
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
    assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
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
