/* nav_msgs.h: wire contract of nav-node (iceoryx2 payloads, service and type names).
* Generated from nav-node/msgs/src/lib.rs by `cargo run -p nav-msgs-gen`; do not edit.
* C11; C++ through the same declarations. Units and conventions: see nav-msgs. */

#ifndef NAV_MSGS_H
#define NAV_MSGS_H

#include <stddef.h>
#include <stdint.h>
#include <stdbool.h>

/**
 * Version of the layouts in this crate; every payload carries it in `layout_version`.
 * A receiver rejects a payload whose version differs from its own.
 */
#define NAV_LAYOUT_VERSION 2

/**
 * Frames service QoS: samples a subscriber buffers before a publisher's backpressure applies.
 */
#define NAV_FRAMES_SUBSCRIBER_BUFFER 4

/**
 * Frames service QoS: no safe overflow, so a lockstep or `max` feeder can wait for the node
 * instead of overwriting frames it has not taken yet; a realtime feeder discards instead.
 */
#define NAV_FRAMES_SAFE_OVERFLOW false

/**
 * Frames service QoS: publishers (a camera driver or feeder, plus one spare).
 */
#define NAV_FRAMES_MAX_PUBLISHERS 2

/**
 * Pose service QoS: samples a subscriber buffers (oldest overwritten; the node never blocks).
 */
#define NAV_POSE_SUBSCRIBER_BUFFER 16

/**
 * Health service QoS: samples a subscriber buffers (oldest overwritten).
 */
#define NAV_HEALTH_SUBSCRIBER_BUFFER 4

/**
 * QoS of every service: subscribers, listeners and clients it accepts.
 */
#define NAV_MAX_SUBSCRIBERS 8

/**
 * Alignment in bytes of the frame payload and of every plane offset inside it.
 */
#define NAV_FRAME_PLANE_ALIGNMENT 8

/**
 * RGB plane format: 3 × `u8` per pixel, interleaved R, G, B.
 */
#define NAV_PIXEL_FORMAT_RGB8 1

/**
 * Depth plane format: one little-endian `f32` per pixel, metres along +Z.
 */
#define NAV_PIXEL_FORMAT_DEPTH_F32 2

/**
 * Depth value of a pixel without a measurement (background, weak texture).
 */
#define NAV_DEPTH_INVALID 0.0

/**
 * [`FrameHeader::flags`]: the frame was rendered by the simulator, not taken by a camera.
 */
#define NAV_FRAME_FLAG_SIMULATED (1 << 0)

/**
 * Estimator mode ACQUIRING: after start, reset or LOST; LSTM state zeroed, not yet converged.
 */
#define NAV_MODE_ACQUIRING 0

/**
 * Estimator mode TRACKING: the gate accepted this frame's estimate.
 */
#define NAV_MODE_TRACKING 1

/**
 * Estimator mode COASTING: the estimate was rejected; the last valid pose is propagated.
 */
#define NAV_MODE_COASTING 2

/**
 * Estimator mode LOST: too many rejects, a time gap or a sequence regression; state reset.
 */
#define NAV_MODE_LOST 3

/**
 * [`PoseEstimate::flags`]: the pose passed the gate and may be used by guidance.
 */
#define NAV_POSE_FLAG_VALID (1 << 0)

/**
 * [`PoseEstimate::flags`]: the estimator has converged (past the ACQUIRING frames).
 */
#define NAV_POSE_FLAG_CONVERGED (1 << 1)

/**
 * [`PoseEstimate::flags`]: the pose is the last valid one propagated at constant velocity.
 */
#define NAV_POSE_FLAG_COASTED (1 << 2)

/**
 * [`PoseEstimate::flags`]: the estimate came from a recompute after a first rejection.
 */
#define NAV_POSE_FLAG_RECOMPUTED (1 << 3)

/**
 * [`PoseEstimate::flags`]: the frame itself was rejected before inference (see `reject_reason`).
 */
#define NAV_POSE_FLAG_FRAME_REJECTED (1 << 4)

/**
 * [`PoseEstimate::flags`]: the pose was refined against the target model and passed the fit
 * gate (see `refine_status`); without it a valid pose is the network's estimate.
 */
#define NAV_POSE_FLAG_REFINED (1 << 5)

/**
 * Refinement outcome: not tried (refinement off, or no accepted estimate to refine).
 */
#define NAV_REFINE_NOT_TRIED 0

/**
 * Refinement outcome: refined; the published pose and covariance are the refinement's.
 */
#define NAV_REFINE_OK 1

/**
 * Refinement outcome: too few depth pixels matched the model.
 */
#define NAV_REFINE_FEW_DEPTH 2

/**
 * Refinement outcome: too few model edges matched image edges.
 */
#define NAV_REFINE_FEW_EDGES 3

/**
 * Refinement outcome: the residuals are too large for their noise.
 */
#define NAV_REFINE_RESIDUALS 4

/**
 * Refinement outcome: the refined pose moved too far from the network's.
 */
#define NAV_REFINE_CORRECTION 5

/**
 * Refinement outcome: it did not converge within the iteration limit.
 */
#define NAV_REFINE_NOT_CONVERGED 6

/**
 * Refinement outcome: the problem is degenerate (the measurements leave two or more of the six
 * degrees of freedom to the network's prior, or the frame's intrinsics are unusable).
 */
#define NAV_REFINE_DEGENERATE 7

/**
 * Number of slots in [`NodeHealth::refine_failures_by_reason`], indexed by `NAV_REFINE_*`.
 */
#define NAV_REFINE_REASON_SLOTS 8

/**
 * Reject reason: none.
 */
#define NAV_REJECT_NONE 0

/**
 * Reject reason: `layout_version` differs from [`NAV_LAYOUT_VERSION`].
 */
#define NAV_REJECT_LAYOUT_VERSION 1

/**
 * Reject reason: image or depth geometry or format differs from the model manifest.
 */
#define NAV_REJECT_GEOMETRY 2

/**
 * Reject reason: payload shorter than the planes the header describes, or planes overlap.
 */
#define NAV_REJECT_PAYLOAD_SIZE 3

/**
 * Reject reason: the same `seq` as the previous frame.
 */
#define NAV_REJECT_SEQ_REPEAT 4

/**
 * Reject reason: `seq` lower than the previous frame's.
 */
#define NAV_REJECT_SEQ_REGRESSION 5

/**
 * Reject reason: `t_ns` not after the previous frame's.
 */
#define NAV_REJECT_TIME_REGRESSION 6

/**
 * Reject reason: a depth value is NaN, infinite or negative.
 */
#define NAV_REJECT_DEPTH_NOT_FINITE 7

/**
 * Reject reason: too few valid depth pixels to see a target.
 */
#define NAV_REJECT_DEPTH_EMPTY 8

/**
 * Reject reason: the RGB image is blank (all pixels at one value, e.g. all black).
 */
#define NAV_REJECT_IMAGE_BLANK 9

/**
 * Reject reason: the estimate failed the SO(3) gate even after recompute.
 */
#define NAV_REJECT_GATE_SO3 10

/**
 * Reject reason: the estimate failed the motion-consistency gate.
 */
#define NAV_REJECT_GATE_MOTION 11

/**
 * Number of slots in [`NodeHealth::rejected_by_reason`], indexed by the `NAV_REJECT_*` codes
 * (slots past the last code are reserved and stay zero).
 */
#define NAV_REJECT_REASON_SLOTS 16

/**
 * Latency stage index: frame header and payload validation.
 */
#define NAV_STAGE_VALIDATE 0

/**
 * Latency stage index: preprocessing into input tensors.
 */
#define NAV_STAGE_PREPROCESS 1

/**
 * Latency stage index: RGB backbone.
 */
#define NAV_STAGE_RGB_BACKBONE 2

/**
 * Latency stage index: depth backbone.
 */
#define NAV_STAGE_DEPTH_BACKBONE 3

/**
 * Latency stage index: recurrent step and head.
 */
#define NAV_STAGE_RECURRENT 4

/**
 * Latency stage index: SO(3) / motion gate, recompute and mode update.
 */
#define NAV_STAGE_GATE 5

/**
 * Latency stage index: from frame received to pose published (the whole path).
 */
#define NAV_STAGE_TOTAL 6

/**
 * Latency stage index: refinement against the target model and the fit gate.
 */
#define NAV_STAGE_REFINE 7

/**
 * Number of entries in [`PoseEstimate::latency_us`].
 */
#define NAV_STAGE_COUNT 8

/**
 * [`NodeHealth::flags`]: models loaded and warmed up; the node processes frames.
 */
#define NAV_HEALTH_FLAG_READY (1 << 0)

/**
 * [`NodeHealth::flags`]: no frame arrived within the configured staleness limit.
 */
#define NAV_HEALTH_FLAG_INPUT_STALE (1 << 1)

/**
 * [`CommandRequest::command`]: zero the estimator state and go to ACQUIRING.
 */
#define NAV_COMMAND_RESET 1

/**
 * [`CommandRequest::command`]: return the current health without changing anything.
 */
#define NAV_COMMAND_STATUS 2

/**
 * [`CommandResponse::status`]: the command was carried out.
 */
#define NAV_COMMAND_STATUS_OK 0

/**
 * [`CommandResponse::status`]: the command code is not known to this node.
 */
#define NAV_COMMAND_STATUS_UNKNOWN 1

/**
 * [`CommandResponse::status`]: the request's `layout_version` differs from the node's.
 */
#define NAV_COMMAND_STATUS_BAD_LAYOUT 2

/**
 * One image plane inside the frame payload.
 */
typedef struct NavImagePlane {
  /**
   * Byte offset of the first row from the start of the payload (multiple of 8).
   */
  uint32_t offset;
  /**
   * Width in pixels.
   */
  uint32_t width;
  /**
   * Height in pixels (rows).
   */
  uint32_t height;
  /**
   * Bytes per row, at least `width` × bytes per pixel.
   */
  uint32_t stride;
  /**
   * `NAV_PIXEL_FORMAT_*` code.
   */
  uint32_t format;
  /**
   * Reserved, zero.
   */
  uint32_t reserved;
} NavImagePlane;

/**
 * User header of the frames service: what the `[u8]` payload holds.
 */
typedef struct NavFrameHeader {
  /**
   * [`NAV_LAYOUT_VERSION`] of the sender.
   */
  uint32_t layout_version;
  /**
   * `NAV_FRAME_FLAG_*` bits.
   */
  uint32_t flags;
  /**
   * Frame sequence number, +1 per frame from the sensor; gaps mean dropped frames.
   */
  uint64_t seq;
  /**
   * Exposure time, ns, sensor timebase (carried unchanged into the pose).
   */
  uint64_t t_ns;
  /**
   * RGB plane ([`NAV_PIXEL_FORMAT_RGB8`]).
   */
  struct NavImagePlane rgb;
  /**
   * Depth plane ([`NAV_PIXEL_FORMAT_DEPTH_F32`]), usually half the RGB resolution.
   */
  struct NavImagePlane depth;
  /**
   * Pinhole focal length along x, pixels of the RGB image.
   */
  float fx;
  /**
   * Pinhole focal length along y, pixels of the RGB image.
   */
  float fy;
  /**
   * Principal point x, pixels of the RGB image.
   */
  float cx;
  /**
   * Principal point y, pixels of the RGB image.
   */
  float cy;
  /**
   * Length in bytes of the payload slice.
   */
  uint32_t payload_len;
  /**
   * Reserved, zero.
   */
  uint32_t reserved;
} NavFrameHeader;

/**
 * One relative pose per processed frame, published on [`NAV_POSE_SERVICE`].
 */
typedef struct NavPoseEstimate {
  /**
   * [`NAV_LAYOUT_VERSION`] of the sender.
   */
  uint32_t layout_version;
  /**
   * `NAV_MODE_*` after this frame.
   */
  uint32_t mode;
  /**
   * `seq` of the frame this pose answers.
   */
  uint64_t seq;
  /**
   * Exposure time of that frame, ns, sensor timebase.
   */
  uint64_t t_ns;
  /**
   * Monotonic clock (CLOCK_MONOTONIC) at publish, ns.
   */
  uint64_t publish_time_ns;
  /**
   * Age of the pose, ns: 0 for a fresh estimate, time since the last valid one when coasting.
   */
  uint64_t age_ns;
  /**
   * `NAV_POSE_FLAG_*` bits.
   */
  uint32_t flags;
  /**
   * Recomputes tried for this frame.
   */
  uint32_t recompute_count;
  /**
   * Consecutive rejected frames up to and including this one.
   */
  uint32_t consecutive_rejects;
  /**
   * `NAV_REJECT_*` code for this frame, [`NAV_REJECT_NONE`] if it was accepted.
   */
  uint32_t reject_reason;
  /**
   * Rotation R (target → camera), row-major 3×3.
   */
  double r[9];
  /**
   * Quaternion of R, Hamilton, (w, x, y, z), w ≥ 0.
   */
  double q[4];
  /**
   * Translation t, target origin in the camera frame, metres.
   */
  double t[3];
  /**
   * Gate residual ‖RᵀR − I‖_F of the raw (unprojected) network output.
   */
  double orth_residual;
  /**
   * Gate residual det R of the raw network output.
   */
  double det_r;
  /**
   * Per-stage latency, µs, indexed by `NAV_STAGE_*` (unused slots zero).
   */
  uint32_t latency_us[NAV_STAGE_COUNT];
  /**
   * Model id: the first 8 bytes of the model manifest's sha256, big-endian.
   */
  uint64_t model_id;
  /**
   * Covariance of the pose, row-major 6×6: a small rotation vector δθ in the camera frame
   * (R_true = exp([δθ]×)·R), rad², then t, m²; the measurement noise for a navigation filter.
   * From the refinement's information matrix when `NAV_POSE_FLAG_REFINED`, else the network's
   * measured error. A pose without `NAV_POSE_FLAG_VALID` carries +∞ on the diagonal.
   */
  double covariance[6][6];
  /**
   * `NAV_REFINE_*` outcome of the refinement for this frame.
   */
  uint32_t refine_status;
  /**
   * Gauss-Newton iterations the refinement took, all its starts together (tracking: at most
   * `max_iterations + contour_iterations`; an acquisition's other starts: up to 6× that).
   */
  uint32_t refine_iterations;
  /**
   * Depth pixels the refinement used (inliers).
   */
  uint32_t depth_inliers;
  /**
   * Image edge points the refinement used (inliers).
   */
  uint32_t edge_inliers;
} NavPoseEstimate;

/**
 * Node telemetry, published on [`NAV_HEALTH_SERVICE`] at 1 Hz and returned by commands.
 */
typedef struct NavNodeHealth {
  /**
   * [`NAV_LAYOUT_VERSION`] of the sender.
   */
  uint32_t layout_version;
  /**
   * Current `NAV_MODE_*`.
   */
  uint32_t mode;
  /**
   * Monotonic clock at publish, ns.
   */
  uint64_t publish_time_ns;
  /**
   * Time since the node started, ns (monotonic).
   */
  uint64_t uptime_ns;
  /**
   * `NAV_HEALTH_FLAG_*` bits.
   */
  uint32_t flags;
  /**
   * Reserved, zero.
   */
  uint32_t reserved;
  /**
   * Frames received on the frames service.
   */
  uint64_t frames_in;
  /**
   * Poses published.
   */
  uint64_t poses_out;
  /**
   * Frames rejected before inference, all reasons.
   */
  uint64_t frames_rejected;
  /**
   * Rejected frames and estimates by `NAV_REJECT_*` code.
   */
  uint64_t rejected_by_reason[NAV_REJECT_REASON_SLOTS];
  /**
   * Estimates rejected by the SO(3) gate (first attempt).
   */
  uint64_t gate_rejects;
  /**
   * Recomputes tried.
   */
  uint64_t recomputes;
  /**
   * Frames whose processing exceeded the configured deadline.
   */
  uint64_t deadline_misses;
  /**
   * Frames skipped in realtime pacing (newer frames were waiting).
   */
  uint64_t skipped_frames;
  /**
   * `seq` of the last frame received.
   */
  uint64_t last_seq;
  /**
   * `t_ns` of the last frame received.
   */
  uint64_t last_t_ns;
  /**
   * Monotonic time since the last frame was received, ns.
   */
  uint64_t input_age_ns;
  /**
   * Frame-to-pose latency percentiles since start, µs: p50.
   */
  uint32_t latency_p50_us;
  /**
   * Latency p99, µs.
   */
  uint32_t latency_p99_us;
  /**
   * Latency maximum, µs.
   */
  uint32_t latency_max_us;
  /**
   * Reserved, zero.
   */
  uint32_t reserved2;
  /**
   * Model id (see [`PoseEstimate::model_id`]).
   */
  uint64_t model_id;
  /**
   * Poses published refined (`NAV_POSE_FLAG_REFINED`).
   */
  uint64_t refined;
  /**
   * Refinements that failed the fit gate, by `NAV_REFINE_*` code.
   */
  uint64_t refine_failures_by_reason[NAV_REFINE_REASON_SLOTS];
} NavNodeHealth;

/**
 * A command to the node on [`NAV_COMMAND_SERVICE`].
 */
typedef struct NavCommandRequest {
  /**
   * [`NAV_LAYOUT_VERSION`] of the sender.
   */
  uint32_t layout_version;
  /**
   * `NAV_COMMAND_*` code.
   */
  uint32_t command;
  /**
   * Chosen by the client, echoed in the response.
   */
  uint64_t request_id;
} NavCommandRequest;

/**
 * The node's answer to a [`CommandRequest`].
 */
typedef struct NavCommandResponse {
  /**
   * [`NAV_LAYOUT_VERSION`] of the node.
   */
  uint32_t layout_version;
  /**
   * `NAV_COMMAND_STATUS_*` code.
   */
  uint32_t status;
  /**
   * The request's `request_id`.
   */
  uint64_t request_id;
  /**
   * Health after the command was carried out.
   */
  struct NavNodeHealth health;
} NavCommandResponse;

#endif  /* NAV_MSGS_H */

/* Names of the codes (NAV_MODE_*, NAV_REJECT_*, NAV_REFINE_*, NAV_STAGE_*) as poses.csv, the
 * run MCAP and the HIL report write them, from the tables of nav_msgs::codes; "unknown" past
 * the known ones. */
static inline const char *nav_mode_name(uint32_t code) {
    switch (code) {
    case 0: return "ACQUIRING";
    case 1: return "TRACKING";
    case 2: return "COASTING";
    case 3: return "LOST";
    default: return "unknown";
    }
}
static inline const char *nav_reject_name(uint32_t code) {
    switch (code) {
    case 0: return "none";
    case 1: return "layout_version";
    case 2: return "geometry";
    case 3: return "payload_size";
    case 4: return "seq_repeat";
    case 5: return "seq_regression";
    case 6: return "time_regression";
    case 7: return "depth_not_finite";
    case 8: return "depth_empty";
    case 9: return "image_blank";
    case 10: return "gate_so3";
    case 11: return "gate_motion";
    default: return "unknown";
    }
}
static inline const char *nav_refine_name(uint32_t code) {
    switch (code) {
    case 0: return "not_tried";
    case 1: return "ok";
    case 2: return "few_depth";
    case 3: return "few_edges";
    case 4: return "residuals";
    case 5: return "correction";
    case 6: return "not_converged";
    case 7: return "degenerate";
    default: return "unknown";
    }
}
static inline const char *nav_stage_name(size_t code) {
    switch (code) {
    case 0: return "validate";
    case 1: return "preprocess";
    case 2: return "rgb_backbone";
    case 3: return "depth_backbone";
    case 4: return "recurrent";
    case 5: return "gate";
    case 6: return "total";
    case 7: return "refine";
    default: return "unknown";
    }
}

/* Service and iceoryx2 type names (string constants of nav-msgs). */
#define NAV_FRAMES_SERVICE "nav/frames"
#define NAV_POSE_SERVICE "nav/pose"
#define NAV_HEALTH_SERVICE "nav/health"
#define NAV_COMMAND_SERVICE "nav/command"
#define NAV_FRAME_HEADER_TYPE_NAME "nav_msgs::FrameHeader"
#define NAV_FRAME_PAYLOAD_TYPE_NAME "u8"
#define NAV_POSE_TYPE_NAME "nav_msgs::PoseEstimate"
#define NAV_HEALTH_TYPE_NAME "nav_msgs::NodeHealth"
#define NAV_COMMAND_REQUEST_TYPE_NAME "nav_msgs::CommandRequest"
#define NAV_COMMAND_RESPONSE_TYPE_NAME "nav_msgs::CommandResponse"

/* Layout checks: sizes, alignments and offsets as the Rust compiler laid them out. */
#if defined(__cplusplus)
#define NAV_STATIC_ASSERT static_assert
#define NAV_ALIGNOF alignof
#else
#define NAV_STATIC_ASSERT _Static_assert
#define NAV_ALIGNOF _Alignof
#endif
NAV_STATIC_ASSERT(sizeof(NavImagePlane) == 24, "size of NavImagePlane");
NAV_STATIC_ASSERT(NAV_ALIGNOF(NavImagePlane) == 4, "alignment of NavImagePlane");
NAV_STATIC_ASSERT(offsetof(NavImagePlane, offset) == 0, "offset of NavImagePlane.offset");
NAV_STATIC_ASSERT(offsetof(NavImagePlane, width) == 4, "offset of NavImagePlane.width");
NAV_STATIC_ASSERT(offsetof(NavImagePlane, height) == 8, "offset of NavImagePlane.height");
NAV_STATIC_ASSERT(offsetof(NavImagePlane, stride) == 12, "offset of NavImagePlane.stride");
NAV_STATIC_ASSERT(offsetof(NavImagePlane, format) == 16, "offset of NavImagePlane.format");
NAV_STATIC_ASSERT(offsetof(NavImagePlane, reserved) == 20, "offset of NavImagePlane.reserved");
NAV_STATIC_ASSERT(sizeof(NavFrameHeader) == 96, "size of NavFrameHeader");
NAV_STATIC_ASSERT(NAV_ALIGNOF(NavFrameHeader) == 8, "alignment of NavFrameHeader");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, layout_version) == 0, "offset of NavFrameHeader.layout_version");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, flags) == 4, "offset of NavFrameHeader.flags");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, seq) == 8, "offset of NavFrameHeader.seq");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, t_ns) == 16, "offset of NavFrameHeader.t_ns");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, rgb) == 24, "offset of NavFrameHeader.rgb");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, depth) == 48, "offset of NavFrameHeader.depth");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, fx) == 72, "offset of NavFrameHeader.fx");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, fy) == 76, "offset of NavFrameHeader.fy");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, cx) == 80, "offset of NavFrameHeader.cx");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, cy) == 84, "offset of NavFrameHeader.cy");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, payload_len) == 88, "offset of NavFrameHeader.payload_len");
NAV_STATIC_ASSERT(offsetof(NavFrameHeader, reserved) == 92, "offset of NavFrameHeader.reserved");
NAV_STATIC_ASSERT(sizeof(NavPoseEstimate) == 544, "size of NavPoseEstimate");
NAV_STATIC_ASSERT(NAV_ALIGNOF(NavPoseEstimate) == 8, "alignment of NavPoseEstimate");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, layout_version) == 0, "offset of NavPoseEstimate.layout_version");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, mode) == 4, "offset of NavPoseEstimate.mode");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, seq) == 8, "offset of NavPoseEstimate.seq");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, t_ns) == 16, "offset of NavPoseEstimate.t_ns");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, publish_time_ns) == 24, "offset of NavPoseEstimate.publish_time_ns");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, age_ns) == 32, "offset of NavPoseEstimate.age_ns");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, flags) == 40, "offset of NavPoseEstimate.flags");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, recompute_count) == 44, "offset of NavPoseEstimate.recompute_count");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, consecutive_rejects) == 48, "offset of NavPoseEstimate.consecutive_rejects");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, reject_reason) == 52, "offset of NavPoseEstimate.reject_reason");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, r) == 56, "offset of NavPoseEstimate.r");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, q) == 128, "offset of NavPoseEstimate.q");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, t) == 160, "offset of NavPoseEstimate.t");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, orth_residual) == 184, "offset of NavPoseEstimate.orth_residual");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, det_r) == 192, "offset of NavPoseEstimate.det_r");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, latency_us) == 200, "offset of NavPoseEstimate.latency_us");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, model_id) == 232, "offset of NavPoseEstimate.model_id");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, covariance) == 240, "offset of NavPoseEstimate.covariance");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, refine_status) == 528, "offset of NavPoseEstimate.refine_status");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, refine_iterations) == 532, "offset of NavPoseEstimate.refine_iterations");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, depth_inliers) == 536, "offset of NavPoseEstimate.depth_inliers");
NAV_STATIC_ASSERT(offsetof(NavPoseEstimate, edge_inliers) == 540, "offset of NavPoseEstimate.edge_inliers");
NAV_STATIC_ASSERT(sizeof(NavNodeHealth) == 336, "size of NavNodeHealth");
NAV_STATIC_ASSERT(NAV_ALIGNOF(NavNodeHealth) == 8, "alignment of NavNodeHealth");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, layout_version) == 0, "offset of NavNodeHealth.layout_version");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, mode) == 4, "offset of NavNodeHealth.mode");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, publish_time_ns) == 8, "offset of NavNodeHealth.publish_time_ns");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, uptime_ns) == 16, "offset of NavNodeHealth.uptime_ns");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, flags) == 24, "offset of NavNodeHealth.flags");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, reserved) == 28, "offset of NavNodeHealth.reserved");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, frames_in) == 32, "offset of NavNodeHealth.frames_in");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, poses_out) == 40, "offset of NavNodeHealth.poses_out");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, frames_rejected) == 48, "offset of NavNodeHealth.frames_rejected");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, rejected_by_reason) == 56, "offset of NavNodeHealth.rejected_by_reason");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, gate_rejects) == 184, "offset of NavNodeHealth.gate_rejects");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, recomputes) == 192, "offset of NavNodeHealth.recomputes");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, deadline_misses) == 200, "offset of NavNodeHealth.deadline_misses");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, skipped_frames) == 208, "offset of NavNodeHealth.skipped_frames");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, last_seq) == 216, "offset of NavNodeHealth.last_seq");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, last_t_ns) == 224, "offset of NavNodeHealth.last_t_ns");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, input_age_ns) == 232, "offset of NavNodeHealth.input_age_ns");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, latency_p50_us) == 240, "offset of NavNodeHealth.latency_p50_us");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, latency_p99_us) == 244, "offset of NavNodeHealth.latency_p99_us");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, latency_max_us) == 248, "offset of NavNodeHealth.latency_max_us");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, reserved2) == 252, "offset of NavNodeHealth.reserved2");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, model_id) == 256, "offset of NavNodeHealth.model_id");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, refined) == 264, "offset of NavNodeHealth.refined");
NAV_STATIC_ASSERT(offsetof(NavNodeHealth, refine_failures_by_reason) == 272, "offset of NavNodeHealth.refine_failures_by_reason");
NAV_STATIC_ASSERT(sizeof(NavCommandRequest) == 16, "size of NavCommandRequest");
NAV_STATIC_ASSERT(NAV_ALIGNOF(NavCommandRequest) == 8, "alignment of NavCommandRequest");
NAV_STATIC_ASSERT(offsetof(NavCommandRequest, layout_version) == 0, "offset of NavCommandRequest.layout_version");
NAV_STATIC_ASSERT(offsetof(NavCommandRequest, command) == 4, "offset of NavCommandRequest.command");
NAV_STATIC_ASSERT(offsetof(NavCommandRequest, request_id) == 8, "offset of NavCommandRequest.request_id");
NAV_STATIC_ASSERT(sizeof(NavCommandResponse) == 352, "size of NavCommandResponse");
NAV_STATIC_ASSERT(NAV_ALIGNOF(NavCommandResponse) == 8, "alignment of NavCommandResponse");
NAV_STATIC_ASSERT(offsetof(NavCommandResponse, layout_version) == 0, "offset of NavCommandResponse.layout_version");
NAV_STATIC_ASSERT(offsetof(NavCommandResponse, status) == 4, "offset of NavCommandResponse.status");
NAV_STATIC_ASSERT(offsetof(NavCommandResponse, request_id) == 8, "offset of NavCommandResponse.request_id");
NAV_STATIC_ASSERT(offsetof(NavCommandResponse, health) == 16, "offset of NavCommandResponse.health");
