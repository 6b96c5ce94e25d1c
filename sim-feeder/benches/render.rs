//! Render + encode throughput at the default camera on one core.
//!
//! `cargo bench -p sim-feeder --bench render`: per-frame time of rendering (RGB + depth) alone
//! and of rendering plus writing the frame into an MCAP recording, for a black and an Earth
//! background. The issue asks for at least 100 frames/s (10 ms per frame) for the latter.

use criterion::{Criterion, criterion_group, criterion_main};
use sim_feeder::recording::RecordingWriter;
use sim_feeder::render::Renderer;
use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

fn run(kind: ScenarioKind) -> RenderRun {
    let source = PoseSource::Scenario {
        kind,
        seed: 1,
        frames: Some(200),
        rate_hz: 10.0,
    };
    RenderRun::new(&source, &SceneOptions::default()).unwrap()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    for kind in [ScenarioKind::Approach, ScenarioKind::ApproachEarth] {
        let r = run(kind);
        let cam = r.scene.camera;
        let mut renderer = Renderer::new(cam);
        let mut rgb = vec![0u8; cam.rgb.pixels() * 3];
        let mut depth = vec![0f32; cam.depth.pixels()];
        let mut i = 0usize;
        c.bench_function(&format!("render/{}", kind.name()), |b| {
            b.iter(|| {
                let s = &r.trajectory.samples[i % r.trajectory.len()];
                renderer.render(&r.scene, &s.pose, s.t_s, i as u64, &mut rgb, &mut depth);
                i += 1;
            })
        });
        let path = dir.path().join(format!("{}.mcap", kind.name()));
        let mut writer = RecordingWriter::create(&path, cam, r.info.clone(), true).unwrap();
        let mut t_ns = 0u64;
        c.bench_function(&format!("render+encode/{}", kind.name()), |b| {
            b.iter(|| {
                let s = &r.trajectory.samples[i % r.trajectory.len()];
                renderer.render(&r.scene, &s.pose, s.t_s, i as u64, &mut rgb, &mut depth);
                t_ns += 100_000_000;
                writer
                    .write_frame(t_ns, &rgb, &depth, Some(&s.pose))
                    .unwrap();
                i += 1;
            })
        });
        writer.finish().unwrap();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
