//! Replay over real iceoryx2 shared memory to a subscriber in another process.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use nav_e2e::{Prefix, fnv1a, workspace_bin};
use sim_feeder::recording::Recording;
use sim_feeder::scenario::ScenarioKind;

const FRAMES: usize = 12;

fn recording(dir: &Path, kind: ScenarioKind) -> PathBuf {
    nav_e2e::render_recording(dir, kind, 3, FRAMES)
}

/// (seq, t_ns, rgb hash, depth hash) of every frame, from the file.
fn expected(path: &Path) -> Vec<(u64, u64, u64, u64)> {
    let rec = Recording::open(path).unwrap();
    rec.frames()
        .unwrap()
        .map(|f| {
            let f = f.unwrap();
            (f.index, f.t_ns, fnv1a(f.rgb), fnv1a(f.depth_le))
        })
        .collect()
}

struct Probe {
    child: Child,
    lines: std::io::Lines<BufReader<std::process::ChildStdout>>,
}

fn probe(prefix: &str, frames: usize, extra: &[&str]) -> Probe {
    let mut child = Command::new(workspace_bin("frame-probe"))
        .args([
            "--prefix",
            prefix,
            "--frames",
            &frames.to_string(),
            "--timeout-s",
            "60",
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "ready");
    Probe { child, lines }
}

impl Probe {
    fn received(mut self) -> Vec<(u64, u64, u64, u64)> {
        let mut out = Vec::new();
        for line in self.lines.by_ref() {
            let line = line.unwrap();
            if line.starts_with("done") {
                break;
            }
            assert!(!line.starts_with("error"), "probe: {line}");
            let p: Vec<&str> = line.split(' ').collect();
            out.push((
                p[0].parse().unwrap(),
                p[1].parse().unwrap(),
                u64::from_str_radix(p[2], 16).unwrap(),
                u64::from_str_radix(p[3], 16).unwrap(),
            ));
        }
        assert!(self.child.wait().unwrap().success());
        out
    }
}

fn feeder(prefix: &str, args: &[&str]) -> std::process::Output {
    Command::new(workspace_bin("sim-feeder"))
        .arg("--quiet")
        .arg("replay")
        .args(args)
        .args(["--iox-prefix", prefix])
        .output()
        .unwrap()
}

fn summary(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "sim-feeder failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn max_pace_delivers_every_frame_intact() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), ScenarioKind::ApproachEarth);
    let prefix = Prefix::new("max");
    let prefix = prefix.as_str();
    // a slow subscriber: with a 4-frame buffer, max pace must wait rather than drop
    let p = probe(prefix, FRAMES, &["--delay-ms", "15"]);
    let out = feeder(prefix, &[rec.to_str().unwrap(), "--pace", "max", "--json"]);
    let s = summary(&out);
    assert_eq!(s["frames"], FRAMES as u64);
    assert_eq!(s["undelivered"], 0);
    assert_eq!(p.received(), expected(&rec));
}

#[test]
fn max_pace_sends_again_what_a_subscriber_not_yet_connected_lost() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), ScenarioKind::Tumble);
    let prefix = Prefix::new("late");
    let prefix = prefix.as_str();
    // the probe makes its side of the connection 500 ms after the feeder's publisher appears:
    // the first 4 frames wait in its buffer, the 5th reaches nobody and must be sent again
    let p = probe(prefix, FRAMES, &["--connect-late-ms", "500"]);
    let out = feeder(prefix, &[rec.to_str().unwrap(), "--pace", "max", "--json"]);
    let s = summary(&out);
    assert_eq!(s["frames"], FRAMES as u64);
    assert_eq!(s["undelivered"], 0);
    assert!(s["resent"].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(p.received(), expected(&rec));
}

#[test]
fn lockstep_waits_for_each_pose() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), ScenarioKind::Tumble);
    let prefix = Prefix::new("lockstep");
    let prefix = prefix.as_str();
    let p = probe(prefix, FRAMES, &["--echo", "--delay-ms", "20"]);
    let out = feeder(
        prefix,
        &[rec.to_str().unwrap(), "--pace", "lockstep", "--json"],
    );
    let s = summary(&out);
    assert_eq!(s["frames"], FRAMES as u64);
    // each frame waited for its pose, which the probe sends 20 ms after receiving the frame
    assert!(
        s["round_trip_us"]["p50"].as_f64().unwrap() >= 20_000.0,
        "{s}"
    );
    assert_eq!(p.received(), expected(&rec));
}

#[test]
fn lockstep_without_poses_fails_naming_the_seq() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), ScenarioKind::Approach);
    let prefix = Prefix::new("nopose");
    let prefix = prefix.as_str();
    let p = probe(prefix, 1, &[]);
    let out = feeder(
        prefix,
        &[
            rec.to_str().unwrap(),
            "--pace",
            "lockstep",
            "--pose-timeout-s",
            "0.5",
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no pose for frame seq 0") && err.contains("0.5 s"),
        "{err}"
    );
    assert_eq!(p.received().len(), 1);
}

#[test]
fn realtime_pace_follows_the_timestamps_and_reports_jitter() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), ScenarioKind::Retreat);
    let prefix = Prefix::new("realtime");
    let prefix = prefix.as_str();
    let p = probe(prefix, 6, &[]);
    let out = feeder(
        prefix,
        &[
            rec.to_str().unwrap(),
            "--pace",
            "realtime",
            "--frames",
            "6",
            "--json",
        ],
    );
    let s = summary(&out);
    assert_eq!(s["frames"], 6);
    // 6 frames at 10 Hz span 0.5 s of timestamps; realtime pacing cannot be faster
    assert!(s["elapsed_s"].as_f64().unwrap() >= 0.5, "{s}");
    assert!(s["jitter_us"]["p99"].is_number(), "{s}");
    assert_eq!(p.received(), expected(&rec)[..6].to_vec());
}

#[test]
fn no_subscriber_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), ScenarioKind::Approach);
    let out = feeder(
        Prefix::new("nosub").as_str(),
        &[rec.to_str().unwrap(), "--pace", "max", "--wait-s", "0.2"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no subscriber on `nav/frames`"), "{err}");
}

#[test]
fn a_realtime_replay_refuses_a_time_jump_instead_of_waiting_for_it() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("jump.csv");
    std::fs::write(
        &csv,
        "t_s,x,y,z,qw,qx,qy,qz\n0,0,0,2,1,0,0,0\n0.1,0,0,2,1,0,0,0\n30.1,0,0,2,1,0,0,0\n",
    )
    .unwrap();
    let rec = dir.path().join("jump.mcap");
    let o = Command::new(workspace_bin("sim-feeder"))
        .args(["--quiet", "render", "--trajectory"])
        .arg(&csv)
        .arg("--out")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let start = std::time::Instant::now();
    let out = feeder(
        Prefix::new("jump").as_str(),
        &[rec.to_str().unwrap(), "--pace", "realtime", "--wait-s", "0"],
    );
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("frame seq 2")
            && err.contains("due 30.000 s after")
            && err.contains("10.000 s"),
        "{err}"
    );
    assert!(start.elapsed().as_secs() < 10, "it waited for the gap");
}
