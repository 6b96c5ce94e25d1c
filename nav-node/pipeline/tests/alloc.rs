//! Allocations on the per-frame path, counted by a global allocator: after warm-up they are the
//! same for every frame, and they are tract's own (the node's code adds none). A long soak that
//! checks memory does not grow runs with `NAV_SOAK_FRAMES=N cargo test --release -p nav-pipeline
//! --test alloc -- --ignored`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::Vector3;
use nav_pipeline::inference::Stage;
use nav_pipeline::refine::FrameView;
use nav_pipeline::refine::{Grids, Refiner};
use nav_pipeline::{Pipeline, so3};
use nav_recording::camera::{CameraModel, DEFAULT_HFOV_DEG};
use nav_recording::source::SyntheticSource;

mod common;

/// Counts allocations, then hands them to the system allocator.
struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so the
// allocator contract holds as it holds for `System`; counting touches an atomic only.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's guarantees for `alloc` are passed on unchanged.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from `System` (every allocation here does), with layout `l`.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: `p` came from `System` with layout `l`; the caller's guarantees for `n` hold.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let before = ALLOCS.load(Ordering::Relaxed);
    let r = f();
    (ALLOCS.load(Ordering::Relaxed) - before, r)
}

/// Four synthetic frames of the configured geometry.
fn synthetic(cfg: &nav_pipeline::PipelineConfig) -> Vec<common::Frame> {
    let c = &cfg.camera;
    let cam = CameraModel::from_fov(
        c.rgb_width,
        c.rgb_height,
        c.depth_width,
        c.depth_height,
        DEFAULT_HFOV_DEG,
    )
    .unwrap();
    common::collect(&mut SyntheticSource::new(cam, 4))
}

#[test]
fn per_frame_allocations_are_constant_and_all_tracts() {
    // one test in this binary: the counter is process-wide
    let cfg = common::config();
    let manifest = common::manifest();
    let mut p = Pipeline::new(&cfg, &manifest).unwrap();
    let frames = synthetic(&cfg);
    let mut per_frame = Vec::new();
    for i in 0..40u64 {
        let (mut h, b) = frames[(i % 4) as usize].clone();
        h.seq = i;
        h.t_ns = i * 100_000_000;
        let (n, r) = allocs(|| p.process(&h, &b).unwrap());
        assert!(r.fault.is_none());
        if i >= 5 {
            per_frame.push((n, r.pose.recompute_count));
        }
    }
    let first = per_frame[0];
    assert!(
        per_frame.iter().all(|x| *x == first),
        "allocations per frame vary: {per_frame:?}"
    );

    // the same stages run on their own: what tract allocates for one frame
    let stage = |name: &'static str| Stage::load(name, &manifest, &manifest.files[name]).unwrap();
    let (mut rgb, mut depth, mut rec) = (stage("rgb"), stage("depth"), stage("recurrent"));
    let mut out = vec![0f32; 4096];
    let mut h_out = vec![0f32; manifest.state_len()];
    let mut c_out = vec![0f32; manifest.state_len()];
    let mut tract = |runs_rec: u32| {
        let (a, _) = allocs(|| rgb.run(&mut [&mut out[..]]).unwrap());
        let (b, _) = allocs(|| depth.run(&mut [&mut out[..]]).unwrap());
        let mut c = 0;
        for _ in 0..runs_rec {
            c += allocs(|| {
                rec.run(&mut [&mut out[..12], &mut h_out[..], &mut c_out[..]])
                    .unwrap()
            })
            .0;
        }
        a + b + c
    };
    for _ in 0..3 {
        tract(1);
    }
    let tract_only = tract(1 + first.1);
    assert_eq!(
        first.0, tract_only,
        "the node's code allocates on the per-frame path"
    );
    eprintln!(
        "allocations per frame: {} (all inside tract's runs)",
        first.0
    );

    // rendered frames, which the network's estimates pass and the refinement then works on:
    // the refine stage allocates nothing either (its buffers are sized at start-up)
    let run = sim_feeder::run::RenderRun::new(
        &sim_feeder::run::PoseSource::Scenario {
            kind: sim_feeder::scenario::ScenarioKind::Tumble,
            seed: 26,
            frames: Some(12),
            rate_hz: 10.0,
        },
        &sim_feeder::run::SceneOptions::default(),
    )
    .unwrap();
    let rendered = common::collect(&mut sim_feeder::run::RenderSource::new(&run));
    p.reset();
    let mut refined = 0;
    let mut last_refined = None;
    for (i, (h, b)) in rendered.iter().enumerate() {
        let (n, r) = allocs(|| p.process(h, b).unwrap());
        if r.pose.flags & nav_msgs::NAV_POSE_FLAG_REFINED != 0 {
            refined += 1;
            last_refined = Some((i, r.pose));
        }
        if i >= 2 {
            let tract_only = tract(1 + r.pose.recompute_count);
            assert_eq!(n, tract_only, "frame {i}: the refinement allocates");
        }
    }
    assert!(
        refined >= 6,
        "only {refined} of 12 frames refined: the test must exercise it"
    );

    // a start far off, which goes through the coarse stage (the outer contour from the depth
    // map) before the grey levels: that path allocates nothing either
    let (i, pose) = last_refined.unwrap();
    let (h, b) = &rendered[i];
    let (rot, t) = (so3::rotation_from_row_major(&pose.r), Vector3::from(pose.t));
    let model = common::target_model(&cfg, &manifest);
    let grids = Grids {
        rgb: (h.rgb.width as usize, h.rgb.height as usize),
        depth: (h.depth.width as usize, h.depth.height as usize),
    };
    let mut refiner = Refiner::new(cfg.refine, model, grids);
    let far = so3::exp(&(Vector3::new(0.6, -0.5, 0.62).normalize() * 10f64.to_radians())) * rot;
    let t_far = t + Vector3::new(0.03, -0.02, 0.05);
    refiner.refine(&FrameView::new(h, b), far, t_far);
    let (n, out) = allocs(|| refiner.refine(&FrameView::new(h, b), far, t_far));
    assert!(
        out.coarse,
        "the test must exercise the coarse stage: {out:?}"
    );
    assert_eq!(n, 0, "the coarse stage allocates");
}

fn rss_kib() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap();
    s.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap() * 4
}

#[test]
#[ignore = "soak: NAV_SOAK_FRAMES=100000 cargo test --release -p nav-pipeline --test alloc -- --ignored"]
fn memory_does_not_grow_over_a_long_run() {
    let n: u64 = std::env::var("NAV_SOAK_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let cfg = common::config();
    let manifest = common::manifest();
    let mut p = Pipeline::new(&cfg, &manifest).unwrap();
    let frames = synthetic(&cfg);
    let mut baseline = 0;
    for i in 0..n {
        let (mut h, b) = frames[(i % 4) as usize].clone();
        h.seq = i;
        h.t_ns = i * 100_000_000;
        p.process(&h, &b).unwrap();
        if i == n / 10 {
            baseline = rss_kib();
        }
    }
    let end = rss_kib();
    eprintln!("soak: {n} frames, RSS {baseline} KiB after 10 %, {end} KiB at the end");
    assert!(
        end <= baseline + 2048,
        "RSS grew from {baseline} KiB to {end} KiB"
    );
}
