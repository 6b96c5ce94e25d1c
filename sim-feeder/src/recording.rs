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

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    CameraCalibration, Pose as FgPose, PoseInFrame, Quaternion, RawImage, Timestamp,
    Vector3 as FgVector3,
};
use foxglove::{Channel, Context, Decode, McapWriteOptions, McapWriterHandle};

use crate::camera::{CameraModel, Intrinsics};
use crate::mcap_scan::{MessageScan, RawMsg};
use crate::pose::Pose;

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

fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new((t_ns / 1_000_000_000) as u32, (t_ns % 1_000_000_000) as u32)
}

fn calibration(k: &Intrinsics, t_ns: u64) -> CameraCalibration {
    CameraCalibration {
        timestamp: Some(timestamp(t_ns)),
        frame_id: CAMERA_FRAME_ID.into(),
        width: k.width,
        height: k.height,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: k.k().to_vec(),
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    }
}

/// Writes one recording.
pub struct RecordingWriter {
    path: PathBuf,
    partial: PathBuf,
    camera: CameraModel,
    info: RecordingInfo,
    handle: Option<McapWriterHandle<BufWriter<File>>>,
    _context: Arc<Context>,
    rgb: Channel<RawImage>,
    depth: Channel<RawImage>,
    rgb_cal: Channel<CameraCalibration>,
    depth_cal: Channel<CameraCalibration>,
    truth: Channel<PoseInFrame>,
    frames: u64,
    last_t_ns: Option<u64>,
}

impl RecordingWriter {
    /// Starts a recording at `path` (written as `path.partial` until [`Self::finish`]).
    pub fn create(
        path: &Path,
        camera: CameraModel,
        info: RecordingInfo,
        overwrite: bool,
    ) -> Result<Self, RecordingError> {
        if path.exists() && !overwrite {
            return Err(RecordingError::Exists(path.to_owned()));
        }
        let io = |source| RecordingError::Io {
            path: path.to_owned(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let partial = partial_path(path);
        let file = File::create(&partial).map_err(io)?;
        let context = Context::new();
        let options = McapWriteOptions::new()
            .compression(None)
            .chunk_size(Some(4 << 20))
            .profile("");
        let handle = context
            .mcap_writer_with_options(options)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| RecordingError::Mcap {
                path: path.to_owned(),
                message: e.to_string(),
            })?;
        let rgb = context.channel_builder(TOPIC_RGB).build();
        let depth = context.channel_builder(TOPIC_DEPTH).build();
        let rgb_cal = context.channel_builder(TOPIC_RGB_CALIBRATION).build();
        let depth_cal = context.channel_builder(TOPIC_DEPTH_CALIBRATION).build();
        let truth = context.channel_builder(TOPIC_TRUTH).build();
        Ok(Self {
            path: path.to_owned(),
            partial,
            camera,
            info,
            handle: Some(handle),
            _context: context,
            rgb,
            depth,
            rgb_cal,
            depth_cal,
            truth,
            frames: 0,
            last_t_ns: None,
        })
    }

    /// Appends a frame: RGB (W × H × 3 bytes), depth (W_d × H_d metres), optional truth.
    pub fn write_frame(
        &mut self,
        t_ns: u64,
        rgb: &[u8],
        depth: &[f32],
        truth: Option<&Pose>,
    ) -> Result<(), RecordingError> {
        let (k, kd) = (self.camera.rgb, self.camera.depth);
        for (what, got, expected) in [
            ("rgb", rgb.len(), k.pixels() * 3),
            ("depth", depth.len(), kd.pixels()),
        ] {
            if got != expected {
                return Err(RecordingError::FrameSize {
                    path: self.path.clone(),
                    t_ns,
                    what,
                    got,
                    expected,
                });
            }
        }
        if let Some(previous_ns) = self.last_t_ns.filter(|&p| t_ns <= p) {
            return Err(RecordingError::TimeNotIncreasing {
                path: self.path.clone(),
                t_ns,
                previous_ns,
            });
        }
        let ts = Some(timestamp(t_ns));
        self.rgb.log_with_time(
            &RawImage {
                timestamp: ts,
                frame_id: CAMERA_FRAME_ID.into(),
                width: k.width,
                height: k.height,
                encoding: "rgb8".into(),
                step: k.width * 3,
                data: bytes::Bytes::copy_from_slice(rgb),
            },
            t_ns,
        );
        let mut depth_bytes = Vec::with_capacity(depth.len() * 4);
        for d in depth {
            depth_bytes.extend_from_slice(&d.to_le_bytes());
        }
        self.depth.log_with_time(
            &RawImage {
                timestamp: ts,
                frame_id: CAMERA_FRAME_ID.into(),
                width: kd.width,
                height: kd.height,
                encoding: "32FC1".into(),
                step: kd.width * 4,
                data: depth_bytes.into(),
            },
            t_ns,
        );
        self.rgb_cal.log_with_time(&calibration(&k, t_ns), t_ns);
        self.depth_cal.log_with_time(&calibration(&kd, t_ns), t_ns);
        if let Some(p) = truth {
            let q = p.wxyz();
            let t = p.translation;
            self.truth.log_with_time(
                &PoseInFrame {
                    timestamp: ts,
                    frame_id: CAMERA_FRAME_ID.into(),
                    pose: Some(FgPose {
                        position: Some(FgVector3 {
                            x: t.x,
                            y: t.y,
                            z: t.z,
                        }),
                        orientation: Some(Quaternion {
                            x: q[1],
                            y: q[2],
                            z: q[3],
                            w: q[0],
                        }),
                    }),
                },
                t_ns,
            );
        }
        self.frames += 1;
        self.last_t_ns = Some(t_ns);
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Writes the metadata and summary, checks the file reads back whole, and moves it into
    /// place. Returns the path.
    pub fn finish(mut self) -> Result<PathBuf, RecordingError> {
        let mcap_err = |path: &Path, e: foxglove::FoxgloveError| RecordingError::Mcap {
            path: path.to_owned(),
            message: e.to_string(),
        };
        let handle = self.handle.take().expect("finish runs once");
        handle
            .write_metadata(METADATA_NAME, self.info.to_map(self.frames))
            .map_err(|e| mcap_err(&self.path, e))?;
        let writer = handle.close().map_err(|e| mcap_err(&self.path, e))?;
        let io = |source| RecordingError::Io {
            path: self.path.clone(),
            source,
        };
        let file = writer.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        drop(file);
        let read = Recording::open(&self.partial)?.frame_count();
        if read != self.frames {
            return Err(RecordingError::Incomplete {
                path: self.path.clone(),
                written: self.frames,
                read,
            });
        }
        std::fs::rename(&self.partial, &self.path).map_err(io)?;
        Ok(self.path.clone())
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            // not finished: an error or an interrupted run; never leave it looking complete
            drop(h);
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// `FILE.partial` beside `FILE`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// A borrowed view of a `foxglove.RawImage` message, decoded without copying its pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawImageView<'a> {
    /// Timestamp, ns.
    pub t_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Encoding (`rgb8`, `32FC1`, …).
    pub encoding: &'a str,
    /// Bytes per row.
    pub step: u32,
    /// Pixel bytes.
    pub data: &'a [u8],
}

impl<'a> RawImageView<'a> {
    /// Parses the protobuf wire form of a RawImage, borrowing `data` from `buf`.
    pub fn parse(buf: &'a [u8]) -> Result<Self, String> {
        let mut view = RawImageView {
            t_ns: 0,
            width: 0,
            height: 0,
            encoding: "",
            step: 0,
            data: &[],
        };
        let mut r = WireReader { buf, pos: 0 };
        while r.pos < buf.len() {
            let key = r.varint()?;
            let (field, wire) = (key >> 3, key & 7);
            match (field, wire) {
                (1, 2) => {
                    let ts = r.bytes()?;
                    let mut t = WireReader { buf: ts, pos: 0 };
                    let (mut sec, mut nsec) = (0u64, 0u64);
                    while t.pos < ts.len() {
                        let k = t.varint()?;
                        match (k >> 3, k & 7) {
                            (1, 0) => sec = t.varint()?,
                            (2, 0) => nsec = t.varint()?,
                            (_, w) => t.skip(w)?,
                        }
                    }
                    view.t_ns = sec * 1_000_000_000 + nsec;
                }
                (2, 5) => view.width = r.fixed32()?,
                (3, 5) => view.height = r.fixed32()?,
                (4, 2) => {
                    view.encoding = std::str::from_utf8(r.bytes()?)
                        .map_err(|_| "encoding is not UTF-8".to_string())?
                }
                (5, 5) => view.step = r.fixed32()?,
                (6, 2) => view.data = r.bytes()?,
                (_, w) => r.skip(w)?,
            }
        }
        Ok(view)
    }
}

struct WireReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> WireReader<'a> {
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.buf.get(self.pos).ok_or("truncated varint")?;
            self.pos += 1;
            v |= ((b & 0x7F) as u64) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint too long".into())
    }

    fn fixed32(&mut self) -> Result<u32, String> {
        let b = self
            .buf
            .get(self.pos..self.pos + 4)
            .ok_or("truncated fixed32")?;
        self.pos += 4;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn bytes(&mut self) -> Result<&'a [u8], String> {
        let n = self.varint()? as usize;
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or("truncated bytes field")?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn skip(&mut self, wire: u64) -> Result<(), String> {
        match wire {
            0 => self.varint().map(|_| ()),
            1 => {
                self.pos += 8;
                (self.pos <= self.buf.len())
                    .then_some(())
                    .ok_or("truncated fixed64".into())
            }
            2 => self.bytes().map(|_| ()),
            5 => self.fixed32().map(|_| ()),
            w => Err(format!("unsupported wire type {w}")),
        }
    }
}

/// One frame read from a recording, borrowing its pixels from the mapped file.
#[derive(Debug, Clone, Copy)]
pub struct RecordedFrame<'a> {
    /// Index in the recording (0-based): the frame's `seq` on replay.
    pub index: u64,
    /// Exposure time, ns.
    pub t_ns: u64,
    /// RGB bytes, W × H × 3, row-major (rows of `width` × 3 bytes).
    pub rgb: &'a [u8],
    /// Depth as little-endian `f32` bytes, W_d × H_d.
    pub depth_le: &'a [u8],
    /// Ground truth, when recorded.
    pub truth: Option<Pose>,
}

impl RecordedFrame<'_> {
    /// Depth in metres (a copy).
    pub fn depth(&self) -> Vec<f32> {
        self.depth_le
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }
}

/// An open recording (memory-mapped).
pub struct Recording {
    path: PathBuf,
    map: memmap2::Mmap,
    camera: CameraModel,
    info: RecordingInfo,
    frames: u64,
    channels: [u16; 3],
}

impl std::fmt::Debug for Recording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recording")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .field("camera", &self.camera)
            .field("info", &self.info)
            .finish()
    }
}

impl Recording {
    /// Opens and checks a recording: MCAP magic, summary, the channels above, the calibration.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_owned(),
            source,
        };
        let mcap = |e: mcap::McapError| RecordingError::Mcap {
            path: path.to_owned(),
            message: e.to_string(),
        };
        let file = File::open(path).map_err(io)?;
        // SAFETY: the file is opened read-only; recordings are not modified while replayed
        // (a writer works on a `.partial` file and renames it when done).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        if map.len() < 8 || &map[..8] != mcap::MAGIC {
            return Err(RecordingError::Mcap {
                path: path.to_owned(),
                message: "does not start with the MCAP magic".into(),
            });
        }
        let summary = mcap::Summary::read(&map)
            .map_err(mcap)?
            .ok_or_else(|| RecordingError::NoSummary(path.to_owned()))?;
        let find = |topic: &'static str, schema: &'static str| {
            summary
                .channels
                .values()
                .find(|c| c.topic == topic && c.schema.as_ref().is_some_and(|s| s.name == schema))
                .map(|c| c.id)
                .ok_or_else(|| {
                    let mut found: Vec<String> = summary
                        .channels
                        .values()
                        .map(|c| {
                            format!(
                                "{} ({})",
                                c.topic,
                                c.schema
                                    .as_ref()
                                    .map(|s| s.name.as_str())
                                    .unwrap_or("no schema")
                            )
                        })
                        .collect();
                    found.sort();
                    RecordingError::MissingChannel {
                        path: path.to_owned(),
                        topic,
                        schema,
                        found: if found.is_empty() {
                            "none".into()
                        } else {
                            found.join(", ")
                        },
                    }
                })
        };
        let rgb = find(TOPIC_RGB, "foxglove.RawImage")?;
        let depth = find(TOPIC_DEPTH, "foxglove.RawImage")?;
        let truth = find(TOPIC_TRUTH, "foxglove.PoseInFrame").unwrap_or(u16::MAX);
        let rgb_cal = find(TOPIC_RGB_CALIBRATION, "foxglove.CameraCalibration")?;
        let depth_cal = find(TOPIC_DEPTH_CALIBRATION, "foxglove.CameraCalibration")?;
        let frames = summary
            .stats
            .as_ref()
            .and_then(|s| s.channel_message_counts.get(&rgb).copied())
            .unwrap_or(0);
        let mut info = RecordingInfo::default();
        for idx in &summary.metadata_indexes {
            if idx.name == METADATA_NAME {
                let m = mcap::read::metadata(&map, idx).map_err(mcap)?;
                info = RecordingInfo::from_map(m.metadata);
            }
        }
        let camera = read_camera(path, &map, rgb_cal, depth_cal)?;
        Ok(Self {
            path: path.to_owned(),
            map,
            camera,
            info,
            frames,
            channels: [rgb, depth, truth],
        })
    }

    /// File path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Camera the frames were taken with.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Scenario description.
    pub fn info(&self) -> &RecordingInfo {
        &self.info
    }

    /// Number of frames (RGB messages) per the summary.
    pub fn frame_count(&self) -> u64 {
        self.frames
    }

    /// Frames in time order.
    pub fn frames(&self) -> Result<FrameIter<'_>, RecordingError> {
        Ok(FrameIter {
            rec: self,
            stream: MessageScan::new(&self.map),
            pending: None,
            next_index: 0,
            messages: 0,
            previous_t: None,
            done: false,
        })
    }

    fn bad(&self, topic: &str, log_time_ns: u64, offset: u64, message: String) -> RecordingError {
        RecordingError::BadMessage {
            path: self.path.clone(),
            topic: topic.to_owned(),
            log_time_ns,
            offset,
            message,
        }
    }
}

fn read_camera(
    path: &Path,
    map: &[u8],
    rgb_cal: u16,
    depth_cal: u16,
) -> Result<CameraModel, RecordingError> {
    let cal_err = |message: String| RecordingError::Calibration {
        path: path.to_owned(),
        message,
    };
    let mut found: [Option<Intrinsics>; 2] = [None, None];
    for msg in MessageScan::new(map) {
        let msg = msg.map_err(cal_err)?;
        let slot = match msg.channel_id {
            c if c == rgb_cal => 0,
            c if c == depth_cal => 1,
            _ => continue,
        };
        if found[slot].is_some() {
            continue;
        }
        let c = CameraCalibration::decode(msg.data).map_err(|e| cal_err(e.to_string()))?;
        if c.k.len() != 9 {
            return Err(cal_err(format!("K has {} values, expected 9", c.k.len())));
        }
        found[slot] = Some(Intrinsics {
            width: c.width,
            height: c.height,
            fx: c.k[0],
            fy: c.k[4],
            cx: c.k[2],
            cy: c.k[5],
        });
        if found.iter().all(Option::is_some) {
            break;
        }
    }
    match found {
        [Some(rgb), Some(depth)] => {
            let cam = CameraModel { rgb, depth };
            cam.validate().map_err(|e| cal_err(e.to_string()))?;
            Ok(cam)
        }
        _ => Err(cal_err(
            "no calibration message for the RGB image and the depth map".into(),
        )),
    }
}

/// Iterator over the frames of a [`Recording`].
pub struct FrameIter<'a> {
    rec: &'a Recording,
    stream: MessageScan<'a>,
    pending: Option<Partial<'a>>,
    next_index: u64,
    messages: u64,
    previous_t: Option<u64>,
    done: bool,
}

#[derive(Debug, Default)]
struct Partial<'a> {
    t_ns: u64,
    rgb: Option<&'a [u8]>,
    depth: Option<&'a [u8]>,
    truth: Option<Pose>,
}

impl<'a> FrameIter<'a> {
    fn complete(&mut self, p: Partial<'a>) -> Result<RecordedFrame<'a>, RecordingError> {
        let path = self.rec.path.clone();
        let rgb = p.rgb.ok_or(RecordingError::IncompleteFrame {
            path: path.clone(),
            t_ns: p.t_ns,
            missing: TOPIC_RGB,
        })?;
        let depth_le = p.depth.ok_or(RecordingError::IncompleteFrame {
            path: path.clone(),
            t_ns: p.t_ns,
            missing: TOPIC_DEPTH,
        })?;
        if let Some(previous_ns) = self.previous_t.filter(|&t| p.t_ns <= t) {
            return Err(RecordingError::TimeNotIncreasing {
                path,
                t_ns: p.t_ns,
                previous_ns,
            });
        }
        self.previous_t = Some(p.t_ns);
        let index = self.next_index;
        self.next_index += 1;
        Ok(RecordedFrame {
            index,
            t_ns: p.t_ns,
            rgb,
            depth_le,
            truth: p.truth,
        })
    }

    fn image(
        &self,
        msg: &RawMsg<'a>,
        topic: &str,
        plane: &Intrinsics,
        encoding: &str,
        bpp: u32,
    ) -> Result<&'a [u8], RecordingError> {
        let (data, t, offset) = (msg.data, msg.log_time, msg.file_offset);
        let v = RawImageView::parse(data).map_err(|m| self.rec.bad(topic, t, offset, m))?;
        if v.encoding != encoding
            || v.width != plane.width
            || v.height != plane.height
            || v.step != plane.width * bpp
        {
            return Err(self.rec.bad(
                topic,
                t,
                offset,
                format!(
                    "image {}x{} {} step {} does not match the calibration {}x{} {encoding} step {}",
                    v.width,
                    v.height,
                    v.encoding,
                    v.step,
                    plane.width,
                    plane.height,
                    plane.width * bpp
                ),
            ));
        }
        let need = plane.pixels() * bpp as usize;
        if v.data.len() != need {
            return Err(self.rec.bad(
                topic,
                t,
                offset,
                format!("image has {} bytes, expected {need}", v.data.len()),
            ));
        }
        Ok(v.data)
    }
}

impl<'a> Iterator for FrameIter<'a> {
    type Item = Result<RecordedFrame<'a>, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let [rgb_ch, depth_ch, truth_ch] = self.rec.channels;
        loop {
            let msg = match self.stream.next() {
                None => {
                    self.done = true;
                    return self.pending.take().map(|p| self.complete(p));
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(RecordingError::Mcap {
                        path: self.rec.path.clone(),
                        message: format!("after message {}: {e}", self.messages),
                    }));
                }
                Some(Ok(m)) => m,
            };
            self.messages += 1;
            let ch = msg.channel_id;
            if ch != rgb_ch && ch != depth_ch && ch != truth_ch {
                continue;
            }
            let t = msg.log_time;
            let data: &'a [u8] = msg.data;
            let offset = msg.file_offset;
            // a message at a new time closes the pending frame
            let finished = if self.pending.as_ref().is_some_and(|p| p.t_ns != t) {
                self.pending.take()
            } else {
                None
            };
            let cam = self.rec.camera;
            let parsed = if ch == rgb_ch {
                self.image(&msg, TOPIC_RGB, &cam.rgb, "rgb8", 3)
                    .map(|d| (0, Some(d), None))
            } else if ch == depth_ch {
                self.image(&msg, TOPIC_DEPTH, &cam.depth, "32FC1", 4)
                    .map(|d| (1, Some(d), None))
            } else {
                decode_truth(data)
                    .map(|p| (2, None, Some(p)))
                    .map_err(|m| self.rec.bad(TOPIC_TRUTH, t, offset, m))
            };
            match parsed {
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
                Ok((slot, img, truth)) => {
                    let p = self.pending.get_or_insert_with(|| Partial {
                        t_ns: t,
                        ..Partial::default()
                    });
                    match slot {
                        0 => p.rgb = img,
                        1 => p.depth = img,
                        _ => p.truth = truth,
                    }
                }
            }
            if let Some(f) = finished {
                return Some(self.complete(f));
            }
        }
    }
}

fn decode_truth(data: &[u8]) -> Result<Pose, String> {
    let m = PoseInFrame::decode(data).map_err(|e| e.to_string())?;
    let p = m.pose.ok_or("PoseInFrame without a pose")?;
    let t = p.position.ok_or("pose without a position")?;
    let q = p.orientation.ok_or("pose without an orientation")?;
    let norm = (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
    if !(norm - 1.0).abs().lt(&1e-3) || ![t.x, t.y, t.z].iter().all(|v| v.is_finite()) {
        return Err(format!(
            "pose is not finite or its quaternion has norm {norm}"
        ));
    }
    Ok(Pose::from_wxyz([q.w, q.x, q.y, q.z], [t.x, t.y, t.z]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Encode;

    #[test]
    fn raw_image_view_agrees_with_the_protobuf_decoder() {
        let img = RawImage {
            timestamp: Some(timestamp(12_345_678_901)),
            frame_id: CAMERA_FRAME_ID.into(),
            width: 3,
            height: 2,
            encoding: "rgb8".into(),
            step: 9,
            data: bytes::Bytes::from((0..18u8).collect::<Vec<_>>()),
        };
        let mut buf = Vec::new();
        img.encode(&mut buf).unwrap();
        let v = RawImageView::parse(&buf).unwrap();
        let d = RawImage::decode(&buf[..]).unwrap();
        assert_eq!(
            (v.width, v.height, v.step, v.encoding),
            (d.width, d.height, d.step, d.encoding.as_str())
        );
        assert_eq!(v.data, &d.data[..]);
        assert_eq!(v.t_ns, 12_345_678_901);
        assert!(RawImageView::parse(&buf[..buf.len() - 3]).is_err());
    }
}
