//! The frame → pose pipeline: a pure library (no IPC, no files after start-up, no clock in the
//! estimation; the monotonic clock only measures the latency fields).
//!
//! Per frame: header check → sequence check → preprocessing into the backbones' input tensors
//! (pixel checks on the way) → RGB ∥ depth backbones → features → LSTM step from a snapshot of
//! (h, c) → SO(3) gate and motion gate → accept (state advances) | roll back and recompute from
//! a fresh state (state stays rolled back) | reject and coast → mode update → pose.

use std::time::Instant;

use nalgebra::{Rotation3, Vector3};
use nav_msgs::*;

use crate::backbones::Backbones;
use crate::config::Config;
use crate::frame::{self, ContentLimits, FrameFault, Geometry, RgbCoeffs};
use crate::inference::{ModelError, Models, Stage};
use crate::manifest::Manifest;
use crate::recurrent::LstmState;
use crate::so3;
use crate::telemetry::Counters;
use crate::tracker::{Outcome, Sequence, Tracker};

/// Why the pipeline could not be built.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The camera of the config differs from the model's inputs.
    #[error(
        "config {config}: camera {what} {got:?} differs from the model's input {expected:?} ({manifest})"
    )]
    Geometry {
        /// Config file.
        config: String,
        /// Manifest file.
        manifest: String,
        /// `rgb` or `depth`.
        what: &'static str,
        /// (height, width) of the config.
        got: (usize, usize),
        /// (height, width) of the model.
        expected: (usize, usize),
    },
    /// A model failed to load or run.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The second backbone thread could not start.
    #[error("backbone thread: {0}")]
    Thread(String),
}

/// A deliberately corrupted estimate, for tests of the gate and for HIL fault injection: the
/// raw rotation block of frames `first_seq..=last_seq` is scaled by 1.5, which fails the SO(3)
/// gate; on the first attempt only, or on the recompute too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectedFault {
    /// First frame hit.
    pub first_seq: u64,
    /// Last frame hit.
    pub last_seq: u64,
    /// Corrupt the recompute as well (the frame is then rejected).
    pub recompute_too: bool,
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

/// Why an estimate failed its gates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateVerdict {
    /// SO(3) residuals out of bounds.
    So3 {
        /// ‖RᵀR − I‖_F.
        orth: f64,
        /// det R.
        det: f64,
    },
    /// Not finite.
    NotFinite,
    /// Moved too far since the last valid pose.
    Motion {
        /// Rotation, deg.
        rot_deg: f64,
        /// Translation, m.
        dist_m: f64,
    },
}

/// An estimate that passed the gates: projected R and t.
type Accepted = (Rotation3<f64>, Vector3<f64>);

/// The pipeline, built once at start-up.
pub struct Pipeline {
    geometry: Geometry,
    limits: ContentLimits,
    rgb_coeffs: RgbCoeffs,
    manifest: Manifest,
    cfg: Config,
    backbones: Backbones,
    recurrent: Stage,
    features: Vec<f32>,
    state: LstmState,
    zero: LstmState,
    next: LstmState,
    pose12: [f32; 12],
    tracker: Tracker,
    fault: Option<InjectedFault>,
    /// Health counters (the node loop adds its own: frames in, skipped, deadline misses).
    pub counters: Counters,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline")
            .field("mode", &self.tracker.mode())
            .finish_non_exhaustive()
    }
}

impl Pipeline {
    /// Builds the pipeline: checks geometry against the manifest, loads and warms up the models.
    pub fn new(cfg: &Config, manifest: &Manifest) -> Result<Self, PipelineError> {
        let geo = Geometry {
            rgb_width: cfg.camera.rgb_width,
            rgb_height: cfg.camera.rgb_height,
            depth_width: cfg.camera.depth_width,
            depth_height: cfg.camera.depth_height,
        };
        for (what, got, expected) in [
            (
                "rgb",
                (geo.rgb_height as usize, geo.rgb_width as usize),
                manifest.rgb_hw(),
            ),
            (
                "depth",
                (geo.depth_height as usize, geo.depth_width as usize),
                manifest.depth_hw(),
            ),
        ] {
            if got != expected {
                return Err(PipelineError::Geometry {
                    config: cfg.path.display().to_string(),
                    manifest: manifest.path.display().to_string(),
                    what,
                    got,
                    expected,
                });
            }
        }
        let models = Models::load(manifest)?;
        let state_len = manifest.state_len();
        let depth_pixels = geo.depth_width as f64 * geo.depth_height as f64;
        let mut p = Self {
            geometry: geo,
            limits: ContentLimits {
                min_valid_depth: (cfg.validation.min_valid_depth_fraction * depth_pixels).ceil()
                    as u32,
                blank_spread_dn: cfg.validation.blank_image_max_spread_dn,
                max_depth_m: cfg.validation.max_depth_m,
            },
            rgb_coeffs: RgbCoeffs::new(&manifest.normalisation.rgb),
            manifest: manifest.clone(),
            cfg: cfg.clone(),
            backbones: Backbones::new(
                models.rgb,
                models.depth,
                cfg.threads.backbones == 2,
                &cfg.threads.pin_cores,
            )
            .map_err(PipelineError::Thread)?,
            recurrent: models.recurrent,
            features: vec![0.0; manifest.features()],
            state: LstmState::zeros(state_len),
            zero: LstmState::zeros(state_len),
            next: LstmState::zeros(state_len),
            pose12: [0.0; 12],
            tracker: Tracker::new(cfg.tracker, cfg.gate),
            fault: None,
            counters: Counters::default(),
        };
        p.warm_up()?;
        Ok(p)
    }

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
    pub fn mode(&self) -> u32 {
        self.tracker.mode()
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

    fn corrupt(&mut self, seq: u64, recompute: bool) {
        let hit = self.fault.is_some_and(|f| {
            (f.first_seq..=f.last_seq).contains(&seq) && (!recompute || f.recompute_too)
        });
        if hit {
            for v in &mut self.pose12[..9] {
                *v *= 1.5;
            }
        }
    }

    /// Gates the raw estimate in `self.pose12`: the projected rotation and t when accepted,
    /// with the residuals ‖RᵀR − I‖_F and det R of the raw block.
    #[inline(never)]
    fn gate(&self, t_ns: u64) -> (Result<Accepted, GateVerdict>, f64, f64) {
        let m = so3::rotation_from_head(&self.pose12);
        let res = so3::residuals(&m);
        let t = Vector3::new(
            self.pose12[9] as f64,
            self.pose12[10] as f64,
            self.pose12[11] as f64,
        );
        if !res.finite || !t.iter().all(|v| v.is_finite()) {
            return (Err(GateVerdict::NotFinite), res.orth, res.det);
        }
        if res.orth > self.cfg.gate.tau_orth || (res.det - 1.0).abs() > self.cfg.gate.tau_det {
            return (
                Err(GateVerdict::So3 {
                    orth: res.orth,
                    det: res.det,
                }),
                res.orth,
                res.det,
            );
        }
        let r = so3::project(&m);
        if let Some((rot_deg, dist_m)) = self.tracker.motion_violation(t_ns, &r, &t) {
            return (
                Err(GateVerdict::Motion { rot_deg, dist_m }),
                res.orth,
                res.det,
            );
        }
        (Ok((r, t)), res.orth, res.det)
    }

    /// Processes one frame. `payload` is the frame's `[u8]` slice, `header` its user header.
    pub fn process(
        &mut self,
        header: &FrameHeader,
        payload: &[u8],
    ) -> Result<FrameResult, ModelError> {
        let t_start = Instant::now();
        let mut lat = [0u32; NAV_STAGE_COUNT];
        let us = |since: Instant| since.elapsed().as_micros().min(u32::MAX as u128) as u32;
        let (seq, t_ns) = (header.seq, header.t_ns);
        let mut pose = PoseEstimate {
            layout_version: NAV_LAYOUT_VERSION,
            seq,
            t_ns,
            model_id: self.manifest.model_id,
            ..PoseEstimate::default()
        };
        // validation: header, then sequence and time
        let mut fault = frame::check_header(header, payload.len(), &self.geometry).err();
        if fault.is_none() {
            match self.tracker.check_sequence(seq, t_ns) {
                Sequence::Ok => {}
                Sequence::GapReset { .. } => self.state.reset(),
                Sequence::Reject(f) => {
                    if matches!(f, FrameFault::SeqRegression { .. }) {
                        self.state.reset();
                    }
                    fault = Some(f);
                }
            }
        }
        lat[NAV_STAGE_VALIDATE] = us(t_start);
        // preprocessing with the pixel checks
        let t_pre = Instant::now();
        if fault.is_none() {
            fault = frame::preprocess_rgb(
                payload,
                &header.rgb,
                &self.rgb_coeffs,
                &self.limits,
                self.backbones.rgb_input(),
            )
            .and_then(|_| {
                let (norm, limits) = (&self.manifest.normalisation.depth, &self.limits);
                self.backbones.with_depth_input(|out| {
                    frame::preprocess_depth(payload, &header.depth, norm, limits, out)
                })
            })
            .err();
        }
        lat[NAV_STAGE_PREPROCESS] = us(t_pre);
        if let Some(f) = fault {
            self.counters.frames_rejected += 1;
            self.counters.count_reject(f.reason());
            let o = self.tracker.reject(t_ns);
            if o.reset_state {
                self.state.reset();
            }
            fill(&mut pose, &o, NAV_POSE_FLAG_FRAME_REJECTED, f.reason());
            lat[NAV_STAGE_TOTAL] = us(t_start);
            pose.latency_us = lat;
            return Ok(FrameResult {
                pose,
                fault: Some(f),
                gate_reject: None,
            });
        }
        // backbones
        let (rgb_us, depth_us) = self.backbones.run(&mut self.features)?;
        lat[NAV_STAGE_RGB_BACKBONE] = rgb_us;
        lat[NAV_STAGE_DEPTH_BACKBONE] = depth_us;
        // recurrent step from the current state; the state itself is untouched until accepted
        let t_rec = Instant::now();
        self.step(false)?;
        self.corrupt(seq, false);
        lat[NAV_STAGE_RECURRENT] = us(t_rec);
        let t_gate = Instant::now();
        let (verdict, orth, det) = self.gate(t_ns);
        pose.orth_residual = orth;
        pose.det_r = det;
        let mut gate_reject = None;
        let outcome = match verdict {
            Ok((r, t)) => {
                self.state.copy_from(&self.next);
                self.tracker.accept(t_ns, r, t)
            }
            Err(v) => {
                self.counters.gate_rejects += 1;
                gate_reject = Some(v);
                let mut accepted = None;
                for _ in 0..self.cfg.tracker.max_recomputes {
                    // this frame again from a fresh state; the state stays rolled back
                    self.counters.recomputes += 1;
                    pose.recompute_count += 1;
                    self.step(true)?;
                    self.corrupt(seq, true);
                    if let (Ok(rt), _, _) = self.gate(t_ns) {
                        accepted = Some(rt);
                        break;
                    }
                }
                match accepted {
                    Some((r, t)) => {
                        let mut o = self.tracker.accept(t_ns, r, t);
                        o.flags |= NAV_POSE_FLAG_RECOMPUTED;
                        o
                    }
                    None => {
                        let reason = match v {
                            GateVerdict::Motion { .. } => NAV_REJECT_GATE_MOTION,
                            _ => NAV_REJECT_GATE_SO3,
                        };
                        self.counters.count_reject(reason);
                        pose.reject_reason = reason;
                        let o = self.tracker.reject(t_ns);
                        if o.reset_state {
                            self.state.reset();
                        }
                        o
                    }
                }
            }
        };
        let reason = pose.reject_reason;
        fill(&mut pose, &outcome, 0, reason);
        lat[NAV_STAGE_GATE] = us(t_gate);
        lat[NAV_STAGE_TOTAL] = us(t_start);
        pose.latency_us = lat;
        Ok(FrameResult {
            pose,
            fault: None,
            gate_reject,
        })
    }
}

fn fill(pose: &mut PoseEstimate, o: &Outcome, extra_flags: u32, reason: u32) {
    pose.mode = o.mode;
    pose.flags = o.flags | extra_flags;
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
