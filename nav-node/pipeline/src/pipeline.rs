//! The frame → pose pipeline: a pure library (no IPC, no files after start-up, no clock in the
//! estimation; the monotonic clock only measures the latency fields).
//!
//! Per frame: header check → sequence check → preprocessing into the backbones' input tensors
//! (pixel checks on the way) → RGB ∥ depth backbones → features → LSTM step from a snapshot of
//! (h, c) → SO(3) gate and motion gate → accept (state advances) | roll back and recompute from
//! a fresh state (state stays rolled back) | reject and coast → mode update → pose.

use std::time::Instant;

use nav_msgs::*;

use crate::backbones::Backbones;
use crate::config::PipelineConfig;
#[cfg(feature = "fault-injection")]
use crate::fault::InjectedFault;
use crate::frame::{self, FrameFault, Geometry};
use crate::gate::{Accepted, GateResult, GateVerdict, gate};
use crate::inference::{ModelError, Stage};
use crate::manifest::Manifest;
use crate::mode::{Mode, PoseFlags};
use crate::preprocess::{self, ContentLimits, RgbCoeffs};
use crate::recurrent::LstmState;
use crate::refine::{FrameView, Refined, Refiner};
use crate::so3;
use crate::tracker::{Outcome, Sequence, Tracker};

mod build;
mod refinement;

pub use build::PipelineError;
pub use refinement::{ANCHOR_MAX_AGE_S, DISAGREEMENT_ITERATIONS};

/// What the processing of one frame decides before its pose message is filled: the message is
/// written once, at the end ([`FrameWork::message`]).
#[derive(Debug, Clone, Copy, Default)]
struct FrameWork {
    /// Recomputes from a fresh state tried.
    recompute_count: u32,
    /// `NAV_REJECT_*` of a refused frame or a rejected estimate.
    reject_reason: u32,
    /// ‖RᵀR − I‖_F and det R of the first raw estimate.
    orth_residual: f64,
    det_r: f64,
    /// The covariance of an accepted pose (the network's, or the refinement's).
    covariance: [[f64; 6]; 6],
    /// The refinement's outcome and the iterations of all its starts, when it ran.
    refinement: Option<(Refined, u32)>,
    /// Time in the refinement stage, µs.
    refine_us: u32,
}

impl FrameWork {
    /// The pose message of frame (`seq`, `t_ns`): the tracker's outcome `o` with `extra` flags,
    /// what this frame's processing decided, and the stage latencies `lat`.
    fn message(
        &self,
        (seq, t_ns, model_id): (u64, u64, u64),
        o: &Outcome,
        extra: PoseFlags,
        lat: [u32; NAV_STAGE_COUNT],
    ) -> PoseEstimate {
        let mut pose = PoseEstimate {
            layout_version: NAV_LAYOUT_VERSION,
            seq,
            t_ns,
            model_id,
            recompute_count: self.recompute_count,
            orth_residual: self.orth_residual,
            det_r: self.det_r,
            covariance: self.covariance,
            latency_us: lat,
            ..PoseEstimate::default()
        };
        if let Some((out, iterations)) = &self.refinement {
            pose.refine_status = out.outcome.wire();
            pose.refine_iterations = *iterations;
            pose.depth_inliers = out.depth.inliers;
            pose.edge_inliers = out.edges.inliers;
        }
        fill(&mut pose, o, extra, self.reject_reason);
        pose
    }
}

/// Result of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameResult {
    /// The pose message (publish time still zero).
    pub pose: PoseEstimate,
    /// A frame fault, when the frame was refused before inference.
    pub fault: Option<FrameFault>,
    /// Gate residuals and motion values of a rejected estimate.
    pub gate_reject: Option<GateVerdict>,
}

/// The pipeline, built once at start-up.
pub struct Pipeline {
    geometry: Geometry,
    limits: ContentLimits,
    rgb_coeffs: RgbCoeffs,
    manifest: Manifest,
    cfg: PipelineConfig,
    backbones: Backbones,
    recurrent: Stage,
    features: Vec<f32>,
    state: LstmState,
    zero: LstmState,
    next: LstmState,
    pose12: [f32; 12],
    tracker: Tracker,
    refiner: Option<Refiner>,
    /// What the refinement made of this frame's estimate (None: not refined or not tried).
    last_refinement: Option<Refined>,
    /// Covariance published with an unrefined valid pose (the network's measured error).
    network_covariance: [[f64; 6]; 6],
    #[cfg(feature = "fault-injection")]
    fault: Option<InjectedFault>,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline")
            .field("mode", &self.tracker.mode())
            .finish_non_exhaustive()
    }
}

impl Pipeline {
    /// Runs every stage a few times on zeros (first runs of tract allocate and page in).
    fn warm_up(&mut self) -> Result<(), ModelError> {
        for _ in 0..3 {
            self.backbones.run(&mut self.features)?;
            self.step(false)?;
        }
        self.state.reset();
        Ok(())
    }

    /// The manifest in use.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.tracker.mode()
    }

    /// What the refinement made of the last processed frame's estimate, when it ran: the
    /// published start's outcome, each term's statistics (for evaluation tools).
    pub fn last_refinement(&self) -> Option<&Refined> {
        self.last_refinement.as_ref()
    }

    /// The LSTM state (for tests and telemetry).
    pub fn state(&self) -> &LstmState {
        &self.state
    }

    /// Reset command: zero state, ACQUIRING.
    pub fn reset(&mut self) {
        self.state.reset();
        self.tracker.reset();
    }

    /// Arms a fault to inject (tests, HIL fault campaigns).
    #[cfg(feature = "fault-injection")]
    pub fn inject(&mut self, fault: Option<InjectedFault>) {
        self.fault = fault;
    }

    /// One LSTM step from `self.state` (or from zero) into `self.next` and `self.pose12`.
    #[inline(never)]
    fn step(&mut self, from_zero: bool) -> Result<(), ModelError> {
        let src = if from_zero { &self.zero } else { &self.state };
        self.recurrent.input_mut(0).copy_from_slice(&self.features);
        self.recurrent.input_mut(1).copy_from_slice(&src.h);
        self.recurrent.input_mut(2).copy_from_slice(&src.c);
        let mut pose = [0f32; 12];
        self.recurrent
            .run(&mut [&mut pose, &mut self.next.h, &mut self.next.c])?;
        self.pose12 = pose;
        Ok(())
    }

    /// Applies the armed fault, if any, to the raw estimate of frame `seq`.
    #[cfg(feature = "fault-injection")]
    fn corrupt(&mut self, seq: u64, recompute: bool) {
        if let Some(f) = self.fault {
            f.apply(seq, recompute, &mut self.pose12);
        }
    }

    #[cfg(not(feature = "fault-injection"))]
    fn corrupt(&mut self, _seq: u64, _recompute: bool) {}

    /// Gates the raw estimate in `self.pose12`.
    fn gate(&self, t_ns: u64) -> GateResult {
        gate(&self.pose12, &self.cfg.gate, &self.tracker, t_ns)
    }

    /// The header, sequence and time checks; a sequence regression or a gap resets the state.
    #[inline(never)]
    fn validate(&mut self, header: &FrameHeader, payload_len: usize) -> Option<FrameFault> {
        if let Err(f) = frame::check_header(header, payload_len, &self.geometry) {
            return Some(f);
        }
        match self.tracker.check_sequence(header.seq, header.t_ns) {
            Sequence::Ok => None,
            Sequence::GapReset { .. } => {
                self.state.reset();
                None
            }
            Sequence::Reject(f) => {
                if matches!(f, FrameFault::SeqRegression { .. }) {
                    self.state.reset();
                }
                Some(f)
            }
        }
    }

    /// The planes into the backbones' inputs, with the pixel checks.
    fn preprocess(&mut self, header: &FrameHeader, payload: &[u8]) -> Result<(), FrameFault> {
        preprocess::preprocess_rgb(
            payload,
            &header.rgb,
            &self.rgb_coeffs,
            &self.limits,
            self.backbones.rgb_input(),
        )?;
        let (norm, limits) = (&self.manifest.normalisation.depth, &self.limits);
        self.backbones.with_depth_input(|out| {
            preprocess::preprocess_depth(payload, &header.depth, norm, limits, out)
        })
    }

    /// After a gate rejection: this frame again from a fresh state (the state stays rolled
    /// back), up to the configured number of times; the accepted estimate, if one passes.
    fn recompute(
        &mut self,
        seq: u64,
        t_ns: u64,
        work: &mut FrameWork,
    ) -> Result<Option<Accepted>, ModelError> {
        for _ in 0..self.cfg.tracker.max_recomputes {
            work.recompute_count += 1;
            self.step(true)?;
            self.corrupt(seq, true);
            if let Ok(a) = self.gate(t_ns).verdict {
                return Ok(Some(a));
            }
        }
        Ok(None)
    }

    /// The gate's verdict on the first estimate, and on the recompute after a rejection, as
    /// the tracker's outcome; the state advances only with an accepted first estimate.
    fn decide(
        &mut self,
        frame: &FrameView<'_>,
        (seq, t_ns): (u64, u64),
        first: GateResult,
        work: &mut FrameWork,
    ) -> Result<Outcome, ModelError> {
        let v = match first.verdict {
            Ok(a) => {
                self.state.copy_from(&self.next);
                return Ok(self.accept(frame, t_ns, a, work));
            }
            Err(v) => v,
        };
        if let Some(a) = self.recompute(seq, t_ns, work)? {
            let mut o = self.accept(frame, t_ns, a, work);
            o.flags |= PoseFlags::RECOMPUTED;
            return Ok(o);
        }
        work.reject_reason = match v {
            GateVerdict::Motion { .. } => NAV_REJECT_GATE_MOTION,
            _ => NAV_REJECT_GATE_SO3,
        };
        let o = self.tracker.reject(t_ns);
        if o.reset_state {
            self.state.reset();
        }
        Ok(o)
    }

    /// An estimate that passed the gates, refined when refinement is on, from the starts the
    /// mode machine allows ([`Tracker::refine_starts`]): the tracker takes the published pose
    /// (so that the motion gate and coasting work from the best one).
    fn accept(
        &mut self,
        frame: &FrameView<'_>,
        t_ns: u64,
        a: Accepted,
        work: &mut FrameWork,
    ) -> Outcome {
        let t_ref = Instant::now();
        work.covariance = self.network_covariance;
        let (mut r, mut t, mut refined) = (a.r, a.t, false);
        if let Some(refiner) = &mut self.refiner {
            let starts = self.tracker.refine_starts(t_ns, ANCHOR_MAX_AGE_S);
            let (out, iterations) = refinement::refine_estimate(refiner, frame, (a.r, a.t), starts);
            self.last_refinement = Some(out);
            work.refinement = Some((out, iterations));
            if out.is_refined() {
                (r, t, refined) = (out.r, out.t, true);
                work.covariance = out.covariance;
            }
        }
        work.refine_us = t_ref.elapsed().as_micros().min(u32::MAX as u128) as u32;
        self.tracker.accept_published(t_ns, r, t, refined)
    }

    /// Processes one frame. `payload` is the frame's `[u8]` slice, `header` its user header.
    ///
    /// A refused frame is a pose too (flag FRAME_REJECTED, its reason, the coasted or empty
    /// pose); the error is only for a model that fails to run.
    pub fn process(
        &mut self,
        header: &FrameHeader,
        payload: &[u8],
    ) -> Result<FrameResult, ModelError> {
        let t_start = Instant::now();
        self.last_refinement = None;
        let mut lat = [0u32; NAV_STAGE_COUNT];
        let us = |since: Instant| since.elapsed().as_micros().min(u32::MAX as u128) as u32;
        let (seq, t_ns) = (header.seq, header.t_ns);
        let id = (seq, t_ns, self.manifest.model_id);
        let mut work = FrameWork::default();
        let mut fault = self.validate(header, payload.len());
        lat[NAV_STAGE_VALIDATE] = us(t_start);
        let t_pre = Instant::now();
        if fault.is_none() {
            fault = self.preprocess(header, payload).err();
        }
        lat[NAV_STAGE_PREPROCESS] = us(t_pre);
        if let Some(f) = fault {
            let o = self.tracker.reject(t_ns);
            if o.reset_state {
                self.state.reset();
            }
            lat[NAV_STAGE_TOTAL] = us(t_start);
            work.reject_reason = f.reason();
            return Ok(FrameResult {
                pose: work.message(id, &o, PoseFlags::FRAME_REJECTED, lat),
                fault: Some(f),
                gate_reject: None,
            });
        }
        let (rgb_us, depth_us) = self.backbones.run(&mut self.features)?;
        lat[NAV_STAGE_RGB_BACKBONE] = rgb_us;
        lat[NAV_STAGE_DEPTH_BACKBONE] = depth_us;
        // recurrent step from the current state; the state itself is untouched until accepted
        let t_rec = Instant::now();
        self.step(false)?;
        self.corrupt(seq, false);
        lat[NAV_STAGE_RECURRENT] = us(t_rec);
        let t_gate = Instant::now();
        let first = self.gate(t_ns);
        (work.orth_residual, work.det_r) = (first.orth, first.det);
        let gate_reject = first.verdict.err();
        let frame = FrameView::new(header, payload);
        let outcome = self.decide(&frame, (seq, t_ns), first, &mut work)?;
        lat[NAV_STAGE_REFINE] = work.refine_us;
        lat[NAV_STAGE_GATE] = us(t_gate).saturating_sub(lat[NAV_STAGE_REFINE]);
        lat[NAV_STAGE_TOTAL] = us(t_start);
        Ok(FrameResult {
            pose: work.message(id, &outcome, PoseFlags::NONE, lat),
            fault: None,
            gate_reject,
        })
    }
}

/// The tracker's outcome into the pose message: the typed mode and flags become wire values.
/// A pose that is not valid carries an infinite covariance: nothing to use.
fn fill(pose: &mut PoseEstimate, o: &Outcome, extra: PoseFlags, reason: u32) {
    pose.mode = o.mode.wire();
    pose.flags = (o.flags | extra).bits();
    if !o.flags.contains(PoseFlags::VALID) {
        pose.covariance = [[0.0; 6]; 6];
        for (i, row) in pose.covariance.iter_mut().enumerate() {
            row[i] = f64::INFINITY;
        }
    }
    pose.age_ns = o.age_ns;
    pose.consecutive_rejects = o.consecutive_rejects;
    pose.reject_reason = reason;
    pose.r = so3::row_major(&o.r);
    pose.q = so3::quaternion_wxyz(&o.r);
    pose.t = [o.t.x, o.t.y, o.t.z];
}

/// The fields of a pose that must be identical between two runs on the same frames (all but
/// publish time and latency).
pub fn deterministic_part(p: &PoseEstimate) -> PoseEstimate {
    PoseEstimate {
        publish_time_ns: 0,
        latency_us: [0; NAV_STAGE_COUNT],
        ..*p
    }
}
