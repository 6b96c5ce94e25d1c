//! The real node between real processes: sim-feeder replays a recording in lockstep into
//! nav-node over shared memory, a consumer receives the poses.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nav_e2e::{ChildGuard, Prefix, workspace_bin};
use nav_ipc::IpcConfig;
use nav_msgs::*;
use sim_feeder::scenario::ScenarioKind;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

/// The default config with the manifest path made absolute and `edit` applied.
fn config(dir: &Path, name: &str, edit: &[(&str, &str)]) -> PathBuf {
    nav_e2e::node_config(dir, name, edit)
}

fn recording(dir: &Path, frames: usize) -> PathBuf {
    nav_e2e::render_recording(dir, ScenarioKind::ApproachEarth, 31, frames)
}

fn start_node(config: &Path, prefix: &str) -> ChildGuard {
    let child = Command::new(workspace_bin("nav-node"))
        .args(["run", "--config"])
        .arg(config)
        .env("NAV_IOX_PREFIX", prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    ChildGuard(child)
}

/// Waits for a health sample with READY, at most `timeout`.
fn wait_ready(prefix: &str, timeout: Duration) -> NodeHealth {
    let node = IpcConfig::with_prefix(prefix).node("test-health").unwrap();
    let sub = nav_ipc::health(&node)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let start = Instant::now();
    loop {
        while let Some(s) = sub.receive().unwrap() {
            if s.payload().flags & NAV_HEALTH_FLAG_READY != 0 {
                return *s.payload();
            }
        }
        assert!(
            start.elapsed() < timeout,
            "nav-node did not report ready within {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Collects poses on `prefix` in a background thread until stopped.
struct Collector {
    stop: Arc<AtomicBool>,
    poses: Arc<Mutex<Vec<PoseEstimate>>>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Collector {
    fn start(prefix: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let poses = Arc::new(Mutex::new(Vec::new()));
        let (s, p, prefix) = (stop.clone(), poses.clone(), prefix.to_owned());
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let handle = std::thread::spawn(move || {
            let node = IpcConfig::with_prefix(prefix).node("test-poses").unwrap();
            let sub = nav_ipc::pose(&node)
                .unwrap()
                .subscriber_builder()
                .create()
                .unwrap();
            let listener = nav_ipc::listener(&node, NAV_POSE_SERVICE).unwrap();
            while sub.receive().unwrap().is_some() {} // history of an earlier run
            ready_tx.send(()).unwrap();
            while !s.load(Ordering::Relaxed) {
                let _ = listener.timed_wait(|_| {}, Duration::from_millis(20));
                while let Some(x) = sub.receive().unwrap() {
                    p.lock().unwrap().push(*x.payload());
                }
            }
        });
        ready_rx.recv().unwrap();
        Self {
            stop,
            poses,
            handle: Some(handle),
        }
    }

    fn finish(mut self) -> Vec<PoseEstimate> {
        std::thread::sleep(Duration::from_millis(100));
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().unwrap().join().unwrap();
        std::mem::take(&mut *self.poses.lock().unwrap())
    }
}

fn replay(rec: &Path, prefix: &str) -> serde_json::Value {
    let out = Command::new(workspace_bin("sim-feeder"))
        .args(["--quiet", "replay"])
        .arg(rec)
        .args([
            "--pace",
            "lockstep",
            "--json",
            "--pose-timeout-s",
            "20",
            "--iox-prefix",
            prefix,
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "replay failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn stream(poses: &[PoseEstimate]) -> Vec<PoseEstimate> {
    poses.iter().map(nav_pipeline::deterministic_part).collect()
}

#[test]
fn replaying_twice_through_the_real_node_gives_the_same_pose_stream_on_one_and_two_threads() {
    const N: usize = 15;
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), N);
    let mut streams = Vec::new();
    // the fourth: frames taken by the `spin_us` poll instead of the event; the last: two threads
    // sharing each matrix product
    for (i, threads, spin, matmul) in [
        ("1", "backbones = 1", "spin_us = 0.0", "matmul = 1 "),
        ("1b", "backbones = 1", "spin_us = 0.0", "matmul = 1 "),
        ("2", "backbones = 2", "spin_us = 0.0", "matmul = 1 "),
        ("1s", "backbones = 1", "spin_us = 5000.0", "matmul = 1 "),
        ("1m", "backbones = 1", "spin_us = 0.0", "matmul = 2 "),
    ] {
        let prefix = Prefix::new(&format!("det{i}"));
        let cfg = config(
            dir.path(),
            &format!("n{i}.toml"),
            &[
                ("backbones = 1", threads),
                ("pacing = \"realtime\"", "pacing = \"lockstep\""),
                ("spin_us = 0.0", spin),
                ("matmul = 1 ", matmul),
            ],
        );
        let _node = start_node(&cfg, prefix.as_str());
        wait_ready(prefix.as_str(), Duration::from_secs(60));
        let c = Collector::start(prefix.as_str());
        let s = replay(&rec, prefix.as_str());
        assert_eq!(s["frames"], N as u64);
        let poses = c.finish();
        assert_eq!(poses.len(), N, "one pose per frame");
        assert!(poses.iter().enumerate().all(|(k, p)| p.seq == k as u64));
        assert!(
            poses
                .iter()
                .all(|p| p.publish_time_ns > 0 && p.latency_us[NAV_STAGE_TOTAL] > 0)
        );
        streams.push(stream(&poses));
    }
    assert_eq!(streams[0], streams[1], "two runs of the node differ");
    assert_eq!(streams[0], streams[2], "1 and 2 backbone threads differ");
    assert_eq!(streams[0], streams[3], "the spinning node differs");
    assert_eq!(
        streams[0], streams[4],
        "two threads per matrix product differ"
    );
}

#[test]
fn the_node_survives_its_feeder_and_peers_reconnect_after_a_node_restart() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), 8);
    let prefix = Prefix::new("survive");
    let cfg = config(
        dir.path(),
        "s.toml",
        &[
            ("pacing = \"realtime\"", "pacing = \"lockstep\""),
            ("input_stale_ms = 1000.0", "input_stale_ms = 300.0"),
            ("health_period_ms = 1000.0", "health_period_ms = 100.0"),
        ],
    );
    let node = start_node(&cfg, prefix.as_str());
    wait_ready(prefix.as_str(), Duration::from_secs(60));
    // a feeder killed mid-run: the node keeps going and says its input is stale
    let mut feeder = Command::new(workspace_bin("sim-feeder"))
        .args(["--quiet", "replay"])
        .arg(&rec)
        .args(["--pace", "realtime", "--iox-prefix", prefix.as_str()])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    feeder.kill().unwrap();
    feeder.wait().unwrap();
    std::thread::sleep(Duration::from_millis(600));
    let h = wait_ready(prefix.as_str(), Duration::from_secs(5));
    assert!(h.frames_in >= 1, "{h:?}");
    assert_ne!(
        h.flags & NAV_HEALTH_FLAG_INPUT_STALE,
        0,
        "input stale after the feeder died: {h:?}"
    );
    // the node restarts; a consumer and a feeder started before it get their poses
    drop(node);
    let c = Collector::start(prefix.as_str());
    let _node = start_node(&cfg, prefix.as_str());
    let s = replay(&rec, prefix.as_str());
    assert_eq!(s["frames"], 8);
    assert_eq!(c.finish().len(), 8);
}

#[test]
fn the_python_consumer_receives_poses() {
    let python = std::env::var("NAV_PYTHON").unwrap_or_else(|_| "python3".into());
    let has_iceoryx2 = Command::new(&python)
        .args(["-c", "import iceoryx2"])
        .status()
        .is_ok_and(|s| s.success());
    if !has_iceoryx2 {
        // scripts/test.sh (the README's test command) installs it and sets NAV_REQUIRE_PYTHON
        assert!(
            std::env::var("NAV_REQUIRE_PYTHON").is_err(),
            "`{python}` (NAV_PYTHON) has no iceoryx2 module"
        );
        eprintln!(
            "skipping: `{python}` has no iceoryx2 module (pip install iceoryx2==0.10.0; set NAV_PYTHON)"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), 6);
    let prefix = Prefix::new("python");
    let cfg = config(
        dir.path(),
        "p.toml",
        &[("pacing = \"realtime\"", "pacing = \"lockstep\"")],
    );
    let _node = start_node(&cfg, prefix.as_str());
    wait_ready(prefix.as_str(), Duration::from_secs(60));
    let consumer = Command::new(&python)
        .arg(repo().join("nav-node/examples/python/pose_consumer.py"))
        .args([
            "--prefix",
            prefix.as_str(),
            "--count",
            "6",
            "--timeout-s",
            "60",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    replay(&rec, prefix.as_str());
    let out = consumer.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "python consumer failed: {text}");
    assert_eq!(
        text.lines().filter(|l| l.starts_with("pose seq=")).count(),
        6,
        "{text}"
    );
}

#[test]
#[allow(unsafe_code)] // kill(2)
fn commands_reset_and_status_and_a_clean_shutdown_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = Prefix::new("command");
    let cfg = config(dir.path(), "c.toml", &[]);
    let mut node = start_node(&cfg, prefix.as_str());
    wait_ready(prefix.as_str(), Duration::from_secs(60));
    let n = IpcConfig::with_prefix(prefix.as_str())
        .node("test-client")
        .unwrap();
    let client = nav_ipc::command(&n)
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    let notifier = nav_ipc::notifier(&n, NAV_COMMAND_SERVICE).unwrap();
    let ask = |command: u32, id: u64, version: u32| -> CommandResponse {
        let pending = client
            .send_copy(CommandRequest {
                layout_version: version,
                command,
                request_id: id,
            })
            .unwrap();
        notifier.notify().unwrap();
        let start = Instant::now();
        loop {
            if let Some(r) = pending.receive().unwrap() {
                return *r.payload();
            }
            assert!(
                start.elapsed() < Duration::from_secs(5),
                "no response to command {command}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    let status = ask(NAV_COMMAND_STATUS, 1, NAV_LAYOUT_VERSION);
    assert_eq!(
        (status.status, status.request_id),
        (NAV_COMMAND_STATUS_OK, 1)
    );
    assert_ne!(status.health.flags & NAV_HEALTH_FLAG_READY, 0);
    let reset = ask(NAV_COMMAND_RESET, 2, NAV_LAYOUT_VERSION);
    assert_eq!(
        (reset.status, reset.health.mode),
        (NAV_COMMAND_STATUS_OK, NAV_MODE_ACQUIRING)
    );
    assert_eq!(
        ask(99, 3, NAV_LAYOUT_VERSION).status,
        NAV_COMMAND_STATUS_UNKNOWN
    );
    assert_eq!(
        ask(NAV_COMMAND_STATUS, 4, 9).status,
        NAV_COMMAND_STATUS_BAD_LAYOUT
    );
    // SIGTERM: the node stops cleanly and promptly
    // SAFETY: kill(2) on our own child's pid
    assert_eq!(unsafe { libc::kill(node.0.id() as i32, libc::SIGTERM) }, 0);
    let start = Instant::now();
    let code = loop {
        if let Some(s) = node.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "nav-node did not stop on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(code.success(), "nav-node exited with {code:?} on SIGTERM");
}

#[test]
fn a_second_node_on_the_same_prefix_says_another_node_serves_it() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = Prefix::new("twice");
    let cfg = config(dir.path(), "t.toml", &[]);
    let _first = start_node(&cfg, prefix.as_str());
    wait_ready(prefix.as_str(), Duration::from_secs(60));
    let o = Command::new(workspace_bin("nav-node"))
        .args(["run", "--config"])
        .arg(&cfg)
        .env("NAV_IOX_PREFIX", prefix.as_str())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("another nav-node serves this iceoryx2 prefix")
            && err.contains(prefix.as_str()),
        "{err}"
    );
    // the first one still serves
    let h = wait_ready(prefix.as_str(), Duration::from_secs(5));
    assert_ne!(h.flags & NAV_HEALTH_FLAG_READY, 0);
}

/// 10^5 frames in lockstep through the real node, none lost: every frame answered by exactly
/// one pose, in order. A long run (about 10 minutes on two cores), behind an explicit flag:
/// `cargo test --release -p nav-e2e --test node -- --ignored` (NAV_LOCKSTEP_FRAMES=N for
/// another length).
#[test]
#[ignore]
fn a_long_lockstep_run_loses_no_frame() {
    let frames: u64 = std::env::var("NAV_LOCKSTEP_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), 100);
    let prefix = Prefix::new("long");
    let cfg = config(
        dir.path(),
        "long.toml",
        &[("pacing = \"realtime\"", "pacing = \"lockstep\"")],
    );
    let _node = start_node(&cfg, prefix.as_str());
    wait_ready(prefix.as_str(), Duration::from_secs(60));
    let c = Collector::start(prefix.as_str());
    let start = Instant::now();
    let out = Command::new(workspace_bin("sim-feeder"))
        .args(["--quiet", "replay"])
        .arg(&rec)
        .args(["--pace", "lockstep", "--json", "--pose-timeout-s", "20"])
        .args(["--loop", &frames.div_ceil(100).to_string()])
        .args([
            "--frames",
            &frames.to_string(),
            "--iox-prefix",
            prefix.as_str(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let poses = c.finish();
    let seqs: Vec<u64> = poses.iter().map(|p| p.seq).collect();
    eprintln!(
        "{frames} lockstep frames in {:.0} s: {} poses, round trip {}",
        start.elapsed().as_secs_f64(),
        poses.len(),
        summary["round_trip_us"]
    );
    assert_eq!(summary["frames"], frames);
    assert_eq!(
        seqs.len() as u64,
        frames,
        "lost {}",
        frames as i64 - seqs.len() as i64
    );
    assert!(
        seqs.iter().copied().eq(0..frames),
        "poses out of order or repeated"
    );
    // the node's own counts agree, once its next periodic health is out (one a second)
    let until = Instant::now() + Duration::from_secs(10);
    let h = loop {
        let h = wait_ready(prefix.as_str(), Duration::from_secs(5));
        if h.frames_in >= frames || Instant::now() > until {
            break h;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert_eq!((h.frames_in, h.poses_out), (frames, frames), "{h:?}");
}
