//! `sim-feeder hil`: one command replays a trajectory through the real node and says, with
//! evidence, whether navigation met its requirements (DESIGN §§10–11).
//!
//! A run: recording (rendered into the output folder, or given) → nav-node started with the
//! default config on a private iceoryx2 prefix (or attached) → wait for its health to say ready
//! → lockstep replay, every pose collected and matched to the truth by seq → `poses.csv`,
//! `metrics.json`, `report.html` (+ plots) → criteria → exit code. If the node dies or stops
//! answering, the harness says so (seq, last health), keeps what it collected, and fails; it
//! never hangs (every wait has a timeout).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nav_ipc::IpcConfig;
use nav_msgs::*;
use serde::{Deserialize, Serialize};

use crate::recording::Recording;
use crate::replay::{
    Pace, RecordingSource, ReplayHooks, ReplayOptions, ReplaySummary, replay_with,
};
use crate::report::{CriterionResult, write_report};
use crate::run::{PoseSource, RenderRun, SceneOptions};
use crate::score::{FrameRecord, Metrics, SpeedPlus, score, write_poses_csv};

/// Pass/fail criteria; `None` is not checked.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// Largest mean e_t.
    pub max_e_t: Option<f64>,
    /// Largest mean orientation error, degrees.
    pub max_e_q_deg: Option<f64>,
    /// Largest SPEED score.
    pub max_speed_score: Option<f64>,
    /// Largest translation RMSE, m.
    pub max_rmse_m: Option<f64>,
    /// Smallest fraction of valid poses.
    pub min_valid_fraction: Option<f64>,
    /// Largest p99 latency, µs.
    pub max_p99_us: Option<f64>,
    /// Largest number of deadline misses.
    pub max_deadline_misses: Option<u64>,
}

impl Criteria {
    /// `other`'s criteria where set, else ours.
    pub fn overridden_by(&self, other: &Criteria) -> Criteria {
        Criteria {
            max_e_t: other.max_e_t.or(self.max_e_t),
            max_e_q_deg: other.max_e_q_deg.or(self.max_e_q_deg),
            max_speed_score: other.max_speed_score.or(self.max_speed_score),
            max_rmse_m: other.max_rmse_m.or(self.max_rmse_m),
            min_valid_fraction: other.min_valid_fraction.or(self.min_valid_fraction),
            max_p99_us: other.max_p99_us.or(self.max_p99_us),
            max_deadline_misses: other.max_deadline_misses.or(self.max_deadline_misses),
        }
    }

    /// Checks `m`; one result per criterion set. Pose scores of a run without a single valid
    /// pose are undefined (NaN) and fail.
    pub fn evaluate(&self, m: &Metrics) -> Vec<CriterionResult> {
        let mut out = Vec::new();
        let mut max = |name: &str, limit: Option<f64>, value: f64| {
            if let Some(limit) = limit {
                out.push(CriterionResult {
                    name: name.into(),
                    limit,
                    value,
                    pass: value <= limit,
                });
            }
        };
        let pose = |v: f64| if m.valid_frames == 0 { f64::NAN } else { v };
        max("max_e_t", self.max_e_t, pose(m.e_t_mean));
        max("max_e_q_deg", self.max_e_q_deg, pose(m.e_q_mean_deg));
        max("max_speed_score", self.max_speed_score, pose(m.speed_score));
        max("max_rmse_m", self.max_rmse_m, pose(m.rmse_m));
        max("max_p99_us", self.max_p99_us, m.latency_us.p99);
        max(
            "max_deadline_misses",
            self.max_deadline_misses.map(|v| v as f64),
            m.deadline_misses as f64,
        );
        if let Some(limit) = self.min_valid_fraction {
            out.push(CriterionResult {
                name: "min_valid_fraction".into(),
                limit,
                value: m.valid_fraction,
                pass: m.valid_fraction >= limit,
            });
        }
        out
    }
}

/// How the harness reaches the node.
#[derive(Debug, Clone)]
pub enum NodeLaunch {
    /// Start `bin run --config config` on a private prefix; stop it at the end.
    Spawn {
        /// nav-node executable.
        bin: PathBuf,
        /// Configuration.
        config: PathBuf,
    },
    /// Use a node already running on the configured prefix (reset it first).
    Attach,
}

/// One HIL run.
#[derive(Debug, Clone)]
pub struct HilRun {
    /// Name (report title, campaign row).
    pub name: String,
    /// Poses: a scenario, a trajectory, or a recording.
    pub source: HilSource,
    /// Scene overrides for rendering.
    pub scene: SceneOptions,
    /// Output folder.
    pub out: PathBuf,
}

/// Where the frames come from.
#[derive(Debug, Clone)]
pub enum HilSource {
    /// Rendered from a scenario or trajectory into `out/recording.mcap`.
    Render(PoseSource),
    /// An existing recording.
    Recording(PathBuf),
}

/// Settings shared by the runs of a campaign.
#[derive(Debug, Clone)]
pub struct HilSettings {
    /// Node.
    pub node: NodeLaunch,
    /// iceoryx2 (a private prefix per run when spawning, unless one is given).
    pub ipc: IpcConfig,
    /// Criteria.
    pub criteria: Criteria,
    /// SPEED+ thresholds.
    pub speedplus: SpeedPlus,
    /// Longest wait for the node to be ready.
    pub ready_timeout: Duration,
    /// Longest wait for one pose.
    pub pose_timeout: Duration,
    /// No progress output.
    pub quiet: bool,
    /// Render threads.
    pub threads: usize,
}

/// Outcome of a run.
#[derive(Debug, Clone, Serialize)]
pub struct HilOutcome {
    /// Run name.
    pub name: String,
    /// Scores (of what was collected).
    pub metrics: Metrics,
    /// Criteria results.
    pub criteria: Vec<CriterionResult>,
    /// Every criterion held and nothing failed.
    pub pass: bool,
    /// What went wrong, when something did (node died, timeout, …).
    pub error: Option<String>,
    /// Output folder.
    pub out: PathBuf,
}

struct NodeProcess {
    child: Child,
    log: PathBuf,
}

impl NodeProcess {
    #[allow(unsafe_code)] // kill(2)
    fn stop(mut self) -> Option<std::process::ExitStatus> {
        // SAFETY: kill(2) on our own child's pid (SIGINT: the node stops cleanly)
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        self.child.wait().ok()
    }

    fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(5)..].join(" | ")
    }
}

struct Hooks<'a> {
    poses: BTreeMap<u64, PoseEstimate>,
    node: Option<&'a mut NodeProcess>,
}

impl ReplayHooks for Hooks<'_> {
    fn on_pose(&mut self, pose: &PoseEstimate) {
        self.poses.insert(pose.seq, *pose);
    }

    fn check_peer(&mut self) -> Result<(), String> {
        if let Some(n) = self.node.as_mut()
            && let Ok(Some(status)) = n.child.try_wait()
        {
            return Err(format!(
                "nav-node exited ({status}); its log ends: {}",
                n.log_tail()
            ));
        }
        Ok(())
    }
}

fn health_subscriber(
    node: &iceoryx2::node::Node<nav_ipc::Ipc>,
) -> Result<nav_ipc::HealthSubscriber, nav_ipc::IpcError> {
    nav_ipc::health(node)?
        .subscriber_builder()
        .create()
        .map_err(nav_ipc::port_err(NAV_HEALTH_SERVICE, "subscriber"))
}

fn latest_health(sub: &nav_ipc::HealthSubscriber, last: &mut Option<NodeHealth>) {
    while let Ok(Some(s)) = sub.receive() {
        *last = Some(*s.payload());
    }
}

fn describe(h: &Option<NodeHealth>) -> String {
    match h {
        None => "no health received".into(),
        Some(h) => format!(
            "last health: mode {}, frames in {}, poses out {}, rejected {}, seq {}",
            h.mode, h.frames_in, h.poses_out, h.frames_rejected, h.last_seq
        ),
    }
}

fn reset_attached(
    node: &iceoryx2::node::Node<nav_ipc::Ipc>,
    timeout: Duration,
) -> Result<NodeHealth, String> {
    use iceoryx2::service::port_factory::PortFactory;
    let service = nav_ipc::command(node).map_err(|e| format!("{:#}", anyhow::Error::from(e)))?;
    let client = service
        .client_builder()
        .create()
        .map_err(|e| format!("{NAV_COMMAND_SERVICE}: cannot create a client: {e}"))?;
    let notifier = nav_ipc::notifier(node, NAV_COMMAND_SERVICE).ok();
    let start = Instant::now();
    // A request reaches only the servers connected when it is sent: wait for the node's server
    // (a node started just now may still be loading its models), and ask again every second in
    // case the node restarted in between.
    let mut pending = None;
    let mut sent_at = start;
    let mut request_id = 0u64;
    while start.elapsed() < timeout {
        let stale = pending.is_none() || sent_at.elapsed() > Duration::from_secs(1);
        if stale && service.dynamic_config().number_of_servers() > 0 {
            request_id += 1;
            pending = Some(
                client
                    .send_copy(CommandRequest {
                        layout_version: NAV_LAYOUT_VERSION,
                        command: NAV_COMMAND_RESET,
                        request_id,
                    })
                    .map_err(|e| format!("{NAV_COMMAND_SERVICE}: cannot send the reset: {e}"))?,
            );
            sent_at = Instant::now();
            if let Some(n) = &notifier {
                let _ = n.notify();
            }
        }
        if let Some(Ok(Some(r))) = pending.as_ref().map(|p| p.receive()) {
            return Ok(r.payload().health);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Err(format!(
        "no node answered the reset command on {NAV_COMMAND_SERVICE} within {:.0} s",
        timeout.as_secs_f64()
    ))
}

/// Runs one HIL run; errors only for set-up problems the caller must see (bad input, no output
/// folder). A node failure during the run is reported in the outcome, with what was collected.
pub fn run_hil(run: &HilRun, s: &HilSettings) -> anyhow::Result<HilOutcome> {
    use anyhow::Context;
    std::fs::create_dir_all(&run.out)
        .with_context(|| format!("output folder {}", run.out.display()))?;
    let recording_path = match &run.source {
        HilSource::Recording(p) => p.clone(),
        HilSource::Render(src) => {
            let path = run.out.join("recording.mcap");
            let r = RenderRun::new(src, &run.scene)?;
            r.render_to_recording(&path, true, s.threads, s.quiet)?;
            path
        }
    };
    let rec = Recording::open(&recording_path)?;
    let mut ipc = s.ipc.clone();
    let mut process = match &s.node {
        NodeLaunch::Attach => None,
        NodeLaunch::Spawn { bin, config } => {
            if ipc.prefix.is_none() {
                ipc.prefix = Some(format!("nav_hil_{}_{}", std::process::id(), run_counter()));
            }
            let log = run.out.join("nav-node.log");
            let child = Command::new(bin)
                .args(["run", "--config"])
                .arg(config)
                .env("NAV_IOX_PREFIX", ipc.prefix.as_deref().unwrap_or_default())
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(&log).with_context(|| format!("{}", log.display()))?)
                .spawn()
                .with_context(|| {
                    format!(
                        "starting {} (build it: cargo build --release -p nav-node)",
                        bin.display()
                    )
                })?;
            Some(NodeProcess { child, log })
        }
    };
    let node = ipc.node("sim-feeder-hil")?;
    let health_sub = health_subscriber(&node)?;
    let mut last_health = None;
    let mut error = None;
    // wait for READY (or, attached, reset the node to ACQUIRING)
    let ready = match &mut process {
        Some(p) => {
            let start = Instant::now();
            loop {
                latest_health(&health_sub, &mut last_health);
                if last_health.is_some_and(|h| h.flags & NAV_HEALTH_FLAG_READY != 0) {
                    break true;
                }
                if let Ok(Some(st)) = p.child.try_wait() {
                    error = Some(format!(
                        "nav-node exited before it was ready ({st}); its log ends: {}",
                        p.log_tail()
                    ));
                    break false;
                }
                if start.elapsed() > s.ready_timeout {
                    error = Some(format!(
                        "nav-node not ready after {:.0} s; {}",
                        s.ready_timeout.as_secs_f64(),
                        describe(&last_health)
                    ));
                    break false;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        None => match reset_attached(&node, s.ready_timeout) {
            Ok(h) => {
                last_health = Some(h);
                true
            }
            Err(e) => {
                error = Some(e);
                false
            }
        },
    };
    let deadline_misses_before = last_health.map_or(0, |h| h.deadline_misses);
    let mut hooks = Hooks {
        poses: BTreeMap::new(),
        node: process.as_mut(),
    };
    let mut summary: Option<ReplaySummary> = None;
    if ready {
        let opts = ReplayOptions {
            pace: Pace::Lockstep,
            ipc: ipc.clone(),
            pose_timeout: s.pose_timeout,
            wait_for_subscriber: s.ready_timeout,
            max_frames: None,
            quiet: s.quiet,
        };
        let mut source = RecordingSource::new(&rec)?;
        match replay_with(&mut source, &opts, &mut hooks) {
            Ok(sum) => {
                if sum.interrupted {
                    error = Some(format!("interrupted after {} frames", sum.frames));
                }
                summary = Some(sum);
            }
            Err(e) => error = Some(format!("{e}")),
        }
    }
    let poses = std::mem::take(&mut hooks.poses);
    drop(hooks);
    // the node's final health (deadline misses live there)
    std::thread::sleep(Duration::from_millis(50));
    latest_health(&health_sub, &mut last_health);
    if let Some(e) = error.as_mut() {
        e.push_str(&format!("; {}", describe(&last_health)));
    }
    if let Some(p) = process {
        let log = p.log.clone();
        match p.stop() {
            Some(st) if !st.success() && error.is_none() => {
                error = Some(format!("nav-node exited with {st} (log {})", log.display()));
            }
            _ => {}
        }
    }
    // match poses to the truth by seq
    let mut records = Vec::with_capacity(poses.len());
    for f in rec.frames()? {
        let f = f?;
        let Some(p) = poses.get(&f.index) else {
            continue;
        };
        let Some(truth) = f.truth else {
            anyhow::bail!(
                "recording {} has no truth for frame {} (needed for scoring)",
                recording_path.display(),
                f.index
            )
        };
        let tq = truth.wxyz();
        records.push(FrameRecord {
            seq: p.seq,
            t_ns: p.t_ns,
            mode: p.mode,
            valid: p.flags & NAV_POSE_FLAG_VALID != 0,
            est_t: p.t,
            est_q: p.q,
            true_t: [
                truth.translation.x,
                truth.translation.y,
                truth.translation.z,
            ],
            true_q: tq,
            latency_us: p.latency_us[NAV_STAGE_TOTAL],
            rejected: p.reject_reason != NAV_REJECT_NONE,
            recomputes: p.recompute_count,
        });
    }
    let mut metrics = score(&records, s.speedplus, crate::score::RANGE_BIN_M);
    metrics.deadline_misses = last_health.map_or(0, |h| {
        h.deadline_misses.saturating_sub(deadline_misses_before)
    });
    let missing = rec.frame_count().saturating_sub(records.len() as u64);
    if missing > 0 && error.is_none() {
        error = Some(format!(
            "{missing} of {} frames got no pose",
            rec.frame_count()
        ));
    }
    let criteria = s.criteria.evaluate(&metrics);
    let pass = error.is_none() && criteria.iter().all(|c| c.pass);
    write_poses_csv(&run.out.join("poses.csv"), &records)?;
    std::fs::write(
        run.out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)? + "\n",
    )?;
    let mut notes = vec![format!(
        "recording {} ({} frames, {} `{}` seed {}, {} background); {} poses collected",
        recording_path.display(),
        rec.frame_count(),
        rec.info().source,
        rec.info().scenario,
        rec.info().seed,
        rec.info().background,
        records.len()
    )];
    if let Some(sum) = &summary {
        notes.push(format!(
            "lockstep replay: {} frames in {:.2} s",
            sum.frames, sum.elapsed_s
        ));
    }
    if let Some(e) = &error {
        notes.push(format!("ERROR: {e}"));
    }
    write_report(
        &run.out,
        &format!("HIL run {}", run.name),
        &records,
        &metrics,
        &criteria,
        &notes,
    )?;
    Ok(HilOutcome {
        name: run.name.clone(),
        metrics,
        criteria,
        pass,
        error,
        out: run.out.clone(),
    })
}

fn run_counter() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// A campaign file: runs (scenarios × seeds, trajectories, recordings) and shared criteria.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// Criteria for every run (flags override them).
    #[serde(default)]
    pub criteria: Criteria,
    /// Run groups.
    #[serde(default, rename = "run")]
    pub runs: Vec<CampaignEntry>,
}

/// One `[[run]]` of a campaign.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignEntry {
    /// Scenario name.
    pub scenario: Option<String>,
    /// Seeds of the scenario.
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// Trajectory CSV (relative to the campaign file).
    pub trajectory: Option<PathBuf>,
    /// Recording (relative to the campaign file).
    pub recording: Option<PathBuf>,
    /// Frames to render.
    pub frames: Option<usize>,
}

/// The name of a run from a file: its stem, or `fallback` for a path without one.
pub fn run_name(path: &Path, fallback: &str) -> String {
    path.file_stem()
        .map_or_else(|| fallback.to_owned(), |s| s.to_string_lossy().into_owned())
}

/// Expands a campaign into runs under `out`, then keeps shard `index` of `count`.
pub fn campaign_runs(
    path: &Path,
    file: &CampaignFile,
    out: &Path,
    shard: (usize, usize),
) -> anyhow::Result<Vec<HilRun>> {
    let base = path.parent().unwrap_or(Path::new("."));
    let mut runs = Vec::new();
    for (k, e) in file.runs.iter().enumerate() {
        let which = [
            e.scenario.is_some(),
            e.trajectory.is_some(),
            e.recording.is_some(),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        anyhow::ensure!(
            which == 1,
            "campaign {}: run {} needs exactly one of scenario, trajectory, recording",
            path.display(),
            k + 1
        );
        let mut group: Vec<(String, HilSource)> = Vec::new();
        if let Some(name) = &e.scenario {
            let kind = crate::scenario::ScenarioKind::from_name(name).ok_or_else(|| {
                anyhow::anyhow!(
                    "campaign {}: run {}: unknown scenario `{name}`",
                    path.display(),
                    k + 1
                )
            })?;
            anyhow::ensure!(
                !e.seeds.is_empty(),
                "campaign {}: run {}: scenario `{name}` needs seeds",
                path.display(),
                k + 1
            );
            for &seed in &e.seeds {
                let source = HilSource::Render(PoseSource::Scenario {
                    kind,
                    seed,
                    frames: e.frames,
                    rate_hz: crate::scenario::DEFAULT_RATE_HZ,
                });
                group.push((format!("{name}-{seed}"), source));
            }
        } else if let Some(t) = &e.trajectory {
            let p = base.join(t);
            let source = HilSource::Render(PoseSource::Trajectory {
                path: p.clone(),
                frames: e.frames,
                seed: 0,
            });
            group.push((run_name(&p, "trajectory"), source));
        } else if let Some(r) = &e.recording {
            let p = base.join(r);
            group.push((run_name(&p, "recording"), HilSource::Recording(p)));
        }
        for (mut name, source) in group {
            // two files with one stem (or a run listed twice) must not share an output folder
            if runs.iter().any(|r: &HilRun| r.name == name) {
                name = format!("{name}-{}", runs.len() + 1);
            }
            runs.push(HilRun {
                out: out.join(&name),
                name,
                source,
                scene: SceneOptions::default(),
            });
        }
    }
    let (i, n) = shard;
    Ok(runs
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i)
        .map(|(_, r)| r)
        .collect())
}

/// The campaign summary table: a row per run, totals per scenario.
pub fn summary_table(outcomes: &[HilOutcome]) -> String {
    let mut s = format!(
        "{:<24} {:>6} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}  {}\n",
        "run", "frames", "valid%", "e_t", "e_q deg", "SPEED", "RMSE mm", "p99 us", "result"
    );
    let row = |name: &str, m: &Metrics, result: &str| {
        format!(
            "{:<24} {:>6} {:>7.1} {:>9.5} {:>9.3} {:>9.5} {:>9.2} {:>9.0}  {}\n",
            name,
            m.frames,
            100.0 * m.valid_fraction,
            m.e_t_mean,
            m.e_q_mean_deg,
            m.speed_score,
            1000.0 * m.rmse_m,
            m.latency_us.p99,
            result
        )
    };
    for o in outcomes {
        let mut result = if o.pass {
            "PASS".to_string()
        } else {
            "FAIL".to_string()
        };
        for c in o.criteria.iter().filter(|c| !c.pass) {
            result.push_str(&format!(" {} {:.5} > {}", c.name, c.value, c.limit));
        }
        if let Some(e) = &o.error {
            result.push_str(&format!(" ({e})"));
        }
        s += &row(&o.name, &o.metrics, &result);
    }
    // totals per scenario: frame-weighted means of the per-run scores
    let mut groups: BTreeMap<String, Vec<&HilOutcome>> = BTreeMap::new();
    for o in outcomes {
        let scen = o
            .name
            .rsplit_once('-')
            .map_or(o.name.as_str(), |(a, _)| a)
            .to_string();
        groups.entry(scen).or_default().push(o);
    }
    if outcomes.len() > 1 {
        s += "totals per scenario (frame-weighted):\n";
        for (name, os) in groups {
            let frames: u64 = os.iter().map(|o| o.metrics.valid_frames).sum();
            let w = |f: fn(&Metrics) -> f64| {
                if frames == 0 {
                    0.0
                } else {
                    os.iter()
                        .map(|o| f(&o.metrics) * o.metrics.valid_frames as f64)
                        .sum::<f64>()
                        / frames as f64
                }
            };
            let passed = os.iter().filter(|o| o.pass).count();
            s += &format!(
                "{:<24} {:>6} {:>7.1} {:>9.5} {:>9.3} {:>9.5} {:>9.2} {:>9}  {passed}/{} pass\n",
                name,
                os.iter().map(|o| o.metrics.frames).sum::<u64>(),
                100.0 * w(|m| m.valid_fraction),
                w(|m| m.e_t_mean),
                w(|m| m.e_q_mean_deg),
                w(|m| m.speed_score),
                1000.0 * w(|m| m.rmse_m),
                "",
                os.len()
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn campaign_runs_get_one_output_folder_each() {
        let file: CampaignFile = toml::from_str(
            "[[run]]\nscenario = \"tumble\"\nseeds = [3, 4]\n\n\
             [[run]]\ntrajectory = \"a/pass.csv\"\n\n[[run]]\ntrajectory = \"b/pass.csv\"\n",
        )
        .unwrap();
        let runs = campaign_runs(
            Path::new("/c/campaign.toml"),
            &file,
            Path::new("/out"),
            (0, 1),
        )
        .unwrap();
        let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["tumble-3", "tumble-4", "pass", "pass-4"]);
        let mut outs: Vec<_> = runs.iter().map(|r| r.out.clone()).collect();
        outs.dedup();
        assert_eq!(outs.len(), 4, "no two runs write into one folder");
        // shards split the same list
        let odd = campaign_runs(
            Path::new("/c/campaign.toml"),
            &file,
            Path::new("/out"),
            (1, 2),
        )
        .unwrap();
        assert_eq!(
            odd.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(),
            ["tumble-4", "pass-4"]
        );
    }

    #[test]
    fn a_campaign_entry_with_two_sources_or_an_unknown_scenario_is_named() {
        let both: CampaignFile =
            toml::from_str("[[run]]\nscenario = \"tumble\"\nseeds = [1]\nrecording = \"x.mcap\"\n")
                .unwrap();
        let e = campaign_runs(Path::new("c.toml"), &both, Path::new("o"), (0, 1))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.toml") && e.contains("run 1") && e.contains("exactly one"),
            "{e}"
        );
        let unknown: CampaignFile =
            toml::from_str("[[run]]\nscenario = \"spiral\"\nseeds = [1]\n").unwrap();
        let e = campaign_runs(Path::new("c.toml"), &unknown, Path::new("o"), (0, 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown scenario `spiral`"), "{e}");
    }
}
