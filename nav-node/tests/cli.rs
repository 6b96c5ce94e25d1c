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

fn bench(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_nav-node"))
        .args(["bench", "--config"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../deploy/config/nav-node.toml"
        ))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn bench_json_has_the_keys_scripts_read_and_the_budget_sets_the_exit_code() {
    let (code, out, err) = bench(&["--frames", "20", "--json", "--period-ms", "1000"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let names: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "validate",
            "preprocess",
            "rgb_backbone",
            "depth_backbone",
            "recurrent",
            "gate"
        ]
    );
    for k in ["p50_us", "p99_us", "p999_us", "max_us"] {
        assert!(v["total"][k].as_u64().unwrap() > 0, "total.{k}");
    }
    assert_eq!(v["frames"], 20);
    assert_eq!(v["threads"], 1);
    // FLOPs per stage come from the manifest; the model files are the committed ones
    assert_eq!(v["stages"][2]["flops"], 72_068_416);
    assert!(v["model_bytes"].as_u64().unwrap() > 3_000_000);
    assert!(v["peak_rss_kib"].as_u64().unwrap() > 1000);
    assert!(v["cpu_us_per_frame"].as_f64().unwrap() > 0.0);
    assert_eq!(v["budget"]["holds"], true);
    assert_eq!(v["budget"]["period_us"], 1_000_000.0);
    // a period no CPU meets: the budget does not hold and the exit code says so
    let (code, out, _) = bench(&["--frames", "5", "--period-ms", "0.001"]);
    assert_eq!(code, Some(3), "{out}");
    assert!(out.contains("DOES NOT HOLD"), "{out}");
    let (code, _, err) = bench(&["--frames", "5", "--period-ms=-2"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--period-ms -2"), "{err}");
}
