//! What the pipeline's tests share: the default configuration, the flight model, and frames
//! rendered by sim-feeder (a test dependency only: the pipeline itself never renders).
#![allow(dead_code)]

use std::path::Path;

use nav_msgs::FrameHeader;
use nav_pipeline::PipelineConfig;
use nav_pipeline::manifest::Manifest;
use nav_pipeline::refine::model::TargetModel;
use nav_recording::source::{FrameSource, next_owned_frame};

/// A frame as the node receives it.
pub type Frame = (FrameHeader, Vec<u8>);

/// The pipeline's sections of `deploy/config/nav-node.toml`.
pub fn config() -> PipelineConfig {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../deploy/config/nav-node.toml"
    ))
    .unwrap();
    PipelineConfig::from_toml(&text).unwrap()
}

/// The committed flight model's manifest, its files verified.
pub fn manifest() -> Manifest {
    let m = Manifest::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/flight/manifest.toml"
    )))
    .unwrap();
    m.verify_files().unwrap();
    m
}

/// The flight model's target model, loaded as the pipeline does with `cfg`'s crease angle.
pub fn target_model(cfg: &PipelineConfig, manifest: &Manifest) -> TargetModel {
    let target = manifest
        .target
        .as_ref()
        .expect("the flight model has a target");
    TargetModel::load(&manifest.resolve(&target.file), cfg.refine.crease_angle_deg).unwrap()
}

/// Every frame of `source`, owned.
pub fn collect(source: &mut dyn FrameSource) -> Vec<Frame> {
    std::iter::from_fn(|| next_owned_frame(source).map(Result::unwrap)).collect()
}
