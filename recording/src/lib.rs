//! # nav-recording: recordings of rendezvous frames and the sources that feed them
//!
//! One MCAP file per run, in Foxglove well-known schemas; a zero-copy reader of them; and
//! [`source::FrameSource`], what replay (sim-feeder) and `nav-node bench` take frames from.
//! Readers link no Foxglove SDK: the few protobuf messages are decoded by [`proto`]. The writer
//! (feature `writer`, the Foxglove SDK) is for the tools that make recordings.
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

#![warn(missing_docs)]

pub mod camera;
mod error;
mod layout;
pub mod pose;
pub mod proto;
mod reader;
pub mod scan;
pub mod source;
mod verify;
#[cfg(feature = "writer")]
mod writer;

pub use error::RecordingError;
pub use layout::*;
pub use proto::RawImageView;
pub use reader::{FrameIter, RecordedFrame, Recording};
pub use verify::{Integrity, verify_bytes};
#[cfg(feature = "writer")]
pub use writer::{
    RecordingWriter, calibration as foxglove_calibration, timestamp as foxglove_timestamp,
};

/// `FILE.partial` beside `FILE`: where a writer works until the file is complete.
pub fn partial_path(path: &std::path::Path) -> std::path::PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    std::path::PathBuf::from(s)
}
