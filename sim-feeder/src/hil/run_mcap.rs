//! `run.mcap`: the run on one timeline (the recording's frames and truth, the node's poses and
//! health), in the topics and schemas of [`crate::foxglove_out`]; open it in Foxglove.
//!
//! It is written beside the recording, which stays the untouched input of the run, as
//! `run.mcap.partial` and renamed once closed, so a file named `run.mcap` is always whole.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use foxglove::{Context, McapWriteOptions};
use nav_msgs::{NAV_LAYOUT_VERSION, NodeHealth, PoseEstimate};

use crate::foxglove_out::{FoxgloveOut, Images};
use crate::recording::{Recording, partial_path};

/// File name of a run's MCAP in its output folder.
pub const RUN_MCAP: &str = "run.mcap";
/// Name of the metadata record of `run.mcap`.
pub const RUN_METADATA_NAME: &str = "nav.run";

/// A health message and when it arrived: the exposure time of the last frame sent before it
/// (0: before the first frame, `u64::MAX`: after the last). It is logged at that time, clamped
/// to the run's frames.
pub(super) type TimedHealth = (u64, NodeHealth);

/// Writes `path` (via `path.partial`): every frame of `rec` (images, calibrations, truth), the
/// pose answering it (by seq), and the health messages. Nothing is left at `path.partial` when
/// it fails.
pub(super) fn write_run_mcap(
    path: &Path,
    run_name: &str,
    rec: &Recording,
    poses: &BTreeMap<u64, PoseEstimate>,
    health: &[TimedHealth],
) -> anyhow::Result<PathBuf> {
    let partial = partial_path(path);
    let result = write(&partial, run_name, rec, poses, health)
        .and_then(|()| std::fs::rename(&partial, path).map_err(Into::into));
    if result.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    result
        .with_context(|| format!("writing {}", path.display()))
        .map(|()| path.to_owned())
}

fn write(
    partial: &Path,
    run_name: &str,
    rec: &Recording,
    poses: &BTreeMap<u64, PoseEstimate>,
    health: &[TimedHealth],
) -> anyhow::Result<()> {
    let file = File::create(partial).with_context(|| format!("{}", partial.display()))?;
    let ctx = Context::new();
    let options = McapWriteOptions::new()
        .compression(None)
        .chunk_size(Some(4 << 20))
        .profile("");
    let handle = ctx
        .mcap_writer_with_options(options)
        .create(BufWriter::with_capacity(1 << 20, file))?;
    let out = FoxgloveOut::new(&ctx);
    let camera = *rec.camera();
    let (mut first_t, mut last_t) = (None, 0u64);
    for f in rec.frames()? {
        let f = f?;
        first_t.get_or_insert(f.t_ns);
        last_t = f.t_ns;
    }
    let first_t = first_t.unwrap_or(0);
    let at = |tag: u64| tag.clamp(first_t, last_t.max(first_t));
    let mut pending = health.iter().peekable();
    let mut logged = 0u64;
    for f in rec.frames()? {
        let f = f?;
        out.log_images(&Images {
            t_ns: f.t_ns,
            camera: &camera,
            rgb: f.rgb,
            rgb_step: camera.rgb.width * 3,
            depth_le: f.depth_le,
            depth_step: camera.depth.width * 4,
        });
        if let Some(truth) = &f.truth {
            out.log_truth(f.t_ns, truth);
        }
        if let Some(p) = poses.get(&f.index) {
            out.log_pose(p);
            logged += 1;
        }
        while let Some((tag, h)) = pending.next_if(|(tag, _)| at(*tag) <= f.t_ns) {
            out.log_health(h, at(*tag));
        }
    }
    for (tag, h) in pending {
        out.log_health(h, at(*tag));
    }
    let i = rec.info();
    let metadata = BTreeMap::from([
        ("run".to_owned(), run_name.to_owned()),
        ("recording".to_owned(), rec.path().display().to_string()),
        ("source".to_owned(), i.source.clone()),
        ("scenario".to_owned(), i.scenario.clone()),
        ("seed".to_owned(), i.seed.to_string()),
        ("frames".to_owned(), rec.frame_count().to_string()),
        ("poses".to_owned(), logged.to_string()),
        ("health_messages".to_owned(), health.len().to_string()),
        (
            "generator".to_owned(),
            format!("sim-feeder {}", env!("CARGO_PKG_VERSION")),
        ),
        (
            "nav_layout_version".to_owned(),
            NAV_LAYOUT_VERSION.to_string(),
        ),
    ]);
    handle.write_metadata(RUN_METADATA_NAME, metadata)?;
    let writer = handle.close()?;
    let file = writer.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()?;
    Ok(())
}
