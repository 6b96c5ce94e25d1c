//! # sim-feeder: rendered and recorded rendezvous trajectories for HIL tests of nav-node
//!
//! Data flows one way:
//! scenario ([`scenario`]) or trajectory CSV → [`run`] (a scene and its poses) → [`render`]
//! (RGB + plenoptic-like depth) → [`recording`] (one MCAP file per run, Foxglove well-known
//! schemas) → [`replay`] into iceoryx2 shared memory on `nav/frames` at flight timing.
//! [`hil`] closes the loop: it starts (or attaches to) nav-node, replays in lockstep, collects
//! the poses, matches them to the recording's truth, scores them with [`score`] (the one scoring
//! module, DESIGN §10), writes `poses.csv`, `metrics.json`, `report.html` and `run.mcap` (the run
//! on one timeline for Foxglove, in the topics of [`foxglove_out`]), and checks the criteria; a
//! campaign does that for many runs. [`view`] serves the same topics live from a running node
//! over a WebSocket. [`dataset`] writes training data for `models/` from the same renderer;
//! [`import`] turns a folder of images, depth maps and poses into a recording; [`target_model`]
//! writes the target mesh as the PLY file the node's refinement registers against. A user's own
//! target comes in as an OBJ ([`run::SceneOptions`], `--mesh`), camera file ([`camera_file`])
//! and envelope file ([`envelope`]).
//!
//! Public here is what the `sim-feeder` binary (its `cli` modules, one per subcommand), the
//! tests, the benches and the other crates of the workspace use; the renderer's parts (mesh,
//! background, texture, target mock-up, seeded random numbers), the trajectory CSV reader, the
//! HTML report and the progress bars are internal. Percentiles come from `nav-stats`, the
//! recording format and the camera model from `nav-recording` (re-exported as [`recording`] and
//! [`camera`]). Conventions are those of DESIGN §4 ([`pose`]); the wire contract is `nav-msgs`.
#![warn(missing_docs)]

pub use nav_recording as recording;
pub use nav_recording::camera;

pub mod camera_file;
pub mod dataset;
pub mod envelope;
pub mod files;
pub mod foxglove_out;
pub mod hil;
pub mod import;
pub mod pose;
pub mod render;
pub mod replay;
pub mod run;
pub mod scenario;
pub mod score;
pub mod signal;
pub mod target_model;
pub mod view;

mod background;
mod mesh;
mod progress;
mod rng;
mod target;
mod texture;
pub mod trajectory;
pub mod variation;
