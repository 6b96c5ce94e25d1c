//! Variation profiles through the renderer: nominal is today's renderer byte for byte, the same
//! seed gives the same bytes, every profile changes the frames the way it says, and the
//! recording says which profile and which values made it.

use std::path::Path;

use sha2::{Digest, Sha256};
use sim_feeder::recording::Recording;
use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::ScenarioKind;
use sim_feeder::variation::{BUILTIN, Profile};

fn run(kind: ScenarioKind, seed: u64, frames: usize, variation: Option<&str>) -> RenderRun {
    let source = PoseSource::Scenario {
        kind,
        seed,
        frames: Some(frames),
        rate_hz: 10.0,
    };
    let opts = SceneOptions {
        variation: variation.map(|v| Profile::load(v).unwrap()),
        ..SceneOptions::default()
    };
    RenderRun::new(&source, &opts).unwrap()
}

/// Every frame's RGB and depth bytes.
fn frames(path: &Path) -> Vec<(Vec<u8>, Vec<u8>)> {
    let rec = Recording::open(path).unwrap();
    rec.frames()
        .unwrap()
        .map(|f| {
            let f = f.unwrap();
            let depth = f.depth().iter().flat_map(|d| d.to_le_bytes()).collect();
            (f.rgb.to_vec(), depth)
        })
        .collect()
}

fn render(r: &RenderRun, path: &Path) -> Vec<(Vec<u8>, Vec<u8>)> {
    r.render_to_recording(path, true, 2, true).unwrap();
    frames(path)
}

#[test]
fn nominal_is_todays_renderer_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let plain = run(ScenarioKind::ApproachEarth, 11, 3, None);
    let nominal = run(ScenarioKind::ApproachEarth, 11, 3, Some("nominal"));
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let fa = render(&plain, &a);
    render(&nominal, &b);
    assert!(
        std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
        "--variation nominal must give the bytes of a render without it"
    );
    // the frames of the renderer before the profiles existed (sha256 of every frame's RGB then
    // depth bytes, approach-earth seed 11, 3 frames, taken with commit aae28f7)
    let mut h = Sha256::new();
    for (rgb, depth) in &fa {
        h.update(rgb);
        h.update(depth);
    }
    let digest: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(digest, NOMINAL_FRAMES_SHA256);
    let info = Recording::open(&a).unwrap().info().clone();
    assert_eq!(info.extra["variation"], "nominal");
}

const NOMINAL_FRAMES_SHA256: &str =
    "56a9a7aaf6698a93d57b0b6a66fd1fe2ba3b225bd31f87dfdfb4676c806a4502";

#[test]
fn every_profile_changes_the_frames_as_it_says_and_the_same_seed_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let base = render(
        &run(ScenarioKind::Tumble, 21, 2, None),
        &dir.path().join("n.mcap"),
    );
    for name in BUILTIN.map(|b| b.0).into_iter().filter(|n| *n != "nominal") {
        let r = run(ScenarioKind::Tumble, 21, 2, Some(name));
        let path = dir.path().join(format!("{name}.mcap"));
        let f = render(&r, &path);
        let rgb_changed = f.iter().zip(&base).any(|(a, b)| a.0 != b.0);
        let depth_changed = f.iter().zip(&base).any(|(a, b)| a.1 != b.1);
        assert!(depth_changed, "{name}: the depth is unchanged");
        // the plenoptic profile is about the depth camera alone
        assert_eq!(
            rgb_changed,
            name != "plenoptic",
            "{name}: rgb changed {rgb_changed}"
        );
        let again = render(&r, &dir.path().join(format!("{name}-again.mcap")));
        assert!(f == again, "{name}: the same seed must give the same bytes");
        let info = Recording::open(&path).unwrap().info().clone();
        assert_eq!(info.extra["variation"], name);
        assert_eq!(info.extra["variation_source"], "built-in");
        let drawn: Vec<_> = info
            .extra
            .keys()
            .filter(|k| k.starts_with("variation."))
            .collect();
        assert!(!drawn.is_empty(), "{name}: no sampled value recorded");
        // another seed draws other values
        let other = run(ScenarioKind::Tumble, 22, 1, Some(name));
        let key = drawn[0].as_str();
        assert_ne!(other.info.extra[key], info.extra[key], "{name}: {key}");
    }
}

#[test]
fn plenoptic_depth_has_flying_pixels_behind_the_edges_and_quantised_values() {
    let dir = tempfile::tempdir().unwrap();
    let n = render(
        &run(ScenarioKind::Approach, 5, 1, None),
        &dir.path().join("n.mcap"),
    );
    let p = render(
        &run(ScenarioKind::Approach, 5, 1, Some("plenoptic")),
        &dir.path().join("p.mcap"),
    );
    let depth = |b: &[u8]| -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let (dn, dp) = (depth(&n[0].1), depth(&p[0].1));
    // pixels where nominal sees empty space and the light-field camera returns a mixed value
    let halo = dn
        .iter()
        .zip(&dp)
        .filter(|(a, b)| **a == 0.0 && **b > 0.0)
        .count();
    assert!(halo > 20, "only {halo} flying pixels against space");
    let mut distinct: Vec<u32> = dp
        .iter()
        .filter(|d| **d > 0.0)
        .map(|d| d.to_bits())
        .collect();
    distinct.sort_unstable();
    distinct.dedup();
    let valid = dp.iter().filter(|d| **d > 0.0).count();
    assert!(
        distinct.len() * 4 < valid,
        "{} distinct values of {valid}: depth is not quantised to planes",
        distinct.len()
    );
}

#[test]
fn model_error_adds_a_part_the_node_does_not_know() {
    // with the appendage forced, the target covers more of the image than its mesh does
    let dir = tempfile::tempdir().unwrap();
    let prof = dir.path().join("boom.toml");
    std::fs::write(
        &prof,
        "[target]\nappendage = 1.0\nappendage_length = 1.2\nappendage_width = 0.5\n",
    )
    .unwrap();
    let mut covered = Vec::new();
    for v in [None, Some(prof.to_str().unwrap())] {
        let r = run(ScenarioKind::FlyAround, 3, 1, v);
        let f = render(&r, &dir.path().join("m.mcap"));
        // the recording says what the draws did to the target
        let info = Recording::open(&dir.path().join("m.mcap"))
            .unwrap()
            .info()
            .clone();
        assert_eq!(
            info.extra.contains_key("variation.drawn.appendage"),
            v.is_some(),
            "{:?}",
            info.extra
        );
        covered.push(
            f[0].1
                .chunks_exact(4)
                .filter(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) > 0.0)
                .count(),
        );
    }
    assert!(
        covered[1] as f64 > covered[0] as f64 * 1.1,
        "depth pixels {covered:?}"
    );
}
