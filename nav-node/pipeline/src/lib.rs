//! # nav-pipeline: the deterministic frame → pose pipeline of the relative-navigation node
//!
//! A pure library: no IPC, no files after start-up, no clock in the estimation (the monotonic
//! clock only fills the latency fields). Built once from a [`config::PipelineConfig`] and a
//! model [`manifest::Manifest`] — models loaded with concrete shapes, optimised, warmed up —
//! then only run: [`pipeline::Pipeline::process`] takes a frame and gives its pose message.
//! The same configuration, models and frames give a bitwise-identical pose stream.
//!
//! Inside a frame: [`frame`] header checks → [`preprocess`] (pixel checks on the way) →
//! [`backbones`] (tract, [`inference`]) → LSTM step over a [`recurrent::LstmState`] snapshot →
//! [`gate`] (SO(3) residuals from [`so3`], motion) → [`tracker`] modes → pose.
//!
//! The nav-node binary wraps it in the iceoryx2 loop; a GNC integrator can embed it directly,
//! with the node's own configuration file and models:
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # use std::path::Path;
//! # let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
//! # use nav_recording::{camera::CameraModel, source::{SyntheticSource, next_owned_frame}};
//! # let mut frames = SyntheticSource::new(CameraModel::default_camera(), 1);
//! # let (header, payload) = next_owned_frame(&mut frames).unwrap()?;
//! let text = std::fs::read_to_string(root.join("deploy/config/nav-node.toml"))?;
//! let cfg = nav_pipeline::PipelineConfig::from_toml(&text)?;
//! let manifest = nav_pipeline::manifest::Manifest::load(&root.join("models/flight/manifest.toml"))?;
//! manifest.verify_files()?;
//! let mut pipeline = nav_pipeline::Pipeline::new(&cfg, &manifest)?; // loads, optimises, warms up
//! let result = pipeline.process(&header, &payload)?; // a nav_msgs::FrameHeader and its planes
//! let pose = result.pose; // the PoseEstimate nav-node would publish
//! assert_eq!((pose.seq, pose.model_id), (header.seq, manifest.model_id));
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]

pub mod backbones;
pub mod config;
#[cfg(feature = "fault-injection")]
pub mod fault;
pub mod frame;
pub mod gate;
pub mod inference;
pub mod manifest;
pub mod mode;
pub mod pipeline;
pub mod preprocess;
pub mod recurrent;
pub mod refine;
pub mod so3;
pub mod tracker;

pub use config::PipelineConfig;
pub use mode::{Mode, PoseFlags};
pub use pipeline::{FrameResult, Pipeline, PipelineError, deterministic_part};
