//! The node's health counters (owned by the node task, never by the pipeline) and its
//! rate-limited warnings. Fixed size: nothing allocates after start-up.

use std::time::{Duration, Instant};

use nav_msgs::*;
use nav_pipeline::FrameResult;
use nav_pipeline::frame::FrameFault;
use nav_stats::LatencyHistogram;

/// Everything health reports.
#[derive(Debug, Clone, Default)]
pub struct Counters {
    /// Frames received.
    pub frames_in: u64,
    /// Poses published.
    pub poses_out: u64,
    /// Frames rejected before inference.
    pub frames_rejected: u64,
    /// By `NAV_REJECT_*`.
    pub rejected_by_reason: [u64; NAV_REJECT_REASON_SLOTS],
    /// Gate rejections (first attempt).
    pub gate_rejects: u64,
    /// Recomputes.
    pub recomputes: u64,
    /// Deadline overruns.
    pub deadline_misses: u64,
    /// Frames skipped: sequence numbers missing between two frames of the stream.
    pub skipped_frames: u64,
    /// Seq of the last frame whose header was the contract's (the stream's position).
    pub stream_seq: Option<u64>,
    /// Last frame's seq, as received.
    pub last_seq: u64,
    /// Last frame's time, as received.
    pub last_t_ns: u64,
    /// Frame-to-pose latency.
    pub latency: LatencyHistogram,
    /// Poses published refined.
    pub refined: u64,
    /// Refinements that failed the fit gate, by `NAV_REFINE_*`.
    pub refine_failures_by_reason: [u64; NAV_REFINE_REASON_SLOTS],
}

impl Counters {
    /// Counts a rejection by reason.
    pub fn count_reject(&mut self, reason: u32) {
        if let Some(slot) = self.rejected_by_reason.get_mut(reason as usize) {
            *slot += 1;
        }
    }

    /// Counts what the pipeline made of one frame with sequence number `seq`.
    pub fn record(&mut self, seq: u64, r: &FrameResult) {
        if let Some(f) = &r.fault {
            self.frames_rejected += 1;
            self.count_reject(f.reason());
        } else if r.pose.reject_reason != NAV_REJECT_NONE {
            self.count_reject(r.pose.reject_reason);
        }
        self.gate_rejects += u64::from(r.gate_reject.is_some());
        self.recomputes += u64::from(r.pose.recompute_count);
        match r.pose.refine_status {
            NAV_REFINE_NOT_TRIED => {}
            NAV_REFINE_OK => self.refined += 1,
            reason => {
                if let Some(slot) = self.refine_failures_by_reason.get_mut(reason as usize) {
                    *slot += 1;
                }
            }
        }
        self.count_skips(seq, r.fault.as_ref());
    }

    /// Skipped frames are gaps in the sequence numbers of frames whose header was the
    /// contract's: a malformed header's seq says nothing about the stream, and a regression
    /// (a restarted sensor) starts a new stream. Saturating: no seq can wrap a counter.
    fn count_skips(&mut self, seq: u64, fault: Option<&FrameFault>) {
        match fault {
            Some(
                FrameFault::LayoutVersion { .. }
                | FrameFault::Geometry { .. }
                | FrameFault::Intrinsics { .. }
                | FrameFault::Payload { .. },
            ) => return,
            Some(FrameFault::SeqRegression { .. }) => {}
            _ => {
                if let Some(prev) = self.stream_seq {
                    let gap = seq.saturating_sub(prev).saturating_sub(1);
                    self.skipped_frames = self.skipped_frames.saturating_add(gap);
                }
            }
        }
        if self.stream_seq.is_none_or(|prev| seq > prev)
            || matches!(fault, Some(FrameFault::SeqRegression { .. }))
        {
            self.stream_seq = Some(seq);
        }
    }

    /// The health message.
    pub fn health(
        &self,
        mode: u32,
        flags: u32,
        publish_time_ns: u64,
        uptime_ns: u64,
        input_age_ns: u64,
        model_id: u64,
    ) -> NodeHealth {
        NodeHealth {
            layout_version: NAV_LAYOUT_VERSION,
            mode,
            publish_time_ns,
            uptime_ns,
            flags,
            reserved: 0,
            frames_in: self.frames_in,
            poses_out: self.poses_out,
            frames_rejected: self.frames_rejected,
            rejected_by_reason: self.rejected_by_reason,
            gate_rejects: self.gate_rejects,
            recomputes: self.recomputes,
            deadline_misses: self.deadline_misses,
            skipped_frames: self.skipped_frames,
            last_seq: self.last_seq,
            last_t_ns: self.last_t_ns,
            input_age_ns,
            latency_p50_us: self.latency.quantile(0.5),
            latency_p99_us: self.latency.quantile(0.99),
            latency_max_us: self.latency.max(),
            reserved2: 0,
            model_id,
            refined: self.refined,
            refine_failures_by_reason: self.refine_failures_by_reason,
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn result(fault: Option<FrameFault>) -> FrameResult {
        FrameResult {
            pose: PoseEstimate::default(),
            fault,
            gate_reject: None,
        }
    }

    #[test]
    fn skips_count_gaps_of_the_stream_and_a_garbage_header_cannot_wrap_them() {
        let mut c = Counters::default();
        c.record(0, &result(None));
        c.record(3, &result(None));
        assert_eq!(c.skipped_frames, 2);
        // a malformed header with an absurd seq, then u64::MAX: neither counts nor moves the stream
        let bad = FrameFault::LayoutVersion { got: 99 };
        c.record(i64::MAX as u64, &result(Some(bad)));
        c.record(u64::MAX, &result(Some(bad)));
        assert_eq!((c.skipped_frames, c.stream_seq), (2, Some(3)));
        c.record(5, &result(None));
        assert_eq!(c.skipped_frames, 3);
        // a restarted sensor: a new stream from its first seq, no skips counted backwards
        let restart = FrameFault::SeqRegression {
            seq: 0,
            previous: 5,
        };
        c.record(0, &result(Some(restart)));
        c.record(1, &result(None));
        assert_eq!((c.skipped_frames, c.stream_seq), (3, Some(1)));
        // a repeated seq is not a skip and does not move the stream
        c.record(1, &result(Some(FrameFault::SeqRepeat { seq: 1 })));
        assert_eq!(c.skipped_frames, 3);
        // even a valid header at u64::MAX after 1 saturates instead of wrapping
        c.record(u64::MAX, &result(None));
        c.record(u64::MAX, &result(None));
        assert_eq!(c.skipped_frames, u64::MAX);
        assert_eq!(c.frames_rejected, 4);
    }

    #[test]
    fn refinements_and_their_failures_are_counted_by_reason() {
        let mut c = Counters::default();
        for (seq, status) in [
            (0, NAV_REFINE_OK),
            (1, NAV_REFINE_FEW_EDGES),
            (2, NAV_REFINE_OK),
            (3, NAV_REFINE_NOT_TRIED),
            (4, NAV_REFINE_FEW_EDGES),
        ] {
            let mut r = result(None);
            r.pose.refine_status = status;
            c.record(seq, &r);
        }
        let h = c.health(0, 0, 0, 0, 0, 0);
        assert_eq!(h.refined, 2);
        assert_eq!(
            h.refine_failures_by_reason[NAV_REFINE_FEW_EDGES as usize],
            2
        );
        assert_eq!(h.refine_failures_by_reason.iter().sum::<u64>(), 2);
    }
}
