//! The preprocessing stage alone, on one core: `cargo bench -p nav-pipeline --bench preprocess`.
//!
//! The flight model's normalisation (its manifest) on 8 frames of an approach render (seed 1),
//! made in-process by sim-feeder (a dev-dependency: the pipeline never renders), with the shipped
//! config's content checks: `preprocess/rgb` (the 405×281 RGB plane into the 1×3×140×202 tensor)
//! and `preprocess/depth` (the 203×141 depth plane into 1×1×70×101). Each measured iteration is
//! the next frame's, cycling. The node's whole stage is `nav-node bench`'s `preprocess` line.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use nav_pipeline::preprocess::{ContentLimits, RgbCoeffs, preprocess_depth, preprocess_rgb};
use sim_feeder::run::{PoseSource, RenderRun, RenderSource, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

fn bench(c: &mut Criterion) {
    let cfg = common::config();
    let manifest = common::manifest();
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind: ScenarioKind::Approach,
            seed: 1,
            frames: Some(8),
            rate_hz: 10.0,
        },
        &SceneOptions::default(),
    )
    .unwrap();
    let frames = common::collect(&mut RenderSource::new(&run));
    let h = &frames[0].0;
    let depth_pixels = h.depth.width as f64 * h.depth.height as f64;
    let limits = ContentLimits {
        min_valid_depth: (cfg.validation.min_valid_depth_fraction * depth_pixels).ceil() as u32,
        blank_spread_dn: cfg.validation.blank_image_max_spread_dn,
        max_depth_m: cfg.validation.max_depth_m,
    };
    let coeffs = RgbCoeffs::new(&manifest.normalisation.rgb);
    let n = &manifest.normalisation;
    let (rd, dd) = (n.rgb.downsample.max(1), n.depth.downsample.max(1));
    let mut rgb = vec![0f32; 3 * (h.rgb.width as usize / rd) * (h.rgb.height as usize / rd)];
    let mut depth = vec![0f32; (h.depth.width as usize / dd) * (h.depth.height as usize / dd)];
    let mut g = c.benchmark_group("preprocess");
    let mut i = 0;
    g.bench_function("rgb", |b| {
        b.iter(|| {
            let (h, p) = &frames[i % frames.len()];
            i += 1;
            preprocess_rgb(p, &h.rgb, &coeffs, &limits, &mut rgb).unwrap();
        })
    });
    g.bench_function("depth", |b| {
        b.iter(|| {
            let (h, p) = &frames[i % frames.len()];
            i += 1;
            preprocess_depth(p, &h.depth, &n.depth, &limits, &mut depth).unwrap();
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
