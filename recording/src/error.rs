//! Why a recording could not be written or read.

use std::path::PathBuf;

/// Why a recording could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// File system error.
    // The cause is in the message, not chained as a source: an io::Error has no cause of its
    // own, and a chained one would print twice under `{:#}`.
    #[error("recording {path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// The path is not a regular file (a directory, a device).
    #[error("recording {0}: is a directory or not a regular file")]
    NotAFile(PathBuf),
    /// The output exists and overwriting was not asked for.
    #[error("recording {0} already exists (remove it or pass --force)")]
    Exists(PathBuf),
    /// The MCAP library refused the file or a write.
    #[error("recording {path}: the MCAP library failed")]
    McapLibrary {
        /// File.
        path: PathBuf,
        /// The library's error (mcap's reading, the Foxglove SDK's writing).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The MCAP library's linear reader found the bytes inconsistent (a CRC that does not match,
    /// a record that runs past the file, bytes after the end).
    #[error("recording {path}: corrupt: {cause}")]
    Corrupt {
        /// File.
        path: PathBuf,
        /// What the library found.
        cause: mcap::McapError,
    },
    /// MCAP-level failure found by this crate's own scan (bad magic, truncated record).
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
