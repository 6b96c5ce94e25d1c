//! Fault campaigns: a HIL run that injects sensor and process faults into the stream and checks
//! that the node answers every frame it was sent, rejects the bad ones for the right reason,
//! and recovers into TRACKING.
//!
//! A fault plan (`--faults FILE.toml`, or `[faults]` in a campaign file):
//!
//! ```toml
//! recover_within = 30      # frames after each fault by which the node is TRACKING again
//! [[fault]]
//! kind = "drop"            # frames not sent (a seq gap)
//! at = 20                  # index of the first frame in the recording
//! count = 1
//! [[fault]]
//! kind = "gap"             # a sensor gap: `count` frames not sent (seq and time gap)
//! at = 40
//! count = 8
//! [[fault]]
//! kind = "corrupt"         # depth planes of NaN: rejected (depth not finite), answered
//! at = 60
//! [[fault]]
//! kind = "duplicate"       # the frame sent twice: the repeat rejected (seq repeat), answered
//! at = 70
//! [[fault]]
//! kind = "time_jump"       # every time from `at` on shifted forward by `jump_ms`
//! at = 80
//! jump_ms = 2000.0
//! [[fault]]
//! kind = "restart"         # the node killed (SIGKILL) right after frame `at` is sent, and
//! at = 90                  # started again: that frame is lost, counted as such
//! ```
//!
//! The checks become criteria of the run (so a failure is exit code 2, with what and by how
//! much): `fault_answer_mismatches` (frames sent whose answers are not exactly one per send, or
//! answers to frames never sent), `fault_wrong_rejections` (a corrupt or repeated frame not
//! rejected for its reason), `fault_recovery_frames` (the most frames after a fault until
//! TRACKING, at most `recover_within`; undefined when the node never got there) and
//! `fault_health_mismatches` (the node's own counts against what the harness sent since the
//! node's last start). `faults.json` in the run folder has the whole account.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context;
use nav_msgs::*;
use nav_recording::camera::CameraModel;
use nav_recording::source::{FrameSource, FrameStamp, PlaneBuf, SourceError};
use nav_recording::{FrameIter, RecordedFrame, Recording, RecordingError};
use serde::{Deserialize, Serialize};

use super::criteria::CriterionResult;

/// A fault plan.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FaultPlan {
    /// Frames after the end of each fault within which the node must be TRACKING again.
    #[serde(default = "default_recover_within")]
    pub recover_within: u64,
    /// The faults.
    #[serde(rename = "fault", default)]
    pub faults: Vec<Fault>,
}

fn default_recover_within() -> u64 {
    30
}

/// One fault.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    /// What happens.
    pub kind: FaultKind,
    /// Index of the first frame it touches.
    pub at: u64,
    /// Frames it touches (drop, gap, corrupt, duplicate).
    #[serde(default = "one")]
    pub count: u64,
    /// `time_jump`: how far forward, ms.
    pub jump_ms: Option<f64>,
}

fn one() -> u64 {
    1
}

/// Kinds of fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Frames not sent.
    Drop,
    /// A sensor gap: frames not sent (the same on the wire as a drop of `count`).
    Gap,
    /// Depth planes of NaN.
    Corrupt,
    /// Frames sent twice.
    Duplicate,
    /// Times shifted forward from `at` on.
    TimeJump,
    /// The node killed after frame `at` is sent, then started again.
    Restart,
}

impl FaultPlan {
    /// Reads a plan file and checks it against a recording of `frames` frames.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("faults {}", path.display()))?;
        let plan: FaultPlan =
            toml::from_str(&text).with_context(|| format!("faults {}", path.display()))?;
        plan.validate()
            .map_err(|e| anyhow::anyhow!("faults {}: {e}", path.display()))?;
        Ok(plan)
    }

    /// Checks the values that do not depend on the recording.
    pub fn validate(&self) -> Result<(), String> {
        for (k, f) in self.faults.iter().enumerate() {
            let n = k + 1;
            if f.count == 0 {
                return Err(format!(
                    "fault {n} ({:?}): count must be at least 1",
                    f.kind
                ));
            }
            match (f.kind, f.jump_ms) {
                (FaultKind::TimeJump, Some(ms)) if ms.is_finite() && ms > 0.0 && ms <= 3.6e6 => {}
                (FaultKind::TimeJump, v) => {
                    return Err(format!(
                        "fault {n} (time_jump): jump_ms = {v:?} must be a positive number of ms, at most an hour"
                    ));
                }
                (_, Some(_)) => {
                    return Err(format!(
                        "fault {n} ({:?}): jump_ms is for time_jump only",
                        f.kind
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Checks the plan against a recording of `frames` frames (every fault inside it).
    pub fn fits(&self, frames: u64) -> Result<(), String> {
        for (k, f) in self.faults.iter().enumerate() {
            if f.at.saturating_add(f.count) > frames {
                return Err(format!(
                    "fault {} ({:?}) at frame {} (count {}) is past the recording's {frames} frames",
                    k + 1,
                    f.kind,
                    f.at,
                    f.count
                ));
            }
        }
        Ok(())
    }

    fn frames_of(&self, kinds: &[FaultKind]) -> BTreeSet<u64> {
        self.faults
            .iter()
            .filter(|f| kinds.contains(&f.kind))
            .flat_map(|f| f.at..f.at + f.count)
            .collect()
    }

    /// Frames not sent.
    pub fn dropped(&self) -> BTreeSet<u64> {
        self.frames_of(&[FaultKind::Drop, FaultKind::Gap])
    }

    /// Frames after which the node is killed and restarted.
    pub fn restarts(&self) -> BTreeSet<u64> {
        self.faults
            .iter()
            .filter(|f| f.kind == FaultKind::Restart)
            .map(|f| f.at)
            .collect()
    }
}

/// The frames of a recording with the plan's drops, corruptions, duplicates and time jumps.
pub(crate) struct FaultySource<'a> {
    camera: CameraModel,
    frames: u64,
    iter: FrameIter<'a>,
    dropped: BTreeSet<u64>,
    corrupt: BTreeSet<u64>,
    duplicate: BTreeSet<u64>,
    /// (from frame, jump in ns), cumulative.
    jumps: Vec<(u64, u64)>,
    repeat: Option<RecordedFrame<'a>>,
    nan_depth: Vec<u8>,
}

impl<'a> FaultySource<'a> {
    pub(crate) fn new(rec: &'a Recording, plan: &FaultPlan) -> Result<Self, RecordingError> {
        let camera = *rec.camera();
        let mut jumps: Vec<(u64, u64)> = plan
            .faults
            .iter()
            .filter(|f| f.kind == FaultKind::TimeJump)
            .map(|f| (f.at, (f.jump_ms.unwrap_or(0.0) * 1e6).round() as u64))
            .collect();
        jumps.sort_unstable();
        Ok(Self {
            camera,
            frames: rec.frame_count(),
            iter: rec.frames()?,
            dropped: plan.dropped(),
            corrupt: plan.frames_of(&[FaultKind::Corrupt]),
            duplicate: plan.frames_of(&[FaultKind::Duplicate]),
            jumps,
            repeat: None,
            nan_depth: vec![0xFF; camera.depth.pixels() * 4],
        })
    }

    fn offset_ns(&self, index: u64) -> u64 {
        self.jumps
            .iter()
            .filter(|(at, _)| *at <= index)
            .map(|(_, ns)| ns)
            .sum()
    }
}

impl FrameSource for FaultySource<'_> {
    fn camera(&self) -> CameraModel {
        self.camera
    }

    fn len(&self) -> u64 {
        self.frames - self.dropped.len() as u64 + self.duplicate.len() as u64
    }

    fn write_next(
        &mut self,
        rgb: &mut PlaneBuf<'_>,
        depth_le: &mut PlaneBuf<'_>,
    ) -> Option<Result<FrameStamp, SourceError>> {
        let f = match self.repeat.take() {
            Some(f) => f,
            None => loop {
                match self.iter.next()? {
                    Err(e) => return Some(Err(e.into())),
                    Ok(f) if self.dropped.contains(&f.index) => continue,
                    Ok(f) => {
                        if self.duplicate.contains(&f.index) {
                            self.repeat = Some(f);
                        }
                        break f;
                    }
                }
            },
        };
        rgb.push(f.rgb);
        if self.corrupt.contains(&f.index) {
            depth_le.push(&self.nan_depth);
        } else {
            depth_le.push(f.depth_le);
        }
        Some(Ok(FrameStamp {
            seq: f.index,
            t_ns: f.t_ns.saturating_add(self.offset_ns(f.index)),
        }))
    }
}

/// What the harness saw of a fault run.
#[derive(Debug, Clone, Default)]
pub(crate) struct FaultLog {
    /// Every answer, in arrival order.
    pub answers: Vec<PoseEstimate>,
    /// Seq of every send, in order.
    pub sent: Vec<u64>,
    /// Frames sent to a node that was then killed before it answered.
    pub lost: BTreeSet<u64>,
    /// Sends since the node's last start.
    pub sent_since_start: u64,
    /// Answers since the node's last start.
    pub answered_since_start: u64,
}

/// The account of a fault run (`faults.json`).
#[derive(Debug, Clone, Serialize)]
pub struct FaultReport {
    /// The plan.
    pub plan: FaultPlan,
    /// Frames in the recording.
    pub frames: u64,
    /// Sends (duplicates twice).
    pub sent: u64,
    /// Answers received.
    pub answered: u64,
    /// Frames not sent on purpose.
    pub dropped: Vec<u64>,
    /// Frames lost to a restart (sent, never answered), counted.
    pub lost: Vec<u64>,
    /// Frames whose number of answers is not their number of sends, with both.
    pub answer_mismatches: Vec<(u64, u64, u64)>,
    /// Corrupt or repeated frames not rejected for their reason: (seq, reject reason seen).
    pub wrong_rejections: Vec<(u64, u32)>,
    /// Per fault: frames after its last frame until the node was TRACKING (None: never).
    pub recovery_frames: Vec<Option<u64>>,
    /// The node's own counts against the harness's, since its last start: (what, node, harness).
    pub health_mismatches: Vec<(String, u64, u64)>,
}

impl FaultReport {
    /// The account of `log` under `plan`, with the node's final health.
    pub(crate) fn new(
        plan: &FaultPlan,
        frames: u64,
        log: &FaultLog,
        health: Option<&NodeHealth>,
    ) -> Self {
        let mut sends: BTreeMap<u64, u64> = BTreeMap::new();
        for s in &log.sent {
            *sends.entry(*s).or_default() += 1;
        }
        let mut answers: BTreeMap<u64, Vec<&PoseEstimate>> = BTreeMap::new();
        for a in &log.answers {
            answers.entry(a.seq).or_default().push(a);
        }
        let seqs: BTreeSet<u64> = sends.keys().chain(answers.keys()).copied().collect();
        let mut answer_mismatches = Vec::new();
        for s in seqs {
            let sent = sends.get(&s).copied().unwrap_or(0);
            let expected = sent - u64::from(log.lost.contains(&s)).min(sent);
            let got = answers.get(&s).map_or(0, |v| v.len() as u64);
            if got != expected {
                answer_mismatches.push((s, sent, got));
            }
        }
        let mut wrong_rejections = Vec::new();
        for f in &plan.faults {
            let reason = match f.kind {
                FaultKind::Corrupt => NAV_REJECT_DEPTH_NOT_FINITE,
                FaultKind::Duplicate => NAV_REJECT_SEQ_REPEAT,
                _ => continue,
            };
            for s in f.at..f.at + f.count {
                // a repeat's second answer is the rejected one
                let got = answers.get(&s).and_then(|v| match f.kind {
                    FaultKind::Duplicate => v.get(1),
                    _ => v.first(),
                });
                let seen = got.map_or(u32::MAX, |p| p.reject_reason);
                let rejected = got.is_some_and(|p| p.flags & NAV_POSE_FLAG_FRAME_REJECTED != 0);
                if !rejected || seen != reason {
                    wrong_rejections.push((s, seen));
                }
            }
        }
        let recovery_frames = plan
            .faults
            .iter()
            .map(|f| {
                let last = f.at + f.count - 1;
                log.answers
                    .iter()
                    .filter(|a| a.seq > last && a.mode == NAV_MODE_TRACKING)
                    .map(|a| a.seq - last)
                    .min()
            })
            .collect();
        let mut health_mismatches = Vec::new();
        if let Some(h) = health {
            for (what, node, harness) in [
                ("frames_in", h.frames_in, log.sent_since_start),
                ("poses_out", h.poses_out, log.answered_since_start),
            ] {
                if node != harness {
                    health_mismatches.push((what.to_owned(), node, harness));
                }
            }
        } else {
            health_mismatches.push(("no health received".to_owned(), 0, 0));
        }
        Self {
            plan: plan.clone(),
            frames,
            sent: log.sent.len() as u64,
            answered: log.answers.len() as u64,
            dropped: plan.dropped().into_iter().collect(),
            lost: log.lost.iter().copied().collect(),
            answer_mismatches,
            wrong_rejections,
            recovery_frames,
            health_mismatches,
        }
    }

    /// The checks as criteria of the run.
    pub fn criteria(&self) -> Vec<CriterionResult> {
        let count = |name: &str, n: usize| CriterionResult {
            name: name.into(),
            limit: 0.0,
            value: n as f64,
            pass: n == 0,
            undefined: None,
        };
        let worst = self
            .recovery_frames
            .iter()
            .try_fold(0u64, |w, r| r.map(|r| w.max(r)));
        let limit = self.plan.recover_within as f64;
        vec![
            count("fault_answer_mismatches", self.answer_mismatches.len()),
            count("fault_wrong_rejections", self.wrong_rejections.len()),
            match worst {
                Some(w) => CriterionResult {
                    name: "fault_recovery_frames".into(),
                    limit,
                    value: w as f64,
                    pass: w as f64 <= limit,
                    undefined: None,
                },
                None => CriterionResult {
                    name: "fault_recovery_frames".into(),
                    limit,
                    value: f64::NAN,
                    pass: false,
                    undefined: Some("the node was not TRACKING again after a fault".into()),
                },
            },
            count("fault_health_mismatches", self.health_mismatches.len()),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_reads_checks_its_values_and_fits_a_recording() {
        let plan: FaultPlan = toml::from_str(
            "recover_within = 12\n[[fault]]\nkind = \"gap\"\nat = 5\ncount = 3\n\
             [[fault]]\nkind = \"time_jump\"\nat = 9\njump_ms = 500.0\n\
             [[fault]]\nkind = \"restart\"\nat = 11\n",
        )
        .unwrap();
        assert_eq!(plan.recover_within, 12);
        assert_eq!(plan.dropped(), BTreeSet::from([5, 6, 7]));
        assert_eq!(plan.restarts(), BTreeSet::from([11]));
        assert!(plan.validate().is_ok());
        assert!(plan.fits(12).is_ok());
        assert!(plan.fits(11).unwrap_err().contains("fault 3"));
        let bad: FaultPlan =
            toml::from_str("[[fault]]\nkind = \"time_jump\"\nat = 1\njump_ms = -1.0\n").unwrap();
        assert!(bad.validate().unwrap_err().contains("jump_ms"));
        assert!(toml::from_str::<FaultPlan>("[[fault]]\nkind = \"melt\"\nat = 1\n").is_err());
    }

    fn pose(seq: u64, mode: u32, reject: u32) -> PoseEstimate {
        PoseEstimate {
            seq,
            mode,
            reject_reason: reject,
            flags: if reject != 0 {
                NAV_POSE_FLAG_FRAME_REJECTED
            } else {
                NAV_POSE_FLAG_VALID
            },
            ..PoseEstimate::default()
        }
    }

    #[test]
    fn the_account_finds_missing_answers_wrong_rejections_and_slow_recovery() {
        let plan: FaultPlan = toml::from_str(
            "recover_within = 2\n[[fault]]\nkind = \"corrupt\"\nat = 1\n\
             [[fault]]\nkind = \"duplicate\"\nat = 3\n",
        )
        .unwrap();
        let t = NAV_MODE_TRACKING;
        let good = FaultLog {
            sent: vec![0, 1, 2, 3, 3, 4],
            answers: vec![
                pose(0, t, 0),
                pose(1, t, NAV_REJECT_DEPTH_NOT_FINITE),
                pose(2, t, 0),
                pose(3, t, 0),
                pose(3, t, NAV_REJECT_SEQ_REPEAT),
                pose(4, t, 0),
            ],
            lost: BTreeSet::new(),
            sent_since_start: 6,
            answered_since_start: 6,
        };
        let health = NodeHealth {
            frames_in: 6,
            poses_out: 6,
            ..NodeHealth::default()
        };
        let r = FaultReport::new(&plan, 5, &good, Some(&health));
        assert!(r.criteria().iter().all(|c| c.pass), "{r:?}");
        assert_eq!(r.recovery_frames, vec![Some(1), Some(1)]);

        let mut bad = good.clone();
        bad.answers.remove(4); // the repeat unanswered
        bad.answered_since_start = 5;
        bad.answers[1].reject_reason = NAV_REJECT_NONE; // the corrupt frame accepted
        bad.answers[1].flags = NAV_POSE_FLAG_VALID;
        for a in &mut bad.answers[2..] {
            a.mode = NAV_MODE_LOST;
        }
        let r = FaultReport::new(&plan, 5, &bad, Some(&health));
        assert_eq!(r.answer_mismatches, vec![(3, 2, 1)]);
        assert_eq!(r.wrong_rejections, vec![(1, 0), (3, u32::MAX)]);
        let c = r.criteria();
        assert!(!c[2].pass && c[2].undefined.is_some(), "{c:?}");
        assert_eq!(r.health_mismatches, vec![("poses_out".to_owned(), 6, 5)]);
    }
}
