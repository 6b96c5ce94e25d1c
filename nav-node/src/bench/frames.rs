//! The frames a bench feeds, held in memory so that reading them costs nothing inside the
//! measurement: synthetic frames of the configured geometry, or a recording's.

use std::path::Path;

use nav_msgs::FrameHeader;
use nav_recording::Recording;
use nav_recording::camera::{CameraModel, DEFAULT_HFOV_DEG};
use nav_recording::source::{
    FrameSource, RecordingSource, SourceError, SyntheticSource, next_owned_frame,
};

use crate::config::Config;

/// Distinct frames a bench holds in memory unless told (about 46 MB at the default geometry); a
/// longer bench cycles through them, resetting the pipeline at each wrap.
pub const DEFAULT_DISTINCT_FRAMES: usize = 100;

/// The frames a bench feeds, in order.
pub struct FrameSet {
    /// Header and payload of each frame.
    pub frames: Vec<(FrameHeader, Vec<u8>)>,
    /// Where they came from, for the report.
    pub source: String,
}

/// The configured geometry as a camera (the default field of view: the pipeline does not use
/// the intrinsics, and synthetic frames only need some).
fn configured_camera(cfg: &Config) -> anyhow::Result<CameraModel> {
    let c = &cfg.camera;
    CameraModel::from_fov(
        c.rgb_width,
        c.rgb_height,
        c.depth_width,
        c.depth_height,
        DEFAULT_HFOV_DEG,
    )
    .map_err(|e| anyhow::anyhow!("config {}: {e}", cfg.path.display()))
}

impl FrameSet {
    /// `n` synthetic frames of the configured geometry.
    pub fn synthetic(cfg: &Config, n: usize) -> anyhow::Result<Self> {
        let mut source = SyntheticSource::new(configured_camera(cfg)?, n as u64);
        Ok(Self {
            frames: collect(&mut source, n, "synthetic frames")?,
            source: "synthetic".into(),
        })
    }

    /// Up to `n` frames of the recording at `path`, checked against the configured geometry.
    pub fn recording(cfg: &Config, path: &Path, n: usize) -> anyhow::Result<Self> {
        let what = format!("recording {}", path.display());
        let rec = Recording::open(path)?;
        let mut source = RecordingSource::new(&rec)?;
        let (cam, c) = (source.camera(), &cfg.camera);
        anyhow::ensure!(
            (
                cam.rgb.width,
                cam.rgb.height,
                cam.depth.width,
                cam.depth.height
            ) == (c.rgb_width, c.rgb_height, c.depth_width, c.depth_height),
            "{what}: frames are RGB {}×{} and depth {}×{}, the config expects RGB {}×{} and \
             depth {}×{}",
            cam.rgb.width,
            cam.rgb.height,
            cam.depth.width,
            cam.depth.height,
            c.rgb_width,
            c.rgb_height,
            c.depth_width,
            c.depth_height
        );
        let frames = collect(&mut source, n, &what)?;
        Ok(Self {
            source: format!("{what} ({} distinct frames)", frames.len()),
            frames,
        })
    }

    /// The `i`-th frame fed: frame `i mod n` of the set, its sequence number `i`, and its time
    /// moved on by whole passes so that each pass starts one frame interval after the last ended.
    pub fn stamped(&self, i: usize) -> (FrameHeader, &[u8]) {
        let n = self.frames.len();
        let (pass, k) = ((i / n) as u64, i % n);
        let (first, last) = (self.frames[0].0.t_ns, self.frames[n - 1].0.t_ns);
        let step = if n > 1 {
            last.saturating_sub(self.frames[n - 2].0.t_ns).max(1)
        } else {
            100_000_000
        };
        let (mut h, payload) = (self.frames[k].0, &self.frames[k].1[..]);
        h.seq = i as u64;
        h.t_ns += pass * (last.saturating_sub(first) + step);
        (h, payload)
    }
}

fn collect(
    source: &mut dyn FrameSource,
    n: usize,
    what: &str,
) -> anyhow::Result<Vec<(FrameHeader, Vec<u8>)>> {
    let mut frames = Vec::with_capacity(n);
    while frames.len() < n {
        match next_owned_frame(source) {
            // a recording's errors name the file already: said once
            Some(f) => frames.push(f.map_err(|e| match e {
                SourceError::Recording(e) => anyhow::Error::new(e),
                e => anyhow::anyhow!("{what}: {e}"),
            })?),
            None => break,
        }
    }
    anyhow::ensure!(!frames.is_empty(), "{what}: holds no frames");
    Ok(frames)
}
