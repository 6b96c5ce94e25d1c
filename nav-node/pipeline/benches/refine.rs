//! The refine stage alone (no network), on one core: `cargo bench -p nav-pipeline --bench refine`.
//!
//! The flight model's target and the shipped `[refine]` (`deploy/config/nav-node.toml`), on
//! 40-frame renders (seed 1) of the approach and approach-earth scenarios, made in-process by
//! sim-feeder (a dev-dependency: the pipeline never renders). Each start is the frame's truth
//! off by the network's measured RMS error on each camera axis (`prior_sigma_rot_deg`,
//! `prior_sigma_t_m`), each with a sign drawn per frame from a fixed sequence:
//! - `refine/track/SCENARIO`: one refinement from there (`Refiner::refine`), a tracked frame's
//!   first start;
//! - `refine/acquire/SCENARIO`: an acquisition from there (`Refiner::acquire`: the tilted starts,
//!   and the mirror start where the first ends far from the estimate).
//!
//! Each measured iteration is the next frame's, cycling, so the figures are per frame over the
//! set. The whole node's stage, network included, is `nav-node bench`; speed is never asserted
//! in a timed test.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Rotation3, Vector3};
use nav_pipeline::config::RefineConfig;
use nav_pipeline::refine::FrameView;
use nav_pipeline::refine::{Grids, Refiner};
use nav_pipeline::so3;
use sim_feeder::run::{PoseSource, RenderRun, RenderSource, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

/// Frames and their starts.
type Case = (common::Frame, Rotation3<f64>, Vector3<f64>);

fn cases(kind: ScenarioKind, seed: u64, rc: &RefineConfig) -> Vec<Case> {
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind,
            seed,
            frames: Some(40),
            rate_hz: 10.0,
        },
        &SceneOptions::default(),
    )
    .unwrap();
    let frames = common::collect(&mut RenderSource::new(&run));
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    // σ on each axis, each with its own sign
    let mut signed = move |sigma: [f64; 3]| {
        Vector3::from(sigma.map(|s| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            if state >> 63 == 1 { s } else { -s }
        }))
    };
    frames
        .into_iter()
        .zip(&run.trajectory.samples)
        .map(|(f, s)| {
            let w = signed(rc.prior_sigma_rot_deg.map(f64::to_radians));
            let r0 = so3::exp(&w) * s.pose.rotation;
            let t0 = s.pose.translation + signed(rc.prior_sigma_t_m);
            (f, r0, t0)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cfg = common::config();
    let manifest = common::manifest();
    let model = common::target_model(&cfg, &manifest);
    for (kind, seed) in [
        (ScenarioKind::Approach, 1),
        (ScenarioKind::ApproachEarth, 1),
    ] {
        let set = cases(kind, seed, &cfg.refine);
        let h = &set[0].0.0;
        let grids = Grids {
            rgb: (h.rgb.width as usize, h.rgb.height as usize),
            depth: (h.depth.width as usize, h.depth.height as usize),
        };
        let mut refiner = Refiner::new(cfg.refine, model.clone(), grids);
        let mut i = 0usize;
        c.bench_function(&format!("refine/track/{}", kind.name()), |b| {
            b.iter(|| {
                let ((h, p), r0, t0) = &set[i % set.len()];
                i += 1;
                refiner.refine(&FrameView::new(h, p), *r0, *t0)
            })
        });
        c.bench_function(&format!("refine/acquire/{}", kind.name()), |b| {
            b.iter(|| {
                let ((h, p), r0, t0) = &set[i % set.len()];
                i += 1;
                refiner.acquire(&FrameView::new(h, p), *r0, *t0)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
