//! The fit gate and the covariance: calibrated errors, the widened prior, the directions left to
//! the prior, uncovered depth and degenerate input.

use super::*;
use nalgebra::Matrix6;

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
        assert_eq!(out.outcome, RefineOutcome::Refined, "{out:?}");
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
        assert_eq!(out.outcome, RefineOutcome::Refined, "× {scale}: {out:?}");
        // a blank frame is not refined: it carries the network's measured covariance
        let blank = vec![0u8; b.len()];
        let unrefined = refiner.refine(&view(&h, &blank), r0, t0);
        assert_ne!(unrefined.outcome, RefineOutcome::Refined);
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
    assert!(crate::refine::gate::measures_enough_directions(
        &refiner.prior_info,
        &measured(&[e(0), e(1), e(2), e(3), e(4), e(5)])
    ));
    // a tilt about x against a shift along y, one combination (`b`) unmeasured (the end-on
    // view): the other five are
    let (a, b) = (e(0) + e(4), e(0) - e(4));
    assert!(crate::refine::gate::measures_enough_directions(
        &refiner.prior_info,
        &measured(&[a, e(1), e(2), e(3), e(5)])
    ));
    // with `b` measured as well, all six are
    assert!(crate::refine::gate::measures_enough_directions(
        &refiner.prior_info,
        &measured(&[a, b, e(1), e(2), e(3), e(5)])
    ));
    // two directions left to the prior (rotation about z and the shift along x): degenerate
    assert!(!crate::refine::gate::measures_enough_directions(
        &refiner.prior_info,
        &measured(&[e(0), e(1), e(4), e(5)])
    ));
    // barely less than the prior along one, and nothing along another: degenerate
    let mut h = measured(&[e(0), e(1), e(2), e(3)]);
    h[(4, 4)] += 0.5 * refiner.prior_info[4];
    assert!(!crate::refine::gate::measures_enough_directions(
        &refiner.prior_info,
        &h
    ));
    // non-finite information is never enough
    let mut h = measured(&[e(0), e(1), e(2), e(3), e(4), e(5)]);
    h[(2, 2)] = f64::NAN;
    assert!(!crate::refine::gate::measures_enough_directions(
        &refiner.prior_info,
        &h
    ));
}

#[test]
fn measured_depth_the_pose_leaves_uncovered_is_counted_and_costs_a_start() {
    let model = cuboid(0.07, 0.05, 0.04);
    let (r, t) = truth();
    let (h, b) = frame(&model, &r, &t, false, true);
    let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
    let kd = k().scaled_to(DW, DH);
    let mut uncovered = |r: &Rotation3<f64>, t: &Vector3<f64>| {
        refiner.placed.place(&refiner.model, r, t);
        refiner
            .depth_raster
            .render(kd, &refiner.placed.faces_cam, Some(&refiner.placed.drawn));
        depth::unexplained_depth(&view(&h, &b), &refiner.depth_raster, 2)
    };
    // at the truth the model covers every measured pixel (the same render made them)
    assert_eq!(uncovered(&r, &t), 0);
    // 1 cm sideways at 1.3 m is about 5 depth pixels: a strip of the box's side left bare
    let moved = uncovered(&r, &(t + Vector3::new(0.01, 0.0, 0.0)));
    assert!(moved > 100, "{moved} pixels uncovered");
    // and a start that leaves them costs more than one that fits as well and does not
    let mut a = Refined {
        outcome: RefineOutcome::Refined,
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
    assert_eq!(out.outcome, RefineOutcome::Residuals, "{out:?}");
    assert!(d.uncovered_more_than(c.max_unexplained_fraction), "{d:?}");
    // that limit, and nothing else, is what fails it
    let loose = RefineConfig {
        max_unexplained_fraction: 1.0,
        ..c
    };
    let mut unlimited = Refiner::new(loose, cuboid(0.07, 0.05, 0.04), GRIDS);
    assert_eq!(
        unlimited.refine(&view(&h, &b), r, t).outcome,
        RefineOutcome::Refined
    );
    // the same frame of the model's own box passes
    let (h, b) = frame(&cuboid(0.07, 0.05, 0.04), &r, &t, false, true);
    assert_eq!(
        refiner.refine(&view(&h, &b), r, t).outcome,
        RefineOutcome::Refined
    );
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
        both.refine(&view(&h, &b), r0, t0).outcome,
        RefineOutcome::FewDepth
    );
    // depth but a black image: too few edges
    let (h, b) = frame(&model, &r, &t, false, true);
    assert_eq!(
        both.refine(&view(&h, &b), r0, t0).outcome,
        RefineOutcome::FewEdges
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
    assert_eq!(out.outcome, RefineOutcome::Degenerate, "{out:?}");
    // unusable intrinsics
    let (h, b) = frame(&model, &r, &t, true, true);
    let mut v = view(&h, &b);
    v.k.fx = f64::NAN;
    assert_eq!(both.refine(&v, r0, t0).outcome, RefineOutcome::Degenerate);
    // nothing here allocates per frame beyond what `new` sized: the same refiner ran five times
    assert!(both.refine(&view(&h, &b), r0, t0).outcome == RefineOutcome::Refined);
}
