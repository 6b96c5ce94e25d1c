//! # sim-feeder: rendered and recorded rendezvous trajectories for HIL tests of nav-node
//!
//! Data flows one way:
//! scenario or trajectory CSV → [`render`] (RGB + plenoptic-like depth) → [`recording`] (one MCAP
//! file per run, Foxglove well-known schemas) → [`replay`] into iceoryx2 shared memory on
//! `nav/frames` at flight timing. [`dataset`] writes training data for `models/` from the same
//! renderer; [`import`] turns a folder of images, depth maps and poses into a recording.
//!
//! Conventions are those of DESIGN §4 ([`pose`]); the wire contract is `nav-msgs`.
#![warn(missing_docs)]

pub use nav_recording as recording;
pub use nav_recording::camera;

pub mod background;
pub mod dataset;
pub mod hil;
pub mod import;
pub mod mesh;
pub mod pose;
pub mod progress;
pub mod render;
pub mod replay;
pub mod report;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod score;
pub mod stats;
pub mod target;
pub mod texture;
pub mod trajectory;
