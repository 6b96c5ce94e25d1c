//! Reading a recording as replay does, and what its chunk CRC check costs.
//!
//! `cargo bench -p sim-feeder --bench read`: per-frame time of the zero-copy frame iterator
//! (which checks every chunk's CRC before it returns a message of it), and of CRC-32 alone over
//! one frame's bytes (RGB + depth at the default camera).

use criterion::{Criterion, criterion_group, criterion_main};
use sim_feeder::recording::Recording;
use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

const FRAMES: usize = 60;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let source = PoseSource::Scenario {
        kind: ScenarioKind::Approach,
        seed: 1,
        frames: Some(FRAMES),
        rate_hz: 10.0,
    };
    let run = RenderRun::new(&source, &SceneOptions::default()).unwrap();
    let path = run
        .render_to_recording(&dir.path().join("read.mcap"), true, 2, false)
        .unwrap()
        .path;
    let rec = Recording::open(&path).unwrap();
    let frame_bytes = {
        let f = rec.frames().unwrap().next().unwrap().unwrap();
        [f.rgb, f.depth_le].concat()
    };
    let mut g = c.benchmark_group("read");
    g.bench_function(format!("frames_{FRAMES}_with_chunk_crc"), |b| {
        b.iter(|| {
            let mut n = 0usize;
            for f in rec.frames().unwrap() {
                n += f.unwrap().rgb.len();
            }
            n
        })
    });
    g.bench_function("crc32_one_frame", |b| {
        b.iter(|| crc32fast::hash(std::hint::black_box(&frame_bytes)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
