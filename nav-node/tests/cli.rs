//! `nav-node check`: explains what it resolved, and names the file, key and value of a fault.

use std::path::Path;
use std::process::Command;

fn default_config() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/nav-node.toml"
    ))
    .unwrap()
}

fn check(config: &Path) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_nav-node"))
        .args(["check", "--config"])
        .arg(config)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn check_prints_the_resolved_setup_and_the_budget() {
    let (ok, out, err) = check(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/nav-node.toml"
    )));
    assert!(ok, "{err}");
    for needle in [
        "models/flight/manifest.toml",
        "rgb.onnx sha256 ok",
        "camera     rgb 405x281",
        "budget",
        "total",
        "margin to the deadline",
    ] {
        assert!(out.contains(needle), "`{needle}` not in:\n{out}");
    }
}

#[test]
fn check_names_the_file_key_and_value_of_a_fault() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/flight/manifest.toml"
    ))
    .canonicalize()
    .unwrap();
    let base = default_config().replace(
        "\"../../models/flight/manifest.toml\"",
        &format!("{:?}", manifest.display().to_string()),
    );
    let cases = [
        (
            "missing.toml",
            base.replace(
                &format!("{:?}", manifest.display().to_string()),
                "\"/nonexistent/manifest.toml\"",
            ),
            vec!["/nonexistent/manifest.toml"],
        ),
        (
            "key.toml",
            base.replace("deadline_ms = 20.0", "deadline_ms = 0.0"),
            vec!["key.toml", "`timing.deadline_ms` = 0"],
        ),
        (
            "geometry.toml",
            base.replace("rgb_width = 405", "rgb_width = 640"),
            vec!["geometry.toml", "camera rgb (281, 640)", "(281, 405)"],
        ),
        (
            "syntax.toml",
            base.replace("[gate]", "[gate\n"),
            vec!["syntax.toml"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let (ok, _, err) = check(&p);
        assert!(!ok, "{name} passed");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` not in: {err}");
        }
    }
}
