//! `sim-feeder hil` writes `run.mcap`: the recording's frames and truth and the node's outputs on
//! one timeline, in the topics and schemas of `sim_feeder::foxglove_out`, read back here with
//! the official `mcap` reader.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use foxglove::Decode;
use foxglove::messages::{FrameTransform, PoseInFrame, RawImage, SceneUpdate};
use nav_e2e::workspace_bin;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

const FRAMES: usize = 8;

#[test]
fn a_hil_run_writes_run_mcap_with_frames_truth_poses_status_health_and_transforms() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(["--quiet", "hil", "--out"])
        .arg(&out)
        .args(["--scenario", "approach", "--seed", "41", "--frames"])
        .arg(FRAMES.to_string())
        .args(["--min-valid-poses", "0"])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "hil failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.join("recording.mcap").is_file());
    assert!(!out.join("run.mcap.partial").exists(), "renamed into place");
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();

    // channels: topic → (schema name, schema encoding, message encoding)
    let expected: BTreeMap<&str, (&str, &str, &str)> = [
        ("/camera/rgb", ("foxglove.RawImage", "protobuf", "protobuf")),
        (
            "/camera/depth",
            ("foxglove.RawImage", "protobuf", "protobuf"),
        ),
        (
            "/camera/rgb/calibration",
            ("foxglove.CameraCalibration", "protobuf", "protobuf"),
        ),
        (
            "/camera/depth/calibration",
            ("foxglove.CameraCalibration", "protobuf", "protobuf"),
        ),
        (
            "/truth/pose",
            ("foxglove.PoseInFrame", "protobuf", "protobuf"),
        ),
        (
            "/nav/pose",
            ("foxglove.PoseInFrame", "protobuf", "protobuf"),
        ),
        ("/nav/status", ("nav.PoseStatus", "jsonschema", "json")),
        ("/nav/health", ("nav.NodeHealth", "jsonschema", "json")),
        ("/tf", ("foxglove.FrameTransform", "protobuf", "protobuf")),
        (
            "/scene/target",
            ("foxglove.SceneUpdate", "protobuf", "protobuf"),
        ),
    ]
    .into_iter()
    .collect();
    let mut by_topic: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let ch = &m.channel;
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        let want = expected
            .get(ch.topic.as_str())
            .unwrap_or_else(|| panic!("unexpected topic {}", ch.topic));
        assert_eq!(
            (
                schema.name.as_str(),
                schema.encoding.as_str(),
                ch.message_encoding.as_str()
            ),
            *want,
            "{}",
            ch.topic
        );
        if schema.encoding == "jsonschema" {
            let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(s["type"], "object", "{}", ch.topic);
        }
        by_topic
            .entry(ch.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    for topic in expected.keys() {
        assert!(by_topic.contains_key(*topic), "no message on {topic}");
    }

    // one image pair per frame, at the frames' exposure times
    let rgb = &by_topic["/camera/rgb"];
    assert_eq!(rgb.len(), FRAMES);
    assert_eq!(by_topic["/camera/depth"].len(), FRAMES);
    assert_eq!(by_topic["/truth/pose"].len(), FRAMES);
    let frame_times: Vec<u64> = rgb.iter().map(|(t, _)| *t).collect();
    let im = RawImage::decode(&rgb[0].1[..]).unwrap();
    assert_eq!(
        (im.encoding.as_str(), im.frame_id.as_str()),
        ("rgb8", "camera")
    );
    assert_eq!(im.data.len(), (im.step * im.height) as usize);

    // every pose has a status; every valid one a /nav/pose at the same time
    let status: Vec<serde_json::Value> = by_topic["/nav/status"]
        .iter()
        .map(|(t, d)| {
            let v: serde_json::Value = serde_json::from_slice(d).expect("status is JSON");
            assert_eq!(v["t_ns"].as_u64(), Some(*t), "logged at the exposure time");
            v
        })
        .collect();
    let seqs: Vec<u64> = status.iter().map(|v| v["seq"].as_u64().unwrap()).collect();
    assert_eq!(
        seqs,
        (0..FRAMES as u64).collect::<Vec<_>>(),
        "one per frame"
    );
    for v in &status {
        for key in [
            "mode",
            "valid",
            "refined",
            "flags",
            "recompute_count",
            "latency_us",
            "covariance_diag",
        ] {
            assert!(!v[key].is_null(), "status lacks {key}: {v}");
        }
        assert!(v["reject_reason"]["name"].is_string(), "{v}");
        assert!(v["reject_reason"]["code"].is_u64(), "{v}");
        assert!(v["refine_status"]["name"].is_string(), "{v}");
        assert!(v["latency_us"]["total"].as_u64().unwrap() > 0, "{v}");
        assert_eq!(v["covariance_diag"].as_array().unwrap().len(), 6);
    }
    let valid_times: BTreeSet<u64> = status
        .iter()
        .filter(|v| v["valid"] == true)
        .map(|v| v["t_ns"].as_u64().unwrap())
        .collect();
    assert!(!valid_times.is_empty(), "some pose is valid: {status:?}");
    let pose_times: BTreeSet<u64> = by_topic["/nav/pose"].iter().map(|(t, _)| *t).collect();
    assert_eq!(pose_times, valid_times, "a /nav/pose per valid pose");
    let p = PoseInFrame::decode(&by_topic["/nav/pose"][0].1[..]).unwrap();
    assert_eq!(p.frame_id, "camera");
    let z = p.pose.unwrap().position.unwrap().z;
    assert!(z > 1.0, "the target is in front of the camera: {z}");

    // both transforms: the truth at every frame, the estimate at every valid pose
    let mut tf: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    for (t, d) in &by_topic["/tf"] {
        let f = FrameTransform::decode(&d[..]).unwrap();
        assert_eq!(f.parent_frame_id, "camera");
        tf.entry(f.child_frame_id).or_default().insert(*t);
    }
    assert_eq!(
        tf["target_true"],
        frame_times.iter().copied().collect::<BTreeSet<_>>()
    );
    assert_eq!(tf["target_estimated"], valid_times);
    let mut scene_frames = BTreeSet::new();
    for (_, d) in &by_topic["/scene/target"] {
        for e in SceneUpdate::decode(&d[..]).unwrap().entities {
            assert_eq!(e.arrows.len(), 3, "three axes");
            scene_frames.insert(e.frame_id);
        }
    }
    assert_eq!(
        scene_frames,
        BTreeSet::from(["target_estimated".to_owned(), "target_true".to_owned()])
    );

    // health: JSON with the node's counters, within the run's span
    let (first, last) = (frame_times[0], *frame_times.last().unwrap());
    for (t, d) in &by_topic["/nav/health"] {
        let h: serde_json::Value = serde_json::from_slice(d).expect("health is JSON");
        assert!((first..=last).contains(t), "{t} outside {first}..={last}");
        for key in ["mode", "frames_in", "poses_out", "deadline_misses", "ready"] {
            assert!(!h[key].is_null(), "health lacks {key}: {h}");
        }
    }
    let (_, final_health) = by_topic["/nav/health"].last().unwrap();
    let h: serde_json::Value = serde_json::from_slice(final_health).unwrap();
    // the periodic health may be up to a second old
    assert!(h["poses_out"].as_u64().unwrap() <= FRAMES as u64, "{h}");
}

#[test]
fn no_run_mcap_leaves_it_out() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(["--quiet", "hil", "--out"])
        .arg(&out)
        .args(["--scenario", "approach", "--seed", "41", "--frames", "3"])
        .args(["--min-valid-poses", "0", "--no-run-mcap"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("poses.csv").is_file());
    assert!(!out.join("run.mcap").exists() && !out.join("run.mcap.partial").exists());
}
