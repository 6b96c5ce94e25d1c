//! `sim-feeder hil` end to end: the real node, real shared memory, the files a HIL engineer
//! reads, pass/fail by criteria, and a node killed mid-run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use nav_e2e::workspace_bin;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

fn hil(out: &Path, extra: &[&str]) -> Output {
    Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(["--quiet", "hil", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Runs `hil` with `args`, which must fail on `criterion` (exit 2, the criterion named); its
/// stdout.
fn fails_on(out: &Path, args: &[&str], criterion: &str) -> String {
    let o = hil(out, args);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(2), "{stdout}");
    assert!(
        stdout.contains("FAIL") && stdout.contains(criterion),
        "{stdout}"
    );
    stdout
}

fn metrics(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

/// With refinement the committed flight model reaches 1.30° and e_t 0.0007 on this short held-out
/// run (seed 41, 40 frames, the far start of the approach: every pose refined; the run is
/// deterministic). It was 1.47° / 0.0007 before measured depth left uncovered counted in the fit
/// cost and gate and the depth's weight in that cost went 2 → 8 (2026-12-23); 1.05° / 0.0006
/// before the fit's rotation prior was widened 4× and the second start tried on a disagreement
/// (1.03° with the prior as measured, 1.23° without that trigger): the small, far target of the
/// approach's start is where the network's prior is worth most, while over whole runs of the
/// development seeds the two gain (approach 0.507° → 0.479°, the five scenarios 0.607° →
/// 0.546°). It was 1.43° / 0.0011 and 97.5 % before the start's rotation was held through the
/// depth's first iterations, the edge search narrowed, creases given twice the silhouettes'
/// σ and the prior remeasured; 1.81° / 0.0041 and 45 % before a direction of the pose could be
/// left to the prior; the network alone 2.55° / 0.0100. The bounds leave room for float
/// differences between CPUs, not for a regression of the chain: losing the refinement fails the
/// e_q, e_t and refined bounds, an untrained model scores above 15°.
const E_Q_MEAN_DEG_MAX: f64 = 1.8;
const E_T_MEAN_MAX: f64 = 0.002;
const REFINED_FRACTION_MIN: f64 = 0.85;

#[test]
fn a_short_hil_run_writes_its_evidence_and_meets_the_scenarios_accuracy() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = hil(
        &out,
        &[
            "--scenario",
            "approach",
            "--seed",
            "41",
            "--frames",
            "40",
            "--max-p99-us",
            "1000000",
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "hil failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("approach-41") && stdout.contains("PASS") && stdout.contains("report.html"),
        "{stdout}"
    );
    for f in [
        "poses.csv",
        "metrics.json",
        "report.html",
        "recording.mcap",
        "plots/trajectory_3d.svg",
        "plots/xyz.svg",
        "plots/latency.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("poses.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us,\
         refined,cov_rx,cov_ry,cov_rz,cov_tx,cov_ty,cov_tz"
    );
    assert_eq!(lines.count(), 40, "one row per frame");
    let m = metrics(&out);
    for key in [
        "frames",
        "valid_frames",
        "speed_score",
        "speedplus_score",
        "e_t_mean",
        "e_q_mean_deg",
        "e_q_p95_deg",
        "rmse_m",
        "drift_rss_m",
        "rejects",
        "recomputes",
        "deadline_misses",
        "latency_us",
    ] {
        assert!(!m[key].is_null(), "metrics.json lacks `{key}`");
    }
    // the refinement's keys (the fraction and the NEES are null when undefined)
    for key in [
        "refined_frames",
        "refined_fraction",
        "nees_mean",
        "nees_inside_95",
        "nees_frames",
        "nees_covariance",
    ] {
        assert!(m.get(key).is_some(), "metrics.json lacks `{key}`");
    }
    assert_eq!(m["nees_covariance"], "full");
    assert_eq!(m["frames"], 40);
    assert!(m["latency_us"]["p99"].as_f64().unwrap() > 0.0);
    assert!(m["valid_frames"].as_u64().unwrap() >= 30, "{m}");
    assert!(
        m["e_q_mean_deg"].as_f64().unwrap() < E_Q_MEAN_DEG_MAX,
        "{m}"
    );
    assert!(m["e_t_mean"].as_f64().unwrap() < E_T_MEAN_MAX, "{m}");
    assert!(
        m["refined_fraction"].as_f64().unwrap() >= REFINED_FRACTION_MIN,
        "{m}"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("PASS"));
    assert!(
        !html.contains("<script")
            && !html.contains("<link")
            && !html.contains("src=\"http")
            && !html.contains("href=\"http"),
        "the report is self-contained"
    );
    // the verdict first, then the key figures; the frame strip with the recording's images
    // (the first frame and the five worst at least: 40 valid frames)
    let at = |s: &str| {
        html.find(s)
            .unwrap_or_else(|| panic!("`{s}` not in the report"))
    };
    assert!(at("<b>PASS</b>") < at("id=\"key-figures\""));
    assert!(at("id=\"key-figures\"") < at("id=\"criteria\""));
    assert!(html.contains("<figure class=\"frame\" id=\"frame-0\""));
    assert!(html.matches("<figure class=\"frame\"").count() >= 5);
    assert!(
        html.contains("href=\"data:image/jpeg;base64,")
            && html.contains("src=\"data:image/png;base64,")
    );
    assert!(html.len() < 2_000_000, "report of {} bytes", html.len());
    // the poses score again from the file alone
    let s = Command::new(workspace_bin("sim-feeder"))
        .arg("score")
        .arg(out.join("poses.csv"))
        .output()
        .unwrap();
    let rescored: serde_json::Value = serde_json::from_slice(&s.stdout).unwrap();
    assert_eq!(rescored["speed_score"], m["speed_score"]);
    assert_eq!(rescored["refined_frames"], m["refined_frames"]);
    assert_eq!(rescored["nees_covariance"], "diagonal");
}

#[test]
fn a_failing_criterion_gives_a_non_zero_exit_and_says_which_and_by_how_much() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let criteria = dir.path().join("criteria.toml");
    std::fs::write(&criteria, "max_e_t = 1.0\nmin_valid_fraction = 0.0\n").unwrap();
    let run = [
        "--scenario",
        "retreat",
        "--seed",
        "42",
        "--frames",
        "12",
        "--criteria",
    ];
    let limit = ["--max-e-q-deg", "0.0001"];
    let args = [&run[..], &[criteria.to_str().unwrap()], &limit].concat();
    let stdout = fails_on(&out, &args, "max_e_q_deg");
    assert!(stdout.contains("> 0.0001"), "{stdout}");
    assert!(
        !stdout.contains("max_e_t "),
        "a criterion that holds is not listed as failed: {stdout}"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("FAIL") && html.contains("max_e_q_deg"),
        "the report says which criterion failed"
    );
}

#[test]
fn every_deadline_miss_of_a_run_shorter_than_the_health_period_is_in_its_metrics() {
    // a deadline no frame can meet: each of the run's frames is a miss, and the whole run
    // (a few frames in lockstep) is over long before the node's first periodic health
    let dir = tempfile::tempdir().unwrap();
    let cfg = nav_e2e::node_config(
        dir.path(),
        "tight.toml",
        &[("deadline_ms = 20.0", "deadline_ms = 0.001")],
    );
    let out = dir.path().join("run");
    let run = [
        "--scenario",
        "approach",
        "--seed",
        "46",
        "--frames",
        "6",
        "--config",
    ];
    let args = [
        &run[..],
        &[cfg.to_str().unwrap(), "--max-deadline-misses", "0"],
    ]
    .concat();
    let stdout = fails_on(&out, &args, "max_deadline_misses");
    assert_eq!(metrics(&out)["deadline_misses"], 6, "{stdout}");
}

#[test]
fn a_node_killed_mid_run_gives_a_clear_error_and_no_hang() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // a wrapper that is nav-node until 100 frames have gone by on nav/frames (watched by a
    // frame-probe on the node's prefix, which the harness passes in NAV_IOX_PREFIX), then dies:
    // mid-run whatever the speed of the machine
    let wrapper = dir.path().join("dying-node.sh");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\n\"{}\" \"$@\" &\npid=$!\n\"{}\" --prefix \"$NAV_IOX_PREFIX\" --frames 100 --timeout-s 60 > /dev/null\nkill -9 $pid\nwait $pid\nexit 137\n",
            workspace_bin("nav-node").display(),
            workspace_bin("frame-probe").display()
        ),
    )
    .unwrap();
    std::process::Command::new("chmod")
        .arg("+x")
        .arg(&wrapper)
        .status()
        .unwrap();
    let start = Instant::now();
    let o = hil(
        &out,
        &[
            "--scenario",
            "tumble",
            "--seed",
            "43",
            "--frames",
            "600",
            "--node-bin",
            wrapper.to_str().unwrap(),
            "--pose-timeout-s",
            "30",
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    // the run could not complete: an error (1), not a failed criterion (2)
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(
        start.elapsed() < Duration::from_secs(60),
        "the harness took {:?}",
        start.elapsed()
    );
    assert!(
        stdout.contains("waiting for the pose of frame seq") && stdout.contains("nav-node exited"),
        "{stdout}"
    );
    assert!(stdout.contains("last health"), "{stdout}");
    // what was collected is kept
    let csv = std::fs::read_to_string(out.join("poses.csv")).unwrap();
    assert!(
        csv.lines().count() > 1,
        "poses collected before the node died are kept"
    );
    assert!(out.join("report.html").is_file());
}

/// Files in `/dev/shm` and iceoryx2's folder under the private prefixes of the hil process
/// `pid`.
fn leftovers(pid: u32) -> Vec<String> {
    let start = format!("nav_hil_{pid}_");
    ["/dev/shm", "/tmp/iceoryx2"]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).into_iter().flatten().flatten())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&start))
        .collect()
}

#[test]
#[allow(unsafe_code)] // kill(2)
fn an_interrupted_run_exits_130_says_how_far_it_got_and_leaves_no_shared_memory() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let child = Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(["--quiet", "hil", "--out"])
        .arg(&out)
        .args(["--scenario", "approach", "--seed", "44", "--frames", "600"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // interrupt once 30 frames have gone by on the run's private prefix
    let probe = Command::new(workspace_bin("frame-probe"))
        .args(["--prefix", &format!("nav_hil_{pid}_0-"), "--frames", "30"])
        .args(["--timeout-s", "120"])
        .output()
        .unwrap();
    assert!(
        probe.status.success(),
        "{}",
        String::from_utf8_lossy(&probe.stdout)
    );
    // SAFETY: kill(2) on our own child's pid
    assert_eq!(unsafe { libc::kill(pid as i32, libc::SIGINT) }, 0);
    let o = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(130), "{stdout}");
    let said = stdout
        .lines()
        .find(|l| l.contains("interrupted by a signal"))
        .unwrap_or_else(|| panic!("{stdout}"));
    // "N frames sent, M answered": every answered frame was sent, and M poses were scored
    let n = |what: &str| -> u64 {
        let before = said.split(what).next().unwrap();
        before.rsplit(' ').next().unwrap().parse().unwrap()
    };
    let (sent, answered) = (n(" frames sent"), n(" answered"));
    assert!(
        sent >= 30 && answered <= sent && answered + 1 >= sent,
        "{said}"
    );
    let csv = std::fs::read_to_string(out.join("poses.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64 - 1, answered, "{said}");
    assert!(leftovers(pid).is_empty(), "{:?}", leftovers(pid));
}

fn campaign_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("campaign.json")).unwrap()).unwrap()
}

/// A run's outcome without what depends on the machine's timing (latency, deadline misses) or
/// on where it ran (its folder): the poses are deterministic, so everything else must match.
fn comparable(outcome: &serde_json::Value) -> serde_json::Value {
    let mut o = outcome.clone();
    let m = o["metrics"].as_object_mut().unwrap();
    m.remove("latency_us");
    m.remove("deadline_misses");
    o.as_object_mut().unwrap().remove("out");
    o
}

fn merge(out: &Path, shards: &[&Path]) -> Output {
    Command::new(workspace_bin("sim-feeder"))
        .args(["hil", "merge", "--out"])
        .arg(out)
        .args(shards)
        .output()
        .unwrap()
}

#[test]
fn a_campaign_run_as_three_shards_in_separate_processes_merges_into_the_unsharded_campaign() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("c.toml");
    std::fs::write(&campaign, "[criteria]\nmin_valid_fraction = 0.0\n\n[[run]]\nscenario = \"approach\"\nseeds = [1, 2]\nframes = 6\n\n[[run]]\nscenario = \"tumble\"\nseeds = [3]\nframes = 6\n").unwrap();
    let c = campaign.to_str().unwrap();
    let whole = dir.path().join("whole");
    let o = hil(&whole, &["--campaign", c]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // three shards, each its own process and folder (as on three machines)
    let shards: Vec<PathBuf> = (0..3)
        .map(|i| dir.path().join(format!("shard-{i}")))
        .collect();
    for (i, s) in shards.iter().enumerate() {
        let o = hil(s, &["--campaign", c, "--shard", &format!("{i}/3")]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "shard {i}: {stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let rec = campaign_json(s);
        assert_eq!(rec["shard"], serde_json::json!([i, 3]));
        assert_eq!(
            rec["outcomes"].as_array().unwrap().len(),
            1,
            "shard {i}: {rec}"
        );
        assert_eq!(
            rec["runs"],
            serde_json::json!(["approach-1", "approach-2", "tumble-3"]),
            "every shard knows the whole campaign"
        );
    }
    let s: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    let merged = dir.path().join("merged");
    let o = merge(&merged, &[s[2], s[0], s[1]]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("totals per scenario"), "{stdout}");
    let (m, w) = (campaign_json(&merged), campaign_json(&whole));
    assert_eq!(m["campaign_sha256"], w["campaign_sha256"]);
    assert_eq!(m["shard"], serde_json::json!([0, 1]));
    let (mo, wo) = (
        m["outcomes"].as_array().unwrap(),
        w["outcomes"].as_array().unwrap(),
    );
    assert_eq!(mo.len(), 3);
    for (a, b) in mo.iter().zip(wo) {
        assert_eq!(
            comparable(a),
            comparable(b),
            "run for run, in the campaign's order"
        );
    }
    // the campaign report links each run's report where it is
    let report = std::fs::read_to_string(merged.join("report.html")).unwrap();
    for (k, run) in ["approach-1", "approach-2", "tumble-3"].iter().enumerate() {
        let href = format!("../shard-{k}/{run}/report.html");
        assert!(
            report.contains(&format!("href=\"{href}\"")),
            "{href} not linked"
        );
        assert!(merged.join(&href).is_file(), "{href}");
    }

    // bad input: exit 1, the thing named, nothing written
    let refused = |out: &Path, shards: &[&Path], says: &[&str]| {
        let o = merge(out, shards);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        for s in says {
            assert!(err.contains(s), "`{s}` not in: {err}");
        }
        assert!(!out.join("campaign.json").exists() && !out.join("report.html").exists());
    };
    let bad = dir.path().join("bad");
    refused(&bad, &[s[0], s[2]], &["runs in no shard", "approach-2"]);
    let copy = dir.path().join("copy-of-0");
    std::fs::create_dir(&copy).unwrap();
    std::fs::copy(s[0].join("campaign.json"), copy.join("campaign.json")).unwrap();
    refused(
        &bad,
        &[s[0], s[1], s[2], &copy],
        &["approach-1 is in two shards", "copy-of-0"],
    );
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let mut rec = campaign_json(s[1]);
    rec["campaign_sha256"] = serde_json::json!("0000");
    std::fs::write(other.join("campaign.json"), rec.to_string()).unwrap();
    refused(
        &bad,
        &[s[0], &other, s[2]],
        &["shards of different campaign files", "other"],
    );
    let corrupt = dir.path().join("corrupt");
    std::fs::create_dir(&corrupt).unwrap();
    let text = std::fs::read_to_string(s[1].join("campaign.json")).unwrap();
    std::fs::write(corrupt.join("campaign.json"), &text[..text.len() / 2]).unwrap();
    refused(
        &bad,
        &[s[0], &corrupt, s[2]],
        &["corrupt/campaign.json", "not a campaign record"],
    );
    refused(
        &bad,
        &[s[0], &dir.path().join("nowhere")],
        &["nowhere", "not found"],
    );
    let before = std::fs::read(s[0].join("campaign.json")).unwrap();
    let o = merge(s[0], &[s[0], s[1], s[2]]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(1) && err.contains("is one of the shard folders"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(s[0].join("campaign.json")).unwrap(),
        before,
        "shard kept"
    );
}

#[test]
fn attached_to_a_running_node_two_runs_in_a_row_each_start_afresh() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = nav_e2e::Prefix::new("attach");
    // started together with the first run: the harness must wait for the node's command server
    let _node = nav_e2e::ChildGuard(
        Command::new(workspace_bin("nav-node"))
            .current_dir(repo())
            .args(["run", "--config", "deploy/config/nav-node.toml"])
            .env("NAV_IOX_PREFIX", prefix.as_str())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    for k in 0..2 {
        let out = dir.path().join(format!("run{k}"));
        let o = hil(
            &out,
            &[
                "--scenario",
                "fly-around",
                "--seed",
                "44",
                "--frames",
                "8",
                "--attach",
                "--iox-prefix",
                prefix.as_str(),
            ],
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "run {k}: {stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let m = metrics(&out);
        assert_eq!(m["frames"], 8, "run {k}");
        // a reset before each run: the second run's seq 0 is not a sequence regression
        assert_eq!(m["rejects"], 0, "run {k}: {m}");
    }
}

#[test]
fn the_fault_campaign_passes_and_accounts_for_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("faults");
    let o = hil(&out, &["--campaign", "deploy/campaigns/faults.toml"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for run in ["approach-51", "tumble-51", "retreat-51"] {
        let f: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(run).join("faults.json")).unwrap(),
        )
        .unwrap();
        // 150 frames, 9 not sent, one sent twice, one lost to the restart
        assert_eq!(
            (f["frames"].as_u64(), f["sent"].as_u64()),
            (Some(150), Some(142)),
            "{f}"
        );
        assert_eq!(f["answered"], 141, "{f}");
        assert_eq!(f["lost"], serde_json::json!([110]), "{f}");
        assert_eq!(f["dropped"].as_array().unwrap().len(), 9, "{f}");
        for k in ["answer_mismatches", "wrong_rejections", "health_mismatches"] {
            assert_eq!(f[k], serde_json::json!([]), "{run} {k}: {f}");
        }
        let rec = f["recovery_frames"].as_array().unwrap();
        assert_eq!(rec.len(), 6);
        assert!(
            rec.iter().all(|r| r.as_u64().is_some_and(|r| r <= 20)),
            "{f}"
        );
        // the node was started twice, and its log says so
        let log = std::fs::read_to_string(out.join(run).join("nav-node.log")).unwrap();
        assert_eq!(log.matches("nav-node ready").count(), 2, "{log}");
    }
    // a recovery bound no node can meet fails the run by criterion (exit 2), saying which
    let plan = dir.path().join("strict.toml");
    std::fs::write(
        &plan,
        "recover_within = 0\n[[fault]]\nkind = \"gap\"\nat = 10\ncount = 5\n",
    )
    .unwrap();
    let o = hil(
        &dir.path().join("strict"),
        &["--scenario", "approach", "--seed", "52", "--frames", "40"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let o = hil(
        &dir.path().join("strict"),
        &[
            "--scenario",
            "approach",
            "--seed",
            "52",
            "--frames",
            "40",
            "--faults",
            plan.to_str().unwrap(),
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(2), "{stdout}");
    assert!(stdout.contains("fault_recovery_frames"), "{stdout}");
}

#[test]
fn a_closed_stdout_does_not_stop_a_run_or_change_its_exit_code() {
    // `sim-feeder hil ... | head -1`: the summary goes nowhere; the evidence and the verdict
    // must not (println! would panic on the broken pipe and exit 101)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(["--quiet", "hil", "--scenario", "tumble", "--seed", "5"])
        .args(["--frames", "6", "--max-e-q-deg", "0.000001", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "a failed criterion, not a panic: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.join("report.html").is_file() && out.join("metrics.json").is_file());
}

#[test]
fn a_slice_of_the_robustness_campaign_has_a_row_per_profile_with_its_hazards() {
    // the committed robustness campaign with 20 frames a run instead of 100, and of its 60 runs
    // every 31st (shard 0/31): approach-201-nominal and tumble-202-harsh-light, two profiles.
    // Structure only: whether a profile changes the errors is the renderer's to show
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("deploy/campaigns/robustness.toml")).unwrap();
    assert_eq!(text.matches("frames = 100").count(), 5, "{text}");
    let campaign = dir.path().join("robustness.toml");
    std::fs::write(&campaign, text.replace("frames = 100", "frames = 20")).unwrap();
    let out = dir.path().join("robustness");
    let o = hil(
        &out,
        &[
            "--campaign",
            campaign.to_str().unwrap(),
            "--shard",
            "0/31",
            "--no-run-mcap",
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    // no bound but min_valid_poses = 0: every run that completes passes
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let runs = [
        ("approach-201-nominal", "nominal"),
        ("tumble-202-harsh-light", "harsh-light"),
    ];
    let rec = campaign_json(&out);
    assert_eq!(rec["runs"].as_array().unwrap().len(), 60);
    let outcomes = rec["outcomes"].as_array().unwrap();
    assert_eq!(outcomes.len(), 2, "{rec}");
    // the per-profile table comes after the summary, its hazards first
    let table = stdout
        .split_once("totals per scenario")
        .map(|(_, t)| t)
        .and_then(|t| t.split_once("per profile, frames pooled over its runs ("))
        .map(|(_, t)| t)
        .unwrap_or_else(|| panic!("no per-profile table after the summary:\n{stdout}"));
    assert!(
        table.contains(
            "e_q > 5 deg, e_t > 0.05 or the pose's NEES (covariance diagonal, 6 dof) > 22.5"
        ),
        "{table}"
    );
    let mut lines = table.lines().skip(1);
    let head: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    assert_eq!(
        head[..4],
        ["profile", "runs", "frames", "hazardous"],
        "{table}"
    );
    for ((run, profile), outcome) in runs.iter().zip(outcomes) {
        assert_eq!(outcome["name"], *run);
        assert_eq!(outcome["variation"], *profile, "{outcome}");
        // the hazards counted again from the run's poses.csv, frame by frame
        let poses = sim_feeder::score::read_poses_csv(&out.join(run).join("poses.csv")).unwrap();
        assert_eq!(poses.len(), 20, "{run}");
        let hazards = poses
            .iter()
            .filter(|r| sim_feeder::score::is_hazardous(r))
            .count();
        let valid = poses.iter().filter(|r| r.valid).count();
        assert_eq!(
            outcome["metrics"]["hazardous_frames"], hazards,
            "{run}: metrics.json"
        );
        let row: Vec<&str> = lines
            .next()
            .unwrap_or_else(|| panic!("no row for {profile}:\n{table}"))
            .split_whitespace()
            .collect();
        let hazards = hazards.to_string();
        let valid_pct = format!("{:.1}", 100.0 * valid as f64 / 20.0);
        assert_eq!(
            (row[0], row[1], row[2], row[3], row[8]),
            (*profile, "1", "20", hazards.as_str(), valid_pct.as_str()),
            "{table}"
        );
    }
    // the campaign report: the profiles near the top, the plot of error against claimed sigma
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let at = |s: &str| {
        html.find(s)
            .unwrap_or_else(|| panic!("`{s}` not in the campaign report"))
    };
    assert!(at("id=\"profiles\"") < at("Runs, worst first"));
    assert!(at("<th>hazardous</th>") < at("<th>e_q mean</th>"));
    for (_, profile) in runs {
        assert!(
            html.contains(&format!(
                "<td class=\"l\">{profile}</td><td>1</td><td>20</td>"
            )),
            "{profile}"
        );
    }
    assert!(html.contains("id=\"error-vs-sigma\"><svg") && html.contains("y = 3x"));
    assert!(!html.contains("<script") && !html.contains("<link"));
    // a run's own report says which profile rendered it and what its seed drew
    let run_html =
        std::fs::read_to_string(out.join("tumble-202-harsh-light").join("report.html")).unwrap();
    assert!(
        run_html.contains("variation profile harsh-light (built-in): ")
            && run_html.contains("light.sun_phase_deg "),
        "no variation note in the run's report"
    );
    let nominal_html =
        std::fs::read_to_string(out.join("approach-201-nominal").join("report.html")).unwrap();
    assert!(!nominal_html.contains("variation profile"));
}
