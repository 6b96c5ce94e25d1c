//! Seed inputs for each target: small, valid inputs of the kind the node and the tools take,
//! so the fuzzer starts inside the accepted formats. Regenerated, never committed
//! (`scripts/fuzz.sh` writes them to `fuzz/seeds/`; `cargo test` runs every target over them).

use std::path::Path;

use nav_recording::camera::CameraModel;
use nav_recording::pose::Pose;
use nav_recording::source::{RecordingSource, next_owned_frame};
use nav_recording::{Recording, RecordingInfo, RecordingWriter};
use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

use crate::{SEPARATOR, repo_root, scratch, targets::header_to_bytes};

/// Named seeds of `target`.
pub fn seeds(target: &str) -> Vec<(String, Vec<u8>)> {
    match target {
        "frame" => frames(),
        "mcap" => vec![("tiny-3-frames.mcap".into(), tiny_recording(3))],
        "trajectory" => vec![
            ("approach.csv".into(), approach_csv()),
            (
                "two-rows.csv".into(),
                b"t_s,x,y,z,qw,qx,qy,qz\n0,0,0,2,1,0,0,0\n0.1,0.01,0,2,1,0,0,0\n".to_vec(),
            ),
        ],
        "import" => import_inputs(),
        "config" => files(&[
            "deploy/config/nav-node.toml",
            "deploy/config/nav-node-hil.toml",
            "deploy/config/nav-node-flight.toml",
            "models/flight/manifest.toml",
        ]),
        "campaign" => {
            let mut s = files(&["deploy/campaigns/envelope.toml"]);
            s.push((
                "criteria.toml".into(),
                b"max_e_t = 0.01\nmax_e_q_deg = 2.0\nmin_valid_fraction = 0.9\nmin_valid_poses = 1\n"
                    .to_vec(),
            ));
            s
        }
        other => panic!("no target `{other}`"),
    }
}

fn files(paths: &[&str]) -> Vec<(String, Vec<u8>)> {
    let root = repo_root();
    paths
        .iter()
        .map(|p| {
            let name = p.replace('/', "_");
            (name, std::fs::read(root.join(p)).expect("a committed file"))
        })
        .collect()
}

fn render(kind: ScenarioKind, frames: usize, path: &Path) -> RenderRun {
    let source = PoseSource::Scenario {
        kind,
        seed: 1,
        frames: Some(frames),
        rate_hz: 10.0,
    };
    let run = RenderRun::new(&source, &SceneOptions::default()).expect("a scenario");
    run.render_to_recording(path, true, 1, true)
        .expect("a rendered recording");
    run
}

/// Two rendered frames as the node receives them (header bytes, then the payload).
fn frames() -> Vec<(String, Vec<u8>)> {
    let path = scratch().join("seed-frames.mcap");
    render(ScenarioKind::Approach, 2, &path);
    let rec = Recording::open(&path).expect("the seed recording");
    let mut source = RecordingSource::new(&rec).expect("frames");
    let mut out = Vec::new();
    let mut k = 0;
    while let Some(f) = next_owned_frame(&mut source) {
        let (header, payload) = f.expect("a frame");
        let mut bytes = header_to_bytes(&header);
        bytes.extend(&payload);
        out.push((format!("approach-{k}.frame"), bytes));
        k += 1;
    }
    out
}

/// A recording at a tiny camera (16×12 RGB, 8×6 depth), so the fuzzer mutates structure,
/// not pixels.
pub fn tiny_recording(frames: u64) -> Vec<u8> {
    let cam = CameraModel::from_fov(16, 12, 8, 6, 40.0).expect("a camera");
    let path = scratch().join("seed-tiny.mcap");
    let info = RecordingInfo {
        source: "scenario".into(),
        scenario: "tiny".into(),
        ..RecordingInfo::default()
    };
    let mut w = RecordingWriter::create(&path, cam, info, true).expect("a writer");
    for i in 0..frames {
        let rgb: Vec<u8> = (0..16 * 12 * 3).map(|v| (v as u64 * 7 + i) as u8).collect();
        let depth: Vec<f32> = (0..8 * 6).map(|v| 2.0 + v as f32 * 1e-3).collect();
        let pose = Pose::from_wxyz([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 2.0]);
        w.write_frame(i * 100_000_000, &rgb, &depth, Some(&pose))
            .expect("a frame");
    }
    std::fs::read(w.finish().expect("a recording")).expect("the recording's bytes")
}

fn approach_csv() -> Vec<u8> {
    let path = scratch().join("seed-approach.mcap");
    let run = render(ScenarioKind::Approach, 5, &path);
    let mut s = String::from("t_s,x,y,z,qw,qx,qy,qz\n");
    for p in &run.trajectory.samples {
        let t = p.pose.translation;
        let [qw, qx, qy, qz] = p.pose.wxyz();
        s += &format!("{},{},{},{},{qw},{qx},{qy},{qz}\n", p.t_s, t.x, t.y, t.z);
    }
    s.into_bytes()
}

/// `poses.csv`, an 8×6 RGB PNG, a 4×3 depth map (`.npy`, or a 16-bit PNG), `camera.toml`.
fn import_inputs() -> Vec<(String, Vec<u8>)> {
    let poses = b"t_s,x,y,z,qw,qx,qy,qz,rgb,depth\n0,0,0,2,1,0,0,0,RGB,DEPTH\n0.1,0,0,2.01,1,0,0,0,RGB,DEPTH\n";
    let mut rgb = Vec::new();
    let pixels: Vec<u8> = (0..8 * 6 * 3).map(|v| (v * 5) as u8).collect();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut rgb),
        &pixels,
        8,
        6,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .expect("a PNG");
    let mut depth_png = Vec::new();
    let mm: Vec<u8> = (0..4 * 3u16)
        .flat_map(|v| (2000 + v).to_be_bytes())
        .collect();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut depth_png),
        &mm,
        4,
        3,
        image::ExtendedColorType::L16,
        image::ImageFormat::Png,
    )
    .expect("a 16-bit PNG");
    let npy_path = scratch().join("seed-depth.npy");
    let arr = ndarray::Array2::<f32>::from_elem((3, 4), 2.0);
    ndarray_npy::write_npy(&npy_path, &arr).expect("a .npy");
    let npy = std::fs::read(&npy_path).expect("the .npy's bytes");
    let join = |parts: &[&[u8]]| parts.join(SEPARATOR);
    vec![
        (
            "npy-fov.import".into(),
            join(&[poses, &rgb, &npy, b"hfov_deg = 40.0\n"]),
        ),
        (
            "png-intrinsics.import".into(),
            join(&[
                poses,
                &rgb,
                &depth_png,
                b"fx = 11.0\nfy = 11.0\ncx = 4.0\ncy = 3.0\n",
            ]),
        ),
        ("no-camera.import".into(), join(&[poses, &rgb, &npy, b""])),
    ]
}
