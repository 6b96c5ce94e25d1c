//! Recordings: one MCAP file per run, in Foxglove well-known schemas, and a reader for them.
//!
//! Channels (protobuf, Foxglove schemas), all messages of one frame at the frame's exposure
//! time as log time (the trajectory's timebase, so the same render gives the same bytes):
//!
//! | topic                      | schema                      | content                          |
//! |----------------------------|-----------------------------|----------------------------------|
//! | `/camera/rgb`              | `foxglove.RawImage`         | `rgb8`, row-major                |
//! | `/camera/depth`            | `foxglove.RawImage`         | `32FC1`, metres, 0 = no depth    |
//! | `/camera/rgb/calibration`  | `foxglove.CameraCalibration`| K, P of the RGB image            |
//! | `/camera/depth/calibration`| `foxglove.CameraCalibration`| K, P of the depth map            |
//! | `/truth/pose`              | `foxglove.PoseInFrame`      | target pose in frame `camera`    |
//!
//! Scenario metadata is an MCAP metadata record named [`METADATA_NAME`]. The file is chunked,
//! uncompressed and indexed (chunk and message indexes, statistics, summary), so standard
//! readers seek in it. A writer works on `NAME.partial` and renames it only once the file is
//! closed and read back complete, so an interrupted render never leaves a file that looks whole.

mod raw_image;
mod reader;
mod writer;

use std::collections::BTreeMap;
use std::path::PathBuf;

pub use raw_image::RawImageView;
pub use reader::{FrameIter, RecordedFrame, Recording};
pub use writer::{RecordingWriter, partial_path};

/// Topic of the RGB images.
pub const TOPIC_RGB: &str = "/camera/rgb";
/// Topic of the depth maps.
pub const TOPIC_DEPTH: &str = "/camera/depth";
/// Topic of the RGB calibration.
pub const TOPIC_RGB_CALIBRATION: &str = "/camera/rgb/calibration";
/// Topic of the depth calibration.
pub const TOPIC_DEPTH_CALIBRATION: &str = "/camera/depth/calibration";
/// Topic of the ground-truth pose.
pub const TOPIC_TRUTH: &str = "/truth/pose";
/// Name of the metadata record with the scenario description.
pub const METADATA_NAME: &str = "nav.recording";
/// Frame id of images and poses.
pub const CAMERA_FRAME_ID: &str = "camera";
/// Version of this recording layout (metadata key `format_version`).
pub const FORMAT_VERSION: u32 = 1;

/// Description of a recording, stored as its metadata record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingInfo {
    /// `scenario`, `trajectory` or `import`.
    pub source: String,
    /// Scenario name, or the trajectory / folder name.
    pub scenario: String,
    /// Seed of the scenario and of the sensor noise.
    pub seed: u64,
    /// Nominal frame rate, Hz.
    pub rate_hz: f64,
    /// `black`, `earth` or `unknown`.
    pub background: String,
    /// Unit vector towards the sun, camera frame (zeros when unknown).
    pub sun_dir: [f64; 3],
    /// Target model name.
    pub target: String,
    /// Further key = value pairs (sensor and depth model, import details).
    pub extra: BTreeMap<String, String>,
}

impl RecordingInfo {
    fn to_map(&self, frames: u64) -> BTreeMap<String, String> {
        let mut m = self.extra.clone();
        m.insert("format_version".into(), FORMAT_VERSION.to_string());
        m.insert(
            "generator".into(),
            format!("sim-feeder {}", env!("CARGO_PKG_VERSION")),
        );
        m.insert("source".into(), self.source.clone());
        m.insert("scenario".into(), self.scenario.clone());
        m.insert("seed".into(), self.seed.to_string());
        m.insert("frames".into(), frames.to_string());
        m.insert("rate_hz".into(), self.rate_hz.to_string());
        m.insert("background".into(), self.background.clone());
        m.insert(
            "sun_dir".into(),
            format!(
                "{},{},{}",
                self.sun_dir[0], self.sun_dir[1], self.sun_dir[2]
            ),
        );
        m.insert("target".into(), self.target.clone());
        m.insert(
            "nav_layout_version".into(),
            nav_msgs::NAV_LAYOUT_VERSION.to_string(),
        );
        m
    }

    fn from_map(mut m: BTreeMap<String, String>) -> Self {
        let mut take = |k: &str| m.remove(k).unwrap_or_default();
        let sun: Vec<f64> = take("sun_dir")
            .split(',')
            .filter_map(|s| s.parse().ok())
            .collect();
        let info = Self {
            source: take("source"),
            scenario: take("scenario"),
            seed: take("seed").parse().unwrap_or(0),
            rate_hz: take("rate_hz").parse().unwrap_or(0.0),
            background: take("background"),
            sun_dir: if sun.len() == 3 {
                [sun[0], sun[1], sun[2]]
            } else {
                [0.0; 3]
            },
            target: take("target"),
            extra: BTreeMap::new(),
        };
        for k in [
            "format_version",
            "generator",
            "frames",
            "nav_layout_version",
        ] {
            m.remove(k);
        }
        Self { extra: m, ..info }
    }
}

/// Why a recording could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// File system error.
    #[error("recording {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The output exists and overwriting was not asked for.
    #[error("recording {0} already exists (remove it or pass --force)")]
    Exists(PathBuf),
    /// MCAP-level failure (bad magic, truncated record, CRC).
    #[error("recording {path}: not a readable MCAP file: {message}")]
    Mcap {
        /// File.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// No summary: the writer did not finish (truncated or interrupted).
    #[error(
        "recording {0}: no summary section at the end (truncated, or the writer did not finish)"
    )]
    NoSummary(PathBuf),
    /// A channel this reader needs is absent.
    #[error("recording {path}: no channel `{topic}` with schema {schema} (channels: {found})")]
    MissingChannel {
        /// File.
        path: PathBuf,
        /// Topic.
        topic: &'static str,
        /// Expected schema.
        schema: &'static str,
        /// Channels present.
        found: String,
    },
    /// A message does not decode or does not fit the recording's layout.
    #[error(
        "recording {path}: message on {topic} at log time {log_time_ns} ns (file offset {offset}): {message}"
    )]
    BadMessage {
        /// File.
        path: PathBuf,
        /// Topic.
        topic: String,
        /// Log time.
        log_time_ns: u64,
        /// Byte offset of the message record in the file.
        offset: u64,
        /// What is wrong.
        message: String,
    },
    /// A frame lacks one of its images.
    #[error("recording {path}: frame at {t_ns} ns has no {missing} message")]
    IncompleteFrame {
        /// File.
        path: PathBuf,
        /// Log time of the frame.
        t_ns: u64,
        /// `/camera/rgb` or `/camera/depth`.
        missing: &'static str,
    },
    /// Frame times do not increase.
    #[error(
        "recording {path}: frame time {t_ns} ns is not after the previous frame's {previous_ns} ns"
    )]
    TimeNotIncreasing {
        /// File.
        path: PathBuf,
        /// This frame's time.
        t_ns: u64,
        /// Previous frame's time.
        previous_ns: u64,
    },
    /// The written file does not read back complete.
    #[error("recording {path}: wrote {written} frames but {read} read back")]
    Incomplete {
        /// File.
        path: PathBuf,
        /// Frames written.
        written: u64,
        /// Frames found.
        read: u64,
    },
    /// Frame buffers do not match the camera.
    #[error(
        "recording {path}: frame at {t_ns} ns has {what} of {got} values, camera needs {expected}"
    )]
    FrameSize {
        /// File.
        path: PathBuf,
        /// Frame time.
        t_ns: u64,
        /// `rgb` or `depth`.
        what: &'static str,
        /// Length given.
        got: usize,
        /// Length needed.
        expected: usize,
    },
    /// The calibration message is missing or malformed.
    #[error("recording {path}: camera calibration: {message}")]
    Calibration {
        /// File.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}
