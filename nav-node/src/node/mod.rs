//! The node task: the pipeline with the node's health counters, warnings and commands, driven
//! by the iceoryx2 loop of [`ports`] (`on_frame`, `on_published`, `on_command`, `on_health`).
//! The task holds no ports, so its logic is tested without shared memory.

mod health;
mod ports;

use std::time::{Duration, Instant};

use nav_msgs::*;
use nav_pipeline::Pipeline;
use nav_pipeline::inference::ModelError;

pub use health::{Counters, RateLimited};
pub use ports::{checked_ipc_config, ipc_config, run};

use crate::config::Config;
use crate::sys::monotonic_ns;

struct Warnings {
    rejected: RateLimited,
    gate: RateLimited,
    deadline: RateLimited,
}

/// The node between its ports: frames in, poses and health out, commands answered.
pub struct NodeTask {
    pipeline: Pipeline,
    counters: Counters,
    warnings: Warnings,
    started: Instant,
    last_frame_at: Option<Instant>,
    stale: Duration,
    deadline_us: u64,
    was_stale: bool,
}

impl NodeTask {
    /// A task around `pipeline` with the timing and logging settings of `cfg`.
    pub fn new(cfg: &Config, pipeline: Pipeline) -> Self {
        let warn = Duration::from_secs_f64(cfg.logging.warn_interval_ms / 1000.0);
        Self {
            pipeline,
            counters: Counters::default(),
            warnings: Warnings {
                rejected: RateLimited::new(warn),
                gate: RateLimited::new(warn),
                deadline: RateLimited::new(warn),
            },
            started: Instant::now(),
            last_frame_at: None,
            stale: Duration::from_secs_f64(cfg.timing.input_stale_ms / 1000.0),
            deadline_us: (cfg.timing.deadline_ms * 1000.0) as u64,
            was_stale: false,
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// A frame taken at `received` (`received_count` samples came in, the older ones
    /// discarded in realtime pacing): the pose to publish. Faults and gate rejections are
    /// counted and logged, rate-limited; the error is only for a model that fails to run.
    pub fn on_frame(
        &mut self,
        header: &FrameHeader,
        payload: &[u8],
        received: Instant,
        received_count: u64,
    ) -> Result<PoseEstimate, ModelError> {
        let c = &mut self.counters;
        c.frames_in += received_count;
        c.last_seq = header.seq;
        c.last_t_ns = header.t_ns;
        self.last_frame_at = Some(received);
        let result = self.pipeline.process(header, payload)?;
        self.counters.record(header.seq, &result);
        let pose = result.pose;
        if let Some(f) = result.fault
            && let Some(held) = self.warnings.rejected.allow(received)
        {
            tracing::warn!(
                seq = pose.seq,
                reason = f.reason(),
                suppressed = held,
                "frame rejected: {f}"
            );
        }
        if let Some(v) = result.gate_reject
            && let Some(held) = self.warnings.gate.allow(received)
        {
            tracing::warn!(
                seq = pose.seq,
                recomputes = pose.recompute_count,
                suppressed = held,
                "estimate rejected by the gate: {v:?}"
            );
        }
        Ok(pose)
    }

    /// A pose went out with `total_us` from frame received to publish.
    pub fn on_published(&mut self, seq: u64, total_us: u32) {
        let c = &mut self.counters;
        c.poses_out += 1;
        c.latency.record(total_us);
        if u64::from(total_us) > self.deadline_us {
            c.deadline_misses += 1;
            if let Some(held) = self.warnings.deadline.allow(Instant::now()) {
                tracing::warn!(
                    seq,
                    latency_us = total_us,
                    deadline_us = self.deadline_us,
                    suppressed = held,
                    "deadline missed"
                );
            }
        }
    }

    /// The answer to a command (reset, status), with the health at this moment.
    pub fn on_command(&mut self, r: &CommandRequest) -> CommandResponse {
        let status = if r.layout_version != NAV_LAYOUT_VERSION {
            NAV_COMMAND_STATUS_BAD_LAYOUT
        } else {
            match r.command {
                NAV_COMMAND_RESET => {
                    self.pipeline.reset();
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
        CommandResponse {
            layout_version: NAV_LAYOUT_VERSION,
            status,
            request_id: r.request_id,
            health: self.health(),
        }
    }

    /// The periodic health message; says once when the input goes stale.
    pub fn on_health(&mut self) -> NodeHealth {
        let h = self.health();
        let is_stale = h.flags & NAV_HEALTH_FLAG_INPUT_STALE != 0;
        if is_stale && !self.was_stale {
            tracing::warn!(
                "input stale: no frame on {NAV_FRAMES_SERVICE} for {} ms",
                h.input_age_ns / 1_000_000
            );
        }
        self.was_stale = is_stale;
        h
    }

    fn health(&self) -> NodeHealth {
        let age = self.last_frame_at.unwrap_or(self.started).elapsed();
        let mut flags = NAV_HEALTH_FLAG_READY;
        if age > self.stale {
            flags |= NAV_HEALTH_FLAG_INPUT_STALE;
        }
        self.counters.health(
            self.pipeline.mode().wire(),
            flags,
            monotonic_ns(),
            self.started.elapsed().as_nanos() as u64,
            age.as_nanos() as u64,
            self.pipeline.manifest().model_id,
        )
    }
}
