//! Writing recordings with the Foxglove SDK.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    CameraCalibration, Pose as FgPose, PoseInFrame, Quaternion, RawImage, Timestamp,
    Vector3 as FgVector3,
};
use foxglove::{Channel, Context, McapWriteOptions, McapWriterHandle};

use crate::camera::{CameraModel, Intrinsics};
use crate::pose::Pose;
use crate::*;

/// The Foxglove timestamp of `t_ns` (seconds and nanoseconds).
pub fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new((t_ns / 1_000_000_000) as u32, (t_ns % 1_000_000_000) as u32)
}

/// The Foxglove calibration message of a pinhole camera without distortion, frame `camera`.
pub fn calibration(k: &Intrinsics, t_ns: u64) -> CameraCalibration {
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
        let io = |cause| RecordingError::Io {
            path: path.to_owned(),
            cause,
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
            .map_err(|e| RecordingError::McapLibrary {
                path: path.to_owned(),
                source: e.into(),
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
        let mcap_err = |path: &Path, e: foxglove::FoxgloveError| RecordingError::McapLibrary {
            path: path.to_owned(),
            source: e.into(),
        };
        let handle = self.handle.take().expect("finish runs once");
        handle
            .write_metadata(METADATA_NAME, self.info.to_map(self.frames))
            .map_err(|e| mcap_err(&self.path, e))?;
        let writer = handle.close().map_err(|e| mcap_err(&self.path, e))?;
        let io = |cause| RecordingError::Io {
            path: self.path.clone(),
            cause,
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
