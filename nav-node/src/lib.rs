//! # nav-node: the deterministic real-time relative-navigation node
//!
//! The library is the pure frame → pose pipeline ([`pipeline::Pipeline`]): no IPC, no clock in
//! the estimation, built once at start-up from a validated [`config::Config`] and a model
//! [`manifest::Manifest`], then only run. The binary (`src/main.rs`) wraps it in the iceoryx2
//! loop of [`node`]: frames in on `nav/frames`, a pose per frame out on `nav/pose`, health at
//! 1 Hz on `nav/health`, commands on `nav/command`.
//!
//! Inside a frame: [`frame`] checks → [`backbones`] (tract, [`inference`]) → LSTM step over a
//! [`recurrent::LstmState`] snapshot → [`so3`] gate → [`tracker`] modes → pose.
#![warn(missing_docs)]

pub mod backbones;
pub mod config;
pub mod frame;
pub mod inference;
pub mod manifest;
pub mod node;
pub mod pipeline;
pub mod realtime;
pub mod recurrent;
pub mod so3;
pub mod synthetic;
pub mod telemetry;
pub mod tracker;
