//! Reading recordings: summary and metadata with the `mcap` crate, frames by a zero-copy scan.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::camera::{CameraModel, Intrinsics};
use crate::pose::Pose;
use crate::proto::{Calibration, PoseFields};
use crate::scan::{MessageScan, RawMsg};
use crate::*;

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
    #[allow(unsafe_code)] // the memory map
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let io = |cause| RecordingError::Io {
            path: path.to_owned(),
            cause,
        };
        let mcap = |e: mcap::McapError| RecordingError::McapLibrary {
            path: path.to_owned(),
            source: e.into(),
        };
        let file = File::open(path).map_err(io)?;
        if !file.metadata().map_err(io)?.is_file() {
            return Err(RecordingError::NotAFile(path.to_owned()));
        }
        // SAFETY: the file is opened read-only; recordings are not modified while replayed
        // (a writer works on a `.partial` file and renames it when done).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        if map.len() < 8 || &map[..8] != mcap::MAGIC {
            return Err(RecordingError::Mcap {
                path: path.to_owned(),
                message: "does not start with the MCAP magic".into(),
            });
        }
        if map.len() < 16 || &map[map.len() - 8..] != mcap::MAGIC {
            return Err(RecordingError::Mcap {
                path: path.to_owned(),
                message: format!(
                    "does not end with the MCAP magic: truncated at {} bytes, or the writer did not finish",
                    map.len()
                ),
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

    /// Checks every CRC and the framing of the whole file with the MCAP library's reader
    /// ([`crate::verify_bytes`]); [`Self::frames`] checks chunk CRCs only.
    pub fn verify_integrity(&self) -> Result<crate::Integrity, RecordingError> {
        crate::verify_bytes(&self.path, &self.map)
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
        let msg = msg.map_err(|message| RecordingError::Mcap {
            path: path.to_owned(),
            message,
        })?;
        let slot = match msg.channel_id {
            c if c == rgb_cal => 0,
            c if c == depth_cal => 1,
            _ => continue,
        };
        if found[slot].is_some() {
            continue;
        }
        let c = Calibration::parse(msg.data).map_err(cal_err)?;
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
    let PoseFields {
        position: t,
        orientation_wxyz: q,
    } = PoseFields::parse(data)?;
    if !t.iter().all(|v| v.is_finite()) {
        return Err(format!("pose position {t:?} is not finite"));
    }
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm - 1.0).abs().lt(&1e-3) {
        return Err(format!(
            "pose orientation (w, x, y, z) {q:?} is not a unit quaternion (norm {norm})"
        ));
    }
    Ok(Pose::from_wxyz(q, t))
}
