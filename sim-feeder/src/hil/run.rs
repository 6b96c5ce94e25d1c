//! One HIL run, step by step: recording → node → lockstep replay → poses matched to the truth →
//! scores → files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use nav_ipc::IpcConfig;
use nav_msgs::*;

use super::faults::{FaultLog, FaultReport, FaultySource};
use super::node::{
    NodeProcess, describe, health_subscriber, latest_health, private_prefix, reset_attached, status,
};
use super::report::write_report;
use super::run_mcap::{RUN_MCAP, TimedHealth, write_run_mcap};
use super::{HilOutcome, HilRun, HilSettings, HilSource, HilView, NodeLaunch};
use crate::recording::Recording;
use crate::recording::source::{FrameSource, FrameStamp};
use crate::replay::{
    Pace, RecordingSource, ReplayHooks, ReplayOptions, ReplaySummary, replay_with,
};
use crate::run::RenderRun;
use crate::score::{FrameRecord, RANGE_BIN_M, score, write_poses_csv};
use crate::view::{ViewOptions, ViewThread};
use nav_ipc::HealthSubscriber;

/// How the error of an interrupted run starts ([`HilOutcome::interrupted`]).
const INTERRUPTED: &str = "interrupted by a signal";

/// Runs one HIL run; errors only for set-up problems the caller must see (bad input, no output
/// folder). A node failure during the run is reported in the outcome, with what was collected.
pub fn run_hil(run: &HilRun, s: &HilSettings) -> anyhow::Result<HilOutcome> {
    let recording_path = prepare_recording(run, s)?;
    let rec = Recording::open(&recording_path)?;
    if let Some(plan) = &s.faults {
        plan.fits(rec.frame_count())
            .map_err(|e| anyhow::anyhow!("run {}: {e}", run.name))?;
        if matches!(s.node, NodeLaunch::Attach) && !plan.restarts().is_empty() {
            anyhow::bail!(
                "run {}: a restart fault needs a node the harness starts (not --attach)",
                run.name
            );
        }
    }
    let collected = drive_node(run, s, &rec)?;
    let records = match_truth(&rec, &recording_path, &collected.poses)?;
    // range bins that fit the recording's envelope (0.2 m for the built-in one)
    let bin_m = crate::envelope::Envelope::from_metadata(&rec.info().extra)
        .map_or(RANGE_BIN_M, |e| e.range_bin_m());
    let mut metrics = score(&records, s.speedplus, bin_m);
    metrics.deadline_misses = collected.last_health.map_or(0, |h| {
        h.deadline_misses
            .saturating_sub(collected.deadline_misses_before)
    });
    let mut error = collected.error;
    let missing = rec.frame_count().saturating_sub(records.len() as u64);
    // in a fault run, frames without a pose are the plan's and the fault criteria account for
    // every one of them
    if missing > 0 && error.is_none() && s.faults.is_none() {
        error = Some(format!(
            "{missing} of {} frames got no pose",
            rec.frame_count()
        ));
    }
    let mut criteria = s.criteria.evaluate(&metrics);
    let mut fault_note = None;
    if let (Some(plan), Some(log)) = (&s.faults, &collected.fault_log) {
        let report = FaultReport::new(plan, rec.frame_count(), log, collected.last_health.as_ref());
        criteria.extend(report.criteria());
        std::fs::write(
            run.out.join("faults.json"),
            serde_json::to_string_pretty(&report)? + "\n",
        )?;
        fault_note = Some(format!(
            "faults: {} injected; {} sends, {} answers, {} frames dropped on purpose, {} lost to restarts (counted); recovery to TRACKING after each: {:?} frames (faults.json)",
            plan.faults.len(),
            report.sent,
            report.answered,
            report.dropped.len(),
            report.lost.len(),
            report.recovery_frames
        ));
    }
    let pass = error.is_none() && criteria.iter().all(|c| c.pass);
    write_poses_csv(&run.out.join("poses.csv"), &records)?;
    if s.run_mcap {
        let mut health = collected.health;
        health.extend(collected.last_health.map(|h| (u64::MAX, h)));
        write_run_mcap(
            &run.out.join(RUN_MCAP),
            &run.name,
            &rec,
            &collected.poses,
            &health,
        )?;
    }
    std::fs::write(
        run.out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)? + "\n",
    )?;
    let mut notes = notes(
        &rec,
        &recording_path,
        records.len(),
        collected.summary.as_ref(),
        error.as_deref(),
    );
    notes.extend(refinement_note(&collected.poses));
    notes.extend(fault_note);
    write_report(
        &run.out,
        &format!("HIL run {}", run.name),
        &records,
        &metrics,
        &criteria,
        &notes,
        pass,
        Some(&rec),
    )?;
    Ok(HilOutcome {
        name: run.name.clone(),
        // a recording is replayed as it is: only a rendered run has a profile
        variation: match run.source {
            HilSource::Render(_) => run.scene.variation.as_ref().map(|p| p.name.clone()),
            HilSource::Recording(_) => None,
        },
        metrics,
        criteria,
        pass,
        interrupted: error.as_deref().is_some_and(|e| e.starts_with(INTERRUPTED)),
        error,
        out: run.out.clone(),
    })
}

/// Makes the output folder and returns the recording to replay, rendering it there if needed.
fn prepare_recording(run: &HilRun, s: &HilSettings) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(&run.out)
        .with_context(|| format!("output folder {}", run.out.display()))?;
    Ok(match &run.source {
        HilSource::Recording(p) => p.clone(),
        HilSource::Render(src) => {
            let path = run.out.join("recording.mcap");
            let r = RenderRun::new(src, &run.scene)?;
            r.render_to_recording(&path, true, s.threads, s.quiet)?;
            path
        }
    })
}

/// What a run through the node collected.
struct Collected {
    /// Poses by seq.
    poses: BTreeMap<u64, PoseEstimate>,
    /// The replay's summary, when it ran to its end.
    summary: Option<ReplaySummary>,
    /// The node's newest health at the end.
    last_health: Option<NodeHealth>,
    /// The node's deadline misses before the first frame.
    deadline_misses_before: u64,
    /// What went wrong, with the last health.
    error: Option<String>,
    /// A fault run's sends and answers.
    fault_log: Option<FaultLog>,
    /// The node's health messages during the run, each with the exposure time of the last
    /// frame sent before it (0: before the first).
    health: Vec<TimedHealth>,
}

/// Starts (or resets) the node, waits for it, replays `rec` in lockstep and stops the node;
/// then removes what iceoryx2 left under the private prefix of a node it started.
fn drive_node(run: &HilRun, s: &HilSettings, rec: &Recording) -> anyhow::Result<Collected> {
    let mut ipc = s.ipc.clone();
    let process = start_node(run, &s.node, &mut ipc)?;
    let private = process.is_some() && s.ipc.prefix.is_none();
    let collected = drive_started(s, rec, &ipc, process);
    if private {
        ipc.remove_leftovers();
    }
    collected
}

/// [`drive_node`] once the node is started: every iceoryx2 port is closed on return.
fn drive_started(
    s: &HilSettings,
    rec: &Recording,
    ipc: &IpcConfig,
    mut process: Option<NodeProcess>,
) -> anyhow::Result<Collected> {
    let node = ipc.node("sim-feeder-hil")?;
    let health_sub = health_subscriber(&node)?;
    let mut last_health = None;
    // wait for READY (or, attached, reset the node to ACQUIRING)
    let ready = match &mut process {
        Some(p) => p.wait_ready(&health_sub, s.ready_timeout, &mut last_health),
        None => reset_attached(&node, s.ready_timeout).map(|h| last_health = Some(h)),
    };
    let deadline_misses_before = last_health.map_or(0, |h| h.deadline_misses);
    let mut health: Vec<TimedHealth> = last_health.iter().map(|h| (0, *h)).collect();
    let view = match (&ready, &s.view) {
        (Ok(()), Some(v)) => start_view(v, ipc, s),
        _ => None,
    };
    let (poses, summary, mut error, fault_log) = match ready {
        Ok(()) => lockstep(rec, ipc, s, process.as_mut(), &health_sub, &mut health)?,
        Err(e) => (BTreeMap::new(), None, Some(e), None),
    };
    if let Some(v) = view {
        match v.stop() {
            Ok(stats) => eprintln!("hil: view: {stats}"),
            Err(e) => eprintln!("hil: view: {e:#}"),
        }
    }
    // the node's final health (deadline misses live there): the newest the replay took from the
    // subscriber for the timeline, or a newer one
    if let Some((_, h)) = health.last() {
        last_health = Some(*h);
    }
    std::thread::sleep(Duration::from_millis(50));
    latest_health(&health_sub, &mut last_health);
    if error.is_none() {
        // the periodic health may be a period old (a second by default), and a run can be
        // shorter than that (200 frames in lockstep take about one): its counts, deadline
        // misses and the fault log's among them, come from the node's answer, which is current
        last_health = status(&node, Duration::from_secs(2)).or(last_health);
    }
    if let Some(e) = error.as_mut() {
        // the periodic health may be a second old: ask the node (when it still answers)
        if let Some(h) = status(&node, Duration::from_millis(500)) {
            last_health = Some(h);
        }
        e.push_str(&format!("; {}", describe(&last_health)));
    }
    if let Some(p) = process
        && let Err(e) = p.stop()
        && error.is_none()
    {
        error = Some(e);
    }
    Ok(Collected {
        poses,
        summary,
        last_health,
        deadline_misses_before,
        error,
        fault_log,
        health,
    })
}

/// Starts the live view on the run's prefix and waits for a client as asked; `None` (and a
/// warning: the view never fails a run) when it cannot start.
fn start_view(v: &HilView, ipc: &IpcConfig, s: &HilSettings) -> Option<ViewThread> {
    let opts = ViewOptions {
        ipc: ipc.clone(),
        rate_hz: v.rate_hz,
        wait_for_node: s.ready_timeout,
        report_every: None,
    };
    match ViewThread::start(v.server.clone(), opts) {
        Ok(t) => {
            if !v.wait_for_client.is_zero() && !v.server.wait_for_client(v.wait_for_client) {
                eprintln!(
                    "hil: view: no client subscribed within {:.1} s; replaying anyway",
                    v.wait_for_client.as_secs_f64()
                );
            }
            Some(t)
        }
        Err(e) => {
            eprintln!(
                "hil: view: {:#}; running without it",
                anyhow::Error::from(e)
            );
            None
        }
    }
}

/// Spawns the node on a private prefix (unless `ipc` names one); `None` when attaching.
fn start_node(
    run: &HilRun,
    launch: &NodeLaunch,
    ipc: &mut IpcConfig,
) -> anyhow::Result<Option<NodeProcess>> {
    match launch {
        NodeLaunch::Attach => Ok(None),
        NodeLaunch::Spawn { bin, config } => {
            let prefix = ipc.prefix.get_or_insert_with(private_prefix);
            let log = run.out.join("nav-node.log");
            NodeProcess::spawn(bin, config, prefix, log).map(Some)
        }
    }
}

/// Collects the poses and watches the node process while a lockstep replay runs; in a fault
/// run, also every send and answer, and the restarts.
struct Hooks<'a> {
    poses: BTreeMap<u64, PoseEstimate>,
    node: Option<&'a mut NodeProcess>,
    /// The node's health as it comes (for `run.mcap`), tagged with the time of the last frame
    /// sent.
    health_sub: &'a HealthSubscriber,
    health: &'a mut Vec<TimedHealth>,
    last_sent_t_ns: u64,
    /// Fault runs: the frames after which the node is restarted, the log, the health
    /// subscriber to see it ready again, and how long to wait for that.
    faults: Option<FaultHooks<'a>>,
}

struct FaultHooks<'a> {
    restarts: std::collections::BTreeSet<u64>,
    log: FaultLog,
    health: &'a HealthSubscriber,
    ready_timeout: Duration,
}

impl Hooks<'_> {
    fn drain_health(&mut self) {
        while let Ok(Some(s)) = self.health_sub.receive() {
            self.health.push((self.last_sent_t_ns, *s.payload()));
        }
    }
}

impl ReplayHooks for Hooks<'_> {
    fn on_pose(&mut self, pose: &PoseEstimate) {
        // a repeated frame's second answer is the rejection; the first is the one scored
        self.poses.entry(pose.seq).or_insert(*pose);
        self.drain_health();
        if let Some(f) = self.faults.as_mut() {
            f.log.answers.push(*pose);
            f.log.answered_since_start += 1;
        }
    }

    fn check_peer(&mut self) -> Result<(), String> {
        self.drain_health();
        match self.node.as_mut() {
            Some(n) => n.check_running(),
            None => Ok(()),
        }
    }

    fn after_send(&mut self, stamp: FrameStamp) -> Result<bool, String> {
        self.last_sent_t_ns = stamp.t_ns;
        self.drain_health();
        let Some(f) = self.faults.as_mut() else {
            return Ok(true);
        };
        f.log.sent.push(stamp.seq);
        f.log.sent_since_start += 1;
        if !f.restarts.remove(&stamp.seq) {
            return Ok(true);
        }
        let node = self
            .node
            .as_mut()
            .ok_or("a restart fault needs a node the harness starts (not --attach)")?;
        node.kill_and_restart(f.health, f.ready_timeout)
            .map_err(|e| format!("restarting the node after frame seq {}: {e}", stamp.seq))?;
        // the frame went to the node that was killed: lost, and counted
        f.log.lost.insert(stamp.seq);
        f.log.sent_since_start = 0;
        f.log.answered_since_start = 0;
        Ok(false)
    }
}

type LockstepResult = (
    BTreeMap<u64, PoseEstimate>,
    Option<ReplaySummary>,
    Option<String>,
    Option<FaultLog>,
);

/// Replays `rec` in lockstep (with the settings' faults, if any): the poses, the summary, what
/// went wrong, and the fault log.
fn lockstep(
    rec: &Recording,
    ipc: &IpcConfig,
    s: &HilSettings,
    process: Option<&mut NodeProcess>,
    health: &HealthSubscriber,
    timeline: &mut Vec<TimedHealth>,
) -> anyhow::Result<LockstepResult> {
    let mut hooks = Hooks {
        poses: BTreeMap::new(),
        node: process,
        health_sub: health,
        health: timeline,
        last_sent_t_ns: 0,
        faults: s.faults.as_ref().map(|plan| FaultHooks {
            restarts: plan.restarts(),
            log: FaultLog::default(),
            health,
            ready_timeout: s.ready_timeout,
        }),
    };
    let opts = ReplayOptions {
        pace: Pace::Lockstep,
        ipc: ipc.clone(),
        pose_timeout: s.pose_timeout,
        wait_for_subscriber: s.ready_timeout,
        max_frames: None,
        max_gap: crate::replay::DEFAULT_MAX_GAP,
        quiet: s.quiet,
    };
    let mut plain;
    let mut faulty;
    let source: &mut dyn FrameSource = match &s.faults {
        Some(plan) => {
            faulty = FaultySource::new(rec, plan)?;
            &mut faulty
        }
        None => {
            plain = RecordingSource::new(rec)?;
            &mut plain
        }
    };
    let (summary, error) = match replay_with(source, &opts, &mut hooks) {
        Ok(sum) => {
            let error = sum.interrupted.then(|| {
                format!(
                    "{INTERRUPTED}: {} frames sent, {} answered",
                    sum.frames,
                    hooks.poses.len()
                )
            });
            (Some(sum), error)
        }
        Err(e) => (None, Some(format!("{e}"))),
    };
    Ok((hooks.poses, summary, error, hooks.faults.map(|f| f.log)))
}

/// The collected poses matched to the recording's truth by seq, in frame order.
fn match_truth(
    rec: &Recording,
    recording_path: &Path,
    poses: &BTreeMap<u64, PoseEstimate>,
) -> anyhow::Result<Vec<FrameRecord>> {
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
        let t = truth.translation;
        records.push(FrameRecord {
            seq: p.seq,
            t_ns: p.t_ns,
            mode: p.mode,
            valid: p.flags & NAV_POSE_FLAG_VALID != 0,
            est_t: p.t,
            est_q: p.q,
            true_t: [t.x, t.y, t.z],
            true_q: truth.wxyz(),
            latency_us: p.latency_us[NAV_STAGE_TOTAL],
            rejected: p.reject_reason != NAV_REJECT_NONE,
            recomputes: p.recompute_count,
            refined: p.flags & NAV_POSE_FLAG_REFINED != 0,
            covariance: p.covariance,
        });
    }
    Ok(records)
}

/// How the refinement went over the collected poses (`refine_status` per pose), for the report;
/// `None` when no pose had the refinement tried.
fn refinement_note(poses: &BTreeMap<u64, PoseEstimate>) -> Option<String> {
    let mut by = [0u64; NAV_REFINE_REASON_SLOTS];
    let mut other = 0u64;
    for p in poses.values() {
        match by.get_mut(p.refine_status as usize) {
            Some(n) => *n += 1,
            None => other += 1,
        }
    }
    if by[NAV_REFINE_NOT_TRIED as usize] == poses.len() as u64 {
        return None;
    }
    // the names of run.mcap's status, as words ("ok" says "refined" here)
    let name = |code: u32| match code {
        NAV_REFINE_OK => "refined".to_owned(),
        c => nav_msgs::codes::RefineStatus::name_of(c).replace('_', " "),
    };
    let mut parts: Vec<String> = (0u32..)
        .zip(by)
        .filter(|(_, n)| *n > 0)
        .map(|(code, n)| format!("{} {n}", name(code)))
        .collect();
    if other > 0 {
        parts.push(format!("unknown status {other}"));
    }
    Some(format!(
        "refinement outcome per pose (refine_status): {}",
        parts.join(", ")
    ))
}

/// The report's notes: what was replayed, how, and what went wrong.
fn notes(
    rec: &Recording,
    recording_path: &Path,
    collected: usize,
    summary: Option<&ReplaySummary>,
    error: Option<&str>,
) -> Vec<String> {
    let i = rec.info();
    let mut notes = vec![format!(
        "recording {} ({} frames, {} `{}` seed {}, {} background); {collected} poses collected",
        recording_path.display(),
        rec.frame_count(),
        i.source,
        i.scenario,
        i.seed,
        i.background,
    )];
    // the variation profile it was rendered through, and what its seed drew (a recording from
    // before the profiles, or a nominal one, says nothing)
    if let Some(v) = i.extra.get("variation").filter(|v| *v != "nominal") {
        let drawn: Vec<String> = i
            .extra
            .iter()
            .filter_map(|(k, x)| Some(format!("{} {x}", k.strip_prefix("variation.")?)))
            .collect();
        notes.push(format!(
            "variation profile {v} ({}): {}",
            i.extra.get("variation_source").map_or("?", String::as_str),
            drawn.join(", ")
        ));
    }
    if let Some(sum) = summary {
        notes.push(format!(
            "lockstep replay: {} frames in {:.2} s",
            sum.frames, sum.elapsed_s
        ));
    }
    if let Some(e) = error {
        notes.push(format!("ERROR: {e}"));
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_refinement_note_counts_outcomes_by_name() {
        let pose = |seq, refine_status| PoseEstimate {
            seq,
            refine_status,
            ..PoseEstimate::default()
        };
        let mut poses: BTreeMap<u64, PoseEstimate> =
            (0..3).map(|k| (k, pose(k, NAV_REFINE_NOT_TRIED))).collect();
        assert_eq!(refinement_note(&poses), None, "refinement off: no note");
        poses.insert(3, pose(3, NAV_REFINE_OK));
        poses.insert(4, pose(4, NAV_REFINE_OK));
        poses.insert(5, pose(5, NAV_REFINE_FEW_EDGES));
        poses.insert(6, pose(6, NAV_REFINE_DEGENERATE));
        poses.insert(7, pose(7, 99));
        assert_eq!(
            refinement_note(&poses).unwrap(),
            "refinement outcome per pose (refine_status): not tried 3, refined 2, few edges 1, \
             degenerate 1, unknown status 1"
        );
    }
}
