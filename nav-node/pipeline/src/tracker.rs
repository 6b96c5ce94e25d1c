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
mod tests {
    use super::*;

    fn cfg() -> (TrackerConfig, GateConfig) {
        (
            TrackerConfig {
                acquire_frames: 2,
                max_consecutive_rejects: 3,
                max_gap_ms: 500.0,
                max_recomputes: 1,
            },
            GateConfig {
                tau_orth: 0.05,
                tau_det: 0.05,
                motion_gate: true,
                max_rate_deg_s: 30.0,
                max_speed_m_s: 0.5,
                motion_margin_deg: 5.0,
                motion_margin_m: 0.05,
            },
        )
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn acquiring_tracking_coasting_lost_and_back() {
        let (c, g) = cfg();
        let mut tr = Tracker::new(c, g);
        let r0 = Rotation3::identity();
        let t0 = Vector3::new(0.0, 0.0, 2.0);
        assert_eq!(tr.check_sequence(0, 0), Sequence::Ok);
        assert_eq!(tr.accept(0, r0, t0).mode, Mode::Acquiring);
        assert_eq!(tr.check_sequence(1, 100 * MS), Sequence::Ok);
        let r1 = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.01);
        let o = tr.accept(100 * MS, r1, t0 + Vector3::new(0.0, 0.0, -0.01));
        assert_eq!(
            (o.mode, o.flags),
            (Mode::Tracking, PoseFlags::VALID | PoseFlags::CONVERGED)
        );
        // coasting propagates at constant velocity, flagged invalid, with its age
        let c1 = tr.reject(200 * MS);
        assert_eq!(
            (c1.mode, c1.flags, c1.age_ns, c1.consecutive_rejects),
            (Mode::Coasting, PoseFlags::COASTED, 100 * MS, 1)
        );
        assert!((c1.t.z - 1.98).abs() < 1e-9);
        assert!((so3::angle_between(&c1.r, &r0) - 0.02).abs() < 1e-9);
        tr.reject(300 * MS);
        tr.reject(400 * MS);
        let lost = tr.reject(500 * MS);
        assert_eq!((lost.mode, lost.reset_state), (Mode::Lost, true));
        // after LOST the next accepted frame starts ACQUIRING again
        assert_eq!(tr.accept(600 * MS, r0, t0).mode, Mode::Acquiring);
    }

    #[test]
    fn sequence_faults_gaps_and_regressions() {
        let (c, g) = cfg();
        let mut tr = Tracker::new(c, g);
        assert_eq!(tr.check_sequence(5, 1000), Sequence::Ok);
        assert_eq!(
            tr.check_sequence(5, 2000),
            Sequence::Reject(FrameFault::SeqRepeat { seq: 5 })
        );
        assert_eq!(
            tr.check_sequence(6, 1000),
            Sequence::Reject(FrameFault::TimeRegression {
                t_ns: 1000,
                previous: 1000
            })
        );
        assert_eq!(tr.check_sequence(6, 2000), Sequence::Ok);
        assert_eq!(
            tr.check_sequence(7, 2000 + 600 * MS),
            Sequence::GapReset { gap_ns: 600 * MS }
        );
        assert_eq!(tr.mode(), Mode::Lost);
        assert_eq!(
            tr.check_sequence(2, 3_000 * MS),
            Sequence::Reject(FrameFault::SeqRegression {
                seq: 2,
                previous: 7
            })
        );
        // re-anchored: the next frame of the restarted stream is in order
        assert_eq!(tr.check_sequence(3, 3_100 * MS), Sequence::Ok);
        // after a reset command a feeder may start over from seq 0 and time 0
        tr.reset();
        assert_eq!(tr.check_sequence(0, 0), Sequence::Ok);
    }

    #[test]
    fn motion_gate_bounds_rotation_and_translation_by_elapsed_time() {
        let (c, g) = cfg();
        let mut tr = Tracker::new(c, g);
        let t0 = Vector3::new(0.0, 0.0, 2.0);
        tr.accept(0, Rotation3::identity(), t0);
        let small = Rotation3::from_axis_angle(&Vector3::y_axis(), 6f64.to_radians());
        assert_eq!(tr.motion_violation(100 * MS, &small, &t0), None); // 3 + 5 deg allowed
        let big = Rotation3::from_axis_angle(&Vector3::y_axis(), 40f64.to_radians());
        assert!(tr.motion_violation(100 * MS, &big, &t0).is_some());
        assert!(tr.motion_violation(100 * MS, &small, &(t0 * 1.2)).is_some());
        assert_eq!(tr.motion_violation(2_000 * MS, &big, &t0), None); // 60 + 5 deg after 2 s
    }

    #[test]
    fn the_prediction_carries_the_last_pose_at_the_last_velocity() {
        let (c, g) = cfg();
        let mut tr = Tracker::new(c, g);
        assert_eq!(tr.predict(0), None, "nothing to carry yet");
        let axis = Vector3::z_axis();
        let t0 = Vector3::new(0.0, 0.0, 2.0);
        tr.accept(0, Rotation3::identity(), t0);
        assert_eq!(tr.predict(100 * MS), Some((Rotation3::identity(), t0)));
        // 2° and 1 cm per 100 ms
        let r1 = Rotation3::from_axis_angle(&axis, 2f64.to_radians());
        let t1 = t0 + Vector3::new(0.01, 0.0, 0.0);
        tr.accept(100 * MS, r1, t1);
        let (r, t) = tr.predict(300 * MS).unwrap();
        let want = Rotation3::from_axis_angle(&axis, 6f64.to_radians());
        assert!(so3::angle_between(&r, &want) < 1e-9);
        assert!((t - (t0 + Vector3::new(0.03, 0.0, 0.0))).norm() < 1e-12);
        // coasting publishes the same prediction
        let o = tr.reject(300 * MS);
        assert_eq!((o.r, o.t), (r, t));
    }

    #[test]
    fn an_anchor_is_carried_at_its_own_velocity_while_young_and_of_this_stream() {
        let (c, g) = cfg();
        let mut tr = Tracker::new(c, g);
        assert_eq!(tr.anchor(), None, "nothing to keep yet");
        let axis = Vector3::z_axis();
        let t0 = Vector3::new(0.0, 0.0, 2.0);
        tr.accept(0, Rotation3::identity(), t0);
        // 2° and 1 cm per 100 ms
        let r1 = Rotation3::from_axis_angle(&axis, 2f64.to_radians());
        let t1 = t0 + Vector3::new(0.01, 0.0, 0.0);
        tr.accept(100 * MS, r1, t1);
        let a = tr.anchor().unwrap();
        // the same bits as the tracker's own prediction while nothing came after it
        assert_eq!(tr.carry(&a, 300 * MS, 0.5), tr.predict(300 * MS));
        // a wrong pose accepted after it moves the tracker, not the anchor
        let wrong = Rotation3::from_axis_angle(&Vector3::y_axis(), 11f64.to_radians());
        tr.accept(200 * MS, wrong, t1);
        let (r, t) = tr.carry(&a, 300 * MS, 0.5).unwrap();
        let want = Rotation3::from_axis_angle(&axis, 6f64.to_radians());
        assert!(so3::angle_between(&r, &want) < 1e-9);
        assert!((t - (t0 + Vector3::new(0.03, 0.0, 0.0))).norm() < 1e-12);
        assert!(so3::angle_between(&tr.predict(300 * MS).unwrap().0, &want) > 5f64.to_radians());
        // too old: 0.5 s after it is the last time it is carried
        assert!(tr.carry(&a, 600 * MS, 0.5).is_some());
        assert_eq!(tr.carry(&a, 601 * MS, 0.5), None);
        // a reset ends its stream
        tr.reset();
        tr.accept(300 * MS, r1, t1);
        assert_eq!(tr.carry(&a, 400 * MS, 0.5), None);
    }
}
