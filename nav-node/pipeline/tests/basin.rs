//! The refinement's convergence basin on rendered frames of the flight target: starts 10° and
//! 10 cm from the truth, as in `refine_eval floor` (docs/src/results/accuracy.md, "Basin"), on a few frames of the
//! test seed. An acquisition (the tilt hypotheses) must converge more often than a single start,
//! and on at least 90 % of the frames.

mod common;

use nalgebra::Vector3;
use nav_pipeline::refine::FrameView;
use nav_pipeline::refine::{Grids, Refiner};
use nav_pipeline::so3;
use sim_feeder::run::{PoseSource, RenderRun, RenderSource, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

/// A fixed sequence of directions on the sphere (the same starts on every run).
struct Directions(u64);

impl Directions {
    fn next(&mut self) -> Vector3<f64> {
        loop {
            let mut u = [0.0; 3];
            for x in &mut u {
                self.0 = self
                    .0
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                *x = (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            }
            let v = Vector3::from(u);
            if v.norm() > 0.1 && v.norm() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

#[test]
fn acquisition_widens_the_basin_from_ten_degrees_and_ten_centimetres() {
    let cfg = common::config();
    let manifest = common::manifest();
    let model = common::target_model(&cfg, &manifest);
    let (deg, m) = (10.0, 0.10);
    let mut rc = cfg.refine;
    // the start's error is the prior's here, as in the basin's measurement
    rc.prior_sigma_rot_deg = [deg / 3f64.sqrt(); 3];
    rc.prior_sigma_t_m = [m / 3f64.sqrt(); 3];
    assert!(
        rc.tilt_hypotheses_deg > 0.0,
        "the shipped configuration acquires with hypotheses"
    );
    let mut refiner: Option<Refiner> = None;
    let (mut single, mut acquired, mut n) = (0, 0, 0);
    let mut dirs = Directions(0x2545_F491_4F6C_DD1D);
    for kind in [ScenarioKind::Tumble, ScenarioKind::FlyAround] {
        let run = RenderRun::new(
            &PoseSource::Scenario {
                kind,
                seed: 24,
                frames: Some(20),
                rate_hz: 10.0,
            },
            &SceneOptions::default(),
        )
        .unwrap();
        let frames = common::collect(&mut RenderSource::new(&run));
        for ((h, b), s) in frames.iter().zip(&run.trajectory.samples) {
            let refiner = refiner.get_or_insert_with(|| {
                let grids = Grids {
                    rgb: (h.rgb.width as usize, h.rgb.height as usize),
                    depth: (h.depth.width as usize, h.depth.height as usize),
                };
                Refiner::new(rc, model.clone(), grids)
            });
            let truth = &s.pose;
            let r0 = so3::exp(&(dirs.next() * deg.to_radians())) * truth.rotation;
            let t0 = truth.translation + dirs.next() * m;
            let view = FrameView::new(h, b);
            let close = |o: &nav_pipeline::refine::Refined| {
                o.is_refined()
                    && so3::angle_between(&o.r, &truth.rotation).to_degrees() < 3.0
                    && (o.t - truth.translation).norm() < 0.02
            };
            let one = refiner.refine(&view, r0, t0);
            let acq = refiner.acquire(&view, r0, t0);
            assert!(
                acq.iterations <= refiner.acquisition_iterations(),
                "{acq:?}"
            );
            single += usize::from(close(&one));
            acquired += usize::from(close(&acq));
            n += 1;
        }
    }
    eprintln!(
        "converged from 10° / 10 cm: single start {single} of {n}, acquisition {acquired} of {n}"
    );
    assert!(
        acquired > single,
        "acquisition {acquired} vs single start {single} of {n}"
    );
    assert!(
        acquired * 100 >= 90 * n,
        "acquisition converged on {acquired} of {n}"
    );
}
