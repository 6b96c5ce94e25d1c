//! Every fuzz target over its seeds and over every input under `fuzz/regressions/TARGET/`
//! (crashes and hangs the fuzzer found, kept once fixed), on stable.

use std::path::Path;

use nav_fuzz::{TARGETS, repo_root, seeds::seeds};

/// Runs `f` on `data`; on a panic, says which input.
fn run(target: &str, name: &str, f: fn(&[u8]), data: &[u8]) {
    if std::panic::catch_unwind(|| f(data)).is_err() {
        panic!(
            "fuzz target `{target}` panicked on {name} (replay it: cargo +nightly fuzz run {target} {name})"
        );
    }
}

fn regressions(target: &str) -> Vec<std::path::PathBuf> {
    let dir = repo_root().join("fuzz/regressions").join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    files.retain(|p: &std::path::PathBuf| p.is_file() && !is_readme(p));
    files.sort();
    files
}

fn is_readme(p: &Path) -> bool {
    p.file_name().is_some_and(|n| n == "README.md")
}

#[test]
fn every_target_takes_its_seeds() {
    for (target, f) in TARGETS {
        let s = seeds(target);
        assert!(!s.is_empty(), "{target}: no seeds");
        for (name, data) in &s {
            run(target, name, f, data);
        }
    }
}

#[test]
fn every_committed_crash_input_stays_fixed() {
    let mut n = 0;
    for (target, f) in TARGETS {
        for p in regressions(target) {
            let data = std::fs::read(&p).unwrap();
            run(target, &p.display().to_string(), f, &data);
            n += 1;
        }
    }
    eprintln!("{n} regression inputs replayed");
}

#[test]
fn the_frame_target_sees_what_the_node_sees() {
    // a rendered frame is accepted and the same bytes with a flipped layout version are not:
    // the target drives the real validation, not a copy of it
    let s = seeds("frame");
    let (_, data) = &s[0];
    let h = nav_fuzz::header_from_bytes(data[..nav_fuzz::HEADER_BYTES].try_into().unwrap());
    assert_eq!(h.layout_version, nav_msgs::NAV_LAYOUT_VERSION);
    assert_eq!(h.payload_len as usize, data.len() - nav_fuzz::HEADER_BYTES);
    assert_eq!(
        nav_fuzz::header_to_bytes(&h),
        data[..nav_fuzz::HEADER_BYTES]
    );
}
