//! # nav-fuzz: what each fuzz target does with its input
//!
//! The coverage-guided targets in `fuzz/` (cargo fuzz, nightly) are one line each: they call a
//! function here. The same functions run on stable in `cargo test` over every seed and every
//! crash input committed under `fuzz/regressions/`, so a defect the fuzzer found stays fixed.
//!
//! Each function panics only on a defect: bad input must come back as an error that names the
//! thing and the value, or as a counted rejection, never as a panic, a hang or an allocation the
//! input's size does not justify. Where a property holds for every accepted input, it is
//! asserted (an accepted frame gives a finite pose; a recording that reads also verifies).

#![warn(missing_docs)]

use std::path::{Path, PathBuf};

pub mod node_config;
pub mod seeds;
mod targets;

pub use targets::{
    HEADER_BYTES, campaign, config, frame, header_from_bytes, header_to_bytes, import, mcap,
    trajectory,
};

/// A target's body: takes any bytes, panics only on a defect.
pub type Target = fn(&[u8]);

/// The targets by name, as `fuzz/fuzz_targets/NAME.rs` and `fuzz/regressions/NAME/`.
pub const TARGETS: [(&str, Target); 6] = [
    ("frame", frame),
    ("mcap", mcap),
    ("trajectory", trajectory),
    ("import", import),
    ("config", config),
    ("campaign", campaign),
];

/// The repository's root (for the flight model and the deploy configs the targets load).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("fuzz-targets sits in the repository")
        .to_owned()
}

/// A scratch folder of this process and thread (in memory where `/dev/shm` exists): the
/// targets whose code under test reads files write their input there.
pub fn scratch() -> PathBuf {
    /// Removes the folder when its thread ends.
    struct Scratch(PathBuf);
    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    thread_local! {
        static DIR: Scratch = {
            use std::sync::atomic::{AtomicU64, Ordering};
            static N: AtomicU64 = AtomicU64::new(0);
            let base = Path::new("/dev/shm");
            let base = if base.is_dir() {
                base.to_owned()
            } else {
                std::env::temp_dir()
            };
            let dir = base.join(format!(
                "nav-fuzz-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&dir).expect("scratch folder");
            Scratch(dir)
        };
    }
    DIR.with(|d| d.0.clone())
}

/// Splits `data` at [`SEPARATOR`] into at most `n` parts (the last takes the rest); missing
/// parts are empty. Multi-file targets take their files this way.
pub fn split(data: &[u8], n: usize) -> Vec<&[u8]> {
    let mut parts = Vec::with_capacity(n);
    let mut rest = data;
    while parts.len() + 1 < n {
        match rest.windows(SEPARATOR.len()).position(|w| w == SEPARATOR) {
            Some(i) => {
                parts.push(&rest[..i]);
                rest = &rest[i + SEPARATOR.len()..];
            }
            None => break,
        }
    }
    parts.push(rest);
    parts.resize(n, &[][..]);
    parts
}

/// Between the files of a multi-file input.
pub const SEPARATOR: &[u8] = b"\n--8<--\n";
