//! The Foxglove view of a run: frames, truth and the node's outputs, logged into the channels of
//! one `foxglove::Context`. Whatever sinks the context has receive them: an MCAP file
//! (`run.mcap` of `sim-feeder hil`) or a WebSocket server (`sim-feeder view`), so both show the
//! same topics in the same schemas.
//!
//! Every message is logged with the frame's exposure time (`t_ns`, the sensor timebase) as its
//! log time, so the same run written twice gives the same bytes, except what the node measures
//! on the wall clock: the latencies in `/nav/status`, and the health, published at 1 Hz of wall
//! time (how many health messages a run has depends on its speed).
//!
//! | topic                      | schema                       | encoding | content                                   |
//! |----------------------------|------------------------------|----------|-------------------------------------------|
//! | `/camera/rgb`              | `foxglove.RawImage`          | protobuf | `rgb8`, frame `camera`                    |
//! | `/camera/depth`            | `foxglove.RawImage`          | protobuf | `32FC1`, metres, 0 = no depth             |
//! | `/camera/rgb/calibration`  | `foxglove.CameraCalibration` | protobuf | K, P of the RGB image                     |
//! | `/camera/depth/calibration`| `foxglove.CameraCalibration` | protobuf | K, P of the depth map                     |
//! | `/truth/pose`              | `foxglove.PoseInFrame`       | protobuf | true target pose in frame `camera`        |
//! | `/nav/pose`                | `foxglove.PoseInFrame`       | protobuf | the node's estimate, valid poses only     |
//! | `/nav/status`              | `nav.PoseStatus` (jsonschema)| json     | every pose: mode, flags, reasons, latency |
//! | `/nav/health`              | `nav.NodeHealth` (jsonschema)| json     | the node's health (`NodeHealth` fields)   |
//! | `/tf`                      | `foxglove.FrameTransform`    | protobuf | `camera` → `target_estimated` (valid poses), `camera` → `target_true` |
//! | `/scene/target`            | `foxglove.SceneUpdate`       | protobuf | target axes (0.3 m; x red, y green, z blue) in `target_estimated` and `target_true` (lighter) |
//!
//! The first five are the recording's own (`nav-recording`'s topic constants). `/nav/pose`,
//! the `target_estimated` transform and its axes carry only poses with `NAV_POSE_FLAG_VALID`
//! (what guidance may use), so the estimated frame stays at the last valid pose; `/nav/status`
//! has one message per pose, valid or not, and says why. Names in the JSON messages: modes as in
//! `poses.csv` (`TRACKING`, …), reject and refinement reasons as the `NAV_REJECT_*` /
//! `NAV_REFINE_*` constant without its prefix, in lower case (`gate_so3`, `few_edges`, …); a
//! non-finite number (the +∞ covariance of an invalid pose) is `null`; `model_id` is a hex
//! string (a u64 does not fit a JSON number exactly).

use std::sync::Arc;

use foxglove::bytes::BufMut;
use foxglove::messages::{
    ArrowPrimitive, CameraCalibration, Color, FrameTransform, Pose as FgPose, PoseInFrame,
    Quaternion, RawImage, SceneEntity, SceneUpdate, Vector3,
};
use foxglove::{Channel, Context, Encode, Schema};
use nav_msgs::codes;
use nav_msgs::*;
use serde::Serialize;
use serde_json::{Value, json};

use crate::camera::CameraModel;
use crate::pose::Pose;
use crate::recording::{
    CAMERA_FRAME_ID, TOPIC_DEPTH, TOPIC_DEPTH_CALIBRATION, TOPIC_RGB, TOPIC_RGB_CALIBRATION,
    TOPIC_TRUTH,
};

/// Topic of the node's pose estimates.
pub const TOPIC_NAV_POSE: &str = "/nav/pose";
/// Topic of the per-pose status (JSON).
pub const TOPIC_NAV_STATUS: &str = "/nav/status";
/// Topic of the node's health (JSON).
pub const TOPIC_NAV_HEALTH: &str = "/nav/health";
/// Topic of the frame transforms.
pub const TOPIC_TF: &str = "/tf";
/// Topic of the target's axes.
pub const TOPIC_SCENE_TARGET: &str = "/scene/target";
/// Frame of the estimated target pose (child of `camera`).
pub const FRAME_TARGET_ESTIMATED: &str = "target_estimated";
/// Frame of the true target pose (child of `camera`).
pub const FRAME_TARGET_TRUE: &str = "target_true";
/// Schema name of `/nav/status`.
pub const SCHEMA_POSE_STATUS: &str = "nav.PoseStatus";
/// Schema name of `/nav/health`.
pub const SCHEMA_NODE_HEALTH: &str = "nav.NodeHealth";
/// Length of each drawn target axis, m.
pub const AXIS_LENGTH_M: f64 = 0.3;

/// Every topic, in the order of the module's table.
pub const TOPICS: [&str; 10] = [
    TOPIC_RGB,
    TOPIC_DEPTH,
    TOPIC_RGB_CALIBRATION,
    TOPIC_DEPTH_CALIBRATION,
    TOPIC_TRUTH,
    TOPIC_NAV_POSE,
    TOPIC_NAV_STATUS,
    TOPIC_NAV_HEALTH,
    TOPIC_TF,
    TOPIC_SCENE_TARGET,
];

/// A code with its name.
#[derive(Debug, Clone, Serialize)]
pub struct Named {
    /// The `NAV_*` code.
    pub code: u32,
    /// Its name.
    pub name: &'static str,
}

/// `/nav/status`: one per pose.
#[derive(Debug, Clone, Serialize)]
pub struct PoseStatus {
    /// Frame seq the pose answers.
    pub seq: u64,
    /// Exposure time of that frame, ns.
    pub t_ns: u64,
    /// Mode after the frame (name).
    pub mode: &'static str,
    /// `NAV_POSE_FLAG_VALID`.
    pub valid: bool,
    /// `NAV_POSE_FLAG_REFINED`.
    pub refined: bool,
    /// `NAV_POSE_FLAG_COASTED`.
    pub coasted: bool,
    /// `NAV_POSE_FLAG_*` bits.
    pub flags: u32,
    /// Why the frame or estimate was rejected (`none` when accepted).
    pub reject_reason: Named,
    /// Refinement outcome.
    pub refine_status: Named,
    /// Recomputes tried for this frame.
    pub recompute_count: u32,
    /// Consecutive rejected frames up to this one.
    pub consecutive_rejects: u32,
    /// Age of the pose, ns (0 fresh, time since the last valid one when coasting).
    pub age_ns: u64,
    /// Latency per stage, µs, by stage name.
    pub latency_us: serde_json::Map<String, Value>,
    /// Covariance diagonal: rotation (rad²) x, y, z, then translation (m²) x, y, z; `null` when
    /// not finite.
    pub covariance_diag: [Option<f64>; 6],
    /// Gate residual ‖RᵀR − I‖_F.
    pub orth_residual: Option<f64>,
    /// Gate residual det R.
    pub det_r: Option<f64>,
    /// Translation, m (target origin in the camera frame).
    pub t: [Option<f64>; 3],
    /// Quaternion (w, x, y, z).
    pub q: [Option<f64>; 4],
    /// Model id, hex.
    pub model_id: String,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl PoseStatus {
    /// The status of `p`.
    pub fn of(p: &PoseEstimate) -> Self {
        let latency_us = codes::Stage::ALL
            .iter()
            .zip(p.latency_us)
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect();
        Self {
            seq: p.seq,
            t_ns: p.t_ns,
            mode: codes::Mode::name_of(p.mode),
            valid: p.flags & NAV_POSE_FLAG_VALID != 0,
            refined: p.flags & NAV_POSE_FLAG_REFINED != 0,
            coasted: p.flags & NAV_POSE_FLAG_COASTED != 0,
            flags: p.flags,
            reject_reason: Named {
                code: p.reject_reason,
                name: codes::RejectReason::name_of(p.reject_reason),
            },
            refine_status: Named {
                code: p.refine_status,
                name: codes::RefineStatus::name_of(p.refine_status),
            },
            recompute_count: p.recompute_count,
            consecutive_rejects: p.consecutive_rejects,
            age_ns: p.age_ns,
            latency_us,
            covariance_diag: std::array::from_fn(|i| finite(p.covariance[i][i])),
            orth_residual: finite(p.orth_residual),
            det_r: finite(p.det_r),
            t: p.t.map(finite),
            q: p.q.map(finite),
            model_id: format!("{:016x}", p.model_id),
        }
    }
}

/// `/nav/health`: the node's health.
#[derive(Debug, Clone, Serialize)]
pub struct HealthStatus {
    /// Current mode (name).
    pub mode: &'static str,
    /// `NAV_HEALTH_FLAG_READY`.
    pub ready: bool,
    /// `NAV_HEALTH_FLAG_INPUT_STALE`.
    pub input_stale: bool,
    /// `NAV_HEALTH_FLAG_*` bits.
    pub flags: u32,
    /// Layout version of the node.
    pub layout_version: u32,
    /// Monotonic clock at publish, ns.
    pub publish_time_ns: u64,
    /// Time since the node started, ns.
    pub uptime_ns: u64,
    /// Frames received.
    pub frames_in: u64,
    /// Poses published.
    pub poses_out: u64,
    /// Frames rejected before inference.
    pub frames_rejected: u64,
    /// Rejections by reason name (every known reason, zeros included).
    pub rejected_by_reason: serde_json::Map<String, Value>,
    /// SO(3) gate rejections (first attempt).
    pub gate_rejects: u64,
    /// Recomputes tried.
    pub recomputes: u64,
    /// Frames past the deadline.
    pub deadline_misses: u64,
    /// Frames skipped in realtime pacing.
    pub skipped_frames: u64,
    /// Seq of the last frame received.
    pub last_seq: u64,
    /// Exposure time of the last frame received, ns.
    pub last_t_ns: u64,
    /// Time since the last frame, ns.
    pub input_age_ns: u64,
    /// Latency p50, µs.
    pub latency_p50_us: u32,
    /// Latency p99, µs.
    pub latency_p99_us: u32,
    /// Latency maximum, µs.
    pub latency_max_us: u32,
    /// Model id, hex.
    pub model_id: String,
    /// Poses published refined.
    pub refined: u64,
    /// Failed refinements by reason name (every reason slot but `not_tried` and `ok`).
    pub refine_failures_by_reason: serde_json::Map<String, Value>,
}

impl HealthStatus {
    /// The message of `h`.
    pub fn of(h: &NodeHealth) -> Self {
        let rejected_by_reason = codes::RejectReason::ALL
            .iter()
            .zip(h.rejected_by_reason)
            .skip(1)
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect();
        let refine_failures_by_reason = codes::RefineStatus::ALL
            .iter()
            .zip(h.refine_failures_by_reason)
            .skip(2)
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect();
        Self {
            mode: codes::Mode::name_of(h.mode),
            ready: h.flags & NAV_HEALTH_FLAG_READY != 0,
            input_stale: h.flags & NAV_HEALTH_FLAG_INPUT_STALE != 0,
            flags: h.flags,
            layout_version: h.layout_version,
            publish_time_ns: h.publish_time_ns,
            uptime_ns: h.uptime_ns,
            frames_in: h.frames_in,
            poses_out: h.poses_out,
            frames_rejected: h.frames_rejected,
            rejected_by_reason,
            gate_rejects: h.gate_rejects,
            recomputes: h.recomputes,
            deadline_misses: h.deadline_misses,
            skipped_frames: h.skipped_frames,
            last_seq: h.last_seq,
            last_t_ns: h.last_t_ns,
            input_age_ns: h.input_age_ns,
            latency_p50_us: h.latency_p50_us,
            latency_p99_us: h.latency_p99_us,
            latency_max_us: h.latency_max_us,
            model_id: format!("{:016x}", h.model_id),
            refined: h.refined,
            refine_failures_by_reason,
        }
    }
}

fn counts(names: &[&str]) -> Value {
    let props: serde_json::Map<String, Value> = names
        .iter()
        .map(|n| (n.to_string(), json!({"type": "integer"})))
        .collect();
    json!({"type": "object", "properties": props})
}

fn named() -> Value {
    json!({
        "type": "object",
        "properties": {"code": {"type": "integer"}, "name": {"type": "string"}}
    })
}

fn numbers(n: usize) -> Value {
    json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n})
}

/// The JSON schema of [`PoseStatus`].
pub fn pose_status_schema() -> Value {
    json!({
        "title": SCHEMA_POSE_STATUS,
        "description": "nav-node pose status, one per pose (nav_msgs::PoseEstimate)",
        "type": "object",
        "properties": {
            "seq": {"type": "integer"},
            "t_ns": {"type": "integer", "description": "exposure time, ns"},
            "mode": {"type": "string", "enum": codes::Mode::NAMES},
            "valid": {"type": "boolean"},
            "refined": {"type": "boolean"},
            "coasted": {"type": "boolean"},
            "flags": {"type": "integer"},
            "reject_reason": named(),
            "refine_status": named(),
            "recompute_count": {"type": "integer"},
            "consecutive_rejects": {"type": "integer"},
            "age_ns": {"type": "integer"},
            "latency_us": counts(codes::Stage::NAMES),
            "covariance_diag": numbers(6),
            "orth_residual": {"type": ["number", "null"]},
            "det_r": {"type": ["number", "null"]},
            "t": numbers(3),
            "q": numbers(4),
            "model_id": {"type": "string"}
        }
    })
}

/// The JSON schema of [`HealthStatus`].
pub fn health_schema() -> Value {
    let int = json!({"type": "integer"});
    json!({
        "title": SCHEMA_NODE_HEALTH,
        "description": "nav-node health (nav_msgs::NodeHealth)",
        "type": "object",
        "properties": {
            "mode": {"type": "string", "enum": codes::Mode::NAMES},
            "ready": {"type": "boolean"},
            "input_stale": {"type": "boolean"},
            "flags": int, "layout_version": int, "publish_time_ns": int, "uptime_ns": int,
            "frames_in": int, "poses_out": int, "frames_rejected": int,
            "rejected_by_reason": counts(&codes::RejectReason::NAMES[1..]),
            "gate_rejects": int, "recomputes": int, "deadline_misses": int,
            "skipped_frames": int, "last_seq": int, "last_t_ns": int, "input_age_ns": int,
            "latency_p50_us": int, "latency_p99_us": int, "latency_max_us": int,
            "model_id": {"type": "string"},
            "refined": int,
            "refine_failures_by_reason": counts(&codes::RefineStatus::NAMES[2..])
        }
    })
}

fn json_schema(name: &str, schema: Value) -> Option<Schema> {
    Some(Schema::new(
        name,
        "jsonschema",
        serde_json::to_vec(&schema).expect("a JSON value serialises"),
    ))
}

impl Encode for PoseStatus {
    type Error = serde_json::Error;
    fn get_schema() -> Option<Schema> {
        json_schema(SCHEMA_POSE_STATUS, pose_status_schema())
    }
    fn get_message_encoding() -> String {
        "json".into()
    }
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        serde_json::to_writer(buf.writer(), self)
    }
}

impl Encode for HealthStatus {
    type Error = serde_json::Error;
    fn get_schema() -> Option<Schema> {
        json_schema(SCHEMA_NODE_HEALTH, health_schema())
    }
    fn get_message_encoding() -> String {
        "json".into()
    }
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        serde_json::to_writer(buf.writer(), self)
    }
}

/// A foxglove timestamp of `t_ns` (the recording writer's, so the two files agree).
pub use nav_recording::foxglove_timestamp as timestamp;

use nav_recording::foxglove_calibration as calibration;

fn fg_pose(q: [f64; 4], t: [f64; 3]) -> FgPose {
    FgPose {
        position: Some(Vector3 {
            x: t[0],
            y: t[1],
            z: t[2],
        }),
        orientation: Some(Quaternion {
            x: q[1],
            y: q[2],
            z: q[3],
            w: q[0],
        }),
    }
}

/// Three arrows along the target's axes in `frame` (x red, y green, z blue), `alpha` opaque.
fn axes(frame: &str, t_ns: u64, alpha: f64, diameter: f64) -> SceneEntity {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // an arrow points along +x of its pose: y is +90° about z, z is −90° about y
    let dirs = [
        ([1.0, 0.0, 0.0, 0.0], (1.0, 0.0, 0.0)),
        ([h, 0.0, 0.0, h], (0.0, 1.0, 0.0)),
        ([h, 0.0, -h, 0.0], (0.0, 0.0, 1.0)),
    ];
    let head = AXIS_LENGTH_M * 0.2;
    SceneEntity {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frame.into(),
        id: format!("{frame}_axes"),
        lifetime: None,
        frame_locked: true,
        arrows: dirs
            .iter()
            .map(|&(q, (r, g, b))| ArrowPrimitive {
                pose: Some(fg_pose(q, [0.0; 3])),
                shaft_length: AXIS_LENGTH_M - head,
                shaft_diameter: diameter,
                head_length: head,
                head_diameter: diameter * 2.5,
                color: Some(Color { r, g, b, a: alpha }),
            })
            .collect(),
        ..SceneEntity::default()
    }
}

/// The channels of a run's view, created once in a context.
pub struct FoxgloveOut {
    rgb: Channel<RawImage>,
    depth: Channel<RawImage>,
    rgb_cal: Channel<CameraCalibration>,
    depth_cal: Channel<CameraCalibration>,
    truth: Channel<PoseInFrame>,
    pose: Channel<PoseInFrame>,
    status: Channel<PoseStatus>,
    health: Channel<HealthStatus>,
    tf: Channel<FrameTransform>,
    scene: Channel<SceneUpdate>,
}

/// One frame's images: planes as they lie in memory (rows `step` bytes apart).
#[derive(Debug, Clone, Copy)]
pub struct Images<'a> {
    /// Exposure time, ns.
    pub t_ns: u64,
    /// The camera (sizes and intrinsics of both planes).
    pub camera: &'a CameraModel,
    /// RGB plane, `rgb8`, `rgb_step` × height bytes.
    pub rgb: &'a [u8],
    /// Bytes per RGB row.
    pub rgb_step: u32,
    /// Depth plane, little-endian `f32` metres, `depth_step` × height bytes.
    pub depth_le: &'a [u8],
    /// Bytes per depth row.
    pub depth_step: u32,
}

impl FoxgloveOut {
    /// Creates the channels of the table above in `ctx`.
    pub fn new(ctx: &Arc<Context>) -> Self {
        Self {
            rgb: ctx.channel_builder(TOPIC_RGB).build(),
            depth: ctx.channel_builder(TOPIC_DEPTH).build(),
            rgb_cal: ctx.channel_builder(TOPIC_RGB_CALIBRATION).build(),
            depth_cal: ctx.channel_builder(TOPIC_DEPTH_CALIBRATION).build(),
            truth: ctx.channel_builder(TOPIC_TRUTH).build(),
            pose: ctx.channel_builder(TOPIC_NAV_POSE).build(),
            status: ctx.channel_builder(TOPIC_NAV_STATUS).build(),
            health: ctx.channel_builder(TOPIC_NAV_HEALTH).build(),
            tf: ctx.channel_builder(TOPIC_TF).build(),
            scene: ctx.channel_builder(TOPIC_SCENE_TARGET).build(),
        }
    }

    /// Logs the RGB image, the depth map and both calibrations.
    pub fn log_images(&self, im: &Images<'_>) {
        let (k, kd, t_ns) = (im.camera.rgb, im.camera.depth, im.t_ns);
        let ts = Some(timestamp(t_ns));
        for (ch, plane, data, step, encoding) in [
            (&self.rgb, k, im.rgb, im.rgb_step, "rgb8"),
            (&self.depth, kd, im.depth_le, im.depth_step, "32FC1"),
        ] {
            ch.log_with_time(
                &RawImage {
                    timestamp: ts,
                    frame_id: CAMERA_FRAME_ID.into(),
                    width: plane.width,
                    height: plane.height,
                    encoding: encoding.into(),
                    step,
                    data: bytes::Bytes::copy_from_slice(data),
                },
                t_ns,
            );
        }
        self.rgb_cal.log_with_time(&calibration(&k, t_ns), t_ns);
        self.depth_cal.log_with_time(&calibration(&kd, t_ns), t_ns);
    }

    /// Logs the true pose: `/truth/pose`, the `camera` → `target_true` transform and its axes.
    pub fn log_truth(&self, t_ns: u64, truth: &Pose) {
        let (q, t) = (truth.wxyz(), truth.translation);
        let pose = fg_pose(q, [t.x, t.y, t.z]);
        self.truth.log_with_time(
            &PoseInFrame {
                timestamp: Some(timestamp(t_ns)),
                frame_id: CAMERA_FRAME_ID.into(),
                pose: Some(pose),
            },
            t_ns,
        );
        self.transform(t_ns, FRAME_TARGET_TRUE, pose);
        self.scene.log_with_time(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![axes(FRAME_TARGET_TRUE, t_ns, 0.45, 0.008)],
            },
            t_ns,
        );
    }

    /// Logs a pose of the node: `/nav/status` always; a valid one also on `/nav/pose`, as the
    /// `camera` → `target_estimated` transform and its axes.
    pub fn log_pose(&self, p: &PoseEstimate) {
        let t_ns = p.t_ns;
        self.status.log_with_time(&PoseStatus::of(p), t_ns);
        let usable = p.flags & NAV_POSE_FLAG_VALID != 0
            && p.q.iter().chain(&p.t).all(|x| x.is_finite())
            && p.q.iter().any(|&x| x != 0.0);
        if !usable {
            return;
        }
        let pose = fg_pose(p.q, p.t);
        self.pose.log_with_time(
            &PoseInFrame {
                timestamp: Some(timestamp(t_ns)),
                frame_id: CAMERA_FRAME_ID.into(),
                pose: Some(pose),
            },
            t_ns,
        );
        self.transform(t_ns, FRAME_TARGET_ESTIMATED, pose);
        self.scene.log_with_time(
            &SceneUpdate {
                deletions: vec![],
                entities: vec![axes(FRAME_TARGET_ESTIMATED, t_ns, 1.0, 0.012)],
            },
            t_ns,
        );
    }

    /// Logs the node's health at `log_time_ns` (a time of the frames' timebase).
    pub fn log_health(&self, h: &NodeHealth, log_time_ns: u64) {
        self.health.log_with_time(&HealthStatus::of(h), log_time_ns);
    }

    fn transform(&self, t_ns: u64, child: &str, pose: FgPose) {
        self.tf.log_with_time(
            &FrameTransform {
                timestamp: Some(timestamp(t_ns)),
                parent_frame_id: CAMERA_FRAME_ID.into(),
                child_frame_id: child.into(),
                translation: pose.position,
                rotation: pose.orientation,
            },
            t_ns,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_cover_every_code_and_the_schemas_name_every_field() {
        assert_eq!(codes::Stage::name_of(NAV_STAGE_TOTAL), "total");
        assert_eq!(codes::Stage::name_of(NAV_STAGE_REFINE), "refine");
        let p = PoseEstimate {
            flags: NAV_POSE_FLAG_VALID,
            covariance: [[f64::INFINITY; 6]; 6],
            ..PoseEstimate::default()
        };
        let status = serde_json::to_value(PoseStatus::of(&p)).unwrap();
        assert!(status["covariance_diag"][0].is_null(), "{status}");
        let schema = pose_status_schema();
        for k in status.as_object().unwrap().keys() {
            assert!(!schema["properties"][k].is_null(), "schema lacks {k}");
        }
        let health = serde_json::to_value(HealthStatus::of(&NodeHealth::default())).unwrap();
        let schema = health_schema();
        for k in health.as_object().unwrap().keys() {
            assert!(!schema["properties"][k].is_null(), "schema lacks {k}");
        }
        assert_eq!(health["rejected_by_reason"]["gate_so3"], 0);
    }
}
