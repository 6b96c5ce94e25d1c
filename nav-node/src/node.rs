//! The node loop: iceoryx2 in, the pipeline, iceoryx2 out. Event-driven (a WaitSet on the
//! frames and command events, an interval for health); no busy spin.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use nav_ipc::{IpcConfig, IpcError};
use nav_msgs::*;

use crate::config::{Config, Pacing};
use crate::pipeline::{FrameResult, Pipeline};

/// CLOCK_MONOTONIC, ns (the clock of `publish_time_ns`, comparable across processes).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Why the node stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Opening services failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The WaitSet failed.
    #[error("waitset: {0}")]
    WaitSet(String),
    /// Publishing failed.
    #[error("{service}: {message}")]
    Publish {
        /// Service.
        service: &'static str,
        /// Cause.
        message: String,
    },
    /// Inference failed (tract).
    #[error(transparent)]
    Model(#[from] crate::inference::ModelError),
}

/// A warning that repeats at most once per interval, saying how many were held back.
#[derive(Debug)]
pub struct RateLimited {
    interval: Duration,
    last: Option<Instant>,
    suppressed: u64,
}

impl RateLimited {
    /// A limiter with `interval` between emissions.
    pub fn new(interval: Duration) -> Self {
        Self {
            interval,
            last: None,
            suppressed: 0,
        }
    }

    /// `Some(suppressed count)` when a warning may be emitted now.
    pub fn allow(&mut self, now: Instant) -> Option<u64> {
        match self.last {
            Some(t) if now.duration_since(t) < self.interval => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last = Some(now);
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }
}

/// The iceoryx2 configuration for `cfg`, environment overriding the file.
pub fn ipc_config(cfg: &Config) -> IpcConfig {
    let env = IpcConfig::from_env();
    let nonempty = |s: &str| (!s.is_empty()).then(|| s.to_owned());
    IpcConfig {
        prefix: env.prefix.or(nonempty(&cfg.services.iox_prefix)),
        config_file: env
            .config_file
            .or(nonempty(&cfg.services.iox_config).map(Into::into)),
    }
}

struct Warnings {
    rejected: RateLimited,
    gate: RateLimited,
    deadline: RateLimited,
}

/// Runs the node until SIGINT/SIGTERM.
pub fn run(cfg: &Config, mut pipeline: Pipeline) -> Result<(), NodeError> {
    let started = Instant::now();
    let ipc = ipc_config(cfg);
    let node = ipc.node("nav-node")?;
    let frames = nav_ipc::frames(&node)?;
    let frames_sub = frames
        .subscriber_builder()
        .buffer_size(NAV_FRAMES_SUBSCRIBER_BUFFER)
        .create()
        .map_err(|e| nav_ipc::port_err(NAV_FRAMES_SERVICE, "subscriber")(&e))?;
    let frames_listener = nav_ipc::listener(&node, NAV_FRAMES_SERVICE)?;
    let pose_pub = nav_ipc::pose(&node)?
        .publisher_builder()
        .create()
        .map_err(|e| nav_ipc::port_err(NAV_POSE_SERVICE, "publisher")(&e))?;
    let pose_notifier = nav_ipc::notifier(&node, NAV_POSE_SERVICE)?;
    let health_pub = nav_ipc::health(&node)?
        .publisher_builder()
        .create()
        .map_err(|e| nav_ipc::port_err(NAV_HEALTH_SERVICE, "publisher")(&e))?;
    let health_notifier = nav_ipc::notifier(&node, NAV_HEALTH_SERVICE)?;
    let server = nav_ipc::command(&node)?
        .server_builder()
        .create()
        .map_err(|e| nav_ipc::port_err(NAV_COMMAND_SERVICE, "server")(&e))?;
    let command_listener = nav_ipc::listener(&node, NAV_COMMAND_SERVICE)?;

    let waitset = WaitSetBuilder::new()
        .create::<nav_ipc::Ipc>()
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let _frames_guard = waitset
        .attach_notification(&frames_listener)
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let _command_guard = waitset
        .attach_notification(&command_listener)
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let health_period = Duration::from_secs_f64(cfg.timing.health_period_ms / 1000.0);
    // commands from clients that do not notify are still served within this poll
    let poll = health_period.min(Duration::from_millis(100));

    let deadline_us = (cfg.timing.deadline_ms * 1000.0) as u64;
    let stale = Duration::from_secs_f64(cfg.timing.input_stale_ms / 1000.0);
    let warn = Duration::from_secs_f64(cfg.logging.warn_interval_ms / 1000.0);
    let mut warnings = Warnings {
        rejected: RateLimited::new(warn),
        gate: RateLimited::new(warn),
        deadline: RateLimited::new(warn),
    };
    let mut last_frame_at: Option<Instant> = None;
    let mut last_processed_seq: Option<u64> = None;
    let mut next_health = Instant::now();
    let mut was_stale = false;
    tracing::info!(
        pacing = ?cfg.timing.pacing,
        prefix = ipc.prefix.as_deref().unwrap_or("(iceoryx2 default)"),
        "nav-node ready: subscribed to {NAV_FRAMES_SERVICE}, publishing {NAV_POSE_SERVICE} and {NAV_HEALTH_SERVICE}, serving {NAV_COMMAND_SERVICE}"
    );
    loop {
        let timeout = next_health
            .saturating_duration_since(Instant::now())
            .min(poll);
        match waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        {
            Ok(WaitSetRunResult::TerminationRequest) | Ok(WaitSetRunResult::Interrupt) => break,
            Ok(_) => {}
            Err(e) => return Err(NodeError::WaitSet(format!("{e:?}"))),
        }
        let _ = frames_listener.try_wait(|_| {});
        let _ = command_listener.try_wait(|_| {});

        // frames: every one in lockstep, the newest in realtime
        loop {
            let mut sample = match frames_sub.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!("{NAV_FRAMES_SERVICE}: receive failed: {e:?}");
                    break;
                }
            };
            let received = Instant::now();
            pipeline.counters.frames_in += 1;
            if cfg.timing.pacing == Pacing::Realtime {
                while let Ok(Some(newer)) = frames_sub.receive() {
                    pipeline.counters.frames_in += 1;
                    sample = newer;
                }
            }
            last_frame_at = Some(received);
            let header = *sample.user_header();
            if let Some(prev) = last_processed_seq
                && header.seq > prev + 1
            {
                pipeline.counters.skipped_frames += header.seq - prev - 1;
            }
            last_processed_seq = Some(header.seq);
            pipeline.counters.last_seq = header.seq;
            pipeline.counters.last_t_ns = header.t_ns;
            let result = pipeline.process(&header, sample.payload())?;
            drop(sample);
            publish_pose(
                &pose_pub,
                &pose_notifier,
                &mut pipeline,
                result,
                received,
                deadline_us,
                &mut warnings,
            )?;
        }

        // commands
        loop {
            let req = match server.receive() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!("{NAV_COMMAND_SERVICE}: receive failed: {e:?}");
                    break;
                }
            };
            let r = *req.payload();
            let status = if r.layout_version != NAV_LAYOUT_VERSION {
                NAV_COMMAND_STATUS_BAD_LAYOUT
            } else {
                match r.command {
                    NAV_COMMAND_RESET => {
                        pipeline.reset();
                        tracing::info!(
                            request_id = r.request_id,
                            "reset command: state zeroed, ACQUIRING"
                        );
                        NAV_COMMAND_STATUS_OK
                    }
                    NAV_COMMAND_STATUS => NAV_COMMAND_STATUS_OK,
                    other => {
                        tracing::warn!(command = other, "unknown command");
                        NAV_COMMAND_STATUS_UNKNOWN
                    }
                }
            };
            let health = health_now(&pipeline, started, last_frame_at, stale);
            let resp = CommandResponse {
                layout_version: NAV_LAYOUT_VERSION,
                status,
                request_id: r.request_id,
                health,
            };
            if let Err(e) = req.send_copy(resp) {
                tracing::warn!("{NAV_COMMAND_SERVICE}: response failed: {e:?}");
            }
        }

        // health at its period
        let now = Instant::now();
        if now >= next_health {
            let h = health_now(&pipeline, started, last_frame_at, stale);
            let is_stale = h.flags & NAV_HEALTH_FLAG_INPUT_STALE != 0;
            if is_stale && !was_stale {
                tracing::warn!(
                    "input stale: no frame on {NAV_FRAMES_SERVICE} for {} ms",
                    h.input_age_ns / 1_000_000
                );
            }
            was_stale = is_stale;
            health_pub.send_copy(h).map_err(|e| NodeError::Publish {
                service: NAV_HEALTH_SERVICE,
                message: format!("{e:?}"),
            })?;
            let _ = health_notifier.notify();
            while next_health <= now {
                next_health += health_period;
            }
        }
    }
    tracing::info!(
        frames_in = pipeline.counters.frames_in,
        poses_out = pipeline.counters.poses_out,
        rejected = pipeline.counters.frames_rejected,
        "nav-node stopping on signal"
    );
    Ok(())
}

fn health_now(
    p: &Pipeline,
    started: Instant,
    last_frame: Option<Instant>,
    stale: Duration,
) -> NodeHealth {
    let age = last_frame.unwrap_or(started).elapsed();
    let mut flags = NAV_HEALTH_FLAG_READY;
    if age > stale {
        flags |= NAV_HEALTH_FLAG_INPUT_STALE;
    }
    p.counters.health(
        p.mode(),
        flags,
        monotonic_ns(),
        started.elapsed().as_nanos() as u64,
        age.as_nanos() as u64,
        p.manifest().model_id,
    )
}

#[allow(clippy::too_many_arguments)]
fn publish_pose(
    publisher: &iceoryx2::port::publisher::Publisher<nav_ipc::Ipc, PoseEstimate, ()>,
    notifier: &iceoryx2::port::notifier::Notifier<nav_ipc::Ipc>,
    pipeline: &mut Pipeline,
    result: FrameResult,
    received: Instant,
    deadline_us: u64,
    w: &mut Warnings,
) -> Result<(), NodeError> {
    let mut pose = result.pose;
    let now = Instant::now();
    if let Some(f) = result.fault
        && let Some(held) = w.rejected.allow(now)
    {
        tracing::warn!(
            seq = pose.seq,
            reason = f.reason(),
            suppressed = held,
            "frame rejected: {f}"
        );
    }
    if let Some(v) = result.gate_reject
        && let Some(held) = w.gate.allow(now)
    {
        tracing::warn!(
            seq = pose.seq,
            recomputes = pose.recompute_count,
            suppressed = held,
            "estimate rejected by the gate: {v:?}"
        );
    }
    let sample = publisher.loan_uninit().map_err(|e| NodeError::Publish {
        service: NAV_POSE_SERVICE,
        message: format!("{e:?}"),
    })?;
    let total_us = received.elapsed().as_micros().min(u32::MAX as u128) as u32;
    pose.latency_us[NAV_STAGE_TOTAL] = total_us;
    pose.publish_time_ns = monotonic_ns();
    sample
        .write_payload(pose)
        .send()
        .map_err(|e| NodeError::Publish {
            service: NAV_POSE_SERVICE,
            message: format!("{e:?}"),
        })?;
    let _ = notifier.notify();
    let c = &mut pipeline.counters;
    c.poses_out += 1;
    c.latency.record(total_us);
    if total_us as u64 > deadline_us {
        c.deadline_misses += 1;
        if let Some(held) = w.deadline.allow(Instant::now()) {
            tracing::warn!(
                seq = pose.seq,
                latency_us = total_us,
                deadline_us,
                suppressed = held,
                "deadline missed"
            );
        }
    }
    Ok(())
}
