//! # nav-msgs: the wire contract of the relative-navigation node
//!
//! Everything that talks to `nav-node` depends on this crate alone (or on the C header generated
//! from it, `include/nav_msgs.h`). It holds `#[repr(C)]` payloads with fixed-width fields, the
//! iceoryx2 service names, the type names those services are created with, and the layout version.
//! There is no logic here.
//!
//! ## Services
//!
//! | service            | pattern            | payload                         | user header     |
//! |--------------------|--------------------|---------------------------------|-----------------|
//! | [`NAV_FRAMES_SERVICE`]  | publish-subscribe  | `[u8]` (dynamic slice, see below) | [`FrameHeader`] |
//! | [`NAV_POSE_SERVICE`]    | publish-subscribe  | [`PoseEstimate`]                | none            |
//! | [`NAV_HEALTH_SERVICE`]  | publish-subscribe  | [`NodeHealth`]                  | none            |
//! | [`NAV_COMMAND_SERVICE`] | request-response   | [`CommandRequest`] → [`CommandResponse`] | none   |
//!
//! Each publish-subscribe service has an event service of the same name; a publisher notifies
//! it after every send, so a consumer can block on a WaitSet or listener instead of polling.
//!
//! ## Frames of any geometry
//!
//! Frame geometry is runtime configuration, so a frame is a dynamic byte slice described by a
//! typed user header ([`FrameHeader`]). The slice holds two planes, located by
//! [`ImagePlane::offset`] from the start of the payload:
//! - RGB: `u8`, row-major, interleaved R, G, B; `stride` bytes per row ([`NAV_PIXEL_FORMAT_RGB8`]).
//! - depth: `f32` little-endian metres along the camera +Z axis, row-major, `stride` bytes per
//!   row ([`NAV_PIXEL_FORMAT_DEPTH_F32`]); a pixel without a measurement holds [`NAV_DEPTH_INVALID`]
//!   (0.0). NaN or infinity is never valid on the wire.
//!
//! The depth plane's offset is a multiple of [`NAV_FRAME_PLANE_ALIGNMENT`] and the frames service is
//! created with that payload alignment, so a receiver may view the depth plane as `f32` in place.
//! Another camera is a change of the header values, not a recompile.
//!
//! ## Conventions (DESIGN §4)
//! Camera frame C: +Z boresight, +X right, +Y down. Pose: `x_C = R · x_R + t`, R maps target-frame
//! vectors into the camera frame, t is the target origin in C in metres. Quaternions are Hamilton,
//! scalar first (w, x, y, z). Times are `u64` nanoseconds; `t_ns` is the exposure time in the
//! sensor timebase and is carried unchanged from frame to pose.
#![no_std]
#![warn(missing_docs)]

pub mod codes;

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Version of the layouts in this crate; every payload carries it in `layout_version`.
/// A receiver rejects a payload whose version differs from its own.
pub const NAV_LAYOUT_VERSION: u32 = 2;

/// Publish-subscribe (and event) service carrying camera frames to the node.
pub const NAV_FRAMES_SERVICE: &str = "nav/frames";
/// Publish-subscribe (and event) service carrying one [`PoseEstimate`] per processed frame.
pub const NAV_POSE_SERVICE: &str = "nav/pose";
/// Publish-subscribe (and event) service carrying [`NodeHealth`] at 1 Hz.
pub const NAV_HEALTH_SERVICE: &str = "nav/health";
/// Request-response service for [`CommandRequest`] / [`CommandResponse`].
pub const NAV_COMMAND_SERVICE: &str = "nav/command";

/// iceoryx2 type name of [`FrameHeader`] (the frames service's user header).
pub const NAV_FRAME_HEADER_TYPE_NAME: &str = "nav_msgs::FrameHeader";
/// iceoryx2 type name of the frames service's payload element (`u8`, a dynamic slice).
pub const NAV_FRAME_PAYLOAD_TYPE_NAME: &str = "u8";
/// iceoryx2 type name of [`PoseEstimate`].
pub const NAV_POSE_TYPE_NAME: &str = "nav_msgs::PoseEstimate";
/// iceoryx2 type name of [`NodeHealth`].
pub const NAV_HEALTH_TYPE_NAME: &str = "nav_msgs::NodeHealth";
/// iceoryx2 type name of [`CommandRequest`].
pub const NAV_COMMAND_REQUEST_TYPE_NAME: &str = "nav_msgs::CommandRequest";
/// iceoryx2 type name of [`CommandResponse`].
pub const NAV_COMMAND_RESPONSE_TYPE_NAME: &str = "nav_msgs::CommandResponse";

/// Frames service QoS: samples a subscriber buffers before a publisher's backpressure applies.
pub const NAV_FRAMES_SUBSCRIBER_BUFFER: usize = 4;
/// Frames service QoS: no safe overflow, so a lockstep or `max` feeder can wait for the node
/// instead of overwriting frames it has not taken yet; a realtime feeder discards instead.
pub const NAV_FRAMES_SAFE_OVERFLOW: bool = false;
/// Frames service QoS: publishers (a camera driver or feeder, plus one spare).
pub const NAV_FRAMES_MAX_PUBLISHERS: usize = 2;
/// Pose service QoS: samples a subscriber buffers (oldest overwritten; the node never blocks).
pub const NAV_POSE_SUBSCRIBER_BUFFER: usize = 16;
/// Health service QoS: samples a subscriber buffers (oldest overwritten).
pub const NAV_HEALTH_SUBSCRIBER_BUFFER: usize = 4;
/// QoS of every service: subscribers, listeners and clients it accepts.
pub const NAV_MAX_SUBSCRIBERS: usize = 8;

/// Alignment in bytes of the frame payload and of every plane offset inside it.
pub const NAV_FRAME_PLANE_ALIGNMENT: u32 = 8;
/// RGB plane format: 3 × `u8` per pixel, interleaved R, G, B.
pub const NAV_PIXEL_FORMAT_RGB8: u32 = 1;
/// Depth plane format: one little-endian `f32` per pixel, metres along +Z.
pub const NAV_PIXEL_FORMAT_DEPTH_F32: u32 = 2;
/// Depth value of a pixel without a measurement (background, weak texture).
pub const NAV_DEPTH_INVALID: f32 = 0.0;

/// [`FrameHeader::flags`]: the frame was rendered by the simulator, not taken by a camera.
pub const NAV_FRAME_FLAG_SIMULATED: u32 = 1 << 0;

/// Estimator mode ACQUIRING: after start, reset or LOST; LSTM state zeroed, not yet converged.
pub const NAV_MODE_ACQUIRING: u32 = 0;
/// Estimator mode TRACKING: the gate accepted this frame's estimate.
pub const NAV_MODE_TRACKING: u32 = 1;
/// Estimator mode COASTING: the estimate was rejected; the last valid pose is propagated.
pub const NAV_MODE_COASTING: u32 = 2;
/// Estimator mode LOST: too many rejects, a time gap or a sequence regression; state reset.
pub const NAV_MODE_LOST: u32 = 3;

/// [`PoseEstimate::flags`]: the pose passed the gate and may be used by guidance.
pub const NAV_POSE_FLAG_VALID: u32 = 1 << 0;
/// [`PoseEstimate::flags`]: the estimator has converged (past the ACQUIRING frames).
pub const NAV_POSE_FLAG_CONVERGED: u32 = 1 << 1;
/// [`PoseEstimate::flags`]: the pose is the last valid one propagated at constant velocity.
pub const NAV_POSE_FLAG_COASTED: u32 = 1 << 2;
/// [`PoseEstimate::flags`]: the estimate came from a recompute after a first rejection.
pub const NAV_POSE_FLAG_RECOMPUTED: u32 = 1 << 3;
/// [`PoseEstimate::flags`]: the frame itself was rejected before inference (see `reject_reason`).
pub const NAV_POSE_FLAG_FRAME_REJECTED: u32 = 1 << 4;
/// [`PoseEstimate::flags`]: the pose was refined against the target model and passed the fit
/// gate (see `refine_status`); without it a valid pose is the network's estimate.
pub const NAV_POSE_FLAG_REFINED: u32 = 1 << 5;

/// Refinement outcome: not tried (refinement off, or no accepted estimate to refine).
pub const NAV_REFINE_NOT_TRIED: u32 = 0;
/// Refinement outcome: refined; the published pose and covariance are the refinement's.
pub const NAV_REFINE_OK: u32 = 1;
/// Refinement outcome: too few depth pixels matched the model.
pub const NAV_REFINE_FEW_DEPTH: u32 = 2;
/// Refinement outcome: too few model edges matched image edges.
pub const NAV_REFINE_FEW_EDGES: u32 = 3;
/// Refinement outcome: the residuals are too large for their noise.
pub const NAV_REFINE_RESIDUALS: u32 = 4;
/// Refinement outcome: the refined pose moved too far from the network's.
pub const NAV_REFINE_CORRECTION: u32 = 5;
/// Refinement outcome: it did not converge within the iteration limit.
pub const NAV_REFINE_NOT_CONVERGED: u32 = 6;
/// Refinement outcome: the problem is degenerate (the measurements leave two or more of the six
/// degrees of freedom to the network's prior, or the frame's intrinsics are unusable).
pub const NAV_REFINE_DEGENERATE: u32 = 7;
/// Number of slots in [`NodeHealth::refine_failures_by_reason`], indexed by `NAV_REFINE_*`.
pub const NAV_REFINE_REASON_SLOTS: usize = 8;

/// Reject reason: none.
pub const NAV_REJECT_NONE: u32 = 0;
/// Reject reason: `layout_version` differs from [`NAV_LAYOUT_VERSION`].
pub const NAV_REJECT_LAYOUT_VERSION: u32 = 1;
/// Reject reason: image or depth geometry or format differs from the model manifest.
pub const NAV_REJECT_GEOMETRY: u32 = 2;
/// Reject reason: payload shorter than the planes the header describes, or planes overlap.
pub const NAV_REJECT_PAYLOAD_SIZE: u32 = 3;
/// Reject reason: the same `seq` as the previous frame.
pub const NAV_REJECT_SEQ_REPEAT: u32 = 4;
/// Reject reason: `seq` lower than the previous frame's.
pub const NAV_REJECT_SEQ_REGRESSION: u32 = 5;
/// Reject reason: `t_ns` not after the previous frame's.
pub const NAV_REJECT_TIME_REGRESSION: u32 = 6;
/// Reject reason: a depth value is NaN, infinite or negative.
pub const NAV_REJECT_DEPTH_NOT_FINITE: u32 = 7;
/// Reject reason: too few valid depth pixels to see a target.
pub const NAV_REJECT_DEPTH_EMPTY: u32 = 8;
/// Reject reason: the RGB image is blank (all pixels at one value, e.g. all black).
pub const NAV_REJECT_IMAGE_BLANK: u32 = 9;
/// Reject reason: the estimate failed the SO(3) gate even after recompute.
pub const NAV_REJECT_GATE_SO3: u32 = 10;
/// Reject reason: the estimate failed the motion-consistency gate.
pub const NAV_REJECT_GATE_MOTION: u32 = 11;
/// Number of slots in [`NodeHealth::rejected_by_reason`], indexed by the `NAV_REJECT_*` codes
/// (slots past the last code are reserved and stay zero).
pub const NAV_REJECT_REASON_SLOTS: usize = 16;

/// Latency stage index: frame header and payload validation.
pub const NAV_STAGE_VALIDATE: usize = 0;
/// Latency stage index: preprocessing into input tensors.
pub const NAV_STAGE_PREPROCESS: usize = 1;
/// Latency stage index: RGB backbone.
pub const NAV_STAGE_RGB_BACKBONE: usize = 2;
/// Latency stage index: depth backbone.
pub const NAV_STAGE_DEPTH_BACKBONE: usize = 3;
/// Latency stage index: recurrent step and head.
pub const NAV_STAGE_RECURRENT: usize = 4;
/// Latency stage index: SO(3) / motion gate, recompute and mode update.
pub const NAV_STAGE_GATE: usize = 5;
/// Latency stage index: from frame received to pose published (the whole path).
pub const NAV_STAGE_TOTAL: usize = 6;
/// Latency stage index: refinement against the target model and the fit gate.
pub const NAV_STAGE_REFINE: usize = 7;
/// Number of entries in [`PoseEstimate::latency_us`].
pub const NAV_STAGE_COUNT: usize = 8;

/// [`NodeHealth::flags`]: models loaded and warmed up; the node processes frames.
pub const NAV_HEALTH_FLAG_READY: u32 = 1 << 0;
/// [`NodeHealth::flags`]: no frame arrived within the configured staleness limit.
pub const NAV_HEALTH_FLAG_INPUT_STALE: u32 = 1 << 1;

/// [`CommandRequest::command`]: zero the estimator state and go to ACQUIRING.
pub const NAV_COMMAND_RESET: u32 = 1;
/// [`CommandRequest::command`]: return the current health without changing anything.
pub const NAV_COMMAND_STATUS: u32 = 2;
/// [`CommandResponse::status`]: the command was carried out.
pub const NAV_COMMAND_STATUS_OK: u32 = 0;
/// [`CommandResponse::status`]: the command code is not known to this node.
pub const NAV_COMMAND_STATUS_UNKNOWN: u32 = 1;
/// [`CommandResponse::status`]: the request's `layout_version` differs from the node's.
pub const NAV_COMMAND_STATUS_BAD_LAYOUT: u32 = 2;

/// One image plane inside the frame payload.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("nav_msgs::ImagePlane")]
pub struct ImagePlane {
    /// Byte offset of the first row from the start of the payload (multiple of 8).
    pub offset: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels (rows).
    pub height: u32,
    /// Bytes per row, at least `width` × bytes per pixel.
    pub stride: u32,
    /// `NAV_PIXEL_FORMAT_*` code.
    pub format: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl ImagePlane {
    /// Bytes the plane occupies in the payload (`stride` × `height`).
    pub const fn byte_len(&self) -> u64 {
        self.stride as u64 * self.height as u64
    }
}

/// User header of the frames service: what the `[u8]` payload holds.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nav_msgs::FrameHeader")]
pub struct FrameHeader {
    /// [`NAV_LAYOUT_VERSION`] of the sender.
    pub layout_version: u32,
    /// `NAV_FRAME_FLAG_*` bits.
    pub flags: u32,
    /// Frame sequence number, +1 per frame from the sensor; gaps mean dropped frames.
    pub seq: u64,
    /// Exposure time, ns, sensor timebase (carried unchanged into the pose).
    pub t_ns: u64,
    /// RGB plane ([`NAV_PIXEL_FORMAT_RGB8`]).
    pub rgb: ImagePlane,
    /// Depth plane ([`NAV_PIXEL_FORMAT_DEPTH_F32`]), usually half the RGB resolution.
    pub depth: ImagePlane,
    /// Pinhole focal length along x, pixels of the RGB image.
    pub fx: f32,
    /// Pinhole focal length along y, pixels of the RGB image.
    pub fy: f32,
    /// Principal point x, pixels of the RGB image.
    pub cx: f32,
    /// Principal point y, pixels of the RGB image.
    pub cy: f32,
    /// Length in bytes of the payload slice.
    pub payload_len: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// One relative pose per processed frame, published on [`NAV_POSE_SERVICE`].
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nav_msgs::PoseEstimate")]
pub struct PoseEstimate {
    /// [`NAV_LAYOUT_VERSION`] of the sender.
    pub layout_version: u32,
    /// `NAV_MODE_*` after this frame.
    pub mode: u32,
    /// `seq` of the frame this pose answers.
    pub seq: u64,
    /// Exposure time of that frame, ns, sensor timebase.
    pub t_ns: u64,
    /// Monotonic clock (CLOCK_MONOTONIC) at publish, ns.
    pub publish_time_ns: u64,
    /// Age of the pose, ns: 0 for a fresh estimate, time since the last valid one when coasting.
    pub age_ns: u64,
    /// `NAV_POSE_FLAG_*` bits.
    pub flags: u32,
    /// Recomputes tried for this frame.
    pub recompute_count: u32,
    /// Consecutive rejected frames up to and including this one.
    pub consecutive_rejects: u32,
    /// `NAV_REJECT_*` code for this frame, [`NAV_REJECT_NONE`] if it was accepted.
    pub reject_reason: u32,
    /// Rotation R (target → camera), row-major 3×3.
    pub r: [f64; 9],
    /// Quaternion of R, Hamilton, (w, x, y, z), w ≥ 0.
    pub q: [f64; 4],
    /// Translation t, target origin in the camera frame, metres.
    pub t: [f64; 3],
    /// Gate residual ‖RᵀR − I‖_F of the raw (unprojected) network output.
    pub orth_residual: f64,
    /// Gate residual det R of the raw network output.
    pub det_r: f64,
    /// Per-stage latency, µs, indexed by `NAV_STAGE_*` (unused slots zero).
    pub latency_us: [u32; NAV_STAGE_COUNT],
    /// Model id: the first 8 bytes of the model manifest's sha256, big-endian.
    pub model_id: u64,
    /// Covariance of the pose, row-major 6×6: a small rotation vector δθ in the camera frame
    /// (R_true = exp([δθ]×)·R), rad², then t, m²; the measurement noise for a navigation filter.
    /// From the refinement's information matrix when `NAV_POSE_FLAG_REFINED`, else the network's
    /// measured error. A pose without `NAV_POSE_FLAG_VALID` carries +∞ on the diagonal.
    pub covariance: [[f64; 6]; 6],
    /// `NAV_REFINE_*` outcome of the refinement for this frame.
    pub refine_status: u32,
    /// Gauss-Newton iterations the refinement took, all its starts together (tracking: at most
    /// `max_iterations + contour_iterations`; an acquisition's other starts: up to 6× that).
    pub refine_iterations: u32,
    /// Depth pixels the refinement used (inliers).
    pub depth_inliers: u32,
    /// Image edge points the refinement used (inliers).
    pub edge_inliers: u32,
}

/// Node telemetry, published on [`NAV_HEALTH_SERVICE`] at 1 Hz and returned by commands.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nav_msgs::NodeHealth")]
pub struct NodeHealth {
    /// [`NAV_LAYOUT_VERSION`] of the sender.
    pub layout_version: u32,
    /// Current `NAV_MODE_*`.
    pub mode: u32,
    /// Monotonic clock at publish, ns.
    pub publish_time_ns: u64,
    /// Time since the node started, ns (monotonic).
    pub uptime_ns: u64,
    /// `NAV_HEALTH_FLAG_*` bits.
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Frames received on the frames service.
    pub frames_in: u64,
    /// Poses published.
    pub poses_out: u64,
    /// Frames rejected before inference, all reasons.
    pub frames_rejected: u64,
    /// Rejected frames and estimates by `NAV_REJECT_*` code.
    pub rejected_by_reason: [u64; NAV_REJECT_REASON_SLOTS],
    /// Estimates rejected by the SO(3) gate (first attempt).
    pub gate_rejects: u64,
    /// Recomputes tried.
    pub recomputes: u64,
    /// Frames whose processing exceeded the configured deadline.
    pub deadline_misses: u64,
    /// Frames skipped in realtime pacing (newer frames were waiting).
    pub skipped_frames: u64,
    /// `seq` of the last frame received.
    pub last_seq: u64,
    /// `t_ns` of the last frame received.
    pub last_t_ns: u64,
    /// Monotonic time since the last frame was received, ns.
    pub input_age_ns: u64,
    /// Frame-to-pose latency percentiles since start, µs: p50.
    pub latency_p50_us: u32,
    /// Latency p99, µs.
    pub latency_p99_us: u32,
    /// Latency maximum, µs.
    pub latency_max_us: u32,
    /// Reserved, zero.
    pub reserved2: u32,
    /// Model id (see [`PoseEstimate::model_id`]).
    pub model_id: u64,
    /// Poses published refined (`NAV_POSE_FLAG_REFINED`).
    pub refined: u64,
    /// Refinements that failed the fit gate, by `NAV_REFINE_*` code.
    pub refine_failures_by_reason: [u64; NAV_REFINE_REASON_SLOTS],
}

/// A command to the node on [`NAV_COMMAND_SERVICE`].
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("nav_msgs::CommandRequest")]
pub struct CommandRequest {
    /// [`NAV_LAYOUT_VERSION`] of the sender.
    pub layout_version: u32,
    /// `NAV_COMMAND_*` code.
    pub command: u32,
    /// Chosen by the client, echoed in the response.
    pub request_id: u64,
}

/// The node's answer to a [`CommandRequest`].
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nav_msgs::CommandResponse")]
pub struct CommandResponse {
    /// [`NAV_LAYOUT_VERSION`] of the node.
    pub layout_version: u32,
    /// `NAV_COMMAND_STATUS_*` code.
    pub status: u32,
    /// The request's `request_id`.
    pub request_id: u64,
    /// Health after the command was carried out.
    pub health: NodeHealth,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(unsafe_code)] // `type_name` is an unsafe trait fn of iceoryx2
    fn type_names_match_the_published_constants() {
        // Other languages connect by these names; a rename here would break every consumer.
        // SAFETY: `type_name` only returns a static string; the trait is unsafe to implement
        // (a wrong name breaks the layout check), not to call.
        unsafe {
            assert_eq!(FrameHeader::type_name(), NAV_FRAME_HEADER_TYPE_NAME);
            assert_eq!(PoseEstimate::type_name(), NAV_POSE_TYPE_NAME);
            assert_eq!(NodeHealth::type_name(), NAV_HEALTH_TYPE_NAME);
            assert_eq!(CommandRequest::type_name(), NAV_COMMAND_REQUEST_TYPE_NAME);
            assert_eq!(CommandResponse::type_name(), NAV_COMMAND_RESPONSE_TYPE_NAME);
            assert_eq!(u8::type_name(), NAV_FRAME_PAYLOAD_TYPE_NAME);
        }
    }

    #[test]
    fn payloads_have_no_implicit_padding() {
        // Explicit reserved fields keep every byte defined, so a C struct of the same fields
        // has the same layout on every ABI the node targets.
        assert_eq!(core::mem::size_of::<ImagePlane>(), 6 * 4);
        assert_eq!(
            core::mem::size_of::<FrameHeader>(),
            4 + 4 + 8 + 8 + 24 + 24 + 16 + 8
        );
        assert_eq!(
            core::mem::size_of::<PoseEstimate>(),
            8 + 4 * 8
                + 4 * 4
                + 9 * 8
                + 4 * 8
                + 3 * 8
                + 2 * 8
                + NAV_STAGE_COUNT * 4
                + 8
                + 36 * 8
                + 16
        );
        assert_eq!(
            core::mem::size_of::<NodeHealth>(),
            8 + 16
                + 8
                + 3 * 8
                + NAV_REJECT_REASON_SLOTS * 8
                + 7 * 8
                + 16
                + 8
                + 8
                + NAV_REFINE_REASON_SLOTS * 8
        );
        assert_eq!(
            core::mem::size_of::<CommandResponse>(),
            16 + core::mem::size_of::<NodeHealth>()
        );
    }

    #[test]
    fn stage_indices_fit_the_latency_array() {
        let stages = [
            NAV_STAGE_VALIDATE,
            NAV_STAGE_PREPROCESS,
            NAV_STAGE_RGB_BACKBONE,
            NAV_STAGE_DEPTH_BACKBONE,
            NAV_STAGE_RECURRENT,
            NAV_STAGE_GATE,
            NAV_STAGE_TOTAL,
            NAV_STAGE_REFINE,
        ];
        assert!(stages.iter().all(|&s| s < NAV_STAGE_COUNT));
        assert!((NAV_REJECT_GATE_MOTION as usize) < NAV_REJECT_REASON_SLOTS);
        assert!((NAV_REFINE_DEGENERATE as usize) < NAV_REFINE_REASON_SLOTS);
    }
}
