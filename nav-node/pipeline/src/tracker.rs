//! The estimator's modes (DESIGN §6): ACQUIRING → TRACKING ⇄ COASTING → LOST → ACQUIRING, the
//! sequence and time checks, the motion-consistency gate and constant-velocity coasting.
//!
//! Pure state on frame times only; the LSTM state itself lives in [`crate::recurrent`].

use crate::config::{GateConfig, TrackerConfig};
use crate::frame::FrameFault;
use crate::mode::{Mode, PoseFlags};
use crate::so3;
use nalgebra::{Rotation3, Vector3};

/// A valid pose and the tracker's velocity when it was the last one ([`Tracker::anchor`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    pose: TimedPose,
    velocity: Option<(Vector3<f64>, Vector3<f64>)>,
    resets: u64,
}

impl Anchor {
    /// The pose carried to `t_ns` by the constant-velocity model.
    pub fn carry(&self, t_ns: u64) -> (Rotation3<f64>, Vector3<f64>) {
        let last = self.pose;
        let tau = t_ns.saturating_sub(last.t_ns) as f64 * 1e-9;
        match self.velocity {
            Some((omega, v)) => (so3::exp(&(omega * tau)) * last.r, last.t + v * tau),
            None => (last.r, last.t),
        }
    }
}

/// A pose with its exposure time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedPose {
    /// Exposure time, ns.
    pub t_ns: u64,
    /// R.
    pub r: Rotation3<f64>,
    /// t, m.
    pub t: Vector3<f64>,
}

/// What the sequence check says of a new frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sequence {
    /// In order.
    Ok,
    /// In order, after a gap longer than allowed: the state was reset (LOST), process afresh.
    GapReset {
        /// Gap, ns.
        gap_ns: u64,
    },
    /// Refuse the frame.
    Reject(FrameFault),
}

/// The state machine.
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackerConfig,
    gate: GateConfig,
    mode: Mode,
    accepted_since_reset: u32,
    consecutive_rejects: u32,
    last_seq: Option<u64>,
    last_t_ns: Option<u64>,
    last_valid: Option<TimedPose>,
    velocity: Option<(Vector3<f64>, Vector3<f64>)>,
    resets: u64,
    /// The last accepted pose was refined: a frame that follows is refined from the network's
    /// estimate alone, not with the acquisition's hypotheses.
    last_refined: bool,
    /// The last refined pose with the velocity then: while tracking, a refinement that fails
    /// from the network's estimate (or ends far from this) is tried again from it, carried to
    /// the frame ([`Tracker::refine_starts`]).
    refined_anchor: Option<Anchor>,
}

/// How the refinement starts on a frame's accepted estimate, by mode (DESIGN §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineStarts {
    /// No refined pose to track from (not tracking, and the last accepted pose was not
    /// refined): the acquisition's wider basin ([`crate::refine::Refiner::acquire`]), at
    /// several times a refinement's cost. Otherwise a plain refinement, which keeps the stage's
    /// cost bounded by one refinement's on every tracked frame.
    pub acquire: bool,
    /// While tracking: the last refined pose carried to the frame at the velocity it was
    /// refined with, for a second start ([`crate::refine::Refiner::refine_from_track`]); `None`
    /// when not tracking, or when it is older than allowed or of a stream since reset.
    pub from_track: Option<(Rotation3<f64>, Vector3<f64>)>,
}

/// The tracker's verdict on one frame, to be published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Mode after the frame.
    pub mode: Mode,
    /// Validity flags.
    pub flags: PoseFlags,
    /// Pose to publish (the estimate, or the coasted one; identity and zero when none).
    pub r: Rotation3<f64>,
    /// Translation to publish.
    pub t: Vector3<f64>,
    /// Age of the pose, ns.
    pub age_ns: u64,
    /// Consecutive rejects including this frame.
    pub consecutive_rejects: u32,
    /// True when the LSTM state must be reset (LOST).
    pub reset_state: bool,
}

impl Tracker {
    /// A tracker in ACQUIRING.
    pub fn new(cfg: TrackerConfig, gate: GateConfig) -> Self {
        Self {
            cfg,
            gate,
            mode: Mode::Acquiring,
            accepted_since_reset: 0,
            consecutive_rejects: 0,
            last_seq: None,
            last_t_ns: None,
            last_valid: None,
            velocity: None,
            resets: 0,
            last_refined: false,
            refined_anchor: None,
        }
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Times the state was reset (LOST, gaps, sequence regressions, commands).
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Reset command: ACQUIRING, nothing remembered (the next frame starts a new stream, so a
    /// feeder may start again from seq 0).
    pub fn reset(&mut self) {
        self.mode = Mode::Acquiring;
        self.last_seq = None;
        self.last_t_ns = None;
        self.last_refined = false;
        self.refined_anchor = None;
        self.forget();
    }

    fn forget(&mut self) {
        self.accepted_since_reset = 0;
        self.consecutive_rejects = 0;
        self.last_valid = None;
        self.velocity = None;
        self.resets += 1;
    }

    /// Checks a frame's seq and time against the previous frame's and records them.
    #[inline(never)]
    pub fn check_sequence(&mut self, seq: u64, t_ns: u64) -> Sequence {
        let verdict = match (self.last_seq, self.last_t_ns) {
            (Some(s), _) if seq == s => return Sequence::Reject(FrameFault::SeqRepeat { seq }),
            (Some(s), _) if seq < s => {
                // a restarted sensor: reset, and take this frame as the start of the new stream
                self.mode = Mode::Lost;
                self.forget();
                Sequence::Reject(FrameFault::SeqRegression { seq, previous: s })
            }
            (_, Some(t)) if t_ns <= t => {
                return Sequence::Reject(FrameFault::TimeRegression { t_ns, previous: t });
            }
            (_, Some(t)) if (t_ns - t) as f64 > self.cfg.max_gap_ms * 1e6 => {
                self.mode = Mode::Lost;
                self.forget();
                Sequence::GapReset { gap_ns: t_ns - t }
            }
            _ => Sequence::Ok,
        };
        self.last_seq = Some(seq);
        self.last_t_ns = Some(t_ns);
        verdict
    }

    /// The motion-consistency gate: `None` when `(r, t)` at `t_ns` is consistent with the last
    /// valid pose (or the gate is off, or there is none).
    pub fn motion_violation(
        &self,
        t_ns: u64,
        r: &Rotation3<f64>,
        t: &Vector3<f64>,
    ) -> Option<(f64, f64)> {
        let last = self.last_valid.filter(|_| self.gate.motion_gate)?;
        let dt = t_ns.saturating_sub(last.t_ns) as f64 * 1e-9;
        let rot_deg = so3::angle_between(&last.r, r).to_degrees();
        let dist = (t - last.t).norm();
        let rot_ok = rot_deg <= self.gate.max_rate_deg_s * dt + self.gate.motion_margin_deg;
        let dist_ok = dist <= self.gate.max_speed_m_s * dt + self.gate.motion_margin_m;
        (!(rot_ok && dist_ok)).then_some((rot_deg, dist))
    }

    /// An estimate passed the gates.
    pub fn accept(&mut self, t_ns: u64, r: Rotation3<f64>, t: Vector3<f64>) -> Outcome {
        if let Some(last) = self.last_valid {
            let dt = t_ns.saturating_sub(last.t_ns) as f64 * 1e-9;
            if dt > 0.0 {
                let omega = so3::log(&(r * last.r.inverse())) / dt;
                self.velocity = Some((omega, (t - last.t) / dt));
            }
        }
        self.last_valid = Some(TimedPose { t_ns, r, t });
        self.accepted_since_reset += 1;
        self.consecutive_rejects = 0;
        self.mode = if self.accepted_since_reset >= self.cfg.acquire_frames.max(1) {
            Mode::Tracking
        } else {
            Mode::Acquiring
        };
        let converged = if self.mode == Mode::Tracking {
            PoseFlags::CONVERGED
        } else {
            PoseFlags::NONE
        };
        Outcome {
            mode: self.mode,
            flags: PoseFlags::VALID | converged,
            r,
            t,
            age_ns: 0,
            consecutive_rejects: 0,
            reset_state: false,
        }
    }

    /// How the refinement is to start on the estimate of the frame at `t_ns` ([`RefineStarts`]):
    /// a last refined pose carried on for at most `max_age_s`. After frames that were not
    /// refined (a failure, or the network's estimate published) the last valid pose may be the
    /// wrong estimate; after a refined frame this is the tracker's own prediction.
    pub fn refine_starts(&self, t_ns: u64, max_age_s: f64) -> RefineStarts {
        let tracking = self.mode == Mode::Tracking;
        RefineStarts {
            acquire: !(self.last_refined || tracking),
            from_track: self
                .refined_anchor
                .filter(|_| tracking)
                .and_then(|a| self.carry(&a, t_ns, max_age_s)),
        }
    }

    /// [`Self::accept`] of the published pose, which was `refined` against the target model or
    /// is the network's estimate: flagged REFINED, and kept for the next frames' second start.
    pub fn accept_published(
        &mut self,
        t_ns: u64,
        r: Rotation3<f64>,
        t: Vector3<f64>,
        refined: bool,
    ) -> Outcome {
        self.last_refined = refined;
        let mut o = self.accept(t_ns, r, t);
        if refined {
            o.flags |= PoseFlags::REFINED;
            self.refined_anchor = self.anchor();
        }
        o
    }

    /// The last valid pose carried to `t_ns` by the constant-velocity model (what coasting
    /// would publish); `None` before a valid pose.
    pub fn predict(&self, t_ns: u64) -> Option<(Rotation3<f64>, Vector3<f64>)> {
        Some(self.anchor()?.carry(t_ns))
    }

    /// The last valid pose with the velocity as they are now, for its owner to carry on later
    /// ([`Self::carry`]); `None` before a valid pose.
    pub fn anchor(&self) -> Option<Anchor> {
        Some(Anchor {
            pose: self.last_valid?,
            velocity: self.velocity,
            resets: self.resets,
        })
    }

    /// `a` carried to `t_ns` at the velocity it was taken with, when it is of this stream (no
    /// reset since it was taken) and at most `max_age_s` older than `t_ns`.
    pub fn carry(
        &self,
        a: &Anchor,
        t_ns: u64,
        max_age_s: f64,
    ) -> Option<(Rotation3<f64>, Vector3<f64>)> {
        let age_s = t_ns.saturating_sub(a.pose.t_ns) as f64 * 1e-9;
        (a.resets == self.resets && age_s <= max_age_s).then(|| a.carry(t_ns))
    }

    /// The frame gave no usable estimate: coast on the last valid pose, or go LOST.
    pub fn reject(&mut self, t_ns: u64) -> Outcome {
        self.consecutive_rejects += 1;
        let n = self.consecutive_rejects;
        if n > self.cfg.max_consecutive_rejects {
            self.mode = Mode::Lost;
            self.forget();
            return Outcome {
                mode: Mode::Lost,
                flags: PoseFlags::NONE,
                r: Rotation3::identity(),
                t: Vector3::zeros(),
                age_ns: 0,
                consecutive_rejects: n,
                reset_state: true,
            };
        }
        self.consecutive_rejects = n;
        match (self.last_valid, self.predict(t_ns)) {
            (Some(last), Some((r, t))) => {
                self.mode = Mode::Coasting;
                Outcome {
                    mode: Mode::Coasting,
                    flags: PoseFlags::COASTED,
                    r,
                    t,
                    age_ns: t_ns.saturating_sub(last.t_ns),
                    consecutive_rejects: n,
                    reset_state: false,
                }
            }
            _ => {
                // nothing to coast on yet (e.g. rejected while ACQUIRING or just after LOST)
                if self.mode != Mode::Lost {
                    self.mode = Mode::Acquiring;
                }
                Outcome {
                    mode: self.mode,
                    flags: PoseFlags::NONE,
                    r: Rotation3::identity(),
                    t: Vector3::zeros(),
                    age_ns: 0,
                    consecutive_rejects: n,
                    reset_state: false,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
