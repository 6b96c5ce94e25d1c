//! The acquisition's tilted and mirrored starts.

use super::*;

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
    assert_eq!(acq.outcome, RefineOutcome::Refined, "{acq:?}");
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
    assert_eq!(mirrored.outcome, RefineOutcome::Refined, "{mirrored:?}");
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
        outcome: RefineOutcome::NotConverged,
        ..one
    };
    assert_eq!(fit_cost(&failed, 4.0), f64::INFINITY);
    assert!(fit_cost(&one, 4.0).is_finite());
}
