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
use crate::inference::{ModelError, Models, Stage, matmul_pool};
use crate::manifest::Manifest;
use crate::mode::{Mode, PoseFlags};
use crate::preprocess::{self, ContentLimits, RgbCoeffs};
use crate::recurrent::LstmState;
use crate::refine::model::{ModelFileError, TargetModel};
use crate::refine::terms::FrameView;
use crate::refine::{Grids, Refined, Refiner, fit_cost, network_covariance};
use crate::so3;
use crate::tracker::{Anchor, Outcome, Sequence, Tracker};

/// Most iterations of a second start tried because the first passed but ended more than
/// `second_start_deg` from the last refined pose carried on (after a failure it gets all the
/// first left). From there a right start converges in a few; seeds 201–203: 5 kept 0.546° of
/// the 0.543° with no cap (0.564° with no such start), tracked frames' refine p99 2.6 ms
/// against 3.2 ms (2.3 ms with none; that session's VM). Since 2026-12-23 all five are
/// iterations of both terms ([`Refiner::refine_from_track`]): 0.538°.
pub const DISAGREEMENT_ITERATIONS: u32 = 5;

/// How old the last refined pose may be for a second start from it after frames that were not
/// refined, s. Within it, a constant-velocity prediction from a refined pose is off by less than
/// the refinement's basin (10°, 10 cm) even with a velocity error as large as the envelope's
/// largest rate and speed (10°/s, 0.1 m/s: 5° and 5 cm). Not tuned on any set.
pub const ANCHOR_MAX_AGE_S: f64 = 0.5;

/// Why the pipeline could not be built.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The configured camera differs from the model's inputs.
    #[error("camera {what} {got:?} differs from the model's input {expected:?} ({manifest})")]
    Geometry {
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
    #[error("backbone thread: cannot start it")]
    Thread(#[source] std::io::Error),
    /// The threads of `[threads] matmul` could not start.
    #[error("threads.matmul = {threads}: cannot start the matrix-product threads")]
    MatmulPool {
        /// Threads asked for.
        threads: u32,
        /// The OS's or rayon's error.
        #[source]
        source: std::io::Error,
    },
    /// Refinement is on but the manifest names no target model.
    #[error(
        "`refine.enabled` = true needs a target model: the manifest {manifest} has no [target] (make one with `sim-feeder target-model`)"
    )]
    NoTarget {
        /// Manifest file.
        manifest: String,
    },
    /// The config's camera is not the one the model was trained for.
    #[error(
        "camera: the config's {key} is {config}, the model's ([camera] of {manifest}) is {model}: \
         this model was trained for another camera"
    )]
    Camera {
        /// Manifest file.
        manifest: String,
        /// Key (`fx_px`, …).
        key: &'static str,
        /// Config value.
        config: String,
        /// Manifest value.
        model: String,
    },
    /// The target model file was refused.
    #[error(transparent)]
    Target(#[from] ModelFileError),
}

/// Refuses a config camera that differs from the model's `[camera]`: sizes, and intrinsics when
/// the config gives them (relative tolerance 1e-6, what survives the files' decimal round trip).
fn check_camera(c: &crate::config::CameraConfig, manifest: &Manifest) -> Result<(), PipelineError> {
    let mismatch = |key: &'static str, config: String, model: String| PipelineError::Camera {
        manifest: manifest.path.display().to_string(),
        key,
        config,
        model,
    };
    let Some(m) = &manifest.camera else {
        return match c.intrinsics() {
            Some(_) => Err(mismatch(
                "fx_px, fy_px, cx_px, cy_px",
                "given".into(),
                "not stated (no [camera])".into(),
            )),
            None => Ok(()),
        };
    };
    for (key, config, model) in [
        ("rgb_width", c.rgb_width, m.rgb_width),
        ("rgb_height", c.rgb_height, m.rgb_height),
        ("depth_width", c.depth_width, m.depth_width),
        ("depth_height", c.depth_height, m.depth_height),
    ] {
        if config != model {
            return Err(mismatch(key, config.to_string(), model.to_string()));
        }
    }
    if let Some(k) = c.intrinsics() {
        let model = [m.fx_px, m.fy_px, m.cx_px, m.cy_px];
        for ((key, config), model) in ["fx_px", "fy_px", "cx_px", "cy_px"]
            .into_iter()
            .zip(k)
            .zip(model)
        {
            if (config - model).abs() > 1e-6 * model.abs().max(1.0) {
                return Err(mismatch(key, config.to_string(), model.to_string()));
            }
        }
    }
    Ok(())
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
    /// The last accepted pose was refined: a frame that follows is refined from the network's
    /// estimate alone, not with the acquisition's hypotheses.
    last_refined: bool,
    /// The last refined pose with the tracker's velocity then: while tracking, a refinement
    /// that fails from the network's estimate (or ends far from this) is tried again from it,
    /// carried to the frame, for [`ANCHOR_MAX_AGE_S`].
    anchor: Option<Anchor>,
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
    /// Builds the pipeline: checks geometry against the manifest, loads and warms up the models.
    pub fn new(cfg: &PipelineConfig, manifest: &Manifest) -> Result<Self, PipelineError> {
        let geo = Geometry {
            rgb_width: cfg.camera.rgb_width,
            rgb_height: cfg.camera.rgb_height,
            depth_width: cfg.camera.depth_width,
            depth_height: cfg.camera.depth_height,
            intrinsics: cfg.camera.intrinsics().map(|k| k.map(|v| v as f32)),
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
                    manifest: manifest.path.display().to_string(),
                    what,
                    got,
                    expected,
                });
            }
        }
        check_camera(&cfg.camera, manifest)?;
        let refiner = match (&manifest.target, cfg.refine.enabled) {
            (_, false) => None,
            (None, true) => {
                return Err(PipelineError::NoTarget {
                    manifest: manifest.path.display().to_string(),
                });
            }
            (Some(t), true) => {
                let model =
                    TargetModel::load(&manifest.resolve(&t.file), cfg.refine.crease_angle_deg)?;
                let grids = Grids {
                    rgb: (geo.rgb_width as usize, geo.rgb_height as usize),
                    depth: (geo.depth_width as usize, geo.depth_height as usize),
                };
                Some(Refiner::new(cfg.refine, model, grids))
            }
        };
        let network_covariance = network_covariance(&cfg.refine);
        let mut models = Models::load(manifest)?;
        let pool = matmul_pool(cfg.threads.matmul, &cfg.threads.pin_cores).map_err(|source| {
            PipelineError::MatmulPool {
                threads: cfg.threads.matmul,
                source,
            }
        })?;
        for stage in [&mut models.rgb, &mut models.depth, &mut models.recurrent] {
            stage.set_executor(pool.clone());
        }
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
            refiner,
            last_refined: false,
            anchor: None,
            last_refinement: None,
            network_covariance,
            #[cfg(feature = "fault-injection")]
            fault: None,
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
        self.last_refined = false;
        self.anchor = None;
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
        pose: &mut PoseEstimate,
    ) -> Result<Option<Accepted>, ModelError> {
        for _ in 0..self.cfg.tracker.max_recomputes {
            pose.recompute_count += 1;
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
        t_ns: u64,
        first: GateResult,
        pose: &mut PoseEstimate,
    ) -> Result<Outcome, ModelError> {
        let v = match first.verdict {
            Ok(a) => {
                self.state.copy_from(&self.next);
                return Ok(self.accept(frame, t_ns, a, pose));
            }
            Err(v) => v,
        };
        if let Some(a) = self.recompute(pose.seq, t_ns, pose)? {
            let mut o = self.accept(frame, t_ns, a, pose);
            o.flags |= PoseFlags::RECOMPUTED;
            return Ok(o);
        }
        pose.reject_reason = match v {
            GateVerdict::Motion { .. } => NAV_REJECT_GATE_MOTION,
            _ => NAV_REJECT_GATE_SO3,
        };
        let o = self.tracker.reject(t_ns);
        if o.reset_state {
            self.state.reset();
        }
        Ok(o)
    }

    /// An estimate that passed the gates, refined when refinement is on: the tracker takes the
    /// published pose (so that the motion gate and coasting work from the best one).
    fn accept(
        &mut self,
        frame: &FrameView<'_>,
        t_ns: u64,
        a: Accepted,
        pose: &mut PoseEstimate,
    ) -> Outcome {
        let t_ref = Instant::now();
        pose.covariance = self.network_covariance;
        let (mut r, mut t, mut refined) = (a.r, a.t, false);
        if let Some(refiner) = &mut self.refiner {
            // acquisition (not tracking, no refined pose to start from): the wider basin of the
            // tilt hypotheses, at several times a refinement's cost; while tracking, a frame
            // that was not refined is followed by a plain refinement, which keeps the stage's
            // cost bounded by one refinement's on every tracked frame
            let mut out = if self.last_refined || self.tracker.mode() == Mode::Tracking {
                refiner.refine(frame, a.r, a.t)
            } else {
                refiner.acquire(frame, a.r, a.t)
            };
            let mut iterations = out.iterations;
            // a second start when tracking: the last refined pose carried to this frame, kept
            // only when it passes the fit gate and stays within the gate's correction limits
            // of the network's estimate. It gets what the first left of one refinement's
            // iterations, so that a frame never costs more than one start may (the stage's
            // worst case); from the track it may converge in one, so any left is tried. It is
            // tried too when the first passes but ends further from that prediction than
            // `second_start_deg` (a network estimate several degrees off can lead the fit into
            // another minimum that fits about as well), and then the better fit is kept
            let left = refiner.frame_iterations().saturating_sub(iterations);
            let c = refiner.config();
            // the last refined pose carried to this frame at the velocity it was refined with:
            // after frames that were not refined (a failure, or the network's estimate
            // published) the tracker's last pose may be the wrong estimate; after a refined
            // frame this is the tracker's own prediction
            let predicted = self
                .anchor
                .and_then(|a| self.tracker.carry(&a, t_ns, ANCHOR_MAX_AGE_S));
            let disagrees = out.status == NAV_REFINE_OK
                && c.second_start_deg > 0.0
                && predicted.is_some_and(|(rp, _)| {
                    so3::angle_between(&out.r, &rp).to_degrees() > c.second_start_deg
                });
            if (out.status != NAV_REFINE_OK || disagrees)
                && c.second_start
                && left > 0
                && self.tracker.mode() == Mode::Tracking
                && let Some((rp, tp)) = predicted
            {
                let limit = if disagrees {
                    left.min(DISAGREEMENT_ITERATIONS)
                } else {
                    left
                };
                let second = refiner.refine_from_track(frame, rp, tp, limit);
                iterations += second.iterations;
                let o = c.outlier_sigmas;
                if second.status == NAV_REFINE_OK
                    && so3::angle_between(&second.r, &a.r).to_degrees() <= c.max_correction_deg
                    && (second.t - a.t).norm() <= c.max_correction_m
                    && (!disagrees || fit_cost(&second, o) < fit_cost(&out, o))
                {
                    out = second;
                }
            }
            self.last_refinement = Some(out);
            pose.refine_status = out.status;
            pose.refine_iterations = iterations;
            pose.depth_inliers = out.depth.inliers;
            pose.edge_inliers = out.edges.inliers;
            if out.status == NAV_REFINE_OK {
                (r, t, refined) = (out.r, out.t, true);
                pose.covariance = out.covariance;
            }
        }
        pose.latency_us[NAV_STAGE_REFINE] =
            t_ref.elapsed().as_micros().min(u32::MAX as u128) as u32;
        self.last_refined = refined;
        let mut o = self.tracker.accept(t_ns, r, t);
        if refined {
            o.flags |= PoseFlags::REFINED;
            self.anchor = self.tracker.anchor();
        }
        o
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
        let mut pose = PoseEstimate {
            layout_version: NAV_LAYOUT_VERSION,
            seq,
            t_ns,
            model_id: self.manifest.model_id,
            ..PoseEstimate::default()
        };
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
            fill(&mut pose, &o, PoseFlags::FRAME_REJECTED, f.reason());
            lat[NAV_STAGE_TOTAL] = us(t_start);
            pose.latency_us = lat;
            return Ok(FrameResult {
                pose,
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
        pose.orth_residual = first.orth;
        pose.det_r = first.det;
        let gate_reject = first.verdict.err();
        let frame = FrameView::new(header, payload);
        let outcome = self.decide(&frame, t_ns, first, &mut pose)?;
        let reason = pose.reject_reason;
        fill(&mut pose, &outcome, PoseFlags::NONE, reason);
        lat[NAV_STAGE_REFINE] = pose.latency_us[NAV_STAGE_REFINE];
        lat[NAV_STAGE_GATE] = us(t_gate).saturating_sub(lat[NAV_STAGE_REFINE]);
        lat[NAV_STAGE_TOTAL] = us(t_start);
        pose.latency_us = lat;
        Ok(FrameResult {
            pose,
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
