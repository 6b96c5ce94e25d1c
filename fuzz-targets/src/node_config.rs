//! The node's configuration reader, compiled from its own source file: the flight binary has
//! no library to link, and a copy would drift.

#![allow(dead_code, missing_docs)]

#[path = "../../nav-node/src/config.rs"]
mod config;

pub use config::*;
