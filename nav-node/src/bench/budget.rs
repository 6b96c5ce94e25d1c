//! The budget against a frame period and the told peak (what [`super::measure::Report`] figures
//! them into), FLOPs and bytes from the manifest.

use nav_pipeline::manifest::Manifest;
use serde::Serialize;

/// Per-frame budget against a period.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// Period, µs.
    pub period_us: f64,
    /// Per stage: its p99.9 as a fraction of the period.
    pub stage_fraction_p999: Vec<(&'static str, f64)>,
    /// Period minus the total p99.9, µs (negative: over budget).
    pub margin_p999_us: f64,
    /// Margin as a fraction of the period.
    pub margin_fraction: f64,
    /// The total p99.9 fits the period.
    pub holds: bool,
}

/// Achieved against told peak.
#[derive(Debug, Clone, Serialize)]
pub struct Peak {
    /// Told peak, GFLOP/s.
    pub peak_gflops: f64,
    /// RGB + depth backbone FLOPs over their summed medians, as a fraction of the peak.
    pub backbone_fraction: f64,
}

/// FLOPs per frame of a stage from the manifest (files named rgb, depth, recurrent).
pub fn stage_flops(m: &Manifest, stage: &str) -> u64 {
    let file = match stage {
        "rgb_backbone" => "rgb",
        "depth_backbone" => "depth",
        "recurrent" => "recurrent",
        _ => return 0,
    };
    m.files.get(file).map_or(0, |f| f.flops)
}

/// Bytes of the manifest's ONNX files.
pub fn model_bytes(m: &Manifest) -> u64 {
    let dir = m.path.parent().unwrap_or(std::path::Path::new("."));
    m.files
        .values()
        .filter_map(|f| std::fs::metadata(dir.join(&f.file)).ok())
        .map(|md| md.len())
        .sum()
}
