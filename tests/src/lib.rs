//! # nav-e2e: end-to-end tests across processes
//!
//! The tests in `tests/` start real processes (the `sim-feeder` binary, the `frame-probe`
//! binary of this crate) that talk over real iceoryx2 shared memory. Each test uses its own
//! iceoryx2 prefix ([`unique_prefix`]), so tests run in parallel without meeting.
//!
//! `frame-probe` is a test double for nav-node, used until the node exists and kept afterwards
//! for transport tests: it checks every frame's header against the wire contract, hashes the
//! planes so the test can compare them with the recording byte for byte, and in `--echo`
//! mode answers each frame with a pose of the same seq, as the node does in lockstep.

use std::path::{Path, PathBuf};

use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

/// FNV-1a 64-bit hash (the probe and the tests hash planes the same way).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// An iceoryx2 prefix no other test (or test run) uses; its files are removed on drop.
pub struct Prefix(String);

impl Prefix {
    /// A fresh prefix for `test`.
    pub fn new(test: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        // the trailing `-` keeps one prefix from being the start of another
        Self(format!("nav_e2e_{}_{}_{nanos}-", test, std::process::id()))
    }

    /// The prefix.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        // iceoryx2 leaves a small management segment per prefix (and the event sockets of
        // nodes killed in a test): do not pile them up
        nav_ipc::IpcConfig::with_prefix(self.0.clone()).remove_leftovers();
    }
}

/// A workspace binary built next to the running test (`target/<profile>/<name>`).
///
/// `cargo test --workspace` builds every package's binaries before running tests.
pub fn workspace_bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>/deps");
    let bin = dir.join(name);
    assert!(
        bin.is_file(),
        "{} not built: run the tests with `cargo test --workspace` so that it is",
        bin.display()
    );
    bin
}

/// Renders `frames` frames of scenario `kind` (seed `seed`) into `dir/rec.mcap`.
pub fn render_recording(dir: &Path, kind: ScenarioKind, seed: u64, frames: usize) -> PathBuf {
    let path = dir.join("rec.mcap");
    let source = PoseSource::Scenario {
        kind,
        seed,
        frames: Some(frames),
        rate_hz: 10.0,
    };
    RenderRun::new(&source, &SceneOptions::default())
        .expect("scenario set-up")
        .render_to_recording(&path, false, 2, true)
        .expect("render");
    path
}

/// A child process killed (and reaped) when the guard drops, so a failing test leaves no node
/// behind holding the test harness's output pipes.
pub struct ChildGuard(pub std::process::Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The default config (`deploy/config/nav-node.toml`) written to `dir/name` with the manifest
/// path made absolute and each `(from, to)` of `edit` replaced (a test fails on one not there).
pub fn node_config(dir: &Path, name: &str, edit: &[(&str, &str)]) -> PathBuf {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut text = std::fs::read_to_string(repo.join("deploy/config/nav-node.toml")).unwrap();
    let manifest = repo.join("models/flight/manifest.toml");
    text = text.replace(
        "\"../../models/flight/manifest.toml\"",
        &format!("{:?}", manifest.display().to_string()),
    );
    for (from, to) in edit {
        assert!(text.contains(from), "config has no `{from}`");
        text = text.replace(from, to);
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}
