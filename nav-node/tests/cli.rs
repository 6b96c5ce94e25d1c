//! The nav-node command line: `check` explains what it resolved and names the file, key and
//! value of a fault; `bench` prints what scripts read and sets its exit code by the budget;
//! `run` refuses real-time settings it cannot have when told to.

use std::path::Path;
use std::process::Command;

fn default_config() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/nav-node.toml"
    ))
    .unwrap()
}

fn flight_manifest() -> String {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/flight/manifest.toml"
    ))
    .canonicalize()
    .unwrap()
    .display()
    .to_string()
}

/// The default configuration with the flight manifest as an absolute path, so that a copy of it
/// in a temporary folder still finds the model.
fn default_config_anywhere() -> String {
    default_config().replace(
        "\"../../models/flight/manifest.toml\"",
        &format!("{:?}", flight_manifest()),
    )
}

/// `nav-node run --config cfg` on a private prefix, expected to stop by itself: exit code, stderr.
fn run_until_exit(cfg: &Path, prefix: &str) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_nav-node"))
        .args(["run", "--config"])
        .arg(cfg)
        .env(
            "NAV_IOX_PREFIX",
            format!("nav_cli_{prefix}_{}", std::process::id()),
        )
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Runs `nav-node SUBCOMMAND --config CONFIG ARGS…` to its end: exit code, stdout, stderr.
fn nav_node(subcommand: &str, config: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_nav-node"))
        .args([subcommand, "--config"])
        .arg(config)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn check(config: &Path) -> (bool, String, String) {
    let (code, out, err) = nav_node("check", config, &[]);
    (code == Some(0), out, err)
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
        // the fit gate's limits, the uncovered depth's as a plain percentage
        "measured depth left uncovered ≤ 7 %",
    ] {
        assert!(out.contains(needle), "`{needle}` not in:\n{out}");
    }
}

#[test]
fn check_names_the_file_key_and_value_of_a_fault() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = flight_manifest();
    let base = default_config_anywhere();
    let cases = [
        (
            "missing.toml",
            base.replace(&format!("{manifest:?}"), "\"/nonexistent/manifest.toml\""),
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
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/nav-node.toml"
    );
    nav_node("bench", Path::new(config), args)
}

#[test]
fn bench_json_has_the_keys_scripts_read_and_the_budget_sets_the_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("latency.svg");
    let args = ["--frames", "20", "--json", "--period-ms", "1000"];
    let hist = ["--histogram", svg.to_str().unwrap()];
    let (code, out, err) = bench(&[&args[..], &hist[..]].concat());
    if cfg!(feature = "histogram") {
        assert_eq!(code, Some(0), "{err}");
        let plot = std::fs::read_to_string(&svg).unwrap();
        assert!(
            plot.starts_with("<svg") && plot.contains("p99.9") && plot.ends_with("</svg>"),
            "{plot}"
        );
    } else {
        // a flight build has no plots, and says how to get them
        assert_eq!(code, Some(1), "{out}");
        assert!(
            err.contains("latency.svg") && err.contains("--features histogram"),
            "{err}"
        );
    }
    let (code, out, err) = bench(&args);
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
            "gate",
            "refine"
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

#[test]
fn bench_transport_puts_its_sender_on_a_core_of_its_own_and_says_where() {
    // with the receiver pinned, the sender takes another core of this process's: a camera or
    // sim-feeder process has one of its own, and the two threads on one core would measure the
    // scheduler's hand-over between them instead
    let args = ["--frames", "20", "--transport", "--pin", "0", "--json"];
    let (code, out, err) = bench(&args);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for key in ["transport", "transport_polling"] {
        assert!(v[key]["p99_us"].as_u64().is_some(), "{key}: {v}");
    }
    assert_eq!(v["transport_receiver_core"], 0);
    // the cores this test may use, as the bench counts them (its affinity, not a CPU quota)
    let cores = core_affinity::get_core_ids().map_or(1, |c| c.len());
    let sender = v["transport_sender_core"].as_u64().unwrap();
    if cores >= 2 {
        assert_ne!(sender, 0, "{v}");
    } else {
        assert_eq!(sender, 0, "{v}");
    }
    // asked for the receiver's core, it says so beside the figures
    let (code, out, err) = bench(&[
        "--frames",
        "5",
        "--transport",
        "--pin",
        "0",
        "--sender-core",
        "0",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("transport: receiver on core 0, sender on core 0, the receiver's"),
        "{out}"
    );
    // a core the machine does not have is named
    let (code, _, err) = bench(&["--frames", "5", "--transport", "--sender-core", "1000"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("sender to core 1000") && err.contains("--sender-core"),
        "{err}"
    );
    // and it means nothing without the transport
    let (code, _, err) = bench(&["--frames", "5", "--sender-core", "1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--transport"), "{err}");
}

#[test]
fn a_refused_real_time_setting_stops_the_node_when_told_and_says_which_and_why() {
    let dir = tempfile::tempdir().unwrap();
    // no machine has core 1000: the pin is refused everywhere, so the test does not depend
    // on the privileges it runs with
    let text = default_config_anywhere()
        .replace("pin_cores = []", "pin_cores = [1000]")
        .replace("on_failure = \"warn\"", "on_failure = \"stop\"");
    let cfg = dir.path().join("rt.toml");
    std::fs::write(&cfg, &text).unwrap();
    let (code, err) = run_until_exit(&cfg, "rt");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("rt.toml") && err.contains("threads.pin_cores") && err.contains("core 1000"),
        "{err}"
    );
    // and `check` refuses it with the same message
    let (ok, _, check_err) = check(&cfg);
    assert!(!ok);
    assert_eq!(last_line(&check_err), last_line(&err));
    // with on_failure = "warn", run goes on and check says it would
    let warn = dir.path().join("warn.toml");
    std::fs::write(
        &warn,
        text.replace("on_failure = \"stop\"", "on_failure = \"warn\""),
    )
    .unwrap();
    let (ok, out, err) = check(&warn);
    assert!(ok, "{err}");
    assert!(
        out.contains("warning    threads.pin_cores: cannot pin the main thread to core 1000")
            && out.contains("run warns and goes on"),
        "{out}"
    );
    // the second backbone thread's core is checked before it starts too
    let text = text
        .replace("pin_cores = [1000]", "pin_cores = [0, 1000]")
        .replace("backbones = 1", "backbones = 2");
    std::fs::write(&cfg, text).unwrap();
    let (code, err) = run_until_exit(&cfg, "rt2");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("second backbone thread") && err.contains("core 1000"),
        "{err}"
    );
}

fn last_line(s: &str) -> &str {
    s.trim_end().lines().last().unwrap_or("")
}

#[test]
fn check_refuses_what_run_refuses_with_the_same_message() {
    let dir = tempfile::tempdir().unwrap();
    let base = default_config_anywhere();
    // (config file, its text, environment, what both commands say)
    type Case<'a> = (&'a str, String, &'a [(&'a str, &'a str)], &'a str);
    let cases: [Case; 5] = [
        (
            "iox.toml",
            base.replace(
                "iox_config = \"\"",
                "iox_config = \"/nonexistent/iox.toml\"",
            ),
            &[],
            "services.iox_config: iceoryx2 config /nonexistent/iox.toml: no such file",
        ),
        (
            "prefix.toml",
            base.replace("iox_prefix = \"\"", "iox_prefix = \"a/b\""),
            &[],
            "services.iox_prefix: iceoryx2 prefix \"a/b\" is not a valid file name",
        ),
        (
            "env.toml",
            base.clone(),
            &[("NAV_IOX_PREFIX", "x/y")],
            "NAV_IOX_PREFIX: iceoryx2 prefix \"x/y\" is not a valid file name",
        ),
        (
            "level.toml",
            base.replace("level = \"info\"", "level = \"verbose\""),
            &[],
            "`logging.level` = \"verbose\" must be off, error, warn, info, debug or trace",
        ),
        (
            "deadline.toml",
            base.replace("deadline_ms = 20.0", "deadline_ms = 1e308"),
            &[],
            "`timing.deadline_ms` = 100000000000000000000",
        ),
    ];
    for (name, text, env, needle) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let out = |sub: &str| {
            let mut c = Command::new(env!("CARGO_BIN_EXE_nav-node"));
            c.args([sub, "--config"]).arg(&p);
            // a private prefix, should run not refuse; not where the config's prefix is tested
            if name != "prefix.toml" {
                c.env(
                    "NAV_IOX_PREFIX",
                    format!("nav_cli_same_{}-", std::process::id()),
                );
            }
            for (k, v) in env {
                c.env(k, v);
            }
            // a node that is not refused would serve for ever: bounded
            let mut child = c
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            let start = std::time::Instant::now();
            while child.try_wait().unwrap().is_none() && start.elapsed().as_secs() < 60 {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            (
                o.status.code(),
                String::from_utf8_lossy(&o.stderr).into_owned(),
            )
        };
        let (check_code, check_err) = out("check");
        let (run_code, run_err) = out("run");
        assert_eq!(
            (check_code, run_code),
            (Some(1), Some(1)),
            "{name}: {check_err} / {run_err}"
        );
        assert!(
            check_err.contains(name) && check_err.contains(needle),
            "{name}: {check_err}"
        );
        assert_eq!(last_line(&check_err), last_line(&run_err), "{name}");
    }
}

/// A copy of the flight model folder in `dir` whose manifest has `from` replaced by `to`.
fn model_copy(dir: &Path, name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let src = Path::new(&flight_manifest()).parent().unwrap().to_owned();
    let dst = dir.join(name);
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
    }
    let m = dst.join("manifest.toml");
    let text = std::fs::read_to_string(&m).unwrap();
    assert!(text.contains(from), "{from}");
    std::fs::write(&m, text.replacen(from, to, 1)).unwrap();
    m
}

#[test]
fn check_and_run_refuse_a_model_folder_of_another_camera_or_target_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    // (model folder, manifest change, what both commands say)
    let cases = [(
        "narrow",
        ("fx_px = 1278.5346817216964\nfy_px", "fx_px = 1900.0\nfy_px"),
        vec![
            "config's fx_px is 1278.5346817216964".to_owned(),
            "the model's".to_owned(),
            "is 1900".to_owned(),
            "narrow/manifest.toml".to_owned(),
        ],
    )];
    // a model folder of another target: a cube's target.ply, listed with its own sha256
    let obj = dir.path().join("cube.obj");
    std::fs::write(
        &obj,
        "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 1 5 8 4\n",
    )
    .unwrap();
    let cube = sim_feeder::target_model::TargetModel::from_obj(&obj, 0.1).unwrap();
    let other = dir.path().join("other-target");
    let ply = cube.to_ply();
    let sha = sim_feeder::files::sha256_hex(&ply);
    model_copy(
        dir.path(),
        "other-target",
        "cf61cb35f2cf867cb3c6ebbde2e69c1630abc374b9a8f553130dbb3317d8da86",
        &sha,
    );
    std::fs::write(other.join("target.ply"), &ply).unwrap();
    let cases = cases.into_iter().chain([(
        "other-target",
        ("", ""),
        vec![
            "target_sha256 is cf61cb35".to_owned(),
            format!("other-target/manifest.toml has target sha256 {sha}"),
        ],
    )]);
    for (name, (from, to), needles) in cases {
        let m = if from.is_empty() {
            dir.path().join(name).join("manifest.toml")
        } else {
            model_copy(dir.path(), name, from, to)
        };
        let cfg = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &cfg,
            default_config_anywhere().replace(&flight_manifest(), &m.display().to_string()),
        )
        .unwrap();
        let (ok, _, err) = check(&cfg);
        assert!(!ok, "{name}: check accepted it");
        for n in &needles {
            assert!(err.contains(n), "{name}: `{n}` not in {err}");
        }
        let (code, run_err) = run_until_exit(&cfg, name);
        assert_eq!(code, Some(1), "{name}: {run_err}");
        assert_eq!(last_line(&run_err), last_line(&err), "{name}");
    }
}

#[test]
fn every_profile_in_deploy_config_passes_check() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .canonicalize()
        .unwrap();
    let models = root.join("models");
    let iox = root.join("deploy/iceoryx2/iceoryx2.toml");
    let mut seen = 0;
    for e in std::fs::read_dir(root.join("deploy/config")).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        // the flight profile names the installed paths (deploy/install.sh): point them at the
        // repository, and pin nothing (this machine may not have cores 2 and 3)
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("\"../../models/", &format!("\"{}/", models.display()))
            .replace("/usr/share/nav-node/models", &models.display().to_string())
            .replace("/etc/nav/iceoryx2.toml", &iox.display().to_string())
            .replace("pin_cores = [2, 3]", "pin_cores = []");
        let cfg = dir.path().join(path.file_name().unwrap());
        std::fs::write(&cfg, text).unwrap();
        let (ok, out, err) = check(&cfg);
        assert!(ok, "{}: {err}", path.display());
        assert!(out.contains("sha256 ok"), "{out}");
        seen += 1;
    }
    assert!(
        seen >= 3,
        "nav-node.toml, nav-node-hil.toml, nav-node-flight.toml"
    );
}

/// Renders `frames` frames of the approach scenario with `camera` into `path`.
fn record(path: &Path, frames: usize, camera: Option<sim_feeder::camera::CameraModel>) {
    use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
    let run = RenderRun::new(
        &PoseSource::Scenario {
            kind: sim_feeder::scenario::ScenarioKind::Approach,
            seed: 3,
            frames: Some(frames),
            rate_hz: 10.0,
        },
        &SceneOptions {
            camera,
            ..SceneOptions::default()
        },
    )
    .unwrap();
    run.render_to_recording(path, false, 1, true).unwrap();
}

#[test]
fn bench_measures_recorded_or_synthetic_frames_and_refuses_ones_the_config_cannot_take() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("approach.mcap");
    record(&rec, 12, None);
    // 30 measured + 10 warm-up frames over a 12-frame recording: four passes, the pipeline
    // reset at each wrap and the frames restamped so that none is refused as a time regression.
    // A period no frame can miss: this is about the recording, not the budget (four of the 40
    // frames are acquisitions, whose five or six starts took the p99.9 past 20 ms on a loaded
    // 2-core VM with the tests running beside it, and the exit code with it)
    let (code, out, err) = bench(&[
        "--recording",
        rec.to_str().unwrap(),
        "--frames",
        "30",
        "--json",
        "--period-ms",
        "1000",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let source = v["source"].as_str().unwrap();
    assert!(
        source.contains("approach.mcap") && source.contains("12 distinct frames"),
        "{source}"
    );
    assert_eq!(v["passes"], 4);
    // the passes' first frames (measured: the 2nd to 4th) are acquisitions, and the refine
    // stage's latency is given for them apart
    let split = &v["refine_split"];
    assert!(split["acquisitions"].as_u64().unwrap() >= 3, "{out}");
    assert!(
        split["acquisition"]["p50_us"].as_u64().unwrap() > 0,
        "{out}"
    );
    assert_eq!(v["stages"][6]["name"], "refine", "{out}");
    assert!(
        split["other"]["max_us"].as_u64().unwrap() <= v["stages"][6]["max_us"].as_u64().unwrap(),
        "{out}"
    );
    assert_eq!(v["rejected_frames"], 0, "{out}");
    assert_eq!(v["valid_poses"], 30, "{out}");
    let frame_bytes = nav_ipc::FrameLayout::new(405, 281, 203, 141)
        .unwrap()
        .payload_len;
    assert_eq!(v["frames_bytes"], 12 * u64::from(frame_bytes), "{out}");
    // fewer distinct frames held than the recording has: more passes, one acquisition each
    let (code, out, err) = bench(&[
        "--recording",
        rec.to_str().unwrap(),
        "--distinct",
        "5",
        "--frames",
        "10",
        "--json",
        "--period-ms",
        "1000",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(
        v["source"].as_str().unwrap().contains("5 distinct frames"),
        "{out}"
    );
    assert_eq!(v["passes"], 4, "{out}");
    assert!(
        v["refine_split"]["acquisitions"].as_u64().unwrap() >= 2,
        "{out}"
    );
    assert_eq!(v["frames_bytes"], 5 * u64::from(frame_bytes), "{out}");
    let (code, _, err) = bench(&["--recording", rec.to_str().unwrap(), "--distinct", "0"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("--distinct 0: must be at least 1"), "{err}");
    // the default: synthetic frames of the configured geometry
    let (code, out, err) = bench(&["--frames", "5"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("frames: synthetic, 4 pass(es)"), "{out}");
    // frames of another geometry are refused, naming the file and both geometries
    let small = dir.path().join("small.mcap");
    record(
        &small,
        2,
        Some(sim_feeder::camera::CameraModel::from_fov(320, 240, 160, 120, 18.0).unwrap()),
    );
    let (code, _, err) = bench(&["--recording", small.to_str().unwrap(), "--frames", "5"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("small.mcap") && err.contains("RGB 320×240") && err.contains("RGB 405×281"),
        "{err}"
    );
    // a missing recording; a scenario, which the flight binary does not render: the error
    // gives the sim-feeder command that makes its recording; two frame sources at once
    let (code, _, err) = bench(&["--recording", "/nonexistent/x.mcap"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("/nonexistent/x.mcap"), "{err}");
    let (code, _, err) = bench(&["--scenario", "tumble", "--seed", "4", "--frames", "30"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("sim-feeder render --scenario tumble --seed 4 --frames 40")
            && err.contains("--recording runs/bench-tumble-4.mcap"),
        "{err}"
    );
    let (code, _, err) = bench(&["--synthetic", "--scenario", "tumble"]);
    assert_eq!(code, Some(2), "{err}");
    let (code, _, err) = bench(&["--synthetic", "--recording", "x.mcap"]);
    assert_eq!(code, Some(2), "{err}");
    // held frames are a recording's: synthetic frames take no --distinct
    let (code, _, err) = bench(&["--synthetic", "--distinct", "50"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("--distinct 50: only with --recording"),
        "{err}"
    );
}

#[test]
fn bench_nodes_says_where_each_stage_spends_its_time() {
    let (code, out, err) = bench(&["--frames", "10", "--synthetic", "--nodes", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let nodes = v["nodes"].as_array().unwrap();
    for stage in ["rgb", "depth", "recurrent"] {
        let of: Vec<_> = nodes.iter().filter(|n| n["stage"] == stage).collect();
        assert!(!of.is_empty(), "{stage}");
        let share: f64 = of.iter().map(|n| n["share"].as_f64().unwrap()).sum();
        assert!((share - 1.0).abs() < 1e-6, "{stage}: shares sum to {share}");
        // the stage's largest node is a matrix product, and the profile names its shape
        let top = of
            .iter()
            .max_by(|a, b| {
                a["p50_us"]
                    .as_f64()
                    .unwrap()
                    .total_cmp(&b["p50_us"].as_f64().unwrap())
            })
            .unwrap();
        assert!(top["p50_us"].as_f64().unwrap() > 0.0, "{top}");
        assert_eq!(top["op"], "OptMatMul", "{stage}: {top}");
        let d = top["detail"].as_str().unwrap();
        assert!(d.contains("k:") && d.contains("with ["), "{stage}: {d}");
    }
}
